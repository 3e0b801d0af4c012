//! `chapar run`: one or more runs of a scenario, as JSON lines or a human summary.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::anyhow;
use clap::Args;

use chapar_bus::Behaviour;
use chapar_core::Scenario;
use chapar_core::metrics::{Perf, RunResult};
use chapar_core::runner::Simulation;
use chapar_core::scenario::{AgentRef, Method};
use chapar_core::view::Scene;
use chapar_view::{Tap, TapOutputs};

use crate::Failure;

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Task-allocation method, by name or number; defaults to the scenario's `[method] name`.
    #[arg(long, value_parser = parse_method, long_help = method_help())]
    pub method: Option<Method>,
    /// Seed of the first run; defaults to the scenario's `framework.seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Number of runs, with seeds seed, seed+1, ...
    #[arg(long, default_value_t = 1, value_parser = crate::args::runs, allow_negative_numbers = true)]
    pub runs: u32,
    /// Run length in ticks; defaults to the scenario's `framework.run_ticks`.
    #[arg(long, value_parser = crate::args::ticks, allow_negative_numbers = true)]
    pub ticks: Option<u64>,
    /// Step every controller in this one process instead of one process per agent.
    #[arg(long)]
    pub in_process: bool,
    /// With --in-process: sense and step the agents on this many threads (the results are the
    /// same whatever the number).
    #[arg(long, default_value_t = 1, value_parser = crate::args::threads, allow_negative_numbers = true)]
    pub threads: usize,
    /// Print one JSON object per run on stdout.
    #[arg(long)]
    pub json: bool,
    /// lockstep: the world waits for every agent each tick (deterministic); realtime: the world
    /// ticks on the wall clock and late agents keep their last command.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    pub mode: Mode,
    /// Fail an agent at a tick by killing its process: worker:3@400, courier:1@300,
    /// station:2@600, random-worker:3@200..800 (drawn from the seed). Repeatable.
    #[arg(long = "kill", value_name = "SPEC")]
    pub kill: Vec<String>,
    /// Test hook: run this agent with another behaviour than its controller:
    /// `worker:3=hostile`, `worker:2=exit-before-joining`, `worker:4=stop-at=50`. Repeatable.
    #[arg(long = "hook", hide = true, value_parser = parse_hook)]
    pub hooks: Vec<(AgentRef, Behaviour)>,
    /// Test hook: how long the world waits for a silent agent before failing it (ms).
    #[arg(long, hide = true)]
    pub reply_deadline_ms: Option<u64>,
    /// Name the run's iceoryx2 resources (default: a fresh id). For tests and debugging.
    #[arg(long, hide = true)]
    pub run_id: Option<String>,
    /// Run agents on other machines too (`docs/hosts.md`): the hosts file names them (zenoh
    /// endpoints of their `chapar-host serve`), the shared credentials, and who runs where.
    #[arg(long, value_name = "HOSTS.toml")]
    pub hosts: Option<PathBuf>,
    /// Record the run as MCAP (Foxglove, Lichtblick; `chapar render`, `chapar view`). With
    /// --runs N each run gets its own file, the seed before the extension (run.s7.mcap).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Watch the run in a browser: serves a page on 127.0.0.1 (the URL is printed). The page
    /// stays up after the run, as a replay, until Ctrl-C.
    #[arg(long)]
    pub view: bool,
    /// The viewer's port (0: any free one).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// With --view: ticks per second to start at (`max`: unpaced); default 8x real time. The
    /// page's controls change it; pacing never changes the result.
    #[arg(long, value_parser = parse_pace)]
    pub pace: Option<f64>,
}

/// A starting pace: as the viewer's, but not 0 (a run cannot start paused from the command line).
fn parse_pace(s: &str) -> Result<f64, String> {
    match chapar_view::control::parse_pace(s)? {
        0.0 => Err(format!(
            "`{}` is not a pace to start at ({} or more ticks per second, or `max`)",
            s.trim(),
            chapar_view::control::MIN_PACE
        )),
        v => Ok(v),
    }
}

