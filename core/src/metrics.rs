//! Metrics, computed from world events only — never by reaching into a controller
//! (`docs/style.md` 6). Workers announce their status (and that they found a spot); the world
//! turns each announcement into an [`Event`] with the spot the worker truly stands in. The same
//! recorder runs in the in-process runner and in the world-server, so both produce the same
//! result, and it can be fed hand-built event sequences (the tests below).
//!
//! # Definitions
//! *T* is the threshold tick, `workers.foraging_threshold_ticks` (PAPER E6): every worker forages
//! from tick 0, so its foraging energy runs out then. "Before the threshold" means an event of a
//! tick < T. A worker failed at a tick < T is not *alive at the threshold*; one failed at T or
//! later is.
//!
//! Before the threshold (PAPER X1):
//! - *successful* (Fig. 3 right): workers that found a spot by their own search: they announced
//!   `Working` inside a spot before T, or they were surveying a newly found spot at T (PAPER M2:
//!   the spot is already found, only its measurement is under way) and their next status was
//!   `Working`. The second group is also counted on its own as `surveying_at_threshold`.
//! - *green spots found* (Fig. 3 left): green spots some robot announced as newly found while
//!   standing in them, before T.
//! - *deployed in green* (Fig. 4 right): successful workers whose spot was green.
//!
//! After the threshold (PAPER X2):
//! - *unsuccessful*: workers alive at the threshold and not successful.
//! - *absorbed* (Fig. 4 left, the paper's "successfulness of finding spots by robots after the
//!   threshold by applying the decision making mechanism"): unsuccessful workers that announced
//!   `Working` inside a spot with a free place at a tick ≥ T, *before their first `Returning`* at
//!   or after T, *coming from a trip*: their last status before it other than `Surveying` was
//!   `Travelling`. That is a placement made by the decision step: the spot chosen by PAPER W5 (or
//!   by a later decision after a failed one, PAPER W7), or a spot of the worker's colour met
//!   "while transferring to its appropriate spot" (PAPER W6, surveyed on the way or known).
//!   *absorption %* = 100 x absorbed / unsuccessful (null when nobody was unsuccessful).
//! - *found between decisions*: unsuccessful workers not absorbed that started work in a spot
//!   with a free place before their first return after T, coming from the random walk between
//!   two decisions that found nothing (PAPER W7's retries; status `Foraging`), not from a trip.
//!   The walk is a search, not the decision step: it is counted apart, and the figures and
//!   claims use *absorbed* alone (absorbed + found between decisions is what this project
//!   called absorption before).
//! - *eventually working*: unsuccessful workers that announced `Working` inside a spot at any
//!   tick ≥ T, by any path (a return, a recharge and a new search included); this was the
//!   project's absorption before the paper's definition was adopted, kept under its own name.
//!
//! Coverage (PAPER W8, ours):
//! - *saturation events*: a worker starting work in a spot that already holds its capacity
//!   (such a start is not a place found: it never counts as absorbed). Within a tick, workers
//!   that stop working are counted out before others are counted in.
//! - *over capacity*: spot-ticks with more workers than capacity; spots so at the end; and
//!   *displaced*, workers leaving a spot that held more than its capacity with them (the rule of PAPER W7
//!   resolving it).
//! - *starved spots at end*: spots with fewer working robots than their capacity at the end;
//!   *uncovered*: spots with none.
//! - *idle robot-ticks*: per tick ≥ T, the live workers not working at the end of that tick.
//! - *mean fill after the threshold*: per tick ≥ T, the places taken (a spot counted at most at
//!   its capacity) over all places, averaged over those ticks, percent. Spots are served for a
//!   while (the working part of the battery, PAPER W3) and then left, so coverage at the end alone
//!   says little.
//! - *all spots found tick*: the tick by which every spot had been announced as found.
//!
//! Trips (ours, to check that robots get where they decide to go): a worker walking to a spot it
//! chose (PAPER W5, PAPER W6, PAPER W7), a worker going to a charger (PAPER W3, PAPER W7), a
//! courier going to a station (PAPER C2, PAPER K2). Agents announce the trip they are on and its
//! goal (as they announce their status); the world judges from the true positions. A trip *reached*
//! its goal if the agent was truly there at some tick of it (inside the spot that holds the goal,
//! within the charger's radius, where it and the station hear each other), whatever it did next (a
//! full spot is given up at the spot: reached). Otherwise it ended *redirected* (the controller
//! changed its plan on news: the spot filled, PAPER W7; a spot on the way, PAPER W6; the battery,
//! PAPER W3), *timed out* (the deadline of PAPER W7), *not reached* (ended with no reason),
//! *failed* (the agent failed), or was unfinished at the end: *overdue* past the deadline of
//! PAPER W7 applied to the straight distance from where it began (`method.trip_deadline_*`), else
//! *in progress*. *Reached %* = reached / (reached + timed out + not reached + overdue): the trips
//! that ended for navigation's sake.

