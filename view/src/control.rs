//! The line protocol between `chapar` and its `world-server` child, both ends in one place.
//!
//! On the world's stdin, from `chapar` ([`ToWorld`]): `NODE PID` as each agent is started (so
//! that the world notices a death before the agent joins), and, for a viewed run, `pace P`.
//! On the world's stdout, to `chapar` ([`FromWorld`]): [`READY`] once every service of the run
//! exists (only then are agents started), then for a viewed run `S ` (the scene) and `V ` (a
//! tick's snapshot) lines, and last the run's result as one JSON object.

use std::fmt;

/// The world's first line: every service of the run exists.
pub const READY: &str = "ready";
/// Prefixes of the lines a world-server writes for a live viewer (`--live`).
pub const LIVE_SCENE: &str = "S ";
pub const LIVE_TICK: &str = "V ";

/// The slowest pace a viewed run takes, in ticks per second (slower would be a pause).
pub const MIN_PACE: f64 = 0.01;

/// A pace as the viewer, `chapar run --pace` and the world's `pace` lines write it: ticks per
/// second (`MIN_PACE` or more), 0 to pause, or `max` (unpaced, infinite).
pub fn parse_pace(text: &str) -> Result<f64, String> {
    match text.trim() {
        "max" => Ok(f64::INFINITY),
        t => match t.parse::<f64>() {
            Ok(v) if v == 0.0 || (v >= MIN_PACE && v.is_finite()) => Ok(v),
            _ => Err(format!("`{t}` is not a pace (0 to pause, {MIN_PACE} or more ticks per second, or `max`)")),
        },
    }
}

/// A pace as [`parse_pace`] reads it.
pub fn pace_text(p: f64) -> String {
    if p.is_finite() { p.to_string() } else { "max".into() }
}

/// A line `chapar` writes on the world's stdin.
#[derive(Debug, Clone, PartialEq)]
pub enum ToWorld {
    /// An agent's process was started: its node name and pid.
    Pid { node: String, pid: i32 },
    /// Ticks per second for a viewed run (0: pause, infinite: unpaced).
    Pace(f64),
}

impl fmt::Display for ToWorld {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ToWorld::Pid { node, pid } => write!(f, "{node} {pid}"),
            ToWorld::Pace(p) => write!(f, "pace {}", pace_text(*p)),
        }
    }
}

impl ToWorld {
    /// Read a line; `None` for one that is neither (ignored by the world).
    pub fn parse(line: &str) -> Option<ToWorld> {
        let (head, value) = line.trim_end().split_once(' ')?;
        if head == "pace" {
            return parse_pace(value).ok().map(ToWorld::Pace);
        }
        let pid = value.trim().parse().ok()?;
        Some(ToWorld::Pid { node: head.to_string(), pid })
    }
}

/// A line the world writes on its stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FromWorld<'a> {
    Ready,
    /// The scene, as JSON (viewed runs).
    Scene(&'a str),
    /// One tick's snapshot, as JSON (viewed runs).
    Tick(&'a str),
    /// Anything else: part of the result.
    Result(&'a str),
}

impl<'a> FromWorld<'a> {
    pub fn parse(line: &'a str) -> FromWorld<'a> {
        let line = line.trim_end();
        if line == READY {
            FromWorld::Ready
        } else if let Some(s) = line.strip_prefix(LIVE_SCENE) {
            FromWorld::Scene(s)
        } else if let Some(t) = line.strip_prefix(LIVE_TICK) {
            FromWorld::Tick(t)
        } else {
            FromWorld::Result(line)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_line_reads_back_as_written() {
        for m in [
            ToWorld::Pid { node: "worker-3".into(), pid: 4242 },
            ToWorld::Pace(2.5),
            ToWorld::Pace(0.0),
            ToWorld::Pace(f64::INFINITY),
        ] {
            assert_eq!(ToWorld::parse(&m.to_string()), Some(m.clone()), "{m}");
        }
        assert_eq!(ToWorld::parse("pace fast"), None);
        assert_eq!(ToWorld::parse("worker-3 x"), None);
        assert_eq!(ToWorld::parse("nonsense"), None);
        assert_eq!(FromWorld::parse("ready\n"), FromWorld::Ready);
        assert_eq!(FromWorld::parse(&format!("{LIVE_TICK}{{}}")), FromWorld::Tick("{}"));
        assert_eq!(FromWorld::parse(&format!("{LIVE_SCENE}[1]")), FromWorld::Scene("[1]"));
        assert_eq!(FromWorld::parse("{\"ticks\": 3}"), FromWorld::Result("{\"ticks\": 3}"));
    }

    #[test]
    fn paces_are_refused_below_the_minimum_and_when_not_finite() {
        assert_eq!(parse_pace("max"), Ok(f64::INFINITY));
        assert_eq!(parse_pace("0"), Ok(0.0));
        assert!(parse_pace("0.001").is_err() && parse_pace("inf").is_err() && parse_pace("-1").is_err());
    }
}
