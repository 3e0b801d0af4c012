//! Going somewhere: turning by an exact angle, and goal-seeking with obstacle avoidance.

use serde::{Deserialize, Serialize};

use crate::geometry::wrap_angle;
use crate::world::Sensors;

/// What a controller knows of its own drive: enough to turn by an exact angle in one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Drive {
    pub wheel_radius_m: f64,
    pub axle_m: f64,
    pub period_s: f64,
    /// Cruise wheel speed, rad/s.
    pub cruise_rad_s: f64,
    /// The IR proximity sensors' range: a reading at it means nothing seen.
    pub sensor_range_m: f64,
}

impl Drive {
    pub fn forward(&self) -> [f64; 2] {
        [self.cruise_rad_s; 2]
    }

    /// Forward (or backward, negative) at a fraction of cruise speed.
    pub fn forward_at(&self, fraction: f64) -> [f64; 2] {
        [self.cruise_rad_s * fraction; 2]
    }

    /// Wheels that turn on the spot by `err` radians this tick (as much of it as cruise speed
    /// allows); positive is counter-clockwise.
    pub fn turn_by(&self, err: f64) -> [f64; 2] {
        let w = (err * self.axle_m / (2.0 * self.wheel_radius_m * self.period_s))
            .clamp(-self.cruise_rad_s, self.cruise_rad_s);
        [-w, w]
    }

    /// Heading error from `s` towards `goal`, in (-π, π].
    pub fn bearing(s: &Sensors, goal: [f64; 2]) -> f64 {
        let dx = goal[0] - s.gps_m[0];
        let dy = goal[1] - s.gps_m[1];
        wrap_angle(dy.atan2(dx) - s.compass_rad)
    }
}

pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// A front sensor closer than this (from the body's edge) means the way ahead is blocked.
const BLOCKED_M: f64 = 0.03;
/// The distance kept from a followed boundary, from the body's edge.
const KEEP_M: f64 = 0.02;
/// Within this of the line to the goal counts as on it (a crossing between ticks counts too).
const ON_LINE_M: f64 = 0.025;
/// Leaving a boundary needs the goal this much nearer than where it was met.
const PROGRESS_M: f64 = 0.02;
/// Ticks without sensing the followed boundary after which it is taken to be gone (a robot
/// that moved away); long enough to round the end of a wall.
const LOST_TICKS: u32 = 20;
/// Ticks of following one boundary before trying the other way round it.
const FOLLOW_TICKS: u64 = 200;
/// A tick in which the robot, driving forward, moved less than this share of what its wheels
/// would carry it is a stalled tick: it is pressed against something its rays do not see (the
/// end of a thin wall between two sensors).
const STALL_SHARE: f64 = 0.25;
/// Stalled ticks in a row that make it back away.
const STALL_TICKS: u32 = 2;
/// Ticks spent backing away from a stall.
const BACK_TICKS: u64 = 4;

/// How the navigator is moving.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Nav {
    /// Heading for the goal along the line from `from` (where this leg began).
    Seek { from: [f64; 2] },
    /// Following a boundary kept on `side` (+1 left, -1 right), met at distance `hit_m` from
    /// the goal while on the line from `from`; `offset` is the last signed distance from that
    /// line, to notice a crossing between two ticks.
    Follow { side: f64, hit_m: f64, from: [f64; 2], since: u64, lost: u32, offset: f64 },
}

/// Goal-seeking for a blind robot (PAPER E3: IR proximity sensors, GPS and compass only), in
/// the manner of Bug2 (Lumelsky and Stepanov): head for the goal along a line; when something
/// blocks the way, follow its boundary, keeping it on one side with the IR sensors, until the
/// robot is back on the line nearer the goal than where it met the boundary; then head for the
/// goal again along a new line from there. A boundary that disappears (another robot moving
/// away) ends the following; one followed too long is tried the other way round. A robot that
/// drives forward and does not move (GPS) is pressed against something its rays miss: it backs
/// away, turning from the boundary, and goes on. The state is plain data with its deadlines
/// (`docs/style.md` 3).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Navigator {
    goal: Option<[f64; 2]>,
    nav: Option<Nav>,
    /// Where the robot was last tick, and how far its wheels should have carried it since.
    last: Option<([f64; 2], f64)>,
    stalled: u32,
    /// Backing away from a stall until this tick, turning this way (+1 left).
    back: Option<(u64, f64)>,
}

