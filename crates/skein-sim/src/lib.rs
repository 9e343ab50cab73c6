//! # skein-sim
//!
//! The simulator around the pure core: scenario files ([`scenario`]), the world with plants,
//! sensing and the in-process network ([`world`]), continuous-time safety metrics ([`metrics`]),
//! the team's arrival at the targets ([`arrival`]),
//! the transport seam ([`fleet`]) with the in-process network and its [`faults`],
//! the [`sink`] through which results leave the engine; with the `report` feature (default) also
//! the run folder (`output`), the pictures (`plot`), random batches (`batch`) and fault studies
//! (`fault_study`). Without it this crate is the engine alone, which is what a vehicle's agent
//! process links (skein-net's `skein-agent` binary has no plotting code).
#![warn(missing_docs)]

pub mod arrival;
#[cfg(feature = "report")]
pub mod batch;
pub mod cpu;
#[cfg(feature = "report")]
pub mod export;
#[cfg(feature = "report")]
pub mod fault_study;
pub mod faults;
pub mod fleet;
#[cfg(feature = "report")]
pub mod folder;
#[cfg(feature = "report")]
pub mod journal;
#[cfg(feature = "mcap")]
pub mod mcap;
pub mod metrics;
#[cfg(feature = "report")]
pub mod output;
#[cfg(feature = "report")]
pub mod plot;
pub mod region_scene;
#[cfg(feature = "report")]
pub mod replay;
#[cfg(feature = "report")]
pub mod run_record;
pub mod scenario;
pub mod sink;
pub mod study;
#[cfg(feature = "report")]
pub mod study_folder;
pub mod world;

pub use scenario::{Scenario, ScenarioError};
pub use sink::{MemorySink, NullSink, Sink};
pub use world::{run, RunSummary, Simulation};
