//! The worker controller, methods 1 and 2 (PAPER W1, PAPER W2, PAPER W3, PAPER W4, PAPER W5,
//! PAPER W6, PAPER W7, PAPER W8, PAPER D1), also the workers of methods 3 and 4 (PAPER C3).
//!
//! States, each a plain value with its deadlines (`docs/style.md` 3):
//! - `Foraging`: random walk (PAPER W2), watching the ground sensor; a new spot is surveyed (PAPER M2);
//!   a matching spot that still needs robots is joined (PAPER W4). Dynamic workers re-draw their
//!   color every `redraw_period_ticks` (PAPER D1). When the foraging energy is spent (PAPER E6), decide (PAPER W5).
//! - `Travelling`: walking to the chosen spot; another new spot of the worker's color that will
//!   not be saturated by its arrival is taken instead (PAPER W6); a target that filled before arrival
//!   is given up and the worker decides again (PAPER W7).
//! - `Waiting`: a decision found nothing; walk at random a little, listening, then decide again.
//! - `Working`: deployed in a spot until the working energy is spent, then leave (PAPER M2) and return.
//! - `Returning` / `Charging`: to the nearest charger (PAPER W3, PAPER W7), then forage again.
//!
//! Every `flood_period_ticks` the worker floods its table (PAPER M4), whatever its state.

use serde::{Deserialize, Serialize};

use crate::method::{Decision, Forage};
use crate::rng::Rng;
use crate::scenario::{AgentRef, ChaparWorkers, Color, Method, Scenario};
use crate::table::{Claim, Row, Table};
use crate::world::{Abandon, Action, Inbox, Sensors, Status, Trip, TripKind};

use super::nav::{Drive, Navigator, distance};
use super::survey::{Survey, SurveyStep};
use super::walk::RandomWalk;

/// Ticks a joining robot may spend moving towards the spot's centre before it stops.
const SETTLE_TICKS: u64 = 12;

/// A claim is forgotten after this many flood periods without hearing it again (a mate that
/// failed, or moved out of range).
const MATE_FLOODS: u64 = 3;

/// Another worker deployed in our spot, as its claims tell (see [`crate::table::Claim`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Mate {
    from: AgentRef,
    since: u64,
    heard: u64,
}

/// Static facts a worker knows: its parameters and the places it was told of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorkerParams {
    pub id: u16,
    /// The method whose rules the worker follows where methods differ (its ranking at a
    /// decision, its foraging tick: [`crate::method::Rules`]).
    pub method: Method,
    /// Whether the workers of methods 3 and 4 are method 1's or method 2's (PAPER C3).
    pub chapar_workers: ChaparWorkers,
    pub drive: Drive,
    pub foraging_threshold_ticks: u64,
    pub work_ticks: u64,
    pub return_ticks: u64,
    pub battery_ticks: f64,
    pub flood_period_ticks: u64,
    pub hop_category_width: u32,
    pub redraw_period_ticks: u64,
    pub decision_attempts: u32,
    /// Random walk between two decisions that found nothing (PAPER W7).
    pub retry_wait_ticks: u64,
    pub survey_max_ticks: u64,
    /// The trip-deadline rule (PAPER W7) and the speed it is applied to.
    pub trip_deadline: crate::scenario::TripDeadline,
    pub speed_mps: f64,
    pub chargers: Vec<([f64; 2], f64)>,
    /// How the worker merges what it hears (PAPER M3's hop rule).
    pub listen: super::Listen,
    /// Ours: a deployed worker's flood says where it works (`method.claims`).
    pub claims: bool,
}

