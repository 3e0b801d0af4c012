//! Method 4, centralized Chapar (PAPER K1, PAPER K2): one station hears the whole arena;
//! couriers visit it only when their table gains a row. Its workers are method 1's or method
//! 2's (`[method] chapar_workers`, PAPER C3).

use super::{Chapar, Forage, Paper, Rules, c3_forage};

#[derive(Debug)]
pub struct Centralized;

impl Rules for Centralized {
    fn name(&self) -> &'static str {
        "centralized"
    }
    fn summary(&self) -> &'static str {
        "one arena-wide station; couriers bring it every new row (K1, K2)"
    }
    fn paper(&self) -> Option<Paper> {
        Some(Paper { number: 4, absorption_pct: 100.0 })
    }
    fn chapar(&self) -> Option<Chapar> {
        Some(Chapar { periodic_visits: false }) // PAPER K2
    }
    fn forage_tick(&self, f: &mut Forage<'_>) {
        c3_forage(f); // PAPER C3
    }
}
