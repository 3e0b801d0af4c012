//! The world: arena, bodies, differential-drive kinematics, collisions, sensors, energy, the
//! radio medium and fault effects. Pure: no I/O, no clock, randomness only from seeded streams.
//!
//! [`World::step`] runs the named stages of one control tick in one documented order
//! (`docs/style.md` 4): apply actions, integrate (with collisions, per physics sub-step), account
//! energy, apply faults, deliver radio, sense, record events. Agents are indexed densely:
//! workers (ids 1..=n) first, then couriers, then the stations that exist under the method.

use std::cell::Cell;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::crew::{Crew, Pieces, pieces_for};
use crate::geometry::{Grid, Rect, RectIndex, Vec2, ray_circle, ray_exit, wrap_angle};
use crate::radio::{Medium, MediumConfig, Node, Offer, RadioCounters};
use crate::rng::{Rng, stream};
use crate::scenario::{AgentRef, Color, Method, Role, Scenario};
use crate::table::{Decoding, History, Sender, Shared};

/// The fewest bodies a thread senses for at a time ([`World::sense_all_on`]; fewer than two
/// pieces' worth are sensed on the calling thread alone).
const BODIES_A_PIECE: usize = 32;

/// The e-puck's eight IR proximity sensors, angles from the heading (counter-clockwise
/// positive): ps0 front-right ... ps7 front-left, as on the real robot.
pub const PROXIMITY_ANGLES_RAD: [f64; 8] = [-0.30, -0.80, -1.57, -2.64, 2.64, 1.57, 0.80, 0.30];

/// (sin, cos) of [`PROXIMITY_ANGLES_RAD`], so that sensing takes one `sin_cos` per robot.
static PROXIMITY_SIN_COS: std::sync::LazyLock<[(f64, f64); 8]> =
    std::sync::LazyLock::new(|| PROXIMITY_ANGLES_RAD.map(f64::sin_cos));

/// What a robot announces about itself with each action. The world records changes as events;
/// metrics are computed from those events and the true positions, never from controller state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Status {
    /// Random walk looking for a spot (PAPER W2).
    #[default]
    Foraging = 0,
    /// Walking to a spot chosen from the table (PAPER W5).
    Travelling = 1,
    /// Deployed in a spot, cleaning and sampling (PAPER W3).
    Working = 2,
    /// Going back to the nest or a charger (PAPER W3, PAPER W7).
    Returning = 3,
    /// At a charger, recharging.
    Charging = 4,
    /// Courier or station duty.
    Relaying = 5,
    /// Nothing left to do (energy spent).
    Idle = 6,
    /// Measuring a newly found spot's centre and area (PAPER M2).
    Surveying = 7,
}

impl Status {
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            0 => Status::Foraging,
            1 => Status::Travelling,
            2 => Status::Working,
            3 => Status::Returning,
            4 => Status::Charging,
            5 => Status::Relaying,
            6 => Status::Idle,
            7 => Status::Surveying,
            _ => return None,
        })
    }
}

/// What a trip goes to: a chosen spot (PAPER W5, PAPER W6, PAPER W7), a charger (PAPER W3,
/// PAPER W7), a station (PAPER C2, PAPER K2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum TripKind {
    Spot = 1,
    Charger = 2,
    Station = 3,
}

impl TripKind {
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            1 => TripKind::Spot,
            2 => TripKind::Charger,
            3 => TripKind::Station,
            _ => return None,
        })
    }
}

/// A trip an agent announces it is on (for the trips measure: the world judges from the true
/// positions whether it got there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    pub kind: TripKind,
    /// Where the agent believes its goal is (a spot's estimated centre, a charger, a station).
    pub goal: [f64; 2],
}

/// Why a controller ended its trip this tick without (as it believes) getting there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Abandon {
    /// It learned something that changed its plan: the spot filled (PAPER W7), a better one on the
    /// way (PAPER W6), the battery (PAPER W3).
    Redirected = 1,
    /// The trip took too long (the deadline of PAPER W7).
    Deadline = 2,
}

impl Abandon {
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            1 => Abandon::Redirected,
            2 => Abandon::Deadline,
            _ => return None,
        })
    }
}

/// How a trip ended, as the world saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TripOutcome {
    /// The agent truly got to its goal (whatever it then did there).
    Reached,
    /// Ended by the controller for a reason other than navigation, before getting there.
    Redirected,
    /// Ended by the controller's deadline before getting there.
    TimedOut,
    /// Ended without getting there and without a reason.
    NotReached,
    /// The agent failed on the way.
    Failed,
}

/// Two announced goals of one kind this close are the same trip (a row's estimate may be
/// replaced by another robot's on the way; spots are a side, 30 cm, apart).
pub const SAME_GOAL_M: f64 = 0.15;

/// An agent's trip in progress, as the world tracks it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActiveTrip {
    kind: TripKind,
    goal: Vec2,
    start: u64,
    reached: bool,
}

/// One agent's command for one tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Action {
    /// Left and right wheel speeds; clamped by the world to the robot's limit.
    pub wheels_rad_s: [f64; 2],
    pub status: Status,
    /// A broadcast for everyone in range, delivered in the next frame.
    pub message: Option<Vec<u8>>,
    /// "I have just recorded a spot nobody had told me of" (PAPER M2): the world notes which
    /// spot the robot truly stands in.
    pub found_spot: bool,
    /// Received payloads this agent could not decode (counted as `radio.dropped_invalid`).
    pub invalid_rx: u16,
    /// The color a worker forages for (PAPER W1, PAPER D1), announced for recordings and viewers
    /// only: no metric reads it.
    pub color: Option<Color>,
    /// The trip the agent is on this tick, if any.
    pub trip: Option<Trip>,
    /// Set in the tick a controller ends its trip without getting there, with why.
    pub abandon: Option<Abandon>,
}