use serde::{Deserialize, Serialize};

use crate::radio::RadioCounters;
use crate::scenario::{AgentRef, Color, Method, Role, Scenario};
use crate::world::{Event, Status, TripKind, TripOutcome, World};

/// What became of a worker (see the definitions above).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Successful: found a spot by its own search before the threshold.
    FoundBeforeThreshold,
    /// Unsuccessful at the threshold, then placed by decision making (PAPER X2).
    Absorbed,
    /// Unsuccessful, not placed by decision making, but working in a spot found by the random
    /// walk between two decisions, before any return.
    FoundBetweenDecisions,
    /// Unsuccessful, not placed by decision making, but working later after a return.
    WorkingAfterReturn,
    /// Unsuccessful and never working after the threshold.
    Unabsorbed,
    /// Not alive at the end of the run.
    Failed,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeforeThreshold {
    pub successful: u32,
    /// Of `successful`: surveying a newly found spot at the threshold, then working in it.
    #[serde(default)]
    pub surveying_at_threshold: u32,
    pub green_spots_found: u32,
    pub deployed_in_green: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AfterThreshold {
    pub unsuccessful: u32,
    /// Placed by decision making, before the first return (PAPER X2).
    pub absorbed: u32,
    pub absorption_pct: Option<f64>,
    /// Not absorbed, but working in a spot found by the random walk between two decisions,
    /// before the first return (not the paper's measure: see the definitions).
    #[serde(default)]
    pub found_between_decisions: u32,
    #[serde(default)]
    pub found_between_decisions_pct: Option<f64>,
    /// Working at any later tick, by any path.
    #[serde(default)]
    pub eventually_working: u32,
    #[serde(default)]
    pub eventually_working_pct: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotResult {
    pub id: u16,
    pub color: Color,
    pub capacity: u16,
    pub deployed_at_end: u16,
    pub max_deployed: u16,
    pub first_found_tick: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
pub struct Coverage {
    pub saturation_events: u32,
    /// Spot-ticks with more workers than the spot's capacity.
    #[serde(default)]
    pub over_capacity_spot_ticks: u64,
    /// Spots with more workers than their capacity at the end.
    #[serde(default)]
    pub over_capacity_at_end: u32,
    /// Workers that left a spot holding more than its capacity (with them): over-capacity
    /// resolved (PAPER W7).
    #[serde(default)]
    pub displaced: u32,
    pub starved_spots_at_end: u32,
    pub uncovered_spots_at_end: u32,
    pub idle_robot_ticks: u64,
    /// Mean over the ticks ≥ T of the share of all spots' places that are taken, counting a
    /// spot at most at its capacity, percent (null before any such tick).
    #[serde(default)]
    pub mean_fill_pct_after_threshold: Option<f64>,
    /// The tick by which every spot had been found by some robot (null if some never were).
    pub all_spots_found_tick: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Energy {
    pub spent_ticks: f64,
    pub distance_m: f64,
    pub turned_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
pub struct FaultRecord {
    pub tick: u64,
    pub target: String,
    pub planned: bool,
    pub detected_tick: u64,
}

/// Trips of one kind (see the definitions).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(default)]
pub struct TripStats {
    pub started: u32,
    pub reached: u32,
    pub redirected: u32,
    pub timed_out: u32,
    pub not_reached: u32,
    pub failed: u32,
    /// Unfinished at the end of the run, past their deadline.
    pub overdue: u32,
    /// Unfinished at the end of the run, within their deadline.
    pub in_progress: u32,
    /// reached / (reached + timed out + not reached + overdue), percent.
    pub reached_pct: Option<f64>,
    /// Mean length of the trips that reached their goal, in ticks.
    pub mean_ticks_reached: Option<f64>,
}

/// Trips by where they go.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(default)]
pub struct Trips {
    /// Workers to a spot chosen from their table (PAPER W5, PAPER W6, PAPER W7).
    pub to_spot: TripStats,
    /// Workers to a charger (PAPER W3, PAPER W7).
    pub to_charger: TripStats,
    /// Couriers to a station (PAPER C2, PAPER K2).
    pub to_station: TripStats,
    /// All kinds together.
    pub all: TripStats,
}

/// How the world learned of a failure it did not plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detected {
    /// The agent's process ended or its node died: seen within a liveness check.
    Dead,
    /// Alive but silent past the reply deadline.
    Silent,
    /// The process ended before it joined the bus: it fails at tick 0.
    BeforeJoining,
}

/// When the world decided an unplanned failure, on the wall clock (for measuring how fast a
/// death is detected: the one who killed knows when it did).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    pub target: String,
    pub tick: u64,
    pub how: Detected,
    /// Milliseconds since the Unix epoch (CLOCK_REALTIME) when the world decided.
    pub unix_ms: f64,
}

/// How fast the run went (not part of the deterministic result).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// Shared memory the run's files hold (MB actually allocated, not their sparse sizes:
    /// iceoryx2's segments, connections and node records, the wake page), sampled with the
    /// agents' memory.
    pub shm_mb: f64,
    /// The world-server's CPU time over the tick loop's wall time, percent.
    pub world_cpu_pct: f64,
    /// Failures the world found (not planned), and when on the wall clock.
    pub detections: Vec<Detection>,
    /// Multi-process: how many of the world's waits for answers passed all of their 20 ms
    /// with nothing arriving (`chapar_bus::WorldLink::quiet_waits`). With every agent alive,
    /// each is an answer the wake-up did not deliver in time.
    pub quiet_waits: u64,
    /// Across processes, in lockstep: where the world-server's tick went (none in process, and
    /// none in real time, where the world also sleeps out each tick's period).
    pub split: Option<TickSplit>,
}

/// Where the world-server's tick went, on its own wall clock: means over the timed ticks, µs.
/// The parts add up to `tick_us`; `world_us` is what is left when the link's parts are taken
/// out (sensing, physics, the radio, the metrics, and a recording's or a viewer's copy of the
/// tick and planned kills when there are any). Not part of the deterministic result.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TickSplit {
    /// The mean tick.
    pub tick_us: f64,
    /// Writing the frame into a sample and sending it.
    pub frame_us: f64,
    /// The wake-up call: bumping the frame word and waking every agent waiting on it. Wall time
    /// of the system call, so it holds the time the world is off its core while agents it woke
    /// there run.
    pub wake_us: f64,
    /// Looking at the agents' ports for answers: receiving and decoding the actions.
    pub reading_us: f64,
    /// Asleep until the last answer is counted (or a liveness check is due).
    pub asleep_us: f64,
    /// The rest of the tick: the world's own step.
    pub world_us: f64,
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
    #[serde(default)]
    pub trips: Trips,
    pub faults: Vec<FaultRecord>,
    pub trajectory_hash: String,
    pub perf: Perf,
}

/// Per worker, what the recorder has seen of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct WorkerLog {
    /// Found a spot by its own search (see the definitions).
    successful: bool,
    /// Of those: surveying at the threshold, then working.
    by_survey: bool,
    /// Surveying at the threshold, and no other status since.
    surveying_at_threshold: bool,
    green: bool,
    /// Announced `Returning` at a tick ≥ T.
    returned_after: bool,
    /// Working at a tick ≥ T before the first return after T, coming from a trip.
    absorbed: bool,
    /// The same, coming from the random walk between decisions.
    found_between: bool,
    /// Its last status other than `Surveying` (and `Working`) was `Travelling`.
    on_trip: bool,
    /// Working at a tick ≥ T.
    worked_after: bool,
    alive_at_threshold: bool,
}

