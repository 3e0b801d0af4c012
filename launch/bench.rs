//! `chapar bench`: performance figures, measured, never asserted. For each swarm size one row
//! per mode, the modes interleaved in one invocation:
//! - `multi-process`: the real thing, one process per agent;
//! - `in-process`: the same `core` code in one loop;
//! - `floor`: the same processes, frames and lockstep barrier, but no physics and no controller,
//!   so `multi-process / floor` is the overhead of our own code over the IPC it stands on;
//! - `record`: multi-process with `--record` (an MCAP file in a temporary directory), so
//!   `record / multi-process` is what a recording costs the lockstep loop;
//! - `barrier`: the physical limit: as many bare processes as the run has agents, woken each
//!   tick through one futex word and counting their answers into another, nothing else
//!   (`barrier.rs`), so `multi-process / barrier` is the whole tick as a multiple of what
//!   waking N processes costs on this machine;
//! - `ports`: that barrier carrying, each tick, a frame of 8 bytes to every process and an
//!   action of 8 bytes back from each over the run's iceoryx2 services and ports, nothing else,
//!   so `ports / barrier` is what the zero-copy carrier itself costs and `floor / ports` what
//!   our link, frames and decoding add.
//!
//! The arena and the spots scale with the number of workers (constant density): for N workers
//! the arena is 3·√(N/10) m square with 6·N/10 spots (the paper's 3 x 3 m and 6 spots at N = 10),
//! 3·N/10 couriers, and for method 3 a chain of stations 0.75 m apart across the middle (range
//! 0.8 m, each just reaching the next, as in the paper's scenario), for method 4 one omniscient
//! station whose range covers the arena.

use std::fmt::Write as _;
use std::sync::Arc;

use anyhow::anyhow;
use clap::Args;
use serde::Serialize;

use chapar_core::Scenario;
use chapar_core::metrics::{RunResult, TickSplit};
use chapar_core::scenario::Method;

use crate::Failure;
use crate::mp::{Launch, run_multi};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Swarm sizes (workers), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "10,50,100")]
    pub robots: Vec<u32>,
    /// Ticks per measurement.
    #[arg(long, default_value_t = 1000, value_parser = crate::args::ticks, allow_negative_numbers = true)]
    pub ticks: u64,
    #[arg(long, default_value = "decentralized", value_parser = |s: &str| s.parse::<Method>(), long_help = crate::run::method_help())]
    pub method: Method,
    /// Modes to measure, comma-separated: multi-process, in-process, floor (the same processes
    /// and lockstep, nothing computed), barrier (the bare wake-up of as many processes), ports
    /// (the barrier carrying a frame and the actions over iceoryx2, nothing else), record
    /// (multi-process writing an MCAP file), threads (in process on --threads threads).
    #[arg(long, value_delimiter = ',', default_value = "multi-process,in-process,floor,barrier,ports")]
    pub modes: Vec<String>,
    /// Threads of the `threads` mode (default: this machine's cores).
    #[arg(long, value_parser = crate::args::threads, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Also measure across machines (`docs/hosts.md`): a `multi-host` row, the run with the agents
    /// this hosts file places elsewhere on those hosts (with one host and the default placement,
    /// half of them), and a `wire` row, zenoh round trips through the first host of one frame's
    /// size out and its agents' answers back, measured in the same invocation.
    #[arg(long, value_name = "HOSTS.toml")]
    pub hosts: Option<std::path::PathBuf>,
    /// One JSON object per row instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also draw how the cost of a tick grows with the swarm: the tick (p50) per agent against
    /// the number of agents, a line per mode, into STEM.png and STEM.svg.
    #[arg(long, value_name = "STEM")]
    pub figure: Option<std::path::PathBuf>,
}

/// One row of the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub workers: u32,
    pub agents: usize,
    pub method: Method,
    pub mode: String,
    /// Threads of this process that stepped the agents (the `threads` mode; 1 for the others).
    pub threads: usize,
    pub ticks: u64,
    pub ticks_per_s: f64,
    pub tick_p50_us: f64,
    pub tick_p99_us: f64,
    pub startup_s: f64,
    pub agent_rss_mb: f64,
    pub agent_pss_mb: f64,
    /// The run's shared memory (iceoryx2 and the wake page), MB allocated.
    pub shm_mb: f64,
    pub world_cpu_pct: f64,
    /// Agents that failed during the measurement (a row with failures measured something else).
    pub failures: usize,
    /// A world-server's rows: where its tick went (`perf.split`).
    pub split: Option<TickSplit>,
}

