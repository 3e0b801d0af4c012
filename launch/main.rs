//! `chapar`: the launcher. Validates scenarios, runs them (one process per agent, or in
//! process), runs experiments, benchmarks and soaks, records, renders and shows runs.
//!
//! Exit codes: 0 ok, 2 bad input (scenario, flags), 1 runtime failure. Errors are printed once,
//! with their chain, never as a panic.

mod args;
mod barrier;
mod bench;
mod claims;
mod experiment;
mod judge;
mod mp;
mod plots;
mod render;
mod report;
mod run;
mod soak;
mod stats;
mod sweep;
mod viewer;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use chapar_core::ScenarioError;

#[derive(Debug, Parser)]
#[command(name = "chapar", version, about = "Swarm task allocation (Jamshidpey & Afsharchi), one process per robot")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check a scenario file: exit 0 when it is good, 2 with file, field and reason when not.
    Validate {
        /// The scenario file (TOML).
        scenario: PathBuf,
    },
    /// Run a scenario and report what happened.
    Run(run::RunArgs),
    /// Performance: ticks per second, tick latency, start-up, memory; multi-process against
    /// in-process and the IPC floor, for several swarm sizes.
    Bench(bench::BenchArgs),
    /// Chaos: runs with random kills (planned and from outside); reports what leaked.
    Soak(soak::SoakArgs),
    /// Run a sweep of runs (`paper`: the paper's two experiments) and write CSV, a summary and figures.
    Experiment(experiment::ExperimentArgs),
    /// Draw a recording: one tick as PNG/SVG, or an animation (GIF, PNG frames).
    Render(render::RenderArgs),
    /// Replay a recording in the web viewer (127.0.0.1).
    View(viewer::ViewArgs),
}

/// Why the launcher failed, which decides the exit code.
#[derive(Debug)]
pub enum Failure {
    /// The user's input is wrong (exit 2).
    Input(anyhow::Error),
    /// Something went wrong while running (exit 1).
    Runtime(anyhow::Error),
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure::Input(e.into())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    chapar_bus::process::log_to_stderr("warn");
    let result = match cli.command {
        Command::Validate { scenario } => validate(&scenario),
        Command::Run(args) => run::run(&args),
        Command::Experiment(args) => experiment::run(&args),
        Command::Soak(args) => soak::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Render(args) => render::run(&args),
        Command::View(args) => viewer::view(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn validate(path: &std::path::Path) -> Result<(), Failure> {
    let sc = chapar_core::Scenario::load(path)?;
    println!(
        "{}: ok ({} workers, {} couriers, {} spots, {} obstacles, {} stations)",
        path.display(),
        sc.workers.count,
        sc.couriers.count,
        sc.spots.len(),
        sc.obstacles.len(),
        sc.stations.len()
    );
    Ok(())
}

/// Wait until `f` holds, checking every 10 ms, for at most `timeout`.
pub fn util_wait(timeout: std::time::Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    f()
}
