//! One agent as its own process: `skein agent --scenario S --id I`.
//!
//! The node owns one [`skein_core::Agent`] (the same state machine as in-process) and a Zenoh
//! session. Per control step k it
//! 1. waits for the world's [`Tick`] k (measured state, sensor view);
//! 2. waits, until the step's **message deadline**, for every neighbour's bundle of step k − 1;
//!    a neighbour that misses the deadline is not waited for again until it is heard again, and
//!    its late messages are used at the step they arrive (one or more steps late: the agent's
//!    rules for stale reports, incomplete regions and incomplete agreements take over);
//! 3. steps the agent on its inbox (every message arrived and due, in order);
//! 4. publishes its messages to its neighbours (one [`Bundle`]) and its [`Command`] to the world.
//!
//! Time is the world's: the agent reads t from the tick, never from its own clock, so the
//! communication part Δt1 of a cycle is the n1 = Δt1/h steps of the world's clock, and each
//! step's message deadline is a real wall-clock deadline. Injected faults ([`skein_sim::faults`])
//! act at the receiver: a message is dropped or held back by whole steps.

use std::collections::BTreeMap;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use skein_core::agent::{Agent, AgentEvent, AgentInput, AgentOutput, DropReason};
use skein_core::graph::AgentId;
use skein_core::leader::StraightLinePlanner;
use skein_core::message::{Message, Payload};
use skein_core::trajectory::Trajectory;
use skein_sim::faults::{AgentFaultKind, LinkFaults};
use skein_sim::Scenario;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::config::NetConfig;
use crate::inbox::{subscribe, subscribe_liveliness};
use crate::protocol::{decode, encode, Bundle, Command, Keys, LeaderChange, Tick, WireEvent, NET_VERSION};
use crate::{wall_seconds, NetError};

/// How one agent process runs.
#[derive(Debug, Clone)]
pub struct AgentNodeOptions {
    /// The scenario (every agent reads the same file).
    pub scenario: Scenario,
    /// This agent.
    pub id: AgentId,
    /// Run name: the key prefix `skein/<run>/`.
    pub run: String,
    /// Endpoints.
    pub net: NetConfig,
    /// How long a step waits for its neighbours' messages of the step before (wall clock).
    pub message_deadline: Duration,
    /// No tick from the world for this long: the node gives up (wall clock).
    pub world_timeout: Duration,
    /// A restarted process: it joins at the first tick at or after this time (s), as a
    /// [`Agent::rejoining`] agent.
    pub rejoin_at: Option<f64>,
}

/// How an agent process ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AgentExit {
    /// The world ended the run.
    Finished,
    /// An injected crash at this time (s): the session was abandoned without a goodbye, as
    /// a crashing computer would; the caller should exit at once.
    Crashed(f64),
}

enum Input {
    Tick(Vec<u8>),
    Bundle(AgentId, Vec<u8>),
    Alive(AgentId, bool),
}

