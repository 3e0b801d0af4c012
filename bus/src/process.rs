//! Process hygiene shared by the agent binaries: die with the launcher.

/// Ask the kernel to SIGKILL this process when its parent dies (`PR_SET_PDEATHSIG`), so that no
/// agent outlives a `chapar` that was killed. If the parent is already gone (it died before we
/// got here), exit at once. `CHAPAR_PARENT_PID`, set by the launcher, names the parent.
pub fn die_with_parent() {
    use nix::sys::signal::Signal;
    let _ = nix::sys::prctl::set_pdeathsig(Signal::SIGKILL);
    if let Some(expected) = std::env::var("CHAPAR_PARENT_PID").ok().and_then(|p| p.parse::<i32>().ok())
        && nix::unistd::getppid().as_raw() != expected
    {
        std::process::exit(1);
    }
}

/// True when the launcher that started us (`CHAPAR_PARENT_PID`) is gone: we have been
/// re-parented. The world-server checks this every tick, so that it can clean up the run
/// before it exits when `chapar` was killed (the agents die with `chapar` by themselves).
pub fn parent_gone() -> bool {
    static PARENT: std::sync::OnceLock<Option<i32>> = std::sync::OnceLock::new();
    // Read once: the world calls this every tick, and reading the environment allocates.
    match *PARENT.get_or_init(|| env_pid("CHAPAR_PARENT_PID")) {
        Some(expected) => nix::unistd::getppid().as_raw() != expected,
        None => false,
    }
}

fn env_pid(name: &str) -> Option<i32> {
    std::env::var(name).ok().and_then(|p| p.parse::<i32>().ok())
}

/// The world-server's pid, when the launcher said it (`CHAPAR_WORLD_PID`): an agent checks
/// that one process instead of listing every node of the run, which with hundreds of agents
/// waiting at start-up made the listing itself the bottleneck (each of N agents reading N node
/// records five times a second).
pub fn world_pid() -> Option<i32> {
    static WORLD: std::sync::OnceLock<Option<i32>> = std::sync::OnceLock::new();
    *WORLD.get_or_init(|| env_pid("CHAPAR_WORLD_PID"))
}

/// Whether process `pid` has ended (gone, or a zombie nobody has reaped yet).
pub fn pid_ended(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the command name in parentheses: "123 (robot-agent) S ...".
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.trim_start().chars().next())
            .is_some_and(|c| c == 'Z' || c == 'X'),
        Err(_) => true,
    }
}

/// The program `name` next to this executable (chapar's binaries are found by each other there).
pub fn sibling(name: &str) -> Result<std::path::PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        return Err(format!("{} not found (build all binaries: cargo build --release)", path.display()));
    }
    Ok(path)
}

/// Log to stderr, at the levels `CHAPAR_LOG` asks for (else `default`), and never fail for it:
/// a process of a run can outlive the reader of its stderr (a killed `chapar`, a test that has
/// dropped the pipe), and `tracing-subscriber` reports a failed write by `eprintln!`, which
/// panics on a broken pipe. A world-server that panicked there unwound past the removal of the
/// run's files. Internal errors are not reported: the write is dropped.
pub fn log_to_stderr(default: &str) {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("CHAPAR_LOG").unwrap_or_else(|_| default.into()))
        .log_internal_errors(false)
        .init();
}

/// A line on stderr that is dropped if stderr is gone (where `eprintln!` would panic).
pub fn say(line: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}