/// Watches world events and keeps the tallies. Purely event-driven: an agent's status is the
/// last one it announced (an agent starts as the world starts it: robots foraging, stations
/// relaying), and it is alive until its `Failed` event.
#[derive(Debug, Clone)]
pub struct Recorder {
    threshold: u64,
    agents: Vec<AgentRef>,
    status: Vec<Status>,
    alive: Vec<bool>,
    /// Per agent: the spot it is working in, if any.
    working_in: Vec<Option<u16>>,
    log: Vec<WorkerLog>,
    /// Whether the state at the threshold has been taken.
    crossed: bool,
    first_found: Vec<Option<u64>>,
    working_count: Vec<u16>,
    max_deployed: Vec<u16>,
    capacity: Vec<u16>,
    color: Vec<Color>,
    saturation_events: u32,
    displaced: u32,
    over_capacity_spot_ticks: u64,
    idle_robot_ticks: u64,
    /// Sum over the ticks ≥ T of the filled share of places, and the number of those ticks.
    fill_sum: f64,
    fill_ticks: u64,
    /// Per trip kind (spot, charger, station): the counts so far, and the reached trips' ticks.
    trip_counts: [TripStats; 3],
    trip_ticks: [u64; 3],
    /// Per agent: the trip it is on (its kind and the tick it is overdue from).
    active_trip: Vec<Option<(TripKind, u64)>>,
    faults: Vec<FaultRecord>,
    /// The tick's events, drained from the world (kept to reuse its buffer).
    scratch: Vec<Event>,
}

