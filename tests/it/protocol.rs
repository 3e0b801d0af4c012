//! Controllers written outside chapar (`docs/protocol.md`): a scenario names the program of a
//! role, the launcher starts it for every agent of the role, and it runs over the documented
//! protocol next to ours; an agent of another protocol version is refused.

use serde_json::Value;

use crate::util::{chapar, output, repo, serial, stderr, stdout};

/// The example agent `examples/wanderer.rs`, which `cargo test` (and nextest) build with the
/// tests, next to the binaries.
fn example(name: &str) -> std::path::PathBuf {
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_chapar"));
    let path = bin.parent().map(|d| d.join("examples").join(name)).expect("a directory");
    assert!(path.is_file(), "{} not built (cargo build --examples)", path.display());
    path
}

/// Experiment 2's scenario with its workers' controller named: `controller` as written.
fn scenario_with(dir: &std::path::Path, controller: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("scenarios/paper/exp2-3g3b.toml")).expect("scenario");
    let text = text.replacen("[workers]\n", &format!("[workers]\ncontroller = {controller:?}\n"), 1);
    assert!(text.contains("controller ="), "the scenario has a [workers] table");
    let path = dir.join("theirs.toml");
    std::fs::write(&path, text).expect("write");
    path
}

/// Trips workers started to a spot chosen from their table.
fn spot_trips(r: &Value) -> u64 {
    r["trips"]["to_spot"]["started"].as_u64().expect("trips.to_spot.started")
}

#[test]
fn a_rust_controller_of_the_users_runs_every_worker_next_to_our_couriers_and_stations() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    // Relative to the scenario file: copy the example beside it.
    std::fs::copy(example("wanderer"), dir.path().join("wanderer")).expect("copy");
    let sc = scenario_with(dir.path(), "wanderer");
    let args = ["--method", "decentralized", "--ticks", "400", "--seed", "2", "--json"];
    let o = output(chapar().arg("run").arg(&sc).args(args));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON result");
    assert_eq!(r["mode"], "multi-process");
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(robots.iter().filter(|x| x["role"] == "worker").count(), 10);
    assert_eq!(robots.iter().filter(|x| x["role"] == "courier").count(), 3);
    assert!(r["faults"].as_array().is_some_and(Vec::is_empty), "nobody failed: {}", r["faults"]);
    // The wanderers never decide (no trips, whatever the threshold), but they work: the world
    // counts them in spots of their colour.
    let spots = r["spots"].as_array().expect("spots");
    let worked: u64 = spots.iter().filter_map(|s| s["max_deployed"].as_u64()).sum();
    assert!(worked >= 1, "some wanderer worked: {spots:?}");
    assert_eq!(spot_trips(&r), 0, "wanderers never decide");
    // Ours, on the same scenario, do decide after the threshold (250): the programs differ.
    let ours = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args(args));
    assert!(ours.status.success(), "{}", stderr(&ours));
    let ours: Value = serde_json::from_str(stdout(&ours).trim()).expect("json");
    assert!(spot_trips(&ours) > 0, "ours travel to chosen spots: {}", ours["trips"]);
}

