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
use crate::graph::AgentId;
use crate::leader::{LeaderEvent, LeaderPlanner, StraightLinePlanner, VirtualLeader};
use crate::message::{Message, Payload, StateReport, WIRE_VERSION};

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
            Payload::Planes(_) => {}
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
    }
}
