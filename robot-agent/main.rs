//! `robot-agent`: one worker or courier as its own process. A thin shell (`docs/style.md` 2):
//! parse flags, build the `core` controller, and let `chapar_bus::link::serve_agent_as` feed it frames
//! until the world says the run is over. Started by `chapar run`; exit 0 at the end of the run,
//! 2 on bad input, 1 when the bus fails or the world-server disappears.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};

use chapar_core::scenario::{AgentRef, Method, Role};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum RobotRole {
    Worker,
    Courier,
}

#[derive(Debug, Parser)]
#[command(name = "robot-agent", about = "One chapar robot (worker or courier) as its own process")]
struct Args {
    #[arg(long)]
    role: RobotRole,
    #[arg(long)]
    id: u16,
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long, value_parser = |s: &str| s.parse::<Method>())]
    method: Method,
    #[arg(long)]
    seed: Option<u64>,
    /// The run's id (names its iceoryx2 resources).
    #[arg(long)]
    run: String,
    /// Its controller (always, in a real run), or for the bench and tests: floor, hostile,
    /// exit-before-joining, stop-at=TICK.
    #[arg(long, hide = true, default_value = "controller")]
    behaviour: chapar_bus::Behaviour,
}

/// `robot-agent barrier-member PAGE [--run RUN --index I --members N]`: one process of `chapar
/// bench`'s bare barrier, or with a run of its `ports` row (`chapar_bus::bare`), started by the
/// bench itself. Here, not in `chapar`, so that it is the same small binary as the agents it is
/// compared with.
#[derive(Debug, Parser)]
#[command(name = "robot-agent barrier-member")]
struct MemberArgs {
    page: PathBuf,
    /// A member of the `ports` row: the run whose services it opens...
    #[arg(long, requires_all = ["index", "members"])]
    run: Option<String>,
    /// ...as which agent (0-based)...
    #[arg(long, requires = "run")]
    index: Option<usize>,
    /// ...of how many.
    #[arg(long, requires = "run")]
    members: Option<usize>,
}

fn barrier_member(m: &MemberArgs) -> ExitCode {
    use chapar_bus::process::parent_gone;
    chapar_bus::process::die_with_parent();
    let ended = match (&m.run, m.index, m.members) {
        (Some(run), Some(index), Some(members)) => {
            chapar_bus::bare::bare_member(&m.page, run, index, members, parent_gone).map_err(|e| e.to_string())
        }
        _ => chapar_bus::wake::barrier_member(&m.page, parent_gone).map_err(|e| e.to_string()),
    };
    match ended {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("barrier member: error: {e}");
            ExitCode::from(1)
        }
    }
}

fn main() -> ExitCode {
    if std::env::args_os().nth(1).is_some_and(|a| a == "barrier-member") {
        let m = MemberArgs::parse_from(std::env::args_os().skip(1));
        if let (Some(index), Some(members)) = (m.index, m.members)
            && (index >= members || members > usize::from(u16::MAX))
        {
            use clap::CommandFactory as _;
            MemberArgs::command()
                .error(
                    clap::error::ErrorKind::ValueValidation,
                    format!("--index {index} is not one of --members {members} (at most {})", u16::MAX),
                )
                .exit();
        }
        return barrier_member(&m);
    }
    let args = Args::parse();
    let role = match args.role {
        RobotRole::Worker => Role::Worker,
        RobotRole::Courier => Role::Courier,
    };
    chapar_bus::process::die_with_parent();
    agent_main(&args.scenario, args.method, args.seed, &args.run, AgentRef { role, id: args.id }, args.behaviour)
}

#[path = "../chapar-station/shell.rs"]
mod shell;
use shell::agent_main;
