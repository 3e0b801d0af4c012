//! The `chapar` command line: exit codes, error messages, output formats.

use crate::util::{chapar, output, repo, stderr, stdout};

#[test]
fn validate_accepts_every_shipped_scenario() {
    for name in ["exp1-3g3b", "exp1-4g2b", "exp1-5g1b", "exp1-6g0b", "exp2-3g3b"] {
        let o = output(chapar().arg("validate").arg(repo(&format!("scenarios/paper/{name}.toml"))));
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert!(stdout(&o).contains(": ok"), "{name}");
    }
}

#[test]
fn validate_rejects_a_bad_file_with_file_field_reason_and_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.toml");
    let good = std::fs::read_to_string(repo("scenarios/paper/exp2-3g3b.toml")).expect("read");
    std::fs::write(&path, good.replacen("size_m = 0.3", "size_m = -0.3", 1)).expect("write");
    let o = output(chapar().arg("validate").arg(&path));
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("bad.toml") && err.contains("spots[0].size_m") && err.contains("> 0"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn validate_on_garbage_and_missing_files_exits_2_without_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let garbage = dir.path().join("garbage.toml");
    std::fs::write(&garbage, [0xffu8, 0x00, 0x9c, b'[', b'[']).expect("write");
    for path in [garbage, dir.path().join("missing.toml")] {
        let o = output(chapar().arg("validate").arg(&path));
        assert_eq!(o.status.code(), Some(2), "{}", path.display());
        assert!(!stderr(&o).contains("panicked"));
    }
}

#[test]
fn bad_flags_exit_2() {
    let o = output(chapar().args(["run", "x.toml", "--method", "telepathy"]));
    assert_eq!(o.status.code(), Some(2));
    let o = output(chapar().args(["run", "x.toml", "--runs", "0"]));
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn in_process_json_is_one_object_per_run_and_deterministic() {
    let run = || {
        output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
            "--in-process",
            "--json",
            "--ticks",
            "120",
            "--runs",
            "2",
            "--seed",
            "7",
        ]))
    };
    let (a, b) = (run(), run());
    assert!(a.status.success(), "{}", stderr(&a));
    let lines: Vec<serde_json::Value> =
        stdout(&a).lines().map(|l| serde_json::from_str(l).expect("each line is JSON")).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["seed"], 7);
    assert_eq!(lines[1]["seed"], 8);
    assert_eq!(lines[0]["ticks"], 120);
    let strip = |s: &str| -> Vec<serde_json::Value> {
        s.lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).expect("json");
                v.as_object_mut().expect("object").remove("perf");
                v
            })
            .collect()
    };
    assert_eq!(strip(&stdout(&a)), strip(&stdout(&b)), "same seed, same result");
    assert_ne!(lines[0]["trajectory_hash"], lines[1]["trajectory_hash"]);
}

#[test]
fn an_in_process_run_on_two_threads_is_the_run_on_one() {
    let run = |threads: &str| {
        let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
            "--in-process",
            "--json",
            "--ticks",
            "400",
            "--threads",
            threads,
        ]));
        assert!(o.status.success(), "{}", stderr(&o));
        let mut v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("json");
        let mode = v["mode"].clone();
        v.as_object_mut().expect("object").remove("perf");
        v.as_object_mut().expect("object").remove("mode");
        (v, mode)
    };
    let ((one, one_mode), (two, two_mode)) = (run("1"), run("2"));
    assert_eq!((one_mode.as_str(), two_mode.as_str()), (Some("in-process"), Some("in-process on 2 threads")));
    assert_eq!(one, two, "the same result, trajectory hash included");
    // Threads step the agents of one process: without --in-process each agent is a process.
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args(["--threads", "2"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--threads") && stderr(&o).contains("--in-process"), "{}", stderr(&o));
}

#[test]
fn bench_measures_in_process_on_threads_beside_one() {
    let o = output(chapar().args([
        "bench",
        "--robots",
        "40",
        "--ticks",
        "30",
        "--modes",
        "in-process,threads",
        "--threads",
        "3",
        "--json",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<serde_json::Value> =
        stdout(&o).lines().map(|l| serde_json::from_str(l).expect("a JSON row")).collect();
    let seen: Vec<(&str, u64)> =
        rows.iter().filter_map(|r| Some((r["mode"].as_str()?, r["threads"].as_u64()?))).collect();
    assert_eq!(seen, vec![("in-process", 1), ("threads", 3)]);
    assert!(rows.iter().all(|r| r["ticks"] == 30 && r["ticks_per_s"].as_f64().is_some_and(|v| v > 0.0)));
    let o = output(chapar().args(["bench", "--modes", "threads", "--threads", "0"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("0 threads is too few"), "{}", stderr(&o));
}

#[test]
fn a_kill_that_hits_nobody_is_refused_before_anything_starts() {
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    for (args, why) in [
        (&["--method", "static", "--kill", "station:1@100"][..], "there are no stations under static"),
        (&["--method", "static", "--kill", "courier:1@100"][..], "there are no couriers under static"),
        (&["--method", "decentralized", "--kill", "station:4@100"][..], "there is no station:4 under decentralized"),
        (&["--kill", "worker:3@5000"][..], "tick 5000 is past the run's end"),
        (&["--kill", "random-worker:11@100"][..], "11 workers to fail, but the scenario has 10"),
        (&["--kill", "worker:99@100"][..], "there is no worker:99"),
    ] {
        let o = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("--kill"), "names the flag: {}", stderr(&o));
    }
    // The same checks for the multi-process runtime, before any process starts.
    let o = output(chapar().arg("run").arg(&scenario).args(["--method", "static", "--kill", "station:1@100"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn number_flags_say_what_they_want() {
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    for (flag, value, says) in [
        ("--ticks", "-5", "`-5` is negative: give a whole number of ticks, at least 1"),
        ("--ticks", "0", "0 ticks is too few: at least 1"),
        ("--runs", "0", "0 runs is too few: at least 1"),
        ("--threads", "0", "0 threads is too few: at least 1"),
        ("--threads", "99", "99 threads is too many: at most 16"),
    ] {
        let o = output(chapar().arg("run").arg(&scenario).args([flag, value]));
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        assert!(stderr(&o).contains(says), "{flag} {value}: {}", stderr(&o));
        assert!(!stderr(&o).contains("tip:"), "no misleading tip: {}", stderr(&o));
    }
    let help = output(chapar().args(["run", "--help"]));
    for m in chapar_core::Method::all() {
        assert!(stdout(&help).contains(&format!("{} {}: ", m.number(), m.name())), "run --help lists {m}");
    }
}
