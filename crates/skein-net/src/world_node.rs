//! The software-in-the-loop world as its own process: `skein world --scenario S`.
//!
//! It is the same [`skein_sim::Simulation`] as in-process, over a [`RemoteFleet`]: per control
//! step the world publishes each agent's [`Tick`] (measured state, sensor view when asked),
//! waits for every live agent's [`Command`] up to the command timeout, integrates the plants
//! and checks safety exactly as in-process, and writes the same run folder. An agent whose
//! liveliness token vanishes (its process died) or that misses the timeout is flown by its
//! flight controller's failsafe (braking to hover) until it answers again.
//!
//! The world paces itself on the wall clock (`speed` simulated seconds per wall second; 0: as
//! fast as the agents answer). Commands are waited for, so with every agent answering in time
//! the run is step-for-step the in-process run.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Serialize;
use skein_core::agent::{Agent, AgentEvent, AgentOutput, CommonSnapshot};
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;
use skein_core::leader::{StraightLinePlanner, VirtualLeader};
use skein_core::region::sensing::SensorView;
use skein_core::Mode;
use skein_sim::fleet::{Fleet, FleetNote, StepResult};
use skein_sim::{RunSummary, Scenario, Simulation, Sink};
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::config::NetConfig;
use crate::inbox::{subscribe, subscribe_liveliness, Gate, QUEUE_INPUTS};
use crate::protocol::{decode, encode, Command, Keys, Tick, NET_VERSION};
use crate::security::{now_us, Kind, Opened, ReplayGuard, Security, Sequence};
use crate::NetError;

/// How the world process runs.
#[derive(Debug, Clone)]
pub struct WorldOptions {
    /// The scenario.
    pub scenario: Scenario,
    /// Run name: the key prefix `skein/<run>/`.
    pub run: String,
    /// Endpoints.
    pub net: NetConfig,
    /// Simulated seconds per wall-clock second (1: real time; 0: unpaced).
    pub speed: f64,
    /// How long a step waits for an agent's command before its failsafe flies it (wall clock).
    pub command_timeout: Duration,
    /// How long to wait for every agent to come up.
    pub startup_timeout: Duration,
    /// Keys (the roster and the world's own), or insecure.
    pub security: Security,
}

/// Latency statistics of one kind of message, ms (wall clock, loopback or LAN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencyStats {
    /// Samples.
    pub samples: usize,
    /// Median, ms.
    pub median_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

impl LatencyStats {
    fn of(mut v: Vec<f64>) -> Option<Self> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| 1e3 * v[((v.len() - 1) as f64 * p).round() as usize];
        Some(Self { samples: v.len(), median_ms: q(0.5), p99_ms: q(0.99), max_ms: 1e3 * v[v.len() - 1] })
    }
}

/// What the network did in a Zenoh run (`network.json` in the run folder).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkSummary {
    /// "zenoh".
    pub transport: &'static str,
    /// Agents' bundles carrying state reports and proposals: publish → neighbour's receive.
    pub state_message: Option<LatencyStats>,
    /// Agents' bundles carrying hyperplanes (one round of Algorithm 1): publish → receive.
    pub hyperplane_round: Option<LatencyStats>,
    /// World tick published → the agent's command received (includes the agent's step).
    pub tick_to_command: Option<LatencyStats>,
    /// Steps at which some live agent's command missed the timeout (failsafe flew it).
    pub late_commands: u64,
    /// Messages that arrived after their step's deadline (used late), all agents.
    pub late_messages: u64,
    /// Payloads dropped by the receivers' own checks, all processes (the sum of `dropped`).
    pub garbage: u64,
    /// Those drops by kind (`unauthenticated`, `replayed`, `undecodable`, `out_of_window`,
    /// `too_large`, `queue_full`, …), as each receiver measured them: the world's own, plus
    /// each agent's as last reported in its signed command.
    pub dropped: std::collections::BTreeMap<String, u64>,
    /// Times an agent process was lost (its liveliness token vanished).
    pub agents_lost: u64,
    /// Wall-clock seconds of the run.
    pub wall_time: f64,
}

enum WorldInput {
    Cmd(AgentId, Opened),
    Alive(AgentId, bool),
    Ready(AgentId),
}

