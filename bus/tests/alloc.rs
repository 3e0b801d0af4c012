//! A counting allocator (per thread) over the real lockstep loop on iceoryx2: the world's tick
//! (sense, publish the frame, collect every answer, step, metrics) and every agent's tick (read
//! its part of the frame in place, step its controller, publish its action) allocate nothing of
//! their own in steady state; what is left is iceoryx2's one allocation per loaned sample. The
//! world and the agents run as threads of this test (each with its own iceoryx2 node), doing
//! what `world-server` and `serve_agent` do.
#[path = "../../core/tests/counting/mod.rs"]
mod counting;

use chapar_bus::frame::FrameParts;
use chapar_bus::{RunEnv, WorldLink, serve_agent};
use chapar_core::Scenario;
use chapar_core::controller::Agent;
use chapar_core::metrics::Recorder;
use chapar_core::scenario::Method;
use chapar_core::world::{Action, Delivery, World};
use std::sync::Arc;
use std::time::Duration;

use counting::allocations;

const WARM: u64 = 800;
const TICKS: u64 = 1300;

#[test]
fn the_lockstep_loop_allocates_only_iceoryx2s_sample_loans() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
    let sc = Arc::new(Scenario::load(std::path::Path::new(path)).expect("loads").with_overrides(None, Some(TICKS)));
    let method = Method::DECENTRALIZED;
    let run = format!("talloc{:x}", std::process::id());
    RunEnv::wipe(&run);
    let mut world = World::new(Arc::clone(&sc), method);
    let agents: Vec<_> = world.agents().iter().map(|a| a.agent).collect();
    let n = agents.len();
    let mut link = WorldLink::create(RunEnv::new(&run).expect("run id"), &agents).expect("world link");
    let (tx, rx) = std::sync::mpsc::channel::<(String, u64, u64)>();
    let threads: Vec<_> = agents
        .iter()
        .map(|&me| {
            let (sc, run, agents, tx) = (Arc::clone(&sc), run.clone(), agents.clone(), tx.clone());
            std::thread::spawn(move || {
                let mut controller = Agent::new(&sc, method, me);
                let (mut at_warm, mut at_end, mut steps) = (0, 0, 0);
                let end = serve_agent(RunEnv::new(&run).expect("run id"), me, &agents, |s, inbox, a| {
                    if s.tick == WARM {
                        at_warm = allocations();
                    }
                    if s.tick == TICKS - 1 {
                        at_end = allocations();
                    }
                    controller.step_into(s, inbox, a);
                    steps += 1;
                });
                end.expect("the agent runs to the end");
                let _ = tx.send((me.to_string(), at_end - at_warm, steps));
            })
        })
        .collect();
    drop(tx);
    let never = link.wait_for_agents(Duration::from_secs(30), &Vec::new).expect("agents join");
    assert!(never.is_empty());

    let mut recorder = Recorder::new(&world);
    let mut sensors = Vec::with_capacity(n);
    let mut delivery = Delivery::default();
    let mut actions = vec![Action::default(); n];
    let mut got = vec![false; n];
    let mut alive = vec![true; n];
    let mut world_allocs = 0;
    for tick in 0..TICKS {
        let before = allocations();
        world.sense_all(&mut sensors);
        for (a, b) in alive.iter_mut().zip(world.bodies()) {
            *a = b.alive;
        }
        link.publish(&FrameParts { tick, over: false, sensors: &sensors, alive: &alive, delivery: &delivery })
            .expect("publish");
        let c = link.collect(tick, &alive, &mut actions, &mut got, None).expect("collect");
        assert!(c.dead.is_empty() && c.hung.is_empty() && c.invalid == 0 && got.iter().all(|&g| g));
        world.step(&actions, &mut delivery);
        recorder.absorb(&mut world);
        if tick >= WARM {
            world_allocs += allocations() - before;
        }
    }
    world.sense_all(&mut sensors);
    link.publish(&FrameParts { tick: TICKS, over: true, sensors: &sensors, alive: &alive, delivery: &delivery })
        .expect("publish the end");
    let _ = link.collect(chapar_bus::frame::BYE_TICK, &alive, &mut actions, &mut got, None);
    for t in threads {
        t.join().expect("agent thread");
    }
    let reports: Vec<_> = rx.iter().collect();
    drop(link);
    RunEnv::wipe(&run);
    assert_eq!(reports.len(), n);
    assert!(world.radio_counters().deliveries > 1000, "the radio carried traffic");
    // Exactly one allocation per tick and process remains, and it is not ours: iceoryx2 0.10's
    // `Publisher::loan_slice` allocates a small shared state for every sample it lends (the
    // world's frame, each agent's action). Any allocation of our own code breaks these
    // equalities.
    assert_eq!(
        world_allocs,
        TICKS - WARM,
        "the world's {} steady-state ticks: one loan each, nothing else",
        TICKS - WARM
    );
    for (agent, allocs, steps) in reports {
        assert_eq!(steps, TICKS, "{agent} stepped every tick");
        assert_eq!(allocs, TICKS - 1 - WARM, "{agent}: one loan per steady-state tick, nothing else");
    }
}
