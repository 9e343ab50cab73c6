//! The simulated world: plants, sensing, the in-process network, and the loop that steps the
//! agents (Fig. 3 of the paper, with the agents as separate state machines).
//!
//! One control period of length h = 1/control_rate:
//! 1. each follower's plant state is measured (perfect sensing for now);
//! 2. the [`Fleet`] steps every agent on (time, own measurement, sensor view when asked) and
//!    returns (jerk, events); the fleet carries the agents' messages (in this process through
//!    a [`LinkModel`] hook and the scenario's faults, or over Zenoh in `skein-net`); a vehicle
//!    whose computer is down is flown by its flight controller's failsafe (braking to hover);
//! 3. the world collects the agents' events for the record and the summary;
//! 4. the plants integrate the held jerks exactly over the period (in `dt` sub-steps), and the
//!    metrics check each sub-step in continuous time.
//!
//! The world reads no clock and does no I/O: results leave through a [`Sink`].

use serde::Serialize;
use skein_core::agent::{Agent, HeldRegion};
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;
use skein_core::leader::{LeaderEvent, StraightLinePlanner, VirtualLeader};
use skein_core::poly;
use skein_core::region::local::RegionSpace;
use skein_core::region::sensing::{sense, sense_vehicles, MovingObstacle, SensorView};
use skein_core::{AgentEvent, Mode};

use crate::arrival::{FollowerAt, TeamArrival, TeamTarget};
use crate::fleet::{Failsafe, Fleet, FleetNote, LocalFleet, StepResult};

use crate::metrics::{AgentMetrics, Metrics};
use crate::scenario::Scenario;
use crate::sink::{EventKind, EventRecord, SampleRow, SimEvent, Sink};

pub use crate::fleet::{LinkModel, PerfectLinks};

/// One target in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetSummary {
    /// 0-based index.
    pub index: usize,
    /// Target position, m.
    pub position: [f64; 3],
    /// Time the team reached it, s (null if it did not): every live follower within
    /// `team_tolerance` of its slot around it.
    pub reached_at: Option<f64>,
    /// The team's measurement in full (live followers, how close it came).
    pub team: TeamTarget,
    /// Time the virtual leader reached it, s (null if it did not). The leader is virtual: it
    /// is placed on the target when goal seeking starts, so this says little about the team.
    pub leader_reached_at: Option<f64>,
}

/// Per-follower part of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentSummary {
    /// Measurements.
    #[serde(flatten)]
    pub metrics: AgentMetrics,
    /// ‖p_i − p₀ − Δp_i‖ at the end, m.
    pub final_formation_error: f64,
    /// Uses of the jerk guard.
    pub jerk_guard_uses: u64,
}

