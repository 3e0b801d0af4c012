//! The lockstep wake-up (`docs/protocol.md`, "Waking"): a page of shared memory with a few
//! 32-bit words that the world and the agents wait on with Linux futexes.
//!
//! An iceoryx2 event is a datagram per listener: waking N agents was N sends, and collecting
//! their answers woke the world N times. Here the world bumps one word and wakes every agent
//! waiting on it with one system call; each agent counts its answer into a second word, and
//! only the one whose answer completes the count wakes the world. The data still travels by
//! iceoryx2 publish-subscribe, zero-copy; only the wake-ups moved.
//!
//! The words (each on a cache line of its own, so that answers counted by many agents do not
//! slow the agents reading the frame word):
//! - `frame`: bumped by one by the world after it published a frame; agents wait while it is
//!   unchanged, and do not look for a frame while it equals the number they have received.
//! - `answers`: the answers to the current frame; agents add one after sending their action.
//! - `target`: how many answers the world waits for (the live agents of the frame). An agent
//!   whose count reaches it wakes the world; so does every later one, so that a count inflated
//!   by a late answer to an older frame can only wake the world early, never leave it asleep.
//! - `events`: 1 when some agent of the run waits on the iceoryx2 events instead (an external
//!   controller of before this page): the world then notifies those events too and waits on
//!   its `ack` listener, and every agent notifies `ack` as well as counting.
//!
//! Nothing here spins: every wait is a futex wait with a timeout (the callers check liveness
//! when it passes).
#![allow(unsafe_code)] // The mapping and the futex system calls; each use says why it is sound.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The size of the page.
pub const LEN: usize = 4096;
/// "WAKE" and a layout version, written last by the creator, checked by every opener.
const MAGIC: u32 = 0x454b_4157;
const LAYOUT: u32 = 1;

// Word offsets, in bytes: one cache line (64 bytes) each.
const FRAME: usize = 0;
const ANSWERS: usize = 64;
const TARGET: usize = 128;
const EVENTS: usize = 192;
/// Only the bare barrier of `chapar bench` ([`barrier_member`]): 1 when it is over.
const OVER: usize = 320;
const MAGIC_AT: usize = 256;
const LAYOUT_AT: usize = 260;

#[derive(Debug, thiserror::Error)]
pub enum WakeError {
    #[error("{path}: {what}: {err}")]
    Io { path: String, what: &'static str, err: std::io::Error },
    #[error("{path}: {len} bytes, not a wake page of {LEN}")]
    Size { path: String, len: u64 },
    #[error("{path}: not a wake page of layout {LAYOUT} (magic {magic:#x}, layout {layout})")]
    Layout { path: String, magic: u32, layout: u32 },
}

/// One process's mapping of a run's wake page.
pub struct Wake {
    base: NonNull<u8>,
}

// SAFETY: the page is only ever accessed through `AtomicU32`s, which may be shared between
// threads (and processes); the pointer itself is never handed out.
unsafe impl Send for Wake {}
// SAFETY: as for `Send`.
unsafe impl Sync for Wake {}

impl std::fmt::Debug for Wake {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Wake").field("frame", &self.frame_seq()).field("answers", &self.answers()).finish()
    }
}

impl Wake {
    /// Create the page at `path` (the world, before any agent starts). Fails if it exists.
    pub fn create(path: &Path) -> Result<Self, WakeError> {
        let io = |what, err| WakeError::Io { path: path.display().to_string(), what, err };
        let file = File::options().read(true).write(true).create_new(true).open(path).map_err(|e| io("create", e))?;
        file.set_len(LEN as u64).map_err(|e| io("size", e))?;
        let wake = Self::map(&file).map_err(|e| io("map", e))?;
        wake.word(LAYOUT_AT).store(LAYOUT, Ordering::Relaxed);
        wake.word(MAGIC_AT).store(MAGIC, Ordering::Release);
        Ok(wake)
    }