/// Runs one agent until the world ends the run (or an injected crash).
pub fn run_agent(opts: AgentNodeOptions) -> Result<AgentExit, NetError> {
    let sc = &opts.scenario;
    let id = opts.id;
    if id.0 == 0 || id.0 as usize > sc.n() {
        return Err(NetError::Usage(format!("--id {}: the scenario has agents 1..={}", id.0, sc.n())));
    }
    let keys = Keys::new(&opts.run).map_err(NetError::Usage)?;
    let neighbours = sc.graph.neighbours(id).to_vec();
    let h = sc.control_period();
    let session = zenoh::open(opts.net.zenoh()?).wait().map_err(|e| NetError::Zenoh(format!("open: {e}")))?;
    let (tx, rx) = mpsc::channel::<Input>();
    let payload = |s: &zenoh::sample::Sample| s.payload().to_bytes().into_owned();
    let mut subs = vec![subscribe(&session, keys.tick(id), &tx, move |s| Some(Input::Tick(payload(s))))?];
    for &j in &neighbours {
        subs.push(subscribe(&session, keys.out(j), &tx, move |s| Some(Input::Bundle(j, payload(s))))?);
    }
    let live = subscribe_liveliness(&session, keys.all_alive(), &tx, |s| {
        Keys::id_in(s.key_expr().as_str()).map(|a| Input::Alive(a, s.kind() == SampleKind::Put))
    })?;
    let out_pub = session
        .declare_publisher(keys.out(id))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| NetError::Zenoh(format!("publisher: {e}")))?;
    let cmd_pub = session
        .declare_publisher(keys.cmd(id))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| NetError::Zenoh(format!("publisher: {e}")))?;
    // Subscribers first, then the token: whoever sees the token can reach the subscribers.
    // A restarted process declares it only when it joins (the world then waits for it again).
    let declare = |key: String| {
        session.liveliness().declare_token(key).wait().map_err(|e| NetError::Zenoh(format!("token: {e}")))
    };
    let mut token = if opts.rejoin_at.is_none() { Some(declare(keys.alive(id))?) } else { None };

    let mut node = Node::new(&opts, neighbours.clone());
    // Wait until every neighbour is up (its subscribers exist), then announce and say ready.
    let deadline = Instant::now() + Duration::from_millis(opts.net.connect_timeout_ms.max(1000));
    let mut up = std::collections::BTreeSet::new();
    while !neighbours.iter().all(|j| up.contains(j)) && opts.rejoin_at.is_none() {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(Input::Alive(a, true)) => {
                up.insert(a);
            }
            Ok(other) => node.buffer(other),
            Err(_) => {
                let missing: Vec<String> =
                    neighbours.iter().filter(|j| !up.contains(j)).map(|j| j.0.to_string()).collect();
                return Err(NetError::Timeout(format!(
                    "agent {}: neighbours {} did not come up within {} ms",
                    id.0,
                    missing.join(", "),
                    opts.net.connect_timeout_ms
                )));
            }
        }
    }
    if opts.rejoin_at.is_none() {
        let spec = &sc.agents[id.index()];
        let hello = node.agent.as_ref().expect("agent").announce(0.0, &spec.initial);
        let b = Bundle { version: NET_VERSION, from: id, k: -1, sent_at: wall_seconds(), messages: vec![hello] };
        out_pub.put(encode(&b)).wait().map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
    }
    let mut ready = if opts.rejoin_at.is_none() { Some(declare(keys.ready(id))?) } else { None };

    let mut last_tick = Instant::now();
    loop {
        let input = match node.take_buffered() {
            Some(i) => i,
            None => match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(i) => i,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if last_tick.elapsed() > opts.world_timeout {
                        return Err(NetError::Timeout(format!(
                            "agent {}: no tick from the world for {:.1} s",
                            id.0,
                            opts.world_timeout.as_secs_f64()
                        )));
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(NetError::Zenoh("input channel closed".into()))
                }
            },
        };
        let bytes = match input {
            Input::Tick(b) => b,
            other => {
                node.take(other);
                continue;
            }
        };
        last_tick = Instant::now();
        let Some(tick) = decode::<Tick>(&bytes) else {
            node.garbage += 1;
            continue;
        };
        if tick.end {
            break;
        }
        if node.last_k.is_some_and(|k| tick.k <= k) {
            continue;
        }
        if node.agent.is_none() {
            // A restarted process: join at the first tick at or after its restart time.
            if tick.t + 1e-9 < opts.rejoin_at.unwrap_or(0.0) {
                continue;
            }
            let (agent, events) = Agent::rejoining(sc.agent_params(id), StraightLinePlanner, tick.t, &tick.measured);
            node.start_events = events;
            node.agent = Some(agent);
            token = Some(declare(keys.alive(id))?);
            ready = Some(declare(keys.ready(id))?);
        }
        if let Some(f) = sc.faults.agent_at(id, tick.t) {
            if f.kind == AgentFaultKind::Crash {
                // No goodbye: the session and its tokens vanish as with a dead computer.
                std::mem::forget(ready);
                std::mem::forget(token);
                std::mem::forget(subs);
                std::mem::forget(live);
                std::mem::forget(out_pub);
                std::mem::forget(cmd_pub);
                std::mem::forget(session);
                return Ok(AgentExit::Crashed(tick.t));
            }
        }
        let silent = sc.faults.agent_at(id, tick.t).is_some_and(|f| f.kind == AgentFaultKind::Silent);
        // Step 2: the neighbours' bundles of step k − 1, until the deadline.
        let deadline = Instant::now() + opts.message_deadline;
        while !node.have_all(tick.k) {
            match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(i @ Input::Tick(_)) => node.buffer(i),
                Ok(other) => node.take(other),
                Err(_) => break,
            }
        }
        node.mark_behind(tick.k);
        let cmd = node.step(&tick, h);
        if !silent {
            let b = Bundle {
                version: NET_VERSION,
                from: id,
                k: tick.k as i64,
                sent_at: wall_seconds(),
                messages: std::mem::take(&mut node.outbox),
            };
            out_pub.put(encode(&b)).wait().map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
        }
        node.outbox.clear();
        cmd_pub.put(encode(&cmd)).wait().map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
    }
    drop(ready);
    drop(token);
    drop(subs);
    drop(live);
    session.close().wait().map_err(|e| NetError::Zenoh(format!("close: {e}")))?;
    Ok(AgentExit::Finished)
}

