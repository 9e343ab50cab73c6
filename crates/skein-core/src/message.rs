//! Messages between agents (Sect. 3.2: "communication part" of each cycle).
//!
//! Messages are plain serde values so that the same agent code runs over the simulator's
//! in-process network and, later, over Zenoh (postcard-encoded, versioned by [`WIRE_VERSION`]).
//! In the consensus phase each agent broadcasts a [`StateReport`]: its measured state at `stamp`,
//! the jerk it holds from then on, and the formation offset it flies. A receiver extrapolates the
//! report to its own time with the exact zero-order-hold motion, so a report that is one control
//! period old still gives the neighbour's exact current state (in the noise-free simulator).

use serde::{Deserialize, Serialize};

use crate::dynamics::{State, Vec3};
use crate::formation::FormationId;
use crate::graph::{AgentId, AgentSet};

/// Version of the message schema; receivers drop messages of another version.
pub const WIRE_VERSION: u16 = 9;

/// One agent's state broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateReport {
    /// Time the state was measured, s.
    pub stamp: f64,
    /// Measured state at `stamp` (world frame).
    pub state: State,
    /// Jerk commanded from `stamp` on, m/s³.
    pub jerk: Vec3,
    /// Formation the sender flies.
    pub formation: FormationId,
    /// The sender's slot offset Δp_j in that formation, m.
    pub offset: Vec3,
    /// The sender is a restarted agent hovering until it rejoins: it is not in its slot, so
    /// receivers leave it out of the consensus law and keep out of its way.
    #[serde(default)]
    pub hovering: bool,
    /// The latest silence alarm the sender knows of (s): at that time some agent stopped
    /// hearing a neighbour in formation flight, and every agent brakes the leader from that
    /// instant (module docs of `agent`).
    #[serde(default)]
    pub alarm: Option<f64>,
}

impl StateReport {
    /// The sender's state extrapolated to time `t` (s) under its held jerk.
    pub fn state_at(&self, t: f64) -> State {
        self.state.propagate(&self.jerk, t - self.stamp)
    }

    /// The sender's formation-relative state x̂_j = [p_j − Δp_j, v_j, a_j] (eq. 5) at time `t`.
    pub fn relative_state_at(&self, t: f64) -> State {
        let mut x = self.state_at(t);
        x.p -= self.offset;
        x
    }
}

/// A half-space {x : aᵀx ≤ b} on the wire (a has 3 or 4 components: x, y, z (m) and, in
/// position-time, t (s)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Halfspace {
    /// Normal.
    pub a: Vec<f64>,
    /// Offset.
    pub b: f64,
}

/// One round of Algorithm 1: every face of the sender's currently held region (the whole region
/// each round, so that a lost batch is made good by the next and the coverage can be trusted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlaneBatch {
    /// Region epoch (cycle counter; every agent starts epoch k at the same time).
    pub epoch: u64,
    /// 1-based round of Algorithm 1.
    pub round: u32,
    /// Every held face.
    pub planes: Vec<Halfspace>,
    /// The agents whose own regions the sender's region contains now (itself, and everyone
    /// covered by batches it received without a gap). A receiver that gets every batch of a
    /// sender covers what the sender covers: this is how an agent knows its region is the
    /// true common region and not a larger one left by a lost batch.
    pub covers: AgentSet,
}

/// What a message carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    /// A state broadcast (consensus phase).
    State(StateReport),
    /// Faces of the sender's region (Algorithm 1).
    Planes(PlaneBatch),
    /// The sender's view of this cycle's agreement (Sect. 3.2 steps 4–5): the cheapest leader
    /// plan it knows with that plan's formation verdict, and whether everyone it heard from is
    /// inside its switching set.
    Proposal(Box<Proposal>),
    /// Planned trajectories of agents in the switching or goal-seeking modes (the sender's own
    /// and those it relays), for the others' collision-avoidance corridors. Over the network
    /// each carries its author's signature, relayed with it (docs/network.md, "Security").
    Paths(Vec<Candidate>),
    /// Where agents found down stop (at rest there), made by whoever found them down and
    /// relayed: plans *about* an agent, not by it, so that a real plan of the same epoch
    /// replaces them (agent/paths.rs).
    Stops(Vec<Candidate>),
    /// Obstacles of the sender's known map that are new or grew (at most
    /// [`crate::agent::MAP_BATCH`]), for the neighbours' maps (`agent/known_map.rs`).
    Map(Vec<MapEntry>),
}

