//! Method 2, dynamic: method 1, but a foraging worker re-draws its colour from its table's
//! colour ratios every `redraw_period_ticks` (PAPER D1).

use super::{Forage, Paper, Rules, d1_redraw};

#[derive(Debug)]
pub struct Dynamic;

impl Rules for Dynamic {
    fn name(&self) -> &'static str {
        "dynamic"
    }
    fn summary(&self) -> &'static str {
        "method 1, colours re-drawn from the table's ratios while foraging (D1)"
    }
    fn paper(&self) -> Option<Paper> {
        Some(Paper { number: 2, absorption_pct: 76.0 })
    }
    fn forage_tick(&self, f: &mut Forage<'_>) {
        d1_redraw(f); // PAPER D1
    }
}