/// A scenario of `n` workers at the paper's density.
pub fn scaled_scenario(n: u32, ticks: u64) -> String {
    let k = f64::from(n) / 10.0;
    let side = 3.0 * k.sqrt();
    let spots = ((6.0 * k).round() as u32).max(1);
    let couriers = ((3.0 * k).round() as u32).max(1);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "name = \"bench-{n}\"\n[framework]\nseed = 1\nrun_ticks = {ticks}\n[arena]\nwidth_m = {side}\nheight_m = {side}"
    );
    // Spots on a grid of cells, one in the middle of each of the first `spots` cells.
    let cols = (f64::from(spots).sqrt().ceil() as u32).max(1);
    let cell = side / f64::from(cols);
    for i in 0..spots {
        let (cx, cy) = (f64::from(i % cols) + 0.5, f64::from(i / cols) + 0.5);
        let color = if i % 2 == 0 { "green" } else { "black" };
        let _ = writeln!(s, "[[spots]]\ncenter_m = [{}, {}]\nsize_m = 0.3\ncolor = \"{color}\"", cx * cell, cy * cell);
    }
    let _ = writeln!(s, "[workers]\ncount = {n}\n[couriers]\ncount = {couriers}");
    let chain = ((side - 0.5) / 0.75).floor().max(1.0) as u32;
    for i in 0..chain {
        let _ = writeln!(
            s,
            "[[stations]]\ncenter_m = [{}, {}]\nrange_m = 0.8\nmethods = [\"decentralized\"]",
            0.25 + 0.75 * f64::from(i) + 0.375,
            side / 2.0 + 0.01
        );
    }
    let _ = writeln!(
        s,
        "[[stations]]\ncenter_m = [{}, {}]\nrange_m = {}\nomniscient = true\nmethods = [\"centralized\"]",
        side / 2.0,
        side / 2.0 + 0.01,
        side * 0.75
    );
    s
}

fn row(workers: u32, r: &RunResult, agents: usize, mode: &str, threads: usize) -> Row {
    let p = &r.perf;
    Row {
        workers,
        agents,
        method: r.method,
        mode: mode.into(),
        threads,
        ticks: r.ticks,
        ticks_per_s: p.ticks_per_s,
        tick_p50_us: p.tick_p50_us,
        tick_p99_us: p.tick_p99_us,
        startup_s: p.startup_s,
        agent_rss_mb: p.agent_rss_mb,
        agent_pss_mb: p.agent_pss_mb,
        shm_mb: p.shm_mb,
        world_cpu_pct: p.world_cpu_pct,
        failures: r.faults.len(),
        split: p.split,
    }
}

const MODES: [&str; 7] = ["multi-process", "in-process", "floor", "barrier", "ports", "record", "threads"];

/// The `barrier` row, or with `ports` the `ports` row.
fn barrier_row(workers: u32, agents: usize, method: Method, ticks: u64, ports: bool) -> Result<Row, Failure> {
    let m = crate::barrier::measure(agents, ticks, ports).map_err(Failure::Runtime)?;
    Ok(Row {
        workers,
        agents,
        method,
        mode: if ports { "ports" } else { "barrier" }.into(),
        threads: 1,
        ticks,
        ticks_per_s: m.perf.ticks_per_s,
        tick_p50_us: m.perf.tick_p50_us,
        tick_p99_us: m.perf.tick_p99_us,
        startup_s: m.startup_s,
        agent_rss_mb: 0.0,
        agent_pss_mb: 0.0,
        shm_mb: 0.0,
        world_cpu_pct: 0.0,
        failures: 0,
        split: None,
    })
}