/// One obstacle of a known map: the convex hull of its footprint seen so far (m, single
/// precision: the route grid's cells are centimetres) and the heights it spans (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapEntry {
    /// The obstacle's id (the sensor's).
    pub source: u32,
    /// Lowest and highest point, m.
    pub z: [f64; 2],
    /// Hull points, counter-clockwise, m.
    pub hull: Vec<[f32; 2]>,
}

/// Which formations fit along a leader plan (Sect. 3.2 step 5), as computed by the agent that
/// made the plan against its common region. Bit f of `along` is set when template f fits at
/// every instant of the plan; `at[f]` is where template f can be formed (the plan's start, or
/// its end as in the paper, whichever fits first), if anywhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Templates that fit along the whole plan (bit per template index).
    pub along: u32,
    /// Reference point c (m) at which each template fits, if any.
    pub at: Vec<Option<Vec3>>,
}

/// One agent's contribution to the agreement of a cycle. Receivers keep the lower-cost
/// candidate (ties: lower origin) with its verdict, and AND the `ready` flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// The candidate leader plan (empty jerks while the team switches).
    pub candidate: Candidate,
    /// The formation verdict of that plan.
    pub verdict: Verdict,
    /// Whether the sender and everyone it has heard from are inside their sets T_i.
    pub ready: bool,
    /// The agents whose proposals this one has merged (itself included).
    pub heard: AgentSet,
    /// Whether the candidate's author held the complete common region (its region covered
    /// every agent it believed alive): the flood prefers such a candidate to any other.
    pub complete: bool,
    /// The members the candidate's author counted on (none counted lost; itself included): the
    /// slots of the current template its verdict fitted. Travels with the candidate. A member
    /// outside it is down: the team may fly on in formation without its slot only when every
    /// agent heard is inside (agent/commit.rs).
    pub members: AgentSet,
    /// The route the candidate's author planned for the leader on its known map, from the
    /// plan's start to the target (m; at most [`ROUTE_POINTS`]; empty: straight at the target).
    /// It travels with the candidate, so every agent holds the route of the plan it adopts.
    pub route: Vec<Vec3>,
    /// Where the team re-forms after the passage ahead that no template fits, as the
    /// candidate's author found it on its route (goal seeking ends there in a formation, not
    /// only at the target); None: at the target.
    pub stage: Option<Stage>,
    /// The goal-seeking agents' claims on the single-file passages next on their routes, one
    /// per agent, by agent id (agent/passage.rs): merged as a union, so every agent holds the
    /// same claims at the commit and gives way by the same order.
    pub passages: Vec<PassageClaim>,
    /// The jammed agents' notes and the right of way's holders' (agent/give_way.rs), one per
    /// agent, by agent id: merged as a union, so every agent picks the same holders.
    pub jams: Vec<JamNote>,
    /// The switch (or goal-seeking phase) that some agent heard is flying, if any: the earliest
    /// of those merged (a total order, so the flood settles on one). An agent still flying the
    /// formation that hears of it joins it (agent/commit.rs): the consensus law does not avoid
    /// the vehicles that fly their own plans.
    pub switch: Option<SwitchNote>,
    /// The agents whose plan of the last commit was their own and was sent (merged as a union).
    /// An agent that has only the prediction of one that planned lacks its plan; of one that
    /// did not (its first plan failed: it follows the prediction) it has it (agent/own_path.rs).
    pub planned: AgentSet,
}

/// A switch or goal-seeking phase as its agents announce it in their proposals, so that an agent
/// that missed its start (a held commit, a decentralised fallback elsewhere) joins the same one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchNote {
    /// The template being formed.
    pub to: FormationId,
    /// Its reference point, m.
    pub c: Vec3,
    /// When it started, s: the slots are assigned from where the formation was then.
    pub started: f64,
    /// Goal seeking (the leader on the target) rather than a switch of formation.
    pub goal_seek: bool,
}