/// What one agent senses at the start of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    pub tick: u64,
    /// Distance from the body's edge to the nearest thing along each IR sensor's ray, capped at
    /// the proximity range (the cap means "nothing seen").
    pub proximity_m: [f64; 8],
    /// Color of the floor under the robot's centre, if it is a spot (PAPER E3).
    pub ground: Option<Color>,
    pub gps_m: [f64; 2],
    pub compass_rad: f64,
    /// Battery left, in ticks of operation.
    pub energy_ticks: f64,
}

/// A message in flight: who sent it (fixed by the world, never by the payload), its bytes,
/// their [`crate::radio::digest`] (taken by the world once, for all receivers), and the table
/// they hold as the first receiver that needed it decoded it, for the others
/// ([`crate::table::Decoding`]; the world resets it whenever the bytes change). A message the
/// world sent also says which agent sent it, by index, and at which tick: the sender's
/// [`crate::table::History`] in the [`Delivery`] and the message's number in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub from: AgentRef,
    pub bytes: Vec<u8>,
    pub digest: u64,
    pub decoded: Decoding,
    pub sent: Option<(u32, u64)>,
}

impl Message {
    pub fn new(from: AgentRef, bytes: Vec<u8>) -> Self {
        let digest = crate::radio::digest(&bytes);
        Message { from, bytes, digest, decoded: Decoding::new(), sent: None }
    }
}

/// Each agent's [`History`] as a sender, by agent index, for the receivers of its messages to
/// share in process. A copy starts empty (always safe: see [`History`]) and all are equal.
#[derive(Debug, Default)]
pub struct Histories(Vec<std::sync::Mutex<History>>);

impl Histories {
    /// An empty history for each of `n` senders.
    pub fn new(n: usize) -> Self {
        Histories((0..n).map(|_| std::sync::Mutex::new(History::new())).collect())
    }
}

impl Clone for Histories {
    fn clone(&self) -> Self {
        Histories::default()
    }
}

impl PartialEq for Histories {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The radio traffic of one tick: each message once, and per receiver the indices of the
/// messages it may read, in sender order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Delivery {
    pub messages: Vec<Message>,
    pub inbox: Vec<Vec<u32>>,
    pub histories: Histories,
}

impl Delivery {
    /// The inbox of `agent`: call [`DeliveryInbox::inbox`] on it.
    pub fn source(&self, agent: usize) -> DeliveryInbox<'_> {
        DeliveryInbox {
            messages: &self.messages,
            indices: self.inbox.get(agent).map_or(&[], |v| v.as_slice()),
            histories: &self.histories.0,
        }
    }
}

/// A message as a controller reads it: who sent it, the bytes, wherever they live (a
/// [`Delivery`] in process, a shared-memory frame in an agent process), the world's
/// [`crate::radio::digest`] of them, and in process what its receivers share (its decoding
/// and its sender's history; `None` in an agent process, which decodes what it hears itself).
#[derive(Debug, Clone, Copy)]
pub struct MsgRef<'a> {
    pub from: AgentRef,
    pub bytes: &'a [u8],
    pub digest: u64,
    pub shared: Option<Shared<'a>>,
}

/// Where an inbox's messages come from.
pub trait InboxSource {
    fn count(&self) -> usize;
    /// Message `k` of `count()`, in sender order.
    fn message(&self, k: usize) -> MsgRef<'_>;
}

/// One agent's messages inside a [`Delivery`].
#[derive(Debug, Clone, Copy)]
pub struct DeliveryInbox<'a> {
    messages: &'a [Message],
    indices: &'a [u32],
    histories: &'a [std::sync::Mutex<History>],
}

impl DeliveryInbox<'_> {
    pub fn inbox(&self) -> Inbox<'_> {
        Inbox { src: self }
    }
}

impl InboxSource for DeliveryInbox<'_> {
    fn count(&self) -> usize {
        self.indices.len()
    }
    fn message(&self, k: usize) -> MsgRef<'_> {
        let m = &self.messages[self.indices[k] as usize];
        let sender = m.sent.and_then(|(i, seq)| Some(Sender { history: self.histories.get(i as usize)?, seq }));
        MsgRef {
            from: m.from,
            bytes: &m.bytes,
            digest: m.digest,
            shared: Some(Shared { decoding: &m.decoded, sender }),
        }
    }
}

struct NoMessages;

impl InboxSource for NoMessages {
    fn count(&self) -> usize {
        0
    }
    fn message(&self, _: usize) -> MsgRef<'_> {
        unreachable!("an empty inbox has no message")
    }
}

/// The messages one agent receives this tick, in sender order.
#[derive(Clone, Copy)]
pub struct Inbox<'a> {
    src: &'a dyn InboxSource,
}

impl std::fmt::Debug for Inbox<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<'a> Inbox<'a> {
    pub const EMPTY: Inbox<'static> = Inbox { src: &NoMessages };

    pub fn new(src: &'a dyn InboxSource) -> Self {
        Inbox { src }
    }

    pub fn iter(&self) -> impl Iterator<Item = MsgRef<'a>> + 'a {
        let src = self.src;
        (0..src.count()).map(move |k| src.message(k))
    }

    pub fn len(&self) -> usize {
        self.src.count()
    }

    pub fn is_empty(&self) -> bool {
        self.src.count() == 0
    }
}

/// Something that happened, for metrics and recordings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// An agent announced a new status; `spot` is the spot its centre is truly in.
    Status { tick: u64, agent: u32, status: Status, spot: Option<u16> },
    /// An agent's movement was blocked by a wall, an obstacle or another robot this tick.
    Collision { tick: u64, agent: u32 },
    /// A robot announced a newly found spot while truly standing in `spot`.
    Found { tick: u64, agent: u32, spot: u16 },
    /// An agent failed (PAPER F1): planned (a scheduled fault) or detected.
    Failed { tick: u64, agent: u32, planned: bool },
    /// An agent began a trip; it would be overdue from `deadline` on (the rule of PAPER W7 applied to
    /// the straight distance from where it was).
    TripStarted { tick: u64, agent: u32, to: TripKind, deadline: u64 },
    /// An agent's trip ended after `ticks` ticks.
    TripEnded { tick: u64, agent: u32, to: TripKind, outcome: TripOutcome, ticks: u64 },
}