    /// Open the page the world made at `path` (an agent).
    pub fn open(path: &Path) -> Result<Self, WakeError> {
        let name = || path.display().to_string();
        let io = |what, err| WakeError::Io { path: name(), what, err };
        let file = File::options().read(true).write(true).open(path).map_err(|e| io("open", e))?;
        // A shorter file would fault on access past its end: checked before it is mapped (the
        // world sizes it before it starts any agent, and nothing ever shrinks it).
        let len = file.metadata().map_err(|e| io("size", e))?.len();
        if len != LEN as u64 {
            return Err(WakeError::Size { path: name(), len });
        }
        let wake = Self::map(&file).map_err(|e| io("map", e))?;
        let (magic, layout) =
            (wake.word(MAGIC_AT).load(Ordering::Acquire), wake.word(LAYOUT_AT).load(Ordering::Relaxed));
        if (magic, layout) != (MAGIC, LAYOUT) {
            return Err(WakeError::Layout { path: name(), magic, layout });
        }
        Ok(wake)
    }

    fn map(file: &File) -> std::io::Result<Self> {
        // SAFETY: a fresh shared mapping of LEN bytes of a file at least that long; the kernel
        // picks the address. The mapping is only ever read and written through atomics.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        let base = NonNull::new(p.cast::<u8>()).ok_or_else(|| std::io::Error::other("mmap gave a null address"))?;
        Ok(Wake { base })
    }

    fn word(&self, at: usize) -> &AtomicU32 {
        debug_assert!(at.is_multiple_of(4) && at + 4 <= LEN);
        // SAFETY: `at` is a constant offset inside the page, 4-byte aligned (the page is
        // page-aligned); `AtomicU32` has the size and alignment of `u32`, every bit pattern is
        // valid, and the page lives as long as `self` (unmapped in `drop`). Other processes
        // change the word concurrently, which is what atomics are for.
        unsafe { &*self.base.as_ptr().add(at).cast::<AtomicU32>() }
    }

    // The world's side.

    /// A new frame is about to be published: no answers yet, `target` of them awaited.
    pub fn begin_frame(&self, target: u32) {
        self.word(ANSWERS).store(0, Ordering::SeqCst);
        self.word(TARGET).store(target, Ordering::SeqCst);
    }

    /// The frame is published: bump the frame word and wake every agent waiting on it.
    pub fn frame_published(&self) {
        self.word(FRAME).fetch_add(1, Ordering::SeqCst);
        futex_wake(self.word(FRAME), i32::MAX);
    }

    /// Answers counted so far for the current frame.
    pub fn answers(&self) -> u32 {
        self.word(ANSWERS).load(Ordering::SeqCst)
    }

    /// Sleep until the answer count is no longer `seen` (and an agent woke us), or `timeout`.
    /// False when the whole timeout passed.
    pub fn wait_answers(&self, seen: u32, timeout: Duration) -> bool {
        futex_wait(self.word(ANSWERS), seen, timeout)
    }