/// The recording file of the run with `seed`: `path` itself for a single run.
fn record_path(path: &Path, seed: u64, runs: u32) -> PathBuf {
    if runs == 1 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or_else(|| "mcap".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}.s{seed}.{ext}"))
}

/// Fail early (exit 2) when the recording cannot be written, before any process starts.
fn check_writable(path: &Path) -> Result<(), Failure> {
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map(drop)
        .map_err(|e| Failure::Input(anyhow!("--record {}: cannot write: {e}", path.display())))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Lockstep,
    Realtime,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse()
}

/// `--method`'s long help: every registered method, a line each.
pub fn method_help() -> String {
    format!(
        "Task-allocation method, by name or number; defaults to the scenario's `[method] name`:\n{}",
        Method::help()
    )
}

fn parse_hook(s: &str) -> Result<(AgentRef, Behaviour), String> {
    chapar_bus::behaviour::parse_hook(s)
}

pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let mut base = Scenario::load(&args.scenario)?;
    for spec in &args.kill {
        base.add_fault(spec).map_err(|e| Failure::Input(anyhow!("--kill {e}")))?;
    }
    if args.in_process && !args.hooks.is_empty() {
        return Err(Failure::Input(anyhow!("--hook needs the multi-process runtime")));
    }
    if let Some((who, _)) = args.hooks.iter().find(|(who, _)| !base.has_agent(*who)) {
        return Err(Failure::Input(anyhow!("--hook: there is no {who} in {}", args.scenario.display())));
    }
    if args.in_process && args.mode == Mode::Realtime {
        return Err(Failure::Input(anyhow!("--mode realtime needs the multi-process runtime (drop --in-process)")));
    }
    if args.threads > 1 && !args.in_process {
        return Err(Failure::Input(anyhow!(
            "--threads steps the agents of one process: add --in-process (without it every agent is a process of its own)"
        )));
    }
    if args.view {
        if args.in_process {
            return Err(Failure::Input(anyhow!("--view needs the multi-process runtime (drop --in-process)")));
        }
        if args.runs > 1 {
            return Err(Failure::Input(anyhow!("--view shows one run: drop --runs")));
        }
        if args.mode == Mode::Realtime {
            return Err(Failure::Input(anyhow!("--view paces the run itself: drop --mode realtime")));
        }
    } else if args.pace.is_some() {
        return Err(Failure::Input(anyhow!("--pace paces a viewed run: add --view")));
    }
    let method = args.method.unwrap_or(base.method.method);
    if let Some(path) = &args.hosts {
        if args.in_process {
            return Err(Failure::Input(anyhow!("--hosts needs the multi-process runtime (drop --in-process)")));
        }
        crate::mp::check_hosts(path, &base, method)?;
    }
    let mut checked = base.clone();
    if let Some(t) = args.ticks {
        checked.framework.run_ticks = t;
    }
    checked.check_faults_for(method).map_err(|e| Failure::Input(anyhow!("{}: {e}", args.scenario.display())))?;
    let first_seed = args.seed.unwrap_or(base.framework.seed);
    for k in 0..u64::from(args.runs) {
        let mut sc = base.clone();
        sc.framework.seed = first_seed.wrapping_add(k);
        if let Some(t) = args.ticks {
            sc.framework.run_ticks = t;
        }
        let record = args.record.as_deref().map(|p| record_path(p, sc.framework.seed, args.runs));
        if let Some(p) = &record {
            check_writable(p)?;
        }
        let launch = crate::mp::Launch {
            scenario_path: &args.scenario,
            scenario: &sc,
            method,
            seed: sc.framework.seed,
            ticks: args.ticks,
            run_id: args.run_id.clone(),
            realtime: args.mode == Mode::Realtime,
            kills: &args.kill,
            hooks: &args.hooks,
            floor: false,
            reply_deadline: args.reply_deadline_ms.map(std::time::Duration::from_millis),
            record: record.as_deref(),
            hosts: args.hosts.as_deref(),
        };
        if args.view {
            let pace = args.pace.unwrap_or(8.0 / sc.framework.control_period_s);
            return crate::viewer::run_viewed(&launch, args.port, pace, |r| print_result(args.json, r));
        }
        let report = if args.in_process {
            run_in_process(Arc::new(sc), method, record.as_deref(), args.threads)?
        } else {
            crate::mp::run_multi(&launch)?
        };
        print_result(args.json, &report)?;
    }
    Ok(())
}

