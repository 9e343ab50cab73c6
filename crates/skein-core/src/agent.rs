//! One follower as a pure state machine (Sect. 3.2, Fig. 3): the piece of skein that runs on each
//! vehicle's computer.
//!
//! ```text
//! (own measured state, inbox of neighbour messages, time) ──step──▶ (jerk command, outbox, events)
//! ```
//!
//! An agent never reads another agent's memory: all it knows of its neighbours arrives as
//! [`Message`]s, which the simulator (and later Zenoh) routes along the graph's edges. It holds its
//! own copy of the virtual leader ([`VirtualLeader`]), computed from shared data, so all agents
//! agree on x₀(t) bit for bit without exchanging it. In this issue the agent has one mode,
//! consensus flight with eq. (12); the switching and goal-seeking modes of Sect. 3.2 are added by
//! later issues as further [`Mode`]s.
//!
//! The step reuses the caller's [`AgentOutput`] buffers, so the control loop does not allocate
//! once they have grown to size.

use serde::{Deserialize, Serialize};

use crate::consensus::{ConsensusLaw, JerkGuard, Zeta};
use crate::cycle::{self, Agreement, Baseline, CycleParams, Decision};
use crate::dynamics::{Limits, State, Vec3};
use crate::formation::FormationSelector;
use crate::formation::{FormationId, FormationTemplate};
use crate::geometry::HPolytope;
use crate::graph::{AgentId, AgentSet};
use crate::leader::{LeaderEvent, LeaderPlanner, StraightLinePlanner, VirtualLeader};
use crate::message::{Candidate, Message, Payload, PlaneBatch, Proposal, StateReport, WIRE_VERSION};
use crate::planner::leader::{braking, plan_leader_cached, LeaderProblem, MpcCache, PlanStatus, RegionRef};
use crate::planner::switching::{plan_switch_cached, DeadlockMonitor, SwitchProblem};
use crate::region::common::{BatchRejected, CommonRegion, RoundStats};
use crate::region::local::{grow, LocalRegion, RegionSpec};
use crate::region::sensing::SensorView;
use crate::trajectory::Trajectory;

/// What an agent is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Keeping the formation with the consensus law (12).
    Consensus,
    /// Switching formation with the motion planner, towards the set T_i (Sect. 4.3).
    Switching,
    /// No formation fits: planning to the agent's own goal (Sect. 3.2 step 5, last case).
    GoalSeeking,
}

impl Mode {
    /// Lower-case name as written to trajectory.csv.
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::Consensus => "consensus",
            Mode::Switching => "switching",
            Mode::GoalSeeking => "goal_seeking",
        }
    }
}

/// Why a received message was dropped (never a crash).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// Schema version differs from [`WIRE_VERSION`].
    WrongVersion {
        /// The version received.
        version: u16,
    },
    /// The sender is not one of this agent's neighbours.
    NotNeighbour,
    /// The message contains NaN or ∞.
    NonFinite,
    /// The message is older than one already received from that sender.
    OutOfOrder,
    /// A region batch of another epoch (late or early), or one that arrived with no exchange
    /// running.
    WrongEpoch {
        /// Epoch of the batch.
        epoch: u64,
    },
    /// A region batch with a face of the wrong dimension or non-finite entries.
    MalformedPlanes,
    /// Bytes that did not decode as a message, or a message whose sender is not the
    /// publisher it came from (found by the transport, before the agent).
    Undecodable,
}

/// Something an agent reports (goes to events.jsonl with the time and agent id).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AgentEvent {
    /// The agent's copy of the leader reached target `index` (0-based).
    TargetReached {
        /// 0-based target index.
        index: usize,
        /// Leader-to-target distance when checked, m.
        distance: f64,
    },
    /// The leader planner could not plan to target `index`.
    LeaderPlanFailed {
        /// 0-based target index.
        index: usize,
        /// The planner's reason.
        reason: String,
    },
    /// The jerk guard clipped eq. (12) to j_max.
    JerkGuard {
        /// ‖u‖ requested, m/s³.
        requested: f64,
        /// ‖u‖ applied, m/s³.
        applied: f64,
        /// μ‖BᵀPζ‖, m/s³.
        linear_part: f64,
    },
    /// No report from this neighbour has arrived yet; its term is left out of ζ_i.
    NeighbourMissing {
        /// The neighbour.
        neighbour: AgentId,
    },
    /// The newest report from this neighbour is older than the staleness limit; its term is left
    /// out of ζ_i until it reports again.
    NeighbourStale {
        /// The neighbour.
        neighbour: AgentId,
        /// Age of its newest report, s.
        age: f64,
    },
    /// A neighbour that was missing or stale reports again.
    NeighbourRecovered {
        /// The neighbour.
        neighbour: AgentId,
    },
    /// A received message was dropped.
    MessageDropped {
        /// Claimed sender.
        from: AgentId,
        /// Why.
        reason: DropReason,
    },
    /// The agent grew its own region from its view (Algorithm 1, line 1).
    RegionGrown {
        /// Region epoch.
        epoch: u64,
        /// Faces before redundancy removal.
        faces: usize,
        /// Volume of the inscribed ellipsoid, m³ (m³·s in position-time).
        volume: f64,
        /// IRIS iterations.
        iterations: usize,
        /// Whether the second seed (the leader ahead) was kept.
        seed_ahead: bool,
        /// Obstacles (and points) in the agent's view.
        seen: usize,
    },
    /// The agent could not grow its region this epoch (it takes part with no faces of its own).
    RegionFailed {
        /// Region epoch.
        epoch: u64,
        /// Why.
        reason: String,
    },
    /// One round of Algorithm 1 closed.
    RegionRound {
        /// Region epoch.
        epoch: u64,
        /// 1-based round.
        round: u32,
        /// Faces sent in this round.
        planes_sent: usize,
        /// Encoded size of the broadcast, bytes.
        bytes_sent: usize,
        /// Deliveries of the broadcast (one per neighbour).
        messages_sent: usize,
        /// Neighbour batches received.
        batches_received: usize,
        /// Faces received.
        planes_received: usize,
        /// Faces held after redundancy removal.
        faces_held: usize,
    },
    /// Algorithm 1 finished: the agent holds the common region of its d-hop neighbourhood.
    RegionCommon {
        /// Region epoch.
        epoch: u64,
        /// Faces of the common region.
        faces: usize,
        /// Rounds run.
        rounds: u32,
        /// Whether the leader's position at the epoch start (the seed) is inside the region
        /// for the vehicle's centre (faces pulled in by the vehicle radius).
        seed_inside: bool,
    },
    /// A new epoch started before the previous exchange finished.
    RegionIncomplete {
        /// The abandoned epoch.
        epoch: u64,
        /// Rounds it completed.
        rounds_done: u32,
    },
    /// The cycle's agreement was applied (Sect. 3.2 step 5), once per epoch.
    CycleDecision {
        /// Epoch.
        epoch: u64,
        /// Mode before the decision.
        mode: Mode,
        /// What was decided: "keep", "switch", "goal_seek", "continue", "complete", "hold"
        /// (incomplete view), "rejoin", "wait" (a restarted agent not yet rejoined).
        decision: String,
        /// Formation flown (or formed) after the decision.
        formation: String,
        /// The agreed leader plan's author and cost (∞: braking).
        origin: AgentId,
        /// Cost of the agreed plan.
        cost: f64,
        /// Templates fitting along the agreed plan (bit per template).
        along: u32,
    },
    /// At the commit the agent's view was not complete (lost or late messages, Sect. 3.2
    /// under faults): some agent it believes alive is missing from the agreement, or some
    /// region in it did not cover everyone. It makes no new decision: it keeps the leader plan
    /// committed last (checked against an earlier complete common region), or brakes the
    /// leader when that plan runs out.
    ViewIncomplete {
        /// Epoch.
        epoch: u64,
        /// Agents believed alive whose proposals did not arrive.
        missing: Vec<u32>,
        /// Whether every proposal heard came from a complete region.
        regions_complete: bool,
    },
    /// The agent stopped counting on `agent` (nothing heard from it, directly or through
    /// others, for `lost_after`): the required set of the agreement shrinks; a neighbour that
    /// was lost is kept out of the regions as an obstacle around its last known position.
    AgentLost {
        /// The agent.
        agent: u32,
        /// Time since it was last heard of, s.
        silent_for: f64,
    },
    /// An agent counted lost is heard of again.
    AgentBack {
        /// The agent.
        agent: u32,
    },
    /// A restarted agent took the team's leader plan and formation and flies with it again.
    Rejoined {
        /// Formation joined.
        formation: String,
    },
    /// The leader flies a braking trajectory: no agent found a feasible MPC plan.
    LeaderBraking {
        /// Epoch.
        epoch: u64,
        /// Why (the agent's own planner status).
        reason: String,
    },
    /// Formation flight stopped at once: the agent heard of a silence alarm (a neighbour, or
    /// one further away, went silent) and flies a braking trajectory at its own limits from its
    /// measured state instead of the consensus law, until the team's next decided commit.
    EmergencyStop {
        /// The alarm's time, s.
        alarm: f64,
        /// The agent's speed when it started braking, m/s.
        speed: f64,
    },
    /// The team starts switching formation around the reference point `c`.
    SwitchStarted {
        /// Formation left.
        from: String,
        /// Formation to form.
        to: String,
        /// Reference point c, m.
        c: [f64; 3],
        /// This agent's slot in the new formation.
        slot: usize,
    },
    /// No formation fits: the team goes to its goals (slots of the best template at the
    /// leader's target).
    GoalSeekingStarted {
        /// This agent's goal, m.
        goal: [f64; 3],
    },
    /// Every agent is inside its set T_i: the consensus law takes over with the leader at rest
    /// at c. The values are this agent's own, measured.
    SwitchCompleted {
        /// Formation formed.
        formation: String,
        /// When the switch (or goal seeking) started, s.
        started: f64,
        /// ‖p − p_i^f‖, m.
        distance: f64,
        /// ‖v‖, m/s.
        speed: f64,
        /// ‖a‖, m/s².
        accel: f64,
    },
    /// The switching planner returned no plan; the agent keeps flying its previous one (which
    /// ends at rest and respects the corridors) or brakes.
    PathPlanFailed {
        /// Epoch.
        epoch: u64,
        /// The planner's status.
        reason: String,
    },
    /// The deadlock monitor saw no progress and starts a detour.
    DeadlockDetour {
        /// Distance to the slot, m.
        distance: f64,
    },
    /// Planning without a current plan of this agent (lost or late message): its latest known
    /// plan is used.
    PathStale {
        /// The other agent.
        other: AgentId,
    },
    /// The agent keeps (and sends again) its plan instead of replanning: the latest plan of an
    /// agent that may come near is missing. Linear safe corridors are safe only when both
    /// agents cut their planes from the same pair of previous plans; a kept plan is on its
    /// side of whatever plane the other one cuts (see `plan_own`).
    PlanKept {
        /// The epoch.
        epoch: u64,
        /// The agent whose plan is missing.
        other: AgentId,
    },
}

