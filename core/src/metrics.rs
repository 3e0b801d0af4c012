//! Metrics, computed from world events and true positions only — never by reaching into a
//! controller (`../STYLE.md` 6). The same recorder runs in the in-process runner and in the
//! world-server, so both produce the same result.
//!
//! Definitions (PAPER X1, X2 and ours):
//! - *threshold tick*: `workers.foraging_threshold_ticks`; every worker forages from tick 0, so
//!   its foraging energy runs out then (E6).
//! - *successful before the threshold*: workers that announced `Working` while truly inside a
//!   spot at a tick before the threshold (they found it themselves: nobody decides earlier).
//! - *green spots found before the threshold*: green spots some robot announced as newly found
//!   (M2) while standing in them, before the threshold.
//! - *deployed in green before the threshold*: workers that announced `Working` inside a green
//!   spot before the threshold.
//! - *unsuccessful*: workers alive at the threshold and not successful before it; *absorbed*:
//!   those that later announced `Working` inside a spot (through decision making, W5-W7);
//!   *absorption %* = 100 x absorbed / unsuccessful (null when nobody was unsuccessful).
//! - *saturation events*: a worker starting work in a spot that already holds its capacity.
//! - *starved spots at end*: spots with fewer working robots than their capacity at the end;
//!   *uncovered*: spots with none.
//! - *idle robot-ticks*: ticks after the threshold in which a live worker was not working.

use serde::{Deserialize, Serialize};

