//! A crew of threads that share one job at a time: the in-process run's way of stepping its
//! agents (and sensing for them) on more than one core (`chapar run --in-process --threads N`).
//!
//! Why not a thread per tick or a general pool: a tick of a hundred robots lasts about a
//! hundred microseconds, so the threads are started once and kept; and a steady-state tick
//! allocates nothing (`core/tests/alloc.rs`), so a job is a borrowed closure, not a boxed one.
//!
//! Determinism does not depend on the crew: a job hands out pieces of work (an agent's step
//! reads only its own sensors and inbox and writes only its own action), and which thread takes
//! which piece changes nothing in what each piece computes.
//!
//! Waiting: a thread with nothing to do watches for the next job for at most [`SPIN`], then
//! blocks on a condition variable. Waking a blocked thread costs 10-20 µs on the 2-vCPU VMs
//! this was measured on, as long as a whole tick of a hundred robots' sensing and stepping; the
//! short watch lets the helpers catch the next job of the same tick and, in small swarms, of the
//! next tick, and never lasts longer than [`SPIN`] (the threads are this process's own: no
//! other agent waits for their core).
#![allow(unsafe_code)] // One lifetime erased in `Crew::run`; the comment there says why it is sound.

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a thread watches for what it waits for before it blocks.
pub const SPIN: Duration = Duration::from_micros(100);

/// Watch `ready` until it comes true, for at most [`SPIN`] (the caller looks again, under its
/// lock, before it blocks: watching only saves the wake-up).
fn watch(ready: impl Fn() -> bool) {
    let start = Instant::now();
    while start.elapsed() < SPIN {
        for _ in 0..64 {
            if ready() {
                return;
            }
            std::hint::spin_loop();
        }
    }
}

/// The most threads a crew has (the pieces of a job are counted in a fixed array, see
/// [`Pieces`]).
pub const MAX_THREADS: usize = 16;

/// The job of the moment, as the helpers see it: a closure borrowed from [`Crew::run`] for as
/// long as that call lasts.
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the closure behind the pointer is `Sync` (it may be called from any thread at once),
// and it is only called while `Crew::run` keeps it alive (see there).
unsafe impl Send for Job {}

struct State {
    job: Option<Job>,
    /// A helper's share of the current job panicked.
    panicked: bool,
    quit: bool,
}

struct Shared {
    state: Mutex<State>,
    /// Bumped for every job (while holding `state`); a helper runs each number once.
    round: AtomicU64,
    /// Helpers that have not finished the current job.
    busy: AtomicUsize,
    /// A new job (or quit).
    start: Condvar,
    /// The last busy helper finished.
    done: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // Nothing panics while holding the lock (jobs run outside it), so a poisoned lock
        // still holds a consistent state.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The calling thread and `threads - 1` helpers.
pub struct Crew {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Crew").field("threads", &self.threads()).finish()
    }
}

impl Crew {
    /// A crew of `threads` (the caller counted; at least 1, at most [`MAX_THREADS`]).
    pub fn new(threads: usize) -> std::io::Result<Self> {
        let threads = threads.clamp(1, MAX_THREADS);
        let shared = Arc::new(Shared {
            state: Mutex::new(State { job: None, panicked: false, quit: false }),
            round: AtomicU64::new(0),
            busy: AtomicUsize::new(0),
            start: Condvar::new(),
            done: Condvar::new(),
        });
        let mut helpers = Vec::with_capacity(threads - 1);
        for k in 1..threads {
            let s = Arc::clone(&shared);
            let spawned = std::thread::Builder::new().name(format!("crew-{k}")).spawn(move || helper(&s, k));
            match spawned {
                Ok(h) => helpers.push(h),
                Err(e) => {
                    // The crew so far leaves with the error (its drop joins those started).
                    drop(Crew { shared, helpers });
                    return Err(e);
                }
            }
        }
        Ok(Crew { shared, helpers })
    }

    pub fn threads(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Jobs run on the whole crew so far (a crew of one thread runs none: its jobs are plain
    /// calls).
    pub fn rounds(&self) -> u64 {
        self.shared.round.load(Ordering::SeqCst)
    }

    /// Run `job` on every thread of the crew at once, each told its number (the caller's is 0),
    /// and return when all have returned from it. A panic in any share is raised again here,
    /// after every share has ended.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.helpers.is_empty() {
            job(0);
            return;
        }
        // SAFETY: only the lifetime is erased. Helpers call the closure between taking this
        // round's job and decrementing `busy`, and this function does not return before `busy`
        // is back to zero and the job taken away (the caller's own share cannot unwind past
        // that wait: it runs inside `catch_unwind`); so no helper touches the closure after the
        // borrow ends.
        let erased = unsafe {
            std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), *const (dyn Fn(usize) + Sync + 'static)>(job)
        };
        {
            let mut s = self.shared.lock();
            s.job = Some(Job(erased));
            s.panicked = false;
            self.shared.busy.store(self.helpers.len(), Ordering::SeqCst);
            self.shared.round.fetch_add(1, Ordering::SeqCst);
        }
        self.shared.start.notify_all();
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let helper_panicked = self.wait_helpers();
        if let Err(p) = mine {
            resume_unwind(p);
        }
        assert!(!helper_panicked, "a crew thread's share of the job panicked");
    }