impl SwitchNote {
    /// The earlier of two notes by (start, template, c, kind): a total order.
    pub fn earlier(a: Option<SwitchNote>, b: Option<SwitchNote>) -> Option<SwitchNote> {
        match (a, b) {
            (Some(x), Some(y)) => {
                let key = |n: &SwitchNote| (n.started, n.to.0, n.c.x, n.c.y, n.c.z, n.goal_seek);
                let (kx, ky) = (key(&x), key(&y));
                let order =
                    kx.0.total_cmp(&ky.0)
                        .then(kx.1.cmp(&ky.1))
                        .then(kx.2.total_cmp(&ky.2))
                        .then(kx.3.total_cmp(&ky.3))
                        .then(kx.4.total_cmp(&ky.4))
                        .then(kx.5.cmp(&ky.5));
                Some(if order.is_le() { x } else { y })
            }
            (x, None) => x,
            (None, y) => y,
        }
    }

    /// Whether `other` announces the same phase: the same template around the same point, of
    /// the same kind, whenever it started. Two agents that missed each other's note start the
    /// same phase one or two commits apart; having flown it under one note, an agent must not
    /// fly it again under the other.
    pub fn same_phase(&self, other: &SwitchNote) -> bool {
        self.to == other.to && self.goal_seek == other.goal_seek && (self.c - other.c).norm() <= 1e-9
    }
}

impl Proposal {
    /// Whether every agent the agreement heard is one of the members whose slots the verdict
    /// fitted ([`Proposal::members`]): only then may the consensus law fly the formation.
    pub fn slots_cover_heard(&self) -> bool {
        self.members.contains_all(&self.heard)
    }
}

/// A goal-seeking agent's claim on the next passage on its route too narrow for two vehicles
/// side by side (agent/passage.rs). Single precision: the route grid's cells are centimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PassageClaim {
    /// The claiming agent.
    pub agent: AgentId,
    /// Where the passage begins and ends along the agent's route, m (horizontal).
    pub entry: [f32; 2],
    /// See `entry`.
    pub exit: [f32; 2],
    /// The route's length to the entry, m; inside the passage, minus the length already in it.
    pub to_entry: f32,
    /// The agent has made no progress for its deadlock window, or waits at the passage: the
    /// order is kept on this passage.
    pub jammed: bool,
}

/// A switching or goal-seeking agent's note that it is jammed (no progress for its deadlock
/// window) or holds the right of way (agent/give_way.rs): its way, the straight segment from
/// where it was at the commit to what it aims at, and its rank. Single precision: the way is a
/// choice of who gives way, not a plan (plans keep every agent safe whatever it says).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JamNote {
    /// The jammed agent.
    pub agent: AgentId,
    /// Where it was at the commit, m.
    pub from: [f32; 3],
    /// The end of its way (what it aims at, at most [`crate::agent::WAY_AHEAD`] ahead), m.
    pub to: [f32; 3],
    /// Its rank: the distance still to go, m, plus [`crate::agent::WAY_PENALTY`] per right of way it
    /// held without getting through (smaller goes first).
    pub key: f32,
    /// It held the right of way at the last commit (and keeps it until it arrives).
    pub holds: bool,
}

/// Most passage claims in a proposal.
pub const PASSAGE_CLAIMS: usize = 256;

/// Where goal seeking ends, in which template: a point past a bottleneck on the leader's route
/// where a template fits around it, or the formation at the target moved clear of a known
/// obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// The template to form there.
    pub formation: FormationId,
    /// Its reference point c, m.
    pub c: Vec3,
    /// Why goal seeking ends there.
    pub kind: StageKind,
    /// Goals moved off their slot around `c`, by slot, in increasing slot order (an
    /// [`StageKind::Arrival`] stage when no whole placement within reach is clear; at most one
    /// per slot). Empty otherwise.
    pub moved: Vec<MovedGoal>,
}

/// One goal of a [`Stage`] moved off its slot: slot `slot` of the stage's template ends at `at`
/// (m) instead of c + Δp_slot (agent/arrival.rs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MovedGoal {
    /// The slot, an index into the template's offsets.
    pub slot: u32,
    /// Where its goal is, m.
    pub at: Vec3,
}

