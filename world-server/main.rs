//! `world-server`: the world as its own process — physics, true positions, the radio medium —
//! in lockstep with one process per agent over iceoryx2 (`docs/design.md` "One tick"). Started by
//! `chapar run`; prints the run's result as one JSON object on stdout.
//!
//! The tick is `chapar_core::runner`'s, the same as in process: this file is its flags, the
//! agents behind the iceoryx2 link ([`Remote`]: publish frame k — every agent's sensors and
//! inbox, every message once — and collect every live agent's action for tick k; an agent whose
//! process died is failed, PAPER F1), and the hooks around a tick (pacing, memory, recording).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Parser;

use chapar_bus::frame::BYE_TICK;
use chapar_bus::process::say;
use chapar_bus::{LinkTimes, RunEnv, WorldLink};
use chapar_core::Scenario;
use chapar_core::metrics::{Perf, RunResult, TickSplit};
use chapar_core::runner::{AgentSet, Answers, Frame, Hooks, Runner};
use chapar_core::scenario::Method;
use chapar_core::view::Scene;
use chapar_core::world::{Action, Delivery, World};
use chapar_view::control::ToWorld;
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
    /// (`worker:3@400`, `courier:1@300`, `station:2@600`, `random-worker:3@200..800`).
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
    #[arg(long, value_parser = chapar_view::control::parse_pace)]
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
    chapar_bus::process::log_to_stderr("warn");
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
        return orphaned(&args.run);
    }
    match outcome {
        Ok(result) => match serde_json::to_string(&result) {
            Ok(line) => {
                use std::io::Write;
                let mut out = std::io::stdout().lock();
                if writeln!(out, "{line}").and_then(|()| out.flush()).is_err() {
                    // Nobody reads the result: chapar went as the run ended.
                    drop(out);
                    return if chapar_bus::process::parent_gone() { orphaned(&args.run) } else { ExitCode::from(1) };
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                say(format_args!("world-server: error: {e}"));
                ExitCode::from(1)
            }
        },
        Err(e) => {
            say(format_args!("world-server: error: {e}"));
            // An agent of another protocol version is bad input, not a failure of the run.
            let refused =
                matches!(e.downcast_ref::<chapar_bus::BusError>(), Some(chapar_bus::BusError::Protocol { .. }));
            ExitCode::from(if refused { 2 } else { 1 })
        }
    }
}

