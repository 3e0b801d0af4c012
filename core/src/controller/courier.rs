//! The Chapar (courier) controller (PAPER C2, PAPER K2): a fast robot that carries tables between
//! workers and stations. It roams quickly, floods its table like a worker (PAPER M4), and when its
//! table gains a row it goes straight to the nearest station, hands over its table and merges
//! the station's. In method 3 it also visits the nearest station every
//! `courier_visit_period_ticks` (PAPER C2); in method 4 it goes only on new rows (PAPER K2).
//! Its battery is a value of ours (the paper is silent): when only `couriers.return_ticks` are
//! left it goes to the nearest charger and recharges until full, as a worker does (PAPER W3).

use serde::{Deserialize, Serialize};

use crate::rng::Rng;
use crate::scenario::{Method, Scenario};
use crate::table::Table;
use crate::world::{Abandon, Action, Inbox, Sensors, Status, Trip, TripKind};

use super::nav::{Drive, Navigator, distance};
use super::walk::RandomWalk;

/// Ticks a courier waits by a station for the station's reply before it roams again.
const STATION_WAIT_TICKS: u64 = 8;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CourierParams {
    pub id: u16,
    pub periodic_visits: bool,
    pub visit_period_ticks: u64,
    /// This courier's periodic visits fall at ticks ≡ `visit_phase` modulo the period: spread
    /// over the period by id (`courier_visit_stagger`), or all at multiples of it.
    pub visit_phase: u64,
    pub flood_period_ticks: u64,
    pub drive: Drive,
    pub range_m: f64,
    /// Station positions under this method, each with the distance at which the courier and
    /// the station hear each other: the nearer of the station's range and the courier's (an
    /// omniscient station hears the courier anywhere, PAPER K1).
    pub stations: Vec<([f64; 2], f64)>,
    /// How the courier merges what it hears (PAPER M3's hop rule).
    pub listen: super::Listen,
    /// The battery and the part kept for the way to a charger (ticks; infinite: never
    /// recharges), and the chargers (centre, radius).
    pub battery_ticks: f64,
    pub return_ticks: f64,
    pub chargers: Vec<([f64; 2], f64)>,
}