/// The metrics summary of a run (summary.json). Keys are stable: add, never rename.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Number of followers.
    pub agents: usize,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Wall-clock time of the run, s (filled by the caller; null in reproducible runs).
    pub wall_time: Option<f64>,
    /// Closest approach of two followers over the run (continuous time), m.
    pub min_pair_distance: f64,
    /// When and between which followers it happened: [t (s), i, j].
    pub min_pair_distance_at: (f64, u32, u32),
    /// 2r, the distance below which two vehicles touch, m.
    pub collision_distance: f64,
    /// max over followers and time of ‖v‖/v_max.
    pub max_speed_ratio: f64,
    /// max over followers and time of ‖a‖/a_max.
    pub max_accel_ratio: f64,
    /// max over followers and time of ‖u‖/j_max.
    pub max_jerk_ratio: f64,
    /// The leader's max ‖v‖/v0_max, ‖a‖/a0_max, ‖u‖/j0_max over its plan.
    pub leader_ratios: [f64; 3],
    /// max over live followers (not crashed at the end) of ‖p_i − p₀ − Δp_i‖ at the end, m.
    pub final_formation_error: f64,
    /// Targets the team reached, in order: every live follower within `team_tolerance` of its
    /// slot around the target (`crate::arrival`).
    pub targets_reached: usize,
    /// Targets in the scenario.
    pub targets_total: usize,
    /// The team reached every target, with no contact and no limit violation.
    pub success: bool,
    /// Targets the virtual leader reached (it jumps onto a target when goal seeking starts).
    pub leader_targets_reached: usize,
    /// The team tolerance, m.
    pub team_tolerance: f64,
    /// Live followers at the end.
    pub live_followers: usize,
    /// Jumps of the virtual leader (parked at a switch's reference point, placed on a target).
    pub leader_jumps: u64,
    /// Uses of the jerk guard, all followers.
    pub jerk_guard_uses: u64,
    /// Limit-violation episodes (continuous-time check).
    pub limit_violations: u64,
    /// Contact episodes, agent–agent and agent–obstacle (continuous-time check).
    pub collisions: u64,
    /// Events in events.jsonl.
    pub events: u64,
    /// Received messages the agents dropped (wrong version, unknown sender, non-finite, out of order).
    pub messages_dropped: u64,
    /// Agent commands the world refused (not finite, or a jerk above the limit); the failsafe
    /// flew the vehicle at those steps.
    pub commands_rejected: u64,
    /// Messages the network lost (the scenario's `[faults]`: loss, bursts, silent agents).
    pub messages_lost: u64,
    /// BᵀP per axis (eq. 13).
    pub consensus_gain: [f64; 3],
    /// ε.
    pub epsilon: f64,
    /// μ.
    pub mu: f64,
    /// λ_min(𝓛).
    pub lambda_min: f64,
    /// 1/(2 λ_min(𝓛)).
    pub mu_min: f64,
    /// Per-target detail.
    pub targets: Vec<TargetSummary>,
    /// Smallest obstacle clearance of any follower (centre distance − radius, lower bound
    /// between samples), m; null without obstacles.
    pub min_obstacle_clearance: Option<f64>,
    /// When, which follower, which obstacle: [t (s), agent, obstacle index].
    pub min_obstacle_clearance_at: Option<(f64, u32, i64)>,
    /// Obstacle contact episodes.
    pub obstacle_contacts: u64,
    /// Agent–agent contact episodes.
    pub agent_collisions: u64,
    /// Every formation the team committed to, with the time (the start included).
    pub formation_timeline: Vec<TimelineEntry>,
    /// Formation switches (and goal-seeking phases, `to` = "goal_seeking"), as agent 1 saw
    /// them (all agents decide identically; `decision_mismatches` counts otherwise).
    pub switches: Vec<SwitchEntry>,
    /// Epochs in which the agents' decisions differed (must be 0).
    pub decision_mismatches: u64,
    /// Epochs in which the leader flew a braking trajectory (no feasible MPC plan).
    pub leader_braking: u64,
    /// Switching-planner calls that returned no plan (the agent kept its previous plan).
    pub path_plan_failures: u64,
    /// Times an agent flying its own plan braked because the plan ran into the stop of a
    /// neighbour that had just gone silent, or into a plan braked onto (`braked_for_stop`).
    pub braked_for_stops: u64,
    /// Deadlock detours started.
    pub deadlock_detours: u64,
    /// Times a goal-seeking agent found no route to its goal on its known map (a goal within
    /// the clearance of an obstacle, or no way): it then flew straight at the goal.
    pub routes_not_found: u64,
    /// `link_slow` events: a neighbour's reports arrived older than the cycle is timed for
    /// (`timing.link_delay`; each agent reports each slow link once until it recovers).
    pub slow_links: u64,
    /// Obstacles dropped from the agents' known maps to stay within their bound.
    pub map_trimmed: u64,
    /// Time per mode (agent 1), s: consensus, switching, goal_seeking.
    pub time_in_mode: ModeTimes,
    /// Bytes broadcast per agent per cycle (all message kinds, postcard encoding), mean.
    pub bytes_per_agent_per_cycle: f64,
    /// Of those, the known map's news (`Map` messages), mean.
    pub map_bytes_per_agent_per_cycle: f64,
    /// RMS of ‖p_i − p₀ − Δp_i‖ over the live agent-steps flown with the consensus law, m.
    pub formation_error_rms: f64,
    /// Time the team reached the last target, s (null if it did not reach them all).
    pub time_to_goal: Option<f64>,
    /// Time the virtual leader reached the last target, s (null if it did not).
    pub leader_time_to_goal: Option<f64>,
    /// Mean compute time of one agent's cycle, ms: the thread CPU time of all its steps in one
    /// epoch (null in reproducible runs).
    pub cycle_compute_mean_ms: Option<f64>,
    /// Compute time of one agent's cycle (the thread CPU time of all its steps in one epoch),
    /// ms: [median, p99, max]
    /// (filled by the caller from [`Simulation::cycle_times`]; null in reproducible runs).
    pub cycle_compute_ms: Option<[f64; 3]>,
    /// Regions and Algorithm 1 (null when the scenario grows no regions).
    pub regions: Option<RegionSummary>,
    /// Per-follower detail.
    pub per_agent: Vec<AgentSummary>,
}

/// A running simulation.
pub struct Simulation<F: Fleet = LocalFleet<PerfectLinks>> {
    scenario: Scenario,
    fleet: F,
    plants: Vec<State>,
    leader: VirtualLeader,
    results: Vec<StepResult>,
    views: Vec<Option<SensorView>>,
    notes: Vec<FleetNote>,
    /// Vehicles whose computer is down, flown by their flight controller's failsafe.
    failsafe: Vec<Option<Failsafe>>,
    jerks: Vec<Vec3>,
    substates: Vec<State>,
    metrics: Metrics,
    guard_uses: Vec<u64>,
    dropped: u64,
    commands_rejected: u64,
    events: u64,
    k: usize,
    leader_events: Vec<LeaderEvent>,
    sensing: (Vec<MovingObstacle>, Vec<Vec3>),
    region_stats: RegionTally,
    /// Plot instants still to snapshot, as epochs.
    snapshot_epochs: Vec<u64>,
    /// Epoch of the latest common region handed to the sink.
    region_epoch: Option<u64>,
    /// Followers' positions (the sensors' centres) at the latest epoch start, m.
    epoch_positions: Vec<[f64; 3]>,
    timeline: Vec<TimelineEntry>,
    switches: Vec<SwitchEntry>,
    /// Per epoch: each agent's commit and formation, to compare.
    decisions: std::collections::BTreeMap<u64, Vec<(skein_core::cycle::Commit, String)>>,
    mismatches: u64,
    braking_epochs: std::collections::BTreeSet<u64>,
    path_failures: u64,
    detours: u64,
    braked_for_stops: u64,
    mode_times: ModeTimes,
    bytes_sent: u64,
    map_bytes: u64,
    /// Wall-clock seconds each agent spent in its steps, per epoch (index: agent).
    cycle_times: Vec<Vec<f64>>,
    epoch_time: Vec<f64>,
    /// Σ‖p_i − p₀ − Δp_i‖² over consensus-mode agent-steps, and their count.
    formation_sq: (f64, u64),
    /// Since when the team has reached every target and every agent flies the consensus law, s.
    complete_since: Option<f64>,
    /// The team's arrival at the targets.
    arrival: TeamArrival,
    /// The leader's position at the previous control step, m.
    leader_prev: Option<Vec3>,
    /// A leader jump happened since the last recorded row.
    leader_jumped: bool,
    leader_jumps: u64,
    followers_at: Vec<FollowerAt>,
    routes_not_found: u64,
    slow_links: u64,
    map_trimmed: u64,
}

