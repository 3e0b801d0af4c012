//! The multi-process runner: one world-server and one process per agent, found next to this
//! executable, supervised with tokio. Every child runs in its own process group (a terminal's
//! Ctrl-C reaches only us; we stop them) and dies with us (`PR_SET_PDEATHSIG`, set by the
//! children). At the end, or on any error or Ctrl-C, every child is killed and everything the
//! run left under its iceoryx2 prefix and root is removed.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use anyhow::anyhow;
use tokio::process::{Child, Command};

use chapar_bus::{Behaviour, RunEnv};
use chapar_core::metrics::RunResult;
use chapar_core::scenario::{AgentRef, Method, Role, Scenario};
use chapar_view::control::{FromWorld, ToWorld, pace_text};

use crate::Failure;

/// How long agents may take to exit after the world has finished.
const EXIT_GRACE: Duration = Duration::from_secs(3);

/// One multi-process run.
#[derive(Debug, Clone)]
pub struct Launch<'a> {
    pub scenario_path: &'a Path,
    pub scenario: &'a Scenario,
    pub method: Method,
    pub seed: u64,
    pub ticks: Option<u64>,
    pub run_id: Option<String>,
    pub realtime: bool,
    /// `--kill` specs, executed by the world-server.
    pub kills: &'a [String],
    /// Agents started with another behaviour than their controller (test hooks).
    pub hooks: &'a [(AgentRef, Behaviour)],
    /// The IPC floor of `chapar bench`: world and agents without physics or controllers.
    pub floor: bool,
    /// The world's reply deadline for a silent agent (default: the bus's).
    pub reply_deadline: Option<Duration>,
    /// Record the run to this MCAP file (the world-server writes it).
    pub record: Option<&'a Path>,
    /// A hosts file: agents it places on other machines run there (`docs/hosts.md`), bridged
    /// by `chapar-host bridge`; checked by [`check_hosts`] before the run.
    pub hosts: Option<&'a Path>,
}

/// Check a hosts file for a run of `scenario` with `method` (exit 2 on what is wrong): it
/// reads, its credentials read, every agent has a place, and no agent placed on another host
/// has a controller from outside (its program is a file on this machine).
pub fn check_hosts(path: &Path, scenario: &Scenario, method: Method) -> Result<Vec<Option<usize>>, Failure> {
    let hosts = chapar_bus::hosts::Hosts::load(path).map_err(|e| Failure::Input(e.into()))?;
    chapar_bus::hosts::first_credentials(&hosts.credentials)
        .map_err(|e| Failure::Input(anyhow!("{}: credentials: {e}", path.display())))?;
    let list = scenario.agent_list(method);
    let place = hosts.place(&list).map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    for (a, p) in list.iter().zip(&place) {
        let theirs = match a.role {
            Role::Worker => scenario.workers.controller.is_some(),
            Role::Courier => scenario.couriers.controller.is_some(),
            Role::Station => false,
        };
        if let (Some(k), true) = (p, theirs) {
            return Err(Failure::Input(anyhow!(
                "{}: {a} is placed on host {} but its role has a controller from outside, which runs on the world's host only",
                path.display(),
                hosts.hosts[*k].name
            )));
        }
    }
    Ok(place)
}

/// A live viewer attached to a run: the world's snapshots go to `hub`, the paces the page asks
/// for come back from `pace_rx` (ticks per second; infinite: unpaced).
#[derive(Debug)]
pub struct Live {
    pub hub: std::sync::Arc<crate::viewer::Hub>,
    pub pace_rx: tokio::sync::mpsc::UnboundedReceiver<f64>,
    pub pace: f64,
}

/// A fresh run id: this process, a counter, and the clock (lowercase hex, ≤ 24 characters).
pub fn new_run_id() -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("{:x}{:x}{:x}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed), nanos >> 8)
}

fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    chapar_bus::process::sibling(name).map_err(|e| anyhow!(e))
}

fn command(program: &Path) -> Command {
    supervised(Command::new(program))
}

/// A child of ours: no stdin or stdout, our stderr, its own process group, and it dies with us.
fn supervised(mut c: Command) -> Command {
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .env("CHAPAR_PARENT_PID", std::process::id().to_string())
        .process_group(0)
        .kill_on_drop(true);
    c
}

pub fn run_multi(launch: &Launch<'_>) -> Result<RunResult, Failure> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Failure::Runtime(anyhow!("tokio runtime: {e}")))?;
    rt.block_on(run_async(launch, None))
}

/// [`run_multi`] inside a tokio runtime the caller owns (the live viewer serves from it).
pub async fn run_async(launch: &Launch<'_>, live: Option<Live>) -> Result<RunResult, Failure> {
    let run_id = launch.run_id.clone().unwrap_or_else(new_run_id);
    RunEnv::check_id(&run_id).map_err(|e| Failure::Input(e.into()))?;
    RunEnv::wipe(&run_id); // anything an earlier run with this id left behind
    let result = supervise(launch, &run_id, live).await;
    RunEnv::wipe(&run_id);
    result
}

