//! End-to-end runs of the four methods on the paper's experiment-2 scenario: the result JSON
//! must hold together.

use serde_json::Value;

use crate::util::{chapar, output, repo, stderr, stdout};

fn run(method: &str, extra: &[&str]) -> Value {
    let o = output(
        chapar()
            .arg("run")
            .arg(repo("scenarios/paper/exp2-3g3b.toml"))
            .args(["--in-process", "--json", "--method", method, "--seed", "3"])
            .args(extra),
    );
    assert!(o.status.success(), "{method}: {}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 1, "exactly one JSON object: {out}");
    serde_json::from_str(out.trim()).expect("valid JSON")
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not an unsigned integer: {v}"))
}

#[test]
fn every_method_yields_a_consistent_result() {
    for method in chapar_core::Method::all().map(|m| m.name()) {
        let r = run(method, &[]);
        assert_eq!(r["method"], method);
        assert_eq!(r["mode"], "in-process");
        assert_eq!(u(&r["ticks"]), 1000);
        assert_eq!(u(&r["threshold_tick"]), 250);
        let b = &r["before_threshold"];
        let a = &r["after_threshold"];
        let robots = r["robots"].as_array().expect("robots");
        let workers: Vec<&Value> = robots.iter().filter(|x| x["role"] == "worker").collect();
        let couriers = robots.iter().filter(|x| x["role"] == "courier").count();
        assert_eq!(workers.len(), 10);
        assert_eq!(couriers, if method.ends_with("centralized") { 3 } else { 0 }, "{method}");
        let outcome = |o: &str| workers.iter().filter(|w| w["outcome"] == o).count() as u64;
        assert_eq!(outcome("found_before_threshold"), u(&b["successful"]), "{method}");
        assert_eq!(outcome("absorbed"), u(&a["absorbed"]), "{method}");
        assert_eq!(u(&b["successful"]) + u(&a["unsuccessful"]), 10, "{method}: no failures here");
        assert!(u(&a["absorbed"]) <= u(&a["unsuccessful"]));
        assert!(u(&b["deployed_in_green"]) <= u(&b["successful"]));
        if u(&a["unsuccessful"]) > 0 {
            let pct = a["absorption_pct"].as_f64().expect("pct");
            let expect = 100.0 * u(&a["absorbed"]) as f64 / u(&a["unsuccessful"]) as f64;
            assert!((pct - expect).abs() < 1e-9);
        }
        let spots = r["spots"].as_array().expect("spots");
        assert_eq!(spots.len(), 6);
        let saturation = u(&r["coverage"]["saturation_events"]);
        let mut deployed = 0;
        for s in spots {
            assert!(u(&s["deployed_at_end"]) <= u(&s["capacity"]) + saturation, "{method}: {s}");
            assert!(u(&s["max_deployed"]) >= u(&s["deployed_at_end"]));
            deployed += u(&s["deployed_at_end"]);
            if let Some(t) = s["first_found_tick"].as_u64() {
                assert!(t < 1000);
            }
        }
        let green_found = spots
            .iter()
            .filter(|s| s["color"] == "green" && s["first_found_tick"].as_u64().is_some_and(|t| t < 250))
            .count();
        assert_eq!(green_found as u64, u(&b["green_spots_found"]));
        let in_spots = workers.iter().filter(|w| !w["spot"].is_null()).count() as u64;
        assert_eq!(in_spots, deployed, "{method}: robots in spots = sum of deployed");
        assert!(u(&r["radio"]["deliveries"]) > 0, "{method}: tables travelled");
        assert_eq!(r["faults"].as_array().map(Vec::len), Some(0));
        assert!(r["perf"]["ticks_per_s"].as_f64().is_some_and(|t| t > 0.0));
    }
}

#[test]
fn a_planned_failure_shows_in_the_result() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("fault.toml");
    let text = std::fs::read_to_string(repo("scenarios/paper/exp2-3g3b.toml")).expect("read");
    std::fs::write(&path, format!("{text}\n[[faults]]\ntarget = \"worker:2\"\ntick = 100\n")).expect("write");
    let o = output(chapar().arg("run").arg(&path).args(["--in-process", "--json", "--ticks", "300"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let faults = r["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 1);
    assert_eq!(faults[0]["target"], "worker:2");
    assert_eq!(u(&faults[0]["tick"]), 100);
    let robot2 = r["robots"]
        .as_array()
        .expect("robots")
        .iter()
        .find(|x| x["id"] == 2 && x["role"] == "worker")
        .cloned()
        .expect("robot 2");
    assert_eq!(robot2["alive"], false);
    assert_eq!(robot2["outcome"], "failed");
}