/// The agents as remote processes.
pub struct RemoteFleet {
    session: zenoh::Session,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    ticks: Vec<zenoh::pubsub::Publisher<'static>>,
    rx: mpsc::Receiver<WorldInput>,
    h: f64,
    modes: Vec<Mode>,
    offsets: Vec<Vec3>,
    needs_view: Vec<bool>,
    /// Each agent's leader copy and latest common region, mirrored from its commands.
    leaders: Vec<VirtualLeader>,
    commons: Vec<Option<CommonSnapshot>>,
    /// Liveliness per agent, and whether it was announced lost.
    ///
    /// After the start this is decided by signed commands alone: an agent is lost when it
    /// misses the command timeout and back when a signed command of its arrives (any step).
    /// Liveliness tokens are not signed, so a forged token that vanishes cannot make the world
    /// stop waiting for a live agent or record it lost.
    alive: Vec<bool>,
    speed: f64,
    started: Instant,
    timeout: Duration,
    /// Per agent: late messages, messages lost to injected faults, node drops by kind.
    counters: Vec<(u64, u64, std::collections::BTreeMap<String, u64>)>,
    gate: Gate,
    replay: ReplayGuard,
    seq: Sequence,
    lat_state: Vec<f64>,
    lat_planes: Vec<f64>,
    lat_tick: Vec<f64>,
    late_commands: u64,
    agents_lost: u64,
    keys: Keys,
}

impl RemoteFleet {
    /// Opens the session and waits for every agent of `opts.scenario` to be ready. Returns
    /// the fleet and the agents' start-up events (computed here from the same parameters).
    pub fn connect(opts: &WorldOptions) -> Result<(Self, Vec<(u32, AgentEvent)>), NetError> {
        let sc = &opts.scenario;
        let n = sc.n();
        let keys = Keys::new(&opts.run).map_err(NetError::Usage)?;
        for e in opts.net.exposed() {
            eprintln!("note: the world listens on {e}, which is not loopback: reachable from the network");
        }
        let session = zenoh::open(opts.net.zenoh()?).wait().map_err(|e| NetError::Zenoh(format!("open: {e}")))?;
        let (tx, rx) = mpsc::sync_channel(QUEUE_INPUTS);
        let gate = Gate::new(opts.security.clone());
        let tally = gate.tally.clone();
        let id_of = move |s: &zenoh::sample::Sample| Keys::id_in(s.key_expr().as_str()).filter(|a| a.index() < n);
        let g = gate.clone();
        let subs = vec![
            subscribe(&session, keys.all_cmds(), &tx, &tally, move |s| {
                let a = id_of(s)?;
                g.open(s, Kind::Command, Some(a.0)).map(|o| WorldInput::Cmd(a, o))
            })?,
            subscribe_liveliness(&session, keys.all_alive(), &tx, &tally, move |s| {
                id_of(s).map(|a| WorldInput::Alive(a, s.kind() == SampleKind::Put))
            })?,
            subscribe_liveliness(&session, keys.all_ready(), &tx, &tally, move |s| {
                id_of(s).filter(|_| s.kind() == SampleKind::Put).map(WorldInput::Ready)
            })?,
        ];
        let mut ticks = Vec::with_capacity(n);
        for i in 0..n {
            ticks.push(
                session
                    .declare_publisher(keys.tick(AgentId::from_index(i)))
                    .congestion_control(CongestionControl::Block)
                    .express(true)
                    .wait()
                    .map_err(|e| NetError::Zenoh(format!("publisher: {e}")))?,
            );
        }
        // The agents' initial mirrors and start-up events: the same pure constructors the
        // agent processes run.
        let mut events = Vec::new();
        let mut modes = Vec::new();
        let mut offsets = Vec::new();
        let mut needs_view = Vec::new();
        let mut leaders = Vec::new();
        for spec in &sc.agents {
            let (a, ev) = Agent::new(sc.agent_params(spec.id), StraightLinePlanner, 0.0);
            events.extend(ev.into_iter().map(|e| (spec.id.0, e)));
            modes.push(a.mode());
            offsets.push(a.offset());
            needs_view.push(a.needs_view(0.0));
            leaders.push(a.leader().clone());
        }
        let mut ready = vec![false; n];
        let mut alive = vec![false; n];
        let until = Instant::now() + opts.startup_timeout;
        while !ready.iter().all(|&r| r) {
            match rx.recv_timeout(until.saturating_duration_since(Instant::now())) {
                Ok(WorldInput::Ready(a)) if a.index() < n => ready[a.index()] = true,
                Ok(WorldInput::Alive(a, up)) if a.index() < n => alive[a.index()] = up,
                Ok(_) => {}
                Err(_) => {
                    let missing: Vec<String> = (0..n).filter(|&i| !ready[i]).map(|i| (i + 1).to_string()).collect();
                    return Err(NetError::Timeout(format!(
                        "world: agents {} did not come up within {:.0} s",
                        missing.join(", "),
                        opts.startup_timeout.as_secs_f64()
                    )));
                }
            }
        }
        let fleet = Self {
            session,
            _subs: subs,
            ticks,
            rx,
            h: sc.control_period(),
            modes,
            offsets,
            needs_view,
            leaders,
            commons: vec![None; n],
            alive: vec![true; n],
            speed: opts.speed,
            started: Instant::now(),
            timeout: opts.command_timeout,
            counters: vec![(0, 0, Default::default()); n],
            gate,
            replay: ReplayGuard::new(now_us()),
            seq: Sequence::now(),
            lat_state: Vec::new(),
            lat_planes: Vec::new(),
            lat_tick: Vec::new(),
            late_commands: 0,
            agents_lost: 0,
            keys,
        };
        Ok((fleet, events))
    }