#[derive(Debug, Default, Clone)]
struct RegionTally {
    grown: u64,
    failed: u64,
    common: u64,
    seed_outside: u64,
    incomplete: u64,
    faces_sum: u64,
    faces_max: usize,
    rounds_max: u32,
    bytes_total: u64,
    bytes_round_max: usize,
    planes_total: u64,
    deliveries: u64,
}

/// One formation switch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SwitchEntry {
    /// Decision time, s.
    pub t_start: f64,
    /// Time every agent was inside its T_i, s (null if the run ended first).
    pub t_end: Option<f64>,
    /// Formation left.
    pub from: String,
    /// Formation formed ("goal_seeking" for that phase).
    pub to: String,
}

/// Seconds spent in each mode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ModeTimes {
    /// Consensus flight, s.
    pub consensus: f64,
    /// Switching, s.
    pub switching: f64,
    /// Goal seeking, s.
    pub goal_seeking: f64,
}

/// One entry of the formation timeline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineEntry {
    /// Time of the commitment, s.
    pub t: f64,
    /// Formation name.
    pub formation: String,
}

/// Region and Algorithm 1 totals of a run (summary.json `regions`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionSummary {
    /// Own regions grown (all agents, all epochs).
    pub grown: u64,
    /// Epochs in which an agent could not grow its region.
    pub failed: u64,
    /// Common regions finished (all agents).
    pub common: u64,
    /// Finished common regions that did not hold the seed for the vehicle's centre.
    pub seed_outside: u64,
    /// Exchanges abandoned because the next epoch started.
    pub incomplete: u64,
    /// Mean faces of a finished common region.
    pub mean_faces: f64,
    /// Most faces of a finished common region.
    pub max_faces: usize,
    /// Rounds per epoch (configured).
    pub rounds: u32,
    /// Faces sent, all rounds, all agents.
    pub planes_sent: u64,
    /// Message deliveries of region batches.
    pub messages: u64,
    /// Bytes broadcast, all rounds, all agents.
    pub bytes_sent: u64,
    /// Largest single broadcast, bytes.
    pub max_bytes_per_message: usize,
}

impl Simulation<LocalFleet<PerfectLinks>> {
    /// Sets up the world and the agents for `scenario` with the in-process network (perfect
    /// links, plus the scenario's `[faults]`).
    pub fn new(scenario: &Scenario, sink: &mut dyn Sink) -> Self {
        Self::with_links(scenario, PerfectLinks, sink)
    }
}

impl<L: LinkModel> Simulation<LocalFleet<L>> {
    /// Sets up the world and the agents in this process with a given link model.
    pub fn with_links(scenario: &Scenario, links: L, sink: &mut dyn Sink) -> Self {
        let (fleet, events) = LocalFleet::new(scenario, links);
        Self::with_fleet(scenario, fleet, events, sink)
    }

    /// The agents (for inspection by tests and the world's measurements; agents never see this).
    pub fn agents(&self) -> &[Agent] {
        self.fleet.agents()
    }
}