/// The wire's floor for a multi-host tick: a zenoh round trip through the first host of as
/// many bytes as a frame of this swarm out (its agents' records; messages aside) and the
/// answers of the agents the host runs back (`chapar-host rtt`).
fn wire_row(
    workers: u32,
    agents: usize,
    method: Method,
    hosts: &std::path::Path,
    place: &[Option<usize>],
    ticks: u64,
) -> Result<Row, Failure> {
    use chapar_bus::frame::{ACTION_HEADER, AGENT_REC, HEADER};
    let remote = place.iter().filter(|p| **p == Some(0)).count();
    let out = HEADER + agents * AGENT_REC;
    let back = 16 + remote * (ACTION_HEADER + 16);
    let bin = chapar_bus::process::sibling("chapar-host").map_err(|e| Failure::Runtime(anyhow!(e)))?;
    let o = std::process::Command::new(&bin)
        .args(["rtt", "--bytes", &out.to_string(), "--reply-bytes", &back.to_string(), "--count", &ticks.to_string()])
        .arg("--hosts")
        .arg(hosts)
        .output()
        .map_err(|e| Failure::Runtime(anyhow!("cannot start {}: {e}", bin.display())))?;
    if !o.status.success() {
        return Err(Failure::Runtime(anyhow!("chapar-host rtt failed: {}", String::from_utf8_lossy(&o.stderr))));
    }
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).map_err(|e| Failure::Runtime(e.into()))?;
    let p50 = v["p50_us"].as_f64().unwrap_or(f64::NAN);
    Ok(Row {
        workers,
        agents,
        method,
        mode: "wire".into(),
        threads: 1,
        ticks,
        ticks_per_s: 1e6 / p50,
        tick_p50_us: p50,
        tick_p99_us: v["p99_us"].as_f64().unwrap_or(f64::NAN),
        startup_s: 0.0,
        agent_rss_mb: 0.0,
        agent_pss_mb: 0.0,
        shm_mb: 0.0,
        world_cpu_pct: 0.0,
        failures: 0,
        split: None,
    })
}