    /// Tells every agent the run is over and closes the session; returns the network summary.
    pub fn shutdown(mut self) -> Result<NetworkSummary, NetError> {
        let end = Tick {
            version: NET_VERSION,
            k: u64::MAX,
            t: f64::MAX,
            measured: State::at_rest(Vec3::zeros()),
            view: None,
            end: true,
        };
        let body = encode(&end);
        for p in &self.ticks {
            let sealed = self.gate.security().seal(Kind::Tick, self.seq.advance(), &body);
            p.put(sealed).wait().map_err(|e| NetError::Zenoh(format!("put: {e}")))?;
        }
        let mut dropped = self.gate.tally.counts();
        for (_, _, d) in &self.counters {
            for (k, v) in d {
                *dropped.entry(k.clone()).or_default() += v;
            }
        }
        let summary = NetworkSummary {
            transport: "zenoh",
            state_message: LatencyStats::of(self.lat_state.clone()),
            hyperplane_round: LatencyStats::of(self.lat_planes.clone()),
            tick_to_command: LatencyStats::of(self.lat_tick.clone()),
            late_commands: self.late_commands,
            late_messages: self.counters.iter().map(|c| c.0).sum(),
            garbage: dropped.values().sum(),
            dropped,
            agents_lost: self.agents_lost,
            wall_time: self.started.elapsed().as_secs_f64(),
        };
        // Give the end ticks a moment on the wire before the links close.
        std::thread::sleep(Duration::from_millis(200));
        drop(self.ticks);
        drop(self._subs);
        self.session.close().wait().map_err(|e| NetError::Zenoh(format!("close: {e}")))?;
        let _ = self.keys;
        Ok(summary)
    }

    fn note_alive(&mut self, a: AgentId, up: bool, notes: &mut Vec<FleetNote>) {
        let i = a.index();
        if i >= self.alive.len() || self.alive[i] == up {
            return;
        }
        self.alive[i] = up;
        if !up {
            self.agents_lost += 1;
        }
        notes.push(FleetNote::AgentFault { agent: a.0, kind: if up { "process_back" } else { "process_lost" } });
    }
}

impl Fleet for RemoteFleet {
    fn len(&self) -> usize {
        self.modes.len()
    }

    fn needs_view(&self, i: usize, _t: f64) -> bool {
        self.needs_view[i]
    }

    fn mode(&self, i: usize) -> Mode {
        self.modes[i]
    }

    fn offset(&self, i: usize) -> Vec3 {
        self.offsets[i]
    }

    fn leader(&self) -> Option<&VirtualLeader> {
        // The lowest-numbered agent whose process is up (all copies agree).
        let i = (0..self.alive.len()).find(|&i| self.alive[i]).unwrap_or(0);
        self.leaders.get(i)
    }

    fn common_region(&self) -> Option<&CommonSnapshot> {
        let i = (0..self.alive.len()).find(|&i| self.alive[i]).unwrap_or(0);
        self.commons.get(i).and_then(|c| c.as_ref())
    }