impl WorkerParams {
    pub fn new(sc: &Scenario, method: Method, id: u16) -> Self {
        let w = &sc.workers;
        WorkerParams {
            id,
            method,
            chapar_workers: sc.method.chapar_workers,
            drive: Drive {
                wheel_radius_m: sc.robot.wheel_radius_m,
                axle_m: sc.robot.axle_m,
                period_s: sc.framework.control_period_s,
                cruise_rad_s: w.speed_mps / sc.robot.wheel_radius_m,
                sensor_range_m: sc.robot.proximity_range_m,
            },
            foraging_threshold_ticks: w.foraging_threshold_ticks,
            work_ticks: w.work_ticks,
            return_ticks: w.return_ticks,
            battery_ticks: w.battery_ticks(),
            flood_period_ticks: sc.radio.flood_period_ticks,
            hop_category_width: sc.method.hop_category_width,
            redraw_period_ticks: sc.method.redraw_period_ticks,
            decision_attempts: sc.method.decision_attempts,
            retry_wait_ticks: sc.method.retry_wait_ticks,
            survey_max_ticks: w.survey_max_ticks,
            trip_deadline: sc.method.trip_deadline,
            speed_mps: w.speed_mps,
            chargers: sc.chargers.iter().map(|c| ([c.center.x, c.center.y], c.radius_m)).collect(),
            listen: super::Listen { hops: sc.method.merge_hops, differences: false },
            claims: sc.method.claims,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Mode {
    Foraging,
    Surveying {
        survey: Survey,
        travelling_to: Option<usize>,
    },
    Travelling {
        row: usize,
        deadline: u64,
    },
    Waiting {
        until: u64,
    },
    Working {
        row: usize,
        since: u64,
    },
    /// To the charger nearest to where it set out from (its centre and radius).
    Returning {
        charger: [f64; 2],
        radius: f64,
    },
    Charging,
}

/// One worker's controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Worker {
    p: WorkerParams,
    rng: Rng,
    /// The foraging color (PAPER W1), re-drawn by dynamic workers (PAPER D1).
    pub color: Color,
    pub table: Table,
    pub(super) heard: super::LastHeard,
    mode: Mode,
    walk: RandomWalk,
    nav: Navigator,
    /// Foraging ticks spent since the last recharge (PAPER E6).
    foraging_ticks: u64,
    /// The last tick that spent one: a tick spends one at most (the tick a survey starts in
    /// comes through both the foraging and the surveying state).
    foraged_at: Option<u64>,
    /// Failed decisions since the last recharge (PAPER W7).
    attempts: u32,
    /// Rows given up on since the last recharge (PAPER W7).
    given_up: Vec<usize>,
    /// Scratch: the table's rows in the method's order (PAPER W5) at the last decision.
    #[serde(skip)]
    order: Vec<usize>,
    /// Set in a tick the worker ends its trip without getting there (for the trips measure).
    #[serde(skip)]
    abandon: Option<Abandon>,
    /// While working: the other workers that say they work in the same spot.
    mates: Vec<Mate>,
    prev_ground: Option<Color>,
}

/// PAPER W5: the order of preference of `row` for a worker of `color` at `pos`: its own color first,
/// then lower hop category, then nearer.
pub fn preference(row: &Row, color: Color, pos: [f64; 2], hop_category_width: u32) -> (bool, u16, f64) {
    let category = row.hops / (hop_category_width.clamp(1, u32::from(u16::MAX)) as u16);
    (row.color != color, category, row.distance_to(pos))
}

/// PAPER W5: the rows of `table` a worker would try, best first (ties keep table order).
pub fn ranked(table: &Table, color: Color, pos: [f64; 2], hop_category_width: u32) -> Vec<usize> {
    let mut idx = Vec::new();
    ranked_into(table, color, pos, hop_category_width, &mut idx);
    idx
}

/// [`ranked`] into `out` (cleared first), so that a decision allocates nothing.
pub fn ranked_into(table: &Table, color: Color, pos: [f64; 2], hop_category_width: u32, out: &mut Vec<usize>) {
    out.clear();
    out.extend(0..table.len());
    // A stable sort: rows that tie keep the table's order.
    out.sort_by(|&a, &b| {
        let ka = preference(&table.rows()[a], color, pos, hop_category_width);
        let kb = preference(&table.rows()[b], color, pos, hop_category_width);
        ka.0.cmp(&kb.0).then(ka.1.cmp(&kb.1)).then(ka.2.total_cmp(&kb.2))
    });
}

/// PAPER D1: a color drawn with the probability of each color among the table's rows; an empty
/// table keeps `current`.
pub fn redraw(table: &Table, current: Color, rng: &mut Rng) -> Color {
    let n = table.len();
    if n == 0 {
        return current;
    }
    let green = table.rows().iter().filter(|r| r.color == Color::Green).count();
    if rng.below(n as u64) < green as u64 { Color::Green } else { Color::Black }
}

impl Worker {
    pub fn new(p: WorkerParams, color: Color, rng: Rng) -> Self {
        let walk = RandomWalk::new(p.drive.cruise_rad_s);
        let attempts = p.decision_attempts.min(64) as usize;
        Worker {
            p,
            rng,
            color,
            table: Table::new(),
            heard: super::LastHeard::default(),
            mode: Mode::Foraging,
            walk,
            nav: Navigator::default(),
            foraging_ticks: 0,
            foraged_at: None,
            attempts: 0,
            // One row per failed attempt at most, and the table's rows once ranked: room made
            // now, so that deciding allocates nothing.
            given_up: Vec::with_capacity(attempts),
            order: Vec::with_capacity(crate::table::MAX_ROWS),
            abandon: None,
            mates: Vec::with_capacity(16),
            prev_ground: None,
        }
    }

    /// The status the worker announces.
    pub fn status(&self) -> Status {
        match self.mode {
            Mode::Foraging | Mode::Waiting { .. } => Status::Foraging,
            Mode::Surveying { .. } => Status::Surveying,
            Mode::Travelling { .. } => Status::Travelling,
            Mode::Working { .. } => Status::Working,
            Mode::Returning { .. } => Status::Returning,
            Mode::Charging => Status::Charging,
        }
    }

    /// The row of the spot the worker is on its way to (surveying another on the way included).
    fn trip_row(&self) -> Option<usize> {
        match self.mode {
            Mode::Travelling { row, .. } | Mode::Surveying { travelling_to: Some(row), .. } => Some(row),
            _ => None,
        }
    }

    /// The trip the worker is on, as it announces it (for the trips measure).
    pub fn trip(&self) -> Option<Trip> {
        match self.mode {
            Mode::Returning { charger, .. } => Some(Trip { kind: TripKind::Charger, goal: charger }),
            _ => self.trip_row().map(|row| Trip { kind: TripKind::Spot, goal: self.table.rows()[row].center() }),
        }
    }

    /// The row the worker is walking to or working in.
    pub fn target(&self) -> Option<usize> {
        match self.mode {
            Mode::Travelling { row, .. } | Mode::Working { row, .. } => Some(row),
            _ => None,
        }
    }

    pub fn step(&mut self, s: &Sensors, inbox: Inbox<'_>) -> Action {
        let mut action = Action::default();
        super::merge_inbox_with(&mut self.table, inbox, &mut self.heard, &mut action.invalid_rx, self.p.listen);
        self.hear_mates(s.tick);
        let entered = s.ground.filter(|&c| self.prev_ground != Some(c));
        self.prev_ground = s.ground;
        action.wheels_rad_s = self.act(s, entered, &mut action.found_spot);
        action.status = self.status();
        action.color = Some(self.color);
        action.trip = self.trip();
        action.abandon = self.abandon.take();
        // PAPER M4: flood the table periodically, staggered by id.
        if !self.table.is_empty() && super::flood_due(s.tick, self.p.id, self.p.flood_period_ticks) {
            // Ours (`method.claims`): a deployed worker says where it works (PAPER W7, reading).
            let claim = match self.mode {
                Mode::Working { row, since } if self.p.claims => Some(Claim { row: row as u16, since }),
                _ => None,
            };
            action.message = Some(self.heard.encode(&self.table, claim));
        }
        action
    }

    fn act(&mut self, s: &Sensors, entered: Option<Color>, found: &mut bool) -> [f64; 2] {
        let pos = s.gps_m;
        // PAPER W3: when only the return part of the battery is left, go and recharge, whatever
        // the worker is doing (a worker leaves its spot, PAPER M2).
        if !matches!(self.mode, Mode::Returning { .. } | Mode::Charging) && s.energy_ticks <= self.p.return_ticks as f64
        {
            if let Mode::Working { row, .. } = self.mode {
                self.table.leave(row, s.tick);
            }
            if self.trip_row().is_some() {
                self.abandon = Some(Abandon::Redirected);
            }
            self.go_home(pos);
        }
        match self.mode.clone() {
            Mode::Foraging => {
                self.forage_tick(s.tick);
                if let Some(c) = entered
                    && let Some(w) = self.on_spot(s, c, None)
                {
                    return w;
                }
                if self.foraging_ticks >= self.p.foraging_threshold_ticks {
                    return self.decide(s);
                }
                self.walk.step(s, &mut self.rng)
            }
            Mode::Surveying { mut survey, travelling_to } => {
                if travelling_to.is_none() {
                    self.forage_tick(s.tick);
                }
                match survey.step(s, &self.p.drive) {
                    SurveyStep::Drive(w) => {
                        self.mode = Mode::Surveying { survey, travelling_to };
                        w
                    }
                    SurveyStep::Done(est) => {
                        let new = self.table.find(survey.color, est.center).is_none();
                        let row = self.table.discover(Row::discovered(survey.color, est.center, est.capacity, s.tick));
                        *found = new && row.is_some();
                        // PAPER W4 / PAPER W6: join a spot of our color that still needs robots.
                        match row {
                            Some(i) if survey.color == self.color && self.table.rows()[i].needed > 0 => self.join(i, s),
                            _ => self.resume(s, travelling_to),
                        }
                    }
                    SurveyStep::Failed => self.resume(s, travelling_to),
                }
            }
            Mode::Travelling { row, deadline } => {
                let r = self.table.rows()[row];
                if s.ground == Some(r.color) && r.covers(pos, 0.02) {
                    if r.needed > 0 {
                        return self.join(row, s);
                    }
                    return self.give_up(row, s, Abandon::Redirected);
                }
                // PAPER W7: the target filled before we arrived (we learned it from messages),
                // or the trip takes too long.
                if r.needed == 0 {
                    return self.give_up(row, s, Abandon::Redirected);
                }
                if s.tick >= deadline {
                    return self.give_up(row, s, Abandon::Deadline);
                }
                // PAPER W6: another spot of our color on the way.
                if let Some(c) = entered
                    && c == self.color
                    && let Some(w) = self.on_spot(s, c, Some(row))
                {
                    return w;
                }
                self.nav.step(s, r.center(), &self.p.drive)
            }
            Mode::Waiting { until } => {
                if let Some(c) = entered
                    && c == self.color
                    && let Some(w) = self.on_spot(s, c, None)
                {
                    return w;
                }
                if s.tick >= until {
                    return self.decide(s);
                }
                self.walk.step(s, &mut self.rng)
            }
            Mode::Working { row, since } => {
                if s.tick.saturating_sub(since) >= self.p.work_ticks {
                    // PAPER W3, PAPER M2 (reading): the working part is spent: leave and recharge.
                    self.table.leave(row, s.tick);
                    self.go_home(pos);
                    return [0.0; 2];
                }
                // PAPER W7 (reading): the spot holds more than its capacity, and `capacity` of
                // the others joined before us (ties broken by id): leave it and decide again.
                let r = self.table.rows()[row];
                let ahead = self.mates.iter().filter(|m| (m.since, m.from.id) < (since, self.p.id)).count();
                if ahead >= usize::from(r.capacity) {
                    self.table.count_at_least(row, self.mates.len() as u16, s.tick);
                    self.mates.clear();
                    return self.give_up_spot(row, s);
                }
                // PAPER M2: those here are counted, however the rows' counts were overwritten.
                self.table.count_at_least(row, self.mates.len() as u16 + 1, s.tick);
                let r = self.table.rows()[row];
                let settling = s.tick.saturating_sub(since) < SETTLE_TICKS;
                if settling
                    && distance(pos, r.center()) > 0.04
                    && s.ground == Some(r.color)
                    && super::walk::avoidance(s).is_none()
                {
                    let err = Drive::bearing(s, r.center());
                    if err.abs() > 0.3 { self.p.drive.turn_by(err) } else { self.p.drive.forward_at(0.5) }
                } else {
                    [0.0; 2]
                }
            }
            Mode::Returning { charger, radius } => {
                // Inside the charger's area, a centimetre from its edge (PAPER W3).
                if distance(pos, charger) <= (radius - 0.01).max(0.5 * radius) {
                    self.mode = Mode::Charging;
                    return [0.0; 2];
                }
                self.nav.step(s, charger, &self.p.drive)
            }
            Mode::Charging => {
                if s.energy_ticks >= self.p.battery_ticks - 0.5 {
                    self.foraging_ticks = 0;
                    self.attempts = 0;
                    self.given_up.clear();
                    self.mode = Mode::Foraging;
                }
                [0.0; 2]
            }
        }
    }

    /// One tick of foraging energy spent at tick `now` (PAPER E6), surveying a found spot
    /// included, once however many states the tick went through; then the method's foraging
    /// rule (dynamic workers re-draw their color from the table's ratios every period,
    /// PAPER D1, whatever they are doing when the mark falls).
    fn forage_tick(&mut self, now: u64) {
        if self.foraged_at == Some(now) {
            return;
        }
        self.foraged_at = Some(now);
        self.foraging_ticks += 1;
        let mut f = Forage {
            foraging_ticks: self.foraging_ticks,
            table: &self.table,
            color: &mut self.color,
            rng: &mut self.rng,
            params: &self.p,
        };
        self.p.method.rules().forage_tick(&mut f);
    }

    /// Just entered a spot of color `c` (while foraging, or travelling to `target`).
    fn on_spot(&mut self, s: &Sensors, c: Color, target: Option<usize>) -> Option<[f64; 2]> {
        match self.table.find_covering(c, s.gps_m) {
            // Known: PAPER W4 / PAPER W6, join when it is ours and needs robots.
            Some(i) => {
                let r = self.table.rows()[i];
                (c == self.color && r.needed > 0 && Some(i) != target).then(|| self.join(i, s))
            }
            // New: PAPER M2, measure it first.
            None => {
                self.mode = Mode::Surveying {
                    survey: Survey::start(c, s.tick, self.p.survey_max_ticks),
                    travelling_to: target,
                };
                Some(self.act_survey(s))
            }
        }
    }

    fn act_survey(&mut self, s: &Sensors) -> [f64; 2] {
        let mut found = false;
        let w = self.act(s, None, &mut found);
        debug_assert!(!found, "a survey never finishes on its first tick");
        w
    }

    fn resume(&mut self, s: &Sensors, travelling_to: Option<usize>) -> [f64; 2] {
        match travelling_to {
            Some(row) => {
                self.mode = Mode::Travelling { row, deadline: self.deadline(s, row) };
                [0.0; 2]
            }
            None => {
                self.mode = Mode::Foraging;
                self.walk.step(s, &mut self.rng)
            }
        }
    }

    fn join(&mut self, row: usize, s: &Sensors) -> [f64; 2] {
        if self.trip_row().is_some_and(|t| t != row) {
            // PAPER W6: a spot on the way instead of the chosen one.
            self.abandon = Some(Abandon::Redirected);
        }
        self.table.join(row, s.tick); // PAPER M2
        self.mode = Mode::Working { row, since: s.tick };
        [0.0; 2]
    }

    /// PAPER W5: rank the table by the method's order and walk to the first spot that still
    /// needs robots.
    fn decide(&mut self, s: &Sensors) -> [f64; 2] {
        let mut order = std::mem::take(&mut self.order);
        let d = Decision { table: &self.table, color: self.color, pos: s.gps_m, tick: s.tick, params: &self.p };
        self.p.method.rules().rank(&d, &mut order);
        let choice = order.iter().copied().find(|&i| self.table.rows()[i].needed > 0 && !self.given_up.contains(&i));
        self.order = order;
        match choice {
            Some(row) => {
                self.mode = Mode::Travelling { row, deadline: self.deadline(s, row) };
                self.nav.step(s, self.table.rows()[row].center(), &self.p.drive)
            }
            None => self.failed_attempt(s),
        }
    }

    /// PAPER W7: leave a spot that filled, decide again, or after the limit go to recharge.
    fn give_up(&mut self, row: usize, s: &Sensors, why: Abandon) -> [f64; 2] {
        self.abandon = Some(why);
        self.give_up_spot(row, s)
    }

    fn give_up_spot(&mut self, row: usize, s: &Sensors) -> [f64; 2] {
        if !self.given_up.contains(&row) {
            self.given_up.push(row);
        }
        self.failed_attempt(s)
    }

    /// While working: note who else says it works in our spot, forget those heard working
    /// elsewhere (or not at all) and those not heard for [`MATE_FLOODS`] flood periods.
    fn hear_mates(&mut self, now: u64) {
        let Mode::Working { row, .. } = self.mode else {
            self.mates.clear();
            return;
        };
        let mine = self.table.rows()[row];
        for &(from, claim) in self.heard.claims() {
            let here =
                claim.filter(|c| from.role == crate::scenario::Role::Worker && mine.same_spot(c.color, c.center));
            match (self.mates.iter().position(|m| m.from == from), here) {
                (Some(i), Some(c)) => self.mates[i] = Mate { from, since: c.since, heard: now },
                (None, Some(c)) => self.mates.push(Mate { from, since: c.since, heard: now }),
                (Some(i), None) => {
                    self.mates.remove(i);
                }
                (None, None) => {}
            }
        }
        let ttl = MATE_FLOODS * self.p.flood_period_ticks + 1;
        self.mates.retain(|m| now.saturating_sub(m.heard) <= ttl);
    }

    fn failed_attempt(&mut self, s: &Sensors) -> [f64; 2] {
        self.attempts += 1;
        if self.attempts >= self.p.decision_attempts {
            self.go_home(s.gps_m);
        } else {
            self.mode = Mode::Waiting { until: s.tick + self.p.retry_wait_ticks };
        }
        [0.0; 2]
    }

    /// PAPER W7 (ours): give up a trip that takes `trip_deadline_factor` times as long as a
    /// straight walk, plus `trip_deadline_slack_s`.
    fn deadline(&self, s: &Sensors, row: usize) -> u64 {
        let d = distance(s.gps_m, self.table.rows()[row].center());
        self.p.trip_deadline.at(s.tick, d, self.p.speed_mps, self.p.drive.period_s)
    }

    /// PAPER W3, PAPER W7: to the nearest charger (the nest or another), chosen once, from here.
    fn go_home(&mut self, pos: [f64; 2]) {
        let (charger, radius) = self
            .p
            .chargers
            .iter()
            .copied()
            .min_by(|a, b| distance(a.0, pos).total_cmp(&distance(b.0, pos)))
            .unwrap_or((pos, 1.0));
        self.mode = Mode::Returning { charger, radius };
    }
}
