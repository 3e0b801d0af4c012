//! A counting allocator (per thread) shows what a steady-state tick allocates: nothing.
mod counting;
mod paper;

use std::sync::Arc;

use counting::{all_allocations, allocations};

use chapar_core::Scenario;
use chapar_core::controller::Agent;
use chapar_core::metrics::Recorder;
use chapar_core::runner::Simulation;
use chapar_core::scenario::Method;
use chapar_core::world::{Action, Delivery, World};

/// A steady-state tick allocates nothing, for every method: the world's side (sense, step with
/// physics, collisions, radio routing and the message copies into the delivery, metrics) and
/// every controller (merging received tables, flooding its own, deciding). Counted over 500
/// ticks after an 800-tick warm-up in which tables, buffers and neighbour lists reach their size.
#[test]
fn a_steady_state_tick_allocates_nothing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
    for m in Method::all() {
        let sc = Arc::new(Scenario::load(std::path::Path::new(path)).expect("loads").with_overrides(None, Some(3000)));
        let mut world = World::new(Arc::clone(&sc), m);
        let mut agents: Vec<Agent> = world.agents().iter().map(|a| Agent::new(&sc, m, a.agent)).collect();
        let mut rec = Recorder::new(&world);
        let mut sensors = Vec::new();
        let mut actions = vec![Action::default(); agents.len()];
        let mut delivery = Delivery::default();
        let (mut world_allocs, mut controller_allocs, mut messages, mut merged) = (0, 0, 0, 0);
        for t in 0..1300 {
            let a0 = allocations();
            world.sense_all(&mut sensors);
            let a1 = allocations();
            for (i, ag) in agents.iter_mut().enumerate() {
                ag.step_into(&sensors[i], delivery.source(i).inbox(), &mut actions[i]);
            }
            let a2 = allocations();
            world.step(&actions, &mut delivery);
            rec.absorb(&mut world);
            let a3 = allocations();
            if t >= 800 {
                world_allocs += (a1 - a0) + (a3 - a2);
                controller_allocs += a2 - a1;
                messages += delivery.messages.len();
                merged += delivery.inbox.iter().map(Vec::len).sum::<usize>();
            }
        }
        assert!(
            messages > 100 && merged > messages,
            "{m:?}: the radio carried traffic ({messages} messages, {merged} receptions)"
        );
        assert_eq!(world_allocs, 0, "{m:?}: allocations by the world in 500 steady-state ticks");
        assert_eq!(controller_allocs, 0, "{m:?}: allocations by the controllers in 500 steady-state ticks");
    }
}

/// The same through the runner that both runtimes use: a whole tick of [`Simulation::step`]
/// (the frame, the exchange with the controllers, settling, planned kills, recording)
/// allocates nothing in steady state.
#[test]
fn a_steady_state_tick_of_the_runner_allocates_nothing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
    for m in Method::all() {
        let sc = Arc::new(Scenario::load(std::path::Path::new(path)).expect("loads").with_overrides(None, Some(3000)));
        let mut sim = Simulation::new(sc, m);
        sim.run(Some(800));
        let before = allocations();
        sim.run(Some(1300));
        assert_eq!(allocations() - before, 0, "{m:?}: allocations in 500 steady-state ticks of the runner");
        assert!(sim.result().radio.broadcasts > 100, "{m:?}: the radio carried traffic");
    }
}

/// And on three threads (`Simulation::with_threads`), with a swarm large enough to be cut in
/// pieces (76 agents): no thread of the crew allocates either, and handing out a tick's pieces
/// takes nothing from the heap. (Two methods: the one with workers alone and the one with
/// every kind of agent; the controllers of all four are counted on one thread above.)
#[test]
fn a_steady_state_tick_on_three_threads_allocates_nothing() {
    for m in [Method::STATIC, Method::DECENTRALIZED] {
        let sc = paper::with_workers(70, 1, 3000);
        let mut sim = Simulation::new(sc, m).with_threads(3).expect("threads start");
        sim.run(Some(800));
        let before = all_allocations();
        sim.run(Some(1300));
        assert_eq!(all_allocations() - before, 0, "{m:?}: allocations by any thread in 500 steady-state ticks");
        assert!(sim.result().radio.broadcasts > 100, "{m:?}: the radio carried traffic");
    }
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
    assert_eq!(allocations() - before, 1);
    drop(v);
    // Another thread's allocation counts in the process-wide count.
    let counted = std::thread::spawn(|| {
        let before = all_allocations();
        let v: Vec<u8> = std::hint::black_box(vec![1]);
        (all_allocations() > before, v.len())
    });
    assert_eq!(counted.join().ok(), Some((true, 1)));
}
