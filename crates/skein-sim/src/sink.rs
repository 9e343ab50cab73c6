//! Where results leave the engine (the ripgrep `Sink` pattern): the simulator calls a [`Sink`]
//! for every recorded sample and every event, and never formats output itself.

use serde::Serialize;
use skein_core::agent::{AgentEvent, AgentInput, AgentOutput, CommonSnapshot, Mode};
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;

/// One row of trajectory.csv: an agent's state and held jerk at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleRow {
    /// Time, s.
    pub t: f64,
    /// Agent id (0 = virtual leader).
    pub agent: u32,
    /// The follower's mode (`None`: the virtual leader, agent 0; written "leader", or
    /// "leader_jump" when [`Self::jumped`]).
    pub mode: Option<Mode>,
    /// The virtual leader reached this row by a jump, not by flight, since its previous row
    /// (it was parked at a switch's reference point or placed on a target): pictures do not
    /// draw a line from the previous row. Always false for followers.
    pub jumped: bool,
    /// The slot offset Δp_i the agent flies (or heads for), as the agent reports it, m (zero for
    /// the leader).
    pub offset: Vec3,
    /// State.
    pub state: State,
    /// Jerk held from `t`, m/s³.
    pub jerk: Vec3,
}

/// Events raised by the simulator itself (the world's measurements), beside the agents' own.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SimEvent {
    /// A run started.
    RunStarted {
        /// Scenario name.
        scenario: String,
        /// Seed.
        seed: u64,
        /// Followers.
        agents: usize,
    },
    /// A limit of eq. (3) was exceeded (continuous-time check; raised when an episode starts).
    LimitViolation {
        /// "speed", "acceleration" or "jerk".
        quantity: &'static str,
        /// Measured value (m/s, m/s², m/s³).
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// Two vehicles came closer than 2r (continuous-time check; raised when an episode starts).
    Collision {
        /// The other agent.
        other: u32,
        /// Closest distance over the interval, m.
        distance: f64,
        /// 2r, m.
        min_allowed: f64,
    },
    /// A vehicle came closer to an obstacle than its radius (raised when an episode starts).
    ObstacleContact {
        /// Obstacle index in the scenario's order (point-cloud points after the polytopes).
        obstacle: usize,
        /// Clearance (lower bound over the step), m; negative.
        clearance: f64,
    },
    /// The common region at one of the scenario's `regions.plot_at` instants, for the picture.
    RegionSnapshot {
        /// Epoch start, s.
        t0: f64,
        /// Region epoch.
        epoch: u64,
        /// Altitude of the slice (the leader's), m.
        z: f64,
        /// Field-of-view radius, m.
        fov: f64,
        /// Followers' positions at t0 (field-of-view centres), m.
        positions: Vec<[f64; 3]>,
        /// The common region (for the vehicle's centre) sliced at z (and t = 0 in
        /// position-time), as a counter-clockwise polygon, m.
        polygon: Vec<[f64; 2]>,
        /// Obstacles at t0 sliced at z, polygons, m.
        obstacles: Vec<Vec<[f64; 2]>>,
    },
    /// An agent fault of the scenario started or ended: "crash", "silent", "restart",
    /// "heard_again".
    AgentFault {
        /// What happened.
        fault: String,
    },
    /// The vehicle's computer is down: its flight controller brakes it to hover within its
    /// limits (the world's stand-in for an autopilot failsafe).
    FailsafeBraking,
    /// The agent's command was refused (not finite, or a jerk above the vehicle's limit): the
    /// world clamps nothing; the flight controller's failsafe flies the vehicle this step.
    CommandRejected {
        /// The jerk's norm, m/s³ (NaN if not finite).
        jerk: f64,
        /// The limit, m/s³.
        limit: f64,
    },
    /// The virtual leader moved faster than twice its speed limit between two control steps:
    /// it was parked at a switch's reference point or placed on a target (it is virtual). Not
    /// flight; trajectory.csv marks the next leader row `leader_jump`.
    LeaderJump {
        /// Position before, m.
        from: [f64; 3],
        /// Position after, m.
        to: [f64; 3],
        /// Distance, m.
        distance: f64,
    },
    /// The team reached target `index`: every live follower was within `tolerance` of its
    /// slot around it (`crate::arrival`).
    TeamReachedTarget {
        /// 0-based target index.
        index: usize,
        /// The largest live follower's distance from its slot around the target, m.
        worst_error: f64,
        /// The tolerance, m.
        tolerance: f64,
        /// Live followers.
        live_followers: usize,
    },
    /// A run ended.
    RunFinished {
        /// Simulated time, s.
        sim_time: f64,
    },
}

/// Any event, as written to events.jsonl.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum EventKind {
    /// Reported by an agent about itself.
    Agent(AgentEvent),
    /// Reported by the simulator.
    Sim(SimEvent),
}

/// An event with its time and the agent it concerns (0 = the run / the virtual leader).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventRecord {
    /// Time, s.
    pub t: f64,
    /// Agent id (0 = run-level or virtual leader).
    pub agent: u32,
    /// The event; its `kind` field names it.
    #[serde(flatten)]
    pub event: EventKind,
}

/// Receives what a run produces. Both methods default to doing nothing.
pub trait Sink {
    /// A recorded sample.
    fn sample(&mut self, _row: &SampleRow) {}
    /// An event.
    fn event(&mut self, _event: &EventRecord) {}
    /// Everything an agent saw and returned in one step (for replay and debugging).
    fn agent_step(&mut self, _id: AgentId, _input: &AgentInput<'_>, _output: &AgentOutput) {}
    /// A new common region (Algorithm 1's result for an epoch, as the first live agent holds
    /// it), once per epoch at time `t` (s), for viewers (run.mcap).
    fn common_region(&mut self, _t: f64, _region: &CommonSnapshot) {}
}

/// A sink that drops everything (benchmarks, metric-only runs).
#[derive(Debug, Default, Clone, Copy)]
pub struct NullSink;

impl Sink for NullSink {}

/// A sink that keeps everything in memory.
#[derive(Debug, Default, Clone)]
pub struct MemorySink {
    /// Samples in order.
    pub samples: Vec<SampleRow>,
    /// Events in order.
    pub events: Vec<EventRecord>,
}

impl Sink for MemorySink {
    fn sample(&mut self, row: &SampleRow) {
        self.samples.push(*row);
    }
    fn event(&mut self, event: &EventRecord) {
        self.events.push(event.clone());
    }
}