    fn step(
        &mut self,
        t: f64,
        measured: &[State],
        views: &[Option<SensorView>],
        results: &mut [StepResult],
        notes: &mut Vec<FleetNote>,
        _sink: &mut dyn Sink,
    ) {
        let n = self.len();
        let k = (t / self.h).round() as u64;
        if self.speed > 0.0 {
            let due = self.started + Duration::from_secs_f64(t / self.speed);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // The mirrors of the leader copies take this step's time first, as the agents do.
        let mut ignore = Vec::new();
        for l in &mut self.leaders {
            l.update(t, &mut ignore);
        }
        let sent = Instant::now();
        for i in 0..n {
            let tick = Tick { version: NET_VERSION, k, t, measured: measured[i], view: views[i].clone(), end: false };
            let sealed = self.gate.security().seal(Kind::Tick, self.seq.advance(), &encode(&tick));
            // A failed put is a lost tick: the agent misses its command, its failsafe flies.
            let _ = self.ticks[i].put(sealed).wait();
            results[i].alive = false;
            results[i].output = AgentOutput::default();
            results[i].compute = 0.0;
            results[i].bytes_sent = 0;
            results[i].map_bytes = 0;
        }
        let mut got = vec![false; n];
        let deadline = sent + self.timeout;
        loop {
            let waiting = (0..n).any(|i| self.alive[i] && !got[i]);
            if !waiting {
                break;
            }
            let input = match self.rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(x) => x,
                Err(_) => {
                    self.late_commands += 1;
                    for (i, g) in got.iter().enumerate() {
                        if !g {
                            self.note_alive(AgentId::from_index(i), false, notes);
                        }
                    }
                    break;
                }
            };
            match input {
                // Unsigned: not evidence of anything once the run has started.
                WorldInput::Alive(..) | WorldInput::Ready(_) => {}
                WorldInput::Cmd(a, o) => {
                    self.gate.release(o.body.len());
                    if let Err(reason) = self.replay.admit(&o) {
                        self.gate.tally.add(reason.kind());
                        continue;
                    }
                    let Some(c) = decode::<Command>(&o.body) else {
                        self.gate.tally.add("undecodable");
                        continue;
                    };
                    if c.from != a {
                        self.gate.tally.add("unauthenticated");
                        continue;
                    }
                    let i = a.index();
                    if !self.alive[i] {
                        self.note_alive(a, true, notes);
                    }
                    if c.k != k {
                        continue; // an answer to an earlier step the world has moved past
                    }
                    // A jerk that is not finite or above the limit is refused (and counted) by
                    // the simulation's step, the same for both transports.
                    got[i] = true;
                    self.lat_tick.push(sent.elapsed().as_secs_f64());
                    let r = &mut results[i];
                    r.alive = true;
                    r.output.jerk = c.jerk;
                    r.output.events = c.events.into_iter().map(|e| e.0).collect();
                    // A peer's number: only a finite, plausible one enters the statistics.
                    r.compute = if c.compute.is_finite() { c.compute.clamp(0.0, 60.0) } else { 0.0 };
                    r.bytes_sent = c.bytes_sent;
                    r.map_bytes = c.map_bytes;
                    self.modes[i] = c.mode;
                    self.offsets[i] = c.offset;
                    self.needs_view[i] = c.needs_view_next;
                    self.counters[i] = (c.late, c.lost, c.dropped);
                    self.lat_state.extend(&c.latency_state);
                    self.lat_planes.extend(&c.latency_planes);
                    if let Some(ch) = &c.leader {
                        self.leaders[i].mirror_plan(ch.from, &ch.tail);
                    }
                    if let Some(cm) = c.common {
                        self.commons[i] = Some(cm);
                    }
                }
            }
        }
        for (nv, g) in self.needs_view.iter_mut().zip(&got) {
            if !g {
                // No command this step: the vehicle's failsafe flies it. It asks for no view.
                *nv = false;
            }
        }
    }

    fn messages_lost(&self) -> u64 {
        self.counters.iter().map(|c| c.1).sum()
    }
}

/// Runs the world for the whole scenario over Zenoh: the same simulation, record and summary
/// as in-process, plus the network summary.
pub fn run_world(
    opts: &WorldOptions,
    sink: &mut dyn Sink,
    mut progress: impl FnMut(usize, usize),
) -> Result<(RunSummary, NetworkSummary), NetError> {
    let (fleet, events) = RemoteFleet::connect(opts)?;
    let sc = &opts.scenario;
    let mut sim = Simulation::with_fleet(sc, fleet, events, sink);
    let total = sc.steps();
    let every = (total / 100).max(1);
    while !sim.is_done() {
        sim.step(sink);
        if sim.steps_done().is_multiple_of(every) {
            progress(sim.steps_done(), total);
        }
    }
    progress(total, total);
    let (summary, fleet) = sim.finish_with_fleet(sink);
    let net = fleet.shutdown()?;
    Ok((summary, net))
}
