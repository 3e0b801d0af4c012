//! `chapar experiment`: a sweep of runs, several at a time, each multi-process with its own
//! iceoryx2 prefix; resumable and loss-free; then CSV, a summary beside the paper's claims, and
//! figures.
//!
//! Files in the output directory:
//! - `params.json`: the sweep; a different sweep in the same directory is refused (`--force`
//!   starts over);
//! - `runs.jsonl`: one line per finished run, appended whole and flushed as soon as the run ends
//!   (a run is either in the file or will be run again);
//! - `<experiment>.csv`, `summary.md`, figures (`*.png`, `*.svg`): rebuilt from `runs.jsonl` at
//!   the end of every invocation.

use std::collections::{BTreeMap, VecDeque};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Instant;

use anyhow::{Context, anyhow};
use clap::Args;
use serde::{Deserialize, Serialize};

use chapar_core::Scenario;
use chapar_core::metrics::RunResult;
use chapar_core::scenario::Method;

use crate::Failure;
use crate::sweep::{self, Sweep};

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// `paper` (the paper's two experiments), `robustness` (failures, PAPER F1, PAPER F2, PAPER F3),
    /// `sensitivity` (each value of ours varied on its own, PAPER X3), `scale`
    /// (swarm size, PAPER F4), `ablation` (every registered method on experiment 2's scenario,
    /// ours beside the paper's), or a sweep file (SWEEP.toml).
    pub what: String,
    /// Runs per configuration (default 100, scale 5). The paper ran 10 (PAPER E7): the
    /// paper's summary judges its claims on the first 10 runs and on all of them (PAPER X5).
    #[arg(long, value_parser = crate::args::runs, allow_negative_numbers = true)]
    pub runs: Option<u32>,
    /// Runs at the same time (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (default: results/<sweep name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of run 0; run k uses seed + k.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run length in ticks (default: each scenario's).
    #[arg(long, value_parser = crate::args::ticks, allow_negative_numbers = true)]
    pub ticks: Option<u64>,
    /// Start over in an output directory that holds another sweep.
    #[arg(long)]
    pub force: bool,
    /// Run every configuration in-process instead of one process per agent (faster, same results).
    #[arg(long)]
    pub in_process: bool,
    /// Swarm sizes (workers) of `experiment scale`.
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<u32>>,
    /// Run agents on other machines too, as `chapar run --hosts` (`docs/hosts.md`).
    #[arg(long, value_name = "HOSTS.toml")]
    pub hosts: Option<PathBuf>,
}

/// One run to do.
#[derive(Debug, Clone)]
struct Job {
    config: usize,
    run: u32,
    seed: u64,
}

/// A finished run as stored in `runs.jsonl`, one JSON object per line: the result, with its
/// place in the sweep. Read back as this type, so that a field renamed in the result is an
/// error when an old file is read, not a measure that silently goes missing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub experiment: String,
    pub env: String,
    pub run: u32,
    #[serde(flatten)]
    pub result: RunResult,
}

/// A finished run with its place in the sweep.
pub fn record(sweep: &Sweep, config: usize, run: u32, result: RunResult) -> RunRecord {
    let c = &sweep.configs[config];
    RunRecord { experiment: c.experiment.clone(), env: c.env.clone(), run, result }
}

fn key_of(r: &RunRecord) -> (String, String, Method, u32) {
    (r.experiment.clone(), r.env.clone(), r.result.method, r.run)
}

/// Read `runs.jsonl`, dropping a torn last line (a run interrupted while being written). A
/// complete line that is not a run of this version's result is an error naming the line.
fn load_runs(path: &Path) -> anyhow::Result<Vec<RunRecord>> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(Vec::new()) };
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    if complete.len() != text.len() {
        std::fs::write(path, complete).with_context(|| format!("repair {}", path.display()))?;
    }
    complete
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| {
                anyhow!(
                    "{} line {}: not a run of this chapar's result ({e}); written by another version? --force starts over",
                    path.display(),
                    i + 1
                )
            })
        })
        .collect()
}