impl Event {
    pub fn tick(&self) -> u64 {
        match *self {
            Event::Status { tick, .. }
            | Event::Collision { tick, .. }
            | Event::Found { tick, .. }
            | Event::Failed { tick, .. }
            | Event::TripStarted { tick, .. }
            | Event::TripEnded { tick, .. } => tick,
        }
    }
}

/// Static facts about one agent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentInfo {
    pub agent: AgentRef,
    pub radio_range_m: f64,
    /// An omniscient station (PAPER K1) hears any sender this close, whatever the sender's
    /// own range: the whole arena; 0 for every other agent, which hears a sender only within
    /// the sender's range (PAPER X4).
    pub receive_range_m: f64,
    /// Wheel-speed limit; 0 for stations.
    pub max_wheel_rad_s: f64,
    /// Battery capacity in ticks; infinite for stations (and couriers if the scenario says so).
    pub battery_ticks: f64,
    /// Cruise speed (trips' deadlines); 0 for stations.
    pub speed_mps: f64,
}

/// One agent's physical state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Body {
    pub pos: Vec2,
    pub heading: f64,
    /// Stations are fixed radio turrets above the floor: they have a position but no body.
    pub solid: bool,
    pub alive: bool,
    pub energy_ticks: f64,
    pub wheels_rad_s: [f64; 2],
    pub status: Status,
    /// The color the agent last announced it forages for (recordings only).
    pub color: Option<Color>,
    pub distance_m: f64,
    pub turned_rad: f64,
}

/// Totals over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct WorldCounters {
    /// Robot-ticks in which a robot's movement was blocked.
    pub collisions: u64,
    /// Battery ticks drawn by workers.
    pub energy_spent_ticks: f64,
}

/// Scratch space of a step, kept apart from the state (`docs/style.md` 4).
#[derive(Debug, Clone)]
struct Stepper {
    grid: Grid,
    /// The grid holds the bodies where they are now (built for this tick's sensing, and no body
    /// has moved since): the physics of the tick need not build it again.
    grid_fresh: bool,
    /// Per body, a heading and its sine and cosine, taken by the physics at the end of a
    /// sub-step's arc: the next sub-step (and the next sensing) starts from that heading and
    /// reads them here instead of calling libm again.
    trig: Vec<(f64, f64, f64)>,
    blocked: Vec<bool>,
    /// Per body, the bodies the physics tests its moves against this tick: those of the grid
    /// near where it starts the tick (`near_from`), `near[near_starts[i]..near_starts[i + 1]]`.
    near: Vec<u32>,
    near_starts: Vec<u32>,
    near_from: Vec<Vec2>,
    /// Positions the physics judged by asking the grid, not a list, in the last tick (every
    /// one it tries is within its list's reach, so this is 0; a test watches it).
    grid_asks: u64,
    nodes: Vec<Node>,
    offers: Vec<Offer>,
    /// Where each offer's message went in the delivery (it is written once, when first heard).
    slot_of_offer: Vec<Option<u32>>,
    /// Last tick's messages, reused for this tick's (their byte buffers and decodings): no
    /// allocation per message once the buffers are as large as the payloads.
    spare_messages: Vec<Message>,
}

/// The whole simulated world.
#[derive(Debug, Clone)]
pub struct World {
    scenario: Arc<Scenario>,
    /// The scenario's spots by where they are (for [`World::spot_at`]).
    spot_index: RectIndex,
    method: Method,
    tick: u64,
    info: Vec<AgentInfo>,
    bodies: Vec<Body>,
    medium: Medium,
    counters: WorldCounters,
    events: Vec<Event>,
    pose_hash: u64,
    stepper: Stepper,
    /// The run's planned failures, in tick order (PAPER F1).
    planned: Vec<(u64, usize)>,
    /// Per agent, the trip it is on.
    trips: Vec<Option<ActiveTrip>>,
}

const HASH_SEED: u64 = 0xcbf2_9ce4_8422_2325;

/// The most a message buffer is given up front: a full table (256 rows) encodes to under 18 kB.
const MESSAGE_BUFFER: usize = 20 * 1024;

/// The most receptions per agent an inbox is given up front (it grows past that if needed).
const INBOX_RESERVE: usize = 64;

/// The most events one agent makes in a tick (status, found, collision, failure, trip end and
/// start), with room to spare.
pub const EVENTS_PER_AGENT: usize = 8;

