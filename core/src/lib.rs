//! # chapar-core
//!
//! Everything that decides, and nothing that talks: no I/O (but reading a scenario file), no
//! IPC, no global RNG, and the wall clock only where a run asks for real time (the runner's
//! [`runner::Late::Realtime`]) or stamps a detected failure. The binaries are thin shells around
//! this crate.
//!
//! # Layout
//! - [`scenario`]: serde scenario types, two-stage validation with field-precise errors.
//! - [`geometry`]: nalgebra types, rectangles, ray casts, the uniform neighbour grid.
//! - [`world`]: arena, bodies, kinematics, collisions, sensors, energy, faults; `World::step`.
//! - [`radio`]: the medium — who hears whom, loss, occlusion, counters.
//! - [`controller`]: the agents' controllers, `Agent::step(&Sensors, Inbox) -> Action`.
//! - [`table`]: the private message (PAPER M1, PAPER M2, PAPER M3): rows, merge, wire encoding.
//! - [`method`]: the task-allocation methods, one file each, and their registry.
//! - [`metrics`]: the paper's measures and ours, from world events; the result JSON.
//! - [`runner`]: the one tick loop of every runtime; [`runner::Simulation`] runs it in one
//!   process (reference for determinism, baseline for benchmarks).
//! - [`rng`]: the seeded per-entity random streams.
//! - [`view`]: what recordings and viewers show: the scene and a snapshot per tick.

pub mod controller;
pub mod crew;
pub mod geometry;
pub mod method;
pub mod metrics;
pub mod radio;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod table;
pub mod view;
pub mod world;

pub use scenario::{Method, Scenario, ScenarioError};