pub fn run(args: &ExperimentArgs) -> Result<(), Failure> {
    let kind = match args.what.as_str() {
        "paper" => crate::report::Kind::Paper,
        "robustness" => crate::report::Kind::Robustness,
        "scale" => crate::report::Kind::Scale,
        "sensitivity" => crate::report::Kind::Sensitivity,
        "ablation" => crate::report::Kind::Ablation,
        _ => crate::report::Kind::Sweep,
    };
    if kind == crate::report::Kind::Sweep && !Path::new(&args.what).is_file() {
        return Err(Failure::Input(anyhow!(
            "`{}` is neither a built-in experiment (paper, robustness, scale, sensitivity, ablation) nor a sweep file (docs/sweep.md)",
            args.what
        )));
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let name = if kind != crate::report::Kind::Sweep {
            args.what.clone()
        } else {
            Path::new(&args.what).file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
        };
        PathBuf::from("results").join(name)
    });
    std::fs::create_dir_all(&out).with_context(|| format!("create {}", out.display())).map_err(Failure::Runtime)?;
    let sweep = if kind == crate::report::Kind::Paper {
        sweep::paper(&out, args.runs.unwrap_or(sweep::DEFAULT_RUNS).max(1), args.seed.unwrap_or(1), args.ticks)?
    } else if kind == crate::report::Kind::Robustness {
        sweep::robustness(&out, args.runs.unwrap_or(sweep::DEFAULT_RUNS).max(1), args.seed.unwrap_or(1), args.ticks)?
    } else if kind == crate::report::Kind::Ablation {
        sweep::ablation(&out, args.runs.unwrap_or(sweep::DEFAULT_RUNS).max(1), args.seed.unwrap_or(1), args.ticks)?
    } else if kind == crate::report::Kind::Sensitivity {
        sweep::sensitivity(&out, args.runs.unwrap_or(sweep::DEFAULT_RUNS).max(1), args.seed.unwrap_or(1), args.ticks)?
    } else if kind == crate::report::Kind::Scale {
        let sizes = args.sizes.clone().unwrap_or_else(|| sweep::SCALE_SIZES.to_vec());
        sweep::scale(&out, &sizes, args.runs.unwrap_or(5).max(1), args.seed.unwrap_or(1), args.ticks)?
    } else {
        sweep::from_file(Path::new(&args.what), &out, args.runs, args.seed, args.ticks)?
    };
    // Every configuration's planned failures must hit somebody: checked before any run starts.
    for c in &sweep.configs {
        let mut sc = Scenario::load(&out.join(&c.scenario))?.with_overrides(None, sweep.ticks);
        for k in &c.kills {
            sc.add_fault(k).map_err(|e| Failure::Input(anyhow!("{} / {}: --kill {e}", c.env, c.method)))?;
        }
        sc.check_faults_for(c.method).map_err(|e| Failure::Input(anyhow!("{} / {}: {e}", c.env, c.method)))?;
    }
    let params_path = out.join("params.json");
    let runs_path = out.join("runs.jsonl");
    let params = serde_json::to_string_pretty(&sweep).map_err(|e| Failure::Runtime(e.into()))?;
    // Compared as sweeps, not as text, so that a field added later (with its default) does not
    // make an old directory look different.
    match std::fs::read_to_string(&params_path) {
        Ok(old) if serde_json::from_str::<Sweep>(&old).ok().as_ref() != Some(&sweep) => {
            if !args.force {
                return Err(Failure::Input(anyhow!(
                    "{} holds results of different parameters ({}); use another --out, or --force to start over",
                    out.display(),
                    params_path.display()
                )));
            }
            let _ = std::fs::remove_file(&runs_path);
        }
        _ => {}
    }
    std::fs::write(&params_path, &params).map_err(|e| Failure::Runtime(e.into()))?;

    let done = load_runs(&runs_path).map_err(Failure::Input)?;
    let finished: std::collections::BTreeSet<_> = done.iter().map(key_of).collect();
    let mut todo = VecDeque::new();
    for (ci, c) in sweep.configs.iter().enumerate() {
        for run in 0..sweep.runs {
            let key = (c.experiment.clone(), c.env.clone(), c.method, run);
            if !finished.contains(&key) {
                todo.push_back(Job { config: ci, run, seed: sweep.seed.wrapping_add(u64::from(run)) });
            }
        }
    }
    let total = sweep.configs.len() * sweep.runs as usize;
    eprintln!(
        "experiment {}: {} of {total} runs to do ({} already in {})",
        sweep.name,
        todo.len(),
        total - todo.len(),
        runs_path.display()
    );
    let started = Instant::now();
    if args.hosts.is_some() && args.in_process {
        return Err(Failure::Input(anyhow!("--hosts needs the multi-process runtime (drop --in-process)")));
    }
    let executed = execute(&sweep, &out, todo, args.jobs, args.in_process, args.hosts.as_deref(), &runs_path)?;
    let wall = started.elapsed().as_secs_f64();
    let all = load_runs(&runs_path).map_err(Failure::Input)?;
    crate::report::write_all(&sweep, &out, &all, kind).map_err(Failure::Runtime)?;
    eprintln!("experiment {}: ran {executed} runs in {wall:.1} s; results in {}", sweep.name, out.display());
    Ok(())
}