/// Mix one word into the running trajectory hash (a multiply-xorshift step: cheap, and any
/// change of any bit of any pose changes the result).
fn mix(h: u64, v: u64) -> u64 {
    let x = (h ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^ (x >> 29)
}

impl World {
    /// Build the world for `method`: place robots on seeded random free cells (PAPER E7).
    pub fn new(scenario: Arc<Scenario>, method: Method) -> Self {
        let sc = &scenario;
        let courier_wheel = (sc.couriers.speed_mps / sc.robot.wheel_radius_m).max(sc.robot.max_wheel_speed_rad_s);
        let stations: Vec<_> = sc.stations_for(method).collect();
        let info: Vec<AgentInfo> = sc
            .agent_list(method)
            .into_iter()
            .map(|agent| match agent.role {
                Role::Worker => AgentInfo {
                    agent,
                    radio_range_m: sc.radio.worker_range_m,
                    receive_range_m: 0.0,
                    max_wheel_rad_s: sc.robot.max_wheel_speed_rad_s,
                    battery_ticks: sc.workers.battery_ticks(),
                    speed_mps: sc.workers.speed_mps,
                },
                Role::Courier => AgentInfo {
                    agent,
                    radio_range_m: sc.radio.courier_range_m,
                    receive_range_m: 0.0,
                    max_wheel_rad_s: courier_wheel,
                    battery_ticks: sc.couriers.battery_ticks,
                    speed_mps: sc.couriers.speed_mps,
                },
                Role::Station => AgentInfo {
                    agent,
                    radio_range_m: stations.iter().find(|s| s.id == agent.id).map_or(1.0, |s| s.range_m),
                    receive_range_m: if stations.iter().any(|s| s.id == agent.id && s.omniscient) {
                        sc.arena.size().norm()
                    } else {
                        0.0
                    },
                    max_wheel_rad_s: 0.0,
                    battery_ticks: f64::INFINITY,
                    speed_mps: 0.0,
                },
            })
            .collect();

        let mut rng = Rng::stream(sc.framework.seed, stream::PLACEMENT, 0);
        let mut cells = sc.start_cells();
        rng.shuffle(&mut cells);
        let slack = START_JITTER_M;
        let mut bodies = Vec::with_capacity(info.len());
        let mut cell = cells.into_iter();
        for a in &info {
            let (pos, solid) = match a.agent.role {
                Role::Station => {
                    let def = stations.iter().find(|s| s.id == a.agent.id).map(|s| s.center);
                    (def.unwrap_or_else(Vec2::zeros), false)
                }
                // Validation guarantees enough cells; a missing one would be a bug upstream.
                _ => {
                    let c = cell.next().unwrap_or_else(|| sc.arena.center());
                    (c + Vec2::new(rng.range(-slack, slack), rng.range(-slack, slack)), true)
                }
            };
            let heading = if solid { rng.range(-std::f64::consts::PI, std::f64::consts::PI) } else { 0.0 };
            bodies.push(Body {
                pos,
                heading,
                solid,
                alive: true,
                energy_ticks: a.battery_ticks,
                wheels_rad_s: [0.0; 2],
                status: if solid { Status::Foraging } else { Status::Relaying },
                color: (a.agent.role == Role::Worker).then(|| sc.initial_color(a.agent.id)),
                distance_m: 0.0,
                turned_rad: 0.0,
            });
        }

        let min_range = info.iter().map(|a| a.radio_range_m).fold(f64::INFINITY, f64::min);
        let medium = Medium::new(
            MediumConfig {
                occlusion: sc.radio.occlusion,
                loss_probability: sc.radio.loss_probability,
                max_payload_bytes: sc.radio.max_payload_bytes as usize,
            },
            sc.arena,
            if min_range.is_finite() { min_range } else { 1.0 },
            Rng::stream(sc.framework.seed, stream::RADIO, 0),
        );
        let n = info.len();
        let stepper = Stepper {
            // Cells of four robot widths: the sensing and the physics ask for squares of
            // half-side 2r + sensor range and 2r + two ticks' reach (a few cells), and a grid
            // rebuilt every tick costs its cells (two widths were 7 % more instructions at
            // 10, 100 and 1,000 workers, `callgrind`). What a query finds does not depend on
            // the cells: each caller checks distances and keeps no order of them.
            grid: Grid::new(sc.arena, 8.0 * sc.robot.radius_m),
            grid_fresh: false,
            trig: vec![(f64::NAN, 0.0, 0.0); n],
            blocked: vec![false; n],
            near: Vec::new(),
            near_starts: Vec::with_capacity(n + 1),
            near_from: Vec::with_capacity(n),
            grid_asks: 0,
            nodes: Vec::with_capacity(n),
            offers: Vec::with_capacity(n),
            slot_of_offer: Vec::with_capacity(n),
            // One buffer per possible message of a tick, each as large as the medium lets a
            // payload be (larger ones are dropped as oversized), up to the largest table there
            // is: with the default cap they never grow.
            spare_messages: (0..n)
                .map(|_| {
                    let room = (sc.radio.max_payload_bytes as usize).min(MESSAGE_BUFFER);
                    Message::new(AgentRef { role: Role::Worker, id: 0 }, Vec::with_capacity(room))
                })
                .collect(),
        };
        let planned = scenario
            .planned_faults(method)
            .into_iter()
            .filter_map(|f| info.iter().position(|a| a.agent == f.target).map(|i| (f.tick, i)))
            .collect();
        let mut world = World {
            spot_index: RectIndex::new(scenario.arena, scenario.spots.iter().map(|s| s.rect)),
            trips: vec![None; n],
            planned,
            scenario,
            method,
            tick: 0,
            info,
            bodies,
            medium,
            counters: WorldCounters::default(),
            // An agent makes at most a few events a tick: room for all of them up front.
            events: Vec::with_capacity(EVENTS_PER_AGENT * n),
            pose_hash: HASH_SEED,
            stepper,
        };
        world.hash_poses();
        let room = world.near_capacity();
        world.stepper.near.reserve(room);
        world
    }

    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.scenario
    }
    pub fn method(&self) -> Method {
        self.method
    }
    pub fn tick(&self) -> u64 {
        self.tick
    }
    pub fn agents(&self) -> &[AgentInfo] {
        &self.info
    }
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    pub fn counters(&self) -> WorldCounters {
        self.counters
    }
    pub fn radio_counters(&self) -> RadioCounters {
        self.medium.counters
    }
    /// Count actions or payloads that did not decode before reaching a controller.
    pub fn count_invalid(&mut self, n: u64) {
        self.medium.counters.dropped_invalid += n;
    }

    /// A hash of every pose of every tick so far: two runs agree on it only if their
    /// trajectories are identical bit for bit.
    pub fn trajectory_hash(&self) -> u64 {
        self.pose_hash
    }
    /// The events of the current tick not yet drained (for recordings).
    pub fn pending_events(&self) -> &[Event] {
        &self.events
    }

    /// Events recorded since the last call.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, Event> {
        self.events.drain(..)
    }
    pub fn index_of(&self, agent: AgentRef) -> Option<usize> {
        self.info.iter().position(|a| a.agent == agent)
    }

    /// Move an agent (tests and tools that set up a situation; not used by a run).
    pub fn place(&mut self, agent: usize, pos: Vec2, heading: f64) {
        if let Some(b) = self.bodies.get_mut(agent) {
            b.pos = pos;
            b.heading = heading;
            self.stepper.grid_fresh = false;
        }
    }

    /// The spot whose area contains `p`, if any (the first in the scenario's order).
    pub fn spot_at(&self, p: Vec2) -> Option<u16> {
        self.spot_index.first_containing(p).map(|i| self.scenario.spots[i].id)
    }

    /// Mark an agent failed (PAPER F1): it stops, stays where it is as an obstacle, and neither
    /// senses nor transmits again. Idempotent.
    pub fn fail(&mut self, agent: usize, planned: bool) {
        if let Some(b) = self.bodies.get_mut(agent)
            && b.alive
        {
            b.alive = false;
            b.wheels_rad_s = [0.0; 2];
            self.events.push(Event::Failed { tick: self.tick, agent: agent as u32, planned });
            if let Some(t) = self.trips[agent].take() {
                self.end_trip(agent, t, TripOutcome::Failed);
            }
        }
    }

    /// Whether agent `i` truly is at the goal of trip `t` now: inside the spot that contains
    /// the goal (within [`SAME_GOAL_M`] of it if no spot does), within the radius of the
    /// charger nearest to it, or where the station nearest to it and the agent hear each other.
    fn at_goal(&self, i: usize, t: &ActiveTrip) -> bool {
        let pos = self.bodies[i].pos;
        let sc = &self.scenario;
        match t.kind {
            TripKind::Spot => match self.spot_at(t.goal) {
                Some(s) => sc.spots[usize::from(s)].rect.contains(pos),
                None => (pos - t.goal).norm() <= SAME_GOAL_M,
            },
            TripKind::Charger => sc
                .chargers
                .iter()
                .min_by(|a, b| (a.center - t.goal).norm().total_cmp(&(b.center - t.goal).norm()))
                .is_some_and(|c| (c.center - pos).norm() <= c.radius_m),
            TripKind::Station => sc
                .stations_for(self.method)
                .min_by(|a, b| (a.center - t.goal).norm().total_cmp(&(b.center - t.goal).norm()))
                .is_some_and(|st| {
                    let both_ways = st.range_m.min(st.hears_from(self.info[i].radio_range_m));
                    (st.center - pos).norm() <= both_ways
                }),
        }
    }

    fn end_trip(&mut self, agent: usize, t: ActiveTrip, outcome: TripOutcome) {
        self.events.push(Event::TripEnded {
            tick: self.tick,
            agent: agent as u32,
            to: t.kind,
            outcome,
            ticks: self.tick - t.start,
        });
    }

    /// Follow agent `i`'s announced trip: note when it is at its goal, end the trip it gave
    /// up or finished, start the one it announces.
    fn track_trip(&mut self, i: usize, trip: Option<Trip>, abandon: Option<Abandon>) {
        if let Some(t) = self.trips[i]
            && !t.reached
            && self.at_goal(i, &t)
            && let Some(active) = self.trips[i].as_mut()
        {
            active.reached = true;
        }
        let same = match (self.trips[i], trip) {
            (Some(t), Some(n)) => t.kind == n.kind && (t.goal - Vec2::new(n.goal[0], n.goal[1])).norm() < SAME_GOAL_M,
            _ => false,
        };
        if same {
            return;
        }
        if let Some(t) = self.trips[i].take() {
            let outcome = match (t.reached, abandon) {
                (true, _) => TripOutcome::Reached,
                (false, Some(Abandon::Redirected)) => TripOutcome::Redirected,
                (false, Some(Abandon::Deadline)) => TripOutcome::TimedOut,
                (false, None) => TripOutcome::NotReached,
            };
            self.end_trip(i, t, outcome);
        }
        if let Some(n) = trip
            && n.goal.iter().all(|v| v.is_finite())
        {
            let goal = Vec2::new(n.goal[0], n.goal[1]);
            let a = &self.info[i];
            let distance = (goal - self.bodies[i].pos).norm();
            let deadline = self.scenario.method.trip_deadline.at(
                self.tick,
                distance,
                a.speed_mps,
                self.scenario.framework.control_period_s,
            );
            self.trips[i] = Some(ActiveTrip { kind: n.kind, goal, start: self.tick, reached: false });
            self.events.push(Event::TripStarted { tick: self.tick, agent: i as u32, to: n.kind, deadline });
        }
    }

    /// Sensor readings of every agent for the current tick.
    pub fn sense_all(&mut self, out: &mut Vec<Sensors>) {
        self.rebuild_grid();
        out.clear();
        for i in 0..self.bodies.len() {
            out.push(self.sense(i));
        }
    }

    /// [`World::sense_all`], the readings taken in pieces on the threads of `crew` (the same
    /// readings: each is read from the world alone).
    pub fn sense_all_on(&mut self, out: &mut Vec<Sensors>, crew: &Crew) {
        let n = self.bodies.len();
        let pieces = pieces_for(n, crew.threads(), BODIES_A_PIECE);
        if out.len() != n || pieces < 2 {
            // The first tick sizes the buffer; every later one overwrites it in place.
            return self.sense_all(out);
        }
        self.rebuild_grid();
        let size = n.div_ceil(pieces);
        let pieces = Pieces::new(out.chunks_mut(size).enumerate());
        let world = &*self;
        crew.run_pieces(&pieces, |(k, chunk)| {
            for (j, s) in chunk.iter_mut().enumerate() {
                *s = world.sense(k * size + j);
            }
        });
    }

    fn rebuild_grid(&mut self) {
        let bodies = self.bodies.iter().enumerate();
        self.stepper.grid.rebuild(bodies.filter(|(_, b)| b.solid).map(|(i, b)| (i as u32, b.pos)));
        self.stepper.grid_fresh = true;
    }

    /// The sine and cosine of body `i`'s heading: those the physics took, if the heading is
    /// the one it took them of (bit for bit), else libm's.
    fn sin_cos_heading(&self, i: usize) -> (f64, f64) {
        let h = self.bodies[i].heading;
        match self.stepper.trig.get(i) {
            Some(&(of, s, c)) if of.to_bits() == h.to_bits() => (s, c),
            _ => h.sin_cos(),
        }
    }

    fn sense(&self, i: usize) -> Sensors {
        let b = &self.bodies[i];
        let sc = &self.scenario;
        let mut proximity_m = [sc.robot.proximity_range_m; 8];
        if b.solid && b.alive {
            let r = sc.robot.radius_m;
            let range = sc.robot.proximity_range_m;
            let reach = r + range;
            // What can be seen at all: the bodies and obstacles within reach, found once.
            let mut near = [0u32; 64];
            let mut n_near = 0usize;
            let mut overflow = false;
            self.stepper.grid.for_each_near(b.pos, 2.0 * r + range, |j| {
                if j as usize != i && (self.bodies[j as usize].pos - b.pos).norm_squared() < (reach + r) * (reach + r) {
                    if n_near < near.len() {
                        near[n_near] = j;
                        n_near += 1;
                    } else {
                        overflow = true;
                    }
                }
            });
            let near_wall = b.pos.x - sc.arena.min.x < reach
                || sc.arena.max.x - b.pos.x < reach
                || b.pos.y - sc.arena.min.y < reach
                || sc.arena.max.y - b.pos.y < reach;
            let (sin_h, cos_h) = self.sin_cos_heading(i);
            for (k, (sin_a, cos_a)) in PROXIMITY_SIN_COS.iter().enumerate() {
                // The sensor's direction: the heading rotated by the sensor's angle.
                let dir = Vec2::new(cos_h * cos_a - sin_h * sin_a, sin_h * cos_a + cos_h * sin_a);
                let origin = b.pos + dir * r;
                let mut d = if near_wall { ray_exit(&sc.arena, origin, dir) } else { f64::INFINITY };
                for o in &sc.obstacles {
                    if o.overlaps_disc(b.pos, reach)
                        && let Some(t) = o.ray_hit(origin, dir)
                    {
                        d = d.min(t);
                    }
                }
                let mut hit = |j: u32| {
                    if let Some(t) = ray_circle(origin, dir, self.bodies[j as usize].pos, r) {
                        d = d.min(t);
                    }
                };
                if overflow {
                    self.stepper.grid.for_each_near(b.pos, 2.0 * r + range, |j| {
                        if j as usize != i {
                            hit(j);
                        }
                    });
                } else {
                    near[..n_near].iter().for_each(|&j| hit(j));
                }
                proximity_m[k] = d.min(range);
            }
        }
        Sensors {
            tick: self.tick,
            proximity_m,
            ground: if b.solid { self.spot_at(b.pos).map(|s| sc.spots[usize::from(s)].color) } else { None },
            gps_m: [b.pos.x, b.pos.y],
            compass_rad: b.heading,
            energy_ticks: b.energy_ticks,
        }
    }

    /// One control tick. `actions[i]` is agent `i`'s command (ignored for dead agents).
    /// Returns the radio traffic to deliver with the next frame.
    pub fn step(&mut self, actions: &[Action], delivery: &mut Delivery) {
        self.apply_actions(actions);
        self.integrate();
        self.account_energy();
        self.apply_faults();
        self.deliver_radio(actions, delivery);
        self.tick += 1;
        self.hash_poses();
    }

    fn apply_actions(&mut self, actions: &[Action]) {
        let tick = self.tick;
        let (spot_index, spots) = (&self.spot_index, &self.scenario.spots);
        for (i, (b, a)) in self.bodies.iter_mut().zip(actions).enumerate() {
            if !b.alive {
                continue;
            }
            let max = self.info[i].max_wheel_rad_s;
            let clamp = |w: f64| {
                if w.is_finite() { w.clamp(-max, max) } else { 0.0 }
            };
            b.wheels_rad_s =
                if b.energy_ticks > 0.0 { [clamp(a.wheels_rad_s[0]), clamp(a.wheels_rad_s[1])] } else { [0.0; 2] };
            self.medium.counters.dropped_invalid += u64::from(a.invalid_rx);
            let spot = spot_index.first_containing(b.pos).map(|s| spots[s].id);
            if a.color.is_some() {
                b.color = a.color;
            }
            if a.status != b.status {
                b.status = a.status;
                self.events.push(Event::Status { tick, agent: i as u32, status: a.status, spot });
            }
            if a.found_spot
                && let Some(spot) = spot
            {
                self.events.push(Event::Found { tick, agent: i as u32, spot });
            }
        }
        for (i, a) in actions.iter().enumerate().take(self.bodies.len()) {
            if self.bodies[i].alive && (a.trip.is_some() || self.trips[i].is_some()) {
                self.track_trip(i, a.trip, a.abandon);
            }
        }
    }

    /// Differential drive, integrated exactly along arcs per sub-step, with collisions against
    /// the arena's walls and obstacles (PAPER E1) and other bodies: each
    /// robot in index order moves as far along its sub-step as it can without overlapping a
    /// wall, an obstacle or another body (bisection on the fraction of the step). Bodies never
    /// overlap because a move is only ever shortened, and the start state has no overlap.
    fn integrate(&mut self) {
        let sc = Arc::clone(&self.scenario);
        let r = sc.robot.radius_m;
        let wheel_r = sc.robot.wheel_radius_m;
        let axle = sc.robot.axle_m;
        let dt = sc.framework.control_period_s / f64::from(sc.framework.physics_substeps);
        // How far any body can move in the whole tick: the grid is built once per tick, and a
        // query widened by this finds every body that can be in contact during the tick.
        let max_step = self.max_step();
        let inner = Rect { min: sc.arena.min + Vec2::repeat(r), max: sc.arena.max - Vec2::repeat(r) };
        self.stepper.blocked.iter_mut().for_each(|b| *b = false);
        if !self.stepper.grid_fresh {
            self.rebuild_grid();
        }
        self.stepper.trig.resize(self.bodies.len(), (f64::NAN, 0.0, 0.0));
        self.find_near(max_step);
        let grid_asks = Cell::new(0);
        for _ in 0..sc.framework.physics_substeps {
            for i in 0..self.bodies.len() {
                let b = self.bodies[i];
                if !b.alive || !b.solid || b.wheels_rad_s == [0.0, 0.0] {
                    continue;
                }
                let v = wheel_r * (b.wheels_rad_s[0] + b.wheels_rad_s[1]) / 2.0;
                let w = wheel_r * (b.wheels_rad_s[1] - b.wheels_rad_s[0]) / axle;
                let dtheta = w * dt;
                let (sin_h, cos_h) = self.sin_cos_heading(i);
                let disp = if dtheta.abs() < 1e-9 {
                    Vec2::new(cos_h, sin_h) * v * dt
                } else {
                    let rad = v / w;
                    let turned = b.heading + dtheta;
                    let (sin_t, cos_t) = turned.sin_cos();
                    // The next sub-step starts from this heading unless wrapping moves it.
                    self.stepper.trig[i] = (turned, sin_t, cos_t);
                    Vec2::new(rad * (sin_t - sin_h), -rad * (cos_t - cos_h))
                };
                let free = |p: Vec2| self.is_free(i, p, r, &inner, max_step, &grid_asks);
                let target = b.pos + disp;
                let (new_pos, blocked) = if free(target) {
                    (target, false)
                } else {
                    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
                    for _ in 0..12 {
                        let mid = (lo + hi) / 2.0;
                        if free(b.pos + disp * mid) { lo = mid } else { hi = mid }
                    }
                    (b.pos + disp * lo, true)
                };
                self.stepper.blocked[i] |= blocked;
                let body = &mut self.bodies[i];
                body.distance_m += (new_pos - body.pos).norm();
                body.turned_rad += dtheta.abs();
                body.pos = new_pos;
                body.heading = wrap_angle(body.heading + dtheta);
            }
        }
        self.stepper.grid_fresh = false;
        self.stepper.grid_asks = grid_asks.get();
        for (i, blocked) in self.stepper.blocked.iter().enumerate() {
            if *blocked {
                self.counters.collisions += 1;
                self.events.push(Event::Collision { tick: self.tick, agent: i as u32 });
            }
        }
    }

    /// How far any body can move in a tick: the fastest wheels straight ahead.
    fn max_step(&self) -> f64 {
        let sc = &self.scenario;
        self.info.iter().map(|a| a.max_wheel_rad_s).fold(0.0, f64::max)
            * sc.robot.wheel_radius_m
            * sc.framework.control_period_s
    }

    /// How far along each axis the lists of [`World::find_near`] reach from where a body
    /// starts the tick: `2r + 2·max_step` and [`NEAR_MARGIN_M`] (see [`World::is_free`]).
    fn near_reach(&self, max_step: f64) -> f64 {
        2.0 * self.scenario.robot.radius_m + 2.0 * max_step + NEAR_MARGIN_M
    }

    /// For every body that moves this tick, the bodies the grid (built where they all start the
    /// tick) holds within [`World::near_reach`] of where it starts, cell-wise.
    fn find_near(&mut self, max_step: f64) {
        let reach = self.near_reach(max_step);
        let Stepper { grid, near, near_starts, near_from, .. } = &mut self.stepper;
        near.clear();
        near_starts.clear();
        near_from.clear();
        for b in &self.bodies {
            near_starts.push(near.len() as u32);
            near_from.push(b.pos);
            if b.alive && b.solid && b.wheels_rad_s != [0.0, 0.0] {
                grid.for_each_near(b.pos, reach, |j| near.push(j));
            }
        }
        near_starts.push(near.len() as u32);
    }

    /// The most bodies all the lists of [`World::find_near`] hold together, so that they are
    /// given their room once (no tick allocates). A list holds the bodies of the grid's cells
    /// that a square of half-side [`World::near_reach`] touches: a span of at most twice that
    /// and two of the widest cells a side. The grid holds solid bodies, which never overlap:
    /// their centres are `2r` apart or more, so no two lie in one half-open square of side
    /// `r·√2` (its diagonal is `2r`), and a span `L` is covered by `⌈L / side⌉ + 1` of them
    /// along each axis (the side shortened by a thousandth for the rounding of positions). At
    /// most every body, for each of them.
    fn near_capacity(&self) -> usize {
        let r = self.scenario.robot.radius_m;
        let span = 2.0 * self.near_reach(self.max_step()) + 2.0 * self.stepper.grid.widest_cell_m();
        let side = 0.999 * r * std::f64::consts::SQRT_2;
        let per_axis = (span / side).ceil() + 1.0;
        let n = self.bodies.len();
        // (A cast saturates: a huge count, or NaN as 0, then the smaller of it and `n`.)
        let per_body = if per_axis.is_finite() { ((per_axis * per_axis) as usize).min(n) } else { n };
        n.saturating_mul(per_body)
    }

    /// Can body `i` stand at `p`: inside the walls, clear of the obstacles and of every other
    /// body (as the bodies stand now).
    ///
    /// The other bodies are those the grid holds near `p`: within `2r + max_step` of it, so
    /// that a body that moved since the grid was built (by at most `max_step` this tick) is
    /// among them. Asking the grid at every sub-step and every step of a bisection was a fifth
    /// of an in-process tick at a thousand workers (`callgrind`): the candidates are instead
    /// the list [`World::find_near`] made once where `i` started, within `2r + 2·max_step` and
    /// [`NEAR_MARGIN_M`] more. A position no farther than `max_step` plus that margin from
    /// the start (every position a move tries: a body moves at most `max_step` in a tick) has
    /// its whole square of the grid query inside the list's square, so the list holds every
    /// body the query would, and the test of each is the same: the same answer. A position
    /// farther out asks the grid, as before, and counts in `asks`.
    fn is_free(&self, i: usize, p: Vec2, r: f64, inner: &Rect, max_step: f64, asks: &Cell<u64>) -> bool {
        if !inner.contains(p) {
            return false;
        }
        if self.scenario.obstacles.iter().any(|o| o.overlaps_disc(p, r)) {
            return false;
        }
        let min2 = 4.0 * r * r;
        let blocks = |j: u32| {
            let j = j as usize;
            j != i && (self.bodies[j].pos - p).norm_squared() < min2
        };
        let st = &self.stepper;
        let off = p - st.near_from[i];
        let bound = max_step + 0.5 * NEAR_MARGIN_M;
        if off.x.abs() <= bound && off.y.abs() <= bound {
            let (a, b) = (st.near_starts[i] as usize, st.near_starts[i + 1] as usize);
            return !st.near[a..b].iter().any(|&j| blocks(j));
        }
        asks.set(asks.get() + 1);
        let mut free = true;
        st.grid.for_each_near(p, 2.0 * r + max_step, |j| free &= !blocks(j));
        free
    }

    fn account_energy(&mut self) {
        let sc = &self.scenario;
        for (b, a) in self.bodies.iter_mut().zip(&self.info) {
            if !b.alive || !a.battery_ticks.is_finite() {
                continue;
            }
            let at_charger = sc.chargers.iter().any(|c| (c.center - b.pos).norm() <= c.radius_m);
            // PAPER W3: recharging takes time, at a rate that does not depend on the battery.
            if b.status == Status::Charging && at_charger {
                b.energy_ticks = (b.energy_ticks + sc.workers.recharge_per_tick).min(a.battery_ticks);
            } else if b.energy_ticks > 0.0 {
                b.energy_ticks = (b.energy_ticks - 1.0).max(0.0);
                // The result's energy is the workers' (PAPER W8); couriers draw on their own.
                if a.agent.role == Role::Worker {
                    self.counters.energy_spent_ticks += 1.0;
                }
            }
        }
    }

    /// Planned faults of the scenario, at exactly their tick. (The multi-process world also
    /// kills the agent's process then, and fails agents whose process died; it calls
    /// [`World::fail`] itself for those.)
    fn apply_faults(&mut self) {
        for k in 0..self.planned.len() {
            let (tick, agent) = self.planned[k];
            if tick == self.tick {
                self.fail(agent, true);
            }
        }
    }

    /// Agents whose planned failure is at `tick`.
    pub fn planned_at(&self, tick: u64) -> impl Iterator<Item = usize> + '_ {
        self.planned.iter().filter(move |(t, _)| *t == tick).map(|&(_, a)| a)
    }

    fn deliver_radio(&mut self, actions: &[Action], delivery: &mut Delivery) {
        let st = &mut self.stepper;
        let n = self.bodies.len();
        st.spare_messages.append(&mut delivery.messages);
        // At most one message per agent per tick, and each heard at most once by each agent:
        // sized for that (inboxes up to a bound) once, these do not grow.
        delivery.messages.reserve(n);
        delivery.inbox.resize_with(n, || Vec::with_capacity(n.min(INBOX_RESERVE)));
        delivery.inbox.iter_mut().for_each(Vec::clear);
        delivery.histories.0.resize_with(n, || std::sync::Mutex::new(History::new()));
        let tick = self.tick;
        st.nodes.clear();
        let info = &self.info;
        st.nodes.extend(self.bodies.iter().zip(info).map(|(b, a)| Node {
            pos: b.pos,
            alive: b.alive,
            rx_range_m: a.receive_range_m,
        }));
        st.offers.clear();
        for (i, a) in actions.iter().enumerate().take(self.bodies.len()) {
            if let Some(m) = &a.message
                && self.bodies[i].alive
            {
                st.offers.push(Offer { from: i as u32, range_m: self.info[i].radio_range_m, len: m.len() });
            }
        }
        st.slot_of_offer.clear();
        st.slot_of_offer.resize(st.offers.len(), None);
        let (offers, slots, spare) = (&st.offers, &mut st.slot_of_offer, &mut st.spare_messages);
        self.medium.route(&st.nodes, offers, &self.scenario.obstacles, |k, rx| {
            let slot = *slots[k].get_or_insert_with(|| {
                let from = offers[k].from as usize;
                let payload = actions[from].message.as_deref().unwrap_or_default();
                let mut m = spare.pop().unwrap_or_else(|| Message::new(info[from].agent, Vec::new()));
                m.from = info[from].agent;
                m.bytes.clear();
                m.bytes.extend_from_slice(payload);
                m.digest = crate::radio::digest(&m.bytes);
                m.decoded.reset();
                m.sent = Some((from as u32, tick));
                delivery.messages.push(m);
                (delivery.messages.len() - 1) as u32
            });
            delivery.inbox[rx as usize].push(slot);
        });
    }

    fn hash_poses(&mut self) {
        let mut h = self.pose_hash;
        for b in &self.bodies {
            h = mix(h, b.pos.x.to_bits());
            h = mix(h, b.pos.y.to_bits());
            h = mix(h, b.heading.to_bits());
        }
        self.pose_hash = h;
    }
}

/// What the physics' lists of nearby bodies reach beyond where a body's moves can take it
/// (see [`World::is_free`]): half of it for the rounding of positions, half for the rounding of
/// the grid's squares.
const NEAR_MARGIN_M: f64 = 1e-6;

/// How far a start position is jittered inside its lattice cell, per axis. Cells are 2r + 2 cm
/// wide: ±5 mm keeps neighbours and walls more than 5 mm clear.
const START_JITTER_M: f64 = 0.005;

#[cfg(test)]
mod tests;