    /// Do `work` on every piece of `pieces`, on every thread of the crew at once (each its own
    /// share first: [`Pieces::drain`]).
    pub fn run_pieces<T: Send>(&self, pieces: &Pieces<T>, work: impl Fn(T) + Sync) {
        let threads = self.threads();
        self.run(&|me| pieces.drain(me, threads, &work));
    }
}

impl Crew {
    /// Wait until every helper has finished the current job, then take it away; whether a
    /// helper's share panicked.
    fn wait_helpers(&self) -> bool {
        let shared = &*self.shared;
        let busy = || shared.busy.load(Ordering::SeqCst) > 0;
        watch(|| !busy());
        let mut s = shared.lock();
        // A helper that finishes takes the lock before it notifies: no wake-up is lost between
        // this look and the wait.
        while busy() {
            s = shared.done.wait(s).unwrap_or_else(PoisonError::into_inner);
        }
        s.job = None;
        s.panicked
    }
}

fn helper(shared: &Shared, me: usize) {
    let mut seen = 0;
    loop {
        let fresh = || shared.round.load(Ordering::SeqCst) != seen;
        watch(fresh);
        let job = {
            let mut s = shared.lock();
            // The round is bumped while holding the lock: no wake-up is lost here either.
            while !fresh() && !s.quit {
                s = shared.start.wait(s).unwrap_or_else(PoisonError::into_inner);
            }
            if s.quit {
                return;
            }
            seen = shared.round.load(Ordering::SeqCst);
            s.job
        };
        let ok = match job {
            // SAFETY: this round's job, still borrowed by `Crew::run` until `busy` reaches zero
            // (we decrement it below, after the last use).
            Some(Job(f)) => catch_unwind(AssertUnwindSafe(|| unsafe { (*f)(me) })).is_ok(),
            None => true,
        };
        let mut s = shared.lock();
        s.panicked |= !ok;
        if shared.busy.fetch_sub(1, Ordering::SeqCst) == 1 {
            shared.done.notify_one();
        }
    }
}

impl Drop for Crew {
    fn drop(&mut self) {
        self.shared.lock().quit = true;
        self.shared.start.notify_all();
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

/// A job's pieces, cut in as many shares as the crew has threads: each thread does its own
/// share first, in order, then helps with what is left of the others' from their ends. Piece
/// `k` is taken at most once. A thread that keeps its share from tick to tick keeps the agents'
/// memory in its core's cache (handing pieces out first come, first served made a tick at a
/// hundred robots slower than on one thread). Up to [`Pieces::MAX`] pieces, kept on the stack
/// (no allocation per job).
pub struct Pieces<T> {
    slots: [Mutex<Option<T>>; Pieces::<()>::MAX],
    len: usize,
}

impl<T> std::fmt::Debug for Pieces<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pieces").field("len", &self.len).finish()
    }
}

impl<T> Pieces<T> {
    pub const MAX: usize = 64;

    /// The pieces of `items` (at most [`Pieces::MAX`]; more is a caller's error and is
    /// refused by an assertion).
    pub fn new(items: impl IntoIterator<Item = T>) -> Self {
        let mut slots = [const { Mutex::new(None) }; Pieces::<()>::MAX];
        let mut len = 0;
        for item in items {
            assert!(len < Self::MAX, "more than {} pieces", Self::MAX);
            *slots[len].get_mut().unwrap_or_else(PoisonError::into_inner) = Some(item);
            len += 1;
        }
        Pieces { slots, len }
    }

    fn take(&self, k: usize) -> Option<T> {
        self.slots[k].lock().unwrap_or_else(PoisonError::into_inner).take()
    }

    /// The pieces of share `t` of `threads`: a contiguous run of them.
    fn share(&self, t: usize, threads: usize) -> std::ops::Range<usize> {
        let threads = threads.max(1);
        (t * self.len / threads)..((t + 1) * self.len / threads)
    }

    /// Thread `me` of `threads`: do `work` on its share, then on any piece of the others'
    /// still left.
    pub fn drain(&self, me: usize, threads: usize, mut work: impl FnMut(T)) {
        for k in self.share(me, threads) {
            if let Some(p) = self.take(k) {
                work(p);
            }
        }
        for other in (1..threads).map(|d| (me + d) % threads) {
            for k in self.share(other, threads).rev() {
                if let Some(p) = self.take(k) {
                    work(p);
                }
            }
        }
    }
}

