//! The multi-process runtime: real world-server, robot-agent and chapar-station processes over
//! iceoryx2. Serialized (see `util::serial`).

use std::time::Duration;

use serde_json::Value;

use crate::util::{
    chapar, kill9, leftovers, output, processes_with, repo, robot_process, run_id, serial, spawn_paper_run, stderr,
    stdout, wait_for,
};

fn without_mode_and_perf(text: &str) -> Value {
    let mut v: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    let o = v.as_object_mut().expect("object");
    o.remove("mode");
    o.remove("perf");
    v
}

#[test]
fn multi_process_equals_in_process_for_every_method() {
    let _serial = serial();
    for method in chapar_core::Method::all().map(|m| m.name()) {
        // Past the threshold (250): every method's decisions are in the comparison.
        let args = ["--json", "--method", method, "--ticks", "320", "--seed", "11"];
        let scenario = repo("scenarios/paper/exp2-3g3b.toml");
        let mp = output(chapar().arg("run").arg(&scenario).args(args));
        assert!(mp.status.success(), "{method}: {}", stderr(&mp));
        let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
        assert!(ip.status.success(), "{method}: {}", stderr(&ip));
        let mp_json: Value = serde_json::from_str(stdout(&mp).trim()).expect("json");
        assert_eq!(mp_json["mode"], "multi-process");
        assert_eq!(without_mode_and_perf(&stdout(&mp)), without_mode_and_perf(&stdout(&ip)), "{method}");
        // The wake page brought the answers: a tick whose answers did not wake the world waits
        // 20 ms and checks who is alive. A broken wake-up makes that every tick; a loaded
        // machine may make it a few.
        let quiet = mp_json["perf"]["quiet_waits"].as_u64().expect("quiet_waits");
        assert!(quiet < 32, "{method}: {quiet} waits for answers timed out in 321 ticks");
    }
}

#[test]
fn agents_woken_by_events_beside_agents_woken_by_the_page_give_the_in_process_result() {
    // An external controller that knows only the iceoryx2 events (docs/protocol.md, "Waking")
    // is served beside ours: the world notifies and hears the events too.
    let _serial = serial();
    let args = ["--json", "--method", "decentralized", "--ticks", "320", "--seed", "5"];
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let hooks = ["worker:1=events-only", "courier:2=events-only", "station:1=events-only"];
    let mp = output(chapar().arg("run").arg(&scenario).args(args).args(hooks.iter().flat_map(|h| ["--hook", h])));
    assert!(mp.status.success(), "{}", stderr(&mp));
    let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
    assert!(ip.status.success(), "{}", stderr(&ip));
    assert_eq!(without_mode_and_perf(&stdout(&mp)), without_mode_and_perf(&stdout(&ip)));
    let mp_json: Value = serde_json::from_str(stdout(&mp).trim()).expect("json");
    let quiet = mp_json["perf"]["quiet_waits"].as_u64().expect("quiet_waits");
    assert!(quiet < 32, "{quiet} waits for answers timed out in 321 ticks");
}

const RADIO: &str = r#"
name = "radio"
[framework]
seed = 4
run_ticks = 400
[arena]
width_m = 1.2
height_m = 1.2
[[spots]]
center_m = [0.6, 0.6]
size_m = 0.4
color = "green"
[workers]
count = 3
[radio]
worker_range_m = RANGE
flood_period_ticks = 1
"#;

fn radio_run(range: &str) -> Value {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("radio.toml");
    std::fs::write(&path, RADIO.replace("RANGE", range)).expect("write");
    let o = output(chapar().arg("run").arg(&path).arg("--json"));
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(stdout(&o).trim()).expect("json")
}

#[test]
fn robots_out_of_range_never_hear_each_other_in_range_they_do() {
    let _serial = serial();
    // 1 cm is less than two body radii: no two robots are ever within range.
    let far = radio_run("0.01");
    assert!(far["radio"]["broadcasts"].as_u64().unwrap_or(0) > 0, "tables were flooded: {}", far["radio"]);
    assert_eq!(far["radio"]["deliveries"], 0);
    // 3 m covers the whole 1.2 m arena.
    let near = radio_run("3.0");
    assert!(near["radio"]["deliveries"].as_u64().unwrap_or(0) > 0, "{}", near["radio"]);
}

