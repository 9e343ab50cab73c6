//! # skein-net
//!
//! The distributed runtime: every agent as its own process over Eclipse Zenoh, and the
//! software-in-the-loop world that flies their vehicles (docs/network.md).
//!
//! - [`agent_node`]: one agent process (`skein agent --scenario S --id I`): the unchanged
//!   [`skein_core::Agent`] state machine between a Zenoh session and the world's ticks;
//! - [`world_node`]: the world process (`skein world --scenario S`): the same
//!   [`skein_sim::Simulation`] as in-process over a [`world_node::RemoteFleet`];
//! - [`protocol`]: key expressions and payloads (postcard, versioned);
//! - [`config`]: Zenoh configuration with explicit endpoints and no scouting.
//!
//! The agents talk to each other only through their `out` keys, one bundle per control step,
//! to their graph neighbours; everything else is the simulated plant.
#![warn(missing_docs)]

pub mod agent_node;
pub mod config;
mod inbox;
pub mod link_tls;
pub mod plan_seals;
pub mod protocol;
pub mod security;
mod wire_event;
pub mod world_node;

pub use agent_node::{run_agent, AgentExit, AgentNodeOptions};
pub use config::{run_name, Endpoints, NetConfig};
pub use world_node::{run_world, NetworkSummary, RemoteFleet, WorldOptions};

/// What can go wrong in a networked run.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// Bad arguments (an agent id the scenario does not have, a bad run name).
    #[error("{0}")]
    Usage(String),
    /// The Zenoh configuration was refused.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// A Zenoh operation failed (open, declare, put).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A peer did not come up or went silent in time.
    #[error("{0}")]
    Timeout(String),
}

/// Wall-clock time, s since the Unix epoch (for latency statistics only).
pub fn wall_seconds() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}
