//! The transport seam: the agents as the world sees them (Fig. 3 of the paper, the
//! communication layer between the agents' state machines).
//!
//! The world measures each vehicle, hands each agent its measured state and, when asked, its
//! sensor view, and gets back a jerk command and events. How the agents' messages travel is
//! the fleet's business: [`LocalFleet`] runs every agent in this process and carries their
//! messages through an in-process network (a [`LinkModel`] hook and the [`Faults`] of the
//! scenario); `skein-net`'s Zenoh fleet runs each agent as its own process and the agents talk
//! to each other over Zenoh. The agent code is the same in both.
//!
//! What the world reads of an agent besides its command (its mode, its slot offset, whether it
//! wants a sensor view, agent 1's copy of the virtual leader and common region, for the record)
//! comes through this trait too, so a remote fleet mirrors it from what the agents publish.

use std::collections::BTreeMap;

use skein_core::agent::{Agent, AgentInput, AgentOutput, CommonSnapshot};
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;
use skein_core::leader::{StraightLinePlanner, VirtualLeader};
use skein_core::message::Message;
use skein_core::region::sensing::SensorView;
use skein_core::Mode;

use crate::faults::{AgentFaultKind, Faults, LinkFaults};
use crate::scenario::Scenario;
use crate::sink::Sink;

/// What the simulated network does with a message sent at time `t` (s) from `from` to `to`.
/// The default delivers it unchanged for the receiver's next step (a perfect network); fault
/// models push nothing (loss), a changed copy (corruption) or extra messages (injection).
pub trait LinkModel {
    /// Pushes whatever arrives at `to` into `inbox` (the receiver's next inbox).
    fn transmit(&mut self, _t: f64, _from: AgentId, _to: AgentId, msg: &Message, inbox: &mut Vec<Message>) {
        inbox.push(msg.clone());
    }
}

/// Delivers every message.
#[derive(Debug, Default, Clone, Copy)]
pub struct PerfectLinks;

impl LinkModel for PerfectLinks {}

/// One agent's result of one step.
#[derive(Debug, Clone, Default)]
pub struct StepResult {
    /// Whether the agent stepped (false: its computer is down or unreachable; the world's
    /// flight-controller failsafe flies the vehicle).
    pub alive: bool,
    /// Its command, messages and events (the outbox as sent, for byte counts).
    pub output: AgentOutput,
    /// Wall-clock seconds of the step (0 if not measured).
    pub compute: f64,
    /// Bytes it broadcast in this step.
    pub bytes_sent: u64,
    /// Of those, bytes of known-map news (`Map` messages).
    pub map_bytes: u64,
}

/// Something the fleet itself reports (not an agent): lost messages, agent faults.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetNote {
    /// An agent fault started (`kind`: "crash" or "silent") or ended ("restart", "heard_again").
    AgentFault {
        /// 1-based agent id.
        agent: u32,
        /// What happened.
        kind: &'static str,
    },
}

/// The agents, stepped through their inputs and outputs only.
pub trait Fleet {
    /// Number of agents.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Whether agent `i` (0-based) wants its sensor view at time `t` (s).
    fn needs_view(&self, i: usize, t: f64) -> bool;
    /// Agent `i`'s mode.
    fn mode(&self, i: usize) -> Mode;
    /// Agent `i`'s slot offset Δp_i in the formation it flies, m.
    fn offset(&self, i: usize) -> Vec3;
    /// Agent 1's copy of the virtual leader, if known.
    fn leader(&self) -> Option<&VirtualLeader>;
    /// Agent 1's latest common region, if any.
    fn common_region(&self) -> Option<&CommonSnapshot>;
    /// Steps every agent at time `t` (s) on its measured state and view; fills `results`.
    fn step(
        &mut self,
        t: f64,
        measured: &[State],
        views: &[Option<SensorView>],
        results: &mut [StepResult],
        notes: &mut Vec<FleetNote>,
        sink: &mut dyn Sink,
    );
    /// Messages the network lost so far (faults), all links.
    fn messages_lost(&self) -> u64 {
        0
    }
}

/// Every agent in this process, with the in-process network.
pub struct LocalFleet<L: LinkModel = PerfectLinks> {
    scenario: Scenario,
    agents: Vec<Agent>,
    /// Down (crashed) agents: their state machine is gone until a restart.
    down: Vec<bool>,
    silent: Vec<bool>,
    links: L,
    faults: Faults,
    link_faults: Vec<LinkFaults>,
    /// Messages in flight: (delivery step, sequence) → (receiver index, message).
    in_flight: BTreeMap<(u64, u64), (usize, Message)>,
    seq: u64,
    inboxes: Vec<Vec<Message>>,
    scratch: Vec<Message>,
    lost: u64,
    /// Step the agents in parallel (with the `parallel` feature, from
    /// [`PARALLEL_MIN_AGENTS`] agents on).
    parallel: bool,
}

