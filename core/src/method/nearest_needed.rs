//! Nearest-needed (ours, not in the paper): an ablation of method 1. At a decision a worker
//! takes the nearest known spot that still needs robots, whatever its colour and however many
//! hops its row travelled — PAPER W5 without its colour preference and hop categories.
//! Everything else is method 1's: a foraging worker still joins only spots of its own colour
//! on its way (PAPER W4, PAPER W6), and colours stay as drawn (PAPER W1). Run next to the paper's
//! four by `chapar experiment ablation`, it shows what W5's ordering buys.

use super::{Decision, Rules};

#[derive(Debug)]
pub struct NearestNeeded;

impl Rules for NearestNeeded {
    fn name(&self) -> &'static str {
        "nearest-needed"
    }
    fn summary(&self) -> &'static str {
        "ours: method 1 deciding by distance alone (no colour preference, no hop categories)"
    }
    fn rank(&self, d: &Decision<'_>, out: &mut Vec<usize>) {
        out.clear();
        out.extend(0..d.table.len());
        // A stable sort: rows at the same distance keep the table's order.
        let rows = d.table.rows();
        out.sort_by(|&a, &b| rows[a].distance_to(d.pos).total_cmp(&rows[b].distance_to(d.pos)));
    }
}
