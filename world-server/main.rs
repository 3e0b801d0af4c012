//! `world-server`: the world as its own process — physics, true positions, the radio medium —
//! in lockstep with one process per agent over iceoryx2 (DESIGN §"One tick"). Started by
//! `chapar run`; prints the run's result as one JSON object on stdout.
//!
//! Each tick: sense, publish frame k (every agent's sensors and inbox, every message once),
//! collect every live agent's action for tick k (an agent whose process died is failed,
//! PAPER F1), step the world, route the radio by true positions, record events.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Parser;

use chapar_bus::frame::{BYE_TICK, FrameParts};
use chapar_bus::{RunEnv, WorldLink};
use chapar_core::Scenario;
use chapar_core::metrics::{Detected, Detection, Perf, Recorder, RunResult};
use chapar_core::scenario::Method;
use chapar_core::view::Scene;
use chapar_core::world::{Action, Delivery, World};
use chapar_view::{Tap, TapOutputs};

#[derive(Debug, Parser)]
#[command(name = "world-server", about = "The chapar world: physics, ground truth and radio medium")]
struct Args {
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long, value_parser = |s: &str| s.parse::<Method>())]
    method: Method,
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long)]
    ticks: Option<u64>,
    /// The run's id (names its iceoryx2 resources).
    #[arg(long)]
    run: String,
    /// A planned failure, executed by really killing the agent's process at that tick
    /// (`robot:3@400`, `courier:1@300`, `station:2@600`, `random-worker:3@200..800`).
    #[arg(long = "kill", value_name = "SPEC")]
    kill: Vec<String>,
    /// Tick on the wall clock (one control period per tick); late agents keep their last
    /// command. Not deterministic.
    #[arg(long)]
    realtime: bool,
    /// The IPC floor: the same lockstep barrier and frames, no physics and no controllers
    /// (the agents must be started with --floor too). For `chapar bench`.
    #[arg(long)]
    floor: bool,
    /// Record the run to this MCAP file (written on a thread of its own).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Write the scene and a snapshot per tick on stdout for a live viewer (`S `/`V ` lines),
    /// and take `pace TICKS_PER_S` lines on stdin (0 pauses, `max` unpaces).
    #[arg(long)]
    live: bool,
    /// Ticks per second to pace the lockstep loop at (0: start paused); unpaced if absent.
    #[arg(long, value_parser = chapar_view::record::parse_pace)]
    pace: Option<f64>,
    /// How long to wait for every agent to connect.
    #[arg(long, default_value_t = 60.0)]
    startup_timeout_s: f64,
    /// How long an alive agent may stay silent on a tick before it is failed (default 10 s).
    #[arg(long, value_name = "MS")]
    reply_deadline_ms: Option<u64>,
}

fn main() -> ExitCode {
    let process_start = Instant::now();
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("CHAPAR_LOG").unwrap_or_else(|_| "warn".into()))
        .init();
    // No PR_SET_PDEATHSIG here: if `chapar` dies, the world notices (`parent_gone`), lets the
    // agents die with it, and removes the run's files before it exits.
    if chapar_bus::process::parent_gone() {
        return ExitCode::from(1);
    }
    let mut sc = match Scenario::load(&args.scenario) {
        Ok(sc) => sc.with_overrides(args.seed, args.ticks),
        Err(e) => {
            eprintln!("world-server: error: {e}");
            return ExitCode::from(2);
        }
    };
    for spec in &args.kill {
        if let Err(e) = sc.add_fault(spec) {
            eprintln!("world-server: error: --kill {e}");
            return ExitCode::from(2);
        }
    }
    if let Err(e) = sc.check_faults_for(args.method) {
        eprintln!("world-server: error: {e}");
        return ExitCode::from(2);
    }
    let env = match RunEnv::new(&args.run) {
        Ok(env) => env,
        Err(e) => {
            eprintln!("world-server: error: {e}");
            return ExitCode::from(2);
        }
    };
    let timeout = Duration::from_secs_f64(args.startup_timeout_s.clamp(0.1, 3600.0));
    let opts = Opts {
        timeout,
        realtime: args.realtime,
        floor: args.floor,
        process_start,
        record: args.record.clone(),
        live: args.live,
        pace: args.pace,
        reply_deadline: args.reply_deadline_ms.map(Duration::from_millis),
    };
    let outcome = serve(Arc::new(sc), args.method, env, &opts);
    if chapar_bus::process::parent_gone() {
        // Orphaned: nobody else will clean up. Wait for the agents (they die with chapar).
        let start = Instant::now();
        while RunEnv::alive_nodes(&args.run) > 0 && start.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(10));
        }
        RunEnv::wipe(&args.run);
        eprintln!("world-server: chapar is gone; the run was stopped and its files removed");
        return ExitCode::from(1);
    }
    match outcome {
        Ok(result) => match serde_json::to_string(&result) {
            Ok(line) => {
                println!("{line}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("world-server: error: {e}");
                ExitCode::from(1)
            }
        },
        Err(e) => {
            eprintln!("world-server: error: {e}");
            ExitCode::from(1)
        }
    }
}