/// The smallest team whose agents step in parallel: below it one step of every agent costs
/// less than handing the work to other threads.
pub const PARALLEL_MIN_AGENTS: usize = 8;

impl<L: LinkModel> LocalFleet<L> {
    /// The agents of `scenario` with link model `links` and the scenario's faults.
    pub fn new(scenario: &Scenario, links: L) -> (Self, Vec<(u32, skein_core::AgentEvent)>) {
        let n = scenario.n();
        let mut events = Vec::new();
        let mut agents = Vec::with_capacity(n);
        for spec in &scenario.agents {
            let (agent, ev) = Agent::new(scenario.agent_params(spec.id), StraightLinePlanner, 0.0);
            events.extend(ev.into_iter().map(|e| (spec.id.0, e)));
            agents.push(agent);
        }
        let faults = scenario.faults.clone();
        let mut fleet = Self {
            link_faults: (0..n).map(|i| LinkFaults::new(&faults, scenario.seed, AgentId::from_index(i), n)).collect(),
            scenario: scenario.clone(),
            agents,
            down: vec![false; n],
            silent: vec![false; n],
            links,
            faults,
            in_flight: BTreeMap::new(),
            seq: 0,
            inboxes: vec![Vec::new(); n],
            scratch: Vec::new(),
            lost: 0,
            parallel: true,
        };
        // Start-up round: every agent announces its state so neighbours start with one.
        for (i, spec) in scenario.agents.iter().enumerate() {
            let msg = fleet.agents[i].announce(0.0, &spec.initial);
            fleet.route(0.0, 0, i, &msg);
        }
        (fleet, events)
    }

    /// Whether the agents step in parallel (on by default; the results are the same bits
    /// either way).
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// The agents (for inspection by tests; agents never see this).
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Routes `msg`, sent by agent `from` at step `k` (time `t`), to its neighbours; it
    /// arrives for step `k + 1` on a perfect link (`k` = 0 for the start-up announcement, which
    /// arrives for step 0).
    fn route(&mut self, t: f64, deliver: u64, from: usize, msg: &Message) {
        let id = AgentId::from_index(from);
        let h = self.scenario.control_period();
        let network = self.faults.network();
        for k in 0..self.scenario.graph.neighbours(id).len() {
            let to = self.scenario.graph.neighbours(id)[k];
            self.scratch.clear();
            self.links.transmit(t, id, to, msg, &mut self.scratch);
            for m in std::mem::take(&mut self.scratch) {
                let at = if network {
                    match self.link_faults[to.index()].draw(id) {
                        None => {
                            self.lost += 1;
                            continue;
                        }
                        // Late by whole control periods (a message that misses a step's start
                        // waits for the next).
                        Some(d) => deliver + (d / h - 1e-9).ceil().max(0.0) as u64,
                    }
                } else {
                    deliver
                };
                self.seq += 1;
                self.in_flight.insert((at, self.seq), (to.index(), m));
            }
        }
    }
}

impl<L: LinkModel> Fleet for LocalFleet<L> {
    fn len(&self) -> usize {
        self.agents.len()
    }

    fn needs_view(&self, i: usize, t: f64) -> bool {
        !self.down[i] && self.agents[i].needs_view(t)
    }

    fn mode(&self, i: usize) -> Mode {
        self.agents[i].mode()
    }

    fn offset(&self, i: usize) -> Vec3 {
        self.agents[i].offset()
    }

    fn leader(&self) -> Option<&VirtualLeader> {
        // The lowest-numbered agent whose computer is up (all copies agree).
        let i = (0..self.agents.len()).find(|&i| !self.down[i]).unwrap_or(0);
        self.agents.get(i).map(|a| a.leader())
    }

    fn common_region(&self) -> Option<&CommonSnapshot> {
        let i = (0..self.agents.len()).find(|&i| !self.down[i]).unwrap_or(0);
        self.agents.get(i).and_then(|a| a.common_region())
    }

