//! Agents on another host (`docs/hosts.md`): a `chapar-host serve` process with an iceoryx2
//! run of its own (its own root and prefix: no shared memory crosses), joined to the world's
//! machine only by zenoh over TCP on 127.0.0.1. Serialized (see `util::serial`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::util::{chapar, kill9, leftovers, output, processes_with, repo, run_id, serial, stderr, stdout, wait_for};

/// A binary built beside `chapar`.
fn sibling(name: &str) -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_chapar")).with_file_name(name)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// A host: `chapar-host serve` on a port of 127.0.0.1, with the credentials of `dir`.
struct HostProcess {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
    endpoint: String,
}

impl HostProcess {
    fn start(dir: &Path, name: &str) -> HostProcess {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let mut child = Command::new(sibling("chapar-host"))
            .args(["serve", "--name", name, "--listen", &endpoint, "--credentials"])
            .arg(dir.join("run.secret"))
            .stdout(Stdio::piped())
            .spawn()
            .expect("chapar-host starts");
        let out: ChildStdout = child.stdout.take().expect("stdout");
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let host = HostProcess { child, lines, endpoint };
        let first = host.lines.recv_timeout(Duration::from_secs(20)).expect("the host says it listens");
        assert!(first.starts_with("listening"), "{first}");
        host
    }

    /// Lines the host printed since the last call.
    fn said(&self) -> Vec<String> {
        self.lines.try_iter().collect()
    }

    fn pid(&self) -> i32 {
        self.child.id() as i32
    }
}

impl Drop for HostProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A directory with fresh credentials and a hosts file naming `hosts` (name, endpoint).
fn hosts_dir(hosts: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    let made = output(Command::new(sibling("chapar-host")).arg("credentials").arg(dir.path().join("run.secret")));
    assert!(made.status.success(), "{}", stderr(&made));
    write_hosts(dir.path(), hosts);
    dir
}

fn write_hosts(dir: &Path, hosts: &[(&str, &str)]) {
    let mut text = "credentials = \"run.secret\"\nplacement = \"round-robin\"\n".to_string();
    for (name, endpoint) in hosts {
        text.push_str(&format!("[[host]]\nname = \"{name}\"\nendpoint = \"{endpoint}\"\n"));
    }
    std::fs::write(dir.join("hosts.toml"), text).expect("hosts file");
}

fn without_mode_and_perf(text: &str) -> Value {
    let mut v: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    let o = v.as_object_mut().expect("object");
    o.remove("mode");
    o.remove("perf");
    v
}

/// The agents of the paper's experiment-2 scenario that the round robin puts on the host (odd
/// indices: the world's host first).
fn remote_agents(method: &str) -> Vec<String> {
    let sc = chapar_core::Scenario::load(&repo("scenarios/paper/exp2-3g3b.toml")).expect("scenario");
    let m: chapar_core::Method = method.parse().expect("method");
    sc.agent_list(m).iter().enumerate().filter(|(i, _)| i % 2 == 1).map(|(_, a)| a.to_string()).collect()
}

/// The line a host prints when it has started its share of a run.
fn serving_line(said: &[String]) -> Option<&String> {
    said.iter().find(|l| l.starts_with("serving "))
}

/// Start `chapar run` of the paper's experiment-2 scenario in the background with `args` and
/// `--hosts hosts` (stdout and stderr captured), and wait until `host` says it serves the run.
fn start_hosted_run(host: &HostProcess, hosts: &Path, args: &[&str]) -> Child {
    let child = chapar()
        .arg("run")
        .arg(repo("scenarios/paper/exp2-3g3b.toml"))
        .args(args)
        .arg("--hosts")
        .arg(hosts)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chapar starts");
    let mut said = Vec::new();
    assert!(
        wait_for(Duration::from_secs(30), || {
            said.extend(host.said());
            serving_line(&said).is_some()
        }),
        "the host serves the run"
    );
    child
}

