//! `chapar soak`: chaos runs. Every run gets random planned kills (any agent: workers, couriers,
//! stations, at random ticks) and, every other run, one unplanned SIGKILL from outside at a
//! random moment. Every run must complete, and nothing may be left behind: the command reports
//! runs completed, kills done, leaked processes and leaked shared-memory files, and fails
//! (exit 1) if any run failed or anything leaked.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::anyhow;
use clap::Args;

use chapar_bus::RunEnv;
use chapar_core::Scenario;
use chapar_core::rng::Rng;
use chapar_core::scenario::{Method, Role};

use crate::Failure;
use crate::mp::{Launch, new_run_id, run_multi};

#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Number of runs.
    #[arg(long, default_value_t = 100, value_parser = crate::args::runs, allow_negative_numbers = true)]
    pub runs: u32,
    /// Planned kills per run.
    #[arg(long, default_value_t = 3)]
    pub kills: u32,
    /// Run length in ticks.
    #[arg(long, default_value_t = 1000, value_parser = crate::args::soak_ticks, allow_negative_numbers = true)]
    pub ticks: u64,
    /// Seed of run 0; run k uses seed + k (and draws its kills from it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scenario (default: the paper's experiment 2, built in).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

/// Processes whose command line names the run.
pub fn processes_of(run_id: &str) -> Vec<i32> {
    let needle = format!("--run {run_id}");
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let pid: i32 = e.file_name().to_string_lossy().parse().ok()?;
            let raw = std::fs::read(e.path().join("cmdline")).ok()?;
            let cmd = String::from_utf8_lossy(&raw).replace('\0', " ");
            cmd.contains(&needle).then_some(pid)
        })
        .collect()
}

pub fn run(args: &SoakArgs) -> Result<(), Failure> {
    let dir = std::env::temp_dir().join(format!("chapar-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Failure::Runtime(e.into()))?;
    let path = match &args.scenario {
        Some(p) => p.clone(),
        None => {
            let p = dir.join("exp2-3g3b.toml");
            std::fs::write(&p, crate::sweep::PAPER_SCENARIOS[4].1).map_err(|e| Failure::Runtime(e.into()))?;
            p
        }
    };
    let base = Scenario::load(&path)?;
    let (mut completed, mut failed_runs) = (0u32, Vec::new());
    let (mut planned, mut planned_done, mut external, mut external_detected) = (0u64, 0u64, 0u64, 0u64);
    let mut preempted = 0u64;
    let (mut leaked_procs, mut leaked_files) = (0usize, 0usize);
    let started = Instant::now();
    for r in 0..args.runs {
        let mut rng = Rng::stream(args.seed, 0x50a6, u64::from(r));
        let method = Method::all().cycle().nth(r as usize).unwrap_or(Method::STATIC);
        let seed = args.seed.wrapping_add(u64::from(r));
        let sc = base.clone().with_overrides(Some(seed), Some(args.ticks));
        let mut agents = sc.agent_list(method);
        rng.shuffle(&mut agents);
        let targets: Vec<(String, u64)> =
            agents.iter().take(args.kills as usize).map(|a| (a.to_string(), 1 + rng.below(args.ticks - 1))).collect();
        let kills: Vec<String> = agents
            .iter()
            .zip(&targets)
            .map(|(a, (_, tick))| {
                let role = if a.role == Role::Worker { "robot" } else { a.role.name() };
                format!("{role}:{}@{tick}", a.id)
            })
            .collect();
        planned += kills.len() as u64;
        let run_id = new_run_id();
        let outside = r % 2 == 1;
        let delay = Duration::from_millis(20 + rng.below(100));
        let pick = rng.below(1000) as usize;
        let killer = outside.then(|| {
            let run_id = run_id.clone();
            std::thread::spawn(move || {
                let start = Instant::now();
                while start.elapsed() < delay {
                    std::thread::sleep(Duration::from_millis(5));
                }
                // Any agent process of the run (not the world-server).
                let mut pids: Vec<i32> = processes_of(&run_id)
                    .into_iter()
                    .filter(|pid| {
                        std::fs::read(format!("/proc/{pid}/cmdline"))
                            .map(|c| !String::from_utf8_lossy(&c).contains("world-server"))
                            .unwrap_or(false)
                    })
                    .collect();
                pids.sort_unstable();
                if pids.is_empty() {
                    return false;
                }
                let pid = pids[pick % pids.len()];
                nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL).is_ok()
            })
        });
        let result = run_multi(&Launch {
            scenario_path: &path,
            scenario: &sc,
            method,
            seed,
            ticks: Some(args.ticks),
            run_id: Some(run_id.clone()),
            realtime: false,
            kills: &kills,
            hooks: &[],
            reply_deadline: None,
            floor: false,
            record: None,
            hosts: None,
        });
        let killed_outside = killer.map(|k| k.join().unwrap_or(false)).unwrap_or(false);
        match result {
            Ok(res) => {
                completed += 1;
                planned_done += res.faults.iter().filter(|f| f.planned).count() as u64;
                // A planned kill whose target had already died from outside is not executed.
                preempted += targets
                    .iter()
                    .filter(|(t, tick)| res.faults.iter().any(|f| !f.planned && f.target == *t && f.tick <= *tick))
                    .count() as u64;
                if killed_outside {
                    external += 1;
                    external_detected += u64::from(res.faults.iter().any(|f| !f.planned));
                }
            }
            Err(Failure::Input(e) | Failure::Runtime(e)) => {
                failed_runs.push(format!("run {r} ({method}, {kills:?}): {e:#}"))
            }
        }
        // Give the kernel a moment to reap, then look for anything left behind.
        let procs = if crate::util_wait(Duration::from_secs(2), || processes_of(&run_id).is_empty()) {
            0
        } else {
            processes_of(&run_id).len()
        };
        leaked_procs += procs;
        leaked_files += RunEnv::leftovers(&run_id).len();
        RunEnv::wipe(&run_id);
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!("soak: {completed} of {} runs completed in {:.1} s", args.runs, started.elapsed().as_secs_f64());
    println!(
        "soak: planned kills {planned_done} of {planned} executed ({preempted} pre-empted: the target had died from outside before)"
    );
    println!(
        "soak: kills from outside {external}, detected as failures {external_detected} (one that lands after the last tick leaves nothing to detect)"
    );
    println!("soak: leaked processes: {leaked_procs}");
    println!("soak: leaked shared-memory files: {leaked_files}");
    for f in &failed_runs {
        println!("soak: FAILED {f}");
    }
    // A kill from outside that lands after the world's last tick is not a failure of the run.
    if !failed_runs.is_empty() || leaked_procs > 0 || leaked_files > 0 || planned_done + preempted != planned {
        return Err(Failure::Runtime(anyhow!("the soak found problems (see above)")));
    }
    Ok(())
}