/// Agent processes per core that parallel runs may have in flight together. A lockstep run of
/// hundreds of processes needs the cores to itself: on 2 cores, two 658-process runs at once
/// starved each other's agents past the 10 s reply deadline (one run's start-up while the
/// other ticked). A run larger than the budget runs alone.
const PROCESSES_PER_CORE: usize = 200;

/// How many agent processes the running runs have, against a budget: a run starts when it fits,
/// or when nothing else is running.
#[derive(Debug)]
struct Budget {
    limit: usize,
    in_flight: Mutex<usize>,
    freed: std::sync::Condvar,
}

impl Budget {
    fn take(&self, weight: usize) {
        let Ok(mut n) = self.in_flight.lock() else { return };
        while *n > 0 && *n + weight > self.limit {
            match self.freed.wait(n) {
                Ok(g) => n = g,
                Err(_) => return,
            }
        }
        *n += weight;
    }

    fn give(&self, weight: usize) {
        if let Ok(mut n) = self.in_flight.lock() {
            *n = n.saturating_sub(weight);
        }
        self.freed.notify_all();
    }
}

/// How often a progress line is printed when stderr is not a terminal.
const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// Set by the Ctrl-C watcher: stop starting runs.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn execute(
    sweep: &Sweep,
    out: &Path,
    todo: VecDeque<Job>,
    jobs: Option<usize>,
    in_process: bool,
    hosts: Option<&Path>,
    runs_path: &Path,
) -> Result<usize, Failure> {
    if todo.is_empty() {
        return Ok(0);
    }
    let n_jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get())).clamp(1, 64);
    let total = todo.len();
    // Each configuration's weight: its agent processes (in process: none to speak of).
    let weights: Vec<usize> = sweep
        .configs
        .iter()
        .map(|c| {
            if in_process {
                return 1;
            }
            Scenario::load(&out.join(&c.scenario)).map_or(1, |sc| sc.agent_list(c.method).len() + 1)
        })
        .collect();
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let budget = Budget { limit: PROCESSES_PER_CORE * cores, in_flight: Mutex::new(0), freed: Default::default() };
    let (budget, weights) = (&budget, &weights);
    let queue = Arc::new(Mutex::new(todo));
    let (tx, rx) = mpsc::channel::<(Job, Result<RunResult, Failure>)>();
    // Ctrl-C: let the running runs stop (they watch for it themselves), start no more.
    std::thread::spawn(|| {
        if let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() {
            rt.block_on(async {
                let _ = tokio::signal::ctrl_c().await;
                INTERRUPTED.store(true, Ordering::SeqCst);
            });
        }
    });
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(runs_path)
        .with_context(|| format!("open {}", runs_path.display()))
        .map_err(Failure::Runtime)?;
    std::thread::scope(|scope| {
        for _ in 0..n_jobs.min(total) {
            let queue = Arc::clone(&queue);
            let tx = tx.clone();
            scope.spawn(move || {
                loop {
                    if INTERRUPTED.load(Ordering::SeqCst) {
                        break;
                    }
                    let Some(job) = queue.lock().ok().and_then(|mut q| q.pop_front()) else { break };
                    let weight = weights[job.config];
                    budget.take(weight);
                    let result = one_run(sweep, out, &job, in_process, hosts);
                    budget.give(weight);
                    if tx.send((job, result)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut executed = 0;
        let mut first_error = None;
        // Without a terminal (a script, a CI log) the bar is hidden: say how far it got instead,
        // every few seconds.
        let quiet = !std::io::stderr().is_terminal();
        let started = Instant::now();
        let mut told = Instant::now();
        let mut done = 0usize;
        for (job, result) in rx {
            match result {
                Ok(r) => {
                    let line = serde_json::to_string(&record(sweep, job.config, job.run, r));
                    match line {
                        Ok(mut line) => {
                            line.push('\n');
                            // One write of a whole line, then flushed to disk: loss-free.
                            if let Err(e) = file.write_all(line.as_bytes()).and_then(|()| file.sync_data()) {
                                first_error.get_or_insert(Failure::Runtime(e.into()));
                            }
                            executed += 1;
                        }
                        Err(e) => {
                            first_error.get_or_insert(Failure::Runtime(e.into()));
                        }
                    }
                }
                Err(e) => {
                    INTERRUPTED.store(true, Ordering::SeqCst);
                    first_error.get_or_insert(e);
                }
            }
            bar.inc(1);
            done += 1;
            if quiet && told.elapsed() >= PROGRESS_EVERY && done < total {
                told = Instant::now();
                let t = started.elapsed().as_secs_f64();
                let left = t / done as f64 * (total - done) as f64;
                eprintln!(
                    "experiment {}: {done} of {total} runs done, {t:.0} s so far, about {left:.0} s to go",
                    sweep.name
                );
            }
        }
        bar.finish_and_clear();
        match first_error {
            Some(e) => Err(e),
            None if INTERRUPTED.load(Ordering::SeqCst) => {
                Err(Failure::Runtime(anyhow!("interrupted after {executed} runs")))
            }
            None => Ok(executed),
        }
    })
}

fn one_run(sweep: &Sweep, out: &Path, job: &Job, in_process: bool, hosts: Option<&Path>) -> Result<RunResult, Failure> {
    let c = &sweep.configs[job.config];
    let path = out.join(&c.scenario);
    let mut sc = Scenario::load(&path)?.with_overrides(Some(job.seed), sweep.ticks);
    for k in &c.kills {
        sc.add_fault(k).map_err(|e| Failure::Input(anyhow!("{}: kill {e}", c.env)))?;
    }
    if in_process {
        return crate::run::run_in_process(Arc::new(sc), c.method, None, 1);
    }
    crate::mp::run_multi(&crate::mp::Launch {
        scenario_path: &path,
        scenario: &sc,
        method: c.method,
        seed: job.seed,
        ticks: sweep.ticks,
        run_id: None,
        realtime: false,
        kills: &c.kills,
        hooks: &[],
        reply_deadline: None,
        floor: false,
        record: None,
        hosts,
    })
}

/// Group stored runs by configuration, in sweep order.
pub fn by_config<'a>(sweep: &Sweep, runs: &'a [RunRecord]) -> BTreeMap<usize, Vec<&'a RunRecord>> {
    let mut out: BTreeMap<usize, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        if let Some(ci) = sweep
            .configs
            .iter()
            .position(|c| c.experiment == r.experiment && c.env == r.env && c.method == r.result.method)
        {
            out.entry(ci).or_default().push(r);
        }
    }
    out
}

#[cfg(test)]
pub mod tests {
    use super::*;

    /// A real result: a few ticks of a one-worker scenario in process.
    pub fn a_result() -> RunResult {
        let text = "[framework]\nseed = 1\n[arena]\nwidth_m = 1.0\nheight_m = 1.0\n[workers]\ncount = 1\n";
        let sc = std::sync::Arc::new(Scenario::from_toml(text, "t.toml").expect("valid"));
        let mut sim = chapar_core::runner::Simulation::new(sc, Method::STATIC);
        sim.run(Some(3));
        sim.result()
    }

    #[test]
    fn runs_read_back_typed_and_a_line_of_another_shape_is_an_error_naming_it() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("runs.jsonl");
        let rec = RunRecord { experiment: "exp2".into(), env: "3g3b".into(), run: 4, result: a_result() };
        let line = serde_json::to_string(&rec).expect("json");
        std::fs::write(&path, format!("{line}\n{line}\n{{\"torn")).expect("write");
        let back = load_runs(&path).expect("loads");
        assert_eq!(back, vec![rec.clone(), rec.clone()], "the torn last line is dropped");
        // A result whose field was renamed (as an older or newer chapar would write it).
        let renamed = line.replacen("\"absorption_pct\"", "\"absorbed_pct\"", 1);
        assert_ne!(renamed, line);
        std::fs::write(&path, format!("{line}\n{renamed}\n")).expect("write");
        let e = load_runs(&path).expect_err("refused").to_string();
        assert!(e.contains("line 2") && e.contains("absorption_pct") && e.contains("--force"), "{e}");
    }
}
