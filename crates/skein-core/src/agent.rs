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
use crate::dynamics::{Limits, State, Vec3};
use crate::formation::{FormationId, FormationTemplate};
use crate::geometry::HPolytope;
use crate::graph::AgentId;
use crate::leader::{LeaderEvent, LeaderPlanner, StraightLinePlanner, VirtualLeader};
use crate::message::{Message, Payload, PlaneBatch, StateReport, WIRE_VERSION};
use crate::region::common::{BatchRejected, CommonRegion, RoundStats};
use crate::region::local::{grow, LocalRegion, RegionSpec};
use crate::region::sensing::SensorView;

/// What an agent is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Keeping the formation with the consensus law (12).
    Consensus,
}

impl Mode {
    /// Lower-case name as written to trajectory.csv.
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::Consensus => "consensus",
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
#[derive(Debug, Clone, PartialEq)]
pub enum HeldRegion {
    /// 3-D.
    D3(HPolytope<3>),
    /// 4-D position-time (time from the epoch start).
    D4(HPolytope<4>),
}

/// The latest finished common region of an agent.
#[derive(Debug, Clone, PartialEq)]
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
    fn receive(&mut self, b: &PlaneBatch) -> Result<(), BatchRejected> {
        match self {
            Exchange::D3(c) => c.receive(b),
            Exchange::D4(c) => c.receive(b),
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
        let agent = Self {
            params,
            offset,
            leader,
            reports: vec![None; n],
            links: vec![Link::Missing { reported: false }; n],
            mode: Mode::Consensus,
            leader_events: Vec::new(),
            region: RegionState { exchange: None, running: None, last_epoch: None, common: None },
        };
        let mut events = Vec::new();
        agent.translate_leader_events(&lev, &mut events);
        (agent, events)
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
        self.epoch_at(t).is_some()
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
                formation: self.params.formation,
                offset: self.offset,
            }),
        )
    }

    fn translate_leader_events(&self, lev: &[LeaderEvent], out: &mut Vec<AgentEvent>) {
        out.extend(lev.iter().map(AgentEvent::from));
    }

    fn receive(&mut self, msg: &Message, events: &mut Vec<AgentEvent>) {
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
            }
            // Leader candidates are used from the receding-horizon cycle on (issue 5).
            Payload::Candidate(_) => {}
            Payload::Planes(b) => {
                let res = match &mut self.region.exchange {
                    Some(x) => x.receive(b),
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

    /// One control step: read the inbox, update the leader, evaluate eq. (12), fill `out`.
    pub fn step(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        out.clear();
        let t = input.t;
        for msg in input.inbox {
            self.receive(msg, &mut out.events);
        }
        self.leader_events.clear();
        let mut lev = std::mem::take(&mut self.leader_events);
        self.leader.update(t, &mut lev);
        self.translate_leader_events(&lev, &mut out.events);
        self.leader_events = lev;

        let mut own = input.measured;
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
                    if !stale {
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
        out.jerk = c.jerk;
        out.outbox.push(self.report(t, &input.measured, c.jerk));
        self.region_step(input, out);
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
        let (x0, _) = self.leader.sample(input.t);
        let ahead = rp.seed_ahead.then(|| self.leader.sample(input.t + rp.horizon).0.p);
        let seen = view.obstacles.len() + view.points.len();
        let own = match grow(&rp.spec, view, &x0.p, ahead.as_ref()) {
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
            LocalRegion::D3(r) => Exchange::D3(CommonRegion::new(epoch, &r.polytope, rp.rounds)),
            LocalRegion::D4(r) => Exchange::D4(CommonRegion::new(epoch, &r.polytope, rp.rounds)),
        });
        self.region.running = Some((epoch, input.t, x0.p));
        if rp.rounds == 0 {
            self.finish_exchange(&rp, out);
        } else {
            self.send_batch(out);
        }
    }

    fn finish_exchange(&mut self, rp: &AgentRegionParams, out: &mut AgentOutput) {
        let Some(x) = self.region.exchange.take() else { return };
        let Some((epoch, t0, seed)) = self.region.running.take() else { return };
        let r = rp.vehicle_radius;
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
        self.region.common = Some(CommonSnapshot { epoch, t0, seed, region, rounds });
    }
}