#[test]
fn a_run_across_two_hosts_equals_in_process_for_every_method() {
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    for method in chapar_core::Method::all().map(|m| m.name()) {
        let run = run_id(&format!("mh{}", &method[..2]));
        let args = ["--json", "--method", method, "--ticks", "320", "--seed", "11"];
        let mh = output(
            chapar()
                .arg("run")
                .arg(&scenario)
                .args(args)
                .arg("--hosts")
                .arg(dir.path().join("hosts.toml"))
                .args(["--run-id", &run]),
        );
        assert!(mh.status.success(), "{method}: {}", stderr(&mh));
        let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
        assert!(ip.status.success(), "{method}: {}", stderr(&ip));
        assert_eq!(without_mode_and_perf(&stdout(&mh)), without_mode_and_perf(&stdout(&ip)), "{method}");
        let v: Value = serde_json::from_str(stdout(&mh).trim()).expect("json");
        assert_eq!(v["mode"], "multi-host", "{method}");
        // Half of the agents really ran there: the host said so, and named the run.
        let said = host.said();
        let line = serving_line(&said).unwrap_or_else(|| panic!("{method}: the host served nothing: {said:?}"));
        let want = remote_agents(method).len();
        assert!(line.contains(&run) && line.ends_with(&format!("{want} agents")), "{method}: {line}");
        assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
        assert!(wait_for(Duration::from_secs(5), || host_agents().is_empty()), "{method}: {:?}", host_agents());
        assert!(wait_for(Duration::from_secs(5), || host_files().is_empty()), "{method}: {:?}", host_files());
    }
    // The host is still there.
    assert!(processes_with("chapar-host serve").iter().any(|(p, _)| *p == host.pid()), "the host stays");
}

#[test]
fn a_far_agent_that_dies_before_joining_fails_before_the_first_frame_as_a_local_one_does() {
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let far = remote_agents("static")[0].clone();
    let args = ["--json", "--method", "static", "--ticks", "100", "--seed", "2"];
    let hook = format!("{far}=exit-before-joining");
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let hosts = dir.path().join("hosts.toml");
    let mh = output(chapar().arg("run").arg(&scenario).args(args).args(["--hook", &hook]).arg("--hosts").arg(&hosts));
    assert!(mh.status.success(), "{}", stderr(&mh));
    let mp = output(chapar().arg("run").arg(&scenario).args(args).args(["--hook", &hook]));
    assert!(mp.status.success(), "{}", stderr(&mp));
    assert_eq!(without_mode_and_perf(&stdout(&mh)), without_mode_and_perf(&stdout(&mp)));
    let r: Value = serde_json::from_str(stdout(&mh).trim()).expect("json");
    let d = &r["perf"]["detections"][0];
    assert_eq!((d["target"].as_str(), d["how"].as_str()), (Some(far.as_str()), Some("before_joining")), "{d}");
}

#[test]
fn a_host_answers_only_for_its_own_agents() {
    // A second host, with the credentials, gone bad: it takes no agent (it takes stations, and
    // static has none) but claims that one of the first host's agents died and answers for it.
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    let bad_endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let text = format!(
        "credentials = \"run.secret\"\n[[host]]\nname = \"b\"\nendpoint = \"{}\"\n\
         [[host]]\nname = \"c\"\nendpoint = \"{bad_endpoint}\"\nroles = [\"station\"]\n",
        host.endpoint
    );
    std::fs::write(dir.path().join("hosts.toml"), text).expect("hosts file");
    let victim = 1; // round robin: index 1 runs on b
    let run = run_id("forged");
    let forger = Command::new(sibling("chapar-host"))
        .args(["probe", "--listen", &bad_endpoint, "--run", &run, "--host", "c", "--forge-as", "c"])
        .args(["--forge-index", &victim.to_string(), "--seconds", "8", "--credentials"])
        .arg(dir.path().join("run.secret"))
        .stdout(Stdio::piped())
        .spawn()
        .expect("the probe starts");
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let args = ["--json", "--method", "static", "--ticks", "3000", "--seed", "6"];
    let hosts = dir.path().join("hosts.toml");
    let mh = output(chapar().arg("run").arg(&scenario).args(args).args(["--run-id", &run]).arg("--hosts").arg(&hosts));
    assert!(mh.status.success(), "{}", stderr(&mh));
    let forged = forger.wait_with_output().expect("the probe ends");
    let seen: Value = serde_json::from_str(stdout(&forged).trim()).expect("the probe's JSON");
    // The bridge did connect to the bad host (its forgeries reached the bridge)...
    assert!(seen["peers"].as_u64().is_some_and(|n| n >= 1), "{seen}");
    // ...and changed nothing.
    let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
    assert_eq!(without_mode_and_perf(&stdout(&mh)), without_mode_and_perf(&stdout(&ip)));
    let r: Value = serde_json::from_str(stdout(&mh).trim()).expect("json");
    assert_eq!(r["perf"]["detections"].as_array().map(Vec::len), Some(0), "{}", r["perf"]["detections"]);
}