/// How many pieces to cut `n` items into for a crew of `threads`: enough that a thread that
/// starts late still finds some (four a thread), none smaller than `min_piece` items.
pub fn pieces_for(n: usize, threads: usize, min_piece: usize) -> usize {
    let by_size = n.div_ceil(min_piece.max(1));
    (threads * 4).min(by_size).clamp(1, Pieces::<()>::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_thread_runs_the_job_and_every_piece_is_taken_once() {
        for threads in [1, 2, 3, 5] {
            let crew = Crew::new(threads).expect("threads start");
            assert_eq!(crew.threads(), threads);
            for round in 0..200u64 {
                let mut out = vec![0u64; 1000];
                let n = pieces_for(out.len(), threads, 7);
                let size = out.len().div_ceil(n);
                let pieces = Pieces::new(out.chunks_mut(size).enumerate());
                let ran = [const { AtomicUsize::new(0) }; MAX_THREADS];
                crew.run(&|me| {
                    ran[me].fetch_add(1, Ordering::Relaxed);
                    pieces.drain(me, threads, |(k, chunk)| {
                        for (j, x) in chunk.iter_mut().enumerate() {
                            *x += (k * size + j) as u64 + round;
                        }
                    });
                });
                let ran: Vec<usize> = ran.iter().map(|r| r.load(Ordering::Relaxed)).collect();
                assert!(
                    ran[..threads].iter().all(|&r| r == 1) && ran[threads..].iter().all(|&r| r == 0),
                    "each thread once: {ran:?}"
                );
                assert!(out.iter().enumerate().all(|(i, &x)| x == i as u64 + round), "each item once");
            }
        }
    }

    #[test]
    fn threads_that_do_nothing_leave_their_shares_to_the_caller() {
        let crew = Crew::new(3).expect("threads start");
        let mut out = vec![0u8; 100];
        let pieces = Pieces::new(out.chunks_mut(10));
        // Threads 1 and 2 never ask for a piece; the caller does their shares too.
        crew.run(&|me| {
            if me == 0 {
                pieces.drain(me, 3, |chunk| chunk.iter_mut().for_each(|x| *x += 1));
            }
        });
        assert!(out.iter().all(|&x| x == 1), "{out:?}");
    }

    #[test]
    fn shares_are_contiguous_runs_of_pieces_that_cover_them_all() {
        let pieces = Pieces::new(0..10);
        let shares: Vec<_> = (0..3).map(|t| pieces.share(t, 3)).collect();
        assert_eq!(shares, vec![0..3, 3..6, 6..10]);
        assert_eq!(Pieces::new(0..8).share(1, 2), 4..8);
        assert_eq!(Pieces::new(0..1).share(0, 1), 0..1);
        // Each thread starts with its own share, in order, then the others' from their ends.
        let order = Mutex::new(Vec::new());
        pieces.drain(1, 3, |p| order.lock().expect("lock").push(p));
        assert_eq!(order.into_inner().expect("lock"), vec![3, 4, 5, 9, 8, 7, 6, 2, 1, 0]);
    }

    #[test]
    fn a_panic_in_a_share_reaches_the_caller_after_every_share_ended() {
        for failing in [0, 1] {
            let crew = Crew::new(2).expect("threads start");
            let ended = AtomicUsize::new(0);
            let r = catch_unwind(AssertUnwindSafe(|| {
                crew.run(&|me| {
                    if me == failing {
                        panic!("a share fails");
                    }
                    std::thread::sleep(std::time::Duration::from_millis(20));
                    ended.fetch_add(1, Ordering::SeqCst);
                });
            }));
            assert!(r.is_err(), "thread {failing}'s panic is raised in the caller");
            assert_eq!(ended.load(Ordering::SeqCst), 1, "the other share ran to its end first");
            // And the crew still works.
            let ran = AtomicUsize::new(0);
            crew.run(&|_| {
                ran.fetch_add(1, Ordering::SeqCst);
            });
            assert_eq!(ran.into_inner(), 2);
            assert_eq!(crew.rounds(), 2);
        }
    }

    #[test]
    fn a_crew_dropped_has_ended_its_threads() {
        let crew = Crew::new(3).expect("threads start");
        assert_eq!(format!("{crew:?}"), "Crew { threads: 3 }");
        assert_eq!(format!("{:?}", Pieces::new(0..5)), "Pieces { len: 5 }");
        let shared = Arc::downgrade(&crew.shared);
        crew.run(&|_| {});
        drop(crew);
        assert!(shared.upgrade().is_none(), "every helper let go of the crew's state: it has ended");
        // One thread: no helpers, and a job is a plain call.
        let one = Crew::new(1).expect("no threads to start");
        one.run(&|me| assert_eq!(me, 0));
        assert_eq!((one.threads(), one.rounds()), (1, 0));
    }

    #[test]
    fn pieces_are_at_least_the_minimum_and_at_most_the_cap() {
        assert_eq!(pieces_for(0, 2, 8), 1);
        assert_eq!(pieces_for(10, 2, 8), 2);
        assert_eq!(pieces_for(141, 2, 8), 8);
        assert_eq!(pieces_for(1339, 16, 8), 64);
        assert_eq!(pieces_for(1339, 1, 8), 4);
    }
}