/// The node's state between the network and the agent (no I/O here).
struct Node {
    id: AgentId,
    agent: Option<Agent>,
    scenario: Scenario,
    neighbours: Vec<AgentId>,
    faults: LinkFaults,
    /// Messages due: (step due, step sent, sender, index in its bundle) → message. The order
    /// is the in-process network's, whatever order the bundles arrived in, so an on-time run
    /// is step for step the in-process run.
    due: BTreeMap<(i64, i64, u32, usize), Message>,
    /// Newest bundle step heard per neighbour.
    heard: BTreeMap<AgentId, i64>,
    /// Neighbours not waited for (they missed a deadline and have not caught up).
    behind: std::collections::BTreeSet<AgentId>,
    buffered: std::collections::VecDeque<Input>,
    last_k: Option<u64>,
    outbox: Vec<Message>,
    out: AgentOutput,
    inbox: Vec<Message>,
    start_events: Vec<AgentEvent>,
    last_plan: Option<Trajectory>,
    last_common: Option<u64>,
    late: u64,
    garbage: u64,
    latency_state: Vec<f64>,
    latency_planes: Vec<f64>,
}

impl Node {
    fn new(opts: &AgentNodeOptions, neighbours: Vec<AgentId>) -> Self {
        let sc = &opts.scenario;
        let agent = opts.rejoin_at.is_none().then(|| Agent::new(sc.agent_params(opts.id), StraightLinePlanner, 0.0));
        let (agent, start_events) = match agent {
            Some((a, e)) => (Some(a), e),
            None => (None, Vec::new()),
        };
        Self {
            id: opts.id,
            agent,
            faults: LinkFaults::new(&sc.faults, sc.seed, opts.id, sc.n()),
            scenario: sc.clone(),
            neighbours,
            due: BTreeMap::new(),
            heard: BTreeMap::new(),
            behind: Default::default(),
            buffered: Default::default(),
            last_k: None,
            outbox: Vec::new(),
            out: AgentOutput::default(),
            inbox: Vec::new(),
            start_events,
            last_plan: None,
            last_common: None,
            late: 0,
            garbage: 0,
            latency_state: Vec::new(),
            latency_planes: Vec::new(),
        }
    }

    fn buffer(&mut self, i: Input) {
        self.buffered.push_back(i);
    }

    fn take_buffered(&mut self) -> Option<Input> {
        self.buffered.pop_front()
    }

    /// Takes a bundle or a liveliness change.
    fn take(&mut self, i: Input) {
        match i {
            Input::Bundle(from, bytes) => self.take_bundle(from, &bytes),
            Input::Alive(..) | Input::Tick(_) => {}
        }
    }