#[test]
fn a_host_that_is_not_there_fails_the_run_soon_naming_it() {
    let _serial = serial();
    let dir = hosts_dir(&[("nobody", &format!("tcp/127.0.0.1:{}", free_port()))]);
    let start = Instant::now();
    let o = output(
        chapar()
            .arg("run")
            .arg(repo("scenarios/paper/exp2-3g3b.toml"))
            .args(["--json", "--method", "static", "--ticks", "50"])
            .arg("--hosts")
            .arg(dir.path().join("hosts.toml")),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("host nobody"), "{}", stderr(&o));
    assert!(start.elapsed() < Duration::from_secs(30), "took {:?}", start.elapsed());
}

#[test]
fn a_remote_agent_killed_by_plan_and_the_loss_of_its_host_fail_like_local_ones() {
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let hosts = dir.path().join("hosts.toml");
    // A planned kill of an agent on the host: the same run as in process, bit for bit.
    let victim = remote_agents("static")[1].clone();
    let kill = format!("{victim}@40");
    let args = ["--json", "--method", "static", "--ticks", "120", "--seed", "3", "--kill", &kill];
    let mh = output(chapar().arg("run").arg(&scenario).args(args).arg("--hosts").arg(&hosts));
    assert!(mh.status.success(), "{}", stderr(&mh));
    let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
    assert_eq!(without_mode_and_perf(&stdout(&mh)), without_mode_and_perf(&stdout(&ip)));
    let v: Value = serde_json::from_str(stdout(&mh).trim()).expect("json");
    assert_eq!(v["faults"][0]["target"].as_str(), Some(victim.as_str()), "{}", v["faults"]);
    let _ = host.said();

    // The host disappears mid-run: every agent it had fails, within a bound, and the run ends.
    let run = run_id("hostloss");
    let args = ["--json", "--method", "static", "--ticks", "6000", "--seed", "3", "--run-id", &run];
    let child = start_hosted_run(&host, &hosts, &args);
    std::thread::sleep(Duration::from_millis(500));
    let killed = Instant::now();
    let killed_ms = unix_ms();
    kill9(host.pid());
    let o = child.wait_with_output().expect("chapar finishes");
    let took = killed.elapsed();
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let lost = remote_agents("static");
    let detections = r["perf"]["detections"].as_array().expect("detections");
    for a in &lost {
        let d = detections
            .iter()
            .find(|d| d["target"].as_str() == Some(a.as_str()))
            .unwrap_or_else(|| panic!("{a} not failed: {detections:?}"));
        assert_eq!(d["how"], "dead", "{d}");
        let latency_ms = d["unix_ms"].as_f64().expect("when") - killed_ms;
        // The host's socket closes with its process: zenoh drops its token at once, the bridge
        // drops its stand-ins, and the world fails them at its next liveness check (20 ms).
        // The bound stated in docs/hosts.md: one lease (2 s) for a cut link; a killed process
        // is far faster.
        eprintln!("{a}: failed {latency_ms:.1} ms after its host was killed");
        assert!((0.0..2000.0).contains(&latency_ms), "{a} failed {latency_ms:.1} ms after its host was killed");
    }
    assert_eq!(detections.len(), lost.len(), "only the host's agents fail: {detections:?}");
    eprintln!("host killed; the run ended {took:?} later");
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
    // The host's agents died with it.
    assert!(wait_for(Duration::from_secs(5), || processes_with("robot-agent")
        .iter()
        .all(|(_, c)| !c.contains("--run h"))));
}

/// Now, on the wall clock, in ms since the Unix epoch (the clock the world stamps detections with).
fn unix_ms() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

