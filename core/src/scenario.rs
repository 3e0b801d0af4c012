//! Scenario files: raw serde structs (`deny_unknown_fields`), then a validated [`Scenario`] with
//! units in every field name (`docs/style.md` 9). Every error names the file, the field path
//! (`spots[3].size_m`) and the reason; no input makes this module panic.
//!
//! Every value the paper leaves open (PAPER X3) is a field with a documented default here and in
//! `docs/scenario.md`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::geometry::{Rect, Vec2};

/// A spot's color (PAPER M1: 0 black, 1 green).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Color {
    Black = 0,
    Green = 1,
}

impl Color {
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Color::Black),
            1 => Some(Color::Green),
            _ => None,
        }
    }
    pub fn other(self) -> Self {
        match self {
            Color::Black => Color::Green,
            Color::Green => Color::Black,
        }
    }
}

pub use crate::method::Method;

/// How workers get their initial foraging color (PAPER E5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorRule {
    /// Ids 1..=⌈n/2⌉ green, the rest black: for n = 10, ids 1-5 green as in the experiments.
    FirstHalfGreen,
    /// Each worker green with probability 0.5, drawn from the run seed (the general method).
    Random,
}

/// The worker controller used by methods 3 and 4 (PAPER C3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChaparWorkers {
    Static,
    Dynamic,
}

/// When a station sends its table (PAPER K1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StationSends {
    /// The paper's: when it receives a message "not similar to its private message" — one that
    /// changed its table, or one that lacks something of it (so that a courier visiting to
    /// update its table, PAPER C2, is answered).
    OnDifference,
    /// The other reading: only when what it heard changed its table.
    OnChange,
}

/// Kinds of agent processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Worker,
    Courier,
    Station,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Worker => "worker",
            Role::Courier => "courier",
            Role::Station => "station",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

// ---------------------------------------------------------------------------------------------
// Errors

/// A scenario that cannot be used: which file, which field, why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {field}: {reason}")]
pub struct ScenarioError {
    pub file: String,
    /// A field path such as `spots[3].size_m`, or `line 4, column 7` for a syntax error.
    pub field: String,
    pub reason: String,
}