    fn take_bundle(&mut self, from: AgentId, bytes: &[u8]) {
        let Some(b) = decode::<Bundle>(bytes).filter(|b| b.from == from) else {
            // Not a bundle, or someone publishing on another agent's key.
            self.garbage += 1;
            self.out.events.push(AgentEvent::MessageDropped { from, reason: DropReason::Undecodable });
            return;
        };
        let now = wall_seconds();
        if b.sent_at.is_finite() && b.k >= 0 {
            let has_planes = b.messages.iter().any(|m| matches!(m.payload, Payload::Planes(_)));
            let lat = (now - b.sent_at).max(0.0);
            if has_planes {
                self.latency_planes.push(lat);
            } else {
                self.latency_state.push(lat);
            }
        }
        if let Some(k) = self.last_k {
            if b.k < k as i64 {
                // Its step's deadline has passed.
                self.late += 1;
            }
        }
        let e = self.heard.entry(from).or_insert(-2);
        *e = (*e).max(b.k);
        let h = self.scenario.control_period();
        for (idx, m) in b.messages.into_iter().enumerate() {
            // Injected faults act here, at the receiver.
            if let Some(d) = self.faults.draw(from) {
                let due = b.k + 1 + (d / h - 1e-9).ceil().max(0.0) as i64;
                self.due.insert((due, b.k, from.0, idx), m);
            }
        }
    }

    /// Whether every neighbour not behind has sent its bundle of step k − 1.
    fn have_all(&self, k: u64) -> bool {
        let want = k as i64 - 1;
        self.neighbours
            .iter()
            .filter(|j| !self.behind.contains(j))
            .all(|j| self.heard.get(j).is_some_and(|&h| h >= want))
    }

    fn mark_behind(&mut self, k: u64) {
        let want = k as i64 - 1;
        for &j in &self.neighbours {
            if self.heard.get(&j).is_some_and(|&h| h >= want) {
                self.behind.remove(&j);
            } else {
                self.behind.insert(j);
            }
        }
    }

    /// The inbox of step `k`: every message due by then, in the in-process network's order
    /// (step due, step sent, sender, index in its bundle), whatever order the bundles came in.
    fn fill_inbox(&mut self, k: i64) {
        self.inbox.clear();
        while let Some(e) = self.due.first_entry() {
            if e.key().0 > k {
                break;
            }
            self.inbox.push(e.remove());
        }
    }

