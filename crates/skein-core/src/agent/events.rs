//! What an agent reports: its modes, why it drops a message, and the events that go to
//! events.jsonl (with the time and the agent's id). The JSON text of every event is part of
//! skein's output format (docs/scenario-format.md), so names here are stable.

use serde::{Deserialize, Serialize};

use crate::cycle::Commit;
use crate::graph::AgentId;
use crate::leader::LeaderEvent;
use crate::region::common::RoundStats;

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
    /// Schema version differs from [`crate::message::WIRE_VERSION`].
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
    /// A map batch of more than [`super::MAP_BATCH`] obstacles, or an obstacle with no points,
    /// too many, or coordinates that are not finite (`agent/known_map.rs`).
    MalformedMap,
    /// Bytes that did not decode as a message, or a message whose sender is not the
    /// publisher it came from (found by the transport, before the agent).
    Undecodable,
    /// An agent id outside 1..=N, or a template id beyond the templates (`agent/admission.rs`).
    BadId {
        /// The id given.
        id: u32,
    },
    /// A time stamp, alarm, plan start or epoch outside the window around the receiver's clock.
    OutOfWindow,
    /// A reported state outside the world bounds or the vehicle limits.
    OutOfRange,
    /// More faces, pieces, paths, set words, verdicts, route points, claims or obstacles than
    /// the stated bound.
    TooLarge,
    /// Not signed by the roster key of the agent it claims to come from, or a kind that sender
    /// may not send (found by the transport, before the agent; docs/network.md, "Security").
    Unauthenticated,
    /// A copy of something already taken, or older than the sender's replay window.
    Replayed,
}

