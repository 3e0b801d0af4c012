//! The bare barrier of `chapar bench` (mode `barrier`): the physical limit of a lockstep tick
//! over N real processes on this machine. N processes share one wake page
//! (`chapar_bus::wake`); each tick the master bumps the frame word and wakes them all with one
//! system call, each answers by counting, the last one wakes the master. No frames, no
//! iceoryx2, no physics, no controllers: the multi-process and floor rows are reported as
//! ratios to it.
//!
//! With `ports` (mode `ports`), the same barrier over a run's iceoryx2 services: before each
//! bump the master sends a frame (its tick, 8 bytes) and every member, woken, receives it and
//! sends an action (the tick again) before it counts; the master receives the actions each time
//! it wakes (at the last count, or after 20 ms), and the tick is over when all are in, as the
//! world-server's collect decides it (`chapar_bus::bare`). That is iceoryx2's carriage of every
//! frame and action with nothing of ours around it.

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};

use chapar_bus::RunEnv;
use chapar_bus::bare::BareWorld;
use chapar_bus::wake::Wake;
use chapar_core::metrics::Perf;

/// What one barrier measurement found.
#[derive(Debug, Clone)]
pub struct Measured {
    pub perf: Perf,
    /// From the first spawn until every member had joined.
    pub startup_s: f64,
}

/// The members, killed and reaped however the measurement ends, and the page removed (with
/// `ports`, the run's services too).
struct Members {
    page: PathBuf,
    run: Option<String>,
    children: Vec<Child>,
}

impl Drop for Members {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_file(&self.page);
        if let Some(run) = &self.run {
            RunEnv::wipe(run);
        }
    }
}

impl Members {
    /// Wait until `done` says the tick is over (given the answers counted, read before it is
    /// asked), sleeping on the count between asks; fails when a member has ended or `timeout`
    /// passed with no answer. The members are checked after 20 ms without a new answer only
    /// (with a thousand members, checking each of them on every 20 ms of a long tick would be
    /// the master's own cost, not the barrier's).
    fn wait(
        &mut self,
        page: &Wake,
        timeout: Duration,
        mut done: impl FnMut(u32) -> anyhow::Result<bool>,
    ) -> anyhow::Result<()> {
        let mut last = page.answers();
        let mut news = Instant::now();
        let mut checked = news;
        loop {
            let seen = page.answers();
            if done(seen)? {
                return Ok(());
            }
            if seen != last {
                last = seen;
                news = Instant::now();
                checked = news;
            } else if checked.elapsed() >= Duration::from_millis(20) {
                checked = Instant::now();
                for (i, c) in self.children.iter_mut().enumerate() {
                    if let Some(status) = c.try_wait().context("barrier member")? {
                        return Err(anyhow!("barrier member {i} ended ({status}) with {seen} answers"));
                    }
                }
                if news.elapsed() >= timeout {
                    return Err(anyhow!("barrier: {seen} answers, none new for {timeout:?}"));
                }
            }
            // Asleep until the last answer, as the world-server's collect is.
            page.wait_all_answers(seen, Duration::from_millis(20));
        }
    }
}

