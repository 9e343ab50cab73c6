//! # skein-core
//!
//! The pure core of skein, an implementation of Zhou, Lai, Cui, Chen, *Formation control of
//! unmanned rotorcraft systems with state constraints and inter-agent collision avoidance*:
//! mathematics, control and the per-agent logic. Nothing here touches files, clocks, threads or
//! sockets, and there is no global state: every function takes what it needs and returns what it
//! computes, so the same code runs in the simulator, in tests, and on a vehicle.
//!
//! | module | paper |
//! |---|---|
//! | [`dynamics`] | triple integrator, eqs. (1)–(3) |
//! | [`riccati`] | the ARE (13) |
//! | [`graph`] | communication graph and 𝓛, Sect. 2.2 |
//! | [`consensus`] | the control law (12), Sect. 4.2 |
//! | [`formation`] | formation templates with priorities, Sect. 2.2 |
//! | [`leader`] | the virtual leader and its planner seam, Sect. 3.2 step 3 |
//! | [`trajectory`] | piecewise-constant-jerk motion |
//! | [`poly`] | continuous-time extremes between samples |
//! | [`region`] | obstacle-free convex regions: IRIS, sensing, Algorithm 1, Sect. 2.2, 4.1 |
//! | [`planner`] | MPC trajectory generation, Sect. 4.4 |
//! | [`message`] | what agents exchange, Sect. 3.2 |
//! | [`cycle`] | the receding-horizon cycle, steps 3–5, Sect. 3.2 |
//! | [`agent`] | one follower's state machine, Fig. 3 |
//!
//! Units are SI throughout (m, s, m/s, m/s², m/s³); the world frame is right-handed with z up.
#![warn(missing_docs)]

pub mod agent;
pub mod consensus;
pub mod cycle;
pub mod dynamics;
pub mod formation;
pub mod geometry;
pub mod graph;
pub mod leader;
pub mod message;
pub mod planner;
pub mod poly;
pub mod region;
pub mod riccati;
pub mod trajectory;

pub use agent::{Agent, AgentEvent, AgentInput, AgentOutput, AgentParams, Mode};
pub use consensus::{ConsensusLaw, SignMode};
pub use dynamics::{Limits, State, Vec3};
pub use formation::{FormationId, FormationTemplate};
pub use graph::{AgentId, CommGraph};
pub use message::Message;
pub use riccati::ConsensusGain;
