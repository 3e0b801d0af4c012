//! The paper's experiment-2 scenario with another number of workers, for tests that need a
//! swarm large enough to be cut in pieces (`Simulation::with_threads` steps 16 agents or fewer
//! on one thread).

use std::sync::Arc;

use chapar_core::Scenario;

const PAPER: &str = include_str!("../../../scenarios/paper/exp2-3g3b.toml");

/// The paper's arena with `workers` workers (its file says 10 in its one `count = 10`), seed
/// `seed`, `ticks` long.
pub fn with_workers(workers: usize, seed: u64, ticks: u64) -> Arc<Scenario> {
    assert_eq!(PAPER.matches("count = 10\n").count(), 1, "the paper scenario names its workers once");
    let text = PAPER.replace("count = 10\n", &format!("count = {workers}\n"));
    Arc::new(Scenario::from_toml(&text, "exp2-3g3b.toml").expect("valid").with_overrides(Some(seed), Some(ticks)))
}