pub fn run(args: &BenchArgs) -> Result<(), Failure> {
    for m in &args.modes {
        if !MODES.contains(&m.as_str()) {
            return Err(Failure::Input(anyhow!("--modes: unknown mode `{m}` ({})", MODES.join(", "))));
        }
    }
    let cores = std::thread::available_parallelism().map_or(1, usize::from).min(chapar_core::crew::MAX_THREADS);
    let threads = args.threads.unwrap_or(cores);
    let dir = std::env::temp_dir().join(format!("chapar-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Failure::Runtime(e.into()))?;
    let mut rows = Vec::new();
    if !args.json {
        println!(
            "| workers | agents | mode | ticks/s | tick p50 µs | tick p99 µs | start-up s | RSS MB/agent | PSS MB/agent | shm MB | world CPU % |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
    }
    for &n in &args.robots {
        let path = dir.join(format!("bench-{n}.toml"));
        std::fs::write(&path, scaled_scenario(n.max(1), args.ticks)).map_err(|e| Failure::Runtime(e.into()))?;
        let sc = Scenario::load(&path)?;
        let agents = sc.agent_list(args.method).len();
        let recording = dir.join(format!("bench-{n}.mcap"));
        let mut modes = args.modes.clone();
        let mut hosted = None;
        if let Some(hosts) = &args.hosts {
            hosted = Some((hosts.as_path(), crate::mp::check_hosts(hosts, &sc, args.method)?));
            modes.extend(["multi-host".to_string(), "wire".to_string()]);
        }
        for mode in &modes {
            if let ("wire", Some((hosts, place))) = (mode.as_str(), &hosted) {
                let r = wire_row(n, agents, args.method, hosts, place, args.ticks)?;
                print_row(&r, args.json)?;
                rows.push(r);
                continue;
            }
            if mode == "barrier" || mode == "ports" {
                let r = barrier_row(n, agents, args.method, args.ticks, mode == "ports")?;
                print_row(&r, args.json)?;
                rows.push(r);
                continue;
            }
            let result = match mode.as_str() {
                "in-process" => crate::run::run_in_process(Arc::new(sc.clone()), args.method, None, 1)?,
                "threads" => crate::run::run_in_process(Arc::new(sc.clone()), args.method, None, threads)?,
                m => run_multi(&Launch {
                    scenario_path: &path,
                    scenario: &sc,
                    method: args.method,
                    seed: 1,
                    ticks: Some(args.ticks),
                    run_id: None,
                    realtime: false,
                    kills: &[],
                    hooks: &[],
                    reply_deadline: None,
                    floor: m == "floor",
                    record: (m == "record").then_some(recording.as_path()),
                    hosts: if m == "multi-host" { args.hosts.as_deref() } else { None },
                })?,
            };
            let r = row(n, &result, agents, mode, if mode == "threads" { threads } else { 1 });
            print_row(&r, args.json)?;
            rows.push(r);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Some(stem) = &args.figure {
        let mut modes = args.modes.clone();
        if args.hosts.is_some() {
            modes.extend(["multi-host".to_string(), "wire".to_string()]);
        }
        figure(stem, &rows, &modes).map_err(Failure::Runtime)?;
    }
    if !args.json {
        for &n in &args.robots {
            let get = |m: &str| rows.iter().find(|r| r.workers == n && r.mode == m).map(|r| r.tick_p50_us);
            if let (Some(mp), Some(fl)) = (get("multi-process"), get("floor")) {
                println!("\n{n} workers: multi-process tick / floor tick (p50) = {:.2}", mp / fl.max(1e-9));
            }
            if let (Some(mh), Some(w), Some(mp)) = (get("multi-host"), get("wire"), get("multi-process")) {
                println!(
                    "{n} workers: multi-host tick / (wire round trip + multi-process tick) (p50) = {:.2}",
                    mh / (w + mp).max(1e-9)
                );
            }
            if let (Some(one), Some(many)) = (get("in-process"), get("threads")) {
                println!(
                    "{n} workers: in-process tick / tick on {threads} threads (p50) = {:.2}",
                    one / many.max(1e-9)
                );
            }
            if let Some(b) = get("barrier") {
                for m in ["multi-process", "floor", "ports"] {
                    if let Some(t) = get(m) {
                        println!("{n} workers: {m} tick / barrier tick (p50) = {:.2}", t / b.max(1e-9));
                    }
                }
            }
            if let (Some(fl), Some(p)) = (get("floor"), get("ports")) {
                println!("{n} workers: floor tick / ports tick (p50) = {:.2}", fl / p.max(1e-9));
            }
            if let (Some(mp), Some(p)) = (get("multi-process"), get("ports")) {
                println!("{n} workers: multi-process tick / ports tick (p50) = {:.2}", mp / p.max(1e-9));
            }
            for r in rows.iter().filter(|r| r.workers == n) {
                if let Some(s) = &r.split {
                    println!(
                        "{n} workers, {}: the world's tick, {:.0} µs (mean) = frame {:.0} + wake-up call {:.0} + reading answers {:.0} + asleep {:.0} + the world's step {:.0}",
                        r.mode, s.tick_us, s.frame_us, s.wake_us, s.reading_us, s.asleep_us, s.world_us
                    );
                }
            }
        }
    }
    Ok(())
}

fn print_row(r: &Row, json: bool) -> Result<(), Failure> {
    if json {
        println!("{}", serde_json::to_string(r).map_err(|e| Failure::Runtime(e.into()))?);
    } else {
        println!(
            "| {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.2} | {:.1} | {:.1} | {:.1} | {:.0} |",
            r.workers,
            r.agents,
            r.mode,
            r.ticks_per_s,
            r.tick_p50_us,
            r.tick_p99_us,
            r.startup_s,
            r.agent_rss_mb,
            r.agent_pss_mb,
            r.shm_mb,
            r.world_cpu_pct
        );
    }
    Ok(())
}

/// The tick (p50) per agent against the number of agents, a line per mode.
fn figure(stem: &std::path::Path, rows: &[Row], modes: &[String]) -> anyhow::Result<()> {
    let mut agents: Vec<usize> = rows.iter().map(|r| r.agents).collect();
    agents.sort_unstable();
    agents.dedup();
    let x: Vec<String> = agents.iter().map(|a| a.to_string()).collect();
    let series = modes
        .iter()
        .enumerate()
        .map(|(k, mode)| crate::plots::Series {
            name: mode.clone(),
            color: crate::plots::color(k),
            points: agents
                .iter()
                .map(|&a| {
                    let per_agent: Vec<f64> = rows
                        .iter()
                        .filter(|r| r.agents == a && &r.mode == mode)
                        .map(|r| r.tick_p50_us / a.max(1) as f64)
                        .collect();
                    crate::stats::Estimate::of(&per_agent).into()
                })
                .collect(),
        })
        .collect::<Vec<_>>();
    crate::plots::lines(
        stem,
        "Cost of a tick per agent (p50 tick / agents)",
        "µs per agent per tick",
        &x,
        &series,
        crate::plots::YAxis::Free,
    )
}
