//! The in-process runner: the world and one controller per agent, stepped in one loop, no IPC.
//!
//! It runs the very same `core` code as the multi-process runtime; it is the reference for the
//! determinism tests and the baseline of the IPC-overhead benchmark (DESIGN §"Workspace").

use std::sync::Arc;

use crate::controller::Agent;
use crate::metrics::{Recorder, RunResult};
use crate::scenario::{Method, Scenario};
use crate::world::{Action, Delivery, Sensors, World};

/// A whole run in one process.
#[derive(Debug)]
pub struct Simulation {
    world: World,
    agents: Vec<Agent>,
    sensors: Vec<Sensors>,
    actions: Vec<Action>,
    delivery: Delivery,
    recorder: Recorder,
}

impl Simulation {
    pub fn new(scenario: Arc<Scenario>, method: Method) -> Self {
        let world = World::new(Arc::clone(&scenario), method);
        let agents = world.agents().iter().map(|a| Agent::new(&scenario, method, a.agent)).collect();
        let n = world.agents().len();
        let recorder = Recorder::new(&world);
        Self {
            recorder,
            world,
            agents,
            sensors: Vec::with_capacity(n),
            actions: vec![Action::default(); n],
            delivery: Delivery::default(),
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// One tick: sense, let every live controller step on its sensors and inbox, step the world.
    pub fn step(&mut self) {
        self.step_with(|_, _| {});
    }

    /// [`Self::step`], showing `observe` the world and the radio traffic right after the world's
    /// step, before its events are drained into the metrics (recordings use this).
    pub fn step_with(&mut self, observe: impl FnOnce(&World, &Delivery)) {
        self.world.sense_all(&mut self.sensors);
        let bodies = self.world.bodies();
        for (i, agent) in self.agents.iter_mut().enumerate() {
            if bodies[i].alive {
                agent.step_into(&self.sensors[i], self.delivery.source(i).inbox(), &mut self.actions[i]);
            } else {
                self.actions[i] = Action::default();
            }
        }
        let mut delivery = std::mem::take(&mut self.delivery);
        self.world.step(&self.actions, &mut delivery);
        observe(&self.world, &delivery);
        self.delivery = delivery;
        self.recorder.absorb(&mut self.world);
    }

    /// The controllers, for tests that check what robots believe (metrics never look here).
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Mutable controllers, for tests that set up what a robot believes.
    pub fn agents_mut(&mut self) -> &mut [Agent] {
        &mut self.agents
    }

    /// The result so far (`mode` and `perf` are left for the caller).
    pub fn result(&self) -> RunResult {
        self.recorder.finish(&self.world, self.world.method())
    }

    /// Run until the scenario's run length (or `ticks`, if given).
    pub fn run(&mut self, ticks: Option<u64>) {
        let end = ticks.unwrap_or(self.world.scenario().framework.run_ticks);
        while self.world.tick() < end {
            self.step();
        }
    }
}
