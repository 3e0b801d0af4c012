//! What a recording or a viewer shows of a run: the static [`Scene`] and one [`Snapshot`] per
//! tick, both taken from the world's truth (true poses, true spot occupancy, the radio links the
//! medium delivered), never from what controllers believe. Pure data; the files, the pictures
//! and the web page are in `chapar-view` and the launcher.

use serde::{Deserialize, Serialize};

use crate::geometry::Rect;
use crate::scenario::{Charger, Color, Method, Role, Scenario};
use crate::world::{Delivery, Event, Status, World};

/// The parts of a run that do not change: the arena and who is in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub name: String,
    pub method: Method,
    pub seed: u64,
    pub run_ticks: u64,
    pub control_period_s: f64,
    pub arena: Rect,
    pub robot_radius_m: f64,
    pub obstacles: Vec<Rect>,
    pub spots: Vec<SceneSpot>,
    pub chargers: Vec<SceneCharger>,
    /// Every agent, in the world's order (the order of [`Snapshot::agents`]).
    pub agents: Vec<SceneAgent>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneSpot {
    pub id: u16,
    pub rect: Rect,
    pub color: Color,
    /// How many robots the spot needs (PAPER M2: its area over one robot's share).
    pub capacity: u16,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneCharger {
    pub center: [f64; 2],
    pub radius_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneAgent {
    pub role: Role,
    pub id: u16,
    pub radio_range_m: f64,
}

/// The world at the end of one tick.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub tick: u64,
    pub agents: Vec<AgentState>,
    /// Robots working in each spot now (same order as [`Scene::spots`]).
    pub occupancy: Vec<u16>,
    /// Radio deliveries of this tick, `[sender, receiver]` as indices into `agents`.
    pub links: Vec<[u32; 2]>,
    /// Agents that failed this tick (PAPER F1).
    pub faults: Vec<FaultMark>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    pub role: Role,
    pub id: u16,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub status: Status,
    /// The color a worker forages for (PAPER W1, PAPER D1); none for couriers and stations.
    pub color: Option<Color>,
    /// Battery left in ticks; none when unlimited (stations; couriers with an unlimited battery).
    pub energy_ticks: Option<f64>,
    pub alive: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultMark {
    pub agent: u32,
    /// A scheduled fault (a planned kill) rather than a death the world noticed.
    pub planned: bool,
}

impl Scene {
    pub fn of(world: &World) -> Scene {
        let sc: &Scenario = world.scenario();
        Scene {
            name: sc.name.clone(),
            method: world.method(),
            seed: sc.framework.seed,
            run_ticks: sc.framework.run_ticks,
            control_period_s: sc.framework.control_period_s,
            arena: sc.arena,
            robot_radius_m: sc.robot.radius_m,
            obstacles: sc.obstacles.clone(),
            spots: sc
                .spots
                .iter()
                .map(|s| SceneSpot {
                    id: s.id,
                    rect: s.rect,
                    color: s.color,
                    capacity: Scenario::capacity(s.rect.area()),
                })
                .collect(),
            chargers: sc
                .chargers
                .iter()
                .map(|c: &Charger| SceneCharger { center: [c.center.x, c.center.y], radius_m: c.radius_m })
                .collect(),
            agents: world
                .agents()
                .iter()
                .map(|a| SceneAgent { role: a.agent.role, id: a.agent.id, radio_range_m: a.radio_range_m })
                .collect(),
        }
    }
}

impl Snapshot {
    /// Fill `self` with the world after a step (call it before the step's events are drained,
    /// so that this tick's failures are seen). `delivery` is what the step routed. Reuses the
    /// vectors it holds.
    pub fn capture(&mut self, world: &World, delivery: &Delivery) {
        self.tick = world.tick().saturating_sub(1);
        self.agents.clear();
        for (info, b) in world.agents().iter().zip(world.bodies()) {
            self.agents.push(AgentState {
                role: info.agent.role,
                id: info.agent.id,
                x: b.pos.x,
                y: b.pos.y,
                heading: b.heading,
                status: b.status,
                color: b.color,
                energy_ticks: b.energy_ticks.is_finite().then_some(b.energy_ticks),
                alive: b.alive,
            });
        }
        self.occupancy.clear();
        self.occupancy.resize(world.scenario().spots.len(), 0);
        for b in world.bodies() {
            if b.alive
                && b.solid
                && b.status == Status::Working
                && let Some(s) = world.spot_at(b.pos)
                && let Some(n) = self.occupancy.get_mut(usize::from(s))
            {
                *n += 1;
            }
        }
        self.links.clear();
        for (to, inbox) in delivery.inbox.iter().enumerate() {
            for &m in inbox {
                if let Some(from) = delivery.messages.get(m as usize).and_then(|msg| world.index_of(msg.from)) {
                    self.links.push([from as u32, to as u32]);
                }
            }
        }
        self.faults.clear();
        for e in world.pending_events() {
            if let Event::Failed { agent, planned, .. } = *e {
                self.faults.push(FaultMark { agent, planned });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::runner::Simulation;

    fn scenario() -> Arc<Scenario> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
        Arc::new(Scenario::load(std::path::Path::new(path)).expect("paper scenario loads"))
    }

    #[test]
    fn snapshots_show_the_worlds_truth() {
        let mut sim = Simulation::new(scenario(), Method::DECENTRALIZED);
        let scene = Scene::of(sim.world());
        assert_eq!(scene.agents.len(), sim.world().agents().len());
        let mut snap = Snapshot::default();
        let (mut links, mut working) = (0, 0);
        for _ in 0..1500 {
            sim.step_with(|w, d| snap.capture(w, d));
            assert_eq!(snap.tick + 1, sim.world().tick());
            for (a, b) in snap.agents.iter().zip(sim.world().bodies()) {
                assert_eq!((a.x, a.y, a.heading, a.alive), (b.pos.x, b.pos.y, b.heading, b.alive));
            }
            links += snap.links.len();
            working += snap.occupancy.iter().map(|&n| usize::from(n)).sum::<usize>();
            // A spot's occupancy: the live robots working inside it, no one else.
            for (s, &n) in snap.occupancy.iter().enumerate() {
                let inside =
                    sim.world().bodies().iter().filter(|b| {
                        b.alive && b.status == Status::Working && sim.world().spot_at(b.pos) == Some(s as u16)
                    });
                assert_eq!(usize::from(n), inside.count(), "spot {s} at tick {}", snap.tick);
            }
            let n = snap.agents.len() as u32;
            assert!(snap.links.iter().all(|&[f, t]| f < n && t < n && f != t));
        }
        assert!(links > 0, "tables are flooded, so some radio links are delivered");
        assert!(working > 0, "some robots work in spots within 1500 ticks");
        let workers = snap.agents.iter().filter(|a| a.role == Role::Worker);
        assert!(workers.clone().all(|a| a.color.is_some() && a.energy_ticks.is_some()));
        assert!(snap.agents.iter().filter(|a| a.role != Role::Worker).all(|a| a.color.is_none()));
        // Couriers have a battery (ours, `couriers.battery_ticks`), stations none.
        for a in snap.agents.iter().filter(|a| a.role != Role::Worker) {
            assert_eq!(a.energy_ticks.is_some(), a.role == Role::Courier, "{:?}", a.role);
        }
    }

    #[test]
    fn a_failure_is_marked_in_its_tick() {
        let mut sim = Simulation::new(scenario(), Method::STATIC);
        let mut snap = Snapshot::default();
        sim.step_with(|w, d| snap.capture(w, d));
        assert!(snap.faults.is_empty());
        sim.world_mut().fail(2, false);
        sim.step_with(|w, d| snap.capture(w, d));
        assert_eq!(snap.faults, vec![FaultMark { agent: 2, planned: false }]);
        assert!(!snap.agents[2].alive);
        sim.step_with(|w, d| snap.capture(w, d));
        assert!(snap.faults.is_empty(), "marked once");
    }
}
