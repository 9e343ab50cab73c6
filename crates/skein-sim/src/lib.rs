//! # skein-sim
//!
//! The simulator around the pure core: scenario files ([`scenario`]), the world with plants,
//! sensing and the in-process network ([`world`]), continuous-time safety metrics ([`metrics`]),
//! the transport seam ([`fleet`]) with the in-process network and its [`faults`],
//! the [`sink`] through which results leave the engine, the run folder ([`output`]) and the
//! pictures ([`plot`]).
#![warn(missing_docs)]

pub mod batch;
pub mod fault_study;
pub mod faults;
pub mod fleet;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod region_scene;
pub mod scenario;
pub mod sink;
pub mod study;
pub mod world;

pub use scenario::{Scenario, ScenarioError};
pub use sink::{MemorySink, NullSink, Sink};
pub use world::{run, RunSummary, Simulation};
