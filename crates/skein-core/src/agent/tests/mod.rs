//! Transition tests of the agent: one harness ([`TestAgent`], one agent fed by hand; [`Team`],
//! four agents on a ring with perfect plants), one test per rule (docs/network.md's fault rules,
//! every [`DropReason`], switch start and finish, rejoin, the alarm).

mod cycle_rules;
mod fallback;
mod faults;
mod give_way;
mod inbox;
mod pacing;

use crate::consensus::{ConsensusLaw, SignMode};
use crate::cycle::{Baseline, CycleParams};
use crate::dynamics::{Limits, State, Vec3};
use crate::formation::{FormationId, FormationTemplate};
use crate::graph::{AgentId, AgentSet};
use crate::message::{Candidate, Message, Payload, Proposal, StateReport, Verdict};
use crate::planner::leader::MpcSettings;
use crate::planner::switching::{DeadlockMonitor, SwitchSettings, TargetSet};
use crate::region::iris::IrisOptions;
use crate::region::local::{RegionSpace, RegionSpec};
use crate::region::sensing::{sense, MovingObstacle, SensorView};
use crate::region::Obstacle;
use crate::riccati::ConsensusGain;

use super::{Agent, AgentEvent, AgentInput, AgentOutput, AgentParams, AgentRegionParams, DropReason};

/// Control period of the harness, s (200 Hz, as in the paper's scenario).
pub const H: f64 = 0.005;
/// Team size.
pub const TEAM: usize = 4;

/// The square and the line of the paper (Sect. 5).
pub fn templates() -> Vec<FormationTemplate> {
    let sq = [[0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4], [0.4, -0.4]];
    let line = [[0.6, 0.0], [-0.2, 0.0], [-0.6, 0.0], [0.2, 0.0]];
    let t = |name: &str, priority, o: [[f64; 2]; 4]| FormationTemplate {
        name: name.into(),
        priority,
        offsets: o.iter().map(|o| Vec3::new(o[0], o[1], 0.0)).collect(),
    };
    vec![t("square", 2, sq), t("line", 1, line)]
}

/// The ring 1–2–3–4–1 of the paper.
pub fn neighbours(id: u32) -> Vec<AgentId> {
    let mut n = vec![AgentId(id % 4 + 1), AgentId((id + 2) % 4 + 1)];
    n.sort();
    n
}

/// The leader's start, m.
pub const LEADER_START: [f64; 3] = [0.8, 2.7, 1.0];

/// Parameters of follower `id` as the paper's scenario gives them; `cycle`: with regions and the
/// receding-horizon cycle (else free flight with the consensus law alone).
pub fn params(id: u32, cycle: bool, baseline: Baseline) -> AgentParams {
    let limits = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
    let leader_limits = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
    let gain = ConsensusGain::triple_integrator(0.1).expect("gain");
    let period = 0.25;
    let regions = AgentRegionParams {
        spec: RegionSpec {
            space: RegionSpace::Space,
            bounds_min: Vec3::zeros(),
            bounds_max: Vec3::new(6.0, 5.0, 2.5),
            fov_radius: 3.0,
            iris: IrisOptions::default(),
            inflate: 0.11,
        },
        period,
        rounds: 2,
        seed_ahead: true,
        horizon: 2.0,
        vehicle_radius: 0.1,
        round_steps: 1,
    };
    let mut switch = SwitchSettings::default();
    switch.mpc.horizon = 20.0 * period / 2.0;
    let cycle_params = CycleParams {
        leader_mpc: MpcSettings { steps: 20, horizon: 2.0, ..MpcSettings::default() },
        switch,
        target_set: TargetSet::default(),
        radius: 0.1,
        margin: 0.02,
        fit_margin: 0.05,
        commit_steps: 10,
        control_period: H,
        prediction_every: 2,
        hysteresis: 2,
        assign_slots: false,
        deadlock: DeadlockMonitor::new(1.0, 1.0, 1.0),
        baseline,
        route: Some(crate::planner::route::RouteSettings::default()),
        reform_after_bottleneck: false,
        passage_order: false,
        give_way: true,
    };
    AgentParams {
        id: AgentId(id),
        limits,
        leader_limits,
        neighbours: neighbours(id),
        leader_link: true,
        formations: templates(),
        formation: FormationId(0),
        law: ConsensusLaw::new(&gain, 2.0, leader_limits.j_max, limits.j_max, SignMode::Exact),
        leader_start: Vec3::from(LEADER_START),
        targets: vec![Vec3::new(1.3, 1.0, 1.0), Vec3::new(4.9, 1.0, 1.0)],
        reach_radius: 0.15,
        planner_period: period,
        stale_after: 0.05,
        regions: cycle.then_some(regions),
        cycle: cycle.then_some(cycle_params),
    }
}

