//! A worker controller written outside chapar, as a user would write one (`docs/protocol.md`):
//! it wanders, turning away from whatever its proximity sensors see, and stops to work in the
//! first spot of its own colour it drives into. It knows nothing of tables or decisions: the
//! world still simulates it, routes its radio, and counts it in the run's measures.
//!
//! Name it in a scenario (`[workers] controller = "target/release/examples/wanderer"`, relative
//! to the scenario file) and `chapar run` starts it for every worker.

use std::process::ExitCode;

use chapar_core::world::{Action, Status};

fn main() -> ExitCode {
    // Who am I? The launcher says so in the environment; `run_as` hands it over.
    chapar_bus::agent::run_as(|me| {
        let color = me.color;
        let mut working = false;
        move |sensors, _inbox| {
            if !working && sensors.ground.is_some() && sensors.ground == color {
                working = true;
            }
            if working {
                return Action { status: Status::Working, color, ..Action::default() };
            }
            // Sensors ps0 (front right) to ps7 (front left): turn away from the nearer side when
            // something is close ahead (turning left is the left wheel back), else cruise.
            let p = sensors.proximity_m;
            let (right, left) = (p[0].min(p[1]), p[7].min(p[6]));
            let wheels = match right.min(left) < 0.03 {
                true if right <= left => [-2.0, 2.0],
                true => [2.0, -2.0],
                false => [4.0, 4.0],
            };
            Action { wheels_rad_s: wheels, status: Status::Foraging, color, ..Action::default() }
        }
    })
}