#[test]
fn a_session_without_the_credentials_sees_no_frame_and_gets_no_answer_accepted() {
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let run = run_id("stranger");
    let args = ["--json", "--method", "static", "--ticks", "3000", "--seed", "9", "--run-id", &run];
    let child = start_hosted_run(&host, &dir.path().join("hosts.toml"), &args);
    let probe = |credentials: Option<&Path>| -> Value {
        let mut c = Command::new(sibling("chapar-host"));
        c.args(["probe", "--connect", &host.endpoint, "--run", &run, "--host", "b", "--seconds", "1.5"]);
        if let Some(p) = credentials {
            c.arg("--credentials").arg(p);
        }
        let o = output(&mut c);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(stdout(&o).trim()).expect("the probe's JSON")
    };
    // A stranger: no link, no frame, no start request answered, and its forged answers (for
    // agent 0, "dead") change nothing: the run equals in process.
    let stranger = probe(None);
    assert_eq!(stranger["peers"], 0, "{stranger}");
    assert_eq!(stranger["frames"], 0, "{stranger}");
    assert_eq!(stranger["hosts_seen"], 0, "{stranger}");
    assert_eq!(stranger["starts_answered"], 0, "{stranger}");
    // The same probe with the credentials does get in (so the stranger's zeros are the
    // credentials' doing, not a blind probe).
    let friend = probe(Some(&dir.path().join("run.secret")));
    assert_eq!(friend["peers"], 1, "{friend}");
    assert!(friend["hosts_seen"].as_u64().is_some_and(|n| n > 0), "{friend}");
    // A wrong password is a stranger too.
    let wrong = dir.path().join("wrong.secret");
    std::fs::write(&wrong, "chapar:not-the-password\n").expect("write");
    let guess = probe(Some(&wrong));
    assert_eq!((guess["peers"].as_u64(), guess["hosts_seen"].as_u64()), (Some(0), Some(0)), "{guess}");
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let ip = output(chapar().arg("run").arg(&scenario).args(&args[..7]).arg("--in-process"));
    assert_eq!(without_mode_and_perf(&stdout(&o)), without_mode_and_perf(&stdout(&ip)));
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
}

#[test]
fn a_bad_hosts_file_is_refused_with_its_field_and_exit_2_before_anything_starts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let hosts = dir.path().join("hosts.toml");
    std::fs::write(&hosts, "credentials = \"run.secret\"\n[[host]]\nname = \"b\"\nendpoint = \"udp/1.2.3.4:5\"\n")
        .expect("write");
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).arg("--hosts").arg(&hosts));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("host[0].endpoint"), "{}", stderr(&o));
    // A good file whose credentials are missing.
    std::fs::write(&hosts, "credentials = \"run.secret\"\n[[host]]\nname = \"b\"\nendpoint = \"tcp/127.0.0.1:9\"\n")
        .expect("write");
    let o = output(chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).arg("--hosts").arg(&hosts));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("credentials"), "{}", stderr(&o));
    let o = output(
        chapar().arg("run").arg(repo("scenarios/paper/exp2-3g3b.toml")).args(["--in-process", "--hosts"]).arg(&hosts),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The robot-agent processes a host started (their run ids are the host's own, `h...`).
fn host_agents() -> Vec<(i32, String)> {
    processes_with("robot-agent").into_iter().filter(|(_, c)| c.contains("--run h")).collect()
}

/// What hosts of this machine have in /dev/shm (their runs' ids start with `h`).
fn host_files() -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("chapar-h") || n.starts_with("chph"))
        .collect()
}