/// Follower `id` at rest at its square slot around the leader's start.
pub fn at_slot(id: u32) -> State {
    State::at_rest(Vec3::from(LEADER_START) + templates()[0].offset(id as usize - 1))
}

/// The paper's six obstacles (the corridor at x 2.2–3.8 and the boxes around it).
pub fn paper_obstacles() -> Vec<MovingObstacle> {
    let boxes = [
        ([2.2, 0.0, 0.0], [3.8, 0.55, 2.5]),
        ([2.2, 1.45, 0.0], [3.8, 2.0, 2.5]),
        ([2.3, 2.6, 0.0], [2.9, 3.1, 2.5]),
        ([3.4, 2.5, 0.0], [3.9, 3.0, 2.5]),
        ([5.6, 1.9, 0.0], [6.0, 2.6, 2.5]),
        ([0.0, 0.0, 0.0], [0.5, 0.5, 2.5]),
    ];
    boxes
        .iter()
        .map(|(lo, hi)| MovingObstacle {
            shape: Obstacle::from_box(&Vec3::from(*lo), &Vec3::from(*hi)),
            velocity: Vec3::zeros(),
        })
        .collect()
}

/// One agent fed by hand: messages in, time on, outbox and events read.
pub struct TestAgent {
    /// The agent.
    pub agent: Agent,
    /// Time of the next step, s.
    pub t: f64,
    /// Its measured state (held unless a test moves it).
    pub measured: State,
    /// Messages for the next step.
    pub inbox: Vec<Message>,
    /// The last step's output.
    pub out: AgentOutput,
    /// Every event so far, with its time.
    pub events: Vec<(f64, AgentEvent)>,
}

impl TestAgent {
    /// Agent `id` with `params`, at rest at its slot at t = 0.
    pub fn with(params: AgentParams) -> Self {
        let id = params.id.0;
        let (agent, ev) = Agent::new(params, crate::leader::StraightLinePlanner, 0.0);
        let events = ev.into_iter().map(|e| (0.0, e)).collect();
        Self { agent, t: 0.0, measured: at_slot(id), inbox: Vec::new(), out: AgentOutput::default(), events }
    }

    /// Agent 1 in free flight (no regions, no cycle).
    pub fn free() -> Self {
        Self::with(params(1, false, Baseline::Framework))
    }

    /// Agent 1 with regions and the cycle, in the open.
    pub fn cycle() -> Self {
        Self::with(params(1, true, Baseline::Framework))
    }

    /// Agent 1 with the cycle, stepped (hearing its neighbours) until its agreement of epoch 0
    /// runs: it has sent its proposal, so a proposal of epoch 0 is taken or refused on its
    /// content, not for its epoch.
    pub fn agreeing() -> Self {
        let mut a = Self::cycle();
        for _ in 0..100 {
            a.hear_neighbours();
            let sent = a.step().outbox.iter().any(|m| matches!(m.payload, Payload::Proposal(_)));
            a.t += H;
            if sent {
                return a;
            }
        }
        panic!("no proposal within 100 steps");
    }

    /// Queues a message for the next step.
    pub fn send(&mut self, m: Message) {
        self.inbox.push(m);
    }

    /// A state report of follower `from` at its slot, stamped `t` (s).
    pub fn report(from: u32, t: f64) -> Message {
        let r = StateReport {
            stamp: t,
            state: at_slot(from),
            jerk: Vec3::zeros(),
            formation: FormationId(0),
            offset: templates()[0].offset(from as usize - 1),
            hovering: false,
            alarm: None,
        };
        Message::new(AgentId(from), Payload::State(r))
    }

