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
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use skein_core::agent::{Agent, AgentEvent, AgentInput, AgentOutput};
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
use crate::inbox::{subscribe, subscribe_liveliness, Gate, Tally, QUEUE_INPUTS};
use crate::plan_seals::PlanSeals;
use crate::protocol::{decode, encode, Bundle, Command, Keys, LeaderChange, Tick, WireEvent, NET_VERSION};
use crate::security::{now_us, Kind, Opened, ReplayGuard, Security, Sequence};
use crate::{wall_seconds, NetError};

/// Most messages in one bundle (an agent sends a handful per step).
pub const MAX_BUNDLE_MESSAGES: usize = 64;
/// Most messages waiting to be due (held back by injected delay or sent early), and their
/// bytes; beyond either the farthest-due are dropped and counted (`due_full`).
pub const MAX_DUE: usize = 65_536;
/// See [`MAX_DUE`].
pub const MAX_DUE_BYTES: usize = 64 << 20;
/// A bundle more than this many steps older than the agent's step is dropped (`out_of_window`).
pub const LATE_STEPS: i64 = 4000;
/// A tick more than this many steps ahead of the last is dropped (`out_of_window`): the world
/// sends every step.
pub const TICK_GAP: u64 = 1000;
/// Ticks and bundles read while waiting for something else, at most (oldest dropped).
const MAX_BUFFERED: usize = 4096;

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
    /// Keys (the roster and this agent's own), or insecure.
    pub security: Security,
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
    Tick(Opened),
    Bundle(AgentId, Opened),
    Alive(AgentId, bool),
}