// ---------------------------------------------------------------------------------------------
// Stage 1: raw serde structs, exactly the file's shape.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    framework: RawFramework,
    arena: RawArena,
    #[serde(default)]
    robot: RawRobot,
    #[serde(default)]
    obstacles: Vec<RawRect>,
    #[serde(default)]
    spots: Vec<RawSpot>,
    #[serde(default)]
    chargers: Vec<RawCharger>,
    workers: RawWorkers,
    #[serde(default)]
    couriers: RawCouriers,
    #[serde(default)]
    stations: Vec<RawStation>,
    #[serde(default)]
    radio: RawRadio,
    #[serde(default)]
    method: RawMethod,
    #[serde(default)]
    faults: Vec<RawFault>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFramework {
    #[serde(default)]
    seed: u64,
    control_period_ms: Option<f64>,
    physics_substeps: Option<u32>,
    run_ticks: Option<u64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArena {
    width_m: f64,
    height_m: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    radius_m: Option<f64>,
    wheel_radius_m: Option<f64>,
    axle_m: Option<f64>,
    max_wheel_speed_rad_s: Option<f64>,
    proximity_range_m: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRect {
    center_m: [f64; 2],
    size_m: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpot {
    center_m: [f64; 2],
    size_m: f64,
    color: Color,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCharger {
    center_m: [f64; 2],
    radius_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorkers {
    count: u32,
    color_rule: Option<ColorRule>,
    speed_mps: Option<f64>,
    foraging_threshold_ticks: Option<u64>,
    work_ticks: Option<u64>,
    return_ticks: Option<u64>,
    recharge_per_tick: Option<f64>,
    survey_max_ticks: Option<u64>,
    controller: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCouriers {
    #[serde(default)]
    count: u32,
    speed_mps: Option<f64>,
    /// Ticks of operation, or `"unlimited"` (checked in [`Validator::validate`]).
    battery_ticks: Option<toml::Value>,
    return_ticks: Option<u64>,
    controller: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStation {
    center_m: [f64; 2],
    range_m: f64,
    omniscient: Option<bool>,
    /// Read only to refuse it with a hint: a receiver no longer hears farther than a sender
    /// transmits (PAPER X4).
    receive_range_m: Option<toml::Value>,
    methods: Vec<Method>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadio {
    worker_range_m: Option<f64>,
    courier_range_m: Option<f64>,
    occlusion: Option<bool>,
    loss_probability: Option<f64>,
    max_payload_bytes: Option<u32>,
    flood_period_ticks: Option<u64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMethod {
    name: Option<Method>,
    hop_category_width: Option<u32>,
    redraw_period_ticks: Option<u64>,
    decision_attempts: Option<u32>,
    courier_visit_period_ticks: Option<u64>,
    courier_visit_stagger: Option<bool>,
    chapar_workers: Option<ChaparWorkers>,
    retry_wait_ticks: Option<u64>,
    trip_deadline_factor: Option<f64>,
    trip_deadline_slack_s: Option<f64>,
    station_sends: Option<StationSends>,
    station_flood_period_ticks: Option<u64>,
    merge_hops: Option<crate::table::HopRule>,
    claims: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    /// `worker:3`, `courier:1`, `station:2`, or `random-worker:K` (K distinct workers).
    target: String,
    tick: Option<u64>,
    /// For `random-worker:K`: ticks drawn uniformly from this range, inclusive.
    tick_range: Option<[u64; 2]>,
}

// ---------------------------------------------------------------------------------------------
// Stage 2: the validated scenario.

/// Defaults for what the paper leaves open (PAPER X3), documented in `docs/scenario.md`.
pub mod defaults {
    /// One control step of every robot ("iteration", PAPER E6). Ours: 256 ms, so that 250
    /// iterations (64 s) let an e-puck at 0.1 m/s cover about 6.4 m of a 3 x 3 m arena.
    pub const CONTROL_PERIOD_MS: f64 = 256.0;
    pub const PHYSICS_SUBSTEPS: u32 = 8;
    pub const RUN_TICKS: u64 = 1000;
    /// e-puck: 7.4 cm body, 20.5 mm wheels, 52 mm axle, 6.28 rad/s (~0.129 m/s).
    pub const ROBOT_RADIUS_M: f64 = 0.037;
    pub const WHEEL_RADIUS_M: f64 = 0.0205;
    pub const AXLE_M: f64 = 0.052;
    #[allow(clippy::approx_constant)] // the e-puck's documented 6.28 rad/s, not 2π
    pub const MAX_WHEEL_SPEED_RAD_S: f64 = 6.28;
    /// IR proximity range measured from the body's edge (e-puck: a few cm).
    pub const PROXIMITY_RANGE_M: f64 = 0.06;
    pub const WORKER_SPEED_MPS: f64 = 0.1;
    pub const FORAGING_THRESHOLD_TICKS: u64 = 250; // PAPER E6
    /// The working part of the battery (PAPER W3): about two minutes of cleaning and sampling,
    /// so that a worker deployed before the threshold leaves its spot within a 1000-tick run.
    pub const WORK_TICKS: u64 = 500;
    /// The part kept for the way home (PAPER W3): enough to cross the arena around its walls.
    pub const RETURN_TICKS: u64 = 500;
    /// Ticks of operation a charger restores per tick: a full battery (1250 ticks with the
    /// defaults) takes about 830 ticks to fill from empty, of the order of a real e-puck, which
    /// recharges in about as long as it runs.
    pub const RECHARGE_PER_TICK: f64 = 1.5;
    /// Couriers are "faster than workers" (PAPER X2): 3x, with their own motors.
    pub const COURIER_SPEED_MPS: f64 = 0.3;
    /// Larger than a spot's diagonal, 42.4 cm (PAPER E4).
    pub const WORKER_RANGE_M: f64 = 0.5;
    pub const COURIER_RANGE_M: f64 = 0.5;
    pub const MAX_PAYLOAD_BYTES: u32 = 4096;
    /// PAPER M4 says "periodically"; ours: every 4 iterations.
    pub const FLOOD_PERIOD_TICKS: u64 = 4;
    pub const HOP_CATEGORY_WIDTH: u32 = 5; // PAPER W5
    pub const REDRAW_PERIOD_TICKS: u64 = 100; // PAPER D1
    pub const DECISION_ATTEMPTS: u32 = 3; // PAPER W7, an integer the paper leaves open
    pub const COURIER_VISIT_PERIOD_TICKS: u64 = 100; // PAPER C2
    /// Couriers' periodic visits are spread over the period by id, as floods are (ours).
    pub const COURIER_VISIT_STAGGER: bool = true;
    /// A survey of a new spot that takes longer than this gives up (ours, PAPER M2).
    pub const SURVEY_MAX_TICKS: u64 = 150;
    /// PAPER K1: stations answer a message "not similar to" their table.
    pub const STATION_SENDS: super::StationSends = super::StationSends::OnDifference;
    /// Stations flood periodically too: ours, off (PAPER K1 says only when a message differs).
    pub const STATION_FLOOD_PERIOD_TICKS: u64 = 0;
    /// PAPER M3: a row "will be replaced", whole.
    pub const MERGE_HOPS: crate::table::HopRule = crate::table::HopRule::Received;
    /// The paper's message has ten fields: no claim.
    pub const CLAIMS: bool = false;
    /// Ticks of random walk between two decisions that found nothing (ours, PAPER W7).
    pub const RETRY_WAIT_TICKS: u64 = 25;
    /// A trip to a chosen spot is given up after this many times the straight walk's ticks,
    /// plus the slack (ours, PAPER W7).
    pub const TRIP_DEADLINE_FACTOR: f64 = 3.0;
    pub const TRIP_DEADLINE_SLACK_S: f64 = 60.0;
    pub const CHARGER_RADIUS_M: f64 = 0.2;
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Framework {
    pub seed: u64,
    pub control_period_s: f64,
    pub physics_substeps: u32,
    pub run_ticks: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotBody {
    pub radius_m: f64,
    pub wheel_radius_m: f64,
    pub axle_m: f64,
    pub max_wheel_speed_rad_s: f64,
    pub proximity_range_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpotDef {
    /// 0-based index in the file's `[[spots]]` list.
    pub id: u16,
    pub rect: Rect,
    pub color: Color,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Charger {
    pub center: Vec2,
    pub radius_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Workers {
    pub count: u16,
    pub color_rule: ColorRule,
    pub speed_mps: f64,
    pub foraging_threshold_ticks: u64,
    pub work_ticks: u64,
    pub return_ticks: u64,
    /// Ticks of operation restored per tick at a charger, whatever the battery's size.
    pub recharge_per_tick: f64,
    /// A survey of a new spot longer than this gives up (PAPER M2).
    pub survey_max_ticks: u64,
    /// The program each worker runs instead of ours (`docs/protocol.md`): as written in the
    /// file, relative to it; [`Scenario::load`] makes it absolute and checks it exists.
    pub controller: Option<std::path::PathBuf>,
}

impl Workers {
    /// The battery: foraging + work + return parts (PAPER W3), in ticks of operation.
    pub fn battery_ticks(&self) -> f64 {
        (self.foraging_threshold_ticks + self.work_ticks + self.return_ticks) as f64
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Couriers {
    pub count: u16,
    pub speed_mps: f64,
    /// Ours (the paper is silent): the courier's battery in ticks of operation, infinite for
    /// `"unlimited"`. Default: a worker's whole battery (the same e-puck battery).
    pub battery_ticks: f64,
    /// Ours: a courier goes to recharge when this much is left. Default: the workers' return
    /// part scaled by the speeds (the same way home, covered faster).
    pub return_ticks: f64,
    /// The program each courier runs instead of ours (as [`Workers::controller`]).
    pub controller: Option<std::path::PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StationDef {
    /// 1-based, in file order.
    pub id: u16,
    pub center: Vec2,
    /// Transmit range: who hears the station.
    pub range_m: f64,
    /// PAPER K1's "omniscient" station: it hears every sender in the arena, whatever the
    /// sender's own range — the one receiver of the radio that hears farther than a sender
    /// transmits (PAPER X4). Off: the station hears what reaches it, as every receiver does.
    pub omniscient: bool,
    pub methods: Vec<Method>,
}

impl StationDef {
    /// How far from the station a sender of range `sender_range_m` is heard by it: its own
    /// range (PAPER X4), or anywhere if the station is omniscient (PAPER K1).
    pub fn hears_from(&self, sender_range_m: f64) -> f64 {
        if self.omniscient { f64::INFINITY } else { sender_range_m }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Radio {
    pub worker_range_m: f64,
    pub courier_range_m: f64,
    pub occlusion: bool,
    pub loss_probability: f64,
    pub max_payload_bytes: u32,
    pub flood_period_ticks: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodParams {
    pub method: Method,
    pub hop_category_width: u32,
    pub redraw_period_ticks: u64,
    pub decision_attempts: u32,
    pub courier_visit_period_ticks: u64,
    /// Spread the couriers' periodic visits over the period by id (PAPER C2).
    pub courier_visit_stagger: bool,
    pub chapar_workers: ChaparWorkers,
    /// Random walk between two decisions that found nothing (PAPER W7).
    pub retry_wait_ticks: u64,
    /// When a trip is given up (PAPER W7).
    pub trip_deadline: TripDeadline,
    /// When stations send their table (PAPER K1).
    pub station_sends: StationSends,
    /// Ours: stations also flood every this many ticks, as robots do (0: never).
    pub station_flood_period_ticks: u64,
    /// The hop count of a row replaced by a merge (PAPER M3).
    pub merge_hops: crate::table::HopRule,
    /// Ours: a deployed worker's flood carries a claim (the spot it works in, since when), an
    /// eleventh field the paper's message does not have, by which the workers of a spot over
    /// its capacity find out who joined last (PAPER W7, our reading).
    pub claims: bool,
}

/// A trip is given up after `factor` x the straight walk's ticks + `slack_s` (PAPER W7, ours).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TripDeadline {
    pub factor: f64,
    pub slack_s: f64,
}

impl TripDeadline {
    /// The tick by which a trip of `distance_m` begun at `tick` at `speed_mps` is given up.
    pub fn at(&self, tick: u64, distance_m: f64, speed_mps: f64, period_s: f64) -> u64 {
        let per_tick = (speed_mps * period_s).max(1e-9);
        let ticks = self.factor * distance_m / per_tick + self.slack_s / period_s.max(1e-9);
        tick.saturating_add(if ticks.is_finite() { ticks.clamp(0.0, 1e15) as u64 } else { 0 })
    }
}

/// What a planned fault kills.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentRef {
    pub role: Role,
    /// 1-based within the role.
    pub id: u16,
}

impl fmt::Display for AgentRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.role, self.id)
    }
}

impl FromStr for AgentRef {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (role, id) =
            s.split_once(':').ok_or_else(|| format!("`{s}` is not ROLE:ID (worker:3, courier:1, station:2)"))?;
        let role = match role {
            // `robot` is the old spelling of `worker`, still read.
            "worker" | "robot" => Role::Worker,
            "courier" => Role::Courier,
            "station" => Role::Station,
            _ => {
                return Err(format!("unknown role `{role}` (expected worker, courier or station)"));
            }
        };
        let id: u16 = id.parse().map_err(|_| format!("`{id}` is not an id from 1 to 65535"))?;
        if id == 0 {
            return Err("ids start at 1".into());
        }
        Ok(AgentRef { role, id })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Fault {
    pub target: AgentRef,
    pub tick: u64,
}

/// A planned failure as written in a scenario or on the command line (`--kill`):
/// `worker:3@400`, `courier:1@300`, `station:2@600`, or `random-worker:3@200..800` (three
/// distinct workers, each at a tick drawn from the range; the draw comes from the run seed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FaultSpec {
    At(Fault),
    RandomWorkers { count: u16, from_tick: u64, to_tick: u64 },
}

impl FromStr for FaultSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (target, when) = s
            .split_once('@')
            .ok_or_else(|| format!("`{s}` is not TARGET@TICK (worker:3@400, random-worker:3@200..800)"))?;
        let tick = |t: &str| t.trim().parse::<u64>().map_err(|_| format!("`{t}` is not a tick"));
        if let Some(count) = target.strip_prefix("random-worker:") {
            let count: u16 = count.parse().map_err(|_| format!("`{count}` is not a number of workers"))?;
            let (from_tick, to_tick) = match when.split_once("..") {
                Some((a, b)) => (tick(a)?, tick(b)?),
                None => (tick(when)?, tick(when)?),
            };
            if from_tick > to_tick {
                return Err(format!("empty tick range {from_tick}..{to_tick}"));
            }
            return Ok(FaultSpec::RandomWorkers { count, from_tick, to_tick });
        }
        Ok(FaultSpec::At(Fault { target: target.parse()?, tick: tick(when)? }))
    }
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultSpec::At(x) => write!(f, "{}@{}", x.target, x.tick),
            FaultSpec::RandomWorkers { count, from_tick, to_tick } => {
                write!(f, "random-worker:{count}@{from_tick}..{to_tick}")
            }
        }
    }
}

/// A validated scenario. Construct with [`Scenario::from_toml`] or [`Scenario::load`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub framework: Framework,
    pub arena: Rect,
    pub robot: RobotBody,
    pub obstacles: Vec<Rect>,
    pub spots: Vec<SpotDef>,
    pub chargers: Vec<Charger>,
    pub workers: Workers,
    pub couriers: Couriers,
    pub stations: Vec<StationDef>,
    pub radio: Radio,
    pub method: MethodParams,
    pub faults: Vec<FaultSpec>,
    /// Where each of `faults` was given, for messages: `faults[2]` (the file), `--kill SPEC`.
    pub fault_sources: Vec<String>,
}

/// Clearance kept between start positions, and between a start position and anything else.
const START_GAP_M: f64 = 0.02;

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read(path).map_err(|e| ScenarioError {
            file: file.clone(),
            field: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        let text = String::from_utf8(text).map_err(|e| ScenarioError {
            file: file.clone(),
            field: "(file)".into(),
            reason: format!("not UTF-8 text: {e}"),
        })?;
        let mut sc = Self::from_toml(&text, &file)?;
        sc.resolve_controllers(path.parent().unwrap_or(std::path::Path::new(".")), &file)?;
        Ok(sc)
    }

    /// Make the controllers' paths absolute, relative to `dir` (the scenario file's), and check
    /// that each is a file.
    fn resolve_controllers(&mut self, dir: &std::path::Path, file: &str) -> Result<(), ScenarioError> {
        for (field, c) in [
            ("workers.controller", &mut self.workers.controller),
            ("couriers.controller", &mut self.couriers.controller),
        ] {
            let Some(p) = c.as_mut() else { continue };
            if p.is_relative() {
                *p = dir.join(&*p);
            }
            if !p.is_file() {
                let reason = format!("no such program: {}", p.display());
                return Err(ScenarioError { file: file.to_string(), field: field.into(), reason });
            }
            if !is_executable(p) {
                let reason = format!("{} is not executable (chmod +x it)", p.display());
                return Err(ScenarioError { file: file.to_string(), field: field.into(), reason });
            }
        }
        Ok(())
    }

    /// Parse and validate scenario text; `file` only names the source in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let deserializer = toml::Deserializer::new(text);
        let raw: RawScenario = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let field = if path == "." || path.is_empty() {
                match inner.span() {
                    Some(span) => {
                        let (line, col) = line_col(text, span.start);
                        format!("line {line}, column {col}")
                    }
                    None => "(top level)".into(),
                }
            } else {
                path
            };
            ScenarioError { file: file.to_string(), field, reason: inner.message().trim().to_string() }
        })?;
        Validator { file }.validate(raw)
    }

    /// Stations that exist under `method` (PAPER X2: the method picks which stations exist).
    pub fn stations_for(&self, method: Method) -> impl Iterator<Item = &StationDef> {
        self.stations.iter().filter(move |s| method.uses_chapar() && s.methods.contains(&method))
    }

    /// Couriers that exist under `method` (methods 3 and 4 only).
    pub fn couriers_for(&self, method: Method) -> u16 {
        if method.uses_chapar() { self.couriers.count } else { 0 }
    }

    /// Every agent of a run under `method`, in the world's index order: workers, couriers,
    /// stations.
    pub fn agent_list(&self, method: Method) -> Vec<AgentRef> {
        let workers = (1..=self.workers.count).map(|id| AgentRef { role: Role::Worker, id });
        let couriers = (1..=self.couriers_for(method)).map(|id| AgentRef { role: Role::Courier, id });
        let stations = self.stations_for(method).map(|s| AgentRef { role: Role::Station, id: s.id });
        workers.chain(couriers).chain(stations).collect()
    }

    /// Whether the scenario has this agent (under some method).
    pub fn has_agent(&self, a: AgentRef) -> bool {
        let limit = match a.role {
            Role::Worker => self.workers.count,
            Role::Courier => self.couriers.count,
            Role::Station => self.stations.len() as u16,
        };
        (1..=limit).contains(&a.id)
    }

    /// Add a planned failure (`--kill SPEC`), checked against this scenario.
    pub fn add_fault(&mut self, spec: &str) -> Result<(), String> {
        let f: FaultSpec = spec.parse()?;
        self.check_fault(&f).map_err(|e| format!("{spec}: {e}"))?;
        self.faults.push(f);
        self.fault_sources.push(format!("--kill {spec}"));
        Ok(())
    }

    /// Check every planned failure against a run under `method` of `framework.run_ticks`
    /// ticks: a failure that would hit nobody — a target that does not exist under the method,
    /// a tick past the run's end — is an error naming where it was given, not a silent no-op.
    pub fn check_faults_for(&self, method: Method) -> Result<(), String> {
        let agents = self.agent_list(method);
        let end = self.framework.run_ticks;
        for (k, f) in self.faults.iter().enumerate() {
            let source = self.fault_sources.get(k).cloned().unwrap_or_else(|| format!("faults[{k}]"));
            let problem = match *f {
                FaultSpec::At(x) if !agents.contains(&x.target) => {
                    let same_role: Vec<String> =
                        agents.iter().filter(|a| a.role == x.target.role).map(|a| a.id.to_string()).collect();
                    Some(if same_role.is_empty() {
                        format!("there are no {}s under {method}", x.target.role)
                    } else {
                        format!(
                            "there is no {} under {method} (its {}s: {})",
                            x.target,
                            x.target.role,
                            same_role.join(", ")
                        )
                    })
                }
                FaultSpec::At(x) if x.tick >= end => {
                    Some(format!("tick {} is past the run's end (ticks 0..{}, run length {end})", x.tick, end - 1))
                }
                FaultSpec::RandomWorkers { to_tick, .. } if to_tick >= end => {
                    Some(format!("tick {to_tick} is past the run's end (ticks 0..{}, run length {end})", end - 1))
                }
                _ => None,
            };
            if let Some(p) = problem {
                return Err(format!("{source} ({f}): {p}"));
            }
        }
        Ok(())
    }

    fn check_fault(&self, f: &FaultSpec) -> Result<(), String> {
        match f {
            FaultSpec::At(x) => {
                let limit = match x.target.role {
                    Role::Worker => self.workers.count,
                    Role::Courier => self.couriers.count,
                    Role::Station => self.stations.len() as u16,
                };
                if x.target.id > limit {
                    return Err(format!("there is no {}: the scenario has {limit} {}s", x.target, x.target.role));
                }
            }
            FaultSpec::RandomWorkers { count, .. } => {
                if *count > self.workers.count {
                    return Err(format!("{count} workers to fail, but the scenario has {}", self.workers.count));
                }
            }
        }
        Ok(())
    }

    /// The failures of a run under `method`, drawn from the seed where random, in tick order:
    /// at most one per agent (its earliest), only agents that exist under the method.
    pub fn planned_faults(&self, method: Method) -> Vec<Fault> {
        let agents = self.agent_list(method);
        let mut out: Vec<Fault> = Vec::new();
        for (k, spec) in self.faults.iter().enumerate() {
            match *spec {
                FaultSpec::At(f) => out.push(f),
                FaultSpec::RandomWorkers { count, from_tick, to_tick } => {
                    let mut rng = crate::rng::Rng::stream(self.framework.seed, crate::rng::stream::FAULTS, k as u64);
                    let mut ids: Vec<u16> = (1..=self.workers.count).collect();
                    rng.shuffle(&mut ids);
                    for id in ids.into_iter().take(usize::from(count)) {
                        let tick = from_tick + rng.below(to_tick - from_tick + 1);
                        out.push(Fault { target: AgentRef { role: Role::Worker, id }, tick });
                    }
                }
            }
        }
        let index = |a: &AgentRef| agents.iter().position(|x| x == a);
        out.retain(|f| index(&f.target).is_some());
        out.sort_by_key(|f| (f.tick, index(&f.target)));
        let mut seen = Vec::new();
        out.retain(|f| {
            let fresh = !seen.contains(&f.target);
            seen.push(f.target);
            fresh
        });
        out
    }

    /// This scenario with the command line's seed and run length, if given.
    pub fn with_overrides(mut self, seed: Option<u64>, ticks: Option<u64>) -> Self {
        if let Some(s) = seed {
            self.framework.seed = s;
        }
        if let Some(t) = ticks {
            self.framework.run_ticks = t.max(1);
        }
        self
    }

    /// Candidate start cells: centres of a lattice of robot-sized cells free of obstacles,
    /// spots, chargers and walls. Robots start on a seeded random choice of them (PAPER E7).
    pub fn start_cells(&self) -> Vec<Vec2> {
        start_cells(&self.arena, &self.robot, &self.obstacles, &self.spots, &self.chargers)
    }

    /// Initial foraging color of worker `id` under the color rule (PAPER E5).
    pub fn initial_color(&self, id: u16) -> Color {
        match self.workers.color_rule {
            ColorRule::FirstHalfGreen => {
                if u32::from(id) <= u32::from(self.workers.count).div_ceil(2) {
                    Color::Green
                } else {
                    Color::Black
                }
            }
            ColorRule::Random => {
                let mut rng = crate::rng::Rng::stream(self.framework.seed, crate::rng::stream::COLORS, u64::from(id));
                if rng.chance(0.5) { Color::Green } else { Color::Black }
            }
        }
    }

    /// The capacity of a spot in workers (PAPER E2: area / 300 cm^2).
    pub fn capacity(area_m2: f64) -> u16 {
        capacity_of_area(area_m2)
    }
}

/// PAPER E2: one worker per 300 cm^2, rounded to the nearest whole worker (at least one).
pub fn capacity_of_area(area_m2: f64) -> u16 {
    let c = (area_m2 / 0.03).round();
    if c.is_finite() { c.clamp(1.0, 1000.0) as u16 } else { 1 }
}

/// May someone run the file at `p` (any of its execute bits set)?
fn is_executable(p: &std::path::Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.permissions().mode() & 0o111 != 0)
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn start_cells(
    arena: &Rect,
    body: &RobotBody,
    obstacles: &[Rect],
    spots: &[SpotDef],
    chargers: &[Charger],
) -> Vec<Vec2> {
    let cell = 2.0 * body.radius_m + START_GAP_M;
    let clearance = body.radius_m + START_GAP_M / 2.0;
    let size = arena.size();
    let cols = (size.x / cell).floor().clamp(0.0, 4096.0) as usize;
    let rows = (size.y / cell).floor().clamp(0.0, 4096.0) as usize;
    let centre = |c: usize, r: usize| arena.min + Vec2::new((c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell);
    // Each obstacle, spot and charger blocks the cells near it (the exact test is made only for
    // those): linear in cells + shapes, where testing every shape at every cell was quadratic
    // in the arena side and made each of 500 agent processes spend seconds validating.
    let mut blocked = vec![false; rows * cols];
    let mut block = |lo: Vec2, hi: Vec2, hit: &dyn Fn(Vec2) -> bool| {
        let span = |a: f64, b: f64, min: f64, n: usize| -> Option<(usize, usize)> {
            let first = ((a - clearance - min) / cell - 0.5).floor() - 1.0;
            let last = ((b + clearance - min) / cell - 0.5).ceil() + 1.0;
            if n == 0 || last < 0.0 || first > (n - 1) as f64 {
                return None;
            }
            Some((first.max(0.0) as usize, (last as usize).min(n - 1)))
        };
        let (Some((c0, c1)), Some((r0, r1))) =
            (span(lo.x, hi.x, arena.min.x, cols), span(lo.y, hi.y, arena.min.y, rows))
        else {
            return;
        };
        for r in r0..=r1 {
            for c in c0..=c1 {
                if !blocked[r * cols + c] && hit(centre(c, r)) {
                    blocked[r * cols + c] = true;
                }
            }
        }
    };
    for o in obstacles {
        block(o.min, o.max, &|p| o.overlaps_disc(p, clearance));
    }
    for s in spots {
        block(s.rect.min, s.rect.max, &|p| s.rect.overlaps_disc(p, clearance));
    }
    for ch in chargers {
        let r = Vec2::repeat(ch.radius_m);
        block(ch.center - r, ch.center + r, &|p| (ch.center - p).norm() < ch.radius_m + clearance);
    }
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let p = centre(c, r);
            let inside = p.x - clearance >= arena.min.x
                && p.x + clearance <= arena.max.x
                && p.y - clearance >= arena.min.y
                && p.y + clearance <= arena.max.y;
            if inside && !blocked[r * cols + c] {
                out.push(p);
            }
        }
    }
    out
}

struct Validator<'a> {
    file: &'a str,
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Validator<'_> {
    fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
        ScenarioError { file: self.file.to_string(), field: field.into(), reason: reason.into() }
    }

    fn positive(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if positive(v) { Ok(v) } else { Err(self.err(field, format!("must be a finite number > 0, got {v}"))) }
    }

    fn at_least<T: PartialOrd + fmt::Display + Copy>(&self, field: &str, v: T, min: T) -> Result<T, ScenarioError> {
        if v >= min { Ok(v) } else { Err(self.err(field, format!("must be at least {min}, got {v}"))) }
    }

    fn point(&self, field: &str, p: [f64; 2], arena: &Rect) -> Result<Vec2, ScenarioError> {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(self.err(field, "coordinates must be finite numbers"));
        }
        let v = Vec2::new(p[0], p[1]);
        if !arena.contains(v) {
            return Err(self.err(
                field,
                format!("({}, {}) is outside the arena [0, {}] x [0, {}]", p[0], p[1], arena.max.x, arena.max.y),
            ));
        }
        Ok(v)
    }

    /// A controller program's path as written: not empty.
    fn controller(&self, field: &str, v: Option<&str>) -> Result<Option<std::path::PathBuf>, ScenarioError> {
        match v {
            None => Ok(None),
            Some(s) if s.trim().is_empty() => Err(self.err(field, "is empty: name a program, or leave the field out")),
            Some(s) => Ok(Some(std::path::PathBuf::from(s))),
        }
    }

    fn validate(&self, raw: RawScenario) -> Result<Scenario, ScenarioError> {
        let fw = &raw.framework;
        let framework = Framework {
            seed: fw.seed,
            control_period_s: self
                .positive("framework.control_period_ms", fw.control_period_ms.unwrap_or(defaults::CONTROL_PERIOD_MS))?
                / 1000.0,
            physics_substeps: {
                let n = self.at_least(
                    "framework.physics_substeps",
                    fw.physics_substeps.unwrap_or(defaults::PHYSICS_SUBSTEPS),
                    1,
                )?;
                if n > 1000 {
                    return Err(self.err("framework.physics_substeps", format!("at most 1000, got {n}")));
                }
                n
            },
            run_ticks: self.at_least("framework.run_ticks", fw.run_ticks.unwrap_or(defaults::RUN_TICKS), 1)?,
        };

        let width = self.positive("arena.width_m", raw.arena.width_m)?;
        let height = self.positive("arena.height_m", raw.arena.height_m)?;
        if width > 200.0 || height > 200.0 {
            return Err(self.err("arena", "arena sides are limited to 200 m"));
        }
        let arena = Rect { min: Vec2::zeros(), max: Vec2::new(width, height) };

        let r = &raw.robot;
        let robot = RobotBody {
            radius_m: self.positive("robot.radius_m", r.radius_m.unwrap_or(defaults::ROBOT_RADIUS_M))?,
            wheel_radius_m: self
                .positive("robot.wheel_radius_m", r.wheel_radius_m.unwrap_or(defaults::WHEEL_RADIUS_M))?,
            axle_m: self.positive("robot.axle_m", r.axle_m.unwrap_or(defaults::AXLE_M))?,
            max_wheel_speed_rad_s: self.positive(
                "robot.max_wheel_speed_rad_s",
                r.max_wheel_speed_rad_s.unwrap_or(defaults::MAX_WHEEL_SPEED_RAD_S),
            )?,
            proximity_range_m: self
                .positive("robot.proximity_range_m", r.proximity_range_m.unwrap_or(defaults::PROXIMITY_RANGE_M))?,
        };

        let mut obstacles = Vec::with_capacity(raw.obstacles.len());
        for (i, o) in raw.obstacles.iter().enumerate() {
            let field = format!("obstacles[{i}]");
            let rect = self.rect(&field, o.center_m, o.size_m, &arena)?;
            obstacles.push(rect);
        }

        let mut spots: Vec<SpotDef> = Vec::with_capacity(raw.spots.len());
        for (i, s) in raw.spots.iter().enumerate() {
            let field = format!("spots[{i}]");
            let size = self.positive(&format!("{field}.size_m"), s.size_m)?;
            let rect = self.rect(&field, s.center_m, [size, size], &arena)?;
            if let Some(j) = spots.iter().position(|o| o.rect.overlaps(&rect)) {
                return Err(self.err(&field, format!("overlaps spots[{j}]")));
            }
            if let Some(j) = obstacles.iter().position(|o| o.overlaps(&rect)) {
                return Err(self.err(&field, format!("overlaps obstacles[{j}]")));
            }
            if spots.len() >= usize::from(u16::MAX) {
                return Err(self.err("spots", "too many spots"));
            }
            spots.push(SpotDef { id: spots.len() as u16, rect, color: s.color });
        }

        let mut chargers = Vec::new();
        for (i, c) in raw.chargers.iter().enumerate() {
            let field = format!("chargers[{i}]");
            let center = self.point(&format!("{field}.center_m"), c.center_m, &arena)?;
            let radius_m = self.positive(&format!("{field}.radius_m"), c.radius_m)?;
            if let Some(j) = obstacles.iter().position(|o| o.contains(center)) {
                return Err(self.err(format!("{field}.center_m"), format!("is inside obstacles[{j}]")));
            }
            chargers.push(Charger { center, radius_m });
        }
        if chargers.is_empty() {
            // The nest: a corner of the arena, unless the file names one.
            let radius_m = defaults::CHARGER_RADIUS_M.min(width / 4.0).min(height / 4.0);
            chargers.push(Charger { center: Vec2::new(radius_m, radius_m), radius_m });
        }

        let w = &raw.workers;
        let max_speed = robot.max_wheel_speed_rad_s * robot.wheel_radius_m;
        let speed_mps = self.positive("workers.speed_mps", w.speed_mps.unwrap_or(defaults::WORKER_SPEED_MPS))?;
        if speed_mps > max_speed + 1e-9 {
            return Err(self.err(
                "workers.speed_mps",
                format!("{speed_mps} m/s exceeds the robot's top speed {max_speed:.4} m/s (max_wheel_speed_rad_s x wheel_radius_m)"),
            ));
        }
        let count = self.at_least("workers.count", w.count, 1)?;
        if count > 10_000 {
            return Err(self.err("workers.count", format!("at most 10000, got {count}")));
        }
        let workers = Workers {
            count: count as u16,
            color_rule: w.color_rule.unwrap_or(ColorRule::FirstHalfGreen),
            speed_mps,
            foraging_threshold_ticks: self.at_least(
                "workers.foraging_threshold_ticks",
                w.foraging_threshold_ticks.unwrap_or(defaults::FORAGING_THRESHOLD_TICKS),
                1,
            )?,
            work_ticks: self.at_least("workers.work_ticks", w.work_ticks.unwrap_or(defaults::WORK_TICKS), 1)?,
            return_ticks: self.at_least("workers.return_ticks", w.return_ticks.unwrap_or(defaults::RETURN_TICKS), 1)?,
            recharge_per_tick: self
                .positive("workers.recharge_per_tick", w.recharge_per_tick.unwrap_or(defaults::RECHARGE_PER_TICK))?,
            survey_max_ticks: self.at_least(
                "workers.survey_max_ticks",
                w.survey_max_ticks.unwrap_or(defaults::SURVEY_MAX_TICKS),
                1,
            )?,
            controller: self.controller("workers.controller", w.controller.as_deref())?,
        };

        if raw.couriers.count > 10_000 {
            return Err(self.err("couriers.count", format!("at most 10000, got {}", raw.couriers.count)));
        }
        let courier_speed =
            self.positive("couriers.speed_mps", raw.couriers.speed_mps.unwrap_or(defaults::COURIER_SPEED_MPS))?;
        let battery_ticks = match &raw.couriers.battery_ticks {
            None => workers.battery_ticks(),
            Some(toml::Value::Integer(t)) if *t >= 1 => *t as f64,
            Some(toml::Value::String(w)) if w == "unlimited" => f64::INFINITY,
            Some(other) => {
                return Err(self.err(
                    "couriers.battery_ticks",
                    format!("a whole number of ticks ≥ 1, or \"unlimited\"; got {other}"),
                ));
            }
        };
        let return_ticks = match raw.couriers.return_ticks {
            Some(0) => {
                return Err(self.err("couriers.return_ticks", "at least 1: a courier with none left cannot move"));
            }
            Some(t) => t as f64,
            None => (workers.return_ticks as f64 * workers.speed_mps / courier_speed).ceil(),
        };
        if return_ticks >= battery_ticks {
            return Err(self.err(
                "couriers.return_ticks",
                format!("{return_ticks} is not less than the battery ({battery_ticks} ticks)"),
            ));
        }
        let couriers = Couriers {
            count: raw.couriers.count as u16,
            speed_mps: courier_speed,
            battery_ticks,
            return_ticks,
            controller: self.controller("couriers.controller", raw.couriers.controller.as_deref())?,
        };

        let mut stations = Vec::new();
        for (i, s) in raw.stations.iter().enumerate() {
            let field = format!("stations[{i}]");
            let center = self.point(&format!("{field}.center_m"), s.center_m, &arena)?;
            let range_m = self.positive(&format!("{field}.range_m"), s.range_m)?;
            if s.receive_range_m.is_some() {
                return Err(self.err(
                    format!("{field}.receive_range_m"),
                    "no longer exists: a station hears a sender only within the sender's own range (PAPER X4); \
                     for method 4's station that hears the whole arena, write `omniscient = true` (PAPER K1)",
                ));
            }
            if s.methods.is_empty() {
                return Err(self.err(format!("{field}.methods"), "must name at least one method"));
            }
            if let Some(m) = s.methods.iter().find(|m| !m.uses_chapar()) {
                return Err(self.err(
                    format!("{field}.methods"),
                    format!("stations only exist in decentralized and centralized, not {m}"),
                ));
            }
            if stations.len() >= 10_000 {
                return Err(self.err("stations", "at most 10000 stations"));
            }
            stations.push(StationDef {
                id: i as u16 + 1,
                center,
                range_m,
                omniscient: s.omniscient.unwrap_or(false),
                methods: s.methods.clone(),
            });
        }

        let rr = &raw.radio;
        let loss_probability = rr.loss_probability.unwrap_or(0.0);
        if !(0.0..=1.0).contains(&loss_probability) {
            return Err(self.err("radio.loss_probability", format!("must be in [0, 1], got {loss_probability}")));
        }
        let radio = Radio {
            worker_range_m: self
                .positive("radio.worker_range_m", rr.worker_range_m.unwrap_or(defaults::WORKER_RANGE_M))?,
            courier_range_m: self
                .positive("radio.courier_range_m", rr.courier_range_m.unwrap_or(defaults::COURIER_RANGE_M))?,
            occlusion: rr.occlusion.unwrap_or(false),
            loss_probability,
            max_payload_bytes: self.at_least(
                "radio.max_payload_bytes",
                rr.max_payload_bytes.unwrap_or(defaults::MAX_PAYLOAD_BYTES),
                64,
            )?,
            flood_period_ticks: self.at_least(
                "radio.flood_period_ticks",
                rr.flood_period_ticks.unwrap_or(defaults::FLOOD_PERIOD_TICKS),
                1,
            )?,
        };
        if radio.max_payload_bytes > 1 << 20 {
            return Err(self.err("radio.max_payload_bytes", "at most 1048576"));
        }

        let m = &raw.method;
        let method = MethodParams {
            method: m.name.unwrap_or(Method::STATIC),
            hop_category_width: self.at_least(
                "method.hop_category_width",
                m.hop_category_width.unwrap_or(defaults::HOP_CATEGORY_WIDTH),
                1,
            )?,
            redraw_period_ticks: self.at_least(
                "method.redraw_period_ticks",
                m.redraw_period_ticks.unwrap_or(defaults::REDRAW_PERIOD_TICKS),
                1,
            )?,
            decision_attempts: self.at_least(
                "method.decision_attempts",
                m.decision_attempts.unwrap_or(defaults::DECISION_ATTEMPTS),
                1,
            )?,
            courier_visit_period_ticks: self.at_least(
                "method.courier_visit_period_ticks",
                m.courier_visit_period_ticks.unwrap_or(defaults::COURIER_VISIT_PERIOD_TICKS),
                1,
            )?,
            courier_visit_stagger: m.courier_visit_stagger.unwrap_or(defaults::COURIER_VISIT_STAGGER),
            chapar_workers: m.chapar_workers.unwrap_or(ChaparWorkers::Static),
            retry_wait_ticks: self.at_least(
                "method.retry_wait_ticks",
                m.retry_wait_ticks.unwrap_or(defaults::RETRY_WAIT_TICKS),
                1,
            )?,
            trip_deadline: TripDeadline {
                factor: self.positive(
                    "method.trip_deadline_factor",
                    m.trip_deadline_factor.unwrap_or(defaults::TRIP_DEADLINE_FACTOR),
                )?,
                slack_s: {
                    let v = m.trip_deadline_slack_s.unwrap_or(defaults::TRIP_DEADLINE_SLACK_S);
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(
                            self.err("method.trip_deadline_slack_s", format!("must be a finite number ≥ 0, got {v}"))
                        );
                    }
                    v
                },
            },
            station_sends: m.station_sends.unwrap_or(defaults::STATION_SENDS),
            station_flood_period_ticks: m.station_flood_period_ticks.unwrap_or(defaults::STATION_FLOOD_PERIOD_TICKS),
            merge_hops: m.merge_hops.unwrap_or(defaults::MERGE_HOPS),
            claims: m.claims.unwrap_or(defaults::CLAIMS),
        };

        let mut faults = Vec::new();
        for (i, f) in raw.faults.iter().enumerate() {
            let field = format!("faults[{i}]");
            let spec = match (f.target.strip_prefix("random-worker:"), f.tick, f.tick_range) {
                (Some(_), None, Some([a, b])) => format!("{}@{a}..{b}", f.target),
                (_, Some(t), None) => format!("{}@{t}", f.target),
                _ => return Err(self.err(&field, "give `tick`, or `tick_range` for a random-worker target")),
            };
            let spec: FaultSpec = spec.parse().map_err(|e: String| self.err(format!("{field}.target"), e))?;
            faults.push((field, spec));
        }

        let cells = start_cells(&arena, &robot, &obstacles, &spots, &chargers);
        let needed = usize::from(workers.count) + usize::from(couriers.count);
        if cells.len() < needed {
            return Err(self.err(
                "workers.count",
                format!(
                    "{needed} robots (workers + couriers) do not fit: the free floor has room for {} start positions",
                    cells.len()
                ),
            ));
        }

        let faults_checked = faults;
        let mut sc = Scenario {
            name: raw.name.unwrap_or_else(|| "unnamed".into()),
            framework,
            arena,
            robot,
            obstacles,
            spots,
            chargers,
            workers,
            couriers,
            stations,
            radio,
            method,
            faults: Vec::new(),
            fault_sources: Vec::new(),
        };
        for (field, spec) in faults_checked {
            sc.check_fault(&spec).map_err(|e| self.err(format!("{field}.target"), e))?;
            let end = sc.framework.run_ticks;
            let last = match spec {
                FaultSpec::At(f) => f.tick,
                FaultSpec::RandomWorkers { to_tick, .. } => to_tick,
            };
            if last >= end {
                return Err(
                    self.err(&field, format!("tick {last} is past the run's end (framework.run_ticks = {end})"))
                );
            }
            sc.faults.push(spec);
            sc.fault_sources.push(field);
        }
        Ok(sc)
    }

    fn rect(&self, field: &str, center: [f64; 2], size: [f64; 2], arena: &Rect) -> Result<Rect, ScenarioError> {
        if !center.iter().all(|v| v.is_finite()) {
            return Err(self.err(format!("{field}.center_m"), "coordinates must be finite numbers"));
        }
        self.positive(&format!("{field}.size_m"), size[0])?;
        self.positive(&format!("{field}.size_m"), size[1])?;
        let rect = Rect::from_center(Vec2::new(center[0], center[1]), Vec2::new(size[0], size[1]));
        if !arena.encloses(&rect) {
            return Err(self.err(
                field,
                format!(
                    "[{:.3}, {:.3}] x [{:.3}, {:.3}] is not inside the arena [0, {}] x [0, {}]",
                    rect.min.x, rect.max.x, rect.min.y, rect.max.y, arena.max.x, arena.max.y
                ),
            ));
        }
        Ok(rect)
    }
}

#[cfg(test)]
mod tests;