/// Measure `ticks` barrier ticks over `n` member processes; with `ports`, each carrying a
/// frame and an action over iceoryx2 (the module docs).
pub fn measure(n: usize, ticks: u64, ports: bool) -> anyhow::Result<Measured> {
    let target = u32::try_from(n).context("barrier: too many members")?;
    let run = ports.then(|| format!("bare{}", std::process::id()));
    let page_path = match &run {
        Some(run) => RunEnv::wake_path_of(run),
        None => PathBuf::from(format!("/dev/shm/chapar-barrier-{}", std::process::id())),
    };
    // The guard first, so that whatever fails below leaves nothing behind.
    let mut members = Members { page: page_path.clone(), run: run.clone(), children: Vec::with_capacity(n) };
    let env = match &run {
        Some(run) => {
            RunEnv::wipe(run);
            Some(RunEnv::new(run)?)
        }
        None => None,
    };
    let _ = std::fs::remove_file(&page_path);
    let page = Wake::create(&page_path)?;
    // Every service exists before a member starts (as in a run: none of them creates one).
    let world = env.as_ref().map(|env| BareWorld::create(env, n)).transpose()?;
    page.begin_frame(target);
    // The members are `robot-agent` processes, the binary of the agents they are compared with.
    let exe = chapar_bus::process::sibling("robot-agent").map_err(|e| anyhow!(e))?;
    let start = Instant::now();
    for i in 0..n {
        members.children.push(spawn(&exe, &page_path, run.as_deref().map(|r| (r, i, n)))?);
    }
    members.wait(&page, Duration::from_secs(120), |seen| Ok(seen >= target))?;
    let startup_s = start.elapsed().as_secs_f64();
    let mut tick_us = Vec::with_capacity(usize::try_from(ticks).unwrap_or(0));
    let mut pending = Vec::with_capacity(n);
    // Tick 0 is not timed: with ports, it is where the master and the members map each
    // other's segments (a run does that in its handshake, before its first timed tick).
    let mut loop_start = Instant::now();
    for tick in 0..=ticks {
        let t = Instant::now();
        page.begin_frame(target);
        if let Some(w) = &world {
            w.send(tick)?;
        }
        page.frame_published();
        match &world {
            // The tick is over when every action is in, as the world-server's collect decides
            // it: the count only says when to look (an action may be in before its count).
            Some(w) => {
                pending.clear();
                pending.extend(0..n);
                members.wait(&page, Duration::from_secs(10), |_| {
                    w.receive(tick, &mut pending)?;
                    Ok(pending.is_empty())
                })?;
            }
            None => members.wait(&page, Duration::from_secs(10), |seen| Ok(seen >= target))?,
        }
        if tick == 0 {
            loop_start = Instant::now();
        } else {
            tick_us.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let wall_s = loop_start.elapsed().as_secs_f64();
    page.end_barrier();
    // They leave at their next wake-up; reaped here so that none outlives the bench.
    let deadline = Instant::now() + Duration::from_secs(10);
    for c in &mut members.children {
        while c.try_wait()?.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    Ok(Measured { perf: Perf::from_ticks(wall_s, ticks, &mut tick_us), startup_s })
}

/// Start a member; with `ports` = (run, index, members), one that carries frames and actions.
fn spawn(exe: &Path, page: &Path, ports: Option<(&str, usize, usize)>) -> anyhow::Result<Child> {
    let mut cmd = Command::new(exe);
    cmd.arg("barrier-member").arg(page);
    if let Some((run, index, members)) = ports {
        cmd.args(["--run", run, "--index", &index.to_string(), "--members", &members.to_string()]);
    }
    cmd.env("CHAPAR_PARENT_PID", std::process::id().to_string())
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .context("start a barrier member")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_member_that_ended_fails_the_wait_once_no_answer_came_for_20_ms() {
        let path = PathBuf::from(format!("/dev/shm/chapar-barrier-test-ended-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let page = Wake::create(&path).expect("page");
        page.begin_frame(1);
        // A "member" that ends at once and never answers.
        let child = Command::new("true").spawn().expect("true starts");
        let mut members = Members { page: path.clone(), run: None, children: vec![child] };
        let start = Instant::now();
        let err = members.wait(&page, Duration::from_secs(10), |seen| Ok(seen >= 1)).expect_err("it ended");
        assert!(err.to_string().contains("barrier member 0 ended"), "{err}");
        assert!(start.elapsed() >= Duration::from_millis(20), "checked before 20 ms without an answer");
        assert!(start.elapsed() < Duration::from_secs(5), "found after {:?}", start.elapsed());
        // An answer counted ends the wait, whoever ended.
        page.answered();
        members.wait(&page, Duration::from_secs(10), |seen| Ok(seen >= 1)).expect("answered");
    }

    #[test]
    fn a_barrier_member_counts_each_bump_once_and_leaves_when_it_is_over() {
        // A member in a thread of this process (the page is the same whoever maps it).
        let path = PathBuf::from(format!("/dev/shm/chapar-barrier-test-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let page = Wake::create(&path).expect("page");
        page.begin_frame(1);
        std::thread::scope(|s| {
            let member = s.spawn(|| chapar_bus::wake::barrier_member(&path, || false));
            let wait = |n: u32| {
                let start = Instant::now();
                while page.answers() < n {
                    assert!(start.elapsed() < Duration::from_secs(10), "{} of {n} answers", page.answers());
                    page.wait_answers(page.answers(), Duration::from_millis(20));
                }
            };
            wait(1);
            for _ in 0..50 {
                page.begin_frame(1);
                page.frame_published();
                wait(1);
            }
            std::thread::sleep(Duration::from_millis(20));
            assert_eq!(page.answers(), 1, "one answer per bump, no more");
            page.end_barrier();
            member.join().expect("joined").expect("left cleanly");
        });
        let _ = std::fs::remove_file(&path);
    }
}