    #[allow(clippy::needless_range_loop)] // agents, inputs and results share the index
    fn step(
        &mut self,
        t: f64,
        measured: &[State],
        views: &[Option<SensorView>],
        results: &mut [StepResult],
        notes: &mut Vec<FleetNote>,
        sink: &mut dyn Sink,
    ) {
        let h = self.scenario.control_period();
        let k = (t / h).round() as u64;
        // Agent faults that start or end now.
        for i in 0..self.agents.len() {
            let id = AgentId::from_index(i);
            let fault = self.faults.agent_at(id, t).map(|f| f.kind);
            let crashed = fault == Some(AgentFaultKind::Crash);
            if crashed && !self.down[i] {
                self.down[i] = true;
                notes.push(FleetNote::AgentFault { agent: id.0, kind: "crash" });
            } else if !crashed && self.down[i] {
                // The computer restarts from scratch: a new state machine that rejoins.
                let (agent, _events) =
                    Agent::rejoining(self.scenario.agent_params(id), StraightLinePlanner, t, &measured[i]);
                self.agents[i] = agent;
                self.down[i] = false;
                notes.push(FleetNote::AgentFault { agent: id.0, kind: "restart" });
            }
            let silent = fault == Some(AgentFaultKind::Silent);
            if silent != self.silent[i] {
                self.silent[i] = silent;
                notes.push(FleetNote::AgentFault { agent: id.0, kind: if silent { "silent" } else { "heard_again" } });
            }
        }
        // Deliveries due now.
        for inbox in &mut self.inboxes {
            inbox.clear();
        }
        while let Some(entry) = self.in_flight.first_entry() {
            if entry.key().0 > k {
                break;
            }
            let (to, m) = entry.remove();
            if !self.down[to] {
                self.inboxes[to].push(m);
            }
        }
        // Every live agent steps on its own input: a pure function of its state and that input,
        // so the agents step in parallel (rayon, both cores) in a large team and the results are
        // bit-identical to the sequential loop (tested). Compute time is measured here, outside
        // the pure agent, as the stepping thread's CPU time; it never enters the outputs of a
        // reproducible run.
        let (down, inboxes) = (&self.down, &self.inboxes);
        let step_one = |(i, (agent, r)): (usize, (&mut Agent, &mut StepResult))| {
            r.bytes_sent = 0;
            r.map_bytes = 0;
            r.compute = 0.0;
            if down[i] {
                r.alive = false;
                r.output = AgentOutput::default();
                return;
            }
            r.alive = true;
            let input = AgentInput { t, measured: measured[i], inbox: &inboxes[i], view: views[i].as_ref() };
            let clock = crate::cpu::thread_seconds();
            agent.step(&input, &mut r.output);
            r.compute = crate::cpu::thread_seconds() - clock;
        };
        if self.parallel && cfg!(feature = "parallel") && self.agents.len() >= PARALLEL_MIN_AGENTS {
            #[cfg(feature = "parallel")]
            {
                use rayon::prelude::*;
                self.agents.par_iter_mut().zip(results.par_iter_mut()).enumerate().for_each(step_one);
            }
        } else {
            self.agents.iter_mut().zip(results.iter_mut()).enumerate().for_each(step_one);
        }
        for i in 0..self.agents.len() {
            if !self.down[i] {
                let input = AgentInput { t, measured: measured[i], inbox: &self.inboxes[i], view: views[i].as_ref() };
                sink.agent_step(AgentId::from_index(i), &input, &results[i].output);
            }
        }
        for i in 0..self.agents.len() {
            if self.down[i] {
                continue;
            }
            let outbox = std::mem::take(&mut results[i].output.outbox);
            for msg in &outbox {
                let len = msg.wire_len() as u64;
                results[i].bytes_sent += len;
                if matches!(msg.payload, skein_core::message::Payload::Map(_)) {
                    results[i].map_bytes += len;
                }
                if self.silent[i] {
                    self.lost += self.scenario.graph.neighbours(AgentId::from_index(i)).len() as u64;
                } else {
                    self.route(t, k + 1, i, msg);
                }
            }
            results[i].output.outbox = outbox;
        }
    }

    fn messages_lost(&self) -> u64 {
        self.lost
    }
}

/// A stand-in for a vehicle whose computer is down: its flight controller brakes to hover
/// within the team's (virtual leader's) limits, which are inside the vehicle's (a braking
/// trajectory from the state at the failure), then holds.
#[derive(Debug, Clone)]
pub struct Failsafe {
    plan: skein_core::trajectory::Trajectory,
}

impl Failsafe {
    /// Starts braking at `t` (s) from `state`.
    pub fn new(t: f64, state: &State, scenario: &Scenario) -> Self {
        let settings = scenario
            .cycle
            .map(|c| c.leader_mpc)
            .unwrap_or(skein_core::planner::leader::MpcSettings { horizon: 2.0, ..Default::default() });
        // At the vehicle's own limits, as the team's emergency stop after the silence alarm
        // brakes a moment later: the vehicles of a formation then stop the same way, and the
        // others' estimates of where a lost vehicle stops (at these limits) hold.
        let (plan, _) = skein_core::planner::leader::braking(t, state, &scenario.limits, &settings);
        Self { plan }
    }