/// Signed distance from `p` to the line from `a` to `b` (positive to its left; the distance
/// to `b` if they coincide).
fn line_offset(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if len < 1e-9 {
        return distance(p, b);
    }
    (dx * (p[1] - a[1]) - dy * (p[0] - a[0])) / len
}

impl Navigator {
    pub fn step(&mut self, s: &Sensors, goal: [f64; 2], drive: &Drive) -> [f64; 2] {
        if self.goal != Some(goal) {
            *self = Navigator { goal: Some(goal), ..Navigator::default() };
        }
        let pos = s.gps_m;
        // Stalled: the wheels drove forward and the robot did not move.
        if let Some((was, expected)) = self.last
            && expected > 1e-6
        {
            self.stalled = if distance(was, pos) < STALL_SHARE * expected { self.stalled + 1 } else { 0 };
        }
        if self.stalled >= STALL_TICKS && self.back.is_none() {
            self.stalled = 0;
            let turn = match self.nav {
                Some(Nav::Follow { side, .. }) => -side,
                _ => {
                    // Unseen ahead: follow it from here, on the side the rays see more of.
                    let p = &s.proximity_m;
                    let side = if p[5].min(p[6]).min(p[7]) < p[0].min(p[1]).min(p[2]) { 1.0 } else { -1.0 };
                    let from = match self.nav {
                        Some(Nav::Seek { from }) => from,
                        _ => pos,
                    };
                    let offset = line_offset(pos, from, goal);
                    self.nav =
                        Some(Nav::Follow { side, hit_m: distance(pos, goal), from, since: s.tick, lost: 0, offset });
                    -side
                }
            };
            self.back = Some((s.tick + BACK_TICKS, turn));
        }
        let wheels = match self.back {
            Some((until, turn)) if s.tick < until => {
                let w = 0.5 * drive.cruise_rad_s;
                [-w - w * turn, -w + w * turn]
            }
            _ => {
                self.back = None;
                self.drive(s, goal, drive)
            }
        };
        let forward = drive.wheel_radius_m * (wheels[0] + wheels[1]) / 2.0 * drive.period_s;
        self.last = Some((pos, forward.max(0.0)));
        wheels
    }

    fn drive(&mut self, s: &Sensors, goal: [f64; 2], drive: &Drive) -> [f64; 2] {
        let pos = s.gps_m;
        let p = &s.proximity_m;
        let nav = *self.nav.get_or_insert(Nav::Seek { from: pos });
        match nav {
            Nav::Seek { from } => {
                // Face the goal first (turning on the spot is always possible); only then is
                // what the front rays see in the way.
                let err = Drive::bearing(s, goal);
                if err.abs() > 0.5 {
                    return drive.turn_by(err);
                }
                let right = p[0].min(p[1]);
                let left = p[7].min(p[6]);
                if right.min(left) < BLOCKED_M {
                    // Turn away from the nearer side: the boundary stays on that side.
                    let side = if right <= left { -1.0 } else { 1.0 };
                    let offset = line_offset(pos, from, goal);
                    self.nav =
                        Some(Nav::Follow { side, hit_m: distance(pos, goal), from, since: s.tick, lost: 0, offset });
                    return self.follow(s, side, drive);
                }
                let k = 0.8 * err;
                [drive.cruise_rad_s * (1.0 - k), drive.cruise_rad_s * (1.0 + k)]
            }
            Nav::Follow { side, hit_m, from, since, lost, offset } => {
                let d = distance(pos, goal);
                // Bug2's leave rule: back on the line (or across it since the last tick), nearer
                // than the hit point, the way to the goal turning away from the boundary and
                // clear ahead.
                let now = line_offset(pos, from, goal);
                let on_line = now.abs() < ON_LINE_M || now.signum() != offset.signum();
                let err = Drive::bearing(s, goal);
                let clear = p[0].min(p[7]) >= BLOCKED_M;
                if on_line && d < hit_m - PROGRESS_M && err * side <= 0.0 && clear {
                    self.nav = Some(Nav::Seek { from: pos });
                    return self.drive(s, goal, drive);
                }
                let sees = |k: usize| p[k] < drive.sensor_range_m - 1e-9;
                let touching = if side > 0.0 { sees(4) || sees(5) || sees(6) } else { sees(1) || sees(2) || sees(3) }
                    || sees(0)
                    || sees(7);
                let lost = if touching { 0 } else { lost + 1 };
                if lost > LOST_TICKS {
                    self.nav = Some(Nav::Seek { from: pos });
                    return self.drive(s, goal, drive);
                }
                if s.tick.saturating_sub(since) > FOLLOW_TICKS {
                    // Round the other way, as if the boundary had just been met here.
                    self.nav =
                        Some(Nav::Follow { side: -side, hit_m: d, from: pos, since: s.tick, lost: 0, offset: 0.0 });
                    return self.follow(s, -side, drive);
                }
                self.nav = Some(Nav::Follow { side, hit_m, from, since, lost, offset: now });
                self.follow(s, side, drive)
            }
        }
    }