    /// A proposal of follower `from` for `epoch` that merged `heard` (besides itself): a
    /// one-step plan at rest at the origin, counting on the same agents.
    pub fn proposal(from: u32, epoch: u64, heard: &[u32]) -> Message {
        let mut set = AgentSet::only(AgentId(from));
        heard.iter().for_each(|&m| set.insert(AgentId(m)));
        let p = Proposal {
            candidate: Candidate {
                epoch,
                next: epoch + 1,
                pace: 1,
                cost: 1.0,
                origin: AgentId(from),
                t0: 0.0,
                start: State::at_rest(Vec3::zeros()),
                step: 0.1,
                jerks: vec![Vec3::zeros()],
            },
            verdict: Verdict { along: 0, at: vec![None; templates().len()] },
            ready: false,
            heard: set.clone(),
            complete: true,
            members: set,
            route: Vec::new(),
            stage: None,
            passages: Vec::new(),
            jams: Vec::new(),
            switch: None,
            planned: AgentSet::default(),
        };
        Message::new(AgentId(from), Payload::Proposal(Box::new(p)))
    }

    /// Queues a report from every neighbour, stamped now.
    pub fn hear_neighbours(&mut self) {
        for n in self.agent.params().neighbours.clone() {
            self.send(Self::report(n.0, self.t));
        }
    }

    /// One step at the current time (with an empty, open view when the agent asks for one).
    pub fn step(&mut self) -> &AgentOutput {
        let view = self.agent.needs_view(self.t).then(|| open_view(self.t, &self.measured.p));
        let inbox = std::mem::take(&mut self.inbox);
        let input = AgentInput { t: self.t, measured: self.measured, inbox: &inbox, view: view.as_ref() };
        self.agent.step(&input, &mut self.out);
        self.events.extend(self.out.events.iter().map(|e| (self.t, e.clone())));
        self.t = ((self.t / H).round() + 1.0) * H;
        &self.out
    }

    /// Steps until time `t` (s), hearing every neighbour at every step when `heard`.
    pub fn run_until(&mut self, t: f64, heard: bool) {
        while self.t < t - 1e-9 {
            if heard {
                self.hear_neighbours();
            }
            self.step();
        }
    }

    /// The reasons of the messages dropped in the last step.
    pub fn dropped(&self) -> Vec<DropReason> {
        self.out
            .events
            .iter()
            .filter_map(|e| match e {
                AgentEvent::MessageDropped { reason, .. } => Some(reason.clone()),
                _ => None,
            })
            .collect()
    }

    /// The commit decisions so far, in order.
    pub fn decisions(&self) -> Vec<crate::cycle::Commit> {
        self.events
            .iter()
            .filter_map(|(_, e)| match e {
                AgentEvent::CycleDecision { decision, .. } => Some(*decision),
                _ => None,
            })
            .collect()
    }

    /// How many events so far satisfy `f`.
    pub fn count(&self, f: impl Fn(&AgentEvent) -> bool) -> usize {
        self.events.iter().filter(|(_, e)| f(e)).count()
    }
}

/// A one-piece path of `origin` at rest at the origin, made in `epoch`, standing until `next`.
pub fn path(origin: u32, epoch: u64, next: u64) -> Candidate {
    Candidate {
        epoch,
        next,
        pace: 1,
        cost: 0.0,
        origin: AgentId(origin),
        t0: 0.0,
        start: State::at_rest(Vec3::zeros()),
        step: 0.1,
        jerks: vec![Vec3::zeros()],
    }
}

/// What a sensor sees in an empty world.
pub fn open_view(t: f64, p: &Vec3) -> SensorView {
    sense(&[], &[], t, p, 3.0, 2.0)
}

/// Four agents on the ring, perfect plants (exact triple integrators), messages delivered to
/// the neighbours at the next step; agents in `down` neither step nor send.
pub struct Team {
    /// The agents (index = id − 1).
    pub agents: Vec<Agent>,
    /// Their vehicles' states.
    pub states: Vec<State>,
    /// Time of the next step, s.
    pub t: f64,
    /// Every event, with time and agent id.
    pub events: Vec<(f64, u32, AgentEvent)>,
    /// Agents whose computers are down.
    pub down: Vec<bool>,
    /// Plans of this agent (its own and relayed) are lost on every link.
    pub lose_plans_of: Option<AgentId>,
    /// Every message this agent sends is lost (it still receives): silent, not down.
    pub silent: Option<AgentId>,
    /// Every message arrives this many control steps later than the next step.
    pub delay_steps: usize,
    /// Whether the own paths each agent sends are kept in `sent`.
    pub record_paths: bool,
    /// The own paths sent (with `record_paths`): sender id and path.
    pub sent: Vec<(u32, Candidate)>,
    obstacles: Vec<MovingObstacle>,
    inboxes: Vec<Vec<Message>>,
    in_flight: std::collections::VecDeque<Vec<Vec<Message>>>,
    outs: Vec<AgentOutput>,
}

