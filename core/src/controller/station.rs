//! The Chapar station controller (PAPER C1, PAPER K1): a fixed radio turret. It merges every
//! table it hears and sends its own to everyone in its range — other stations included, which
//! is how chained stations replicate (PAPER C1), and in method 4 the whole arena (PAPER K1) —
//! when what it heard was "not similar to its private message" (PAPER K1): a table that brought
//! it something new, or one that lacks something it has (a courier come to update its table,
//! PAPER C2). The other reading, sending only when its own table changed, and a periodic flood
//! like a robot's (ours, off by default) are scenario values (`method.station_sends`,
//! `method.station_flood_period_ticks`).

use serde::{Deserialize, Serialize};

use crate::scenario::{Scenario, StationSends};
use crate::table::Table;
use crate::world::{Action, Inbox, Sensors, Status};

/// What a station is told by the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StationParams {
    pub id: u16,
    pub sends: StationSends,
    /// Ours: also flood every this many ticks, staggered by id as robots are (0: never).
    pub flood_period_ticks: u64,
    pub listen: super::Listen,
}

impl StationParams {
    pub fn new(sc: &Scenario, id: u16) -> Self {
        StationParams {
            id,
            sends: sc.method.station_sends,
            flood_period_ticks: sc.method.station_flood_period_ticks,
            listen: super::Listen {
                hops: sc.method.merge_hops,
                differences: sc.method.station_sends == StationSends::OnDifference,
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Station {
    p: StationParams,
    pub table: Table,
    pub(super) heard: super::LastHeard,
}

impl Station {
    pub fn new(p: StationParams) -> Self {
        Station { p, table: Table::new(), heard: super::LastHeard::default() }
    }

    pub fn step(&mut self, s: &Sensors, inbox: Inbox<'_>) -> Action {
        let mut action = Action { status: Status::Relaying, ..Action::default() };
        let heard =
            super::merge_inbox_with(&mut self.table, inbox, &mut self.heard, &mut action.invalid_rx, self.p.listen);
        let changed = heard.added + heard.replaced > 0;
        // PAPER K1: a message not similar to ours: it changed our table, or it lacks something.
        let answer = match self.p.sends {
            StationSends::OnDifference => changed || heard.stale,
            StationSends::OnChange => changed,
        };
        let periodic = self.p.flood_period_ticks > 0 && super::flood_due(s.tick, self.p.id, self.p.flood_period_ticks);
        if !self.table.is_empty() && (answer || periodic) {
            action.message = Some(self.heard.encode(&self.table, None));
        }
        action
    }
}