impl<F: Fleet> Simulation<F> {
    /// Sets up the world around a fleet of agents (`events`: what the agents reported when
    /// they were made, as (agent id, event)).
    pub fn with_fleet(scenario: &Scenario, fleet: F, events: Vec<(u32, AgentEvent)>, sink: &mut dyn Sink) -> Self {
        let n = scenario.n();
        let mut sim = Self {
            scenario: scenario.clone(),
            fleet,
            plants: scenario.agents.iter().map(|a| a.initial).collect(),
            leader: VirtualLeader::new(
                StraightLinePlanner,
                0.0,
                scenario.leader_start,
                scenario.targets.clone(),
                scenario.reach_radius,
                scenario.leader_limits,
                1.0 / scenario.timing.planner_rate,
            )
            .0,
            results: vec![StepResult::default(); n],
            views: vec![None; n],
            notes: Vec::new(),
            failsafe: vec![None; n],
            jerks: vec![Vec3::zeros(); n],
            substates: vec![State::at_rest(Vec3::zeros()); n],
            metrics: {
                let (o, p) = scenario.sensing_obstacles();
                Metrics::new(n, scenario.limits, scenario.vehicle_radius).with_obstacles(o, p)
            },
            guard_uses: vec![0; n],
            dropped: 0,
            commands_rejected: 0,
            events: 0,
            k: 0,
            leader_events: Vec::new(),
            sensing: scenario.sensing_obstacles(),
            region_stats: RegionTally::default(),
            region_epoch: None,
            snapshot_epochs: scenario
                .regions
                .as_ref()
                .map(|r| {
                    let period = 1.0 / scenario.timing.planner_rate;
                    let mut e: Vec<u64> = r.plot_at.iter().map(|t| (t / period).floor() as u64).collect();
                    e.sort_unstable();
                    e.dedup();
                    e
                })
                .unwrap_or_default(),
            epoch_positions: Vec::new(),
            timeline: vec![TimelineEntry {
                t: 0.0,
                formation: scenario.formations[scenario.formation.0 as usize].name.clone(),
            }],
            switches: Vec::new(),
            decisions: Default::default(),
            mismatches: 0,
            braking_epochs: Default::default(),
            path_failures: 0,
            detours: 0,
            braked_for_stops: 0,
            mode_times: ModeTimes::default(),
            bytes_sent: 0,
            map_bytes: 0,
            cycle_times: vec![Vec::new(); n],
            epoch_time: vec![0.0; n],
            formation_sq: (0.0, 0),
            complete_since: None,
            arrival: TeamArrival::new(scenario.targets.clone(), scenario.team_tolerance),
            leader_prev: None,
            leader_jumped: false,
            leader_jumps: 0,
            followers_at: Vec::with_capacity(n),
            routes_not_found: 0,
            slow_links: 0,
            map_trimmed: 0,
        };
        sim.emit(
            sink,
            0.0,
            0,
            EventKind::Sim(SimEvent::RunStarted { scenario: scenario.name.clone(), seed: scenario.seed, agents: n }),
        );
        for (id, e) in events {
            sim.emit(sink, 0.0, id, EventKind::Agent(e));
        }
        sim
    }

    /// The fleet of agents.
    pub fn fleet(&self) -> &F {
        &self.fleet
    }

    fn emit(&mut self, sink: &mut dyn Sink, t: f64, agent: u32, event: EventKind) {
        self.events += 1;
        sink.event(&EventRecord { t, agent, event });
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Control steps done so far.
    pub fn steps_done(&self) -> usize {
        self.k
    }

    /// Whether the configured duration has been simulated.
    pub fn is_done(&self) -> bool {
        self.k >= self.scenario.steps()
    }

    /// Current simulated time, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.scenario.control_period()
    }

    /// True plant states of the followers.
    pub fn plants(&self) -> &[State] {
        &self.plants
    }

    /// The virtual leader as the team flies it: agent 1's copy when the cycle plans it (all
    /// copies agree), else the world's own straight-line leader.
    pub fn leader(&self) -> &VirtualLeader {
        match self.fleet.leader() {
            Some(l) if self.scenario.cycle.is_some() => l,
            _ => &self.leader,
        }
    }

    /// How long (s) the mission has been complete: every target reached and every agent in
    /// consensus flight (0 while it is not).
    pub fn complete_for(&self) -> f64 {
        self.complete_since.map_or(0.0, |t0| self.time() - t0)
    }

    /// Wall-clock seconds each agent spent per cycle (index: agent), for compute statistics.
    pub fn cycle_times(&self) -> &[Vec<f64>] {
        &self.cycle_times
    }

    fn record(&mut self, sink: &mut dyn Sink, t: f64) {
        let (x0, j0) = self.leader().sample(t);
        let jumped = std::mem::take(&mut self.leader_jumped);
        sink.sample(&SampleRow { t, agent: 0, mode: None, jumped, offset: Vec3::zeros(), state: x0, jerk: j0 });
        for i in 0..self.fleet.len() {
            sink.sample(&SampleRow {
                t,
                agent: i as u32 + 1,
                mode: Some(self.fleet.mode(i)),
                jumped: false,
                offset: self.fleet.offset(i),
                state: self.plants[i],
                jerk: self.jerks[i],
            });
        }
    }