struct Opts {
    timeout: Duration,
    realtime: bool,
    floor: bool,
    process_start: Instant,
    record: Option<PathBuf>,
    live: bool,
    pace: Option<f64>,
    reply_deadline: Option<Duration>,
}

/// Paces the lockstep loop for a viewer: waits to `pace` ticks per second, blocks while paused,
/// and in both cases wakes for a new pace or every 200 ms to see whether chapar is still there
/// (never a sleep that could outlast it). Pacing only inserts waits between ticks: the run's
/// result is the same at any pace.
struct Pacer {
    pace: Option<f64>,
    next: Instant,
}

impl Pacer {
    /// Wait for the next tick's turn. `before_blocking` runs once if the wait is a pause (the
    /// recorder flushes, so that a paused viewer shows the newest tick).
    fn wait(
        &mut self,
        control: &std::sync::mpsc::Receiver<f64>,
        before_blocking: &mut dyn FnMut(),
    ) -> anyhow::Result<()> {
        use std::sync::mpsc::RecvTimeoutError;
        for p in control.try_iter() {
            self.set(p);
        }
        let mut flushed = false;
        loop {
            let Some(p) = self.pace else { return Ok(()) };
            let now = Instant::now();
            let wait = if p == 0.0 {
                if !flushed {
                    before_blocking();
                    flushed = true;
                }
                WAKE
            } else {
                // Never catch up on time lost while paused or slow.
                self.next = self.next.max(now - Duration::from_millis(100));
                let due = self.next.saturating_duration_since(now);
                if due.is_zero() {
                    self.next += Duration::from_secs_f64(1.0 / p);
                    return Ok(());
                }
                due.min(WAKE)
            };
            match control.recv_timeout(wait) {
                Ok(p) => self.set(p),
                Err(RecvTimeoutError::Timeout) if chapar_bus::process::parent_gone() => {
                    return Err(anyhow::anyhow!("chapar is gone"));
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => self.set(f64::INFINITY),
            }
        }
    }

    fn set(&mut self, p: f64) {
        self.pace = p.is_finite().then_some(p.max(0.0));
        self.next = Instant::now();
    }
}

/// How often a paced or paused world looks for a new pace and for chapar.
const WAKE: Duration = Duration::from_millis(200);

/// Resident and proportional set size of a process, in MB (Linux `smaps_rollup`).
fn memory_mb(pid: i32) -> Option<(f64, f64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).ok()?;
    let field = |name: &str| -> Option<f64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        line.split_whitespace().nth(1)?.parse::<f64>().ok().map(|kb| kb / 1024.0)
    };
    Some((field("Rss:")?, field("Pss:")?))
}

/// This process's CPU time so far, seconds (user + system, from `/proc/self/stat`).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    let Some((_, rest)) = stat.rsplit_once(')') else { return 0.0 };
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After the command: state is field 0, utime 11, stime 12 (in clock ticks, 100 per second).
    let t = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (t(11) + t(12)) / 100.0
}