impl Recorder {
    pub fn new(world: &World) -> Self {
        let sc = world.scenario();
        let spots: Vec<(u16, Color)> = sc.spots.iter().map(|s| (Scenario::capacity(s.rect.area()), s.color)).collect();
        let agents: Vec<AgentRef> = world.agents().iter().map(|a| a.agent).collect();
        Self::with(sc.workers.foraging_threshold_ticks, &agents, &spots)
    }

    /// A recorder for these agents (in the world's index order) and spots (capacity, color),
    /// with threshold tick `threshold`.
    pub fn with(threshold: u64, agents: &[AgentRef], spots: &[(u16, Color)]) -> Self {
        let n = agents.len();
        Recorder {
            threshold,
            agents: agents.to_vec(),
            status: agents
                .iter()
                .map(|a| if a.role == Role::Station { Status::Relaying } else { Status::Foraging })
                .collect(),
            alive: vec![true; n],
            working_in: vec![None; n],
            log: vec![WorkerLog { alive_at_threshold: true, ..WorkerLog::default() }; n],
            crossed: false,
            first_found: vec![None; spots.len()],
            working_count: vec![0; spots.len()],
            max_deployed: vec![0; spots.len()],
            capacity: spots.iter().map(|s| s.0).collect(),
            color: spots.iter().map(|s| s.1).collect(),
            saturation_events: 0,
            displaced: 0,
            over_capacity_spot_ticks: 0,
            idle_robot_ticks: 0,
            fill_sum: 0.0,
            fill_ticks: 0,
            trip_counts: [TripStats::default(); 3],
            trip_ticks: [0; 3],
            active_trip: vec![None; n],
            faults: Vec::new(),
            scratch: Vec::with_capacity(crate::world::EVENTS_PER_AGENT * n),
        }
    }

    /// The state at the threshold: who is surveying a newly found spot as the foraging energy
    /// runs out.
    fn cross_threshold(&mut self) {
        if self.crossed {
            return;
        }
        self.crossed = true;
        for a in 0..self.agents.len() {
            let l = &mut self.log[a];
            l.surveying_at_threshold = self.agents[a].role == Role::Worker
                && self.alive[a]
                && !l.successful
                && self.status[a] == Status::Surveying;
        }
    }

