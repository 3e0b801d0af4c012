//! `chapar-station`: one Chapar station (PAPER C1, PAPER K1) as its own process. A thin shell around
//! the `core` station controller; see `shell.rs`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

use chapar_core::scenario::{AgentRef, Method, Role};

mod shell;

#[derive(Debug, Parser)]
#[command(name = "chapar-station", about = "One Chapar station as its own process")]
struct Args {
    #[arg(long)]
    id: u16,
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long, value_parser = |s: &str| s.parse::<Method>())]
    method: Method,
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long)]
    run: String,
    /// Its controller (always, in a real run), or for the bench and tests: floor,
    /// exit-before-joining, stop-at=TICK.
    #[arg(long, hide = true, default_value = "controller")]
    behaviour: chapar_bus::Behaviour,
}

fn main() -> ExitCode {
    let args = Args::parse();
    chapar_bus::process::die_with_parent();
    shell::agent_main(
        &args.scenario,
        args.method,
        args.seed,
        &args.run,
        AgentRef { role: Role::Station, id: args.id },
        args.behaviour,
    )
}