    /// Keep a boundary on `side` at about [`KEEP_M`]: turn away on the spot when blocked ahead,
    /// bend away when too close, bend towards it when too far (and round its corners when it
    /// falls behind), else straight on.
    fn follow(&self, s: &Sensors, side: f64, drive: &Drive) -> [f64; 2] {
        let p = &s.proximity_m;
        let w = drive.cruise_rad_s;
        // Sensors on the followed side: the diagonal and the side.
        let (diag, beside) = if side > 0.0 { (p[6], p[5]) } else { (p[1], p[2]) };
        let front = p[0].min(p[7]);
        // Wheels bending towards the boundary (k > 0) or away from it (k < 0): the wheel on
        // the inside of the bend slows to (1 - 2|k|) of cruise.
        let bend = |k: f64| {
            let slow = w * (1.0 - 2.0 * k.abs());
            if (side > 0.0) == (k > 0.0) { [slow, w] } else { [w, slow] }
        };
        if front < BLOCKED_M || diag < 0.7 * KEEP_M {
            // Blocked: turn away from the boundary on the spot.
            return if side > 0.0 { [w, -w] } else { [-w, w] };
        }
        let near = beside.min(diag * std::f64::consts::FRAC_1_SQRT_2);
        if near < 0.8 * KEEP_M {
            bend(-0.2)
        } else if near > 1.6 * KEEP_M {
            // Too far, or the boundary fell behind (a corner): bend round towards it.
            bend(0.35)
        } else {
            [w, w]
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::geometry::Vec2;
    use crate::scenario::{Method, Scenario};
    use crate::world::{Action, Delivery, World};

    /// The paper scenarios' arena: two north-south walls and an east-west one, with `n` robots.
    fn walled(n: usize) -> Arc<Scenario> {
        let text = format!(
            r#"
[framework]
seed = 1
[arena]
width_m = 3.0
height_m = 3.0
[[obstacles]]
center_m = [1.0, 1.5]
size_m = [0.05, 0.6]
[[obstacles]]
center_m = [2.0, 1.5]
size_m = [0.05, 0.6]
[[obstacles]]
center_m = [1.5, 1.05]
size_m = [0.5, 0.05]
[workers]
count = {n}
"#
        );
        Arc::new(Scenario::from_toml(&text, "walled.toml").expect("valid"))
    }

    fn drive_of(sc: &Scenario) -> Drive {
        Drive {
            wheel_radius_m: sc.robot.wheel_radius_m,
            axle_m: sc.robot.axle_m,
            period_s: sc.framework.control_period_s,
            cruise_rad_s: 0.1 / sc.robot.wheel_radius_m,
            sensor_range_m: sc.robot.proximity_range_m,
        }
    }

    /// Ticks robot 0 takes from `start` (heading `heading`) to within 5 cm of `goal`, if it
    /// gets there within `max` ticks.
    fn ticks_to(start: [f64; 2], heading: f64, goal: [f64; 2], max: u64) -> Option<u64> {
        let sc = walled(1);
        let mut world = World::new(Arc::clone(&sc), Method::STATIC);
        world.place(0, Vec2::new(start[0], start[1]), heading);
        let drive = drive_of(&sc);
        let mut nav = Navigator::default();
        let (mut sensors, mut delivery) = (Vec::new(), Delivery::default());
        for t in 0..max {
            world.sense_all(&mut sensors);
            if distance(sensors[0].gps_m, goal) < 0.05 {
                return Some(t);
            }
            let wheels = nav.step(&sensors[0], goal, &drive);
            world.step(&[Action { wheels_rad_s: wheels, ..Action::default() }], &mut delivery);
        }
        None
    }

    #[test]
    fn bug2_goes_round_the_walls_that_trapped_robots() {
        // Starts pinned against a wall's far side, goals straight behind it: the cases the
        // old turn-and-escape navigation never got out of (the nest on the west wall, a spot
        // behind a wall).
        let cases = [
            ([1.07, 1.5], std::f64::consts::PI, [0.2, 1.5]),
            ([2.07, 1.5], std::f64::consts::PI, [0.2, 1.5]),
            ([2.07, 1.45], std::f64::consts::PI, [1.5, 1.5]),
            ([0.93, 1.5], 0.0, [2.6, 1.5]),
            ([1.5, 1.12], -std::f64::consts::FRAC_PI_2, [1.5, 0.45]),
            ([1.5, 0.98], std::f64::consts::FRAC_PI_2, [1.5, 2.5]),
            ([1.63, 1.13], 2.5, [0.2, 1.5]),
            ([1.5, 1.5], 0.0, [2.45, 0.6]),
        ];
        for (start, heading, goal) in cases {
            // Straight-line ticks x 3 plus a minute: the deadline of PAPER W7 in the scenarios.
            let budget = (3.0 * distance(start, goal) / (0.1 * 0.256) + 60.0 / 0.256) as u64;
            let took = ticks_to(start, heading, goal, budget);
            assert!(took.is_some(), "from {start:?} to {goal:?}: not there in {budget} ticks");
        }
    }

    #[test]
    fn bug2_reaches_the_nest_and_every_spot_from_everywhere_in_the_paper_arena() {
        // Starts on a 25 cm lattice over the whole arena (clear of the walls), each heading a
        // different way; goals: the nest on the west wall and the six spots' centres.
        let goals = [[0.2, 1.5], [0.55, 0.55], [1.55, 0.45], [2.45, 0.6], [0.6, 2.45], [1.5, 2.5], [2.4, 2.4]];
        let sc = walled(1);
        let (mut tried, mut missed) = (0, Vec::new());
        for i in 0..11 {
            for j in 0..11 {
                let start = [0.25 + 0.25 * f64::from(i), 0.25 + 0.25 * f64::from(j)];
                if sc.obstacles.iter().any(|o| o.overlaps_disc(Vec2::new(start[0], start[1]), 0.06)) {
                    continue;
                }
                for (k, goal) in goals.iter().enumerate() {
                    let heading = f64::from(i * 7 + j * 3 + k as i32) * 0.7;
                    let budget = (3.0 * distance(start, *goal) / (0.1 * 0.256) + 60.0 / 0.256) as u64;
                    tried += 1;
                    if ticks_to(start, heading, *goal, budget).is_none() {
                        missed.push((start, *goal));
                    }
                }
            }
        }
        assert!(tried > 700, "{tried} trips");
        assert!(missed.is_empty(), "{} of {tried} trips missed their deadline: {missed:?}", missed.len());
    }

    #[test]
    fn a_stalled_robot_backs_away_turning_from_what_it_pressed_on_then_follows_it() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        let w = 0.5 * drive.cruise_rad_s;
        let mut nav = Navigator::default();
        // Pressed against something only its left-front rays see a little of; the GPS says it
        // does not move while its wheels drive forward.
        let mut prox = [0.06; 8];
        prox[6] = 0.04;
        let s = |tick| Sensors {
            tick,
            proximity_m: prox,
            ground: None,
            gps_m: [1.0, 1.0],
            compass_rad: 0.0,
            energy_ticks: 1e9,
        };
        let goal = [2.0, 1.0];
        let first = nav.step(&s(0), goal, &drive);
        assert!(first[0] > 0.0 && first[1] > 0.0, "heads for the goal: {first:?}");
        let from = match nav.nav {
            Some(Nav::Seek { from }) => from,
            other => panic!("{other:?}"),
        };
        nav.step(&s(1), goal, &drive);
        let backing = nav.step(&s(2), goal, &drive);
        // Two stalled ticks: back away for BACK_TICKS ticks, turning right (away from the left).
        // turn = -1: [-w - w * turn, -w + w * turn].
        assert_eq!(backing, [0.0, -2.0 * w], "backs up turning right");
        assert!(
            matches!(nav.nav, Some(Nav::Follow { side, from: f, .. }) if side == 1.0 && f == from),
            "{:?}",
            nav.nav
        );
        for t in 3..2 + BACK_TICKS {
            assert_eq!(nav.step(&s(t), goal, &drive), backing, "tick {t}");
        }
        assert_ne!(nav.step(&s(2 + BACK_TICKS), goal, &drive), backing, "then follows the boundary");
    }

    #[test]
    fn a_robot_stalled_while_following_backs_away_from_the_boundary_it_follows() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        let w = 0.5 * drive.cruise_rad_s;
        let goal = [2.9, 2.9];
        // Following with the boundary at its distance (on the left, side +1; on the right, -1),
        // wheels forward, not moving: it backs up turning away from that side.
        for (side, k, backing) in [(1.0, 5, [0.0, -2.0 * w]), (-1.0, 2, [-2.0 * w, 0.0])] {
            let mut nav = Navigator {
                goal: Some(goal),
                nav: Some(Nav::Follow { side, hit_m: 5.0, from: [0.0, 0.0], since: 0, lost: 0, offset: 1.0 }),
                ..Navigator::default()
            };
            let mut p = [0.06; 8];
            p[k] = KEEP_M;
            let s = |t| sensed(t, [1.0, 2.0], 3.0, p);
            let ahead = nav.step(&s(1), goal, &drive);
            assert!(ahead[0] > 0.0 && ahead[1] > 0.0, "side {side}: follows on, {ahead:?}");
            nav.step(&s(2), goal, &drive);
            assert_eq!(nav.step(&s(3), goal, &drive), backing, "side {side}");
        }
    }

