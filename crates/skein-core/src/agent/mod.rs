//! One follower as a pure state machine (Sect. 3.2, Fig. 3): the piece of skein that runs on each
//! vehicle's computer.
//!
//! ```text
//! (own measured state, inbox of neighbour messages, sensor view, time)
//!        ──step──▶ (jerk command, outbox, events)
//! ```
//!
//! An agent never reads another agent's memory: all it knows of its neighbours arrives as
//! [`Message`]s, which the simulator or Zenoh routes along the graph's edges. It holds its own
//! copy of the virtual leader ([`VirtualLeader`]), computed from shared data, so all agents agree
//! on x₀(t) bit for bit without exchanging it.
//!
//! [`Agent`] is a thin coordinator over small machines, each owning one concern and its state:
//!
//! | machine | owns |
//! |---|---|
//! | [`EpochClock`] | epoch starts, the step within an epoch, the commit instant |
//! | [`NeighbourLinks`] | per neighbour: newest report, freshness, arrival, silence; ζ_i of eq. (12) |
//! | [`Liveness`] | who is heard of, who is lost, the silence alarm, down vehicles' stops |
//! | [`RegionExchange`] | the own region and Algorithm 1, the common region (seeded in `region_step`) |
//! | [`Flight`] | what is flown: formation (12), stopping, hover, switching, goal seeking |
//! | [`PathBook`] | the others' plans for the corridors, and the relay queue |
//! | [`KnownMap`] | the obstacles seen or heard of, shared with the neighbours, for the routes (`guide`) |
//! | [`Workspace`] | solver caches (not state) |
//!
//! and [`Agent::step`] is the paper's cycle as a fixed pipeline: route each message to its owner;
//! liveness; the leader copy; the region exchange (steps 1–2); the proposal (steps 3–4); the
//! commit (step 5, [`crate::cycle::commit_rule`]; when views stay incomplete, the decentralised
//! fallback of `fallback.rs`); the flood; the flight's jerk; the report.
//!
//! The step reuses the caller's [`AgentOutput`] buffers, so the control loop does not allocate
//! once they have grown to size.
//!
//! [`Agent::step`] has a worked example.

mod accessors;
mod admission;
mod arrival;
mod clock;
mod commit;
mod events;
mod fallback;
mod flight;
mod give_way;
mod guide;
mod known_map;
mod links;
mod liveness;
mod own_path;
mod pacing;
mod params;
mod passage;
mod paths;
mod region_step;
mod regions;
mod stop_ahead;
mod workspace;

#[cfg(test)]
mod tests;

pub use admission::{Admission, BOUNDS_SLACK, LIMIT_TOLERANCE, MAX_FACES, MAX_PIECES, PAST_WINDOW};
pub use arrival::{ARRIVAL_REACH, ARRIVAL_ROOM, RING_STEP};
pub use clock::EpochClock;
pub use pacing::{max_period, PACE_MEMORY};

/// How far from its slot an agent may start and still fly in formation from the first step, m
/// (farther: it hovers and joins at the team's next switch; `Agent::step`).
pub const START_TOLERANCE: f64 = 0.3;
pub use events::{AgentEvent, DropReason, Mode};
pub use fallback::{FALLBACK_HOLDS, PAST_AGREEMENTS};
pub use flight::{Flight, Guide, Steer, Switch};
pub use give_way::{holders, segment_gap, way_width, GiveWay, Way, WAY_AHEAD, WAY_PATIENCE, WAY_PENALTY, WAY_SLACK};
pub use guide::lead_half_width;
pub use known_map::{KnownMap, MapReject, GROW_TOLERANCE, HULL_POINTS, MAP_BATCH, MAP_ENTRIES};
pub use links::{LatencyWindow, Link, Neighbour, NeighbourLinks, LATENCY_WINDOW};
pub use liveness::{down_neighbours, stop_boxes, Failsafe, Liveness, SILENCE_ALARM};
pub use own_path::{cannot_meet, LOCALITY_SLACK};
pub use params::{AgentParams, AgentRegionParams, ParamsError};
pub use passage::{PASSAGE_REACH, SAME_PASSAGE};
pub use paths::{KnownPath, PathBook};
pub use regions::{footprint, CommonSnapshot, HeldRegion, RegionExchange, Seeds};
pub use workspace::Workspace;