use crate::radio::RadioCounters;
use crate::scenario::{AgentRef, Color, Method, Role, Scenario};
use crate::world::{Event, Status, World};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    FoundBeforeThreshold,
    Absorbed,
    Unabsorbed,
    Failed,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeforeThreshold {
    pub successful: u32,
    pub green_spots_found: u32,
    pub deployed_in_green: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AfterThreshold {
    pub unsuccessful: u32,
    pub absorbed: u32,
    pub absorption_pct: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpotResult {
    pub id: u16,
    pub color: Color,
    pub capacity: u16,
    pub deployed_at_end: u16,
    pub max_deployed: u16,
    pub first_found_tick: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotResult {
    pub id: u16,
    pub role: Role,
    pub initial_color: Option<Color>,
    /// Workers only.
    pub outcome: Option<Outcome>,
    /// The spot a worker is working in at the end.
    pub spot: Option<u16>,
    pub alive: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    pub saturation_events: u32,
    pub starved_spots_at_end: u32,
    pub uncovered_spots_at_end: u32,
    pub idle_robot_ticks: u64,
    /// The tick by which every spot had been found by some robot (null if some never were).
    pub all_spots_found_tick: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Energy {
    pub spent_ticks: f64,
    pub distance_m: f64,
    pub turned_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadioResult {
    pub broadcasts: u64,
    pub deliveries: u64,
    pub dropped: u64,
    pub bytes: u64,
    pub lost: u64,
    pub occluded: u64,
    pub oversized: u64,
    pub dropped_invalid: u64,
    pub bytes_delivered: u64,
}

impl From<RadioCounters> for RadioResult {
    fn from(c: RadioCounters) -> Self {
        RadioResult {
            broadcasts: c.broadcasts,
            deliveries: c.deliveries,
            dropped: c.dropped(),
            bytes: c.bytes,
            lost: c.lost,
            occluded: c.occluded,
            oversized: c.oversized,
            dropped_invalid: c.dropped_invalid,
            bytes_delivered: c.bytes_delivered,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub tick: u64,
    pub target: String,
    pub planned: bool,
    pub detected_tick: u64,
}

/// How fast the run went (not part of the deterministic result).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Perf {
    /// Wall time of the tick loop.
    pub wall_s: f64,
    pub ticks_per_s: f64,
    /// Per-tick wall time, median and 99th percentile (µs).
    pub tick_p50_us: f64,
    pub tick_p99_us: f64,
    /// From the world-server's start to its first frame (all agents connected), seconds.
    pub startup_s: f64,
    /// Mean resident and proportional set size of an agent process, sampled mid-run (MB).
    pub agent_rss_mb: f64,
    pub agent_pss_mb: f64,
    /// The world-server's CPU time over the tick loop's wall time, percent.
    pub world_cpu_pct: f64,
}

impl Perf {
    /// Wall time and the per-tick percentiles from the ticks' durations.
    pub fn from_ticks(wall_s: f64, ticks: u64, tick_us: &mut [f64]) -> Self {
        tick_us.sort_by(f64::total_cmp);
        let pct =
            |p: f64| if tick_us.is_empty() { 0.0 } else { tick_us[((tick_us.len() - 1) as f64 * p).round() as usize] };
        Perf {
            wall_s,
            ticks_per_s: ticks as f64 / wall_s.max(1e-9),
            tick_p50_us: pct(0.5),
            tick_p99_us: pct(0.99),
            ..Perf::default()
        }
    }
}

/// The result of one run: everything but `mode` and `perf` is a pure function of scenario,
/// method and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub scenario: String,
    pub method: Method,
    pub seed: u64,
    pub mode: String,
    pub ticks: u64,
    pub threshold_tick: u64,
    pub before_threshold: BeforeThreshold,
    pub after_threshold: AfterThreshold,
    pub spots: Vec<SpotResult>,
    pub robots: Vec<RobotResult>,
    pub coverage: Coverage,
    pub energy: Energy,
    pub collisions: u64,
    pub radio: RadioResult,
    pub faults: Vec<FaultRecord>,
    pub trajectory_hash: String,
    pub perf: Perf,
}

/// Watches world events and keeps the tallies.
#[derive(Debug, Clone)]
pub struct Recorder {
    threshold: u64,
    agents: Vec<AgentRef>,
    /// Per agent: the spot it is working in, if any.
    working_in: Vec<Option<u16>>,
    success_before: Vec<bool>,
    green_before: Vec<bool>,
    worked_after: Vec<bool>,
    alive_at_threshold: Vec<bool>,
    failed: Vec<bool>,
    first_found: Vec<Option<u64>>,
    working_count: Vec<u16>,
    max_deployed: Vec<u16>,
    capacity: Vec<u16>,
    color: Vec<Color>,
    saturation_events: u32,
    idle_robot_ticks: u64,
    faults: Vec<FaultRecord>,
    /// The tick's events, drained from the world (kept to reuse its buffer).
    scratch: Vec<Event>,
}

impl Recorder {
    pub fn new(world: &World) -> Self {
        let sc = world.scenario();
        let n = world.agents().len();
        let spots = sc.spots.len();
        Recorder {
            threshold: sc.workers.foraging_threshold_ticks,
            agents: world.agents().iter().map(|a| a.agent).collect(),
            working_in: vec![None; n],
            success_before: vec![false; n],
            green_before: vec![false; n],
            worked_after: vec![false; n],
            alive_at_threshold: vec![true; n],
            failed: vec![false; n],
            first_found: vec![None; spots],
            working_count: vec![0; spots],
            max_deployed: vec![0; spots],
            capacity: sc.spots.iter().map(|s| Scenario::capacity(s.rect.area())).collect(),
            color: sc.spots.iter().map(|s| s.color).collect(),
            saturation_events: 0,
            idle_robot_ticks: 0,
            faults: Vec::new(),
            scratch: Vec::with_capacity(4 * n),
        }
    }

    pub fn observe(&mut self, e: &Event) {
        match *e {
            Event::Status { tick, agent, status, spot } => {
                let a = agent as usize;
                if self.agents[a].role != Role::Worker {
                    return;
                }
                if let Some(old) = self.working_in[a].take() {
                    self.working_count[usize::from(old)] -= 1;
                }
                if status == Status::Working
                    && let Some(s) = spot
                {
                    let si = usize::from(s);
                    if self.working_count[si] >= self.capacity[si] {
                        self.saturation_events += 1;
                    }
                    self.working_count[si] += 1;
                    self.max_deployed[si] = self.max_deployed[si].max(self.working_count[si]);
                    self.working_in[a] = Some(s);
                    if tick < self.threshold {
                        self.success_before[a] = true;
                        self.green_before[a] |= self.color[si] == Color::Green;
                    } else if !self.failed[a] {
                        self.worked_after[a] = true;
                    }
                }
            }
            Event::Found { tick, spot, .. } => {
                let f = &mut self.first_found[usize::from(spot)];
                if f.is_none() {
                    *f = Some(tick);
                }
            }
            Event::Collision { .. } => {}
            Event::Failed { tick, agent, planned } => {
                let a = agent as usize;
                self.failed[a] = true;
                if tick < self.threshold {
                    self.alive_at_threshold[a] = false;
                }
                self.faults.push(FaultRecord {
                    tick,
                    target: self.agents[a].to_string(),
                    planned,
                    detected_tick: tick,
                });
            }
        }
    }

    /// Account the tick that has just been stepped (`tick` is its number).
    pub fn end_tick(&mut self, tick: u64, world: &World) {
        if tick >= self.threshold {
            for (a, b) in world.bodies().iter().enumerate() {
                if self.agents[a].role == Role::Worker && b.alive && b.status != Status::Working {
                    self.idle_robot_ticks += 1;
                }
            }
        }
    }

    /// Step the world's events of one tick into the recorder.
    pub fn absorb(&mut self, world: &mut World) {
        let tick = world.tick().saturating_sub(1);
        let mut events = std::mem::take(&mut self.scratch);
        events.extend(world.drain_events());
        for e in &events {
            self.observe(e);
        }
        events.clear();
        self.scratch = events;
        self.end_tick(tick, world);
    }

    pub fn finish(&self, world: &World, method: Method) -> RunResult {
        let sc = world.scenario();
        let workers: Vec<usize> = (0..self.agents.len()).filter(|&a| self.agents[a].role == Role::Worker).collect();
        let successful = workers.iter().filter(|&&a| self.success_before[a]).count() as u32;
        let unsuccessful: Vec<usize> =
            workers.iter().copied().filter(|&a| self.alive_at_threshold[a] && !self.success_before[a]).collect();
        let absorbed = unsuccessful.iter().filter(|&&a| self.worked_after[a]).count() as u32;
        let green_spots_found = (0..self.first_found.len())
            .filter(|&s| self.color[s] == Color::Green && self.first_found[s].is_some_and(|t| t < self.threshold))
            .count() as u32;
        let bodies = world.bodies();
        let robots = (0..self.agents.len())
            .filter(|&a| self.agents[a].role != Role::Station)
            .map(|a| {
                let agent = self.agents[a];
                let is_worker = agent.role == Role::Worker;
                let alive = bodies[a].alive;
                let outcome = is_worker.then(|| {
                    if !alive {
                        Outcome::Failed
                    } else if self.success_before[a] {
                        Outcome::FoundBeforeThreshold
                    } else if self.worked_after[a] {
                        Outcome::Absorbed
                    } else {
                        Outcome::Unabsorbed
                    }
                });
                RobotResult {
                    id: agent.id,
                    role: agent.role,
                    initial_color: is_worker.then(|| sc.initial_color(agent.id)),
                    outcome,
                    spot: self.working_in[a],
                    alive,
                }
            })
            .collect();
        let spots: Vec<SpotResult> = sc
            .spots
            .iter()
            .enumerate()
            .map(|(i, s)| SpotResult {
                id: s.id,
                color: s.color,
                capacity: self.capacity[i],
                deployed_at_end: self.working_count[i],
                max_deployed: self.max_deployed[i],
                first_found_tick: self.first_found[i],
            })
            .collect();
        let all_found = self.first_found.iter().try_fold(0u64, |m, f| f.map(|t| m.max(t)));
        let counters = world.counters();
        RunResult {
            scenario: sc.name.clone(),
            method,
            seed: sc.framework.seed,
            mode: String::new(),
            ticks: world.tick(),
            threshold_tick: self.threshold,
            before_threshold: BeforeThreshold {
                successful,
                green_spots_found,
                deployed_in_green: workers.iter().filter(|&&a| self.green_before[a]).count() as u32,
            },
            after_threshold: AfterThreshold {
                unsuccessful: unsuccessful.len() as u32,
                absorbed,
                absorption_pct: (!unsuccessful.is_empty())
                    .then(|| 100.0 * f64::from(absorbed) / unsuccessful.len() as f64),
            },
            coverage: Coverage {
                saturation_events: self.saturation_events,
                starved_spots_at_end: spots.iter().filter(|s| s.deployed_at_end < s.capacity).count() as u32,
                uncovered_spots_at_end: spots.iter().filter(|s| s.deployed_at_end == 0).count() as u32,
                idle_robot_ticks: self.idle_robot_ticks,
                all_spots_found_tick: if spots.is_empty() { None } else { all_found },
            },
            spots,
            robots,
            energy: Energy {
                spent_ticks: counters.energy_spent_ticks,
                distance_m: bodies.iter().map(|b| b.distance_m).sum(),
                turned_rad: bodies.iter().map(|b| b.turned_rad).sum(),
            },
            collisions: counters.collisions,
            radio: world.radio_counters().into(),
            faults: self.faults.clone(),
            trajectory_hash: format!("{:016x}", world.trajectory_hash()),
            perf: Perf::default(),
        }
    }
}