impl Input {
    fn bytes(&self) -> usize {
        match self {
            Input::Tick(o) | Input::Bundle(_, o) => o.body.len(),
            Input::Alive(..) => 0,
        }
    }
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
    for e in opts.net.exposed() {
        eprintln!("note: agent {} listens on {e}, which is not loopback: reachable from the network", id.0);
    }
    let session = zenoh::open(opts.net.zenoh()?).wait().map_err(|e| NetError::Zenoh(format!("open: {e}")))?;
    let (tx, rx) = mpsc::sync_channel::<Input>(QUEUE_INPUTS);
    let gate = Gate::new(opts.security.clone());
    let tally = gate.tally.clone();
    let g = gate.clone();
    let mut subs =
        vec![subscribe(&session, keys.tick(id), &tx, &tally, move |s| g.open(s, Kind::Tick, None).map(Input::Tick))?];
    for &j in &neighbours {
        let g = gate.clone();
        subs.push(subscribe(&session, keys.out(j), &tx, &tally, move |s| {
            g.open(s, Kind::Bundle, Some(j.0)).map(|o| Input::Bundle(j, o))
        })?);
    }
    let mut seq = Sequence::now();
    let seal = |kind, seq: &mut Sequence, body: &[u8]| gate.security().seal(kind, seq.advance(), body);
    let live = subscribe_liveliness(&session, keys.all_alive(), &tx, &tally, |s| {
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

    let mut node = Node::new(&opts, neighbours.clone(), tally.clone());
    // Wait until every neighbour is up (its subscribers exist), then announce and say ready.
    let deadline = Instant::now() + Duration::from_millis(opts.net.connect_timeout_ms.max(1000));
    let mut up = std::collections::BTreeSet::new();
    while !neighbours.iter().all(|j| up.contains(j)) && opts.rejoin_at.is_none() {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(Input::Alive(a, true)) => {
                up.insert(a);
            }
            Ok(other) => {
                gate.release(other.bytes());
                node.buffer(other)
            }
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
        let b = Bundle {
            version: NET_VERSION,
            from: id,
            k: -1,
            sent_at: wall_seconds(),
            messages: vec![hello],
            seals: Vec::new(),
        };
        out_pub
            .put(seal(Kind::Bundle, &mut seq, &encode(&b)))
            .wait()
            .map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
    }
    let mut ready = if opts.rejoin_at.is_none() { Some(declare(keys.ready(id))?) } else { None };

    let mut last_tick = Instant::now();
    loop {
        let input = match node.take_buffered() {
            Some(i) => i,
            None => match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(i) => {
                    gate.release(i.bytes());
                    i
                }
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
        let opened = match input {
            Input::Tick(o) => o,
            other => {
                node.take(other);
                continue;
            }
        };
        let Some(tick) = node.admit_tick(&opened, h) else { continue };
        last_tick = Instant::now();
        if tick.end {
            break;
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
                Ok(i) => {
                    gate.release(i.bytes());
                    match i {
                        i @ Input::Tick(_) => node.buffer(i),
                        other => node.take(other),
                    }
                }
                Err(_) => break,
            }
        }
        node.mark_behind(tick.k);
        let cmd = node.step(&tick, h);
        if !silent {
            let messages = std::mem::take(&mut node.outbox);
            let seals = node.seals.outgoing(gate.security(), id, &messages);
            let b =
                Bundle { version: NET_VERSION, from: id, k: tick.k as i64, sent_at: wall_seconds(), messages, seals };
            out_pub
                .put(seal(Kind::Bundle, &mut seq, &encode(&b)))
                .wait()
                .map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
        }
        node.outbox.clear();
        cmd_pub
            .put(seal(Kind::Command, &mut seq, &encode(&cmd)))
            .wait()
            .map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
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
    /// Messages due: (step due, step sent, sender, index in its bundle) → (message, its share
    /// of the bundle's bytes). The order is the in-process network's, whatever order the
    /// bundles arrived in, so an on-time run is step for step the in-process run.
    due: BTreeMap<(i64, i64, u32, usize), (Message, usize)>,
    due_bytes: usize,
    /// Replays refused per (signer, kind).
    replay: ReplayGuard,
    /// Drops by kind, this receiver's own count (shared with the subscription callbacks).
    /// Newest bundle step heard per neighbour.
    heard: BTreeMap<AgentId, i64>,
    /// Neighbours not waited for (they missed a deadline and have not caught up).
    behind: std::collections::BTreeSet<AgentId>,
    buffered: std::collections::VecDeque<Input>,
    /// The last step stepped.
    last_k: Option<u64>,
    /// The newest tick taken (stepped or, by a restarted agent waiting to rejoin, skipped):
    /// bundles are taken within a window around it.
    seen_k: Option<u64>,
    outbox: Vec<Message>,
    out: AgentOutput,
    inbox: Vec<Message>,
    start_events: Vec<AgentEvent>,
    last_plan: Option<Trajectory>,
    last_common: Option<u64>,
    late: u64,
    tally: Arc<Tally>,
    /// How this agent seals and checks (the authors' seals of relayed plans are checked here).
    security: Security,
    /// Author seals of plans, checked or made, for relaying.
    seals: PlanSeals,
    latency_state: Vec<f64>,
    latency_planes: Vec<f64>,
}

impl Node {
    fn new(opts: &AgentNodeOptions, neighbours: Vec<AgentId>, tally: Arc<Tally>) -> Self {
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
            due_bytes: 0,
            replay: ReplayGuard::new(now_us()),
            heard: BTreeMap::new(),
            behind: Default::default(),
            buffered: Default::default(),
            last_k: None,
            seen_k: None,
            outbox: Vec::new(),
            out: AgentOutput::default(),
            inbox: Vec::new(),
            start_events,
            last_plan: None,
            last_common: None,
            late: 0,
            tally,
            security: opts.security.clone(),
            seals: PlanSeals::default(),
            latency_state: Vec::new(),
            latency_planes: Vec::new(),
        }
    }

    fn buffer(&mut self, i: Input) {
        if self.buffered.len() >= MAX_BUFFERED {
            self.buffered.pop_front();
            self.tally.add("buffer_full");
        }
        self.buffered.push_back(i);
    }

    fn take_buffered(&mut self) -> Option<Input> {
        self.buffered.pop_front()
    }

    /// Takes a bundle or a liveliness change.
    fn take(&mut self, i: Input) {
        match i {
            Input::Bundle(from, o) => {
                if let Err(reason) = self.replay.admit(&o) {
                    self.tally.add(reason.kind());
                    return;
                }
                self.take_bundle(from, &o.body)
            }
            Input::Alive(..) | Input::Tick(_) => {}
        }
    }

    /// The tick in an opened payload, if it is new and well-formed: the step after the last
    /// one (within [`TICK_GAP`]), at its time k·h, with a finite state. Refused ticks are
    /// counted.
    fn admit_tick(&mut self, o: &Opened, h: f64) -> Option<Tick> {
        if let Err(reason) = self.replay.admit(o) {
            self.tally.add(reason.kind());
            return None;
        }
        let Some(tick) = decode::<Tick>(&o.body) else {
            self.tally.add("undecodable");
            return None;
        };
        if tick.end {
            return Some(tick);
        }
        if self.last_k.is_some_and(|k| tick.k <= k) {
            return None; // a step already taken (a second copy)
        }
        let on_clock = (tick.t - tick.k as f64 * h).abs() <= 1e-6 * tick.t.abs().max(1.0);
        if self.seen_k.is_some_and(|k| tick.k > k + TICK_GAP) || !on_clock {
            self.tally.add("out_of_window");
            return None;
        }
        if !tick.measured.is_finite() {
            self.tally.add("non_finite");
            return None;
        }
        self.seen_k = Some(self.seen_k.map_or(tick.k, |k| k.max(tick.k)));
        Some(tick)
    }

    /// Takes the body of a bundle that came, sealed, on neighbour `from`'s key: every message
    /// must be `from`'s own (relayed content travels inside `from`'s messages), the step
    /// within the window around this agent's, the count within [`MAX_BUNDLE_MESSAGES`].
    fn take_bundle(&mut self, from: AgentId, bytes: &[u8]) {
        let Some(mut b) = decode::<Bundle>(bytes) else {
            self.tally.add("undecodable");
            return;
        };
        if b.from != from || b.messages.iter().any(|m| m.from != from) {
            // Someone else's messages under `from`'s signature.
            self.tally.add("unauthenticated");
            return;
        }
        if b.messages.len() > MAX_BUNDLE_MESSAGES {
            self.tally.add("too_large");
            return;
        }
        let now_k = self.seen_k.map_or(0, |k| k as i64);
        if b.k < -1 || b.k > now_k + 2 || b.k < now_k - LATE_STEPS {
            self.tally.add("out_of_window");
            return;
        }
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
        // Plans relayed without their author's seal (forged by a team member) go no further.
        for _ in 0..self.seals.incoming(&self.security, &mut b.messages, &b.seals) {
            self.tally.add("unauthenticated");
        }
        let e = self.heard.entry(from).or_insert(-2);
        *e = (*e).max(b.k);
        let h = self.scenario.control_period();
        let share = bytes.len() / b.messages.len().max(1) + 1;
        for (idx, m) in b.messages.into_iter().enumerate() {
            // Injected faults act here, at the receiver.
            if let Some(d) = self.faults.draw(from) {
                let due = b.k + 1 + (d / h - 1e-9).ceil().max(0.0) as i64;
                if self.due.insert((due, b.k, from.0, idx), (m, share)).is_none() {
                    self.due_bytes += share;
                }
            }
        }
        // Bounded: the farthest-due go first.
        while self.due.len() > MAX_DUE || self.due_bytes > MAX_DUE_BYTES {
            let Some((_, (_, n))) = self.due.pop_last() else { break };
            self.due_bytes -= n;
            self.tally.add("due_full");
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
            let (m, n) = e.remove();
            self.due_bytes -= n;
            self.inbox.push(m);
        }
    }

    fn step(&mut self, tick: &Tick, h: f64) -> Command {
        self.fill_inbox(tick.k as i64);
        let pending_events = std::mem::take(&mut self.out.events);
        let agent = self.agent.as_mut().expect("agent");
        let input = AgentInput { t: tick.t, measured: tick.measured, inbox: &self.inbox, view: tick.view.as_ref() };
        let clock = skein_sim::cpu::thread_seconds();
        agent.step(&input, &mut self.out);
        let compute = skein_sim::cpu::thread_seconds() - clock;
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
            dropped: self.tally.counts(),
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
            net: NetConfig {
                listen: vec![],
                connect: vec![],
                connect_timeout_ms: 10,
                file: None,
                fallback_listen: vec![],
                tls: None,
            },
            message_deadline: Duration::from_millis(10),
            world_timeout: Duration::from_millis(10),
            rejoin_at: None,
            security: Security::Insecure { id: 1 },
        };
        Node::new(&opts, vec![AgentId(2), AgentId(4)], Arc::default())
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
        encode(&Bundle { version: NET_VERSION, from: AgentId(from), k, sent_at: 0.0, messages, seals: Vec::new() })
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
        a.seen_k = Some(2);
        b.seen_k = Some(2);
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

    fn dropped(n: &Node, kind: &str) -> u64 {
        n.tally.counts().get(kind).copied().unwrap_or(0)
    }

    #[test]
    fn a_bundle_on_another_agents_key_is_dropped_not_its_message() {
        let mut n = node();
        n.take_bundle(AgentId(2), &bundle(4, 1, 1)); // says it is 4's, came on 2's key
        n.take_bundle(AgentId(2), &[0xde, 0xad]);
        // A bundle of 2 with a message that claims to be 4's.
        let mut b: Bundle = decode(&bundle(2, 1, 2)).unwrap();
        b.messages[1].from = AgentId(4);
        n.take_bundle(AgentId(2), &encode(&b));
        assert_eq!((dropped(&n, "unauthenticated"), dropped(&n, "undecodable")), (2, 1));
        assert!(n.due.is_empty());
        assert!(n.out.events.is_empty(), "transport drops are the node's count, not agent events");
    }

    /// Issue 17: a team member (agent 2, with its valid key) relays a plan it forged for
    /// agent 4; the node drops the forged plan, counts it, and passes agent 4's real plan
    /// (relayed by 2 with 4's own seal) on to the agent.
    #[test]
    fn a_plan_forged_by_a_team_member_is_dropped_and_the_authors_plan_passes() {
        use skein_core::message::Candidate;
        let (roster, ids) = crate::security::generate(4).unwrap();
        let sec = |i: usize| Security::Keys { roster: roster.clone(), me: Box::new(ids[i].clone()) };
        let mut n = node();
        n.security = sec(1);
        n.seen_k = Some(1);
        let plan = |x: f64| Candidate {
            epoch: 1,
            next: 2,
            pace: 1,
            cost: 1.0,
            origin: AgentId(4),
            t0: 0.0,
            start: State::at_rest(Vec3::new(x, 1.0, 1.0)),
            step: 0.1,
            jerks: vec![Vec3::zeros()],
        };
        let real = vec![Message::new(AgentId(4), Payload::Paths(vec![plan(1.0)]))];
        let seal = PlanSeals::default().outgoing(&sec(4), AgentId(4), &real);
        let relay = |c: Candidate, seals: Vec<Vec<u8>>| {
            let messages = vec![Message::new(AgentId(2), Payload::Paths(vec![c]))];
            encode(&Bundle { version: NET_VERSION, from: AgentId(2), k: 1, sent_at: 0.0, messages, seals })
        };
        // Forged: signed by 2, or with 4's seal of another plan, or with none.
        let forged = plan(3.0);
        let by_2 = sec(2).sign_plan(&postcard::to_allocvec(&forged).unwrap()).unwrap().to_vec();
        n.take_bundle(AgentId(2), &relay(forged.clone(), vec![by_2]));
        n.take_bundle(AgentId(2), &relay(forged.clone(), seal.clone()));
        n.take_bundle(AgentId(2), &relay(forged, vec![]));
        n.take_bundle(AgentId(2), &relay(plan(1.0), seal));
        assert_eq!(dropped(&n, "unauthenticated"), 3);
        n.fill_inbox(3);
        let plans: Vec<f64> = n
            .inbox
            .iter()
            .flat_map(|m| match &m.payload {
                Payload::Paths(l) => l.iter().map(|c| c.start.p.x).collect(),
                _ => vec![],
            })
            .collect();
        assert_eq!(plans, vec![1.0], "only agent 4's own plan reaches the agent");
    }

    #[test]
    fn far_future_and_huge_bundles_are_dropped_and_the_due_queue_is_bounded() {
        let mut n = node();
        n.last_k = Some(100);
        n.seen_k = Some(100);
        n.take_bundle(AgentId(2), &bundle(2, 1_000_000_000_000, 1));
        n.take_bundle(AgentId(2), &bundle(2, 100 - LATE_STEPS - 1, 1));
        n.take_bundle(AgentId(2), &bundle(2, 50, MAX_BUNDLE_MESSAGES + 1));
        assert_eq!((dropped(&n, "out_of_window"), dropped(&n, "too_large")), (2, 1));
        assert!(n.due.is_empty() && n.heard.is_empty(), "nothing of them kept");
        n.last_k = Some(10_000);
        n.seen_k = Some(10_000);
        for k in 0..3000 {
            n.take_bundle(AgentId(2), &bundle(2, 10_001 - k, 32));
        }
        assert!(n.due.len() <= MAX_DUE && dropped(&n, "due_full") > 0);
        let total: usize = n.due.values().map(|(_, b)| b).sum();
        assert_eq!(total, n.due_bytes);
    }

    #[test]
    fn ticks_are_taken_once_in_order_on_the_clock_and_finite() {
        let world = Security::Insecure { id: 0 };
        let mut n = node();
        let h = 0.005;
        let mut seq = now_us();
        let mut tick = |k: u64, t: f64, x: f64| {
            seq += 1;
            let mut measured = State::at_rest(Vec3::zeros());
            measured.p.x = x;
            let body = encode(&Tick { version: NET_VERSION, k, t, measured, view: None, end: false });
            world.open(&world.seal(Kind::Tick, seq, &body), Kind::Tick, None).unwrap()
        };
        let first = tick(3, 3.0 * h, 0.0);
        assert!(n.admit_tick(&first, h).is_some());
        n.last_k = Some(3);
        assert!(n.admit_tick(&first, h).is_none(), "a replay");
        assert_eq!(dropped(&n, "replayed"), 1);
        assert!(n.admit_tick(&tick(3 + TICK_GAP + 1, (3 + TICK_GAP + 1) as f64 * h, 0.0), h).is_none());
        assert!(n.admit_tick(&tick(4, 99.0, 0.0), h).is_none(), "off the clock");
        assert!(n.admit_tick(&tick(4, 4.0 * h, f64::NAN), h).is_none());
        assert_eq!((dropped(&n, "out_of_window"), dropped(&n, "non_finite")), (2, 1));
        assert!(n.admit_tick(&tick(4, 4.0 * h, 0.0), h).is_some());
    }

    #[test]
    fn a_late_bundle_is_counted_late() {
        let mut n = node();
        n.last_k = Some(5);
        n.seen_k = Some(5);
        n.take_bundle(AgentId(2), &bundle(2, 3, 1));
        assert_eq!(n.late, 1);
    }

    /// Bounded-time fuzz of the node's decoders (fixed seed: the same cases in every CI run):
    /// arbitrary bytes and byte mutations of real sealed ticks, bundles and commands go through
    /// the seal check, the decoders and the node's bundle intake — no panic, and the due queue
    /// stays within its bounds.
    #[test]
    fn the_node_decoders_survive_arbitrary_and_mutated_payloads() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
        let mut runner = TestRunner::new_with_rng(
            Config { cases: 3000, failure_persistence: None, ..Config::default() },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[17; 32]),
        );
        let (roster, ids) = crate::security::generate(4).unwrap();
        let keyed = Security::Keys { roster, me: Box::new(ids[2].clone()) };
        let insecure = Security::Insecure { id: 2 };
        let tick = encode(&Tick {
            version: NET_VERSION,
            k: 7,
            t: 0.035,
            measured: State::at_rest(Vec3::zeros()),
            view: None,
            end: false,
        });
        let samples: Vec<(Kind, Vec<u8>)> = vec![
            (Kind::Bundle, bundle(2, 3, 3)),
            (Kind::Tick, tick),
            (
                Kind::Bundle,
                encode(&Bundle {
                    version: NET_VERSION,
                    from: AgentId(2),
                    k: 1,
                    sent_at: 0.0,
                    messages: vec![],
                    seals: vec![],
                }),
            ),
        ];
        let strategy = (
            0..samples.len(),
            proptest::bool::ANY,
            proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 0..8),
            proptest::collection::vec(any::<u8>(), 0..64),
        );
        runner
            .run(&strategy, |(which, sign, edits, junk)| {
                let (kind, body) = &samples[which];
                let s = if sign { &keyed } else { &insecure };
                for bytes in [mutate(&s.seal(*kind, 99, body), &edits), mutate(body, &edits), junk.clone()] {
                    let mut n = node();
                    n.seen_k = Some(3);
                    for opener in [&keyed, &insecure] {
                        if let Ok(o) = opener.open(&bytes, *kind, Some(2)) {
                            n.take(Input::Bundle(AgentId(2), o.clone()));
                            let _ = n.admit_tick(&o, 0.005);
                        }
                    }
                    n.take_bundle(AgentId(2), &bytes);
                    let _ = decode::<Tick>(&bytes);
                    let _ = decode::<Command>(&bytes);
                    prop_assert!(n.due.len() <= MAX_DUE && n.due_bytes <= MAX_DUE_BYTES);
                }
                Ok(())
            })
            .unwrap();
    }

    fn mutate(b: &[u8], edits: &[(usize, u8, u8)]) -> Vec<u8> {
        let mut b = b.to_vec();
        for &(pos, byte, op) in edits {
            let i = pos % (b.len() + 1);
            match op {
                0 if i < b.len() => b[i] = byte,
                1 if i < b.len() => {
                    b.remove(i);
                }
                _ => b.insert(i, byte),
            }
        }
        b
    }
}