use crate::cycle::{self, Agreement, CycleParams};
use crate::dynamics::{State, Vec3};
use crate::formation::{FormationId, FormationSelector};
use crate::leader::{LeaderPlanner, StraightLinePlanner, VirtualLeader};
use crate::message::{Candidate, Message, Payload, SwitchNote, WIRE_VERSION};
use crate::planner::leader::{braking, MpcSettings};
use crate::region::sensing::SensorView;
use crate::trajectory::Trajectory;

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

/// Without the cycle there is no control period: plans are read just after `t`, past any piece
/// boundary, s.
const FREE_FLIGHT_READ: f64 = 2e-6;

/// The agent's part of the receding-horizon cycle that outlives a flight mode.
#[derive(Debug, Clone, PartialEq)]
struct CycleState {
    p: CycleParams,
    /// Formation flown (or being left, while switching).
    formation: FormationId,
    /// Slot of each agent (by index) in `formation`.
    slots: Vec<usize>,
    /// The agreement of the running epoch.
    agreement: Option<Agreement>,
    /// The latest epoch committed.
    committed: Option<u64>,
    /// The others' plans.
    paths: PathBook,
    /// Moving up in priority, with hysteresis.
    selector: FormationSelector,
    /// The leader's route on the known map, as last planned (`guide`).
    leader_route: Option<guide::LeaderRoute>,
    /// Where the leader was when goal seeking started (its stage is looked for from there).
    seek_from: Option<Vec3>,
    /// The own route from there to the target, with the map version it was planned on.
    seek_plan: Option<(u64, crate::planner::route::Route)>,
    /// Whether this goal-seeking phase was given its stage (once per phase).
    staged: bool,
    /// After a switch down with routes: where it started (c, m) and how far the leader must
    /// get from there before the team may move up again (m); agent/commit.rs.
    hold: Option<(Vec3, f64)>,
    /// Whether the first step checked that the agent starts at its slot.
    started: bool,
    /// It did not: it hovers until the team forms up (agent/commit.rs).
    off_start: bool,
    /// A decided commit has happened (until then the proposals say whether everyone started
    /// at its slot, in `ready`).
    settled: bool,
    /// The team flies with members down (the last complete agreement's members were not the
    /// whole team): every agent takes the leader link (`consensus_jerk`).
    reduced: bool,
    /// Commits held in a row in formation flight (agent/fallback.rs).
    held: u32,
    /// The latest switch or goal-seeking phase this agent flew (or is flying): a note of
    /// others that started no later, or announces the same phase, is one it flew already.
    last_switch: Option<SwitchNote>,
    /// The agreements of the last epochs, still merging late proposals (agent/fallback.rs).
    past: Vec<Agreement>,
    /// Plans of others went missing at the last planning: the own plan is sent again two and
    /// four steps after the commit (one lost message does not cost the others a kept plan).
    repeat_paths: bool,
    /// Whether the last planning sent this agent's plan (its proposals say so: `planned`).
    sent_plan: bool,
    /// When a neighbour's reports last skipped a control step (messages are being lost), s:
    /// within two cycles of it, plans are sent again too.
    lossy_at: f64,
    /// How long the own paths stand, from the ages the others' plans arrive at (agent/pacing.rs).
    pacing: pacing::PlanPacing,
}

/// A follower's state machine (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Agent<P = StraightLinePlanner> {
    params: AgentParams,
    /// The slot offset Δp_i flown (or headed for while switching), m.
    offset: Vec3,
    leader: VirtualLeader<P>,
    clock: EpochClock,
    links: NeighbourLinks,
    liveness: Liveness,
    regions: RegionExchange,
    flight: Flight,
    cycle: Option<CycleState>,
    /// What the agent has seen (its route's map).
    map: KnownMap,
    /// The bounds every received message is checked against before use.
    admission: Admission,
    workspace: Workspace,
}