    /// The jerk over the control period starting at `t` (s) of length `h` (s), m/s³.
    pub fn jerk(&self, t: f64, h: f64) -> Vec3 {
        if t + 0.5 * h >= self.plan.end_time() {
            Vec3::zeros()
        } else {
            self.plan.sample(t + 0.5 * h).1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{AgentFault, AgentFaultKind};
    use crate::sink::NullSink;
    use skein_core::message::Payload;

    fn paper(faults: Vec<AgentFault>) -> Scenario {
        let text = include_str!("../../../scenarios/paper.toml");
        let mut sc = Scenario::from_toml_str(text, std::path::Path::new("paper.toml")).expect("paper");
        sc.faults.agents = faults;
        sc
    }

    /// Steps the fleet once at step `k` with the agents at their initial states.
    fn step(f: &mut LocalFleet, sc: &Scenario, k: u64, results: &mut [StepResult]) -> Vec<FleetNote> {
        let t = k as f64 * sc.control_period();
        let measured: Vec<State> = sc.agents.iter().map(|a| a.initial).collect();
        let views = vec![None; sc.n()];
        let mut notes = Vec::new();
        f.step(t, &measured, &views, results, &mut notes, &mut NullSink);
        notes
    }

    fn reports_from(f: &LocalFleet, i: usize) -> Vec<u32> {
        let mut v: Vec<u32> =
            f.inboxes[i].iter().filter(|m| matches!(m.payload, Payload::State(_))).map(|m| m.from.0).collect();
        v.sort();
        v
    }

    #[test]
    fn messages_reach_the_graph_neighbours_at_the_next_step() {
        let sc = paper(Vec::new());
        let (mut f, _) = LocalFleet::new(&sc, PerfectLinks);
        let mut results = vec![StepResult::default(); sc.n()];
        step(&mut f, &sc, 0, &mut results);
        // Step 0 delivers the start-up announcements: agent 1's ring neighbours are 2 and 4.
        assert_eq!(reports_from(&f, 0), vec![2, 4]);
        step(&mut f, &sc, 1, &mut results);
        assert_eq!(reports_from(&f, 0), vec![2, 4], "the reports of step 0, delivered at step 1");
        assert!(results.iter().all(|r| r.alive && r.bytes_sent > 0));
    }

    #[test]
    fn a_crashed_agent_neither_steps_nor_sends_and_restarts_as_a_rejoining_one() {
        let h = 0.005;
        let crash = AgentFault { id: 2, at: 2.0 * h, kind: AgentFaultKind::Crash, restart_after: Some(2.0 * h) };
        let sc = paper(vec![crash]);
        let (mut f, _) = LocalFleet::new(&sc, PerfectLinks);
        let mut results = vec![StepResult::default(); sc.n()];
        step(&mut f, &sc, 0, &mut results);
        step(&mut f, &sc, 1, &mut results);
        let notes = step(&mut f, &sc, 2, &mut results);
        assert_eq!(notes, vec![FleetNote::AgentFault { agent: 2, kind: "crash" }]);
        assert!(!results[1].alive && !f.needs_view(1, 0.0));
        step(&mut f, &sc, 3, &mut results);
        assert_eq!(reports_from(&f, 0), vec![4], "nothing from the crashed agent");
        let notes = step(&mut f, &sc, 4, &mut results);
        assert_eq!(notes, vec![FleetNote::AgentFault { agent: 2, kind: "restart" }]);
        assert!(results[1].alive && f.agents()[1].is_rejoining());
    }

    #[test]
    fn a_silent_agent_flies_but_what_it_sends_is_lost_and_counted() {
        let silent = AgentFault { id: 4, at: 0.0, kind: AgentFaultKind::Silent, restart_after: None };
        let sc = paper(vec![silent]);
        let (mut f, _) = LocalFleet::new(&sc, PerfectLinks);
        let mut results = vec![StepResult::default(); sc.n()];
        step(&mut f, &sc, 0, &mut results);
        let lost = f.messages_lost();
        step(&mut f, &sc, 1, &mut results);
        assert!(results[3].alive);
        assert_eq!(reports_from(&f, 0), vec![2], "4's report of step 0 never arrived");
        assert!(f.messages_lost() > lost);
    }
}
