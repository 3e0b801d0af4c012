//! The Chapar station controller (PAPER C1, PAPER K1): a fixed radio turret. It merges every table it
//! hears; when its own table changed it sends it at once to everyone in its range — other
//! stations included, which is how chained stations replicate (PAPER C1), and in method 4 the whole
//! arena (PAPER K1). Like every robot it also floods its table periodically (PAPER M4), so that a robot
//! arriving in range learns what the station knows without waiting for the next change.

use serde::{Deserialize, Serialize};

use crate::table::Table;
use crate::world::{Action, Inbox, Sensors, Status};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Station {
    id: u16,
    flood_period_ticks: u64,
    pub table: Table,
    pub(super) heard: super::LastHeard,
}

impl Station {
    pub fn new(id: u16, flood_period_ticks: u64) -> Self {
        Station { id, flood_period_ticks, table: Table::new(), heard: super::LastHeard::default() }
    }

    pub fn step(&mut self, s: &Sensors, inbox: Inbox<'_>) -> Action {
        let mut action = Action { status: Status::Relaying, ..Action::default() };
        let heard = super::merge_inbox(&mut self.table, inbox, &mut self.heard, &mut action.invalid_rx);
        let changed = heard.added + heard.replaced > 0;
        let periodic = super::flood_due(s.tick, self.id, self.flood_period_ticks);
        if !self.table.is_empty() && (changed || periodic) {
            action.message = Some(self.heard.encode(&self.table, None));
        }
        action
    }
}
