//! How a blind robot measures a spot it has just found (PAPER M2, PAPER E3).
//!
//! Spots are axis-aligned rectangles (squares in the paper) and the robot has GPS, a compass and
//! a ground color sensor under its centre. It crosses the spot four times — east, west, north,
//! south — and finds each edge where the color stops. An edge is first noticed at cruise speed
//! (a step of a few centimetres), then refined by backing up at a quarter of the speed until the
//! color is under the sensor again; the edge is the midpoint of the last two samples, within a
//! few millimetres. Centre = middle of the edges, area = width x height, capacity = area /
//! 300 cm^2 (PAPER E2). A crossing blocked by another robot, or one that takes too long, gives
//! up; the robot then goes on foraging as if it had not seen the spot.

use serde::{Deserialize, Serialize};

use crate::geometry::wrap_angle;
use crate::scenario::{Color, capacity_of_area};
use crate::world::Sensors;

use super::nav::Drive;
use super::walk::AVOID_DISTANCE_M;

/// East, west, north, south.
const LEG_HEADINGS: [f64; 4] = [0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2];
const REFINE_FRACTION: f64 = 0.25;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Phase {
    Turning,
    Driving,
    /// Backing up slowly to the edge; `prev` is the last position sampled outside.
    Refining {
        prev: [f64; 2],
    },
}

/// The estimate a finished survey yields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub center: [f64; 2],
    pub area_m2: f64,
    pub capacity: u16,
}

/// What the survey wants this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SurveyStep {
    Drive([f64; 2]),
    Done(Estimate),
    Failed,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Survey {
    pub color: Color,
    leg: usize,
    phase: Phase,
    /// x max, x min, y max, y min.
    edges: [f64; 4],
    deadline: u64,
    blocked: u32,
}

impl Survey {
    /// A survey begun at `tick`, given up after `max_ticks` (`workers.survey_max_ticks`).
    pub fn start(color: Color, tick: u64, max_ticks: u64) -> Self {
        Survey {
            color,
            leg: 0,
            phase: Phase::Turning,
            edges: [0.0; 4],
            deadline: tick.saturating_add(max_ticks),
            blocked: 0,
        }
    }

    pub fn step(&mut self, s: &Sensors, drive: &Drive) -> SurveyStep {
        if s.tick >= self.deadline {
            return SurveyStep::Failed;
        }
        let inside = s.ground == Some(self.color);
        let heading = LEG_HEADINGS[self.leg];
        let axis = self.leg / 2; // 0: x, 1: y
        match self.phase {
            Phase::Turning => {
                let err = wrap_angle(heading - s.compass_rad);
                if err.abs() > 1e-3 {
                    return SurveyStep::Drive(drive.turn_by(err));
                }
                self.phase = Phase::Driving;
                self.step(s, drive)
            }
            Phase::Driving => {
                if inside {
                    let front = s.proximity_m[0].min(s.proximity_m[7]);
                    if front < AVOID_DISTANCE_M {
                        self.blocked += 1;
                        if self.blocked > 3 {
                            return SurveyStep::Failed;
                        }
                        return SurveyStep::Drive([0.0; 2]);
                    }
                    return SurveyStep::Drive(drive.forward());
                }
                self.phase = Phase::Refining { prev: s.gps_m };
                SurveyStep::Drive(drive.forward_at(-REFINE_FRACTION))
            }
            Phase::Refining { prev } => {
                if !inside {
                    self.phase = Phase::Refining { prev: s.gps_m };
                    return SurveyStep::Drive(drive.forward_at(-REFINE_FRACTION));
                }
                self.edges[self.leg] = (prev[axis] + s.gps_m[axis]) / 2.0;
                self.leg += 1;
                if self.leg == 4 {
                    let [x_max, x_min, y_max, y_min] = self.edges;
                    let area_m2 = (x_max - x_min).max(0.0) * (y_max - y_min).max(0.0);
                    return SurveyStep::Done(Estimate {
                        center: [(x_max + x_min) / 2.0, (y_max + y_min) / 2.0],
                        area_m2,
                        capacity: capacity_of_area(area_m2),
                    });
                }
                self.phase = Phase::Turning;
                self.blocked = 0;
                self.step(s, drive)
            }
        }
    }
}
