//! The bare barrier of `chapar bench` (mode `barrier`): the physical limit of a lockstep tick
//! over N real processes on this machine. N processes share one wake page
//! (`chapar_bus::wake`); each tick the master bumps the frame word and wakes them all with one
//! system call, each answers by counting, the last one wakes the master. No frames, no
//! iceoryx2, no physics, no controllers: the multi-process and floor rows are reported as
//! ratios to it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};

use chapar_bus::wake::Wake;
use chapar_core::metrics::Perf;

/// What one barrier measurement found.
#[derive(Debug, Clone)]
pub struct Measured {
    pub perf: Perf,
    /// From the first spawn until every member had joined.
    pub startup_s: f64,
}

/// The members, killed and reaped however the measurement ends, and the page removed.
struct Members {
    page: PathBuf,
    children: Vec<Child>,
}

impl Drop for Members {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_file(&self.page);
    }
}

impl Members {
    /// Wait until `n` answers are counted; fails when a member has ended or `timeout` passed.
    fn wait_count(&mut self, page: &Wake, n: u32, timeout: Duration) -> anyhow::Result<()> {
        let start = Instant::now();
        let mut checked = start;
        loop {
            let seen = page.answers();
            if seen >= n {
                return Ok(());
            }
            if checked.elapsed() >= Duration::from_millis(20) {
                checked = Instant::now();
                for (i, c) in self.children.iter_mut().enumerate() {
                    if let Some(status) = c.try_wait().context("barrier member")? {
                        return Err(anyhow!("barrier member {i} ended ({status}) with {seen} of {n} answers"));
                    }
                }
                if start.elapsed() >= timeout {
                    return Err(anyhow!("barrier: {seen} of {n} answers after {timeout:?}"));
                }
            }
            page.wait_answers(seen, Duration::from_millis(20));
        }
    }
}

/// Measure `ticks` barrier ticks over `n` member processes.
pub fn measure(n: usize, ticks: u64) -> anyhow::Result<Measured> {
    let target = u32::try_from(n).context("barrier: too many members")?;
    let page_path = PathBuf::from(format!("/dev/shm/chapar-barrier-{}", std::process::id()));
    let _ = std::fs::remove_file(&page_path);
    let page = Wake::create(&page_path)?;
    let mut members = Members { page: page_path.clone(), children: Vec::with_capacity(n) };
    page.begin_frame(target);
    let exe = std::env::current_exe().context("cannot locate the chapar executable")?;
    let start = Instant::now();
    for _ in 0..n {
        members.children.push(spawn(&exe, &page_path)?);
    }
    members.wait_count(&page, target, Duration::from_secs(120))?;
    let startup_s = start.elapsed().as_secs_f64();
    let mut tick_us = Vec::with_capacity(usize::try_from(ticks).unwrap_or(0));
    let loop_start = Instant::now();
    for _ in 0..ticks {
        let t = Instant::now();
        page.begin_frame(target);
        page.frame_published();
        members.wait_count(&page, target, Duration::from_secs(10))?;
        tick_us.push(t.elapsed().as_secs_f64() * 1e6);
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

fn spawn(exe: &Path, page: &Path) -> anyhow::Result<Child> {
    Command::new(exe)
        .arg("barrier-member")
        .arg(page)
        .env("CHAPAR_PARENT_PID", std::process::id().to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .context("start a barrier member")
}

/// The hidden `chapar barrier-member PAGE`: one member, until the master ends the barrier or
/// dies.
pub fn member(page: &Path) -> Result<(), crate::Failure> {
    chapar_bus::process::die_with_parent();
    chapar_bus::wake::barrier_member(page, chapar_bus::process::parent_gone)
        .map_err(|e| crate::Failure::Runtime(e.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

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
