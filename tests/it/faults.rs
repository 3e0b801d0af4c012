//! Faults and hostile input: planned kills at exact ticks, unplanned deaths, cleanup after
//! every kind of death, payloads that are not tables. Multi-process, serialized.

use std::process::Stdio;
use std::time::Duration;

use serde_json::Value;

use chapar_bus::{FrameObserver, RunEnv};

use crate::util::{
    chapar, kill9, leftovers, output, processes_with, repo, robot_process, run_id, serial, spawn_paper_run, stderr,
    stdout, wait_for,
};

fn strip(text: &str) -> Value {
    let mut v: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    let o = v.as_object_mut().expect("object");
    o.remove("mode");
    o.remove("perf");
    v
}

#[test]
fn planned_kills_of_a_worker_a_courier_and_a_station_are_reported_and_reproducible() {
    let _serial = serial();
    let args = [
        "--json",
        "--method",
        "decentralized",
        "--ticks",
        "300",
        "--seed",
        "5",
        "--kill",
        "worker:3@40",
        "--kill",
        "courier:2@80",
        "--kill",
        "station:2@120",
        "--kill",
        "random-worker:2@150..200",
    ];
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let a = output(chapar().arg("run").arg(&scenario).args(args));
    assert!(a.status.success(), "{}", stderr(&a));
    let b = output(chapar().arg("run").arg(&scenario).args(args));
    let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
    assert_eq!(strip(&stdout(&a)), strip(&stdout(&b)), "same seed and schedule, same result");
    assert_eq!(strip(&stdout(&a)), strip(&stdout(&ip)), "multi-process = in-process");
    let r = strip(&stdout(&a));
    let faults = r["faults"].as_array().expect("faults");
    let got: Vec<(String, u64, bool)> = faults
        .iter()
        .map(|f| {
            (f["target"].as_str().unwrap_or("").to_string(), f["tick"].as_u64().unwrap_or(0), f["planned"] == true)
        })
        .collect();
    assert_eq!(got.len(), 5, "{got:?}");
    assert_eq!(
        &got[..3],
        &[("worker:3".into(), 40, true), ("courier:2".into(), 80, true), ("station:2".into(), 120, true)]
    );
    assert!(
        got[3..].iter().all(|(t, tick, planned)| t.starts_with("worker:") && (150..=200).contains(tick) && *planned),
        "{got:?}"
    );
    for f in faults {
        assert_eq!(f["tick"], f["detected_tick"]);
    }
}

