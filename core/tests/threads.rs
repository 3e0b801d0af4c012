//! An in-process run on several threads (`Simulation::with_threads`) is the run on one, bit for
//! bit: the result (trajectory hash included) and what every controller believes at the end.
mod paper;

use std::sync::Arc;

use chapar_core::Scenario;
use chapar_core::runner::Simulation;
use chapar_core::scenario::Method;

fn run(sc: &Arc<Scenario>, m: Method, threads: usize) -> Simulation {
    let mut sim = Simulation::new(Arc::clone(sc), m).with_threads(threads).expect("threads start");
    assert_eq!(sim.threads(), threads);
    sim.run(None);
    sim
}

#[test]
fn every_method_on_two_and_three_threads_is_the_run_on_one() {
    // 16 agents are stepped on one thread whatever the crew (too few to cut); 46 and 76 in
    // pieces, on every thread.
    for (workers, seed, ticks) in [(10, 1, 200), (40, 2, 250), (70, 5, 150)] {
        let sc = paper::with_workers(workers, seed, ticks);
        for m in Method::all() {
            let one = run(&sc, m, 1);
            assert!(one.result().radio.broadcasts > 50, "{m:?}: the radio carried traffic");
            for threads in [2, 3] {
                let many = run(&sc, m, threads);
                assert_eq!(many.result(), one.result(), "{m:?}, {workers} workers, {threads} threads: the result");
                assert!(many.agents() == one.agents(), "{m:?}, {workers} workers, {threads} threads: the controllers");
            }
        }
    }
}

#[test]
fn only_swarms_large_enough_to_cut_are_handed_to_the_threads() {
    // Over 30 ticks: 16 agents are sensed and stepped on the calling thread (no job for the
    // crew); 20 are stepped in pieces (two of at least 16) and sensed on the calling thread
    // (fewer than two pieces of 32); 46 both, two jobs a tick, but for the first tick's sensing,
    // which sizes the sensors' buffer on the calling thread.
    for (workers, jobs) in [(10, 0), (14, 30), (40, 59)] {
        let sc = paper::with_workers(workers, 1, 30);
        let sim = run(&sc, Method::DECENTRALIZED, 2);
        assert_eq!(sim.thread_rounds(), jobs, "{workers} workers");
    }
}