    #[test]
    fn a_robot_stalled_by_something_no_ray_sees_follows_it_on_its_right() {
        // Nothing seen on either side (every ray at its range): the tie goes to the right
        // (side -1), so it backs away turning left (turn = +1).
        let sc = walled(1);
        let drive = drive_of(&sc);
        let w = 0.5 * drive.cruise_rad_s;
        let clear = [drive.sensor_range_m; 8];
        let mut nav = Navigator::default();
        let goal = [2.0, 1.0];
        for t in 0..2 {
            nav.step(&sensed(t, [1.0, 1.0], 0.0, clear), goal, &drive);
        }
        let backing = nav.step(&sensed(2, [1.0, 1.0], 0.0, clear), goal, &drive);
        assert_eq!(backing, [-2.0 * w, 0.0], "backs up turning left");
        assert!(matches!(nav.nav, Some(Nav::Follow { side, .. }) if side == -1.0), "{:?}", nav.nav);
    }

    fn sensed(tick: u64, pos: [f64; 2], heading: f64, prox: [f64; 8]) -> Sensors {
        Sensors { tick, proximity_m: prox, ground: None, gps_m: pos, compass_rad: heading, energy_ticks: 1e9 }
    }

    #[test]
    fn the_boundary_is_kept_at_its_distance_on_either_side() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        let w = drive.cruise_rad_s;
        let nav = Navigator::default();
        // (prox of the side sensor, of the diagonal) → wheels, boundary on the left (+1).
        let with = |side: f64, beside: f64, diag: f64, front: f64| {
            let mut p = [0.06; 8];
            let (b, d) = if side > 0.0 { (5, 6) } else { (2, 1) };
            p[b] = beside;
            p[d] = diag;
            p[0] = front;
            p[7] = front;
            let x = nav.follow(&sensed(0, [1.0, 1.0], 0.0, p), side, &drive);
            // Rounded: 1 - 2 x 0.35 is not exactly 0.3 in floating point.
            x.map(|v| (v / w * 1e9).round() / 1e9)
        };
        let w = 1.0;
        // In the band (0.8-1.6 x KEEP, the diagonal counted at 1/√2): straight on.
        assert_eq!(with(1.0, KEEP_M, 0.06, 0.06), [w, w]);
        assert_eq!(with(1.0, 0.06, KEEP_M * std::f64::consts::SQRT_2, 0.06), [w, w], "the diagonal at 45°");
        // Too close: bend away (right for a boundary on the left), the inner wheel at 0.6.
        assert_eq!(with(1.0, 0.7 * KEEP_M, 0.06, 0.06), [w, 0.6 * w]);
        assert_eq!(with(-1.0, 0.7 * KEEP_M, 0.06, 0.06), [0.6 * w, w]);
        // Too far, or lost round a corner: bend towards it, the inner wheel at 0.3.
        assert_eq!(with(1.0, 1.7 * KEEP_M, 0.06, 0.06), [0.3 * w, w]);
        assert_eq!(with(-1.0, 0.06, 0.06, 0.06), [w, 0.3 * w]);
        // Blocked ahead, or the diagonal very close: turn away on the spot.
        assert_eq!(with(1.0, KEEP_M, 0.06, 0.5 * BLOCKED_M), [w, -w]);
        assert_eq!(with(-1.0, KEEP_M, 0.06, 0.5 * BLOCKED_M), [-w, w]);
        assert_eq!(with(1.0, KEEP_M, 0.6 * KEEP_M, 0.06), [w, -w]);
        // The edges of the bands.
        assert_eq!(with(1.0, 0.8 * KEEP_M, 0.06, 0.06), [w, w], "at 0.8 x KEEP: not too close");
        assert_eq!(with(1.0, 1.6 * KEEP_M, 0.06, 0.06), [w, w], "at 1.6 x KEEP: not too far");
        assert_eq!(with(1.0, KEEP_M, 0.06, BLOCKED_M), [w, w], "at BLOCKED: not blocked");
        assert_ne!(with(1.0, KEEP_M, 0.7 * KEEP_M, 0.06), [w, -w], "the diagonal at 0.7 x KEEP: not blocked");
    }

    #[test]
    fn following_ends_when_the_boundary_is_gone_and_turns_round_when_it_lasts_too_long() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        let goal = [2.9, 2.9];
        let start = |side: f64| Navigator {
            goal: Some(goal),
            nav: Some(Nav::Follow { side, hit_m: 5.0, from: [0.0, 0.0], since: 0, lost: 0, offset: 1.0 }),
            ..Navigator::default()
        };
        // Nothing seen for LOST_TICKS ticks: still following; one more: seeking again.
        let mut nav = start(1.0);
        let clear = [0.06; 8];
        for t in 1..=LOST_TICKS as u64 {
            nav.step(&sensed(t, [1.0, 2.0 + 0.01 * t as f64], 3.0, clear), goal, &drive);
            assert!(matches!(nav.nav, Some(Nav::Follow { .. })), "tick {t}");
        }
        nav.step(&sensed(LOST_TICKS as u64 + 1, [1.0, 2.3], 3.0, clear), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Seek { .. })), "{:?}", nav.nav);
        // A boundary on the followed side keeps it following, and so does one seen by either
        // front ray alone; one only on the other side does not.
        for (side, k, keeps) in [
            (1.0, 0, true),
            (-1.0, 7, true),
            (1.0, 5, true),
            (1.0, 4, true),
            (1.0, 6, true),
            (-1.0, 2, true),
            (-1.0, 3, true),
            (-1.0, 1, true),
            (1.0, 2, false),
            (-1.0, 5, false),
        ] {
            let mut nav = start(side);
            let mut p = [0.06; 8];
            p[k] = 0.04;
            for t in 1..=LOST_TICKS as u64 + 1 {
                nav.step(&sensed(t, [1.0, 2.0 + 0.01 * t as f64], 3.0, p), goal, &drive);
            }
            let following = matches!(nav.nav, Some(Nav::Follow { .. }));
            assert_eq!(following, keeps, "side {side}, sensor {k}");
        }
        // Followed for FOLLOW_TICKS ticks: the same way round; one more: the other way.
        let mut nav = start(1.0);
        let mut p = [0.06; 8];
        p[5] = KEEP_M;
        for t in 1..=FOLLOW_TICKS {
            nav.step(&sensed(t, [1.0, 2.0 + 0.001 * t as f64], 3.0, p), goal, &drive);
        }
        assert!(matches!(nav.nav, Some(Nav::Follow { side, .. }) if side == 1.0), "{:?}", nav.nav);
        let turning_round = sensed(FOLLOW_TICKS + 1, [1.0, 2.3], 3.0, p);
        let w = nav.step(&turning_round, goal, &drive);
        assert!(
            matches!(nav.nav, Some(Nav::Follow { side, since, .. }) if side == -1.0 && since == FOLLOW_TICKS + 1),
            "{:?}",
            nav.nav
        );
        // ... and that tick's wheels already follow the other way (here they differ: nothing is
        // seen on the new side, so it bends round towards where the boundary should be).
        assert_eq!(w, Navigator::default().follow(&turning_round, -1.0, &drive));
        assert_ne!(w, Navigator::default().follow(&turning_round, 1.0, &drive));
    }

    #[test]
    fn following_leaves_where_it_crosses_the_line_nearer_the_goal() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        // The line from (0, 1) to the goal (3, 1); met at 2 m from the goal; boundary on the
        // right (-1), the robot heading a little right of the goal (so the goal is to its left,
        // away from the boundary).
        let goal = [3.0, 1.0];
        let follow = |offset: f64| Navigator {
            goal: Some(goal),
            nav: Some(Nav::Follow { side: -1.0, hit_m: 2.0, from: [0.0, 1.0], since: 0, lost: 0, offset }),
            ..Navigator::default()
        };
        let mut right = [0.06; 8];
        right[2] = KEEP_M;
        // 5 cm above the line, having been above: no crossing, stays.
        let mut nav = follow(0.06);
        nav.step(&sensed(1, [1.5, 1.05], -0.3, right), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Follow { .. })), "{:?}", nav.nav);
        // 5 cm below it, having been above: it crossed between two ticks: leaves.
        let mut nav = follow(0.06);
        nav.step(&sensed(1, [1.5, 0.95], -0.3, right), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Seek { from }) if from == [1.5, 0.95]), "{:?}", nav.nav);
        // On the line (within ON_LINE_M) but not nearer than where it met the boundary: stays.
        let mut nav = follow(0.01);
        nav.step(&sensed(1, [0.99, 1.01], 0.0, right), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Follow { .. })), "{:?}", nav.nav);
        // On the line and nearer, but by less than PROGRESS_M: stays.
        let mut nav = follow(0.01);
        nav.step(&sensed(1, [1.0 + 0.5 * PROGRESS_M, 1.01], -0.1, right), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Follow { .. })), "{:?}", nav.nav);
        // On the line and nearer: leaves.
        let mut nav = follow(0.01);
        nav.step(&sensed(1, [1.5, 1.01], -0.1, right), goal, &drive);
        assert!(matches!(nav.nav, Some(Nav::Seek { .. })), "{:?}", nav.nav);
    }

    #[test]
    fn seeking_meets_a_boundary_where_a_front_ray_reads_less_than_blocked() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        for (k, reading, follows) in [
            (0, 0.5 * BLOCKED_M, true),
            (1, 0.5 * BLOCKED_M, true),
            (6, 0.9 * BLOCKED_M, true),
            (7, 1.5 * BLOCKED_M, false),
        ] {
            let mut p = [drive.sensor_range_m; 8];
            p[k] = reading;
            let mut nav = Navigator::default();
            nav.step(&sensed(0, [1.0, 1.0], 0.0, p), [2.0, 1.0], &drive);
            assert_eq!(matches!(nav.nav, Some(Nav::Follow { .. })), follows, "ps{k} at {reading}: {:?}", nav.nav);
        }
    }

    #[test]
    fn a_boundary_met_seeking_is_kept_on_the_side_it_was_seen_on() {
        // Seen by the right front rays: followed with the boundary on the right (side -1),
        // by the left ones: on the left; and the first wheels of each are mirror images.
        let sc = walled(1);
        let drive = drive_of(&sc);
        let meet = |k: usize| {
            let mut p = [drive.sensor_range_m; 8];
            p[k] = 0.5 * BLOCKED_M;
            let mut nav = Navigator::default();
            let w = nav.step(&sensed(0, [1.0, 1.0], 0.0, p), [2.0, 1.0], &drive);
            let Some(Nav::Follow { side, .. }) = nav.nav else { panic!("ps{k}: {:?}", nav.nav) };
            (side, w)
        };
        let ((right, wr), (left, wl)) = (meet(0), meet(7));
        assert_eq!((right, left), (-1.0, 1.0));
        assert_eq!(wr, [wl[1], wl[0]], "mirror images");
        assert_ne!(wr[0], wr[1], "turning, not straight on");
    }

    #[test]
    fn seeking_steers_in_proportion_to_the_goals_bearing() {
        // Within half a radian of the goal it drives on, the wheels 0.8 x the bearing apart
        // (as a share of cruise): a goal 0.3 rad to the left speeds up the right wheel.
        let sc = walled(1);
        let drive = drive_of(&sc);
        let clear = [drive.sensor_range_m; 8];
        for err in [0.3f64, -0.3, 0.45] {
            let goal = [1.0 + err.cos(), 1.0 + err.sin()];
            let mut nav = Navigator::default();
            let w = nav.step(&sensed(0, [1.0, 1.0], 0.0, clear), goal, &drive);
            let c = drive.cruise_rad_s;
            let want = [c * (1.0 - 0.8 * err), c * (1.0 + 0.8 * err)];
            assert!(
                (w[0] - want[0]).abs() < 1e-9 && (w[1] - want[1]).abs() < 1e-9,
                "bearing {err}: {w:?}, want {want:?}"
            );
        }
    }

    #[test]
    fn a_stall_met_seeking_follows_on_the_line_from_where_the_seek_began() {
        // Seeking from (1.0, 1.0), it gets to (1.2, 1.0) and stays there, wheels turning: the
        // boundary it follows then is left on Bug2's line from the seek's start, not from here.
        let sc = walled(1);
        let drive = drive_of(&sc);
        let clear = [drive.sensor_range_m; 8];
        let goal = [2.0, 1.0];
        let mut nav = Navigator::default();
        nav.step(&sensed(0, [1.0, 1.0], 0.0, clear), goal, &drive);
        for t in 1..=STALL_TICKS as u64 + 1 {
            nav.step(&sensed(t, [1.2, 1.0], 0.0, clear), goal, &drive);
        }
        assert!(matches!(nav.nav, Some(Nav::Follow { from, .. }) if from == [1.0, 1.0]), "{:?}", nav.nav);
    }

    #[test]
    fn a_goal_behind_is_faced_on_the_spot_before_driving() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        let clear = [drive.sensor_range_m; 8];
        // The goal straight behind, then a little to the left: turns on the spot; ahead: drives.
        for (heading, turns) in [(std::f64::consts::PI, true), (-0.6, true), (-0.4, false), (0.0, false)] {
            let mut nav = Navigator::default();
            let w = nav.step(&sensed(0, [1.0, 1.0], heading, clear), [2.0, 1.0], &drive);
            assert_eq!(w[0] + w[1] == 0.0, turns, "heading {heading}: {w:?}");
        }
    }

    #[test]
    fn a_robot_that_moves_more_than_a_share_of_its_wheels_distance_is_not_stalled() {
        // Each tick the robot covers 40 % of what its wheels drove (above STALL_SHARE): it never
        // backs off; at 20 % it does.
        let sc = walled(1);
        let drive = drive_of(&sc);
        let clear = [drive.sensor_range_m; 8];
        for (share, backs) in [(0.4, false), (0.2, true)] {
            let mut nav = Navigator::default();
            let mut x = 0.5;
            let mut backed = false;
            for t in 0..10 {
                let w = nav.step(&sensed(t, [x, 1.0], 0.0, clear), [2.5, 1.0], &drive);
                backed |= w[0] + w[1] < 0.0;
                let wheels_m = drive.wheel_radius_m * (w[0] + w[1]) / 2.0 * drive.period_s;
                x += share * wheels_m.max(0.0);
            }
            assert_eq!(backed, backs, "moving {share} of the wheels' distance");
        }
    }

    #[test]
    fn drive_fractions_and_turns() {
        let sc = walled(1);
        let drive = drive_of(&sc);
        assert_eq!(drive.forward_at(0.5), [drive.cruise_rad_s * 0.5; 2]);
        assert_eq!(drive.forward_at(-0.25), [drive.cruise_rad_s * -0.25; 2]);
        assert_eq!(drive.forward(), [drive.cruise_rad_s; 2]);
        let t = drive.turn_by(0.01);
        assert!(t[0] < 0.0 && t[1] > 0.0 && (t[1] + t[0]).abs() < 1e-12, "on the spot, to the left: {t:?}");
    }

    #[test]
    fn bug2_goes_straight_when_nothing_is_in_the_way() {
        let took = ticks_to([0.5, 0.5], 0.0, [2.5, 0.5], 400).expect("gets there");
        // 2 m at 0.1 m/s and 0.256 s a tick is 78 ticks straight.
        assert!(took < 90, "{took} ticks for 2 m in the open");
    }

    #[test]
    fn line_offset_is_the_signed_distance_to_the_line() {
        assert!((line_offset([1.0, 1.0], [0.0, 0.0], [2.0, 0.0]) - 1.0).abs() < 1e-12, "left is positive");
        assert!((line_offset([1.0, -0.5], [0.0, 0.0], [2.0, 0.0]) + 0.5).abs() < 1e-12);
        assert!(line_offset([5.0, 0.0], [0.0, 0.0], [2.0, 0.0]).abs() < 1e-12, "the line, not the segment");
        assert!((line_offset([1.0, 1.0], [2.0, 2.0], [2.0, 2.0]) - 2f64.sqrt()).abs() < 1e-12);
        // A slanted line, 5 m long (3, 4): 3 m to its left, 5 m to its right.
        assert!((line_offset([0.0, 5.0], [0.0, 0.0], [3.0, 4.0]) - 3.0).abs() < 1e-12);
        assert!((line_offset([4.0, -3.0], [0.0, 0.0], [3.0, 4.0]) + 5.0).abs() < 1e-12);
    }
}