fn print_result(json: bool, report: &RunResult) -> Result<(), Failure> {
    if json {
        let line = serde_json::to_string(report).map_err(|e| Failure::Runtime(e.into()))?;
        println!("{line}");
    } else {
        print_human(report);
    }
    Ok(())
}

/// A whole run in this process; with `record`, written to that MCAP file as the world-server
/// would write it.
/// With `threads` above one, the agents are sensed and stepped on that many threads.
pub fn run_in_process(
    sc: Arc<Scenario>,
    method: Method,
    record: Option<&Path>,
    threads: usize,
) -> Result<RunResult, Failure> {
    if let Some(p) = sc.workers.controller.as_ref().or(sc.couriers.controller.as_ref()) {
        return Err(Failure::Input(anyhow!(
            "the scenario names a controller of its own ({}): it runs as its own process; drop --in-process",
            p.display()
        )));
    }
    let start = Instant::now();
    let mut sim = Simulation::new(Arc::clone(&sc), method)
        .with_threads(threads)
        .map_err(|e| Failure::Runtime(anyhow!("cannot start {threads} threads: {e}")))?;
    let startup_s = start.elapsed().as_secs_f64();
    let rec_err = |e: chapar_view::record::RecordError| Failure::Runtime(anyhow!("recording: {e}"));
    let mut tap = match record {
        Some(p) => {
            let outputs = TapOutputs { record: Some(p.to_path_buf()), live: false };
            Some(Tap::start(&Scene::of(sim.world()), outputs).map_err(rec_err)?)
        }
        None => None,
    };
    let loop_start = Instant::now();
    let mut tick_us = Vec::with_capacity(sc.framework.run_ticks as usize);
    while sim.world().tick() < sc.framework.run_ticks {
        let t = Instant::now();
        match tap.as_mut() {
            Some(tap) => {
                let mut snap = tap.blank();
                sim.step_with(|w, d| snap.capture(w, d));
                tap.send(snap).map_err(rec_err)?;
            }
            None => sim.step(),
        }
        tick_us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let wall_s = loop_start.elapsed().as_secs_f64();
    let mut result = sim.result();
    result.mode = if threads > 1 { format!("in-process on {threads} threads") } else { "in-process".into() };
    result.perf = Perf { startup_s, ..Perf::from_ticks(wall_s, result.ticks, &mut tick_us) };
    if let Some(tap) = tap {
        let json = serde_json::to_string(&result).ok();
        tap.finish(json.as_deref()).map_err(rec_err)?;
    }
    Ok(result)
}

fn print_human(r: &RunResult) {
    let b = &r.before_threshold;
    let a = &r.after_threshold;
    let pct = a.absorption_pct.map_or("-".to_string(), |p| format!("{p:.1} %"));
    println!(
        "{} / {} / seed {}: {} ticks ({} mode, {:.0} ticks/s)",
        r.scenario, r.method, r.seed, r.ticks, r.mode, r.perf.ticks_per_s
    );
    println!(
        "  before tick {}: {} successful, {} green spots found, {} deployed in green",
        r.threshold_tick, b.successful, b.green_spots_found, b.deployed_in_green
    );
    println!(
        "  after: {} of {} unsuccessful absorbed ({pct}); {} found a spot between decisions instead",
        a.absorbed, a.unsuccessful, a.found_between_decisions
    );
    let spots: Vec<String> = r.spots.iter().map(|s| format!("{}/{}", s.deployed_at_end, s.capacity)).collect();
    println!(
        "  spots at end: [{}], {} saturation events, {} collisions, {} radio deliveries",
        spots.join(" "),
        r.coverage.saturation_events,
        r.collisions,
        r.radio.deliveries
    );
}