    /// Advances one control period.
    pub fn step(&mut self, sink: &mut dyn Sink) {
        let n = self.fleet.len();
        let h = self.scenario.control_period();
        let t = self.k as f64 * h;
        // Reference leader (the same computation every agent does on its own).
        // The world's own straight-line leader is the reference only without the cycle (with
        // it, the agents plan the leader and agent 1's copy is recorded).
        if self.scenario.cycle.is_none() {
            self.leader_events.clear();
            self.leader.update(t, &mut self.leader_events);
            for e in std::mem::take(&mut self.leader_events) {
                self.emit(sink, t, 0, EventKind::Agent(AgentEvent::from(&e)));
            }
        }
        // 1–2: measure and step every agent.
        let horizon = match self.scenario.regions.as_ref().map(|r| r.space) {
            Some(RegionSpace::PositionTime { tau }) => tau,
            _ => 0.0,
        };
        if !self.fleet.is_empty() && self.fleet.needs_view(0, t) {
            self.epoch_positions = self.plants.iter().map(|x| [x.p.x, x.p.y, x.p.z]).collect();
            if t > 0.0 {
                for (i, e) in self.epoch_time.iter_mut().enumerate() {
                    self.cycle_times[i].push(std::mem::take(e));
                }
            }
        }
        match (!self.fleet.is_empty()).then(|| self.fleet.mode(0)) {
            Some(Mode::Switching) => self.mode_times.switching += h,
            Some(Mode::GoalSeeking) => self.mode_times.goal_seeking += h,
            _ => self.mode_times.consensus += h,
        }
        let x0 = self.leader().sample(t).0.p;
        let mut all_consensus = true;
        for (i, x) in self.plants.iter().enumerate() {
            // A crashed agent's machine is frozen in the mode it had: its vehicle is not in the
            // formation. (Before the first step no agent has stepped yet: all count.)
            if t > 0.0 && !self.results[i].alive {
                continue;
            }
            if self.fleet.mode(i) == Mode::Consensus {
                self.formation_sq.0 += (x.p - x0 - self.fleet.offset(i)).norm_squared();
                self.formation_sq.1 += 1;
            } else {
                all_consensus = false;
            }
        }
        let done = self.arrival.all_reached() && all_consensus;
        self.complete_since = if done { self.complete_since.or(Some(t)) } else { None };
        for i in 0..n {
            // The sensor: what agent i sees now, only when its state machine asks for it.
            self.views[i] = self.fleet.needs_view(i, t).then(|| {
                let (me, fov) = (AgentId::from_index(i), self.scenario.fov_of(AgentId::from_index(i)));
                let mut view = sense(&self.sensing.0, &self.sensing.1, t, &self.plants[i].p, fov, horizon);
                if self.scenario.sees_team {
                    let team = self.plants.iter().enumerate().map(|(k, x)| (AgentId::from_index(k), x));
                    view.vehicles = sense_vehicles(team, me, &self.plants[i].p, fov);
                }
                view
            });
        }
        self.notes.clear();
        self.fleet.step(t, &self.plants, &self.views, &mut self.results, &mut self.notes, sink);
        for note in std::mem::take(&mut self.notes) {
            let FleetNote::AgentFault { agent, kind } = note;
            self.emit(sink, t, agent, EventKind::Sim(SimEvent::AgentFault { fault: kind.to_string() }));
        }
        for i in 0..n {
            let r = &self.results[i];
            self.epoch_time[i] += r.compute;
            self.bytes_sent += r.bytes_sent;
            self.map_bytes += r.map_bytes;
            let jerk = r.output.jerk;
            let limit = self.scenario.limits.j_max;
            // Commands come from outside the world's process: a jerk that is not finite or
            // above the limit is refused and counted, never clamped (the failsafe flies).
            let refused = r.alive && (!jerk.iter().all(|v| v.is_finite()) || jerk.norm() > limit * (1.0 + 1e-9));
            if refused {
                self.commands_rejected += 1;
                let norm = if jerk.iter().all(|v| v.is_finite()) { jerk.norm() } else { f64::NAN };
                self.emit(sink, t, i as u32 + 1, EventKind::Sim(SimEvent::CommandRejected { jerk: norm, limit }));
            }
            let r = &self.results[i];
            if r.alive && !refused {
                self.failsafe[i] = None;
                self.jerks[i] = r.output.jerk;
            } else {
                if self.failsafe[i].is_none() {
                    self.failsafe[i] = Some(Failsafe::new(t, &self.plants[i], &self.scenario));
                    self.emit(sink, t, i as u32 + 1, EventKind::Sim(SimEvent::FailsafeBraking));
                }
                self.jerks[i] = self.failsafe[i].as_ref().map_or(Vec3::zeros(), |f| f.jerk(t, h));
            }
        }
        // Events (the fleet has routed the messages).
        for i in 0..n {
            let id = AgentId::from_index(i);
            let out = std::mem::take(&mut self.results[i].output);
            for e in &out.events {
                let r = &mut self.region_stats;
                match e {
                    AgentEvent::JerkGuard { .. } => self.guard_uses[i] += 1,
                    AgentEvent::MessageDropped { .. } => self.dropped += 1,
                    AgentEvent::RegionGrown { .. } => r.grown += 1,
                    AgentEvent::RegionFailed { .. } => r.failed += 1,
                    AgentEvent::RegionIncomplete { .. } => r.incomplete += 1,
                    AgentEvent::RegionRound { planes_sent, bytes_sent, messages_sent, .. } => {
                        r.planes_total += *planes_sent as u64;
                        r.bytes_total += *bytes_sent as u64;
                        r.bytes_round_max = r.bytes_round_max.max(*bytes_sent);
                        r.deliveries += *messages_sent as u64;
                    }
                    AgentEvent::RegionCommon { faces, rounds, seed_inside, .. } => {
                        r.common += 1;
                        r.faces_sum += *faces as u64;
                        r.faces_max = r.faces_max.max(*faces);
                        r.rounds_max = r.rounds_max.max(*rounds);
                        r.seed_outside += u64::from(!seed_inside);
                    }
                    AgentEvent::CycleDecision { epoch, decision, formation, .. } => {
                        let d = self.decisions.entry(*epoch).or_default();
                        d.push((*decision, formation.clone()));
                        if d.len() == n {
                            if d.iter().any(|x| x != &d[0]) {
                                self.mismatches += 1;
                            }
                            self.decisions.remove(epoch);
                        }
                    }
                    AgentEvent::LeaderBraking { epoch, .. } => {
                        self.braking_epochs.insert(*epoch);
                    }
                    AgentEvent::PathPlanFailed { .. } => self.path_failures += 1,
                    AgentEvent::DeadlockDetour { .. } => self.detours += 1,
                    AgentEvent::BrakedForStop { .. } => self.braked_for_stops += 1,
                    AgentEvent::RouteNotFound { .. } => self.routes_not_found += 1,
                    AgentEvent::LinkSlow { .. } => self.slow_links += 1,
                    AgentEvent::GoalMoved { from, c, shift, .. } => {
                        self.arrival.moved(Vec3::from(*from), Vec3::from(*c), *shift);
                    }
                    AgentEvent::MapTrimmed { dropped } => self.map_trimmed += *dropped as u64,
                    AgentEvent::SwitchStarted { from, to, .. } if i == 0 => {
                        self.timeline.push(TimelineEntry { t, formation: to.clone() });
                        self.switches.push(SwitchEntry { t_start: t, t_end: None, from: from.clone(), to: to.clone() });
                    }
                    AgentEvent::GoalSeekingStarted { .. } if i == 0 => {
                        let from = self.timeline.last().map(|e| e.formation.clone()).unwrap_or_default();
                        self.switches.push(SwitchEntry { t_start: t, t_end: None, from, to: "goal_seeking".into() });
                    }
                    AgentEvent::SwitchCompleted { formation, .. } if i == 0 => {
                        if let Some(sw) = self.switches.last_mut() {
                            sw.t_end = Some(t);
                        }
                        if self.timeline.last().is_none_or(|e| &e.formation != formation) {
                            self.timeline.push(TimelineEntry { t, formation: formation.clone() });
                        }
                    }
                    _ => {}
                }
                self.emit(sink, t, id.0, EventKind::Agent(e.clone()));
            }
            self.results[i].output = out;
        }
        self.watch_leader_and_team(sink, t);
        self.snapshot(sink, t);
        if let Some(c) = self.fleet.common_region() {
            if self.region_epoch.is_none_or(|e| e < c.epoch) {
                self.region_epoch = Some(c.epoch);
                sink.common_region(t, c);
            }
        }
        if self.k.is_multiple_of(self.scenario.record_every()) {
            self.record(sink, t);
        }
        // 4: exact plant integration in sub-steps, each checked in continuous time.
        let m = self.scenario.substeps();
        let dt = self.scenario.dt;
        for s in 0..m {
            let ts = t + s as f64 * dt;
            self.substates.copy_from_slice(&self.plants);
            self.metrics.observe(ts, dt, &self.substates, &self.jerks, sink);
            for i in 0..n {
                self.plants[i] = self.plants[i].propagate(&self.jerks[i], dt);
            }
            self.metrics.observe_obstacles(ts, dt, &self.substates, &self.jerks, &self.plants, sink);
        }
        self.k += 1;
    }