/// Region-event payloads are in their own enum-free structs so events.jsonl stays flat.
impl AgentEvent {
    fn round(epoch: u64, s: &RoundStats, deliveries: usize) -> Self {
        AgentEvent::RegionRound {
            epoch,
            round: s.round,
            planes_sent: s.planes_sent,
            bytes_sent: s.bytes_sent,
            messages_sent: deliveries,
            batches_received: s.batches_received,
            planes_received: s.planes_received,
            faces_held: s.faces_held,
        }
    }
}

impl From<&LeaderEvent> for AgentEvent {
    fn from(e: &LeaderEvent) -> Self {
        match e {
            LeaderEvent::TargetReached { index, distance } => {
                AgentEvent::TargetReached { index: *index, distance: *distance }
            }
            LeaderEvent::PlanFailed { index, reason } => {
                AgentEvent::LeaderPlanFailed { index: *index, reason: reason.to_string() }
            }
        }
    }
}

/// Everything an agent is configured with (shared, static data of the scenario).
#[derive(Debug, Clone, PartialEq)]
pub struct AgentParams {
    /// This agent.
    pub id: AgentId,
    /// Own limits (eq. 3).
    pub limits: Limits,
    /// The virtual leader's limits (eq. 15).
    pub leader_limits: Limits,
    /// Follower neighbours (a_ij = 1), sorted.
    pub neighbours: Vec<AgentId>,
    /// a_i0: whether this agent uses the leader's state in ζ_i.
    pub leader_link: bool,
    /// Formation templates (shared by all agents).
    pub formations: Vec<FormationTemplate>,
    /// The formation flown.
    pub formation: FormationId,
    /// The consensus law.
    pub law: ConsensusLaw,
    /// The leader's start position (at rest), m.
    pub leader_start: Vec3,
    /// The leader's targets, m.
    pub targets: Vec<Vec3>,
    /// Reaching radius, m.
    pub reach_radius: f64,
    /// Planner period (1 / planner rate), s.
    pub planner_period: f64,
    /// Age beyond which a neighbour's newest report counts as stale, s.
    pub stale_after: f64,
    /// Obstacle-free regions and Algorithm 1 (None: free-space flight, no regions).
    pub regions: Option<AgentRegionParams>,
    /// The receding-horizon cycle with the MPC planners (None: the leader follows straight
    /// lines and the team never changes formation). Needs `regions`.
    pub cycle: Option<CycleParams>,
}

/// How an agent grows and shares its regions (Sect. 4.1).
#[derive(Debug, Clone, PartialEq)]
pub struct AgentRegionParams {
    /// Domain, field of view, space (3-D or 4-D), IRIS options.
    pub spec: RegionSpec,
    /// Time between region epochs (the cycle, 1 / planner rate), s.
    pub period: f64,
    /// Rounds of Algorithm 1 per epoch (default: the graph's diameter).
    pub rounds: u32,
    /// Whether to seed also with the leader's position at the end of the horizon.
    pub seed_ahead: bool,
    /// The horizon Δt3 for that second seed, s.
    pub horizon: f64,
    /// Vehicle radius: the common region is handed on for the vehicle's centre, m.
    pub vehicle_radius: f64,
}

/// A common region for the vehicle's centre, in the space of the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum HeldRegion {
    /// 3-D.
    D3(HPolytope<3>),
    /// 4-D position-time (time from the epoch start).
    D4(HPolytope<4>),
}

/// The latest finished common region of an agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommonSnapshot {
    /// Its epoch.
    pub epoch: u64,
    /// The epoch's start time, s.
    pub t0: f64,
    /// The seed (the leader's position at t0), m.
    pub seed: Vec3,
    /// The region for the vehicle's centre.
    pub region: HeldRegion,
    /// Rounds run.
    pub rounds: u32,
    /// The agents whose own regions this region is known to be inside.
    pub coverage: AgentSet,
}

#[derive(Debug, Clone, PartialEq)]
enum Exchange {
    D3(CommonRegion<3>),
    D4(CommonRegion<4>),
}

