//! # chapar-bus
//!
//! The only crate that names iceoryx2 (0.10). The world-server and the agents talk to the types
//! here, never to iceoryx2 ports, so that another transport (zenoh, across hosts) can be added
//! beside this one.
//!
//! # Layout
//! - [`frame`]: byte layouts of frames and actions, read in place, checked, never panicking.
//! - [`link`]: the run's services ([`RunEnv`]), the world's end ([`WorldLink`]) and an agent's
//!   end ([`AgentLink`]): handshake, lockstep, blocking waits, dead-node detection and cleanup.
//! - [`wake`]: the lockstep wake-up, one futex word the world bumps and one the agents count
//!   their answers into.
//! - [`bare`]: the run's ports with nothing of ours around them (`chapar bench`'s `ports` row).
//! - [`host_wire`]: the messages and keys between the world's machine and the hosts.
//! - [`hosts`]: a hosts file (`--hosts`): which machines lend agents, their credentials, and
//!   which agent runs where.
//! - [`process`]: dying with the launcher.
//! - [`agent`]: the public API of a controller written outside chapar (`agent::run`).
//! - [`behaviour`]: what an agent process does with its frames (its controller, or a test hook).

pub mod agent;
pub mod bare;
pub mod behaviour;
pub mod frame;
pub mod host_wire;
pub mod hosts;
pub mod link;
pub mod process;
pub mod wake;

pub use behaviour::Behaviour;
pub use link::{
    AgentEnd, AgentLink, BusError, Collected, Frame, FrameObserver, FrameTap, LinkTimes, RunEnv, StandIn, WorldLink,
    serve_agent,
};