/// Every process a run started, so that however [`run_crew`] ends (a result, an error, an
/// early `?`) they are all killed and waited for before the run's files are removed: a child
/// only dropped is killed but not waited for, and a world-server still running while its files
/// are removed can outlive the removal with files of its own.
#[derive(Default)]
struct Crew {
    world: Option<Child>,
    /// The bridge to the other hosts (`--hosts`), watched apart from the agents.
    bridge: Option<Child>,
    agents: Vec<Child>,
}

impl Crew {
    /// Kill whoever is still running (agents first, then the world) and wait for every one.
    async fn stop(&mut self) {
        let Crew { world, bridge, agents } = self;
        for c in agents.iter_mut().chain(bridge.as_mut()).chain(world.as_mut()) {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.start_kill();
            }
        }
        for c in agents.iter_mut().chain(bridge.as_mut()).chain(world.as_mut()) {
            let _ = c.wait().await;
        }
    }
}

async fn supervise(launch: &Launch<'_>, run_id: &str, live: Option<Live>) -> Result<RunResult, Failure> {
    let mut crew = Crew::default();
    let result = run_crew(launch, run_id, live, &mut crew).await;
    crew.stop().await;
    result
}

async fn run_crew(
    launch: &Launch<'_>,
    run_id: &str,
    live: Option<Live>,
    crew: &mut Crew,
) -> Result<RunResult, Failure> {
    let world_bin = sibling("world-server").map_err(Failure::Runtime)?;
    let robot_bin = sibling("robot-agent").map_err(Failure::Runtime)?;
    let station_bin = sibling("chapar-station").map_err(Failure::Runtime)?;
    let scenario = launch.scenario_path.to_string_lossy().into_owned();
    let method = launch.method.name();
    let seed = launch.seed.to_string();

    let mut world_cmd = command(&world_bin);
    world_cmd
        .args(["--scenario", &scenario, "--method", method, "--seed", &seed, "--run", run_id])
        .stdout(Stdio::piped());
    if let Some(t) = launch.ticks {
        world_cmd.args(["--ticks", &t.to_string()]);
    }
    if launch.realtime {
        world_cmd.arg("--realtime");
    }
    for k in launch.kills {
        world_cmd.args(["--kill", k]);
    }
    if launch.floor {
        world_cmd.arg("--floor");
    }
    if let Some(d) = launch.reply_deadline {
        world_cmd.args(["--reply-deadline-ms", &d.as_millis().to_string()]);
    }
    if let Some(path) = launch.record {
        world_cmd.arg("--record").arg(path);
    }
    if let Some(l) = &live {
        world_cmd.args(["--live", "--pace", &pace_text(l.pace)]);
    }
    world_cmd.stdin(Stdio::piped());
    let world =
        crew.world.insert(world_cmd.spawn().map_err(|e| Failure::Runtime(anyhow!("cannot start world-server: {e}")))?);
    let mut world_stdin = world.stdin.take();
    let stdout = world.stdout.take().ok_or_else(|| Failure::Runtime(anyhow!("world-server stdout")))?;
    let mut stdout = tokio::io::BufReader::new(stdout);
    // The world says "ready" once every service of the run exists; only then start the agents.
    let mut first = String::new();
    let ready =
        tokio::time::timeout(Duration::from_secs(60), tokio::io::AsyncBufReadExt::read_line(&mut stdout, &mut first))
            .await;
    if !matches!(ready, Ok(Ok(n)) if n > 0 && FromWorld::parse(&first) == FromWorld::Ready) {
        return Err(Failure::Runtime(anyhow!("world-server did not start (said {:?})", first.trim())));
    }
    let world_pid = world.id().map(|p| p.to_string()).unwrap_or_default();
    let list = launch.scenario.agent_list(launch.method);
    let place = match launch.hosts {
        Some(path) => check_hosts(path, launch.scenario, launch.method)?,
        None => vec![None; list.len()],
    };
    // The agents of other hosts: the bridge starts them there and stands in for them here.
    crew.bridge = match launch.hosts {
        Some(path) => {
            let bin = sibling("chapar-host").map_err(Failure::Runtime)?;
            let mut c = command(&bin);
            c.args(["bridge", "--run", run_id, "--method", method, "--seed", &seed, "--scenario", &scenario]);
            c.arg("--hosts").arg(path).env("CHAPAR_WORLD_PID", &world_pid);
            let places: Vec<String> = place.iter().map(|p| p.map_or("-".to_string(), |k| k.to_string())).collect();
            c.arg(format!("--place={}", places.join(","))); // `=`: an entry may start with `-`
            if let Some(t) = launch.ticks {
                c.args(["--ticks", &t.to_string()]);
            }
            if launch.floor {
                c.arg("--floor");
            }
            for (who, b) in launch.hooks {
                c.args(["--hook", &format!("{who}={b}")]);
            }
            if let Some(d) = launch.reply_deadline {
                c.args(["--reply-deadline-ms", &d.as_millis().to_string()]);
            }
            Some(c.spawn().map_err(|e| Failure::Runtime(anyhow!("cannot start chapar-host bridge: {e}")))?)
        }
        None => None,
    };
    for (index, &a) in list.iter().enumerate() {
        if place[index].is_some() {
            continue;
        }
        // A program the scenario names for the role (docs/protocol.md), else ours.
        let theirs = match a.role {
            Role::Worker => launch.scenario.workers.controller.as_deref(),
            Role::Courier => launch.scenario.couriers.controller.as_deref(),
            Role::Station => None,
        };
        let program = match (theirs, a.role) {
            (Some(program), _) => program,
            (None, Role::Worker | Role::Courier) => robot_bin.as_path(),
            (None, Role::Station) => station_bin.as_path(),
        };
        let me = chapar_bus::agent::Me::in_run(launch.scenario, &list, index, run_id);
        let behaviour = Behaviour::of(a, launch.floor, launch.hooks);
        let ours = chapar_bus::agent::command(
            program,
            theirs.is_none(),
            &me,
            launch.scenario_path,
            method,
            launch.seed,
            behaviour,
        );
        let mut c = supervised(Command::from(ours));
        c.env("CHAPAR_WORLD_PID", &world_pid);
        let child = c.spawn().map_err(|e| match theirs {
            Some(p) => Failure::Input(anyhow!("cannot start {a}'s controller {}: {e}", p.display())),
            None => Failure::Runtime(anyhow!("cannot start {a}: {e}")),
        })?;
        // Tell the world the agent's pid, so that it notices even a death before the agent joins.
        if let (Some(stdin), Some(pid)) = (world_stdin.as_mut(), child.id()) {
            let line = format!("{}\n", ToWorld::Pid { node: chapar_bus::link::node_name(a), pid: pid as i32 });
            let _ = tokio::io::AsyncWriteExt::write_all(stdin, line.as_bytes()).await;
        }
        crew.agents.push(child);
    }
    let hub = live.as_ref().map(|l| std::sync::Arc::clone(&l.hub));
    if let Some(mut l) = live {
        // The page's play/pause and speed, passed on to the world as "pace" lines.
        tokio::spawn(async move {
            while let Some(p) = l.pace_rx.recv().await {
                let Some(stdin) = world_stdin.as_mut() else { break };
                let line = format!("{}\n", ToWorld::Pace(p));
                if tokio::io::AsyncWriteExt::write_all(stdin, line.as_bytes()).await.is_err() {
                    break;
                }
            }
        });
    } else {
        drop(world_stdin);
    }
    // The world's stdout: live-viewer lines (with --live), then the result line.
    let reader = tokio::spawn(async move {
        let mut result = String::new();
        let mut line = String::new();
        while matches!(tokio::io::AsyncBufReadExt::read_line(&mut stdout, &mut line).await, Ok(n) if n > 0) {
            match (&hub, FromWorld::parse(&line)) {
                (Some(h), FromWorld::Tick(tick)) => h.push_tick(tick),
                (Some(h), FromWorld::Scene(scene)) => h.set_scene(scene),
                (_, FromWorld::Result(text)) => result.push_str(text),
                _ => {}
            }
            line.clear();
        }
        result
    });
    let (bridge, agents) = (&mut crew.bridge, &mut crew.agents);
    let bridge_failed = async {
        match bridge.as_mut() {
            Some(b) => match b.wait().await {
                Ok(s) if s.success() => std::future::pending().await,
                other => other,
            },
            None => std::future::pending().await,
        }
    };
    let status = tokio::select! {
        s = world.wait() => s.map_err(|e| Failure::Runtime(anyhow!("waiting for world-server: {e}")))?,
        // The caller stops everyone (`supervise`).
        _ = tokio::signal::ctrl_c() => return Err(Failure::Runtime(anyhow!("interrupted"))),
        b = bridge_failed => {
            return Err(Failure::Runtime(anyhow!("the bridge to the other hosts failed ({b:?}; its error is above)")));
        }
    };
    // The world has finished: agents leave on their own once they have seen the last frame.
    let grace = tokio::time::sleep(EXIT_GRACE);
    tokio::pin!(grace);
    for a in agents.iter_mut().chain(bridge.as_mut()) {
        tokio::select! {
            _ = a.wait() => {}
            _ = &mut grace => break,
        }
    }
    crew.stop().await;
    let out = reader.await.unwrap_or_default();
    if status.code() == Some(2) {
        return Err(Failure::Input(anyhow!("world-server refused the run (its error is above)")));
    }
    if !status.success() {
        return Err(Failure::Runtime(anyhow!("world-server failed ({status})")));
    }
    let mut result: RunResult = serde_json::from_str(out.trim())
        .map_err(|e| Failure::Runtime(anyhow!("world-server printed no result: {e}")))?;
    if launch.hosts.is_some() {
        // The world cannot tell a bridged agent from a local one; the launcher can.
        result.mode = result.mode.replacen("multi-process", "multi-host", 1);
    }
    Ok(result)
}