impl<P: LeaderPlanner> Agent<P> {
    /// Creates the agent at time `t0` (s). Returns the events of start-up (leader planning).
    /// `params` are taken as they are: check them with [`AgentParams::validate`] first.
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
        let team = params.formations[params.formation.0 as usize].offsets.len();
        let cycle = params.cycle.map(|p| CycleState {
            p,
            formation: params.formation,
            slots: (0..team).collect(),
            agreement: None,
            committed: None,
            paths: PathBook::new(team),
            selector: FormationSelector::new(p.hysteresis),
            leader_route: None,
            seek_from: None,
            seek_plan: None,
            staged: false,
            hold: None,
            started: false,
            off_start: false,
            settled: false,
            reduced: false,
            held: 0,
            last_switch: None,
            past: Vec::new(),
            repeat_paths: false,
            lossy_at: f64::NEG_INFINITY,
            pacing: pacing::PlanPacing::default(),
            sent_plan: false,
        });
        let leader = if cycle.is_some() { leader.with_external_plans(t0) } else { leader };
        let agent = Self {
            clock: EpochClock::new(
                params.regions.as_ref().map(|r| r.period),
                params.cycle.map(|c| (c.control_period, c.commit_steps)),
            ),
            links: NeighbourLinks::new(&params.neighbours, t0),
            liveness: if cycle.is_some() {
                Liveness::new(team, t0)
            } else {
                Liveness::new(team, t0).only_neighbours(params.id, &params.neighbours)
            },
            admission: Admission::new(&params),
            params,
            offset,
            leader,
            regions: RegionExchange::default(),
            flight: Flight::Formation,
            cycle,
            map: KnownMap::default(),
            workspace: Workspace::default(),
        };
        (agent, lev.iter().map(AgentEvent::from).collect())
    }

    /// The agent after its computer restarted at `t` (s), knowing only its parameters: it
    /// hovers (braking to rest within its limits from `measured`) until the team's next
    /// complete agreement gives it the leader plan, then takes the formation its neighbours
    /// report and flies with them. Its own proposals abstain meanwhile: its leader copy is not
    /// the team's. Without the cycle the leader is a function of time alone and is replayed.
    pub fn rejoining(params: AgentParams, planner: P, t: f64, measured: &State) -> (Self, Vec<AgentEvent>) {
        let (mut agent, events) = Self::new(params, planner, t);
        // Not a start: the team flies on, and this agent joins it at its next switch.
        if let Some(cs) = &mut agent.cycle {
            (cs.started, cs.settled) = (true, true);
        }
        agent.flight = Flight::Hover { plan: braking(t, measured, &agent.params.limits, &agent.braking_settings()).0 };
        (agent, events)
    }

    /// One control step: the paper's cycle (module docs), filling `out`.
    ///
    /// ```
    /// use skein_core::agent::{Agent, AgentInput, AgentOutput, AgentParams};
    /// use skein_core::consensus::{ConsensusLaw, SignMode};
    /// use skein_core::leader::StraightLinePlanner;
    /// use skein_core::{AgentId, ConsensusGain, FormationId, FormationTemplate, Limits, State, Vec3};
    ///
    /// // Follower 1 of two in a line, free flight (no regions, no cycle): eq. (12) alone.
    /// let gain = ConsensusGain::triple_integrator(0.1).unwrap();
    /// let limits = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
    /// let leader_limits = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
    /// let params = AgentParams {
    ///     id: AgentId(1),
    ///     limits,
    ///     leader_limits,
    ///     neighbours: vec![AgentId(2)],
    ///     leader_link: true,
    ///     formations: vec![FormationTemplate::line("line", 1, 2, 0.6)],
    ///     formation: FormationId(0),
    ///     law: ConsensusLaw::new(&gain, 2.0, leader_limits.j_max, limits.j_max, SignMode::Exact),
    ///     leader_start: Vec3::new(0.0, 0.0, 1.0),
    ///     targets: vec![Vec3::new(3.0, 0.0, 1.0)],
    ///     reach_radius: 0.15,
    ///     planner_period: 0.25,
    ///     stale_after: 0.05,
    ///     regions: None,
    ///     cycle: None,
    /// };
    /// params.validate()?;
    /// let (mut agent, _startup_events) = Agent::new(params, StraightLinePlanner, 0.0);
    /// let mut out = AgentOutput::default();
    /// let mut measured = State::at_rest(Vec3::new(0.0, 0.3, 1.0)); // at its slot
    /// for k in 0..200 {
    ///     let t = k as f64 * 0.005;
    ///     agent.step(&AgentInput { t, measured, inbox: &[], view: None }, &mut out);
    ///     assert!(out.jerk.norm() <= 5.0 + 1e-9, "eq. (12) within j_max");
    ///     assert_eq!(out.outbox.len(), 1, "its state report, for agent 2");
    ///     measured = measured.propagate(&out.jerk, 0.005);
    /// }
    /// // The leader set off towards x = 3 m; the follower tracks it at its slot.
    /// assert!(measured.p.x > 0.05 && measured.v.norm() <= 2.0);
    /// # Ok::<(), skein_core::agent::ParamsError>(())
    /// ```
    pub fn step(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        out.clear();
        let (t, measured) = (input.t, &input.measured);
        for msg in input.inbox {
            self.route(t, msg, &mut out.events);
        }
        if let Some(view) = input.view {
            self.links.see(view);
        }
        self.liveness_tick(t, measured, out);
        self.alarm_tick(t, measured, out);
        self.stop_ahead_tick(t, measured, out);
        self.leader_tick(t, out);
        let Some(h) = self.cycle.as_ref().map(|c| c.p.control_period) else {
            // Free-space flight: the consensus law; Algorithm 1 runs after the report (its
            // regions are only measured, they do not steer).
            out.jerk = self.flight_jerk(t, FREE_FLIGHT_READ, measured, out);
            out.outbox.push(self.report(t, measured, out.jerk));
            self.region_tick(input, out);
            return;
        };
        if self.cycle.as_ref().is_some_and(|cs| !cs.started) {
            self.check_start(t, measured, out);
        }
        self.region_tick(input, out);
        if let Some((epoch, s)) = self.clock.epoch_step(t) {
            self.proposal_tick(epoch, s, measured, out);
            if s == self.clock.commit_steps() && self.cycle.as_ref().is_some_and(|c| c.committed != Some(epoch)) {
                self.commit(epoch, t, measured, input.view, out);
            }
            self.flood_tick(t, epoch, s, out);
        }
        out.jerk = self.flight_jerk(t, h, measured, out);
        out.outbox.push(self.report(t, measured, out.jerk));
    }

    /// Hands a received message to the machine that owns its payload (dropped with a reason,
    /// never a crash).
    fn route(&mut self, t: f64, msg: &Message, events: &mut Vec<AgentEvent>) {
        let dropped = |reason| AgentEvent::MessageDropped { from: msg.from, reason };
        if msg.version != WIRE_VERSION {
            events.push(dropped(DropReason::WrongVersion { version: msg.version }));
            return;
        }
        if let Err(reason) = self.admission.check(msg, t, self.clock.epoch_of(t)) {
            events.push(dropped(reason));
            return;
        }
        let Some(k) = self.links.arrive(msg.from, t) else {
            events.push(dropped(DropReason::NotNeighbour));
            return;
        };
        self.liveness.hear(msg.from, t);
        match &msg.payload {
            Payload::State(r) => {
                match (self.links.iter().nth(k).and_then(|n| n.report.map(|r| r.stamp)), self.links.accept(k, r)) {
                    (prev, Ok(())) => {
                        // Reports come every control step: a gap means messages are being lost, and
                        // plans are sent again (`flood_tick`).
                        if let (Some(p), Some(cs)) = (prev, self.cycle.as_mut()) {
                            if r.stamp - p > 1.5 * cs.p.control_period {
                                cs.lossy_at = t;
                            }
                        }
                        self.links.record_age(k, r.stamp, t);
                        self.liveness.hear_alarm(r.alarm, t);
                    }
                    (_, Err(reason)) => events.push(dropped(reason)),
                }
            }
            Payload::Proposal(pr) => {
                for m in pr.heard.members() {
                    self.liveness.hear(m, t);
                }
                self.liveness.saw_flood(&pr.heard, t);
                let templates = self.params.formations.len();
                if let Some(cs) = &mut self.cycle {
                    let e = pr.candidate.epoch;
                    let current = cs.agreement.as_mut().filter(|a| a.epoch() == e);
                    let a = current.or_else(|| cs.past.iter_mut().find(|a| a.epoch() == e));
                    if !a.is_some_and(|a| a.receive(pr, templates)) {
                        events.push(dropped(DropReason::WrongEpoch { epoch: pr.candidate.epoch }));
                    }
                }
            }
            Payload::Paths(list) => {
                if let Some(cs) = &mut self.cycle {
                    let (clock, pacing) = (&self.clock, &mut cs.pacing);
                    cs.paths.receive(list, self.params.id, msg.from, |c| {
                        if let Some(made) = clock.commit_time(c.epoch) {
                            pacing.arrived(t, made, c.origin);
                        }
                        pacing.heard_pace(t, c.pace, c.origin);
                    });
                }
            }
            Payload::Stops(list) => {
                if let Some(cs) = &mut self.cycle {
                    cs.paths.receive_stops(list, self.params.id);
                }
            }
            Payload::Map(list) => {
                // All checked before any is used.
                if list.len() > MAP_BATCH || list.iter().any(|e| KnownMap::check(e).is_err()) {
                    events.push(dropped(DropReason::MalformedMap));
                    return;
                }
                let trimmed: usize = list.iter().map(|e| self.map.merge(e).unwrap_or(0)).sum();
                if trimmed > 0 {
                    events.push(AgentEvent::MapTrimmed { dropped: trimmed });
                }
            }
            Payload::Planes(b) => {
                for m in b.covers.members() {
                    self.liveness.hear(m, t);
                }
                if let Err(reason) = self.regions.receive(msg.from, b) {
                    events.push(dropped(reason));
                }
            }
        }
    }

    /// Members lost or back. A newly lost one's stop is relayed at once (not only with the next
    /// plan): a switch or goal seeking that starts before would take it for where the
    /// formation is.
    ///
    /// And the other way round: an agent nobody has mentioned for as long is counted lost by the
    /// others, who fly around the stop they predict for it (its failsafe's braking from its last
    /// report). Its own messages are not getting through (`--silent`: its computer runs, its
    /// radio does not send), so it must be that stop: it brakes and hovers, and rejoins at the
    /// team's next switch once it is mentioned again. (Before, it went on flying the formation,
    /// or goal-seeking, into the space the others were told it had left: contacts in 8 of 24
    /// runs of the paper with an agent silent for good from 2–22 s.)
    fn liveness_tick(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let me = self.params.id;
        let lost_after = self.lost_after();
        if self.liveness.tick(t, me, lost_after, &mut out.events) && self.cycle.is_some() {
            self.relay_down(self.clock.current_or_zero(), t);
        }
        let silent_for = self.liveness.unheard_for(me, t);
        if self.cycle.is_some() && !self.flight.is_hovering() && self.liveness.unheard(me, t, lost_after) {
            self.flight = Flight::Hover { plan: braking(t, measured, &self.params.limits, &self.braking_settings()).0 };
            out.events.push(AgentEvent::Unheard { silent_for });
        }
    }

    /// How long a member goes unmentioned before it is counted lost, s.
    fn lost_after(&self) -> f64 {
        self.params.stale_after.max(3.0 * self.params.planner_period)
    }

    /// Formation flight with a neighbour that went silent ([`SILENCE_ALARM`], typically a
    /// crashed computer whose vehicle is now braking where it was): the team must not fly on
    /// into it while the slower machinery (a lost agent, an obstacle box in the regions) takes
    /// over. The agent raises an alarm with this time in its reports; every agent that hears of
    /// an alarm newer than its last brakes its leader copy from the alarm's time (so all copies
    /// stay the same) and stops its own vehicle at once: a braking trajectory at its own limits
    /// from its measured state instead of the consensus law (the law would track the braking
    /// leader only with a lag, and does not avoid a vehicle that stopped in the formation).
    /// The vehicles of a formation have nearly the same state up to their offsets, so their
    /// braking trajectories are nearly translates of each other and the gaps hold; a crashed
    /// vehicle's failsafe brakes the same way, only the alarm's delay earlier. A commit holds
    /// when the agreed plan does not start at this copy of the leader (made before its author
    /// heard the alarm); the next decided commit ends the stop.
    fn alarm_tick(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let in_formation = self.flight.in_formation();
        let live = &self.liveness;
        let raised = in_formation && self.links.newly_silent(t, SILENCE_ALARM, |n| live.is_lost(n));
        self.alarm(raised.then_some(t), t, measured, "silence alarm", out);
    }

    /// Handles an alarm `raised` here at `t` (s) or heard this step: if it is newer than the
    /// last one handled, it goes out in every later state report, and if the agent flies in
    /// formation its leader copy brakes from the alarm's time and its vehicle stops at once
    /// ([`Agent::alarm_tick`]).
    pub(super) fn alarm(&mut self, raised: Option<f64>, t: f64, measured: &State, why: &str, out: &mut AgentOutput) {
        let Some(a) = self.liveness.take_new_alarm(raised) else { return };
        if !self.flight.in_formation() {
            return;
        }
        let why = if raised == Some(a) { why } else { "alarm heard" };
        if self.cycle.is_some() {
            self.brake_leader(a, self.clock.current_or_zero(), format!("{why} at {a:.3} s"), out);
        }
        self.flight = Flight::Stopping { plan: braking(t, measured, &self.params.limits, &self.braking_settings()).0 };
        out.events.push(AgentEvent::EmergencyStop { alarm: a, speed: measured.v.norm() });
    }

    /// The leader copy's targets and plan at `t` (s).
    fn leader_tick(&mut self, t: f64, out: &mut AgentOutput) {
        let lev = &mut self.workspace.leader_events;
        lev.clear();
        self.leader.update(t, lev);
        out.events.extend(lev.iter().map(AgentEvent::from));
    }

    /// The own proposal, once this epoch's region is there and before the commit.
    fn proposal_tick(&mut self, epoch: u64, s: u32, measured: &State, out: &mut AgentOutput) {
        let n = self.clock.commit_steps();
        let Some(cs) = &self.cycle else { return };
        let need = cs.agreement.as_ref().is_none_or(|a| a.epoch() != epoch);
        let Some(t0) = self.regions.of_epoch(epoch).map(|c| c.t0).filter(|_| need && s < n) else { return };
        let own = self.own_proposal(epoch, t0 + n as f64 * cs.p.control_period, measured, out);
        if let Some(cs) = &mut self.cycle {
            if let Some(old) = cs.agreement.replace(Agreement::new(own)) {
                fallback::retire(&mut cs.past, old);
            }
        }
    }

    /// The flood of steps 3–4: the agreement is sent when it changed, and again every other
    /// step (a lost copy is not the last word; duplicates change nothing); plans to relay go out.
    fn flood_tick(&mut self, t: f64, epoch: u64, s: u32, out: &mut AgentOutput) {
        let me = self.params.id;
        let n = self.clock.commit_steps();
        let Some(cs) = &mut self.cycle else { return };
        if let Some(a) = cs.agreement.as_mut().filter(|a| a.epoch() == epoch) {
            // After the commit only late news is sent on (a switch may complete on it late,
            // agent/fallback.rs): when nothing is late, nothing more is sent.
            if s.is_multiple_of(2) && s < n {
                a.refresh();
            }
            if let Some(p) = a.outgoing() {
                out.outbox.push(Message::new(me, Payload::Proposal(Box::new(p))));
            }
        }
        // Late news of past epochs goes on (their proposals complete a switch late:
        // agent/fallback.rs); only what changed, so nothing more is sent when nothing is late.
        for a in &mut cs.past {
            if let Some(p) = a.outgoing() {
                out.outbox.push(Message::new(me, Payload::Proposal(Box::new(p))));
            }
        }
        // The own plan again, two and four steps after the commit, while plans are being lost
        // (set by the last planning, `plan_own`): loss is per message, and a copy sent soon
        // still reaches agents two hops away before the next commit over a slow link.
        let again = s == n + 2 || s == n + 4;
        let lossy = t - cs.lossy_at <= 2.0 * self.params.planner_period;
        if again && (cs.repeat_paths || lossy) {
            // Under this epoch, standing as promised (agent/pacing.rs).
            let (next, pace) = (cs.pacing.next_after(epoch), cs.pacing.measured());
            if let Some(msg) =
                self.flight.switch().and_then(|sw| sw.plan.as_ref()).and_then(|p| cycle::path_message(epoch, me, p))
            {
                out.outbox.push(Message::new(me, Payload::Paths(vec![Candidate { next, pace, ..msg }])));
            }
        }
        if let Some(list) = cs.paths.take_relay() {
            out.outbox.push(Message::new(me, Payload::Paths(list)));
        }
        if let Some(list) = cs.paths.take_stops() {
            out.outbox.push(Message::new(me, Payload::Stops(list)));
        }
        // The map's news, once per epoch (between the region rounds and the commit), only where
        // routes use it.
        if s == 1 && cs.p.route.is_some() {
            let news = self.map.take_outgoing();
            if !news.is_empty() {
                out.outbox.push(Message::new(me, Payload::Map(news)));
            }
        }
    }

    /// What the vehicle flies over the control period [t, t + h] (s).
    fn flight_jerk(&mut self, t: f64, h: f64, measured: &State, out: &mut AgentOutput) -> Vec3 {
        match self.flight.steer(t, h) {
            Steer::Jerk(j) => j,
            Steer::Law => self.consensus_jerk(t, measured, out),
        }
    }

    /// Eq. (12) for this agent at time `t` (s) from its measured state, its neighbours' newest
    /// reports and, with a_i0 = 1, its leader copy.
    fn consensus_jerk(&mut self, t: f64, measured: &State, out: &mut AgentOutput) -> Vec3 {
        let mut own = *measured;
        own.p -= self.offset;
        let mut zeta = self.links.zeta(t, &own, self.params.stale_after, &mut out.events);
        // With members down the graph of eq. (12) loses their nodes, and a follower whose only
        // path to the leader ran through one would no longer track it. Every agent holds the
        // virtual leader, so each takes a_i0 = 1: every component reaches the leader, and
        // 𝓛' = L' + I has λ_min ≥ 1 ≥ λ_min(𝓛) (1ᵀ𝓛1/N = (leader links)/N ≤ 1), so the μ that
        // passed validation still satisfies μ ≥ 1/(2λ_min(𝓛')) of eq. (13).
        if self.params.leader_link || self.cycle.as_ref().is_some_and(|c| c.reduced) {
            zeta.add_difference(&own, &self.leader.sample(t).0);
        }
        let c = self.params.law.evaluate(&zeta);
        if let Some(g) = c.guard {
            out.events.push(AgentEvent::JerkGuard {
                requested: g.requested,
                applied: g.applied,
                linear_part: g.linear_part,
            });
        }
        c.jerk
    }

    /// The settings of the own braking trajectories (emergency stop, hover after a restart, a
    /// down neighbour's predicted stop): the leader MPC's grid, or a 2 s horizon in free flight.
    /// The first step of the cycle: an agent that does not start at its slot (within
    /// [`START_TOLERANCE`]) must not fly there with the consensus law, which avoids neither the
    /// obstacles nor the others (a team started across a wall flew through it: 4 contacts). It
    /// hovers, and its proposals say it is not at its slot (`ready` false), so at the first
    /// decided commit the whole team forms up: a switch to the initial formation around the
    /// leader's start, whose planners bring every agent to its slot safely (agent/commit.rs).
    fn check_start(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let slot = self.leader.sample(t).0.p + self.offset;
        let distance = (measured.p - slot).norm();
        if let Some(cs) = &mut self.cycle {
            (cs.started, cs.off_start) = (true, distance > START_TOLERANCE);
        }
        if distance > START_TOLERANCE {
            self.flight = Flight::Hover { plan: braking(t, measured, &self.params.limits, &self.braking_settings()).0 };
            out.events.push(AgentEvent::OffSlotAtStart { distance, slot: [slot.x, slot.y, slot.z] });
        }
    }

    fn braking_settings(&self) -> MpcSettings {
        self.params.cycle.map(|c| c.leader_mpc).unwrap_or(MpcSettings { horizon: 2.0, ..Default::default() })
    }

    /// How a down neighbour's vehicle moves.
    fn failsafe(&self) -> Failsafe {
        Failsafe {
            limits: self.params.limits,
            mpc: self.braking_settings(),
            control_period: self.clock.control_period(),
        }
    }

    /// The leader copy's current target (the last once all are reached), m.
    fn current_target(&self) -> Option<Vec3> {
        let targets = self.leader.targets();
        targets.get(self.leader.current_target()).or(targets.last()).copied()
    }

    /// The down neighbours' stops as their paths, for the planners.
    fn fixed_paths(&self) -> Vec<(usize, Trajectory)> {
        down_neighbours(&self.links, &self.liveness, 0.0, false, self.failsafe())
            .into_iter()
            .map(|(k, _, stop)| (k, stop))
            .collect()
    }

    /// Takes the down neighbours' stops as their paths and relays them. Returns whether any
    /// neighbour is down.
    fn relay_down(&mut self, epoch: u64, t: f64) -> bool {
        let fixed = self.fixed_paths();
        let any = !fixed.is_empty();
        if let Some(cs) = &mut self.cycle {
            let horizon = cs.p.switch.mpc.horizon.max(cs.p.control_period);
            cs.paths.relay_down(epoch, t, horizon, fixed);
        }
        any
    }
}
