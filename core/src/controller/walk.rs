//! Random walk with obstacle avoidance (PAPER W2), the forager's way of moving.
//!
//! A state with a deadline, never a wait (`docs/style.md` 3): go straight for a random number of
//! ticks, then turn on the spot by a random amount; whenever a front IR sensor sees something
//! close, turn away from it until the way ahead is clear.

use serde::{Deserialize, Serialize};

use crate::rng::Rng;
use crate::world::Sensors;

/// Distance from the body's edge under which a front sensor triggers avoidance.
pub const AVOID_DISTANCE_M: f64 = 0.035;
/// Straight legs last this many ticks, uniformly.
const LEG_TICKS: (u64, u64) = (6, 30);
/// Random turns last this many ticks, uniformly.
const TURN_TICKS: (u64, u64) = (1, 4);

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Leg {
    Straight {
        until: u64,
    },
    /// `sign` +1 turns left (counter-clockwise), -1 right.
    Turn {
        until: u64,
        sign: f64,
    },
    /// Turning away from something seen ahead; ends once the front is clear.
    Avoid {
        sign: f64,
    },
}

/// The walker of PAPER W2: one per robot, with the robot's own random stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RandomWalk {
    leg: Leg,
    wheel_rad_s: f64,
}

impl RandomWalk {
    /// `wheel_rad_s` is the cruise wheel speed (speed / wheel radius).
    pub fn new(wheel_rad_s: f64) -> Self {
        Self { leg: Leg::Straight { until: 0 }, wheel_rad_s }
    }

    /// Wheel speeds for this tick.
    pub fn step(&mut self, s: &Sensors, rng: &mut Rng) -> [f64; 2] {
        let w = self.wheel_rad_s;
        if let Some(sign) = avoidance(s) {
            if !matches!(self.leg, Leg::Avoid { .. }) {
                self.leg = Leg::Avoid { sign };
            }
        } else if matches!(self.leg, Leg::Avoid { .. }) {
            self.leg = Leg::Straight { until: s.tick + between(rng, LEG_TICKS) };
        }
        match self.leg {
            Leg::Avoid { sign } | Leg::Turn { sign, .. } if !self.expired(s.tick) => [-sign * w, sign * w],
            Leg::Straight { .. } if !self.expired(s.tick) => [w, w],
            Leg::Straight { .. } => {
                let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
                self.leg = Leg::Turn { until: s.tick + between(rng, TURN_TICKS), sign };
                [-sign * w, sign * w]
            }
            _ => {
                self.leg = Leg::Straight { until: s.tick + between(rng, LEG_TICKS) };
                [w, w]
            }
        }
    }

    fn expired(&self, tick: u64) -> bool {
        match self.leg {
            Leg::Straight { until } | Leg::Turn { until, .. } => tick >= until,
            Leg::Avoid { .. } => false,
        }
    }
}

fn between(rng: &mut Rng, (lo, hi): (u64, u64)) -> u64 {
    lo + rng.below(hi - lo + 1)
}

/// If something is close ahead, which way to turn: away from the nearer side (+1 left).
pub fn avoidance(s: &Sensors) -> Option<f64> {
    let p = &s.proximity_m;
    let right = p[0].min(p[1]);
    let left = p[7].min(p[6]);
    if right.min(left) >= AVOID_DISTANCE_M {
        return None;
    }
    Some(if right <= left { 1.0 } else { -1.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensors(tick: u64, prox: [f64; 8]) -> Sensors {
        Sensors { tick, proximity_m: prox, ground: None, gps_m: [1.0, 1.0], compass_rad: 0.0, energy_ticks: 100.0 }
    }

    #[test]
    fn w2_turns_away_from_an_obstacle_on_the_right() {
        let mut walk = RandomWalk::new(4.0);
        let mut rng = Rng::stream(1, 0, 0);
        let mut prox = [0.06; 8];
        prox[0] = 0.01;
        let w = walk.step(&sensors(0, prox), &mut rng);
        assert!(w[1] > 0.0 && w[0] < 0.0, "should turn left, got {w:?}");
        prox = [0.06; 8];
        prox[7] = 0.01;
        let mut walk = RandomWalk::new(4.0);
        let w = walk.step(&sensors(0, prox), &mut rng);
        assert!(w[0] > 0.0 && w[1] < 0.0, "should turn right, got {w:?}");
    }

    #[test]
    fn w2_legs_and_turns_last_their_ticks_at_the_cruise_speed() {
        let w = 4.0;
        let mut walk = RandomWalk::new(w);
        let mut rng = Rng::stream(5, 0, 0);
        // Every tick's wheels: straight at cruise, or turning on the spot at cruise.
        let wheels: Vec<[f64; 2]> = (0..3000).map(|t| walk.step(&sensors(t, [0.06; 8]), &mut rng)).collect();
        let mut runs: Vec<(bool, usize)> = Vec::new();
        for x in &wheels {
            assert!(*x == [w, w] || *x == [-w, w] || *x == [w, -w], "{x:?}");
            let straight = x[0] == x[1];
            match runs.last_mut() {
                Some((s, n)) if *s == straight => *n += 1,
                _ => runs.push((straight, 1)),
            }
        }
        // Legs of 6..=30 ticks, turns of 1..=4 (the first leg may be cut by the start).
        let legs: Vec<usize> = runs.iter().skip(1).filter(|r| r.0).map(|r| r.1).collect();
        let turns: Vec<usize> = runs.iter().skip(1).filter(|r| !r.0).map(|r| r.1).collect();
        assert!(legs.iter().all(|&n| (6..=31).contains(&n)), "{legs:?}");
        assert!(turns.iter().all(|&n| (1..=4).contains(&n)), "{turns:?}");
        assert!(legs.iter().any(|&n| n >= 28) && legs.iter().any(|&n| n <= 8), "the whole range of legs");
        // After an avoidance, a fresh leg of 6-30 ticks.
        let mut prox = [0.06; 8];
        prox[0] = 0.01;
        walk.step(&sensors(5000, prox), &mut rng);
        let after: Vec<[f64; 2]> = (5001..5040).map(|t| walk.step(&sensors(t, [0.06; 8]), &mut rng)).collect();
        let leg = after.iter().take_while(|x| x[0] == x[1]).count();
        assert!((6..=30).contains(&leg), "a leg of {leg} ticks after avoiding");
    }

    #[test]
    fn between_draws_its_whole_inclusive_range() {
        let mut rng = Rng::stream(9, 9, 9);
        let draws: std::collections::BTreeSet<u64> = (0..2000).map(|_| between(&mut rng, (6, 9))).collect();
        assert_eq!(draws.into_iter().collect::<Vec<_>>(), vec![6, 7, 8, 9]);
    }

    #[test]
    fn w2_walks_straight_and_turns_at_random() {
        let mut walk = RandomWalk::new(4.0);
        let mut rng = Rng::stream(2, 0, 0);
        let (mut straight, mut left, mut right) = (0, 0, 0);
        for t in 0..1000 {
            let w = walk.step(&sensors(t, [0.06; 8]), &mut rng);
            match w[0].total_cmp(&w[1]) {
                std::cmp::Ordering::Equal => straight += 1,
                std::cmp::Ordering::Less => left += 1,
                std::cmp::Ordering::Greater => right += 1,
            }
        }
        assert!(straight > 600 && left + right > 30, "straight {straight}, turning {left} + {right}");
        // Either way, about as often (a fair coin per turn).
        assert!(left > 10 && right > 10, "left {left}, right {right}");
    }
}