impl Stage {
    /// The goal of slot `k` of `template` (the stage's own template): its moved point, or its
    /// slot around c (m); None for a slot the template does not have.
    pub fn goal(&self, template: &crate::formation::FormationTemplate, k: usize) -> Option<Vec3> {
        let slot = self.c + template.offsets.get(k)?;
        Some(self.moved.iter().find(|m| m.slot as usize == k).map_or(slot, |m| m.at))
    }

    /// Every goal of `template` at this stage, by slot, m.
    pub fn goals(&self, template: &crate::formation::FormationTemplate) -> Vec<Vec3> {
        (0..template.offsets.len()).filter_map(|k| self.goal(template, k)).collect()
    }

    /// The largest distance of a moved goal from its slot around c, m (0 when none moved).
    pub fn shift(&self, template: &crate::formation::FormationTemplate) -> f64 {
        let off = |m: &MovedGoal| template.offsets.get(m.slot as usize).map(|o| (m.at - self.c - o).norm());
        self.moved.iter().filter_map(off).fold(0.0, f64::max)
    }

    /// Whether the moved goals are well formed for a template of `slots` slots: finite, slots
    /// in range and strictly increasing (so at most one per slot).
    pub fn moved_valid(&self, slots: usize) -> bool {
        self.moved.iter().all(|m| (m.slot as usize) < slots && m.at.iter().all(|v| v.is_finite()))
            && self.moved.windows(2).all(|w| w[0].slot < w[1].slot)
    }
}

/// Why goal seeking ends at a [`Stage`] (the order is the agreement's: a passage stage first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum StageKind {
    /// Past the bottleneck ahead that no template fits (agent/guide.rs); the team then pursues
    /// the target again.
    Passage,
    /// The goal-seeking phase's own placement moved or changed template because one of its
    /// goals lies in a known obstacle (agent/arrival.rs); reaching it is reaching the target.
    Arrival,
}

/// Most epochs an own path may stand before its author plans again ([`Candidate::next`]).
pub const MAX_PLAN_PERIOD: u64 = 8;

/// Most corners of a route in a proposal.
pub const ROUTE_POINTS: usize = 16;

/// A leader-trajectory candidate: who computed it, its cost, and the plan itself (start and
/// piecewise-constant jerks on a uniform grid), so that the receiver can adopt it exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Agreement epoch (cycle counter).
    pub epoch: u64,
    /// The earliest epoch in which the author plans again (> `epoch`; at most
    /// [`MAX_PLAN_PERIOD`] ahead): an agent's own path stands until then, so the others may cut
    /// their corridors against it until then (agent/pacing.rs). `epoch + 1` for leader plans and
    /// stops, and for own paths on a link fast enough for the cycle.
    pub next: u64,
    /// The plan period the author's own link measurements call for (epochs,
    /// 1..=[`MAX_PLAN_PERIOD`]; agent/pacing.rs): own paths stand for the largest one heard
    /// across the team, so that every agent plans in the same epochs. 1 for leader plans and for
    /// stops relayed for others.
    pub pace: u64,
    /// MPC cost of the plan (lower wins; ties go to the lower origin id).
    pub cost: f64,
    /// The agent that computed it.
    pub origin: AgentId,
    /// Plan start time, s.
    pub t0: f64,
    /// State at t0.
    pub start: State,
    /// Grid step, s.
    pub step: f64,
    /// Jerk per step, m/s³.
    pub jerks: Vec<Vec3>,
}

/// A message on the wire: schema version, sender, payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Message {
    /// Must equal [`WIRE_VERSION`].
    pub version: u16,
    /// Sending agent.
    pub from: AgentId,
    /// Contents.
    pub payload: Payload,
}

impl Message {
    /// A current-version message from `from`.
    pub fn new(from: AgentId, payload: Payload) -> Self {
        Self { version: WIRE_VERSION, from, payload }
    }

    /// The wire encoding (postcard).
    pub fn to_wire(&self) -> Vec<u8> {
        postcard::to_allocvec(self).expect("a message always serialises")
    }

    /// Decodes a wire message.
    pub fn from_wire(bytes: &[u8]) -> Result<Self, postcard::Error> {
        postcard::from_bytes(bytes)
    }

    /// Length of the wire encoding, bytes.
    pub fn wire_len(&self) -> usize {
        self.to_wire().len()
    }
}