impl Exchange {
    fn epoch(&self) -> u64 {
        match self {
            Exchange::D3(c) => c.epoch(),
            Exchange::D4(c) => c.epoch(),
        }
    }
    fn receive(&mut self, from: AgentId, b: &PlaneBatch) -> Result<(), BatchRejected> {
        match self {
            Exchange::D3(c) => c.receive(from, b),
            Exchange::D4(c) => c.receive(from, b),
        }
    }
    fn coverage(&self) -> &AgentSet {
        match self {
            Exchange::D3(c) => c.coverage(),
            Exchange::D4(c) => c.coverage(),
        }
    }
    fn outgoing(&mut self) -> Option<PlaneBatch> {
        match self {
            Exchange::D3(c) => c.outgoing(),
            Exchange::D4(c) => c.outgoing(),
        }
    }
    fn record_bytes(&mut self, n: usize) {
        match self {
            Exchange::D3(c) => c.record_bytes(n),
            Exchange::D4(c) => c.record_bytes(n),
        }
    }
    fn end_round(&mut self) -> Option<RoundStats> {
        match self {
            Exchange::D3(c) => c.end_round(),
            Exchange::D4(c) => c.end_round(),
        }
    }
    fn is_complete(&self) -> bool {
        match self {
            Exchange::D3(c) => c.is_complete(),
            Exchange::D4(c) => c.is_complete(),
        }
    }
    fn rounds_done(&self) -> u32 {
        match self {
            Exchange::D3(c) => c.rounds_done(),
            Exchange::D4(c) => c.rounds_done(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct RegionState {
    exchange: Option<Exchange>,
    /// (epoch, t0, seed) of the running exchange.
    running: Option<(u64, f64, Vec3)>,
    last_epoch: Option<u64>,
    common: Option<CommonSnapshot>,
}

/// Input of one step.
#[derive(Debug, Clone, Copy)]
pub struct AgentInput<'a> {
    /// Current time, s.
    pub t: f64,
    /// Own measured state.
    pub measured: State,
    /// Messages received since the last step.
    pub inbox: &'a [Message],
    /// What the agent's sensor sees now, when [`Agent::needs_view`] asked for it.
    pub view: Option<&'a SensorView>,
}

/// Output of one step (reused between steps).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AgentOutput {
    /// Jerk command to hold until the next step, m/s³.
    pub jerk: Vec3,
    /// Messages to broadcast to the neighbours.
    pub outbox: Vec<Message>,
    /// Events of this step.
    pub events: Vec<AgentEvent>,
}

impl AgentOutput {
    fn clear(&mut self) {
        self.jerk = Vec3::zeros();
        self.outbox.clear();
        self.events.clear();
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Link {
    Missing { reported: bool },
    Fresh,
    Stale,
}

/// A follower's state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent<P = StraightLinePlanner> {
    params: AgentParams,
    offset: Vec3,
    leader: VirtualLeader<P>,
    reports: Vec<Option<StateReport>>,
    links: Vec<Link>,
    mode: Mode,
    leader_events: Vec<LeaderEvent>,
    region: RegionState,
    cycle: Option<CycleState>,
    /// Per team member (by index): when it was last heard of, directly or through others, s.
    heard_at: Vec<f64>,
    /// Team members counted lost.
    lost: Vec<bool>,
    /// A restarted agent's hover plan until it has rejoined the team.
    rejoin: Option<Trajectory>,
    /// Per neighbour: when its latest message arrived (this agent's time), s.
    arrived: Vec<f64>,
    /// The latest silence alarm handled (s).
    alarm: Option<f64>,
    /// An alarm heard in this step's inbox, to handle.
    pending_alarm: Option<f64>,
    /// Per neighbour: an alarm was raised for its current silence.
    silenced: Vec<bool>,
    /// The own braking plan flown instead of the consensus law after a silence alarm, until
    /// the next decided commit.
    stop: Option<Trajectory>,
}

/// Silence from a neighbour in formation flight after which the agent raises an alarm, s:
/// 100 ms, twenty reports at 200 Hz (loss alone does not get there; a dead computer does).
pub const SILENCE_ALARM: f64 = 0.1;

/// Margin of the box that stands for a down neighbour's stop in the regions, beyond its
/// radius, m: its braking is predicted from a report up to a control period old.
const STOP_BOX_MARGIN: f64 = 0.03;

/// A solver kept between cycles. Cloning gives a fresh solver and equality ignores it: it
/// holds no state that changes a solution beyond rounding.
#[derive(Default)]
struct SolverCache(MpcCache);

impl Clone for SolverCache {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for SolverCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for SolverCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// A path of another agent: (epoch, whether it is that agent's real plan rather than the
/// formation prediction, the path).
type KnownPath = Option<(u64, bool, Trajectory)>;

/// The agent's part of the receding-horizon cycle.
#[derive(Debug, Clone, PartialEq)]
struct CycleState {
    p: CycleParams,
    /// Formation flown (or being left, while switching).
    formation: FormationId,
    /// Slot of each agent (by index) in `formation`.
    slots: Vec<usize>,
    /// Formation being formed and its slots, while switching or goal seeking.
    target: Option<(FormationId, Vec<usize>)>,
    /// This agent's goal while switching / goal seeking, m.
    goal: Vec3,
    /// The reference point of the switch, m.
    c: Vec3,
    started: f64,
    agreement: Option<Agreement>,
    committed: Option<u64>,
    paths: Vec<KnownPath>,
    relay: Vec<Candidate>,
    own_plan: Option<Trajectory>,
    monitor: DeadlockMonitor,
    selector: FormationSelector,
    leader_caches: Vec<SolverCache>,
    switch_cache: SolverCache,
}

/// The set of reference points c at which every slot of a formation (offsets, m) with a
/// further `margin` (m) lies in `region` (a region for the vehicle's centre): each face
/// aᵀp ≤ b becomes aᵀc ≤ b − maxᵢ aᵀΔpᵢ − margin‖a‖.
fn footprint(region: &HeldRegion, offsets: &[Vec3], margin: f64) -> HeldRegion {
    let shift = |s: &Vec3| offsets.iter().map(|o| s.dot(o)).fold(f64::NEG_INFINITY, f64::max) + margin * s.norm();
    match region {
        HeldRegion::D3(p) => {
            HeldRegion::D3(HPolytope::new(p.a.clone(), p.a.iter().zip(&p.b).map(|(a, b)| b - shift(a)).collect()))
        }
        HeldRegion::D4(p) => HeldRegion::D4(HPolytope::new(
            p.a.clone(),
            p.a.iter().zip(&p.b).map(|(a, b)| b - shift(&Vec3::new(a.x, a.y, a.z))).collect(),
        )),
    }
}

impl HeldRegion {
    /// The region as a planner takes it, for a plan starting `t_offset` s after the region's
    /// time 0.
    fn for_plan(&self, t_offset: f64) -> RegionRef<'_> {
        match self {
            HeldRegion::D3(p) => RegionRef::Space(p),
            HeldRegion::D4(p) => RegionRef::PositionTime { region: p, t_offset },
        }
    }

    /// The region as the verdict takes it, its time 0 at `t0` (s, absolute).
    fn view(&self, t0: f64) -> cycle::RegionView<'_> {
        match self {
            HeldRegion::D3(p) => cycle::RegionView::Space(p),
            HeldRegion::D4(p) => cycle::RegionView::PositionTime { region: p, t0 },
        }
    }

    /// Whether the point p (m) at the region's time 0 is inside.
    fn contains(&self, p: &Vec3, tol: f64) -> bool {
        match self {
            HeldRegion::D3(r) => r.contains(p, tol),
            HeldRegion::D4(r) => r.contains(&nalgebra::Vector4::new(p.x, p.y, p.z, 0.0), tol),
        }
    }
}

impl<P: LeaderPlanner> Agent<P> {
    /// Creates the agent at time `t0` (s). Returns the events of start-up (leader planning).
    pub fn new(params: AgentParams, planner: P, t0: f64) -> (Self, Vec<AgentEvent>) {
        let offset = params.formations[params.formation.0 as usize].offset(params.id.index());
        let (leader, lev) = VirtualLeader::new(
            planner,
            t0,
            params.leader_start,
            params.targets.clone(),
            params.reach_radius,
            params.leader_limits,
            params.planner_period,
        );
        let n = params.neighbours.len();
        let team = params.formations[params.formation.0 as usize].offsets.len();
        let cycle = params.cycle.map(|p| CycleState {
            p,
            formation: params.formation,
            slots: (0..team).collect(),
            target: None,
            goal: Vec3::zeros(),
            c: Vec3::zeros(),
            started: 0.0,
            agreement: None,
            committed: None,
            paths: vec![None; team],
            relay: Vec::new(),
            own_plan: None,
            monitor: p.deadlock.for_agent(params.id.index()),
            selector: FormationSelector::new(p.hysteresis),
            leader_caches: Vec::new(),
            switch_cache: SolverCache::default(),
        });
        let leader = if cycle.is_some() { leader.with_external_plans(t0) } else { leader };
        let agent = Self {
            params,
            offset,
            leader,
            reports: vec![None; n],
            links: vec![Link::Missing { reported: false }; n],
            mode: Mode::Consensus,
            leader_events: Vec::new(),
            region: RegionState { exchange: None, running: None, last_epoch: None, common: None },
            cycle,
            heard_at: vec![t0; team],
            lost: vec![false; team],
            rejoin: None,
            arrived: vec![t0; n],
            alarm: None,
            pending_alarm: None,
            silenced: vec![false; n],
            stop: None,
        };
        let mut events = Vec::new();
        agent.translate_leader_events(&lev, &mut events);
        (agent, events)
    }

    /// The agent after its computer restarted at `t` (s), knowing only its parameters: it
    /// hovers (braking to rest within its limits from `measured`) until the team's next
    /// complete agreement gives it the leader plan, then takes the formation its neighbours
    /// report and flies with them. Its own proposals abstain meanwhile: its leader copy is not
    /// the team's. Without the cycle the leader is a function of time alone and is replayed.
    pub fn rejoining(params: AgentParams, planner: P, t: f64, measured: &State) -> (Self, Vec<AgentEvent>) {
        let (mut agent, events) = Self::new(params, planner, t);
        agent.rejoin = Some(braking(t, measured, &agent.params.limits, &agent.braking_settings()).0);
        (agent, events)
    }

    /// The hover command of a restarted agent over the control period from `t` (s).
    fn hover_jerk(&self, t: f64, h: f64) -> Vec3 {
        match &self.rejoin {
            Some(plan) if t + 0.5 * h < plan.end_time() => plan.sample(t + 0.5 * h).1,
            _ => Vec3::zeros(),
        }
    }

    /// Whether the agent is a restarted one that has not rejoined yet.
    pub fn is_rejoining(&self) -> bool {
        self.rejoin.is_some()
    }

    /// Records evidence that team member `m` is alive at `t`.
    fn hear(&mut self, m: AgentId, t: f64) {
        if let Some(h) = self.heard_at.get_mut(m.index()) {
            *h = h.max(t);
        }
    }

    /// How long silence means an agent is gone: a few cycles (s).
    fn lost_after(&self) -> f64 {
        self.params.stale_after.max(3.0 * self.params.planner_period)
    }

    /// Formation flight with a neighbour that went silent (nothing arrived from it for
    /// [`SILENCE_ALARM`] s, typically a crashed computer whose vehicle is now braking where it
    /// was): the team must not fly on into it while the slower machinery (a lost agent, an
    /// obstacle box in the regions) takes over. The agent brakes the leader from now and
    /// raises an alarm with this time in its state reports; every agent that hears of an
    /// alarm newer than its last brakes its leader copy from the alarm's time, so all copies
    /// stay the same, and stops its own vehicle at once: it flies a braking trajectory at its
    /// own limits from its measured state instead of the consensus law (the law would track
    /// the braking leader only with a lag, and does not avoid a vehicle that stopped in the
    /// formation). The vehicles of a formation have nearly the same state up to their
    /// offsets, so their braking trajectories are nearly translates of each other and the
    /// gaps hold; a crashed vehicle's failsafe brakes the same way (at the vehicle's limits),
    /// only the alarm's delay earlier. A commit in an epoch with an alarm holds (the plans in
    /// flight were made before it); the next decided commit ends the stop.
    fn silence_alarm(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let in_formation = self.mode == Mode::Consensus && self.rejoin.is_none();
        let mut raise = None;
        if in_formation {
            for k in 0..self.params.neighbours.len() {
                let silent = t - self.arrived[k];
                let n = self.params.neighbours[k];
                let known_lost = self.lost.get(n.index()).copied().unwrap_or(false);
                // Once per silence (a message from it clears the flag), and only for a neighbour
                // heard before: one not heard yet (a slow link at the start) has not gone silent.
                let heard_before = self.reports[k].is_some();
                if heard_before && !known_lost && silent > SILENCE_ALARM && !self.silenced[k] {
                    self.silenced[k] = true;
                    raise = Some(t);
                }
            }
        }
        let heard = self.pending_alarm.take();
        let newest = [raise, heard].into_iter().flatten().reduce(f64::max);
        let Some(a) = newest.filter(|a| self.alarm.is_none_or(|old| *a > old)) else { return };
        self.alarm = Some(a);
        if !in_formation {
            return;
        }
        if self.cycle.is_some() {
            let epoch = self.region.last_epoch.unwrap_or(0);
            self.brake_leader(a, epoch, format!("silence alarm at {a:.3} s"), out);
        }
        self.stop = Some(braking(t, measured, &self.params.limits, &self.braking_settings()).0);
        out.events.push(AgentEvent::EmergencyStop { alarm: a, speed: measured.v.norm() });
    }

    /// The settings of the own braking trajectories (emergency stop, hover after a restart, a
    /// down neighbour's predicted stop): the leader MPC's grid, or a 2 s horizon in free flight.
    fn braking_settings(&self) -> crate::planner::leader::MpcSettings {
        self.params
            .cycle
            .map(|c| c.leader_mpc)
            .unwrap_or(crate::planner::leader::MpcSettings { horizon: 2.0, ..Default::default() })
    }

    /// The emergency stop's jerk over the control period from `t` (s) of length `h` (s), if
    /// the agent is stopping (zero once the plan has ended: the vehicle is at rest).
    fn stop_jerk(&self, t: f64, h: f64) -> Option<Vec3> {
        let plan = self.stop.as_ref()?;
        Some(if t + 0.5 * h < plan.end_time() { plan.sample(t + 0.5 * h).1 } else { Vec3::zeros() })
    }

    /// The leader copy brakes from time `from` (s) within the leader's limits (a braking
    /// trajectory from its state then), reported as a `leader_braking` event.
    fn brake_leader(&mut self, from: f64, epoch: u64, reason: String, out: &mut AgentOutput) {
        let x0 = self.leader.sample(from).0;
        let mpc = self.cycle.as_ref().expect("cycle").p.leader_mpc;
        let (tr, _) = braking(from, &x0, &self.params.leader_limits, &mpc);
        self.leader.adopt(&tr);
        out.events.push(AgentEvent::LeaderBraking { epoch, reason });
    }

    /// The neighbours that fly no plan of their own: a restarted agent hovering, or one
    /// counted lost (its computer is down and its flight controller brakes it). Per such
    /// neighbour: its index, its report, and its motion from the report on — the braking the
    /// failsafe flies (`braking` at the vehicle's limits, the same function) from the state
    /// one control period after the report (a crash right after its last message).
    /// With `silent_too` (at time `t`, s), a neighbour silent for over [`SILENCE_ALARM`] counts
    /// too: for the regions, which must keep out of where a crashed vehicle stops from the
    /// first epoch on (one whose messages are only lost is boxed for as long, a conservative
    /// error); the planners keep flying around its last plan until it is counted lost.
    fn down_neighbours(&self, t: f64, silent_too: bool) -> Vec<(usize, &StateReport, Trajectory)> {
        let l = self.params.limits;
        let mpc = self.braking_settings();
        let h = self.cycle.as_ref().map_or(0.0, |c| c.p.control_period);
        self.params
            .neighbours
            .iter()
            .zip(&self.reports)
            .zip(&self.arrived)
            .filter_map(|((n, r), arrived)| {
                let r = r.as_ref()?;
                let lost = self.lost.get(n.index()).copied().unwrap_or(false);
                let silent = silent_too && t - arrived > SILENCE_ALARM;
                (r.hovering || lost || silent).then(|| {
                    let t0 = r.stamp + h;
                    (n.index(), r, braking(t0, &r.state_at(t0), &l, &mpc).0)
                })
            })
            .collect()
    }

    /// Paths for the down neighbours ([`Self::down_neighbours`]), for the planners.
    fn fixed_paths(&self) -> Vec<(usize, Trajectory)> {
        self.down_neighbours(0.0, false).into_iter().map(|(k, _, stop)| (k, stop)).collect()
    }

    /// Takes the down neighbours' paths ([`Self::fixed_paths`]) as theirs and relays them as
    /// at rest where they stop, so that agents that are not their neighbours plan around them
    /// as well. Returns whether any neighbour is down.
    fn relay_down(&mut self, epoch: u64, t: f64) -> bool {
        let fixed = self.fixed_paths();
        let any = !fixed.is_empty();
        if let Some(cs) = self.cycle.as_mut() {
            let horizon = cs.p.switch.mpc.horizon.max(cs.p.control_period);
            for (j, tr) in fixed {
                cs.relay.push(Candidate {
                    epoch,
                    cost: 0.0,
                    origin: AgentId::from_index(j),
                    t0: t,
                    start: State::at_rest(tr.final_state().p),
                    step: horizon,
                    jerks: vec![Vec3::zeros()],
                });
                cs.paths[j] = Some((epoch, true, tr));
            }
        }
        any
    }

    fn check_alive(&mut self, t: f64, out: &mut AgentOutput) {
        let me = self.params.id.index();
        let limit = self.lost_after();
        let mut newly_lost = false;
        for k in 0..self.heard_at.len() {
            if k == me {
                continue;
            }
            let silent_for = t - self.heard_at[k];
            let lost = silent_for > limit;
            if lost != self.lost[k] {
                self.lost[k] = lost;
                let agent = AgentId::from_index(k).0;
                out.events.push(if lost {
                    AgentEvent::AgentLost { agent, silent_for }
                } else {
                    AgentEvent::AgentBack { agent }
                });
                newly_lost |= lost;
            }
        }
        // Tell the team at once where a lost neighbour stops (not only at the next plan): a
        // switch or goal seeking that starts before would take it for where the formation is.
        if newly_lost && self.cycle.is_some() {
            let epoch = self.region.last_epoch.unwrap_or(0);
            self.relay_down(epoch, t);
        }
    }

    /// The agents this one counts on (itself and every member not lost).
    fn required(&self) -> AgentSet {
        let mut s = AgentSet::only(self.params.id);
        for (k, &l) in self.lost.iter().enumerate() {
            if !l {
                s.insert(AgentId::from_index(k));
            }
        }
        s
    }

    /// Obstacles standing for the down neighbours ([`Self::down_neighbours`], silent ones
    /// included): the box around the way each flies from its last report while its flight
    /// controller brakes it, grown by its radius and [`STOP_BOX_MARGIN`]. A box
    /// that holds this agent's own position is left out: a region cannot exclude where the
    /// agent already is (the separation of the two is the planners' and the metrics' concern).
    fn lost_neighbours(&self, t: f64, radius: f64, own: &Vec3) -> Vec<crate::region::sensing::SeenObstacle> {
        self.down_neighbours(t, true)
            .into_iter()
            .filter_map(|(k, r, stop)| {
                // The box around its stop (sampled every 20 ms; between samples it moves less
                // than v_max·10 ms, inside the pad), grown by its radius and a margin.
                let (t0, t1) = (stop.start_time(), stop.end_time().max(stop.start_time()));
                let n = ((t1 - t0) / 0.02).ceil().max(1.0) as usize;
                let (mut lo, mut hi) = (r.state.p, r.state.p);
                for i in 0..=n {
                    let p = stop.state_at(t0 + (t1 - t0) * i as f64 / n as f64).p;
                    lo = lo.inf(&p);
                    hi = hi.sup(&p);
                }
                let pad = Vec3::from_element(radius + STOP_BOX_MARGIN + 0.01 * self.params.limits.v_max);
                let (lo, hi) = (lo - pad, hi + pad);
                let inside = (0..3).all(|c| own[c] >= lo[c] - radius && own[c] <= hi[c] + radius);
                (!inside).then(|| crate::region::sensing::SeenObstacle {
                    source: usize::MAX - k,
                    shape: crate::region::Obstacle::from_box(&lo, &hi),
                    velocity: Vec3::zeros(),
                })
            })
            .collect()
    }

    /// This agent's id.
    pub fn id(&self) -> AgentId {
        self.params.id
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The agent's parameters.
    pub fn params(&self) -> &AgentParams {
        &self.params
    }

    /// The agent's own copy of the virtual leader.
    pub fn leader(&self) -> &VirtualLeader<P> {
        &self.leader
    }

    /// The region epoch that starts at time `t` (s), if one does: epochs start every
    /// `period` from t = 0, the same instants for every agent.
    fn epoch_at(&self, t: f64) -> Option<u64> {
        let r = self.params.regions.as_ref()?;
        let k = (t / r.period).round();
        let e = k as u64;
        ((t - k * r.period).abs() <= 1e-9 * r.period.max(1.0) && self.region.last_epoch.is_none_or(|l| e > l))
            .then_some(e)
    }

    /// Whether the next step at time `t` (s) starts a region epoch, so that the caller must pass
    /// the sensor's view in [`AgentInput::view`].
    pub fn needs_view(&self, t: f64) -> bool {
        // The cycle also looks at the commit instant: a switch that starts there plans in a
        // region grown around the agent itself at once.
        self.epoch_at(t).is_some()
            || self.cycle.as_ref().is_some_and(|c| self.epoch_step(t).is_some_and(|(_, s)| s == c.p.commit_steps))
    }

    /// The slot offset Δp_i this agent flies (or heads for while switching), m.
    pub fn offset(&self) -> Vec3 {
        self.offset
    }

    /// The formation flown, or being formed while switching.
    pub fn formation(&self) -> FormationId {
        match &self.cycle {
            Some(c) => c.target.as_ref().map_or(c.formation, |t| t.0),
            None => self.params.formation,
        }
    }

    /// The agent's own planned path while switching or goal seeking.
    pub fn own_plan(&self) -> Option<&Trajectory> {
        self.cycle.as_ref().and_then(|c| c.own_plan.as_ref())
    }

    /// The latest finished common region (for the vehicle's centre).
    pub fn common_region(&self) -> Option<&CommonSnapshot> {
        self.region.common.as_ref()
    }

    /// The message an agent sends before its first step, so that neighbours start with a state.
    pub fn announce(&self, t: f64, measured: &State) -> Message {
        self.report(t, measured, Vec3::zeros())
    }

    fn report(&self, t: f64, measured: &State, jerk: Vec3) -> Message {
        Message::new(
            self.params.id,
            Payload::State(StateReport {
                stamp: t,
                state: *measured,
                jerk,
                formation: self.formation(),
                offset: self.offset,
                hovering: self.rejoin.is_some(),
                alarm: self.alarm,
            }),
        )
    }

    fn translate_leader_events(&self, lev: &[LeaderEvent], out: &mut Vec<AgentEvent>) {
        out.extend(lev.iter().map(AgentEvent::from));
    }

    fn receive(&mut self, t: f64, msg: &Message, events: &mut Vec<AgentEvent>) {
        if msg.version != WIRE_VERSION {
            events.push(AgentEvent::MessageDropped {
                from: msg.from,
                reason: DropReason::WrongVersion { version: msg.version },
            });
            return;
        }
        let Some(slot) = self.params.neighbours.iter().position(|&n| n == msg.from) else {
            events.push(AgentEvent::MessageDropped { from: msg.from, reason: DropReason::NotNeighbour });
            return;
        };
        self.hear(msg.from, t);
        self.arrived[slot] = t;
        self.silenced[slot] = false;
        match &msg.payload {
            Payload::State(r) => {
                if !(r.stamp.is_finite()
                    && r.state.is_finite()
                    && r.jerk.iter().chain(r.offset.iter()).all(|c| c.is_finite()))
                {
                    events.push(AgentEvent::MessageDropped { from: msg.from, reason: DropReason::NonFinite });
                    return;
                }
                if let Some(old) = &self.reports[slot] {
                    if r.stamp < old.stamp {
                        events.push(AgentEvent::MessageDropped { from: msg.from, reason: DropReason::OutOfOrder });
                        return;
                    }
                }
                self.reports[slot] = Some(*r);
                if let Some(a) = r.alarm.filter(|a| a.is_finite() && *a <= t) {
                    self.pending_alarm = Some(self.pending_alarm.map_or(a, |p: f64| p.max(a)));
                }
            }
            Payload::Proposal(pr) => {
                for m in pr.heard.members() {
                    self.hear(m, t);
                }
                let templates = self.params.formations.len();
                if let Some(cs) = &mut self.cycle {
                    let ok = cs.agreement.as_mut().is_some_and(|a| a.receive(pr, templates));
                    if !ok {
                        events.push(AgentEvent::MessageDropped {
                            from: msg.from,
                            reason: DropReason::WrongEpoch { epoch: pr.candidate.epoch },
                        });
                    }
                }
            }
            Payload::Paths(list) => {
                let me = self.params.id;
                if let Some(cs) = &mut self.cycle {
                    for c in list {
                        let i = c.origin.index();
                        let finite = c.start.is_finite()
                            && c.t0.is_finite()
                            && c.step > 0.0
                            && c.jerks.len() <= 10_000
                            && c.jerks.iter().all(|j| j.iter().all(|v| v.is_finite()));
                        if c.origin == me || i >= cs.paths.len() || !finite {
                            continue;
                        }
                        let newer = match &cs.paths[i] {
                            None => true,
                            Some((e, real, _)) => c.epoch > *e || (c.epoch == *e && !real),
                        };
                        if newer {
                            cs.paths[i] = Some((c.epoch, true, cycle::candidate_trajectory(c)));
                            cs.relay.push(c.clone());
                        }
                    }
                }
            }
            Payload::Planes(b) => {
                for m in b.covers.members() {
                    self.hear(m, t);
                }
                let res = match &mut self.region.exchange {
                    Some(x) => x.receive(msg.from, b),
                    None => Err(BatchRejected::WrongEpoch { got: b.epoch, expected: u64::MAX }),
                };
                match res {
                    Ok(()) => {}
                    Err(BatchRejected::WrongEpoch { got, .. }) => events.push(AgentEvent::MessageDropped {
                        from: msg.from,
                        reason: DropReason::WrongEpoch { epoch: got },
                    }),
                    Err(BatchRejected::Malformed) => {
                        events.push(AgentEvent::MessageDropped { from: msg.from, reason: DropReason::MalformedPlanes })
                    }
                }
            }
        }
    }

    /// One control step: read the inbox, update the leader, run the cycle (regions,
    /// agreement, decisions, planners), evaluate eq. (12) or follow the own plan, fill `out`.
    pub fn step(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        out.clear();
        let t = input.t;
        for msg in input.inbox {
            self.receive(t, msg, &mut out.events);
        }
        self.check_alive(t, out);
        self.silence_alarm(t, &input.measured, out);
        self.leader_events.clear();
        let mut lev = std::mem::take(&mut self.leader_events);
        self.leader.update(t, &mut lev);
        self.translate_leader_events(&lev, &mut out.events);
        self.leader_events = lev;
        if self.cycle.is_none() {
            // Free-space flight: the consensus law, then Algorithm 1 (regions are only
            // measured, they do not steer).
            // (No control period without the cycle: plans are read just after t, past any
            // boundary.)
            out.jerk = if self.rejoin.is_some() {
                // No planner to bring it back: a restarted agent hovers (module docs).
                self.hover_jerk(t, 2e-6)
            } else if let Some(j) = self.stop_jerk(t, 2e-6) {
                // Stopped by a silence alarm: without the cycle there is no planner to fly around
                // a stopped vehicle, and the leader (a function of time) does not wait, so the
                // team stays stopped.
                j
            } else {
                self.consensus_jerk(t, &input.measured, out)
            };
            out.outbox.push(self.report(t, &input.measured, out.jerk));
            self.region_step(input, out);
            return;
        }
        self.region_step(input, out);
        self.cycle_step(input, out);
        out.jerk = match self.mode {
            _ if self.rejoin.is_some() => {
                let h = self.cycle.as_ref().map_or(0.0, |c| c.p.control_period);
                self.hover_jerk(t, h)
            }
            Mode::Consensus => {
                let h = self.cycle.as_ref().map_or(0.0, |c| c.p.control_period);
                match self.stop_jerk(t, h) {
                    Some(j) => j,
                    None => self.consensus_jerk(t, &input.measured, out),
                }
            }
            // The plan's jerk over this control period, read at the period's middle: plan
            // pieces are whole periods long, and their end times carry rounding, so reading at
            // t itself could take the previous piece's jerk for one period.
            Mode::Switching | Mode::GoalSeeking => self.cycle.as_ref().map_or(Vec3::zeros(), |c| {
                c.own_plan.as_ref().map_or(Vec3::zeros(), |p| p.sample(t + 0.5 * c.p.control_period).1)
            }),
        };
        out.outbox.push(self.report(t, &input.measured, out.jerk));
    }

    /// Eq. (12) for this agent at time `t` (s) from its measured state and its neighbours'
    /// newest reports.
    fn consensus_jerk(&mut self, t: f64, measured: &State, out: &mut AgentOutput) -> Vec3 {
        let mut own = *measured;
        own.p -= self.offset;
        let mut zeta = Zeta::zero();
        for k in 0..self.params.neighbours.len() {
            let neighbour = self.params.neighbours[k];
            match &self.reports[k] {
                None => {
                    if self.links[k] == (Link::Missing { reported: false }) {
                        out.events.push(AgentEvent::NeighbourMissing { neighbour });
                        self.links[k] = Link::Missing { reported: true };
                    }
                }
                Some(r) => {
                    let age = t - r.stamp;
                    let stale = age > self.params.stale_after;
                    match (self.links[k], stale) {
                        (Link::Fresh, true) => {
                            out.events.push(AgentEvent::NeighbourStale { neighbour, age });
                            self.links[k] = Link::Stale;
                        }
                        (Link::Stale, false) | (Link::Missing { reported: true }, false) => {
                            out.events.push(AgentEvent::NeighbourRecovered { neighbour });
                            self.links[k] = Link::Fresh;
                        }
                        (Link::Missing { .. }, true) => {
                            out.events.push(AgentEvent::NeighbourStale { neighbour, age });
                            self.links[k] = Link::Stale;
                        }
                        (Link::Missing { reported: false }, false) => self.links[k] = Link::Fresh,
                        _ => {}
                    }
                    // A stale report is left out of ζ_i rather than extrapolated for long: its
                    // held jerk would make the prediction grow cubically. The law then runs on the
                    // remaining links (the graph minus that edge).
                    if !stale && !r.hovering {
                        zeta.add_difference(&own, &r.relative_state_at(t));
                    }
                }
            }
        }
        if self.params.leader_link {
            let (x0, _) = self.leader.sample(t);
            zeta.add_difference(&own, &x0);
        }
        let c = self.params.law.evaluate(&zeta);
        if let Some(JerkGuard { requested, applied, linear_part }) = c.guard {
            out.events.push(AgentEvent::JerkGuard { requested, applied, linear_part });
        }
        c.jerk
    }

    /// The steps of the epoch since its start, if an epoch is running.
    fn epoch_step(&self, t: f64) -> Option<(u64, u32)> {
        let rp = self.params.regions.as_ref()?;
        let cs = self.cycle.as_ref()?;
        let e = self.region.last_epoch?;
        let s = ((t - e as f64 * rp.period) / cs.p.control_period).round();
        (s >= 0.0).then_some((e, s as u32))
    }

    /// The finished common region of epoch `epoch`, as the planners and the verdict take it.
    fn region_of(&self, epoch: u64) -> Option<&CommonSnapshot> {
        self.region.common.as_ref().filter(|c| c.epoch == epoch)
    }

    /// Steps 3–5 of Sect. 3.2 (module docs of [`crate::cycle`]).
    fn cycle_step(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        let t = input.t;
        let Some((epoch, s)) = self.epoch_step(t) else { return };
        let (commit_steps, dt) = {
            let cs = self.cycle.as_ref().expect("cycle");
            (cs.p.commit_steps, cs.p.control_period)
        };
        // Own proposal once this epoch's region is there.
        let need = self.cycle.as_ref().is_some_and(|c| c.agreement.as_ref().is_none_or(|a| a.epoch() != epoch));
        if need && s < commit_steps && self.region_of(epoch).is_some() {
            let t_commit = self.region_of(epoch).map_or(t, |c| c.t0) + commit_steps as f64 * dt;
            let own = self.own_proposal(epoch, t_commit, &input.measured, out);
            self.cycle.as_mut().expect("cycle").agreement = Some(Agreement::new(own));
        }
        if s == commit_steps && self.cycle.as_ref().is_some_and(|c| c.committed != Some(epoch)) {
            self.commit(epoch, t, &input.measured, input.view, out);
        }
        let me = self.params.id;
        let cs = self.cycle.as_mut().expect("cycle");
        if let Some(a) = cs.agreement.as_mut().filter(|a| a.epoch() == epoch) {
            if s < commit_steps {
                // Sent again every other step: a lost copy is not the last word (the flood
                // must reach everyone by the commit; duplicates change nothing).
                if s % 2 == 0 {
                    a.refresh();
                }
                if let Some(p) = a.outgoing() {
                    out.outbox.push(Message::new(me, Payload::Proposal(p)));
                }
            }
        }
        if !cs.relay.is_empty() {
            let list = std::mem::take(&mut cs.relay);
            out.outbox.push(Message::new(me, Payload::Paths(list)));
        }
    }

    fn own_proposal(&mut self, epoch: u64, t_commit: f64, measured: &State, out: &mut AgentOutput) -> Proposal {
        let me = self.params.id;
        let heard = AgentSet::only(me);
        // Switching and goal seeking plan in own regions: there is no common region to cover.
        let complete = self.mode != Mode::Consensus
            || self
                .region
                .common
                .as_ref()
                .is_some_and(|c| c.epoch == epoch && c.coverage.contains_all(&self.required()));
        let rejoining = self.rejoin.is_some();
        let formations = &self.params.formations;
        let cs = self.cycle.as_mut().expect("cycle");
        let snap = self.region.common.as_ref().expect("region of this epoch");
        if self.mode != Mode::Consensus || rejoining {
            // Switching: no leader plan to offer. Rejoining: the leader copy is not the
            // team's, so the agent abstains (an empty candidate never beats a real one).
            // A rejoining agent takes no part in a switch: it does not hold the others back.
            let ready = rejoining || cs.p.target_set.contains(measured, &cs.goal);
            return Proposal {
                candidate: Candidate {
                    epoch,
                    cost: 0.0,
                    origin: me,
                    t0: t_commit,
                    start: State::at_rest(cs.c),
                    step: 1.0,
                    jerks: Vec::new(),
                },
                verdict: crate::message::Verdict { along: 0, at: vec![None; formations.len()] },
                ready,
                heard,
                complete,
            };
        }
        let (x0, _) = self.leader.sample(t_commit);
        let targets = self.leader.targets();
        let target = targets.get(self.leader.current_target()).or(targets.last()).copied().unwrap_or(x0.p);
        let limits = self.params.leader_limits;
        let prediction = epoch.is_multiple_of(cs.p.prediction_every.max(1));
        let m = formations.len();
        if cs.leader_caches.len() != m + 1 {
            cs.leader_caches = (0..=m).map(|_| SolverCache::default()).collect();
        }
        // One leader MPC inside a region (the common one, or a formation's footprint in it).
        let solve = |region: &HeldRegion, cache: &mut SolverCache| {
            let problem =
                LeaderProblem { t0: t_commit, start: x0, target, limits, region: region.for_plan(t_commit - snap.t0) };
            let plan = plan_leader_cached(&problem, &cs.p.leader_mpc, &mut cache.0);
            match (&plan.status, plan.trajectory) {
                (PlanStatus::Solved, Some(tr)) => Ok((tr, plan.cost)),
                (status, _) => Err(format!("{status:?}")),
            }
        };
        // The leader alone (step 3 of the paper: its own volume only) — the progress a
        // formation is measured against.
        let reference = solve(&snap.region, &mut cs.leader_caches[m]);
        let d0 = (x0.p - target).norm();
        let d_ref = reference.as_ref().map_or(d0, |(tr, _)| (tr.final_state().p - target).norm());
        // A formation keeps up when its footprint plan makes at least half the leader's
        // progress towards the target (less 5 cm), so a corridor it cannot enter shows — or a
        // quarter of what the leader could do in free space: a large formation is held back by
        // the edge of what its rear agents see, which the leader alone is not, and that is no
        // reason to give it up.
        let free_progress = 0.25 * limits.v_max * cs.p.leader_mpc.horizon;
        let keeps_up = |tr: &Trajectory| {
            let gained = d0 - (tr.final_state().p - target).norm();
            gained >= 0.5 * (d0 - d_ref) - 0.05 || gained >= free_progress.min(0.5 * d0)
        };
        let cur = cs.formation;
        let mut order = vec![cur];
        let by_priority = {
            let mut o: Vec<FormationId> = (0..m as u32).map(FormationId).collect();
            o.sort_by(|a, b| formations[b.0 as usize].priority.cmp(&formations[a.0 as usize].priority).then(a.cmp(b)));
            o
        };
        let cur_pri = formations[cur.0 as usize].priority;
        if prediction {
            order.extend(by_priority.iter().copied().filter(|f| formations[f.0 as usize].priority > cur_pri));
        }
        let mut along = 0u32;
        let mut at = vec![None; m];
        let mut chosen: Option<(Trajectory, f64)> = None;
        let mut k = 0;
        while k < order.len() {
            let f = order[k];
            k += 1;
            let fp = footprint(&snap.region, &formations[f.0 as usize].offsets, cs.p.fit_margin);
            // Another template that does not fit where the leader is may fit where the leader
            // alone would be at the end of the horizon: the paper's own test, c(t0 + Δt3).
            let end = reference.as_ref().ok().map(|(tr, _)| tr.final_state().p);
            if f != cur && !fp.contains(&x0.p, 0.0) {
                if let Some(e) = end.filter(|e| fp.contains(e, 0.0)) {
                    at[f.0 as usize] = Some(e);
                    along |= 1 << f.0;
                }
            } else if fp.contains(&x0.p, 0.0) {
                at[f.0 as usize] = Some(x0.p);
                if let Ok((tr, cost)) = solve(&fp, &mut cs.leader_caches[f.0 as usize]) {
                    if keeps_up(&tr) {
                        along |= 1 << f.0;
                        if f == cur {
                            chosen = Some((tr, cost));
                        }
                    }
                }
            }
            if along & (1 << cur.0) == 0 && along != 0 {
                break;
            }
            // The current formation does not keep up: look for the best one that does.
            if k == order.len() && along == 0 {
                let more: Vec<FormationId> = by_priority.iter().copied().filter(|g| !order.contains(g)).collect();
                order.extend(more);
            }
        }
        let (traj, cost) = match (chosen, reference) {
            (Some(c), _) => c,
            (None, Ok(r)) => r,
            (None, Err(reason)) => {
                // No plan at all: the leader brakes. The formation is kept if it fits along the
                // braking path (checked in continuous time on the Bézier control points).
                out.events.push(AgentEvent::LeaderBraking { epoch, reason });
                let tr = braking(t_commit, &x0, &limits, &cs.p.leader_mpc).0;
                let v = cycle::verdict(&tr, &snap.region.view(snap.t0), formations, cs.p.fit_margin);
                along |= v.along & (1 << cur.0);
                (tr, f64::INFINITY)
            }
        };
        let verdict = crate::message::Verdict { along, at };
        let mut candidate = cycle::path_message(epoch, me, &traj).unwrap_or(Candidate {
            epoch,
            cost,
            origin: me,
            t0: t_commit,
            start: x0,
            step: 1.0,
            jerks: Vec::new(),
        });
        candidate.cost = cost;
        Proposal { candidate, verdict, ready: false, heard, complete }
    }

    /// Applies the agreement at t_k + Δt1 (step 5).
    fn commit(&mut self, epoch: u64, t: f64, measured: &State, view: Option<&SensorView>, out: &mut AgentOutput) {
        let prediction = {
            let cs = self.cycle.as_mut().expect("cycle");
            cs.committed = Some(epoch);
            epoch.is_multiple_of(cs.p.prediction_every.max(1))
        };
        let agreed = self
            .cycle
            .as_ref()
            .and_then(|c| c.agreement.as_ref().filter(|a| a.epoch() == epoch))
            .map(|a| a.proposal().clone());
        let mode_before = self.mode;
        let required = self.required();
        let view_ok = agreed.as_ref().is_some_and(|p| p.complete && p.heard.contains_all(&required));
        if self.rejoin.is_some() {
            if self.try_rejoin(epoch, t, agreed.as_ref().filter(|_| view_ok), out) {
                if let Some(view) = view {
                    self.own_region_now(epoch, t, measured, view, out);
                }
                self.plan_own(epoch, t, measured, out);
            }
            return;
        }
        let (origin, cost, along) = agreed
            .as_ref()
            .map_or((self.params.id, f64::INFINITY, 0), |p| (p.candidate.origin, p.candidate.cost, p.verdict.along));
        let decision: &str = match self.mode {
            Mode::Consensus => {
                let Some(p) = agreed else {
                    // No agreement this epoch (no region): brake the leader, keep the formation.
                    self.brake_leader(t, epoch, "no agreement this epoch".into(), out);
                    self.push_decision(epoch, mode_before, "keep", origin, cost, along, out);
                    return;
                };
                let alarmed = self.alarm.is_some_and(|a| a >= t - self.params.planner_period);
                if !view_ok || alarmed {
                    // Lost or late messages: the agreement may rest on a region larger than the
                    // true common region, or miss someone's plan. Make no new decision: keep the
                    // plan committed last while it lasts, else brake the leader.
                    let missing = required.members().filter(|m| !p.heard.contains(*m)).map(|m| m.0).collect();
                    out.events.push(AgentEvent::ViewIncomplete { epoch, missing, regions_complete: p.complete });
                    let period = self.params.planner_period;
                    if self.leader.plan().end_time() < t + 2.0 * period {
                        self.brake_leader(t, epoch, "incomplete view".into(), out);
                    }
                    self.push_decision(epoch, mode_before, "hold", origin, cost, along, out);
                    return;
                }
                // A decided commit ends an emergency stop: the formation resumes (with the
                // leader at rest where its copies braked to) or a planner takes over.
                self.stop = None;
                // The consensus law does not avoid the others: it flies a formation only when the
                // whole team flies it. With a member down (not heard of by anyone in the agreed
                // view), its vehicle stands where the formation would go, so the team goal-seeks
                // with the planners, which keep clear of it (its stop is relayed to everyone).
                let whole_team = (0..self.heard_at.len()).all(|k| p.heard.contains(AgentId::from_index(k)));
                let cs = self.cycle.as_mut().expect("cycle");
                let d = match cs.p.baseline {
                    Baseline::Framework => {
                        match cycle::decide(
                            &self.params.formations,
                            cs.formation,
                            &p.verdict,
                            prediction,
                            &mut cs.selector,
                        ) {
                            Decision::Keep if !whole_team => Decision::GoalSeek,
                            d => d,
                        }
                    }
                    Baseline::ConsensusOnly => Decision::Keep,
                    Baseline::MpcOnly => Decision::GoalSeek,
                };
                match d {
                    Decision::Keep => {
                        let tr = cycle::candidate_trajectory(&p.candidate);
                        if tr.segments().is_empty() {
                            self.leader.park(t, self.leader.sample(t).0.p);
                        } else {
                            self.leader.adopt(&tr);
                        }
                        "keep"
                    }
                    Decision::Switch { to, c } => {
                        self.start_switch(epoch, t, to, c, false, out);
                        "switch"
                    }
                    Decision::GoalSeek => {
                        let best = cycle::best_template(&self.params.formations);
                        let targets = self.leader.targets();
                        let c = targets
                            .get(self.leader.current_target())
                            .or(targets.last())
                            .copied()
                            .unwrap_or(self.leader.sample(t).0.p);
                        self.start_switch(epoch, t, best, c, true, out);
                        "goal_seek"
                    }
                }
            }
            Mode::Switching | Mode::GoalSeeking => {
                if view_ok && agreed.is_some_and(|p| p.ready) {
                    self.finish_switch(t, measured, out);
                    "complete"
                } else {
                    self.plan_own(epoch, t, measured, out);
                    "continue"
                }
            }
        };
        self.push_decision(epoch, mode_before, decision, origin, cost, along, out);
        if self.mode != Mode::Consensus && decision != "continue" {
            if let Some(view) = view {
                self.own_region_now(epoch, t, measured, view, out);
            }
            self.plan_own(epoch, t, measured, out);
        }
    }

    /// A restarted agent at a commit. It cannot fly back into its slot with the consensus law
    /// (that law does not avoid the others), so it hovers, kept out of the others' way, until
    /// the team next switches formation or goes goal seeking on a complete agreement: then it
    /// takes the formation its neighbours report and joins the switch, whose planner brings
    /// every agent, itself included, to its slot without collisions.
    fn try_rejoin(&mut self, epoch: u64, t: f64, agreed: Option<&Proposal>, out: &mut AgentOutput) -> bool {
        let me = self.params.id;
        let plan = agreed.filter(|p| !p.candidate.jerks.is_empty());
        let formation = self
            .reports
            .iter()
            .flatten()
            .map(|r| r.formation)
            .max_by_key(|f| self.reports.iter().flatten().filter(|r| r.formation == *f).count());
        let (Some(p), Some(f)) = (plan, formation) else {
            self.push_decision(epoch, self.mode, "wait", me, f64::INFINITY, 0, out);
            return false;
        };
        let prediction = epoch.is_multiple_of(self.cycle.as_ref().map_or(1, |c| c.p.prediction_every.max(1)));
        let cs = self.cycle.as_mut().expect("cycle");
        cs.formation = f;
        cs.slots = (0..cs.slots.len()).collect();
        let d = match cs.p.baseline {
            Baseline::Framework => cycle::decide(&self.params.formations, f, &p.verdict, prediction, &mut cs.selector),
            Baseline::ConsensusOnly => Decision::Keep,
            Baseline::MpcOnly => Decision::GoalSeek,
        };
        let (to, c, goal_seek) = match d {
            Decision::Keep => {
                self.push_decision(epoch, self.mode, "wait", me, f64::INFINITY, 0, out);
                return false;
            }
            Decision::Switch { to, c } => (to, c, false),
            Decision::GoalSeek => {
                let targets = self.leader.targets();
                let c = targets
                    .get(self.leader.current_target())
                    .or(targets.last())
                    .copied()
                    .unwrap_or(p.candidate.start.p);
                (cycle::best_template(&self.params.formations), c, true)
            }
        };
        // The team's leader, then the switch as every other agent starts it.
        self.leader.adopt(&cycle::candidate_trajectory(&p.candidate));
        self.offset = self.params.formations[f.0 as usize].offset(me.index());
        self.rejoin = None;
        out.events.push(AgentEvent::Rejoined { formation: self.params.formations[to.0 as usize].name.clone() });
        self.start_switch(epoch, t, to, c, goal_seek, out);
        self.push_decision(
            epoch,
            Mode::Consensus,
            "rejoin",
            p.candidate.origin,
            p.candidate.cost,
            p.verdict.along,
            out,
        );
        true
    }

    #[allow(clippy::too_many_arguments)]
    fn push_decision(
        &self,
        epoch: u64,
        mode: Mode,
        decision: &str,
        origin: AgentId,
        cost: f64,
        along: u32,
        out: &mut AgentOutput,
    ) {
        let f = self.formation();
        out.events.push(AgentEvent::CycleDecision {
            epoch,
            mode,
            decision: decision.into(),
            formation: self.params.formations[f.0 as usize].name.clone(),
            origin,
            cost,
            along,
        });
    }

    /// Starts a switch to `to` around `c` (or goal seeking: the best template at the target).
    fn start_switch(&mut self, epoch: u64, t: f64, to: FormationId, c: Vec3, goal_seek: bool, out: &mut AgentOutput) {
        let me = self.params.id.index();
        let leader_plan = self.leader.plan().clone();
        let x0 = self.leader.sample(t).0;
        let formations = &self.params.formations;
        let hovering = self.fixed_paths();
        let cs = self.cycle.as_mut().expect("cycle");
        let from = cs.formation;
        let old = &formations[from.0 as usize];
        let new = &formations[to.0 as usize];
        // Everyone's path so far, as every agent predicts it from shared data: the leader's
        // plan moved by the slot offset (identical at every agent, so the first corridors are
        // the same planes on both sides) — except a hovering or lost neighbour, which is where
        // it stops, and an agent counted lost whose stop was relayed, which keeps that.
        for (j, path) in cs.paths.iter_mut().enumerate() {
            let hold = hovering.iter().find(|(k, _)| *k == j).map(|(_, tr)| tr.clone());
            let relayed = path.as_ref().filter(|(_, real, _)| *real && self.lost.get(j).copied().unwrap_or(false));
            *path = match (hold, relayed) {
                (Some(tr), _) => Some((epoch, true, tr)),
                (None, Some(p)) => Some(p.clone()),
                (None, None) => Some((epoch, false, leader_plan.shifted(&old.offset(cs.slots[j])))),
            };
        }
        cs.own_plan = None;
        let slots = if cs.p.assign_slots {
            let at: Vec<Vec3> = cs.slots.iter().map(|&k| x0.p + old.offset(k)).collect();
            crate::formation::assign_slots(&at, &new.slots(&c))
        } else {
            (0..cs.slots.len()).collect()
        };
        cs.goal = c + new.offset(slots[me]);
        cs.c = c;
        cs.started = t;
        cs.monitor = cs.p.deadlock.for_agent(me);
        out.events.push(if goal_seek {
            AgentEvent::GoalSeekingStarted { goal: [cs.goal.x, cs.goal.y, cs.goal.z] }
        } else {
            AgentEvent::SwitchStarted {
                from: old.name.clone(),
                to: new.name.clone(),
                c: [c.x, c.y, c.z],
                slot: slots[me],
            }
        });
        self.offset = new.offset(slots[me]);
        cs.target = Some((to, slots));
        self.mode = if goal_seek { Mode::GoalSeeking } else { Mode::Switching };
        // The reference point: the leader waits at rest at c for the consensus law to resume.
        self.leader.park(t, c);
    }

    fn finish_switch(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let cs = self.cycle.as_mut().expect("cycle");
        let Some((to, slots)) = cs.target.take() else { return };
        cs.formation = to;
        cs.slots = slots;
        cs.own_plan = None;
        cs.selector = FormationSelector::new(cs.p.hysteresis);
        out.events.push(AgentEvent::SwitchCompleted {
            formation: self.params.formations[to.0 as usize].name.clone(),
            started: cs.started,
            distance: (measured.p - cs.goal).norm(),
            speed: measured.v.norm(),
            accel: measured.a.norm(),
        });
        self.mode = Mode::Consensus;
        self.leader.park(t, cs.c);
    }

    /// Grows the agent's own region around itself (towards its goal) from the view at the
    /// commit instant, so that the first switching plan does not wait for the next epoch.
    fn own_region_now(&mut self, epoch: u64, t: f64, measured: &State, view: &SensorView, out: &mut AgentOutput) {
        let (Some(rp), Some(cs)) = (self.params.regions.as_ref(), self.cycle.as_ref()) else { return };
        let rr = (rp.vehicle_radius - rp.spec.inflate).max(0.0);
        match grow(&rp.spec, view, &measured.p, Some(&cs.goal), &[]) {
            Ok((region, _)) => {
                let region = match region {
                    LocalRegion::D3(r) => HeldRegion::D3(r.polytope.shrunk_by(rr)),
                    LocalRegion::D4(r) => HeldRegion::D4(r.polytope.shrunk_by(rr)),
                };
                self.region.common = Some(CommonSnapshot {
                    epoch,
                    t0: t,
                    seed: measured.p,
                    region,
                    rounds: 0,
                    coverage: AgentSet::only(self.params.id),
                });
            }
            Err(e) => out.events.push(AgentEvent::RegionFailed { epoch, reason: e.to_string() }),
        }
    }

    /// Plans this agent's own path (switching or goal seeking) from its measured state.
    fn plan_own(&mut self, epoch: u64, t: f64, measured: &State, out: &mut AgentOutput) {
        let me = self.params.id;
        let someone_down = self.relay_down(epoch, t);
        let snap = self.region.common.as_ref().filter(|c| c.epoch == epoch);
        let cs = self.cycle.as_mut().expect("cycle");
        let (goal, detour) = cs.monitor.goal(t, &measured.p, &cs.goal, &cs.p.target_set);
        if detour {
            out.events.push(AgentEvent::DeadlockDetour { distance: (measured.p - cs.goal).norm() });
        }
        let previous = match (&cs.own_plan, &cs.paths[me.index()]) {
            (Some(p), _) => p.clone(),
            (None, Some((_, _, p))) => p.clone(),
            (None, None) => Trajectory::hold(t, *measured),
        };
        let mut others: Vec<(AgentId, &Trajectory)> = Vec::with_capacity(cs.paths.len());
        // Corridor planes are safe when both agents cut them from the same two previous plans
        // (Park & Kim). Without j's latest plan, the plane cut here is not the one j cuts, and
        // two new plans on the two sides of two different planes can meet (a 30 % loss run of
        // the 16-agent forest did: 0.04 m). A kept plan is safe whatever j does: j's new plan
        // keeps r + margin/2 on its side of the plane through the two previous plans, and the
        // kept one lies at least as far on the other. So an agent that lacks the latest plan of
        // one that may come within reach over the horizon keeps its plan (and sends it again
        // under this epoch, so that the others have it as latest).
        let reach_speed = 2.0 * self.params.limits.v_max;
        let mut stale_near: Option<AgentId> = None;
        for (j, path) in cs.paths.iter().enumerate() {
            if j == me.index() {
                continue;
            }
            if let Some((e, _, p)) = path {
                if *e + 1 < epoch {
                    out.events.push(AgentEvent::PathStale { other: AgentId::from_index(j) });
                    // j is within 2·v_max·age of where its old plan says (both started from the
                    // same state), and both move at most v_max over the horizon.
                    let age = (t - p.start_time()).max(0.0);
                    let reach = reach_speed * (cs.p.switch.mpc.horizon + age) + 2.0 * cs.p.radius + cs.p.margin;
                    if stale_near.is_none() && (p.state_at(t).p - measured.p).norm() < reach {
                        stale_near = Some(AgentId::from_index(j));
                    }
                }
                others.push((AgentId::from_index(j), p));
            }
        }
        let plan = match (stale_near, snap) {
            (Some(other), _) => {
                out.events.push(AgentEvent::PlanKept { epoch, other });
                None
            }
            (None, Some(snap)) => {
                let region = snap.region.for_plan(t - snap.t0);
                let pr = SwitchProblem {
                    me,
                    t0: t,
                    start: *measured,
                    slot: goal,
                    limits: self.params.limits,
                    region,
                    previous: &previous,
                    neighbours: &others,
                    radius: cs.p.radius,
                    margin: cs.p.margin,
                };
                let (plan, _) = plan_switch_cached(&pr, &cs.p.switch, &mut cs.switch_cache.0);
                match (plan.status, plan.trajectory) {
                    (PlanStatus::Solved, Some(tr)) => Some(tr),
                    (status, _) => {
                        out.events.push(AgentEvent::PathPlanFailed { epoch, reason: format!("{status:?}") });
                        None
                    }
                }
            }
            (None, None) => {
                out.events.push(AgentEvent::PathPlanFailed { epoch, reason: "no region this epoch".into() });
                None
            }
        };
        let own = match (plan, cs.own_plan.take()) {
            (Some(p), _) => p,
            // Keep flying the previous plan: it ends at rest and keeps to its corridors.
            (None, Some(prev)) => prev,
            // No plan yet: keep to the path every other agent predicted for this one (the
            // leader's plan moved by the slot offset, whose corridors they planned against),
            // flown from the measured state. Braking instead would leave that path and could
            // meet a neighbour; it is the last resort.
            // (Not when a neighbour is down: the formation's path may run into its vehicle.)
            (None, None) => match &cs.paths[me.index()] {
                Some((_, false, predicted)) if predicted.end_time() > t && !someone_down => {
                    // ...then brake at its end, so that it ends at rest like every plan.
                    let mut follow = predicted.restarted(t, *measured);
                    let tail =
                        braking(follow.end_time(), &follow.final_state(), &self.params.limits, &cs.p.switch.mpc).0;
                    follow.append(&tail);
                    follow
                }
                _ => braking(t, measured, &self.params.limits, &cs.p.switch.mpc).0,
            },
        };
        if let Some(msg) = cycle::path_message(epoch, me, &own) {
            out.outbox.push(Message::new(me, Payload::Paths(vec![msg])));
        }
        cs.own_plan = Some(own);
    }

    fn send_batch(&mut self, out: &mut AgentOutput) {
        let Some(x) = &mut self.region.exchange else { return };
        if let Some(batch) = x.outgoing() {
            let msg = Message::new(self.params.id, Payload::Planes(batch));
            x.record_bytes(msg.wire_len());
            out.outbox.push(msg);
        }
    }

    /// Algorithm 1 over the steps: a round closes one step after its batch was sent (the
    /// neighbours' batches of that round are in this step's inbox); a new epoch grows the own
    /// region from the view and sends round 1.
    fn region_step(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        let Some(rp) = self.params.regions.clone() else { return };
        let deliveries = self.params.neighbours.len();
        if let Some(x) = &mut self.region.exchange {
            if let Some(stats) = x.end_round() {
                out.events.push(AgentEvent::round(x.epoch(), &stats, deliveries));
            }
            if x.is_complete() {
                self.finish_exchange(&rp, out);
            } else {
                self.send_batch(out);
            }
        }
        let Some(epoch) = self.epoch_at(input.t) else { return };
        let Some(view) = input.view else {
            out.events.push(AgentEvent::RegionFailed { epoch, reason: "no sensor view was given".into() });
            self.region.last_epoch = Some(epoch);
            return;
        };
        if let Some(x) = self.region.exchange.take() {
            out.events.push(AgentEvent::RegionIncomplete { epoch: x.epoch(), rounds_done: x.rounds_done() });
        }
        self.region.last_epoch = Some(epoch);
        // Consensus flight: every agent seeds with the leader (so the regions intersect around
        // it). Switching / goal seeking: each agent plans in its own region, seeded where it is
        // and towards its goal, and runs no exchange.
        let own_region = self.cycle.as_ref().filter(|_| self.mode != Mode::Consensus).map(|c| c.goal);
        let rounds = if own_region.is_some() { 0 } else { rp.rounds };
        let (seed, ahead) = match own_region {
            Some(goal) => (input.measured.p, Some(goal)),
            None => {
                let x0 = self.leader.sample(input.t).0.p;
                let ahead = if self.cycle.is_some() {
                    // Where the leader would be after Δt3 heading straight for its target at
                    // v0_max: the region then reaches towards the target whenever that segment
                    // is free (a corridor on the way shows up in the region), and is grown from
                    // the leader alone otherwise. The planned trajectory would not do: it was
                    // planned inside the previous region and never looks past it.
                    let targets = self.leader.targets();
                    targets.get(self.leader.current_target()).or(targets.last()).map(|g| {
                        let d = g - x0;
                        let reach = self.params.leader_limits.v_max * rp.horizon;
                        if d.norm() <= reach {
                            *g
                        } else {
                            x0 + d * (reach / d.norm())
                        }
                    })
                } else {
                    Some(self.leader.sample(input.t + rp.horizon).0.p)
                };
                (x0, ahead.filter(|_| rp.seed_ahead))
            }
        };
        let x0 = State::at_rest(seed);
        let seen = view.obstacles.len() + view.points.len();
        // The formation's slots as further seeds, so that the region holds the formation where
        // it flies (a line half out of a corridor, say).
        let slots: Vec<Vec3> = match &self.cycle {
            Some(cs) if own_region.is_none() => {
                let f = &self.params.formations[cs.formation.0 as usize];
                cs.slots.iter().map(|&k| x0.p + f.offset(k)).collect()
            }
            _ => Vec::new(),
        };
        // Neighbours counted lost are kept out of the region (the graph loses them, the map
        // does not): a box around where they were last heard of, grown by how far their
        // flight controller can still carry them while braking and by their radius.
        let lost = self.lost_neighbours(input.t, rp.vehicle_radius, &input.measured.p);
        let with_lost;
        let view = if lost.is_empty() {
            view
        } else {
            with_lost = {
                let mut v = view.clone();
                v.obstacles.extend(lost);
                v
            };
            &with_lost
        };
        let own = match grow(&rp.spec, view, &x0.p, ahead.as_ref(), &slots) {
            Ok((region, seed_ahead)) => {
                let (faces, volume, iterations) = match &region {
                    LocalRegion::D3(r) => (r.polytope.faces(), r.ellipsoid.volume(), r.iterations),
                    LocalRegion::D4(r) => (r.polytope.faces(), r.ellipsoid.volume(), r.iterations),
                };
                out.events.push(AgentEvent::RegionGrown { epoch, faces, volume, iterations, seed_ahead, seen });
                region
            }
            Err(e) => {
                // Nothing is known to be free: the agent takes part with an empty region, so
                // the obstacles only it sees cannot be missing from the team's region (the
                // common region of this epoch is then empty, which the planners see).
                out.events.push(AgentEvent::RegionFailed { epoch, reason: e.to_string() });
                let mut empty = rp.spec.domain_3d(&view.origin);
                empty.push(-Vec3::x(), -(rp.spec.bounds_max.x + 1.0));
                match rp.spec.space {
                    crate::region::local::RegionSpace::Space => LocalRegion::D3(crate::region::iris::Region {
                        polytope: empty,
                        ellipsoid: crate::geometry::Ellipsoid::ball(x0.p, 0.0),
                        iterations: 0,
                    }),
                    crate::region::local::RegionSpace::PositionTime { .. } => {
                        let p4 = HPolytope::<4>::new(
                            empty.a.iter().map(|a| nalgebra::Vector4::new(a.x, a.y, a.z, 0.0)).collect(),
                            empty.b.clone(),
                        );
                        let d = nalgebra::Vector4::new(x0.p.x, x0.p.y, x0.p.z, 0.0);
                        LocalRegion::D4(crate::region::iris::Region {
                            polytope: p4,
                            ellipsoid: crate::geometry::Ellipsoid::ball(d, 0.0),
                            iterations: 0,
                        })
                    }
                }
            }
        };
        self.region.exchange = Some(match own {
            LocalRegion::D3(r) => Exchange::D3(CommonRegion::new(epoch, self.params.id, &r.polytope, rounds)),
            LocalRegion::D4(r) => Exchange::D4(CommonRegion::new(epoch, self.params.id, &r.polytope, rounds)),
        });
        self.region.running = Some((epoch, input.t, x0.p));
        if rounds == 0 {
            self.finish_exchange(&rp, out);
        } else {
            self.send_batch(out);
        }
    }

    fn finish_exchange(&mut self, rp: &AgentRegionParams, out: &mut AgentOutput) {
        let Some(x) = self.region.exchange.take() else { return };
        let Some((epoch, t0, seed)) = self.region.running.take() else { return };
        // Regions grown with inflated obstacles are already for the centre.
        let r = (rp.vehicle_radius - rp.spec.inflate).max(0.0);
        let (region, faces, seed_inside) = match &x {
            Exchange::D3(c) => {
                let p = c.held().shrunk_by(r);
                let inside = p.contains(&seed, 0.0);
                (HeldRegion::D3(p), c.held().faces(), inside)
            }
            Exchange::D4(c) => {
                let p = c.held().shrunk_by(r);
                let inside = p.contains(&nalgebra::Vector4::new(seed.x, seed.y, seed.z, 0.0), 0.0);
                (HeldRegion::D4(p), c.held().faces(), inside)
            }
        };
        let rounds = x.rounds_done();
        out.events.push(AgentEvent::RegionCommon { epoch, faces, rounds, seed_inside });
        let coverage = x.coverage().clone();
        self.region.common = Some(CommonSnapshot { epoch, t0, seed, region, rounds, coverage });
    }
}