impl CourierParams {
    pub fn new(sc: &Scenario, method: Method, id: u16) -> Self {
        CourierParams {
            id,
            periodic_visits: method.rules().chapar().is_some_and(|c| c.periodic_visits),
            visit_period_ticks: sc.method.courier_visit_period_ticks,
            visit_phase: if sc.method.courier_visit_stagger {
                let period = sc.method.courier_visit_period_ticks;
                u64::from(id.saturating_sub(1)) * period / u64::from(sc.couriers.count.max(1)) % period
            } else {
                0
            },
            flood_period_ticks: sc.radio.flood_period_ticks,
            drive: Drive {
                wheel_radius_m: sc.robot.wheel_radius_m,
                axle_m: sc.robot.axle_m,
                period_s: sc.framework.control_period_s,
                cruise_rad_s: sc.couriers.speed_mps / sc.robot.wheel_radius_m,
                sensor_range_m: sc.robot.proximity_range_m,
            },
            range_m: sc.radio.courier_range_m,
            stations: sc
                .stations_for(method)
                .map(|s| ([s.center.x, s.center.y], s.range_m.min(s.hears_from(sc.radio.courier_range_m))))
                .collect(),
            listen: super::Listen { hops: sc.method.merge_hops, differences: false },
            battery_ticks: sc.couriers.battery_ticks,
            return_ticks: sc.couriers.return_ticks,
            chargers: sc.chargers.iter().map(|c| ([c.center.x, c.center.y], c.radius_m)).collect(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Mode {
    Roaming,
    ToStation {
        station: usize,
    },
    AtStation {
        until: u64,
    },
    /// To the charger nearest to where it set out from (its centre and radius).
    Returning {
        charger: [f64; 2],
        radius: f64,
    },
    Charging,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Courier {
    p: CourierParams,
    rng: Rng,
    pub table: Table,
    pub(super) heard: super::LastHeard,
    mode: Mode,
    walk: RandomWalk,
    nav: Navigator,
}

impl Courier {
    pub fn new(p: CourierParams, rng: Rng) -> Self {
        let walk = RandomWalk::new(p.drive.cruise_rad_s);
        Courier {
            p,
            rng,
            table: Table::new(),
            heard: super::LastHeard::default(),
            mode: Mode::Roaming,
            walk,
            nav: Navigator::default(),
        }
    }

    pub fn step(&mut self, s: &Sensors, inbox: Inbox<'_>) -> Action {
        let mut action = Action { status: Status::Relaying, ..Action::default() };
        let heard =
            super::merge_inbox_with(&mut self.table, inbox, &mut self.heard, &mut action.invalid_rx, self.p.listen);
        let (new_rows, heard_station) = (heard.added > 0, heard.from_station);
        // PAPER C2: every period (staggered by id, as floods are).
        let visit_due =
            self.p.periodic_visits && s.tick > 0 && s.tick % self.p.visit_period_ticks.max(1) == self.p.visit_phase;
        let mut flood = super::flood_due(s.tick, self.p.id, self.p.flood_period_ticks);
        // Ours: only the way to a charger left: go and recharge, whatever it was doing.
        if !matches!(self.mode, Mode::Returning { .. } | Mode::Charging) && s.energy_ticks <= self.p.return_ticks {
            if matches!(self.mode, Mode::ToStation { .. }) {
                // A trip given up for the battery, not lost on the way (as a worker's, PAPER W3).
                action.abandon = Some(Abandon::Redirected);
            }
            let (charger, radius) = self
                .p
                .chargers
                .iter()
                .copied()
                .min_by(|a, b| distance(a.0, s.gps_m).total_cmp(&distance(b.0, s.gps_m)))
                .unwrap_or((s.gps_m, 1.0));
            self.mode = Mode::Returning { charger, radius };
        }
        match self.mode {
            Mode::Roaming => {
                // PAPER C2 / PAPER K2: a new row sends us to the nearest station; method 3 also goes
                // periodically (PAPER C2).
                // (The nearest station is looked for only then: a search of every station of
                // a long chain, every tick, was a third of a courier's own work.)
                if (new_rows || visit_due)
                    && let Some(station) = self.nearest_station(s.gps_m)
                {
                    self.mode = Mode::ToStation { station };
                }
            }
            Mode::ToStation { station } => {
                let (pos, both_ways) = self.p.stations[station];
                if distance(s.gps_m, pos) <= 0.8 * both_ways {
                    // In range both ways: hand over our table now, wait for the station's.
                    self.mode = Mode::AtStation { until: s.tick + STATION_WAIT_TICKS };
                    flood = true;
                }
            }
            Mode::AtStation { until } => {
                if heard_station || s.tick >= until {
                    self.mode = Mode::Roaming;
                }
            }
            Mode::Returning { charger, radius } => {
                // Inside the charger's area, a centimetre from its edge (as a worker, PAPER W3).
                if distance(s.gps_m, charger) <= (radius - 0.01).max(0.5 * radius) {
                    self.mode = Mode::Charging;
                }
            }
            Mode::Charging => {
                if s.energy_ticks >= self.p.battery_ticks - 0.5 {
                    self.mode = Mode::Roaming;
                }
            }
        }
        action.wheels_rad_s = match self.mode {
            Mode::Roaming => self.walk.step(s, &mut self.rng),
            Mode::ToStation { station } => self.nav.step(s, self.p.stations[station].0, &self.p.drive),
            Mode::Returning { charger, .. } => self.nav.step(s, charger, &self.p.drive),
            Mode::AtStation { .. } | Mode::Charging => [0.0; 2],
        };
        match self.mode {
            Mode::ToStation { station } => {
                action.trip = Some(Trip { kind: TripKind::Station, goal: self.p.stations[station].0 });
            }
            Mode::Returning { charger, .. } => {
                action.status = Status::Returning;
                action.trip = Some(Trip { kind: TripKind::Charger, goal: charger });
            }
            Mode::Charging => action.status = Status::Charging,
            _ => {}
        }
        if flood && !self.table.is_empty() {
            action.message = Some(self.heard.encode(&self.table, None));
        }
        action
    }

    fn nearest_station(&self, pos: [f64; 2]) -> Option<usize> {
        (0..self.p.stations.len())
            .min_by(|&a, &b| distance(self.p.stations[a].0, pos).total_cmp(&distance(self.p.stations[b].0, pos)))
    }

    pub fn heading_to_station(&self) -> bool {
        matches!(self.mode, Mode::ToStation { .. })
    }
}