    /// Sleep until the frame's answers are all counted (the answer that completes the count
    /// wakes us; the ones before it do not), or `timeout`; `seen` is the count the caller read
    /// before it last looked for answers. Unlike [`Self::wait_answers`], an answer counted while
    /// the caller was busy does not end the wait: the count is read again right before sleeping.
    /// When `seen` already was the whole count and the caller still misses an answer (an agent
    /// of the frame before counted late into this one), it sleeps until the count passes
    /// `seen`. False when the whole timeout passed first.
    pub fn wait_all_answers(&self, seen: u32, timeout: Duration) -> bool {
        let target = self.word(TARGET).load(Ordering::SeqCst);
        if seen >= target {
            return self.wait_answers(seen, timeout);
        }
        let deadline = Instant::now() + timeout;
        loop {
            let now = self.answers();
            if now >= target {
                return true;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            futex_wait(self.word(ANSWERS), now, left);
        }
    }

    /// Say whether some agent of the run waits on the iceoryx2 events (see the module docs).
    pub fn set_events(&self, on: bool) {
        self.word(EVENTS).store(u32::from(on), Ordering::SeqCst);
    }

    // An agent's side.

    /// The frame word now: read it *before* looking for a frame, then wait on that value.
    pub fn frame_seq(&self) -> u32 {
        self.word(FRAME).load(Ordering::SeqCst)
    }

    /// Sleep until the frame word is no longer `seen`, or `timeout`. False when the whole
    /// timeout passed.
    pub fn wait_frame(&self, seen: u32, timeout: Duration) -> bool {
        futex_wait(self.word(FRAME), seen, timeout)
    }

    /// Count this agent's answer (call after the action is sent); the answer that completes
    /// the count, and any after it, wakes the world.
    pub fn answered(&self) {
        let n = self.word(ANSWERS).fetch_add(1, Ordering::SeqCst).wrapping_add(1);
        if n >= self.word(TARGET).load(Ordering::SeqCst) {
            futex_wake(self.word(ANSWERS), 1);
        }
    }

    /// Does the world also want the iceoryx2 `ack` event?
    pub fn events(&self) -> bool {
        self.word(EVENTS).load(Ordering::SeqCst) != 0
    }
}

/// One process of the bare barrier (`chapar bench`, mode `barrier`): the physical limit of
/// waking N processes and hearing from all of them, with this page and nothing else (no
/// frames, no iceoryx2). Joins by counting once, then answers every bump of the frame word by
/// counting, until the over word is set; gives up if `parent_gone` says its master is gone.
pub fn barrier_member(path: &Path, parent_gone: impl Fn() -> bool) -> Result<(), WakeError> {
    serve_barrier(&Wake::open(path)?, parent_gone, || Ok(()))
}

/// [`barrier_member`] on an open page, with `each` done on every bump before the answer is
/// counted (the `ports` row's members carry a frame and an action there: `bare::bare_member`).
pub fn serve_barrier<E: From<WakeError>>(
    w: &Wake,
    parent_gone: impl Fn() -> bool,
    mut each: impl FnMut() -> Result<(), E>,
) -> Result<(), E> {
    // The frame word before joining: the master bumps it only once every member has joined.
    let mut seen = w.frame_seq();
    w.answered();
    loop {
        let now = w.frame_seq();
        if w.word(OVER).load(Ordering::SeqCst) != 0 {
            return Ok(());
        }
        if now == seen {
            // The master is asked after a whole quiet wait only (a system call; an agent of a
            // run asks nothing while frames come, and dies with its launcher by itself).
            if !w.wait_frame(seen, Duration::from_millis(200)) && parent_gone() {
                return Ok(());
            }
            continue;
        }
        seen = now;
        each()?;
        w.answered();
    }
}

impl Wake {
    /// Wake the agents waiting on the frame word without bumping it: a spurious wake-up, as a
    /// signal makes (tests).
    #[cfg(test)]
    pub(crate) fn wake_frame_waiters(&self) {
        futex_wake(self.word(FRAME), i32::MAX);
    }

