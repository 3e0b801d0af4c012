//! `chapar experiment`: outputs, resume, refusal of other parameters, sweep files. Multi-process
//! runs, serialized with the runtime tests.

use crate::util::{chapar, output, repo, serial, stderr, verdicts};

fn lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

#[test]
fn paper_sweep_writes_everything_resumes_and_refuses_other_parameters() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("paper");
    let run = |extra: &[&str]| {
        output(chapar().args(["experiment", "paper", "--ticks", "300", "--jobs", "2", "--out"]).arg(&out).args(extra))
    };
    let first = run(&["--runs", "1"]);
    assert!(first.status.success(), "{}", stderr(&first));
    // Experiment 1 (4 x 2), experiment 2 (4), and method 4 under the other reading of K1.
    assert!(stderr(&first).contains("13 of 13 runs to do"), "{}", stderr(&first));
    for f in ["exp1.csv", "exp2.csv", "runs.jsonl", "summary.md", "params.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for fig in ["fig3-left", "fig3-right", "fig4-left", "fig4-right"] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{fig}.{ext}"));
            assert!(std::fs::metadata(&p).map(|m| m.len() > 1000).unwrap_or(false), "{} missing or empty", p.display());
        }
    }
    assert_eq!(lines(&out.join("runs.jsonl")), 13);
    assert_eq!(lines(&out.join("exp1.csv")), 1 + 8, "header + 4 environments x 2 methods");
    assert_eq!(lines(&out.join("exp2.csv")), 1 + 5, "4 methods and the other reading of method 4");
    let header = std::fs::read_to_string(out.join("exp2.csv")).expect("csv");
    let header = header.lines().next().unwrap_or_default();
    assert!(header.starts_with("experiment,env,method,run,seed,"), "{header}");
    assert!(header.contains("after_threshold.absorption_pct") && header.contains("radio.deliveries"), "{header}");
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    // Every claim of PAPER X1 and PAPER X2 is judged (the verdicts themselves are tested on made-up numbers
    // in launch/claims.rs); one run per configuration has no interval, so none is shown.
    // (One list: one run is no more than the paper's ten.)
    let v = verdicts(&summary);
    assert_eq!(v.len(), 15, "{summary}");
    assert!(v.iter().all(|x| x == "not shown" || x == "holds by construction"), "{v:?}");
    assert!(summary.contains("eventually working") && summary.contains("station hears what reaches it"), "{summary}");
    assert!(!summary.contains("Where ten runs cannot decide"), "{summary}");
    let first_record: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(out.join("runs.jsonl")).expect("jsonl").lines().next().unwrap_or("{}"),
    )
    .expect("json");
    assert_eq!(first_record["mode"], "multi-process");

    // The same parameters again: nothing to run, nothing appended.
    let again = run(&["--runs", "1"]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(stderr(&again).contains("0 of 13 runs to do"), "{}", stderr(&again));
    assert_eq!(lines(&out.join("runs.jsonl")), 13);

    // Other parameters in the same directory are refused...
    let other = run(&["--runs", "2"]);
    assert_eq!(other.status.code(), Some(2), "{}", stderr(&other));
    assert!(stderr(&other).contains("different parameters"), "{}", stderr(&other));
    assert_eq!(lines(&out.join("runs.jsonl")), 13, "and nothing is lost");
}

#[test]
fn a_torn_last_line_is_dropped_and_that_run_done_again() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("paper");
    let run = || output(chapar().args(["experiment", "paper", "--runs", "1", "--ticks", "200", "--out"]).arg(&out));
    assert!(run().status.success());
    let path = out.join("runs.jsonl");
    let text = std::fs::read_to_string(&path).expect("jsonl");
    // Cut the last record in half, as a crash while writing would.
    let cut = text.trim_end().rfind('\n').map_or(0, |i| i + 1) + 40;
    std::fs::write(&path, &text[..cut]).expect("write");
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 of 13 runs to do"), "{}", stderr(&o));
    assert_eq!(lines(&path), 13);
    assert!(
        std::fs::read_to_string(&path)
            .expect("jsonl")
            .lines()
            .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
    );
}