    pub fn observe(&mut self, e: &Event) {
        if e.tick() >= self.threshold {
            self.cross_threshold();
        }
        match *e {
            Event::Status { tick, agent, status, spot } => {
                let a = agent as usize;
                self.status[a] = status;
                if self.agents[a].role != Role::Worker {
                    return;
                }
                let left = self.working_in[a].take();
                if let Some(old) = left {
                    self.working_count[usize::from(old)] -= 1;
                }
                let after = tick >= self.threshold;
                let log = &mut self.log[a];
                let by_survey = std::mem::take(&mut log.surveying_at_threshold);
                if after && status == Status::Returning {
                    log.returned_after = true;
                }
                // Where a start of work comes from: a trip (the decision step), or not.
                let from_trip = log.on_trip;
                match status {
                    Status::Travelling => log.on_trip = true,
                    Status::Surveying => {}
                    _ => log.on_trip = false,
                }
                if let Some(old) = left
                    && self.working_count[usize::from(old)] >= self.capacity[usize::from(old)]
                {
                    // It left a spot that held more than its capacity with it.
                    self.displaced += 1;
                }
                if status == Status::Working
                    && let Some(s) = spot
                {
                    let si = usize::from(s);
                    let saturating = self.working_count[si] >= self.capacity[si];
                    if saturating {
                        self.saturation_events += 1;
                    }
                    self.working_count[si] += 1;
                    self.max_deployed[si] = self.max_deployed[si].max(self.working_count[si]);
                    self.working_in[a] = Some(s);
                    if !after || (by_survey && !log.successful) {
                        log.by_survey |= after;
                        log.successful = true;
                        log.green |= self.color[si] == Color::Green;
                    } else {
                        // (For a successful worker working again these are set too, and never
                        // read: its outcome is its success.)
                        log.worked_after = true;
                        // A place in a spot that was already full is not one found.
                        let placed = !log.returned_after && !saturating;
                        log.absorbed |= placed && from_trip;
                        log.found_between |= placed && !from_trip;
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
            Event::TripStarted { agent, to, deadline, .. } => {
                self.active_trip[agent as usize] = Some((to, deadline));
                self.trip_counts[trip_index(to)].started += 1;
            }
            Event::TripEnded { agent, to, outcome, ticks, .. } => {
                self.active_trip[agent as usize] = None;
                let k = trip_index(to);
                let c = &mut self.trip_counts[k];
                match outcome {
                    TripOutcome::Reached => {
                        c.reached += 1;
                        self.trip_ticks[k] += ticks;
                    }
                    TripOutcome::Redirected => c.redirected += 1,
                    TripOutcome::TimedOut => c.timed_out += 1,
                    TripOutcome::NotReached => c.not_reached += 1,
                    TripOutcome::Failed => c.failed += 1,
                }
            }
            Event::Failed { tick, agent, planned } => {
                let a = agent as usize;
                self.alive[a] = false;
                if tick < self.threshold {
                    self.log[a].alive_at_threshold = false;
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

    /// Account the tick that has just been stepped (`tick` is its number), after its events.
    pub fn end_tick(&mut self, tick: u64) {
        if tick + 1 >= self.threshold {
            self.cross_threshold();
        }
        self.over_capacity_spot_ticks +=
            self.working_count.iter().zip(&self.capacity).filter(|(w, c)| w > c).count() as u64;
        if tick >= self.threshold {
            for a in 0..self.agents.len() {
                if self.agents[a].role == Role::Worker && self.alive[a] && self.status[a] != Status::Working {
                    self.idle_robot_ticks += 1;
                }
            }
            let places: u32 = self.capacity.iter().map(|&c| u32::from(c)).sum();
            if places > 0 {
                let taken: u32 =
                    self.working_count.iter().zip(&self.capacity).map(|(&w, &c)| u32::from(w.min(c))).sum();
                self.fill_sum += f64::from(taken) / f64::from(places);
                self.fill_ticks += 1;
            }
        }
    }

    /// Step the world's events of one tick into the recorder.
    pub fn absorb(&mut self, world: &mut World) {
        let tick = world.tick().saturating_sub(1);
        let mut events = std::mem::take(&mut self.scratch);
        events.extend(world.drain_events());
        self.observe_tick(&events, tick);
        events.clear();
        self.scratch = events;
    }

    /// The events of tick `tick`, then [`Self::end_tick`]. Within a tick, robots that stop
    /// working are counted out before others are counted in: the order of the world's events
    /// (agent index) must not make a spot look fuller than it is.
    pub fn observe_tick(&mut self, events: &[Event], tick: u64) {
        let leaving = |e: &Event| matches!(e, Event::Status { status, .. } if *status != Status::Working);
        for e in events.iter().filter(|e| leaving(e)) {
            self.observe(e);
        }
        for e in events.iter().filter(|e| !leaving(e)) {
            self.observe(e);
        }
        self.end_tick(tick);
    }

    /// Each worker's outcome, in the world's index order (None for couriers and stations).
    pub fn outcomes(&self) -> Vec<Option<Outcome>> {
        (0..self.agents.len())
            .map(|a| {
                let l = &self.log[a];
                (self.agents[a].role == Role::Worker).then(|| {
                    if !self.alive[a] {
                        Outcome::Failed
                    } else if l.successful {
                        Outcome::FoundBeforeThreshold
                    } else if l.absorbed {
                        Outcome::Absorbed
                    } else if l.found_between {
                        Outcome::FoundBetweenDecisions
                    } else if l.worked_after {
                        Outcome::WorkingAfterReturn
                    } else {
                        Outcome::Unabsorbed
                    }
                })
            })
            .collect()
    }

    /// The tallies before and after the threshold.
    pub fn threshold_counts(&self) -> (BeforeThreshold, AfterThreshold) {
        let workers = || (0..self.agents.len()).filter(|&a| self.agents[a].role == Role::Worker);
        let count = |f: &dyn Fn(&WorkerLog) -> bool| workers().filter(|&a| f(&self.log[a])).count() as u32;
        let unsuccessful = count(&|l| l.alive_at_threshold && !l.successful);
        let absorbed = count(&|l| l.alive_at_threshold && !l.successful && l.absorbed);
        let between = count(&|l| l.alive_at_threshold && !l.successful && !l.absorbed && l.found_between);
        let eventually = count(&|l| l.alive_at_threshold && !l.successful && l.worked_after);
        let pct = |k: u32| (unsuccessful > 0).then(|| 100.0 * f64::from(k) / f64::from(unsuccessful));
        let green_spots_found = (0..self.first_found.len())
            .filter(|&s| self.color[s] == Color::Green && self.first_found[s].is_some_and(|t| t < self.threshold))
            .count() as u32;
        (
            BeforeThreshold {
                successful: count(&|l| l.successful),
                surveying_at_threshold: count(&|l| l.by_survey),
                green_spots_found,
                deployed_in_green: count(&|l| l.successful && l.green),
            },
            AfterThreshold {
                unsuccessful,
                absorbed,
                absorption_pct: pct(absorbed),
                found_between_decisions: between,
                found_between_decisions_pct: pct(between),
                eventually_working: eventually,
                eventually_working_pct: pct(eventually),
            },
        )
    }

    /// Per spot (ids are the spots' 0-based order, as in the scenario).
    pub fn spot_results(&self) -> Vec<SpotResult> {
        (0..self.capacity.len())
            .map(|i| SpotResult {
                id: i as u16,
                color: self.color[i],
                capacity: self.capacity[i],
                deployed_at_end: self.working_count[i],
                max_deployed: self.max_deployed[i],
                first_found_tick: self.first_found[i],
            })
            .collect()
    }

    /// Coverage from the spots' results.
    pub fn coverage(&self, spots: &[SpotResult]) -> Coverage {
        let all_found = self.first_found.iter().try_fold(0u64, |m, f| f.map(|t| m.max(t)));
        Coverage {
            saturation_events: self.saturation_events,
            over_capacity_spot_ticks: self.over_capacity_spot_ticks,
            over_capacity_at_end: spots.iter().filter(|s| s.deployed_at_end > s.capacity).count() as u32,
            displaced: self.displaced,
            starved_spots_at_end: spots.iter().filter(|s| s.deployed_at_end < s.capacity).count() as u32,
            uncovered_spots_at_end: spots.iter().filter(|s| s.deployed_at_end == 0).count() as u32,
            idle_robot_ticks: self.idle_robot_ticks,
            mean_fill_pct_after_threshold: (self.fill_ticks > 0)
                .then(|| 100.0 * self.fill_sum / self.fill_ticks as f64),
            all_spots_found_tick: if spots.is_empty() { None } else { all_found },
        }
    }

    /// The trips, as of tick `now` (trips still under way are overdue from their deadline on).
    pub fn trips(&self, now: u64) -> Trips {
        let mut counts = self.trip_counts;
        let ticks = self.trip_ticks;
        for &(kind, deadline) in self.active_trip.iter().flatten() {
            let c = &mut counts[trip_index(kind)];
            if now >= deadline {
                c.overdue += 1;
            } else {
                c.in_progress += 1;
            }
        }
        let mut all = TripStats::default();
        for c in &counts {
            all.started += c.started;
            all.reached += c.reached;
            all.redirected += c.redirected;
            all.timed_out += c.timed_out;
            all.not_reached += c.not_reached;
            all.failed += c.failed;
            all.overdue += c.overdue;
            all.in_progress += c.in_progress;
        }
        let total_ticks: u64 = ticks.iter().sum();
        let finish = |c: &mut TripStats, ticks: u64| {
            let judged = c.reached + c.timed_out + c.not_reached + c.overdue;
            c.reached_pct = (judged > 0).then(|| 100.0 * f64::from(c.reached) / f64::from(judged));
            c.mean_ticks_reached = (c.reached > 0).then(|| ticks as f64 / f64::from(c.reached));
        };
        for (c, t) in counts.iter_mut().zip(ticks) {
            finish(c, t);
        }
        finish(&mut all, total_ticks);
        Trips { to_spot: counts[0], to_charger: counts[1], to_station: counts[2], all }
    }

    /// The failures seen, in order.
    pub fn faults(&self) -> &[FaultRecord] {
        &self.faults
    }

    pub fn finish(&self, world: &World, method: Method) -> RunResult {
        let sc = world.scenario();
        let (before_threshold, after_threshold) = self.threshold_counts();
        let outcomes = self.outcomes();
        let robots = (0..self.agents.len())
            .filter(|&a| self.agents[a].role != Role::Station)
            .map(|a| {
                let agent = self.agents[a];
                let is_worker = agent.role == Role::Worker;
                RobotResult {
                    id: agent.id,
                    role: agent.role,
                    initial_color: is_worker.then(|| sc.initial_color(agent.id)),
                    outcome: outcomes[a],
                    spot: self.working_in[a],
                    alive: self.alive[a],
                }
            })
            .collect();
        let spots = self.spot_results();
        let coverage = self.coverage(&spots);
        let counters = world.counters();
        let bodies = world.bodies();
        RunResult {
            scenario: sc.name.clone(),
            method,
            seed: sc.framework.seed,
            mode: String::new(),
            ticks: world.tick(),
            threshold_tick: self.threshold,
            before_threshold,
            after_threshold,
            coverage,
            spots,
            robots,
            energy: Energy {
                spent_ticks: counters.energy_spent_ticks,
                distance_m: bodies.iter().map(|b| b.distance_m).sum(),
                turned_rad: bodies.iter().map(|b| b.turned_rad).sum(),
            },
            collisions: counters.collisions,
            radio: world.radio_counters().into(),
            trips: self.trips(world.tick()),
            faults: self.faults.clone(),
            trajectory_hash: format!("{:016x}", world.trajectory_hash()),
            perf: Perf::default(),
        }
    }
}

fn trip_index(kind: TripKind) -> usize {
    match kind {
        TripKind::Spot => 0,
        TripKind::Charger => 1,
        TripKind::Station => 2,
    }
}

#[cfg(test)]
mod tests;