impl Team {
    /// The team at its square slots with `obstacles`, under `baseline`.
    pub fn new(obstacles: Vec<MovingObstacle>, baseline: Baseline) -> Self {
        let mut agents = Vec::new();
        let mut events = Vec::new();
        for id in 1..=TEAM as u32 {
            let (a, ev) = Agent::new(params(id, true, baseline), crate::leader::StraightLinePlanner, 0.0);
            events.extend(ev.into_iter().map(|e| (0.0, id, e)));
            agents.push(a);
        }
        let states = (1..=TEAM as u32).map(at_slot).collect();
        let inboxes = (0..TEAM)
            .map(|i| neighbours(i as u32 + 1).iter().map(|n| agents[n.index()].announce(0.0, &at_slot(n.0))).collect())
            .collect();
        Self {
            agents,
            states,
            t: 0.0,
            events,
            down: vec![false; TEAM],
            lose_plans_of: None,
            silent: None,
            delay_steps: 0,
            record_paths: false,
            sent: Vec::new(),
            obstacles,
            inboxes,
            in_flight: std::collections::VecDeque::new(),
            outs: vec![AgentOutput::default(); TEAM],
        }
    }

    /// One step of every live agent, then the plants over one control period.
    pub fn step(&mut self) {
        let t = self.t;
        let mut next: Vec<Vec<Message>> = vec![Vec::new(); TEAM];
        for i in 0..TEAM {
            let inbox = std::mem::take(&mut self.inboxes[i]);
            if self.down[i] {
                self.outs[i] = AgentOutput::default();
                continue;
            }
            let a = &mut self.agents[i];
            let view = a.needs_view(t).then(|| sense(&self.obstacles, &[], t, &self.states[i].p, 3.0, 2.0));
            a.step(&AgentInput { t, measured: self.states[i], inbox: &inbox, view: view.as_ref() }, &mut self.outs[i]);
            self.events.extend(self.outs[i].events.iter().map(|e| (t, i as u32 + 1, e.clone())));
            if self.record_paths {
                let id = i as u32 + 1;
                for m in &self.outs[i].outbox {
                    if let Payload::Paths(list) = &m.payload {
                        self.sent.extend(list.iter().filter(|c| c.origin.0 == id).map(|c| (id, c.clone())));
                    }
                }
            }
            let lost = |m: &&Message| match (&m.payload, self.lose_plans_of) {
                (Payload::Paths(list), Some(x)) => list.iter().any(|c| c.origin == x),
                _ => false,
            };
            if self.silent == Some(AgentId(i as u32 + 1)) {
                continue;
            }
            for n in neighbours(i as u32 + 1) {
                next[n.index()].extend(self.outs[i].outbox.iter().filter(|m| !lost(m)).cloned());
            }
        }
        for (i, s) in self.states.iter_mut().enumerate() {
            *s = s.propagate(&self.outs[i].jerk, H);
        }
        self.in_flight.push_back(next);
        while self.in_flight.len() > self.delay_steps {
            let due = self.in_flight.pop_front().unwrap_or_default();
            for (inbox, mut m) in self.inboxes.iter_mut().zip(due) {
                inbox.append(&mut m);
            }
        }
        self.t = ((t / H).round() + 1.0) * H;
    }

    /// Steps until `t` (s).
    pub fn run_until(&mut self, t: f64) {
        while self.t < t - 1e-9 {
            self.step();
        }
    }

    /// The smallest distance between two vehicles now, m.
    pub fn min_distance(&self) -> f64 {
        let mut d = f64::INFINITY;
        for i in 0..TEAM {
            for j in i + 1..TEAM {
                d = d.min((self.states[i].p - self.states[j].p).norm());
            }
        }
        d
    }

    /// Agent `id`'s commit decisions, in order.
    pub fn decisions(&self, id: u32) -> Vec<crate::cycle::Commit> {
        self.events
            .iter()
            .filter(|(_, a, _)| *a == id)
            .filter_map(|(_, _, e)| match e {
                AgentEvent::CycleDecision { decision, .. } => Some(*decision),
                _ => None,
            })
            .collect()
    }

    /// The first event of agent `id` that `f` picks, with its time.
    pub fn first(&self, id: u32, f: impl Fn(&AgentEvent) -> bool) -> Option<(f64, &AgentEvent)> {
        self.events.iter().find(|(_, a, e)| *a == id && f(e)).map(|(t, _, e)| (*t, e))
    }
}
