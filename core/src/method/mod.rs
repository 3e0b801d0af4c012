//! Task-allocation methods: what differs between them is one [`Rules`] value each, one file
//! each, listed once in [`REGISTRY`]. Everything else — parsing, `--method` help, sweeps,
//! reports, figures, soak, the tests that loop over methods — reads the registry, so a new
//! method is a new file here plus its registry line (`docs/methods.md`).
//!
//! # Layout
//! - [`static_colors`]: method 1, static (PAPER W1 - PAPER W8).
//! - [`dynamic`]: method 2, colours re-drawn from the table (PAPER D1).
//! - [`decentralized`]: method 3, couriers and chained stations (PAPER C1 - PAPER C3).
//! - [`centralized`]: method 4, one arena-wide station (PAPER K1, PAPER K2).
//! - [`nearest_needed`]: ours, an ablation: method 1 ranking by distance alone.

pub mod centralized;
pub mod decentralized;
pub mod dynamic;
pub mod nearest_needed;
pub mod static_colors;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::controller::WorkerParams;
use crate::rng::Rng;
use crate::scenario::Color;
use crate::table::Table;

/// Every method, in the order of their numbers (a method's number is its place here, from 1:
/// the paper's four keep theirs). A new method is one line at the end.
pub static REGISTRY: &[&dyn Rules] = &[
    &static_colors::StaticColors,
    &dynamic::Dynamic,
    &decentralized::Decentralized,
    &centralized::Centralized,
    &nearest_needed::NearestNeeded,
];

/// What the paper says of a method it defines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paper {
    /// The paper's number for it (1-4).
    pub number: u8,
    /// Fig. 4 (left): the percentage of unsuccessful robots absorbed (PAPER X2).
    pub absorption_pct: f64,
}

/// Couriers and stations (the Chapar, PAPER C1, PAPER C2, PAPER K1, PAPER K2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Chapar {
    /// Couriers also visit the nearest station every `courier_visit_period_ticks`, not only
    /// when their table gains a row (PAPER C2; method 4 goes only on new rows, PAPER K2).
    pub periodic_visits: bool,
}

/// A worker's view at a decision (PAPER W5): its table, colour, position and parameters.
#[derive(Debug, Clone, Copy)]
pub struct Decision<'a> {
    pub table: &'a Table,
    pub color: Color,
    pub pos: [f64; 2],
    pub tick: u64,
    pub params: &'a WorkerParams,
}

/// A worker's foraging tick (PAPER E6): the count since its last recharge (this tick
/// included), and what a method may change in it.
#[derive(Debug)]
pub struct Forage<'a> {
    pub foraging_ticks: u64,
    pub table: &'a Table,
    pub color: &'a mut Color,
    pub rng: &'a mut Rng,
    pub params: &'a WorkerParams,
}

/// What differs between task-allocation methods. Every rule a method does not name is the
/// paper's method 1.
pub trait Rules: Sync + fmt::Debug {
    /// Its name on the command line, in scenario files and in results: lowercase, `-` between
    /// words, never a number.
    fn name(&self) -> &'static str;

    /// One line for `--method` help and `chapar methods`.
    fn summary(&self) -> &'static str;

    /// What the paper says of it; `None` for a method of ours (reports show "—").
    fn paper(&self) -> Option<Paper> {
        None
    }

    /// Whether couriers and stations take part, and how couriers visit.
    fn chapar(&self) -> Option<Chapar> {
        None
    }

    /// PAPER W5: the rows of `d.table` in the order the worker tries them, best first, into
    /// `out` (cleared first; a decision must allocate nothing: `out` has room for every row).
    /// The worker then walks to the first that still needs robots and that it has not given
    /// up on since its last recharge (PAPER W7). Default: the paper's order ([`w5_order`]).
    fn rank(&self, d: &Decision<'_>, out: &mut Vec<usize>) {
        w5_order(d, out);
    }

    /// Called on each foraging tick of a worker (surveying a spot it found included), after
    /// the tick is counted. Default: nothing (colours stay as drawn, PAPER W1).
    fn forage_tick(&self, _f: &mut Forage<'_>) {}
}

/// PAPER W5: own colour first, then lower hop category, then nearer; ties keep table order.
pub fn w5_order(d: &Decision<'_>, out: &mut Vec<usize>) {
    crate::controller::worker::ranked_into(d.table, d.color, d.pos, d.params.hop_category_width, out);
}

/// PAPER D1: every `redraw_period_ticks` foraging ticks, re-draw the colour from the table's
/// ratios.
pub fn d1_redraw(f: &mut Forage<'_>) {
    if f.foraging_ticks.is_multiple_of(f.params.redraw_period_ticks.max(1)) {
        *f.color = crate::controller::worker::redraw(f.table, *f.color, f.rng);
    }
}

/// PAPER C3: the workers of methods 3 and 4 are method 1's or method 2's, as the scenario says
/// (`[method] chapar_workers`): those of method 2 re-draw (PAPER D1).
pub fn c3_forage(f: &mut Forage<'_>) {
    if f.params.chapar_workers == crate::scenario::ChaparWorkers::Dynamic {
        d1_redraw(f);
    }
}

/// A task-allocation method: a handle on its entry in [`REGISTRY`]. Ordered by number.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Method(u8);

impl Method {
    pub const STATIC: Method = Method(0);
    pub const DYNAMIC: Method = Method(1);
    pub const DECENTRALIZED: Method = Method(2);
    pub const CENTRALIZED: Method = Method(3);

    /// Every method, by number.
    pub fn all() -> impl Iterator<Item = Method> + Clone {
        (0..REGISTRY.len() as u8).map(Method)
    }

    /// The paper's four, by number (its experiments and figures).
    pub fn paper_methods() -> impl Iterator<Item = Method> + Clone {
        Method::all().filter(|m| m.paper().is_some())
    }

    pub fn rules(self) -> &'static dyn Rules {
        REGISTRY[usize::from(self.0)]
    }

    pub fn name(self) -> &'static str {
        self.rules().name()
    }

    /// Its number: its place in the registry, from 1.
    pub fn number(self) -> u8 {
        self.0 + 1
    }

    pub fn paper(self) -> Option<Paper> {
        self.rules().paper()
    }

    /// Do couriers and stations take part (methods 3 and 4)?
    pub fn uses_chapar(self) -> bool {
        self.rules().chapar().is_some()
    }

    /// "static, dynamic, … or nearest-needed", for messages.
    pub fn names() -> String {
        or_list(&Method::all().map(Method::name).collect::<Vec<_>>())
    }

    /// Each method's number, name and summary, a line each (`--method` help).
    pub fn help() -> String {
        Method::all()
            .map(|m| format!("{} {}: {}", m.number(), m.name(), m.rules().summary()))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// "a, b or c"; "a" alone; "" for none.
fn or_list(names: &[&str]) -> String {
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
}

impl fmt::Debug for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    /// A method by name or number.
    fn from_str(s: &str) -> Result<Self, String> {
        Method::all().find(|m| m.name() == s || s.parse::<u8>().is_ok_and(|n| n == m.number())).ok_or_else(|| {
            format!("unknown method `{s}` (expected {}, or a number 1-{})", Method::names(), REGISTRY.len())
        })
    }
}

impl Serialize for Method {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Method::all()
            .find(|m| m.name() == s)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown method `{s}` (expected {})", Method::names())))
    }
}

#[cfg(test)]
mod tests;
