//! # chapar-view
//!
//! What a researcher looks at before trusting numbers:
//! - [`record`]: runs as MCAP files (JSON channels with JSON Schema; Foxglove and Lichtblick open
//!   them), written on a thread of the world-server, and read back.
//! - [`control`]: the line protocol between `chapar` and its world-server (ready, pids, pace,
//!   live lines, the result).
//! - [`render`]: the arena at one tick as PNG, SVG or an animated GIF.
//!
//! The snapshots themselves are `chapar_core::view`: taken from the world's truth.

pub mod control;
pub mod record;
pub mod render;

pub use record::{Recording, Tap, TapOutputs};
