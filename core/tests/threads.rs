//! An in-process run on several threads (`Simulation::with_threads`) is the run on one, bit for
//! bit: the result (trajectory hash included) and what every controller believes at the end.

use std::sync::Arc;

use chapar_core::Scenario;
use chapar_core::runner::Simulation;
use chapar_core::scenario::Method;

const PAPER: &str = include_str!("../../scenarios/paper/exp2-3g3b.toml");

fn scenario(workers: usize, seed: u64) -> Arc<Scenario> {
    // The paper's arena with `workers` workers (its file says 10 in its one `count = 10`).
    assert_eq!(PAPER.matches("count = 10\n").count(), 1, "the paper scenario names its workers once");
    let text = PAPER.replace("count = 10\n", &format!("count = {workers}\n"));
    Arc::new(Scenario::from_toml(&text, "exp2-3g3b.toml").expect("valid").with_overrides(Some(seed), None))
}

fn run(sc: &Arc<Scenario>, m: Method, threads: usize, ticks: u64) -> Simulation {
    let mut sim = Simulation::new(Arc::clone(sc), m).with_threads(threads).expect("threads start");
    assert_eq!(sim.threads(), threads);
    sim.run(Some(ticks));
    sim
}

#[test]
fn every_method_on_two_and_three_threads_is_the_run_on_one() {
    for (workers, seed, ticks) in [(10, 1, 700), (40, 5, 400)] {
        let sc = scenario(workers, seed);
        for m in Method::all() {
            let one = run(&sc, m, 1, ticks);
            assert!(one.result().radio.broadcasts > 50, "{m:?}: the radio carried traffic");
            for threads in [2, 3] {
                let many = run(&sc, m, threads, ticks);
                assert_eq!(many.result(), one.result(), "{m:?}, {workers} workers, {threads} threads: the result");
                assert!(many.agents() == one.agents(), "{m:?}, {workers} workers, {threads} threads: the controllers");
            }
        }
    }
}
