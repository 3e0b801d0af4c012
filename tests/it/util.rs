//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `chapar` binary built for these tests.
pub fn chapar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_chapar"))
}

/// A path under the repository root.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Run and capture, failing the test if the binary cannot be started.
pub fn output(cmd: &mut Command) -> Output {
    cmd.output().expect("the binary starts")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Held by every test that starts a multi-process run, so that they run one at a time under
/// `cargo test` too (nextest does it with a test group, `.config/nextest.toml`).
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Processes whose command line mentions `needle`, as (pid, command line).
pub fn processes_with(needle: &str) -> Vec<(i32, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmd = String::from_utf8_lossy(&raw).replace('\0', " ");
        if cmd.contains(needle) && !cmd.contains("/proc") {
            out.push((pid, cmd));
        }
    }
    out
}

/// The verdicts of the claim lines of a summary (`- **holds** — ...`), each checked to be one
/// of the four the judge gives.
pub fn verdicts(summary: &str) -> Vec<String> {
    let out: Vec<String> = summary
        .lines()
        .filter_map(|l| l.strip_prefix("- **"))
        .filter_map(|l| l.split_once("**").map(|(v, _)| v.to_string()))
        .collect();
    for v in &out {
        assert!(
            ["holds", "does not hold", "not shown", "holds by construction"].contains(&v.as_str()),
            "`{v}` is not a verdict"
        );
    }
    out
}

/// Wait until `f` holds, checking every 20 ms, for at most `timeout`.
pub fn wait_for(timeout: std::time::Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    f()
}

/// A unique run id for a test.
pub fn run_id(tag: &str) -> String {
    format!("t{tag}{:x}", std::process::id())
}

/// Files and directories the run left under its iceoryx2 prefix and root.
pub fn leftovers(run: &str) -> Vec<PathBuf> {
    chapar_bus::RunEnv::leftovers(run)
}

pub fn kill9(pid: i32) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL);
}

/// Start `chapar run` on the paper's experiment-2 scenario in the background, stdout and stderr
/// captured, with these extra arguments.
pub fn spawn_paper_run(args: &[&str]) -> std::process::Child {
    chapar()
        .arg("run")
        .arg(repo("scenarios/paper/exp2-3g3b.toml"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("chapar starts")
}

/// The (pid, command line) of the robot-agent with this id in the run.
pub fn robot_process(run: &str, id: u16) -> Option<(i32, String)> {
    let flag = format!("--id {id} ");
    processes_with(run).into_iter().find(|(_, c)| c.contains("robot-agent") && c.contains(&flag))
}