#[test]
fn sweep_files_cross_scenarios_methods_and_variants() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let sweep = dir.path().join("radio.toml");
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    std::fs::write(
        &sweep,
        format!(
            "name = \"radio\"\nruns = 2\nticks = 200\nscenarios = [{scenario:?}]\nmethods = [\"static\", \"centralized\"]\n\
             [[variants]]\nlabel = \"short\"\nset = {{ \"radio.worker_range_m\" = 0.45 }}\n\
             [[variants]]\nlabel = \"long\"\nset = {{ \"radio.worker_range_m\" = 1.0 }}\n"
        ),
    )
    .expect("write");
    let out = dir.path().join("out");
    let o = output(chapar().arg("experiment").arg(&sweep).arg("--out").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("8 of 8 runs to do"), "{}", stderr(&o));
    assert_eq!(lines(&out.join("radio.csv")), 1 + 8);
    let short = std::fs::read_to_string(out.join("scenarios/exp2-3g3b_short.toml")).expect("variant written");
    assert!(short.contains("worker_range_m = 0.45"), "{short}");
    assert!(out.join("absorption.png").is_file() && out.join("summary.md").is_file());

    // A variant that breaks the scenario is refused with the scenario's own error.
    std::fs::write(&sweep, format!("name = \"bad\"\nscenarios = [{scenario:?}]\nmethods = [\"static\"]\n[[variants]]\nlabel = \"x\"\nset = {{ \"radio.worker_range_m\" = -1.0 }}\n")).expect("write");
    let o = output(chapar().arg("experiment").arg(&sweep).arg("--out").arg(dir.path().join("bad")));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("radio.worker_range_m"), "{}", stderr(&o));
}