/// Orphaned (`chapar` is gone): nobody else will clean up. Wait a little for the agents (they
/// die with chapar), remove the run's files, and say so if anyone still listens.
fn orphaned(run: &str) -> ExitCode {
    let start = Instant::now();
    while RunEnv::alive_nodes(run) > 0 && start.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    RunEnv::wipe(run);
    say(format_args!("world-server: chapar is gone; the run was stopped and its files removed"));
    ExitCode::from(1)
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

/// The agents as the world-server sees them: one OS process each, behind the iceoryx2 link.
struct Remote(WorldLink);

impl AgentSet for Remote {
    type Error = anyhow::Error;

    fn exchange(
        &mut self,
        frame: &Frame<'_>,
        actions: &mut [Action],
        got: &mut [bool],
        until: Option<Instant>,
    ) -> anyhow::Result<Answers> {
        self.0.publish(frame)?;
        Ok(self.0.collect(frame.tick, frame.alive, actions, got, until)?)
    }

    fn kill(&mut self, i: usize) -> anyhow::Result<bool> {
        Ok(self.0.kill(i)?)
    }

    fn finish(&mut self, frame: &Frame<'_>) -> anyhow::Result<()> {
        self.0.publish(frame)?;
        let n = frame.alive.len();
        let _ = self.0.collect(BYE_TICK, frame.alive, &mut vec![Action::default(); n], &mut vec![false; n], None)?;
        Ok(())
    }
}

/// What the world-server does around each tick: stop when chapar is gone, pace for a viewer,
/// sample the agents' memory mid-run, record, time the tick.
struct ServerHooks {
    pacer: Pacer,
    pace_rx: std::sync::mpsc::Receiver<f64>,
    tap: Option<Tap>,
    pids: Vec<(String, i32)>,
    pid_rx: std::sync::mpsc::Receiver<(String, i32)>,
    sample_at: u64,
    memory: (f64, f64),
    /// The run's shared memory at the sample, MB.
    shm_mb: f64,
    run_id: String,
    tick_start: Instant,
    tick_us: Vec<f64>,
}

impl Hooks<anyhow::Error> for ServerHooks {
    fn before_tick(&mut self, tick: u64) -> anyhow::Result<()> {
        if chapar_bus::process::parent_gone() {
            return Err(anyhow::anyhow!("chapar is gone"));
        }
        let tap = &mut self.tap;
        self.pacer.wait(&self.pace_rx, &mut || {
            if let Some(tap) = tap.as_mut() {
                let _ = tap.flush();
            }
        })?;
        // Sampled before the tick's clock starts: reading every agent's /proc file and walking
        // the run's files (tens of thousands at a thousand agents) is not the tick's work.
        if tick == self.sample_at {
            self.memory = self.sample_memory();
            self.shm_mb = chapar_bus::RunEnv::shared_memory_bytes(&self.run_id) as f64 / 1e6;
        }
        self.tick_start = Instant::now();
        Ok(())
    }

    fn observe(&mut self, world: &World, delivery: &Delivery) -> anyhow::Result<()> {
        if let Some(tap) = self.tap.as_mut() {
            let mut snap = tap.blank();
            snap.capture(world, delivery);
            tap.send(snap).map_err(|e| anyhow::anyhow!("recording: {e}"))?;
        }
        Ok(())
    }

    fn after_tick(&mut self, _tick: u64) -> anyhow::Result<()> {
        self.tick_us.push(self.tick_start.elapsed().as_secs_f64() * 1e6);
        Ok(())
    }
}

impl ServerHooks {
    /// Mean resident and proportional set size of the agents' processes now (MB).
    fn sample_memory(&mut self) -> (f64, f64) {
        self.pids.extend(self.pid_rx.try_iter());
        let samples: Vec<(f64, f64)> = self.pids.iter().filter_map(|(_, pid)| memory_mb(*pid)).collect();
        if samples.is_empty() {
            return (0.0, 0.0);
        }
        let k = samples.len() as f64;
        (samples.iter().map(|m| m.0).sum::<f64>() / k, samples.iter().map(|m| m.1).sum::<f64>() / k)
    }
}

/// Where the timed ticks went: the link's share of them (`times`, taken right after the last
/// timed tick) and the rest, the world's own step, as means per tick. Not cut at zero: a link
/// part that counted time outside the ticks shows as a negative step.
fn tick_split(times: LinkTimes, tick_us: &[f64]) -> Option<TickSplit> {
    if tick_us.is_empty() {
        return None;
    }
    let per_tick = |d: Duration| d.as_secs_f64() * 1e6 / tick_us.len() as f64;
    let tick = tick_us.iter().sum::<f64>() / tick_us.len() as f64;
    let (frame, wake, reading, asleep) =
        (per_tick(times.frame), per_tick(times.wake), per_tick(times.reading), per_tick(times.asleep));
    Some(TickSplit {
        tick_us: tick,
        frame_us: frame,
        wake_us: wake,
        reading_us: reading,
        asleep_us: asleep,
        world_us: tick - frame - wake - reading - asleep,
    })
}

/// The IPC floor: the same frame size and lockstep barrier as a run, nothing computed (the
/// same hooks: pacing, the memory sample, timing). Returns the link's times over the timed
/// ticks (the goodbye aside).
fn floor_loop(link: &mut WorldLink, n: usize, ticks: u64, hooks: &mut ServerHooks) -> anyhow::Result<LinkTimes> {
    let sensors = vec![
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
    let (alive, delivery) = (vec![true; n], Delivery::default());
    let (mut actions, mut got) = (vec![Action::default(); n], vec![false; n]);
    for tick in 0..ticks {
        hooks.before_tick(tick)?;
        link.publish(&Frame { tick, over: false, sensors: &sensors, alive: &alive, delivery: &delivery })?;
        let _ = link.collect(tick, &alive, &mut actions, &mut got, None)?;
        hooks.after_tick(tick)?;
    }
    let times = link.times();
    link.publish(&Frame { tick: ticks, over: true, sensors: &sensors, alive: &alive, delivery: &delivery })?;
    let _ = link.collect(BYE_TICK, &alive, &mut actions, &mut got, None)?;
    Ok(times)
}

fn serve(sc: Arc<Scenario>, method: Method, env: RunEnv, opts: &Opts) -> anyhow::Result<RunResult> {
    let world = World::new(Arc::clone(&sc), method);
    let agents: Vec<_> = world.agents().iter().map(|a| a.agent).collect();
    let n = agents.len();
    let run_id = env.run_id().to_string();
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
        let _ = writeln!(out, "{}", chapar_view::control::READY).and_then(|()| out.flush());
    }
    // The launcher writes "NODE PID" lines on our stdin as it starts the agents.
    // A live viewer's launcher also writes "pace TICKS_PER_S" lines.
    let (tx, pid_rx) = std::sync::mpsc::channel::<(String, i32)>();
    let (pace_tx, pace_rx) = std::sync::mpsc::channel::<f64>();
    std::thread::spawn(move || {
        for line in std::io::stdin().lines().map_while(Result::ok) {
            let sent = match ToWorld::parse(&line) {
                Some(ToWorld::Pace(p)) => pace_tx.send(p).map_err(|_| ()),
                Some(ToWorld::Pid { node, pid }) => tx.send((node, pid)).map_err(|_| ()),
                None => Ok(()),
            };
            if sent.is_err() {
                break;
            }
        }
    });
    let tap = if opts.record.is_some() || opts.live {
        let outputs = TapOutputs { record: opts.record.clone(), live: opts.live };
        Some(Tap::start(&Scene::of(&world), outputs).map_err(|e| anyhow::anyhow!("recording: {e}"))?)
    } else {
        None
    };
    let mut pacer = Pacer { pace: None, next: Instant::now() };
    pacer.set(opts.pace.unwrap_or(f64::INFINITY));
    let pids = std::cell::RefCell::new(Vec::new());
    let never_joined = link.wait_for_agents(opts.timeout, &|| {
        let new: Vec<(String, i32)> = pid_rx.try_iter().collect();
        pids.borrow_mut().extend(new.iter().cloned());
        new
    })?;
    let startup_s = opts.process_start.elapsed().as_secs_f64();
    let ticks = sc.framework.run_ticks;
    let mut hooks = ServerHooks {
        pacer,
        pace_rx,
        tap,
        pids: pids.into_inner(),
        pid_rx,
        sample_at: ticks / 2,
        memory: (0.0, 0.0),
        shm_mb: 0.0,
        run_id,
        tick_start: Instant::now(),
        tick_us: Vec::with_capacity(ticks as usize),
    };
    let start = Instant::now();
    let cpu_start = cpu_seconds();
    let (mut result, times) = if opts.floor {
        let times = floor_loop(&mut link, n, ticks, &mut hooks)?;
        let quiet_waits = link.quiet_waits();
        let mut r = Runner::with_agents(world, Remote(link)).result();
        r.perf.quiet_waits = quiet_waits;
        r.ticks = ticks;
        r.mode = "floor".into();
        (r, times)
    } else {
        let mut runner = Runner::with_agents(world, Remote(link));
        if opts.realtime {
            runner = runner.realtime();
        }
        for i in never_joined {
            tracing::warn!(agent = %agents[i], "agent died before it joined; it fails at tick 0");
            runner.fail_before_joining(i);
        }
        runner.run_until(ticks, &mut hooks)?;
        let times = runner.agent_set().0.times();
        let mut r = runner.finish()?;
        r.perf.quiet_waits = runner.agent_set().0.quiet_waits();
        r.mode = if opts.realtime { "multi-process-realtime" } else { "multi-process" }.into();
        (r, times)
    };
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_s = cpu_seconds() - cpu_start;
    // In real time the runner sleeps out each tick's period: that is no step of the world's.
    let split = if opts.realtime { None } else { tick_split(times, &hooks.tick_us) };
    result.perf = Perf {
        startup_s,
        agent_rss_mb: hooks.memory.0,
        agent_pss_mb: hooks.memory.1,
        shm_mb: hooks.shm_mb,
        world_cpu_pct: 100.0 * cpu_s / wall_s.max(1e-9),
        detections: std::mem::take(&mut result.perf.detections),
        quiet_waits: result.perf.quiet_waits,
        split,
        ..Perf::from_ticks(wall_s, ticks, &mut hooks.tick_us)
    };
    if let Some(tap) = hooks.tap {
        let json = serde_json::to_string(&result).ok();
        tap.finish(json.as_deref()).map_err(|e| anyhow::anyhow!("recording: {e}"))?;
    }
    Ok(result)
}