#[test]
fn a_remote_agent_the_world_fails_is_killed_by_its_host_while_the_run_goes_on() {
    // A hung agent (alive, stopped) cannot leave by itself when it sees its flag off: only a
    // kill by its host removes it before the run ends.
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let victim = remote_agents("static")[2].clone();
    let id = victim.strip_prefix("worker:").expect("a worker").to_string();
    let mut child = chapar()
        .arg("run")
        .arg(repo("scenarios/paper/exp2-3g3b.toml"))
        .args(["--json", "--method", "static", "--ticks", "100000", "--seed", "3"])
        .args(["--hook", &format!("{victim}=stop-at=30"), "--reply-deadline-ms", "400"])
        .arg("--hosts")
        .arg(dir.path().join("hosts.toml"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chapar starts");
    let flag = format!("--id {id} ");
    let victim_process = || host_agents().into_iter().find(|(_, c)| c.contains(&flag));
    assert!(wait_for(Duration::from_secs(30), || victim_process().is_some()), "{victim} starts on the host");
    let gone = wait_for(Duration::from_secs(20), || victim_process().is_none());
    // The others on the host go on: their answers travelled while the victim was awaited.
    std::thread::sleep(Duration::from_millis(300));
    let others = host_agents().len();
    let still_running = matches!(child.try_wait(), Ok(None));
    kill9(child.id() as i32);
    let _ = child.wait();
    assert!(gone, "{victim}, stopped and failed by the world, is still there");
    assert_eq!(others, remote_agents("static").len() - 1, "only {victim} failed");
    assert!(still_running, "the run ended before the check");
    // The launcher was killed: the world goes, and with it the bridge; the host sees the
    // world's token go, kills its agents and removes the run's files. The host itself stays.
    let world_gone = Instant::now();
    assert!(wait_for(Duration::from_secs(10), || host_agents().is_empty()), "{:?}", host_agents());
    assert!(wait_for(Duration::from_secs(10), || host_files().is_empty()), "{:?}", host_files());
    eprintln!("the launcher killed: the host's agents and files gone {:?} later", world_gone.elapsed());
    assert!(processes_with("chapar-host serve").iter().any(|(p, _)| *p == host.pid()), "the host stays");
}

#[test]
fn bench_and_experiment_take_hosts_too() {
    let _serial = serial();
    let dir = hosts_dir(&[]);
    let host = HostProcess::start(dir.path(), "b");
    write_hosts(dir.path(), &[("b", &host.endpoint)]);
    let hosts = dir.path().join("hosts.toml");
    let o = output(
        chapar()
            .args(["bench", "--robots", "10", "--ticks", "100", "--modes", "multi-process", "--json"])
            .arg("--hosts")
            .arg(&hosts),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Value> = stdout(&o).lines().map(|l| serde_json::from_str(l).expect("a JSON row")).collect();
    let modes: Vec<&str> = rows.iter().filter_map(|r| r["mode"].as_str()).collect();
    assert_eq!(modes, ["multi-process", "multi-host", "wire"]);
    for r in &rows {
        assert!(r["ticks_per_s"].as_f64().is_some_and(|v| v > 0.0), "{r}");
        assert_eq!(r["failures"], 0, "{r}");
    }
    // An experiment's runs, two at a time on the same host, give the in-process results.
    let out = |name: &str| dir.path().join(name);
    let run = |extra: &[&str], to: &str| {
        output(
            chapar()
                .args(["experiment", "paper", "--runs", "1", "--ticks", "150", "--jobs", "2", "--out"])
                .arg(out(to))
                .args(extra),
        )
    };
    let hosts_arg = hosts.display().to_string();
    let mh = run(&["--hosts", &hosts_arg], "mh");
    assert!(mh.status.success(), "{}", stderr(&mh));
    let ip = run(&["--in-process"], "ip");
    assert!(ip.status.success(), "{}", stderr(&ip));
    for f in ["exp1.csv", "exp2.csv"] {
        // Every column but the mode and the speed figures.
        let read = |d: &str| -> Vec<Vec<String>> {
            let text = std::fs::read_to_string(out(d).join(f)).expect("csv");
            let rows: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(str::to_string).collect()).collect();
            let keep: Vec<bool> = rows[0].iter().map(|h| h != "mode" && !h.starts_with("perf.")).collect();
            rows.iter().map(|r| r.iter().zip(&keep).filter(|(_, k)| **k).map(|(v, _)| v.clone()).collect()).collect()
        };
        let (mh, ip) = (read("mh"), read("ip"));
        assert!(mh.len() > 1, "{f}: no runs");
        assert_eq!(mh, ip, "{f}");
    }
    assert!(host.said().iter().filter(|l| l.starts_with("serving ")).count() >= 12);
}

/// A network namespace joined to this one by a veth pair (10.231.K.1 here, .2 there), removed
/// on drop (with its end of the pair).
struct Netns {
    name: String,
    veth: String,
}

impl Netns {
    /// None (and why) where network namespaces cannot be made (not root, no `ip`).
    fn make(k: u8) -> Result<Netns, String> {
        let ip = |args: &[&str]| -> Result<(), String> {
            let o = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
            if o.status.success() { Ok(()) } else { Err(format!("ip {}: {}", args.join(" "), stderr(&o).trim())) }
        };
        let tag = format!("{:x}{k}", std::process::id());
        let ns = Netns { name: format!("chp{tag}"), veth: format!("chpa{tag}") };
        let peer = format!("chpb{tag}");
        ip(&["netns", "add", &ns.name])?;
        let (here, there) = (format!("10.231.{k}.1/30"), format!("10.231.{k}.2/30"));
        ip(&["link", "add", &ns.veth, "type", "veth", "peer", "name", &peer])?;
        ip(&["link", "set", &peer, "netns", &ns.name])?;
        ip(&["addr", "add", &here, "dev", &ns.veth])?;
        ip(&["link", "set", &ns.veth, "up"])?;
        for args in [
            vec!["addr", "add", &there, "dev", &peer],
            vec!["link", "set", &peer, "up"],
            vec!["link", "set", "lo", "up"],
        ] {
            let mut full = vec!["netns", "exec", &ns.name, "ip"];
            full.extend(args);
            ip(&full)?;
        }
        Ok(ns)
    }

    /// Cut the link without a goodbye: no packet crosses any more, no socket is closed.
    fn cut(&self) {
        let o = output(Command::new("ip").args(["link", "set", &self.veth, "down"]));
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["link", "del", &self.veth]).output();
        let _ = Command::new("ip").args(["netns", "del", &self.name]).output();
    }
}

#[test]
fn a_host_in_a_network_namespace_of_its_own_joins_by_veth_and_a_cut_link_fails_its_agents() {
    let _serial = serial();
    let ns = match Netns::make(7) {
        Ok(ns) => ns,
        Err(why) => {
            eprintln!("SKIPPED: no network namespace here ({why}); the loopback tests cover the rest");
            return;
        }
    };
    let dir = hosts_dir(&[]);
    let endpoint = "tcp/10.231.7.2:7447";
    let mut child = Command::new("ip")
        .args(["netns", "exec", &ns.name])
        .arg(sibling("chapar-host"))
        .args(["serve", "--name", "far", "--listen", endpoint, "--credentials"])
        .arg(dir.path().join("run.secret"))
        .stdout(Stdio::piped())
        .spawn()
        .expect("chapar-host starts in the namespace");
    let (tx, lines) = std::sync::mpsc::channel::<String>();
    let out = child.stdout.take().expect("stdout");
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let host = HostProcess { child, lines, endpoint: endpoint.into() };
    let first = host.lines.recv_timeout(Duration::from_secs(20)).expect("the host says it listens");
    assert!(first.starts_with("listening"), "{first}");
    write_hosts(dir.path(), &[("far", endpoint)]);
    let scenario = repo("scenarios/paper/exp2-3g3b.toml");
    let hosts = dir.path().join("hosts.toml");
    let args = ["--json", "--method", "decentralized", "--ticks", "200", "--seed", "4"];
    let mh = output(chapar().arg("run").arg(&scenario).args(args).arg("--hosts").arg(&hosts));
    assert!(mh.status.success(), "{}", stderr(&mh));
    let ip = output(chapar().arg("run").arg(&scenario).args(args).arg("--in-process"));
    assert_eq!(without_mode_and_perf(&stdout(&mh)), without_mode_and_perf(&stdout(&ip)));
    let _ = host.said();

    // The link cut mid-run: nothing says goodbye; the lease runs out on both sides. In real
    // time, so that the run lasts the same 8 s of wall clock on any machine.
    let sc = chapar_core::Scenario::load(&scenario).expect("scenario");
    let ticks = (8.0 / sc.framework.control_period_s).ceil() as u64;
    let run = run_id("cut");
    let ticks = ticks.to_string();
    let args =
        ["--json", "--method", "static", "--seed", "3", "--mode", "realtime", "--run-id", &run, "--ticks", &ticks];
    let child = start_hosted_run(&host, &hosts, &args);
    std::thread::sleep(Duration::from_millis(1000));
    let cut_ms = unix_ms();
    ns.cut();
    let o = child.wait_with_output().expect("chapar finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(stdout(&o).trim()).expect("json");
    let lost = remote_agents("static");
    let detections = r["perf"]["detections"].as_array().expect("detections");
    for a in &lost {
        let d = detections
            .iter()
            .find(|d| d["target"].as_str() == Some(a.as_str()))
            .unwrap_or_else(|| panic!("{a} not failed: {detections:?}"));
        let latency_ms = d["unix_ms"].as_f64().expect("when") - cut_ms;
        // docs/hosts.md: a cut link is noticed when the host's lease (2 s) runs out, checked
        // every keep-alive (a quarter of it); then the world's next liveness check.
        eprintln!("{a}: failed {latency_ms:.0} ms after the cut");
        assert!((0.0..3000.0).contains(&latency_ms), "{a} failed {latency_ms:.0} ms after the cut");
    }
    assert_eq!(detections.len(), lost.len(), "only the far agents fail: {detections:?}");
    // On the far side the world's token ran out too: the host stopped its agents and removed
    // the run's files, and still serves.
    assert!(wait_for(Duration::from_secs(10), || host_agents().is_empty()), "{:?}", host_agents());
    assert!(wait_for(Duration::from_secs(10), || host_files().is_empty()), "{:?}", host_files());
    assert!(leftovers(&run).is_empty(), "{:?}", leftovers(&run));
    drop(host);
    drop(ns);
}