#[test]
fn a_run_leaves_no_process_and_no_file_behind() {
    let _serial = serial();
    let run = run_id("clean");
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args([
        "--json",
        "--method",
        "centralized",
        "--ticks",
        "50",
        "--run-id",
        &run,
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(processes_with(&run).is_empty(), "left running: {:?}", processes_with(&run));
    assert!(leftovers(&run).is_empty(), "left on disk: {:?}", leftovers(&run));
}

#[test]
fn sigkill_of_a_robot_agent_does_not_stall_the_world() {
    let _serial = serial();
    let run = run_id("kill");
    let child = spawn_paper_run(&["--json", "--method", "static", "--ticks", "4000", "--run-id", &run]);
    let victim = || robot_process(&run, 3);
    assert!(wait_for(Duration::from_secs(20), || victim().is_some()), "robot 3 never started");
    std::thread::sleep(Duration::from_millis(600));
    let (pid, _) = victim().expect("robot 3 runs");
    kill9(pid);
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    assert_eq!(r["ticks"], 4000, "the run went on to the end");
    let faults = r["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0]["target"], "worker:3");
    assert_eq!(faults[0]["planned"], false);
    let robot3 = &r["robots"][2];
    assert_eq!((robot3["id"].as_u64(), robot3["alive"].as_bool()), (Some(3), Some(false)));
    assert!(processes_with(&run).is_empty());
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn killing_the_world_server_makes_every_agent_exit() {
    let _serial = serial();
    let run = run_id("world");
    let child = spawn_paper_run(&["--json", "--method", "decentralized", "--ticks", "100000", "--run-id", &run]);
    let world = || processes_with(&run).into_iter().find(|(_, c)| c.contains("world-server"));
    let agents = || {
        processes_with(&run)
            .into_iter()
            .filter(|(_, c)| c.contains("robot-agent") || c.contains("chapar-station"))
            .count()
    };
    assert!(wait_for(Duration::from_secs(20), || agents() == 16), "all 16 agents start");
    std::thread::sleep(Duration::from_millis(300));
    let (pid, _) = world().expect("world-server runs");
    let killed = std::time::Instant::now();
    kill9(pid);
    assert!(
        wait_for(Duration::from_millis(1000), || agents() == 0),
        "agents still running 1 s after the world died: {:?}",
        processes_with(&run)
    );
    eprintln!("every agent gone {:?} after the world-server was killed", killed.elapsed());
    let o = child.wait_with_output().expect("chapar finishes");
    assert_eq!(o.status.code(), Some(1), "a dead world is a runtime failure");
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn bench_yields_a_row_per_mode() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let stem = dir.path().join("cost");
    let child = chapar()
        .args(["bench", "--robots", "4", "--ticks", "200", "--json", "--figure"])
        .arg(&stem)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("chapar starts");
    let bare = format!("bare{}", child.id());
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let png = image::open(stem.with_extension("png")).expect("the figure is a PNG");
    assert!(png.width() > 100 && png.height() > 100);
    assert!(std::fs::metadata(stem.with_extension("svg")).is_ok_and(|m| m.len() > 0));
    let rows: Vec<Value> = stdout(&o).lines().map(|l| serde_json::from_str(l).expect("a JSON row")).collect();
    let modes: Vec<&str> = rows.iter().filter_map(|r| r["mode"].as_str()).collect();
    assert_eq!(modes, vec!["multi-process", "in-process", "floor", "barrier", "ports"]);
    // The barrier and the ports have as many processes as the run has agents, and leave none
    // behind, nor a page or an iceoryx2 file (the ports' run is `bare` and the bench's pid).
    assert_eq!(rows[3]["agents"], rows[0]["agents"]);
    assert_eq!(rows[4]["agents"], rows[0]["agents"]);
    assert!(processes_with("barrier-member").is_empty(), "{:?}", processes_with("barrier-member"));
    let pages: Vec<_> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("chapar-barrier-"))
        .collect();
    assert!(pages.is_empty(), "{pages:?}");
    assert!(leftovers(&bare).is_empty(), "{:?}", leftovers(&bare));
    for r in &rows {
        assert_eq!(r["ticks"], 200, "{r}");
        assert_eq!(r["workers"], 4);
        for k in ["ticks_per_s", "tick_p50_us", "tick_p99_us"] {
            assert!(r[k].as_f64().is_some_and(|v| v > 0.0), "{k} in {r}");
        }
        assert!(r["tick_p99_us"].as_f64() >= r["tick_p50_us"].as_f64());
    }
    for r in rows.iter().filter(|r| !["in-process", "barrier", "ports"].contains(&r["mode"].as_str().unwrap_or(""))) {
        assert!(r["agent_pss_mb"].as_f64().is_some_and(|v| v > 0.0), "memory sampled: {r}");
        // The run's shared memory: the wake page and iceoryx2's files, a few MB for a handful
        // of agents (the sparse frame segment counts what it holds, not its size).
        assert!(r["shm_mb"].as_f64().is_some_and(|v| v > 0.0 && v < 64.0), "shared memory sampled: {r}");
        assert!(r["startup_s"].as_f64().is_some_and(|v| v > 0.0));
    }
    // A world-server's rows say where its tick went. The link's parts are each there and
    // together within the mean tick: the world's step is what is left, not cut at zero, so a
    // part that counted more than the ticks hold (or the sleeps counted as reading too) would
    // make it negative; and the world sleeps for its answers at least sometimes.
    for r in &rows {
        let mode = r["mode"].as_str().unwrap_or("");
        let split = &r["split"];
        if !["multi-process", "floor"].contains(&mode) {
            assert!(split.is_null(), "{r}");
            continue;
        }
        let part = |k: &str| split[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
        for k in ["tick_us", "frame_us", "wake_us", "reading_us", "asleep_us"] {
            assert!(part(k) > 0.0, "{k} in {r}");
        }
        assert!(part("world_us") >= 0.0, "the link's parts add up to more than the tick: {r}");
    }
}

/// A small, fast scenario for real-time runs: 20 ms ticks.
const FAST: &str = r#"
name = "fast"
[framework]
seed = 2
control_period_ms = 20.0
run_ticks = 120
[arena]
width_m = 2.0
height_m = 2.0
[[spots]]
center_m = [1.6, 1.6]
size_m = 0.3
color = "green"
[workers]
count = 4
foraging_threshold_ticks = 1000
"#;

#[test]
fn realtime_keeps_a_late_agents_last_command_and_says_so_in_the_mode() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("fast.toml");
    std::fs::write(&path, FAST).expect("write");
    let rec = dir.path().join("rt.mcap");
    let run = run_id("rt");
    // Worker 3 stops itself at tick 30: from then on it is late every tick (alive, silent).
    let o = output(
        chapar()
            .arg("run")
            .arg(&path)
            .args(["--json", "--mode", "realtime", "--run-id", &run, "--hook", "worker:3=stop-at=30"])
            .args(["--reply-deadline-ms", "500", "--record"])
            .arg(&rec),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    assert_eq!(r["mode"], "multi-process-realtime");
    assert_eq!(r["ticks"], 120);
    assert_eq!(r["robots"][2]["alive"], true, "late is not dead: {}", r["faults"]);
    // It keeps its last command: the same wheel speeds move it on every tick (a straight leg
    // or a turn of the random walk), and its announced state stays as it was.
    let recording = chapar_view::Recording::read(&rec).expect("recording");
    let pose = |t: usize| {
        let a = &recording.ticks[t].agents[2];
        (a.x, a.y, a.heading, a.status)
    };
    let (x0, y0, h0, s0) = pose(40);
    let (x1, y1, h1, s1) = pose(100);
    assert!((x1 - x0).abs() + (y1 - y0).abs() + (h1 - h0).abs() > 1e-3, "it moved on its last command");
    assert_eq!(s0, s1, "and said nothing new");
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn lost_and_occluded_messages_are_counted_alike_in_both_runtimes() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("lossy.toml");
    let text = std::fs::read_to_string(repo("scenarios/paper/exp2-3g3b.toml"))
        .expect("paper scenario")
        .replace("occlusion = false", "occlusion = true")
        .replace("loss_probability = 0.0", "loss_probability = 0.2");
    std::fs::write(&path, text).expect("write");
    let args = ["--json", "--method", "decentralized", "--ticks", "200", "--seed", "3"];
    let mp = output(chapar().arg("run").arg(&path).args(args));
    assert!(mp.status.success(), "{}", stderr(&mp));
    let ip = output(chapar().arg("run").arg(&path).args(args).arg("--in-process"));
    assert!(ip.status.success(), "{}", stderr(&ip));
    let radio: Value = serde_json::from_str::<Value>(stdout(&mp).trim()).expect("json")["radio"].clone();
    assert!(radio["lost"].as_u64().unwrap_or(0) > 0 && radio["occluded"].as_u64().unwrap_or(0) > 0, "{radio}");
    let lost = radio["lost"].as_f64().unwrap_or(0.0);
    let heard = radio["deliveries"].as_f64().unwrap_or(0.0);
    let rate = lost / (lost + heard);
    assert!((0.15..0.25).contains(&rate), "lost {rate:.3} of the receptions in range and in sight (p = 0.2)");
    assert_eq!(without_mode_and_perf(&stdout(&mp)), without_mode_and_perf(&stdout(&ip)), "the same draws");
}