    /// After the agents' steps at `t`: the leader's jumps (not flight) and the team's arrival
    /// (every live follower at its slot around the target; `crate::arrival`).
    fn watch_leader_and_team(&mut self, sink: &mut dyn Sink, t: f64) {
        let p0 = self.leader().sample(t).0.p;
        if let Some(prev) = self.leader_prev {
            let d = (p0 - prev).norm();
            if d > 2.0 * self.scenario.leader_limits.v_max * self.scenario.control_period() + 1e-9 {
                self.leader_jumped = true;
                self.leader_jumps += 1;
                let ev = SimEvent::LeaderJump { from: [prev.x, prev.y, prev.z], to: [p0.x, p0.y, p0.z], distance: d };
                self.emit(sink, t, 0, EventKind::Sim(ev));
            }
        }
        self.leader_prev = Some(p0);
        let mut at = std::mem::take(&mut self.followers_at);
        at.clear();
        at.extend((0..self.fleet.len()).map(|i| FollowerAt {
            position: self.plants[i].p,
            offset: self.fleet.offset(i),
            live: self.results[i].alive,
        }));
        let given = self.leader().current_target();
        if let Some((index, worst_error)) = self.arrival.observe(t, given, &at) {
            let live_followers = at.iter().filter(|f| f.live).count();
            let tolerance = self.arrival.tolerance();
            let ev = SimEvent::TeamReachedTarget { index, worst_error, tolerance, live_followers };
            self.emit(sink, t, 0, EventKind::Sim(ev));
        }
        self.followers_at = at;
    }