#[test]
fn a_planned_kill_really_kills_the_process_and_the_run_goes_on() {
    let _serial = serial();
    let run = run_id("pk");
    let child = spawn_paper_run(&[
        "--json",
        "--method",
        "static",
        "--ticks",
        "3000",
        "--kill",
        "worker:2@30",
        "--run-id",
        &run,
    ]);
    let robot2 = || robot_process(&run, 2).is_some();
    let world = || processes_with(&run).into_iter().any(|(_, c)| c.contains("world-server"));
    assert!(wait_for(Duration::from_secs(20), robot2), "robot 2 starts");
    assert!(wait_for(Duration::from_secs(20), || !robot2()), "robot 2's process is killed");
    assert!(world(), "while the world goes on");
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    assert_eq!(r["ticks"], 3000);
    assert_eq!(r["faults"][0]["target"], "worker:2");
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

/// Now, on the wall clock, in ms since the Unix epoch (the clock the world stamps detections with).
fn unix_ms() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

#[test]
fn an_external_sigkill_is_detected_within_two_ticks_and_milliseconds_not_the_reply_deadline() {
    let _serial = serial();
    let run = run_id("ext");
    let child = spawn_paper_run(&["--json", "--method", "static", "--ticks", "4000", "--run-id", &run]);
    let victim = || robot_process(&run, 7);
    assert!(wait_for(Duration::from_secs(20), || victim().is_some()), "robot 7 starts");
    // An observer drains the frames continuously (its ports stay on its own thread), so that the
    // tick it reports is the world's current one.
    let latest = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = {
        let (latest, stop, run) = (latest.clone(), stop.clone(), run.clone());
        std::thread::spawn(move || {
            let env = RunEnv::new(&run).expect("run env");
            let mut observer = FrameObserver::open(&env, 10).expect("observer joins the run");
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                if let Ok(Some(t)) = observer.latest_tick() {
                    latest.store(t, std::sync::atomic::Ordering::SeqCst);
                }
                std::thread::sleep(Duration::from_micros(100));
            }
        })
    };
    let tick = || latest.load(std::sync::atomic::Ordering::SeqCst);
    assert!(wait_for(Duration::from_secs(10), || tick() > 20), "frames flow");
    let (pid, _) = victim().expect("robot 7 runs");
    let before = tick();
    let killed_ms = unix_ms();
    kill9(pid);
    // The victim is dead now; the world has published at most this tick (the watcher samples
    // every 0.1 ms, less than a tick).
    std::thread::sleep(Duration::from_micros(300));
    let after = tick();
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let _ = watcher.join();
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let f = &r["faults"][0];
    assert_eq!((f["target"].as_str(), f["planned"].as_bool()), (Some("worker:7"), Some(false)), "{f}");
    let detected = f["detected_tick"].as_u64().expect("detected tick");
    assert!(
        detected >= before && detected <= after + 2,
        "killed between ticks {before} and {after}, detected at {detected}"
    );
    assert_eq!(r["robots"][6]["alive"], false);
    // Measured, not assumed: the world decided within a liveness check of the kill, far from
    // the 10 s reply deadline it would have waited for with a broken death detector.
    let d = &r["perf"]["detections"][0];
    assert_eq!((d["target"].as_str(), d["how"].as_str()), (Some("worker:7"), Some("dead")), "{d}");
    let latency_ms = d["unix_ms"].as_f64().expect("when") - killed_ms;
    eprintln!("kill to detection: {latency_ms:.1} ms");
    assert!((0.0..1000.0).contains(&latency_ms), "detected {latency_ms:.1} ms after the kill");
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn a_hung_agent_alive_but_silent_is_failed_at_the_reply_deadline() {
    let _serial = serial();
    let run = run_id("hung");
    // Robot 4 stops itself (SIGSTOP) at tick 50; the world gives silent agents 400 ms.
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
        "--json",
        "--method",
        "static",
        "--ticks",
        "120",
        "--run-id",
        &run,
        "--hook",
        "worker:4=stop-at=50",
        "--reply-deadline-ms",
        "400",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let f = &r["faults"][0];
    assert_eq!(
        (f["target"].as_str(), f["planned"].as_bool(), f["tick"].as_u64()),
        (Some("worker:4"), Some(false), Some(50)),
        "{f}"
    );
    assert_eq!(r["perf"]["detections"][0]["how"], "silent", "{}", r["perf"]);
    assert_eq!(r["robots"][3]["alive"], false);
    assert_eq!(r["ticks"], 120, "the run went on");
    assert!(leftovers(&run).is_empty(), "the stopped process is gone too: {:?}", leftovers(&run));
}

#[test]
fn an_agent_that_dies_during_start_up_fails_at_tick_0_and_the_run_goes_on() {
    let _serial = serial();
    let run = run_id("doa");
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
        "--json",
        "--method",
        "decentralized",
        "--ticks",
        "100",
        "--run-id",
        &run,
        "--hook",
        "worker:2=exit-before-joining",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let f = &r["faults"][0];
    assert_eq!((f["target"].as_str(), f["tick"].as_u64()), (Some("worker:2"), Some(0)), "{f}");
    assert_eq!(r["perf"]["detections"][0]["how"], "before_joining");
    assert_eq!(r["robots"][1]["alive"], false);
    assert_eq!(r["ticks"], 100);
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn hooks_are_checked_like_any_flag() {
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    for bad in ["worker:99=hostile", "worker:2=sleepy", "worker:2", "station:x=floor"] {
        let o = output(chapar().arg("run").arg(&scenario).args(["--hook", bad]));
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
    }
}

/// `chapar` killed mid-run: its agents die with it, and the world-server, left alone, stops the
/// run and removes its files. The stderr the processes share is a pipe nobody reads any more
/// (as when a test or a shell that started chapar has gone): the world's warnings about the
/// agents that died fail to write, and must not stop it before it has cleaned up.
#[test]
fn killing_chapar_leaves_no_process_and_no_file() {
    let _serial = serial();
    let run = run_id("chp");
    let mut child = chapar()
        .arg("run")
        .arg(repo("scenarios/paper/exp2-3g3b.toml"))
        .args(["--method", "centralized", "--ticks", "100000", "--run-id", &run])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chapar starts");
    drop(child.stderr.take()); // the pipe's only reader: writes to it fail from now on
    let agents = || {
        processes_with(&run)
            .into_iter()
            .filter(|(_, c)| c.contains("robot-agent") || c.contains("chapar-station"))
            .count()
    };
    assert!(wait_for(Duration::from_secs(20), || agents() == 14), "10 workers, 3 couriers, 1 station");
    std::thread::sleep(Duration::from_millis(300));
    kill9(child.id() as i32);
    let _ = child.wait();
    assert!(wait_for(Duration::from_secs(3), || processes_with(&run).is_empty()), "left: {:?}", processes_with(&run));
    assert!(wait_for(Duration::from_secs(3), || leftovers(&run).is_empty()), "left on disk: {:?}", leftovers(&run));
}

#[test]
fn two_runs_at_the_same_time_never_cross_talk() {
    let _serial = serial();
    // A small swarm (4 workers, 2 couriers, 1 station in method 3): two runs at once stay
    // under the project's ~20-process limit for tests.
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = dir.path().join("small.toml");
    let text = std::fs::read_to_string(repo("scenarios/paper/exp2-3g3b.toml")).expect("read");
    let text = text.replacen("count = 10", "count = 4", 1).replacen("count = 3", "count = 2", 1);
    std::fs::write(&scenario, text).expect("write");
    let start = |method: &str, seed: &str| {
        chapar()
            .arg("run")
            .arg(&scenario)
            .args(["--json", "--ticks", "300", "--method", method, "--seed", seed])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("chapar starts")
    };
    let (a, b) = (start("centralized", "1"), start("static", "2"));
    let (a, b) = (a.wait_with_output().expect("a"), b.wait_with_output().expect("b"));
    assert!(a.status.success() && b.status.success(), "{} / {}", stderr(&a), stderr(&b));
    for (o, method, seed) in [(&a, "centralized", "1"), (&b, "static", "2")] {
        let alone = output(chapar().arg("run").arg(&scenario).args([
            "--json",
            "--ticks",
            "300",
            "--in-process",
            "--method",
            method,
            "--seed",
            seed,
        ]));
        assert_eq!(strip(&stdout(o)), strip(&stdout(&alone)), "{method}");
    }
}

#[test]
fn payloads_that_are_not_tables_are_dropped_and_counted_not_fatal() {
    let _serial = serial();
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
        "--json",
        "--ticks",
        "300",
        "--hook",
        "worker:3=hostile",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let radio = &r["radio"];
    assert!(radio["dropped_invalid"].as_u64().unwrap_or(0) > 0, "{radio}");
    assert!(radio["oversized"].as_u64().unwrap_or(0) > 0, "{radio}");
    assert_eq!(r["faults"].as_array().map(Vec::len), Some(0), "nobody crashed");
}

#[test]
fn a_short_soak_completes_every_run_and_leaks_nothing() {
    let _serial = serial();
    let o = output(chapar().args(["soak", "--runs", "6", "--kills", "3", "--ticks", "400", "--seed", "9"]));
    let out = stdout(&o);
    assert!(o.status.success(), "{out}\n{}", stderr(&o));
    assert!(out.contains("6 of 6 runs completed"), "{out}");
    assert!(out.contains("leaked processes: 0") && out.contains("leaked shared-memory files: 0"), "{out}");
}

#[test]
fn the_robustness_experiment_writes_its_tables_and_figures() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("rob");
    // Chapar agents die at ticks 1, 250 and 300: the runs are 400 ticks long.
    let o = output(chapar().args(["experiment", "robustness", "--runs", "1", "--ticks", "400", "--out"]).arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    // 4 methods x 4 worker failures; 7 sets of Chapar agents x 3 times.
    assert!(stderr(&o).contains("37 of 37 runs to do"), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("robustness.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + 37);
    assert!(
        csv.contains("middle-station@1") && csv.contains("central-station@300") && csv.contains("workers-5"),
        "{csv}"
    );
    for fig in [
        "robust-absorption",
        "robust-absorption-survivors",
        "robust-coverage",
        "robust-fill",
        "robust-time",
        "robust-chapar",
    ] {
        assert!(out.join(format!("{fig}.png")).is_file() && out.join(format!("{fig}.svg")).is_file(), "{fig}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    assert_eq!(crate::util::verdicts(&summary).len(), 2 + 3 * 3, "F1 twice; F2 twice and F3 at each time: {summary}");
    // Every run of a failure case reports its failures.
    let runs = std::fs::read_to_string(out.join("runs.jsonl")).expect("jsonl");
    for line in runs.lines() {
        let v: Value = serde_json::from_str(line).expect("json");
        let env = v["env"].as_str().unwrap_or("");
        let set = env.split('@').next().unwrap_or("");
        let want = match (set, v["method"].as_str().unwrap_or("")) {
            ("workers-1" | "middle-station" | "central-station", _) => 1,
            ("workers-3" | "couriers" | "stations", _) => 3,
            ("workers-5", _) => 5,
            ("all-chapar", "decentralized") => 6,
            ("all-chapar", "centralized") => 4,
            _ => 0,
        };
        assert_eq!(v["faults"].as_array().map(Vec::len), Some(want), "{}", v["env"]);
    }
}