fn serve(sc: Arc<Scenario>, method: Method, env: RunEnv, opts: &Opts) -> anyhow::Result<RunResult> {
    let (timeout, realtime, floor) = (opts.timeout, opts.realtime, opts.floor);
    let mut world = World::new(Arc::clone(&sc), method);
    let mut recorder = Recorder::new(&world);
    let agents: Vec<_> = world.agents().iter().map(|a| a.agent).collect();
    let n = agents.len();
    let mut link = WorldLink::create(env, &agents)?;
    if let Some(d) = opts.reply_deadline {
        link.set_reply_deadline(d);
    }
    // Every service of the run exists now. The launcher starts the agents only after this
    // line, so that no agent ever creates a service: one killed while creating it would leave
    // it half made, and nobody could open it again.
    {
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "ready").and_then(|()| out.flush());
    }
    // The launcher writes "NODE PID" lines on our stdin as it starts the agents.
    // A live viewer's launcher also writes "pace TICKS_PER_S" lines.
    let (tx, rx) = std::sync::mpsc::channel::<(String, i32)>();
    let (pace_tx, pace_rx) = std::sync::mpsc::channel::<f64>();
    std::thread::spawn(move || {
        for line in std::io::stdin().lines().map_while(Result::ok) {
            let Some((head, value)) = line.split_once(' ') else { continue };
            let sent = if head == "pace" {
                chapar_view::record::parse_pace(value).map_or(Ok(()), |p| pace_tx.send(p).map_err(|_| ()))
            } else if let Ok(pid) = value.trim().parse() {
                tx.send((head.to_string(), pid)).map_err(|_| ())
            } else {
                Ok(())
            };
            if sent.is_err() {
                break;
            }
        }
    });
    let mut tap = if opts.record.is_some() || opts.live {
        let outputs = TapOutputs { record: opts.record.clone(), live: opts.live };
        Some(Tap::start(&Scene::of(&world), outputs).map_err(|e| anyhow::anyhow!("recording: {e}"))?)
    } else {
        None
    };
    let mut pacer = Pacer { pace: None, next: Instant::now() };
    pacer.set(opts.pace.unwrap_or(f64::INFINITY));
    let pids = std::cell::RefCell::new(Vec::new());
    let never_joined = link.wait_for_agents(timeout, &|| {
        let new: Vec<(String, i32)> = rx.try_iter().collect();
        pids.borrow_mut().extend(new.iter().cloned());
        new
    })?;
    let startup_s = opts.process_start.elapsed().as_secs_f64();
    let mut detections = Vec::new();
    let mut detected = |i: usize, tick: u64, how: Detected| {
        let unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64() * 1000.0);
        detections.push(Detection { target: agents[i].to_string(), tick, how, unix_ms });
    };
    for &i in &never_joined {
        tracing::warn!(agent = %agents[i], "agent died before it joined; it fails at tick 0");
        world.fail(i, false);
        detected(i, 0, Detected::BeforeJoining);
    }
    let start = Instant::now();
    let cpu_start = cpu_seconds();
    let mut tick_us = Vec::with_capacity(sc.framework.run_ticks as usize);
    let mut memory = (0.0, 0.0);
    let floor_sensors = vec![
        chapar_core::world::Sensors {
            tick: 0,
            proximity_m: [0.0; 8],
            ground: None,
            gps_m: [0.0; 2],
            compass_rad: 0.0,
            energy_ticks: 0.0
        };
        n
    ];
    let mut sensors = Vec::with_capacity(n);
    let mut delivery = Delivery::default();
    let mut actions = vec![Action::default(); n];
    // Each agent's answer is decoded straight into actions[i], reusing its message buffer, so
    // a steady-state tick allocates nothing.
    let mut got = vec![false; n];
    let mut alive = vec![true; n];
    let period = Duration::from_secs_f64(sc.framework.control_period_s);
    for tick in 0..sc.framework.run_ticks {
        if chapar_bus::process::parent_gone() {
            return Err(anyhow::anyhow!("chapar is gone"));
        }
        pacer.wait(&pace_rx, &mut || {
            if let Some(tap) = tap.as_mut() {
                let _ = tap.flush();
            }
        })?;
        let tick_start = Instant::now();
        if tick == sc.framework.run_ticks / 2 {
            pids.borrow_mut().extend(rx.try_iter());
            let samples: Vec<(f64, f64)> = pids.borrow().iter().filter_map(|(_, pid)| memory_mb(*pid)).collect();
            if !samples.is_empty() {
                let k = samples.len() as f64;
                memory = (samples.iter().map(|m| m.0).sum::<f64>() / k, samples.iter().map(|m| m.1).sum::<f64>() / k);
            }
        }
        if floor {
            // The IPC floor: the same frame size and barrier, nothing computed.
            link.publish(&FrameParts {
                tick,
                over: false,
                sensors: &floor_sensors,
                alive: &alive,
                delivery: &delivery,
            })?;
            let _ = link.collect(tick, &alive, &mut actions, &mut got, None)?;
            tick_us.push(tick_start.elapsed().as_secs_f64() * 1e6);
            continue;
        }
        let until = realtime.then(|| start + period * (tick as u32 + 1));
        world.sense_all(&mut sensors);
        for (a, b) in alive.iter_mut().zip(world.bodies()) {
            *a = b.alive;
        }
        link.publish(&FrameParts { tick, over: false, sensors: &sensors, alive: &alive, delivery: &delivery })?;
        let collected = link.collect(tick, &alive, &mut actions, &mut got, until)?;
        for &i in &collected.dead {
            tracing::warn!(agent = %agents[i], tick, "agent failed (process gone)");
            world.fail(i, false);
            detected(i, tick, Detected::Dead);
        }
        for &i in &collected.hung {
            tracing::warn!(agent = %agents[i], tick, "agent failed (alive, silent past the reply deadline)");
            world.fail(i, false);
            detected(i, tick, Detected::Silent);
        }
        world.count_invalid(collected.invalid);
        for (a, &fresh) in actions.iter_mut().zip(&got) {
            if fresh {
                continue;
            } else if realtime {
                // Real time: a late agent keeps its last command (but says nothing new).
                a.message = None;
                a.found_spot = false;
                a.invalid_rx = 0;
            } else {
                *a = Action::default();
            }
        }
        if realtime && let Some(u) = until {
            std::thread::sleep(u.saturating_duration_since(Instant::now()));
        }
        world.step(&actions, &mut delivery);
        if let Some(tap) = tap.as_mut() {
            let mut snap = tap.blank();
            snap.capture(&world, &delivery);
            tap.send(snap).map_err(|e| anyhow::anyhow!("recording: {e}"))?;
        }
        // Planned failures: the world has failed the body this tick (as in process); now the
        // process dies for real, before it sees another frame.
        let doomed: Vec<usize> = world.planned_at(tick).collect();
        for i in doomed {
            if !link.kill(i)? {
                tracing::warn!(agent = %agents[i], tick, "planned kill: the process was already gone");
            }
        }
        recorder.absorb(&mut world);
        tick_us.push(tick_start.elapsed().as_secs_f64() * 1e6);
    }
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_s = cpu_seconds() - cpu_start;
    // The last frame says "over"; wait for every live agent's goodbye so none is left reading.
    world.sense_all(&mut sensors);
    for (a, b) in alive.iter_mut().zip(world.bodies()) {
        *a = b.alive;
    }
    link.publish(&FrameParts {
        tick: world.tick(),
        over: true,
        sensors: &sensors,
        alive: &alive,
        delivery: &delivery,
    })?;
    let _ = link.collect(BYE_TICK, &alive, &mut actions, &mut got, None)?;
    let mut result = recorder.finish(&world, method);
    result.mode = if floor {
        "floor"
    } else if realtime {
        "multi-process-realtime"
    } else {
        "multi-process"
    }
    .into();
    if floor {
        result.ticks = sc.framework.run_ticks;
    }
    result.perf = Perf {
        startup_s,
        agent_rss_mb: memory.0,
        agent_pss_mb: memory.1,
        world_cpu_pct: 100.0 * cpu_s / wall_s.max(1e-9),
        detections,
        ..Perf::from_ticks(wall_s, sc.framework.run_ticks, &mut tick_us)
    };
    if let Some(tap) = tap {
        let json = serde_json::to_string(&result).ok();
        tap.finish(json.as_deref()).map_err(|e| anyhow::anyhow!("recording: {e}"))?;
    }
    Ok(result)
}