    /// Records the common region for the picture once agent 1 has finished an epoch that
    /// covers a `plot_at` instant.
    fn snapshot(&mut self, sink: &mut dyn Sink, t: f64) {
        let Some(&want) = self.snapshot_epochs.first() else { return };
        let Some(c) = self.fleet.common_region() else { return };
        if c.epoch < want {
            return;
        }
        self.snapshot_epochs.remove(0);
        let z = c.seed.z;
        let slice = match &c.region {
            HeldRegion::D3(p) => p.slice_xy(&[z]),
            HeldRegion::D4(p) => p.slice_xy(&[z, 0.0]),
        };
        let polygon = slice.polygon().iter().map(|v| [v.x, v.y]).collect();
        let positions = self.epoch_positions.clone();
        let obstacles = self
            .sensing
            .0
            .iter()
            .filter_map(|o| {
                let f = o.shape.faces.as_ref()?;
                let shift = o.velocity * c.t0;
                let moved = skein_core::geometry::HPolytope::new(
                    f.a.clone(),
                    f.a.iter().zip(&f.b).map(|(a, b)| b + a.dot(&shift)).collect(),
                );
                let poly = moved.slice_xy(&[z]).polygon();
                (!poly.is_empty()).then(|| poly.iter().map(|v| [v.x, v.y]).collect())
            })
            .collect();
        let ev = SimEvent::RegionSnapshot {
            t0: c.t0,
            epoch: c.epoch,
            z,
            fov: self.scenario.field_of_view.unwrap_or(0.0),
            positions,
            polygon,
            obstacles,
        };
        self.emit(sink, t, 0, EventKind::Sim(ev));
    }

    /// Ends the run: records the final sample and returns the summary.
    pub fn finish(self, sink: &mut dyn Sink) -> RunSummary {
        self.finish_with_fleet(sink).0
    }

    /// Ends the run and hands back the fleet too (a remote fleet has connections to close).
    pub fn finish_with_fleet(mut self, sink: &mut dyn Sink) -> (RunSummary, F) {
        let t = self.time();
        self.jerks.iter_mut().for_each(|j| *j = Vec3::zeros());
        self.record(sink, t);
        self.emit(sink, t, 0, EventKind::Sim(SimEvent::RunFinished { sim_time: t }));
        let sc = &self.scenario;
        let (x0, _) = self.leader().sample(t);
        // The offset each agent flies at the end (its slot in the formation it committed to).
        let errors: Vec<f64> = (0..sc.n()).map(|i| (self.plants[i].p - x0.p - self.fleet.offset(i)).norm()).collect();
        // The leader's own limits, exactly per plan segment.
        let mut lr = [0.0f64; 3];
        for seg in self.leader().plan().segments() {
            lr[0] = lr[0].max(poly::max_speed(&seg.start, &seg.jerk, seg.duration) / sc.leader_limits.v_max);
            lr[1] = lr[1].max(poly::max_accel(&seg.start, &seg.jerk, seg.duration) / sc.leader_limits.a_max);
            lr[2] = lr[2].max(seg.jerk.norm() / sc.leader_limits.j_max);
        }
        let (min_pair, min_pair_at) = self.metrics.min_pair();
        let (rv, ra, rj) = self.metrics.max_ratios();
        let reached = self.leader().reached_at().to_vec();
        let team = self.arrival.results().to_vec();
        let collisions = self.metrics.collisions() + self.metrics.obstacle_contacts();
        let cycles = (t * sc.timing.planner_rate).max(1.0) * sc.n() as f64;
        let summary = RunSummary {
            scenario: sc.name.clone(),
            seed: sc.seed,
            agents: sc.n(),
            sim_time: t,
            wall_time: None,
            min_pair_distance: min_pair,
            min_pair_distance_at: min_pair_at,
            collision_distance: 2.0 * sc.vehicle_radius,
            max_speed_ratio: rv,
            max_accel_ratio: ra,
            max_jerk_ratio: rj,
            leader_ratios: lr,
            final_formation_error: (errors.iter().zip(&self.results))
                .filter(|(_, r)| r.alive)
                .map(|(e, _)| *e)
                .fold(0.0, f64::max),
            targets_reached: self.arrival.reached(),
            targets_total: sc.targets.len(),
            success: self.arrival.all_reached() && collisions == 0 && self.metrics.limit_violations() == 0,
            leader_targets_reached: reached.iter().filter(|r| r.is_some()).count(),
            team_tolerance: sc.team_tolerance,
            live_followers: self.results.iter().filter(|r| r.alive).count(),
            leader_jumps: self.leader_jumps,
            jerk_guard_uses: self.guard_uses.iter().sum(),
            limit_violations: self.metrics.limit_violations(),
            collisions,
            agent_collisions: self.metrics.collisions(),
            formation_timeline: self.timeline.clone(),
            switches: self.switches.clone(),
            decision_mismatches: self.mismatches,
            leader_braking: self.braking_epochs.len() as u64,
            path_plan_failures: self.path_failures,
            deadlock_detours: self.detours,
            braked_for_stops: self.braked_for_stops,
            routes_not_found: self.routes_not_found,
            slow_links: self.slow_links,
            map_trimmed: self.map_trimmed,
            time_in_mode: self.mode_times,
            bytes_per_agent_per_cycle: self.bytes_sent as f64 / cycles,
            map_bytes_per_agent_per_cycle: self.map_bytes as f64 / cycles,
            formation_error_rms: (self.formation_sq.0 / self.formation_sq.1.max(1) as f64).sqrt(),
            time_to_goal: self.arrival.time_to_goal(),
            leader_time_to_goal: reached.iter().copied().collect::<Option<Vec<f64>>>().and_then(|v| v.last().copied()),
            cycle_compute_mean_ms: {
                let all: Vec<f64> = self.cycle_times.iter().flatten().copied().collect();
                (!all.is_empty()).then(|| 1e3 * all.iter().sum::<f64>() / all.len() as f64)
            },
            cycle_compute_ms: {
                let mut all: Vec<f64> = self.cycle_times.iter().flatten().map(|s| s * 1e3).collect();
                all.sort_by(f64::total_cmp);
                (!all.is_empty()).then(|| {
                    let q = |p: f64| all[((all.len() - 1) as f64 * p).round() as usize];
                    [q(0.5), q(0.99), all[all.len() - 1]]
                })
            },
            events: self.events,
            messages_dropped: self.dropped,
            commands_rejected: self.commands_rejected,
            messages_lost: self.fleet.messages_lost(),
            consensus_gain: sc.gain.k,
            epsilon: sc.epsilon,
            mu: sc.mu,
            lambda_min: sc.graph.lambda_min(),
            mu_min: sc.graph.mu_min(),
            min_obstacle_clearance: self.metrics.min_clearance().0.is_finite().then(|| self.metrics.min_clearance().0),
            min_obstacle_clearance_at: self
                .metrics
                .min_clearance()
                .0
                .is_finite()
                .then(|| self.metrics.min_clearance().1),
            obstacle_contacts: self.metrics.obstacle_contacts(),
            regions: sc.regions.as_ref().map(|rc| {
                let r = &self.region_stats;
                RegionSummary {
                    grown: r.grown,
                    failed: r.failed,
                    common: r.common,
                    seed_outside: r.seed_outside,
                    incomplete: r.incomplete,
                    mean_faces: if r.common > 0 { r.faces_sum as f64 / r.common as f64 } else { 0.0 },
                    max_faces: r.faces_max,
                    rounds: rc.rounds,
                    planes_sent: r.planes_total,
                    messages: r.deliveries,
                    bytes_sent: r.bytes_total,
                    max_bytes_per_message: r.bytes_round_max,
                }
            }),
            targets: sc
                .targets
                .iter()
                .enumerate()
                .map(|(k, p)| TargetSummary {
                    index: k,
                    position: [p.x, p.y, p.z],
                    reached_at: team[k].reached_at,
                    team: team[k],
                    leader_reached_at: reached[k],
                })
                .collect(),
            per_agent: self
                .metrics
                .agents()
                .iter()
                .enumerate()
                .map(|(i, m)| AgentSummary {
                    metrics: *m,
                    final_formation_error: errors[i],
                    jerk_guard_uses: self.guard_uses[i],
                })
                .collect(),
        };
        (summary, self.fleet)
    }
}