#[test]
fn the_scale_experiment_runs_every_size_and_method() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("scale");
    let o = output(
        chapar().args(["experiment", "scale", "--sizes", "4,8", "--runs", "1", "--ticks", "150", "--out"]).arg(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("8 of 8 runs to do"), "{}", stderr(&o));
    assert_eq!(lines(&out.join("scale.csv")), 1 + 8);
    for fig in ["scale-absorption", "scale-coverage", "scale-ticks"] {
        assert!(out.join(format!("{fig}.png")).is_file() && out.join(format!("{fig}.svg")).is_file(), "{fig}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    assert_eq!(verdicts(&summary).len(), 2, "both halves of F4: {summary}");
    let big = std::fs::read_to_string(out.join("scenarios/scale-8.toml")).expect("scaled scenario");
    assert!(big.contains("count = 8"), "{big}");
}

#[test]
fn the_ablation_runs_every_registered_method_and_shows_no_paper_value_for_ours() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("ablation");
    let o = output(
        chapar().args(["experiment", "ablation", "--runs", "2", "--ticks", "400", "--in-process", "--out"]).arg(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Every method at the defaults, and the paper's four with each of our four additions and
    // with all of them.
    let n = chapar_core::Method::all().count() + 5 * 4;
    assert!(stderr(&o).contains(&format!("{0} of {0} runs to do", 2 * n)), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    for m in chapar_core::Method::all() {
        let row = summary.lines().find(|l| l.starts_with(&format!("| {} {} |", m.number(), m.name())));
        let row = row.unwrap_or_else(|| panic!("a row for {m}: {summary}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let paper = m.paper().map_or("—".to_string(), |p| p.absorption_pct.to_string());
        assert_eq!(cells[5], paper, "{m}'s paper column: {row}");
    }
    assert!(summary.contains("| absorption %, pooled |") && summary.contains("static - nearest-needed"), "{summary}");
    for addition in ["claims", "smaller-hops", "station-flood", "unlimited-couriers", "ours"] {
        assert!(summary.lines().any(|l| l.starts_with(&format!("| {addition} |"))), "{addition}: {summary}");
    }
    assert!(out.join("ablation.png").is_file() && out.join("ablation.svg").is_file());
}

#[test]
fn the_sensitivity_study_varies_each_value_and_judges_the_papers_order_at_each_level() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("sens");
    let o = output(
        chapar()
            .args(["experiment", "sensitivity", "--runs", "2", "--ticks", "300", "--in-process", "--out"])
            .arg(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // One default configuration and every other level of the thirteen values, each for 4 methods.
    assert!(stderr(&o).contains("264 of 264 runs to do"), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    for knob in [
        "run_ticks",
        "worker_range_m",
        "flood_period_ticks",
        "courier_speed_mps",
        "courier_battery_ticks",
        "work_ticks",
        "chain_range_m",
        "chain_spacing_m",
        "central_omniscient",
        "station_sends",
        "station_flood_period_ticks",
        "hop_category_width",
        "decision_attempts",
    ] {
        assert!(summary.contains(&format!("### {knob}")), "{knob}: {summary}");
    }
    // A verdict on the paper's order in every row of every table (45 levels).
    let rows = summary
        .lines()
        .filter(|l| l.ends_with("| holds |") || l.ends_with("| does not hold |") || l.ends_with("| not shown |"))
        .count();
    assert_eq!(rows, 45, "{summary}");
    assert!(out.join("sensitivity.png").is_file() && out.join("sensitivity.svg").is_file());
    // The variants really differ where they should.
    let variant =
        |name: &str| std::fs::read_to_string(out.join(format!("scenarios/exp2-3g3b_{name}.toml"))).expect("variant");
    assert!(variant("worker_range_m_0.75").contains("worker_range_m = 0.75"));
    // Method 3's three stations, not method 4's.
    let range = variant("chain_range_m_1.0");
    assert_eq!(range.matches("range_m = 1.0").count(), 3, "{range}");
    assert!(range.contains("range_m = 2.2"), "{range}");
    let spacing = variant("chain_spacing_m_0.6");
    for x in ["[0.9", "[1.5", "[2.1"] {
        assert!(spacing.contains(&format!("center_m = {x}")), "{x}: {spacing}");
    }
    assert!(variant("central_omniscient_false").contains("omniscient = false"));
    assert!(variant("station_sends_on_change").contains("station_sends = \"on_change\""));
    assert!(variant("courier_battery_ticks_unlimited").contains("battery_ticks = \"unlimited\""));
}

#[test]
fn the_example_sweep_of_the_docs_runs() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("example");
    let o = output(
        chapar()
            .args(["experiment"])
            .arg(repo("scenarios/sweeps/example-sweep.toml"))
            .args(["--runs", "1", "--ticks", "300", "--out"])
            .arg(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // 3 variants x 2 methods, one run each, every one with robot 4 failed at the threshold.
    assert!(stderr(&o).contains("6 of 6 runs to do"), "{}", stderr(&o));
    let runs = std::fs::read_to_string(out.join("runs.jsonl")).expect("jsonl");
    assert_eq!(runs.lines().count(), 6);
    for line in runs.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("json");
        assert_eq!(v["faults"][0]["target"], "worker:4", "{}", v["env"]);
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    assert!(summary.contains("exp2-3g3b+long-radio") && summary.contains("exp2-3g3b+lossy"), "{summary}");
    assert!(out.join("example-sweep.csv").is_file() && out.join("absorption.png").is_file());
}

#[test]
fn experiments_refuse_names_they_do_not_know_and_kills_that_hit_nobody() {
    let dir = tempfile::tempdir().expect("tempdir");
    let o = output(chapar().args(["experiment", "papers", "--out"]).arg(dir.path().join("x")));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("paper, robustness, scale, sensitivity"), "{}", stderr(&o));
    assert!(!dir.path().join("x").exists(), "nothing written for a typo");
    // The robustness study fails workers at tick 250: a 200-tick run has no tick 250.
    let o = output(
        chapar()
            .args(["experiment", "robustness", "--ticks", "200", "--in-process", "--out"])
            .arg(dir.path().join("r")),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("past the run's end"), "{}", stderr(&o));
}
