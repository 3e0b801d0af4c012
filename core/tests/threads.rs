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
    for (workers, seed, ticks) in [(10, 1, 300), (40, 2, 300), (70, 5, 300)] {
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