#[test]
fn a_controller_that_does_not_exist_or_a_run_in_process_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sc = scenario_with(dir.path(), "no-such-agent");
    let o = output(chapar().arg("validate").arg(&sc));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("workers.controller") && stderr(&o).contains("no such program"), "{}", stderr(&o));
    let sc = scenario_with(dir.path(), &example("wanderer").display().to_string());
    let o = output(chapar().arg("run").arg(&sc).args(["--in-process", "--ticks", "10"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("drop --in-process"), "{}", stderr(&o));
}

/// A controller that is not executable is refused by the scenario's check (file, field, reason);
/// one that is executable but not a program gets as far as the run: the world is up when the
/// first worker fails to start, and the run ends with exit 2, its world-server stopped and
/// waited for and its files removed by the time `chapar` exits (not some time after).
#[test]
fn a_controller_that_cannot_be_started_ends_the_run_with_exit_2_and_leaves_nothing() {
    use std::os::unix::fs::PermissionsExt;
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let program = dir.path().join("not-a-program");
    std::fs::write(&program, [0u8, 1, 2, 3]).expect("write");
    std::fs::set_permissions(&program, std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let sc = scenario_with(dir.path(), "not-a-program");
    let o = output(chapar().arg("validate").arg(&sc));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("workers.controller") && stderr(&o).contains("not executable"), "{}", stderr(&o));

    std::fs::set_permissions(&program, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let run = crate::util::run_id("noexec");
    let o = output(chapar().arg("run").arg(&sc).args(["--ticks", "50", "--run-id", &run]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot start worker:1's controller"), "{}", stderr(&o));
    assert_eq!(crate::util::leftovers(&run), Vec::<std::path::PathBuf>::new(), "files left at exit");
    assert_eq!(crate::util::processes_with(&run), Vec::new(), "processes left at exit");
}

#[test]
fn an_agent_of_another_protocol_version_is_refused_not_misread() {
    let _serial = serial();
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let o = output(chapar().arg("run").arg(&scenario).args([
        "--method",
        "static",
        "--ticks",
        "50",
        "--hook",
        "worker:4=hello-version=1",
    ]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let want = format!("worker:4 speaks chapar protocol 1; this world speaks {}", chapar_bus::frame::PROTOCOL_VERSION);
    assert!(stderr(&o).contains(&want), "{}", stderr(&o));
}

/// A Python with the `iceoryx2` package: `CHAPAR_PYTHON`, else the virtual environment
/// `./test.sh` makes (`target/pyenv`).
fn python() -> Option<std::path::PathBuf> {
    let p = std::env::var_os("CHAPAR_PYTHON")
        .map(std::path::PathBuf::from)
        .or_else(|| Some(repo("target/pyenv/bin/python")).filter(|p| p.is_file()))?;
    let ok = std::process::Command::new(&p).args(["-c", "import iceoryx2"]).output().ok()?.status.success();
    ok.then_some(p)
}

/// The protocol is language-neutral: `examples/python/worker.py` (iceoryx2 from PyPI) drives
/// every worker of experiment 2's scenario next to our couriers and stations. `.ci/run` sets
/// CHAPAR_PYTHON_TEST=1, which makes a missing Python package a failure instead of a skip.
#[test]
fn a_python_controller_drives_every_worker_next_to_rust_agents() {
    let Some(py) = python() else {
        assert!(
            std::env::var_os("CHAPAR_PYTHON_TEST").is_none(),
            "CHAPAR_PYTHON_TEST is set but no Python has iceoryx2"
        );
        eprintln!("skipped: no Python with iceoryx2 (./test.sh makes target/pyenv; or set CHAPAR_PYTHON)");
        return;
    };
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let wrapper = dir.path().join("pyworker");
    let script = repo("examples/python/worker.py");
    std::fs::write(&wrapper, format!("#!/bin/sh\nexec {:?} {:?} \"$@\"\n", py, script)).expect("write");
    std::fs::set_permissions(&wrapper, std::os::unix::fs::PermissionsExt::from_mode(0o755)).expect("chmod");
    let sc = scenario_with(dir.path(), "pyworker");
    let o = output(chapar().arg("run").arg(&sc).args([
        "--method",
        "decentralized",
        "--ticks",
        "400",
        "--seed",
        "2",
        "--json",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON result");
    assert_eq!(r["ticks"], 400);
    assert!(r["faults"].as_array().is_some_and(Vec::is_empty), "no Python worker failed: {}", r["faults"]);
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(robots.iter().filter(|x| x["role"] == "worker").count(), 10);
    assert_eq!(robots.iter().filter(|x| x["role"] == "courier").count(), 3);
    let worked: u64 = r["spots"].as_array().expect("spots").iter().filter_map(|s| s["max_deployed"].as_u64()).sum();
    assert!(worked >= 1, "some Python worker deployed: {}", r["spots"]);
    assert_eq!(spot_trips(&r), 0, "the Python workers never decide: they are not ours");
    assert!(crate::util::processes_with("worker.py").is_empty(), "every Python worker left");
}