    /// End the bare barrier: its members leave at their next wake-up.
    pub fn end_barrier(&self) {
        self.word(OVER).store(1, Ordering::SeqCst);
        self.frame_published();
    }
}

impl Drop for Wake {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`, unmapped once; no reference into it outlives
        // `self` (every `word` borrow is tied to `&self`).
        unsafe {
            libc::munmap(self.base.as_ptr().cast(), LEN);
        }
    }
}

/// Wait while `word` holds `expected`, at most `timeout` (a shared futex: the word may be in
/// another process's mapping of the same page). Returns on a wake-up, a changed value, a
/// signal or the timeout (then false); callers look again in every case.
fn futex_wait(word: &AtomicU32, expected: u32, timeout: Duration) -> bool {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: FUTEX_WAIT reads the aligned u32 behind `word` (alive for the call) and sleeps
    // on it; the timeout is a valid relative timespec. No memory is written.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            0u32,
        )
    };
    !(r == -1 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ETIMEDOUT))
}

/// Wake up to `n` waiters of `word`.
fn futex_wake(word: &AtomicU32, n: i32) {
    // SAFETY: FUTEX_WAKE only uses the address of the aligned u32 behind `word` as a key.
    unsafe {
        libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    fn page(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join(name);
        (dir, path)
    }

    #[test]
    fn waiting_for_all_answers_sleeps_through_the_ones_before_the_last() {
        let (_dir, path) = page("wake");
        let world = Wake::create(&path).expect("create");
        world.begin_frame(3);
        world.answered(); // before the wait: it must not end it
        std::thread::scope(|s| {
            s.spawn(|| {
                let agents = Wake::open(&path).expect("open");
                std::thread::sleep(Duration::from_millis(40));
                agents.answered();
                std::thread::sleep(Duration::from_millis(40));
                agents.answered();
            });
            let start = Instant::now();
            assert!(world.wait_all_answers(1, Duration::from_secs(10)), "the last answer ends the wait");
            assert!(start.elapsed() >= Duration::from_millis(70), "woke after {:?}", start.elapsed());
            assert_eq!(world.answers(), 3);
        });
        world.begin_frame(1);
        let start = Instant::now();
        assert!(!world.wait_all_answers(0, Duration::from_millis(30)), "no answer: the timeout ends it");
        assert!(start.elapsed() >= Duration::from_millis(30));
        // All counted when the caller looked, and an answer still missing: the next count ends it.
        world.answered();
        let start = Instant::now();
        assert!(!world.wait_all_answers(1, Duration::from_millis(30)), "all counted: not at once");
        assert!(start.elapsed() >= Duration::from_millis(30));
        std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(20));
                Wake::open(&path).expect("open").answered();
            });
            assert!(world.wait_all_answers(1, Duration::from_secs(10)), "the next count ends it");
        });
    }

    #[test]
    fn a_page_is_made_once_and_opened_as_made() {
        let (_dir, path) = page("wake");
        let world = Wake::create(&path).expect("created");
        assert!(matches!(Wake::create(&path), Err(WakeError::Io { what: "create", .. })), "made once");
        let agent = Wake::open(&path).expect("opened");
        world.begin_frame(3);
        world.frame_published();
        assert_eq!(agent.frame_seq(), 1, "one page, two mappings");
        agent.answered();
        assert_eq!(world.answers(), 1);
        assert!(!agent.events());
        world.set_events(true);
        assert!(agent.events());
        // A page of another size, or of another layout, is refused.
        let (_d2, short) = page("short");
        std::fs::write(&short, [0u8; 100]).expect("written");
        assert!(matches!(Wake::open(&short), Err(WakeError::Size { len: 100, .. })));
        let (_d3, blank) = page("blank");
        std::fs::write(&blank, vec![0u8; LEN]).expect("written");
        assert!(matches!(Wake::open(&blank), Err(WakeError::Layout { magic: 0, .. })));
        assert!(matches!(Wake::open(&page("none").1), Err(WakeError::Io { what: "open", .. })));
    }

    #[test]
    fn waits_end_on_a_change_and_time_out_without_one() {
        let (_dir, path) = page("wake");
        let world = Wake::create(&path).expect("created");
        let agent = Wake::open(&path).expect("opened");
        // A stale value returns at once; an unchanged one sleeps until the timeout.
        let start = Instant::now();
        assert!(agent.wait_frame(7, Duration::from_secs(5)), "not a timeout");
        assert!(start.elapsed() < Duration::from_secs(2), "stale value: no sleep");
        let start = Instant::now();
        assert!(!agent.wait_frame(agent.frame_seq(), Duration::from_millis(30)), "timed out");
        assert!(start.elapsed() >= Duration::from_millis(25), "unchanged: sleeps its timeout");
        // Woken by the frame word from another thread.
        std::thread::scope(|s| {
            let seen = agent.frame_seq();
            let agent = &agent;
            let waiter = s.spawn(move || {
                let start = Instant::now();
                while agent.frame_seq() == seen {
                    agent.wait_frame(seen, Duration::from_secs(10));
                }
                start.elapsed()
            });
            std::thread::sleep(Duration::from_millis(20));
            world.begin_frame(2);
            world.frame_published();
            assert!(waiter.join().expect("joined") < Duration::from_secs(5), "woken, not timed out");
        });
    }

    #[test]
    fn only_the_answer_that_completes_the_count_wakes_the_world() {
        let (_dir, path) = page("wake");
        let world = Wake::create(&path).expect("created");
        let agent = Wake::open(&path).expect("opened");
        world.begin_frame(2);
        world.frame_published();
        std::thread::scope(|s| {
            // One wait: the count it sees when it wakes says which answer woke it.
            let waiter = s.spawn(|| {
                world.wait_answers(0, Duration::from_secs(10));
                world.answers()
            });
            std::thread::sleep(Duration::from_millis(100));
            agent.answered();
            std::thread::sleep(Duration::from_millis(100));
            agent.answered();
            assert_eq!(waiter.join().expect("joined"), 2, "asleep through the first answer, woken by the second");
        });
        // A later answer (a late one to an older frame inflated the count) wakes it too.
        std::thread::scope(|s| {
            let seen = world.answers();
            let world = &world;
            let waiter = s.spawn(move || {
                let start = Instant::now();
                world.wait_answers(seen, Duration::from_secs(10));
                start.elapsed()
            });
            std::thread::sleep(Duration::from_millis(100));
            agent.answered();
            assert!(waiter.join().expect("joined") < Duration::from_secs(5), "woken, not timed out");
        });
        // A new frame starts the count again.
        world.begin_frame(5);
        assert_eq!(world.answers(), 0);
    }
}