/// Runs a scenario to the end, calling `progress(steps_done, steps_total)` every 1 % of the run.
pub fn run(scenario: &Scenario, sink: &mut dyn Sink, mut progress: impl FnMut(usize, usize)) -> RunSummary {
    let mut sim = Simulation::new(scenario, sink);
    let total = scenario.steps();
    let every = (total / 100).max(1);
    while !sim.is_done() {
        sim.step(sink);
        if sim.steps_done().is_multiple_of(every) {
            progress(sim.steps_done(), total);
        }
    }
    progress(total, total);
    sim.finish(sink)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::MemorySink;

    fn scenario(name: &str) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
        let text = std::fs::read_to_string(&path).expect("shipped scenario");
        Scenario::from_toml_str(&text, &path).expect("valid")
    }

    #[test]
    fn a_step_is_one_control_period_and_plants_fly_the_commands() {
        let sc = scenario("free-space.toml");
        let mut sink = MemorySink::default();
        let mut sim = Simulation::new(&sc, &mut sink);
        let h = sc.control_period();
        let before = sim.plants().to_vec();
        sim.step(&mut sink);
        assert_eq!(sim.steps_done(), 1);
        assert!((sim.time() - h).abs() < 1e-12);
        // Every vehicle moved by a triple integrator under a jerk within j_max: its acceleration
        // changed by at most j_max·h.
        for (a, b) in before.iter().zip(sim.plants()) {
            assert!((b.a - a.a).norm() <= sc.limits.j_max * h * (1.0 + 1e-9));
        }
    }

    #[test]
    fn two_simulations_of_one_scenario_agree_bit_for_bit() {
        let sc = scenario("paper.toml");
        let (mut s1, mut s2) = (MemorySink::default(), MemorySink::default());
        let (mut a, mut b) = (Simulation::new(&sc, &mut s1), Simulation::new(&sc, &mut s2));
        for _ in 0..120 {
            a.step(&mut s1);
            b.step(&mut s2);
            assert_eq!(a.plants(), b.plants());
        }
        assert_eq!(s1.events, s2.events);
    }

    #[test]
    fn the_run_ends_at_the_duration_with_a_summary() {
        let mut sc = scenario("free-space.toml");
        sc.duration = 0.5;
        let mut sink = MemorySink::default();
        let s = run(&sc, &mut sink, |_, _| {});
        assert!((s.sim_time - 0.5).abs() < 1e-9, "{}", s.sim_time);
        assert_eq!(s.agents, sc.n());
        assert_eq!(s.collisions, 0);
        assert!(s.max_jerk_ratio <= 1.0 + 1e-9);
    }
}