    fn step(&mut self, tick: &Tick, h: f64) -> Command {
        self.fill_inbox(tick.k as i64);
        let pending_events = std::mem::take(&mut self.out.events);
        let agent = self.agent.as_mut().expect("agent");
        let input = AgentInput { t: tick.t, measured: tick.measured, inbox: &self.inbox, view: tick.view.as_ref() };
        let clock = Instant::now();
        agent.step(&input, &mut self.out);
        let compute = clock.elapsed().as_secs_f64();
        self.last_k = Some(tick.k);
        let events: Vec<WireEvent> = std::mem::take(&mut self.start_events)
            .into_iter()
            .chain(pending_events)
            .chain(self.out.events.iter().cloned())
            .map(WireEvent)
            .collect();
        let bytes_sent = self.out.outbox.iter().map(|m| m.wire_len() as u64).sum();
        let map_bytes = self
            .out
            .outbox
            .iter()
            .filter(|m| matches!(m.payload, skein_core::message::Payload::Map(_)))
            .map(|m| m.wire_len() as u64)
            .sum();
        self.outbox = std::mem::take(&mut self.out.outbox);
        self.out.events.clear();
        // Every agent reports its leader copy and common region (the world records the
        // lowest-numbered live agent's: all copies agree).
        let first = true;
        let leader = if first {
            let plan = agent.leader().plan();
            let change = match &self.last_plan {
                Some(old) if old == plan => None,
                Some(old) => {
                    let from = old.common_prefix(plan);
                    Some(LeaderChange { from, tail: plan.segments()[from..].to_vec() })
                }
                None => Some(LeaderChange { from: 0, tail: plan.segments().to_vec() }),
            };
            if change.is_some() {
                self.last_plan = Some(plan.clone());
            }
            change
        } else {
            None
        };
        let common =
            if first { agent.common_region().filter(|c| self.last_common != Some(c.epoch)).cloned() } else { None };
        if let Some(c) = &common {
            self.last_common = Some(c.epoch);
        }
        let (state_lat, planes_lat) =
            (std::mem::take(&mut self.latency_state), std::mem::take(&mut self.latency_planes));
        Command {
            version: NET_VERSION,
            from: self.id,
            k: tick.k,
            jerk: self.out.jerk,
            events,
            mode: agent.mode(),
            offset: agent.offset(),
            needs_view_next: agent.needs_view(tick.t + h),
            compute,
            bytes_sent,
            map_bytes,
            late: self.late,
            garbage: self.garbage,
            lost: self.faults.lost(),
            leader,
            common,
            latency_state: state_lat,
            latency_planes: planes_lat,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::message::StateReport;
    use skein_core::{FormationId, State, Vec3};

    fn node() -> Node {
        let text = include_str!("../../../scenarios/paper.toml");
        let scenario = Scenario::from_toml_str(text, std::path::Path::new("paper.toml")).expect("paper");
        let opts = AgentNodeOptions {
            scenario,
            id: AgentId(1),
            run: "t".into(),
            net: NetConfig { listen: vec![], connect: vec![], connect_timeout_ms: 10, file: None },
            message_deadline: Duration::from_millis(10),
            world_timeout: Duration::from_millis(10),
            rejoin_at: None,
        };
        Node::new(&opts, vec![AgentId(2), AgentId(4)])
    }

    /// A bundle of `n` state reports of `from` sent in step `k`, stamped so that they can be told
    /// apart (stamp = k + index / 10).
    fn bundle(from: u32, k: i64, n: usize) -> Vec<u8> {
        let messages = (0..n)
            .map(|i| {
                let r = StateReport {
                    stamp: k as f64 + i as f64 / 10.0,
                    state: State::at_rest(Vec3::zeros()),
                    jerk: Vec3::zeros(),
                    formation: FormationId(0),
                    offset: Vec3::zeros(),
                    hovering: false,
                    alarm: None,
                };
                Message::new(AgentId(from), Payload::State(r))
            })
            .collect();
        encode(&Bundle { version: NET_VERSION, from: AgentId(from), k, sent_at: 0.0, messages })
    }

    fn order(node: &Node) -> Vec<(u32, f64)> {
        node.inbox
            .iter()
            .map(|m| match &m.payload {
                Payload::State(r) => (m.from.0, r.stamp),
                _ => unreachable!("only reports here"),
            })
            .collect()
    }

    #[test]
    fn the_inbox_is_in_the_in_process_order_whatever_the_arrival_order() {
        let mut a = node();
        let mut b = node();
        let bundles = [(4, 3, 1), (2, 3, 2), (2, 2, 1)];
        for &(from, k, n) in &bundles {
            a.take_bundle(AgentId(from), &bundle(from, k, n));
        }
        for &(from, k, n) in bundles.iter().rev() {
            b.take_bundle(AgentId(from), &bundle(from, k, n));
        }
        a.fill_inbox(3);
        assert_eq!(order(&a), vec![(2, 2.0)], "only what is due by step 3 (sent in step 2)");
        a.fill_inbox(4);
        b.fill_inbox(4);
        // Due step, then step sent, then sender, then the index in the bundle.
        assert_eq!(order(&a), vec![(2, 3.0), (2, 3.1), (4, 3.0)]);
        assert_eq!(order(&b), vec![(2, 2.0), (2, 3.0), (2, 3.1), (4, 3.0)]);
    }

    #[test]
    fn a_bundle_on_another_agents_key_is_garbage_not_its_message() {
        let mut n = node();
        n.take_bundle(AgentId(2), &bundle(4, 1, 1)); // says it is 4's, came on 2's key
        n.take_bundle(AgentId(2), &[0xde, 0xad]);
        assert_eq!(n.garbage, 2);
        assert!(n.due.is_empty());
        let undecodable = n
            .out
            .events
            .iter()
            .filter(|e| matches!(e, AgentEvent::MessageDropped { reason: DropReason::Undecodable, .. }));
        assert_eq!(undecodable.count(), 2);
    }

    #[test]
    fn a_late_bundle_is_counted_late() {
        let mut n = node();
        n.last_k = Some(5);
        n.take_bundle(AgentId(2), &bundle(2, 3, 1));
        assert_eq!(n.late, 1);
    }
}
