//! Method 3, decentralized Chapar (PAPER C1, PAPER C2, PAPER C3): couriers carry tables between
//! workers and a chain of stations, visiting the nearest station on every new row and every
//! `courier_visit_period_ticks`. Its workers are method 1's or method 2's
//! (`[method] chapar_workers`, PAPER C3).

use super::{Chapar, Forage, Paper, Rules, c3_forage};

#[derive(Debug)]
pub struct Decentralized;

impl Rules for Decentralized {
    fn name(&self) -> &'static str {
        "decentralized"
    }
    fn summary(&self) -> &'static str {
        "couriers and chained radio stations carry tables between workers (C1-C3)"
    }
    fn paper(&self) -> Option<Paper> {
        Some(Paper { number: 3, absorption_pct: 87.09 })
    }
    fn chapar(&self) -> Option<Chapar> {
        Some(Chapar { periodic_visits: true }) // PAPER C2
    }
    fn forage_tick(&self, f: &mut Forage<'_>) {
        c3_forage(f); // PAPER C3
    }
}