impl DropReason {
    /// Short lower-case name (network.json counts drops by it).
    pub fn kind(&self) -> &'static str {
        match self {
            DropReason::WrongVersion { .. } => "wrong_version",
            DropReason::NotNeighbour => "not_neighbour",
            DropReason::NonFinite => "non_finite",
            DropReason::OutOfOrder => "out_of_order",
            DropReason::WrongEpoch { .. } => "wrong_epoch",
            DropReason::MalformedPlanes => "malformed_planes",
            DropReason::MalformedMap => "malformed_map",
            DropReason::Undecodable => "undecodable",
            DropReason::BadId { .. } => "bad_id",
            DropReason::OutOfWindow => "out_of_window",
            DropReason::OutOfRange => "out_of_range",
            DropReason::TooLarge => "too_large",
            DropReason::Unauthenticated => "unauthenticated",
            DropReason::Replayed => "replayed",
        }
    }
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
    /// The neighbour's state reports arrive later than the cycle is timed for: the 95th
    /// percentile of their age on arrival (arrival time less the report's own stamp, over its
    /// last [`crate::agent::LATENCY_WINDOW`] reports) exceeds the steps a round of Algorithm 1
    /// and a hop of the agreement wait (`timing.link_delay`, docs/cycle.md "Timing"): rounds
    /// and floods will miss its messages, and the team will hold. Set `timing.link_delay` to at
    /// least `p95` less one control period.
    LinkSlow {
        /// The neighbour.
        neighbour: AgentId,
        /// 95th percentile of the report age on arrival, s.
        p95: f64,
        /// The age the cycle is timed for, s.
        budget: f64,
    },
    /// A slow link is back within its budget (its 95th percentile below 80 % of it).
    LinkRecovered {
        /// The neighbour.
        neighbour: AgentId,
        /// 95th percentile of the report age on arrival, s.
        p95: f64,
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
        /// What the commit did ([`Commit`], written as "keep", "switch", "goal_seek",
        /// "continue", "complete", "hold", "rejoin" or "wait").
        decision: Commit,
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
    /// The agent stopped counting on `member` (nothing heard from it, directly or through
    /// others, for `lost_after`): the required set of the agreement shrinks; a neighbour that
    /// was lost is kept out of the regions as an obstacle around its last known position.
    AgentLost {
        /// The member lost (`member`, not `agent`: events.jsonl gives the reporting agent as
        /// `agent`).
        member: u32,
        /// Time since it was last heard of, s.
        silent_for: f64,
    },
    /// An agent counted lost is heard of again.
    AgentBack {
        /// The member heard of again.
        member: u32,
    },
    /// The agent started `distance` m from its slot `slot` (m) in the initial formation, beyond
    /// the start tolerance: it hovers and joins the team at its next switch (the consensus law
    /// would fly it there through whatever lies between).
    OffSlotAtStart {
        /// Distance from the slot, m.
        distance: f64,
        /// The slot, m.
        slot: [f64; 3],
    },
    /// Nobody has mentioned this agent (in a proposal's heard set or a region batch's cover)
    /// for as long as the team takes to count a member lost: its messages do not get through,
    /// and the others now fly around the stop they predict for it. So it stops and hovers where
    /// it is, as a crashed vehicle's failsafe would, and rejoins at the team's next switch once
    /// it is heard again (docs/network.md rule 5).
    Unheard {
        /// Time since another agent last mentioned it, s.
        silent_for: f64,
    },
    /// An agent still flying the formation heard of a switch or goal-seeking phase the others
    /// fly that it did not (a held commit, or someone's decentralised fallback) and joined it
    /// (agent/fallback.rs): the consensus law does not avoid vehicles that fly their own plans.
    SwitchJoined {
        /// When the phase started, s (the slots are assigned from where the formation was then).
        started: f64,
        /// Its reference point, m.
        c: [f64; 3],
        /// Goal seeking (rather than a switch of formation).
        goal_seek: bool,
    },
    /// Decentralised fallback: after this many held commits in a row (no complete view), the
    /// agent goal-seeks on its own, planning its own paths against the others' (agent/fallback.rs).
    Fallback {
        /// Commits held in a row.
        held: u32,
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
    /// The agent's own plan ran into the stop predicted for a neighbour that has just gone
    /// silent, or into a plan another agent braked onto (agent/stop_ahead.rs): it brakes at its
    /// own limits from its measured state and sends that as its plan.
    BrakedForStop {
        /// The silent neighbour, or the agent that braked.
        other: AgentId,
        /// The closest approach of the two, m.
        distance: f64,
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
    /// Goal seeking now ends past the bottleneck, in `formation` around `c` (m), the stage the
    /// team agreed on (agent/guide.rs), not at the target.
    GoalSeekingStaged {
        /// The template formed there.
        formation: String,
        /// Its reference point, m.
        c: [f64; 3],
        /// This agent's new goal, m.
        goal: [f64; 3],
    },
    /// A goal of the placement goal seeking headed for lies in a known obstacle: the team heads
    /// for `formation` around `c` (m) instead, the nearest clear placement to `from` (m), or the
    /// same placement with its blocked goals moved (`shift`), agreed (agent/arrival.rs).
    /// Reaching it is reaching the target.
    GoalMoved {
        /// The template formed there.
        formation: String,
        /// The reference point headed for before, m.
        from: [f64; 3],
        /// The new reference point, m.
        c: [f64; 3],
        /// This agent's new goal, m.
        goal: [f64; 3],
        /// The largest distance of a goal of the placement from its slot around `c`, m (0 unless
        /// single goals were moved because no whole placement within reach was clear).
        shift: f64,
    },
    /// A goal-seeking agent gives way at the passage whose entry is `entry` (m, horizontal) to
    /// `behind`, the first of the claims ahead of it, and waits outside (agent/passage.rs).
    PassageWait {
        /// The passage's entry on this agent's route, m.
        entry: [f64; 2],
        /// The agent with the right of way.
        behind: u32,
    },
    /// A jammed agent got the right of way (agent/give_way.rs): the others move out of its way
    /// until it is through.
    RightOfWay {
        /// Its goal, m.
        to: [f64; 3],
    },
    /// The agent moves out of the way of the holder `to` and waits beside it, at `point` (m),
    /// until the holder is past (agent/give_way.rs).
    GiveWay {
        /// The agent with the right of way.
        to: u32,
        /// Where it waits, m.
        point: [f64; 3],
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
    /// While goal seeking, no route to the goal exists on the map this agent has seen: it aims
    /// straight at the goal (and says so once each time the route is lost).
    RouteNotFound {
        /// The goal, m.
        goal: [f64; 3],
        /// Why.
        reason: String,
    },
    /// The known map reached its bound: this many of the obstacles farthest from the agent
    /// were dropped from it (agent/known_map.rs).
    MapTrimmed {
        /// Obstacles dropped.
        dropped: usize,
    },
    /// The own paths now stand for `period` epochs (agent/pacing.rs): the plans of those
    /// within reach arrive up to `age` s after the commit that made them (1: a link fast
    /// enough for the cycle again).
    PlanPeriod {
        /// Epochs between the own plans.
        period: u64,
        /// The oldest arrival age it covers, s.
        age: f64,
    },
}

/// Region-event payloads are in their own enum-free structs so events.jsonl stays flat.
impl AgentEvent {
    pub(super) fn round(epoch: u64, s: &RoundStats, deliveries: usize) -> Self {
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
