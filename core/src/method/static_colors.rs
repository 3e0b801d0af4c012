//! Method 1, static communication-based allocation (PAPER W1 - PAPER W8): a worker keeps the
//! colour it was given (PAPER W1) and at a decision ranks its table by the paper's order
//! (PAPER W5). Every default of [`Rules`] is this method.

use super::{Paper, Rules};

#[derive(Debug)]
pub struct StaticColors;

impl Rules for StaticColors {
    fn name(&self) -> &'static str {
        "static"
    }
    fn summary(&self) -> &'static str {
        "fixed colours; tables shared by radio; decide by colour, hop category, distance (W1-W8)"
    }
    fn paper(&self) -> Option<Paper> {
        Some(Paper { number: 1, absorption_pct: 76.0 })
    }
}
