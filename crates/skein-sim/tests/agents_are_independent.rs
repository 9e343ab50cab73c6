//! The agent seam: an agent fed a recorded inbox replays bit-identically, every agent's copy of
//! the virtual leader agrees with the world's bit for bit, and a faulty network is survived.

use std::path::Path;

use skein_core::agent::{AgentEvent, AgentOutput};
use skein_core::dynamics::State;
use skein_core::graph::AgentId;
use skein_core::leader::StraightLinePlanner;
use skein_core::message::{Message, Payload};
use skein_core::Agent;
use skein_sim::sink::{EventKind, EventRecord, MemorySink, SampleRow, Sink};
use skein_sim::world::LinkModel;
use skein_sim::{Scenario, Simulation};

fn scenario(name: &str) -> Scenario {
    Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"))).unwrap()
}

fn free_space() -> Scenario {
    scenario("free-space")
}

#[derive(Default)]
struct Tap {
    watch: u32,
    steps: Vec<(f64, State, String, String, AgentOutput)>,
    samples: Vec<SampleRow>,
}

impl Sink for Tap {
    fn sample(&mut self, row: &SampleRow) {
        self.samples.push(*row);
    }
    fn agent_step(&mut self, id: AgentId, input: &skein_core::AgentInput<'_>, output: &AgentOutput) {
        if id.0 == self.watch {
            // The inbox goes through a wire format (JSON text here) and back: what crosses a
            // network is all an agent ever gets from its neighbours.
            let wire = serde_json::to_string(input.inbox).unwrap();
            let view = serde_json::to_string(&input.view).unwrap();
            self.steps.push((input.t, input.measured, wire, view, output.clone()));
        }
    }
}

fn bits(o: &AgentOutput) -> [u64; 3] {
    [o.jerk.x.to_bits(), o.jerk.y.to_bits(), o.jerk.z.to_bits()]
}

/// Also with regions: the sensor view and the Algorithm 1 batches cross the same seam.
#[test]
fn agent_fed_recorded_inbox_replays_bit_identically() {
    for name in ["free-space", "regions", "paper"] {
        replay(&scenario(name));
    }
}

fn replay(sc: &Scenario) {
    let sc = sc.clone();
    for watch in 1..=sc.n() as u32 {
        let mut tap = Tap { watch, ..Default::default() };
        let mut sim = Simulation::new(&sc, &mut tap);
        for _ in 0..1200 {
            sim.step(&mut tap);
        }
        assert_eq!(tap.steps.len(), 1200);
        let (mut agent, _) = Agent::new(sc.agent_params(AgentId(watch)), StraightLinePlanner, 0.0);
        let mut out = AgentOutput::default();
        let mut planes = 0;
        for (t, measured, wire, view, recorded) in &tap.steps {
            let inbox: Vec<Message> = serde_json::from_str(wire).unwrap();
            planes += inbox.iter().filter(|m| matches!(m.payload, Payload::Planes(_))).count();
            let view: Option<skein_core::region::sensing::SensorView> = serde_json::from_str(view).unwrap();
            let input = skein_core::AgentInput { t: *t, measured: *measured, inbox: &inbox, view: view.as_ref() };
            agent.step(&input, &mut out);
            assert_eq!(bits(&out), bits(recorded), "agent {watch} at t = {t}");
            assert_eq!(&out, recorded, "agent {watch} at t = {t}");
        }
        assert_eq!(planes > 0, sc.regions.is_some(), "region batches cross the seam iff regions are on");
    }
}

#[test]
fn every_agent_computes_the_same_virtual_leader_as_the_world() {
    let sc = free_space();
    let mut tap = Tap::default();
    let mut sim = Simulation::new(&sc, &mut tap);
    while !sim.is_done() {
        sim.step(&mut tap);
    }
    let leader_rows: Vec<&SampleRow> = tap.samples.iter().filter(|r| r.agent == 0).collect();
    assert!(leader_rows.len() > 100);
    for a in sim.agents() {
        for r in &leader_rows {
            let (x, j) = a.leader().sample(r.t);
            assert_eq!(x, r.state, "agent {} leader state at {}", a.id(), r.t);
            assert_eq!(j, r.jerk);
        }
    }
}

/// Drops everything agent 2 sends after 5 s and injects junk: unknown sender, wrong version, NaN.
struct Faulty;

impl LinkModel for Faulty {
    fn transmit(&mut self, t: f64, from: AgentId, to: AgentId, msg: &Message, inbox: &mut Vec<Message>) {
        if from == AgentId(2) && t > 5.0 {
            return;
        }
        inbox.push(msg.clone());
        if from == AgentId(1) && to == AgentId(4) && (t - 3.0).abs() < 1e-9 {
            let mut unknown = msg.clone();
            unknown.from = AgentId(9);
            let mut old = msg.clone();
            old.version = 99;
            let mut nan = msg.clone();
            let Payload::State(r) = &mut nan.payload else { unreachable!("a state report") };
            r.state.v.x = f64::NAN;
            inbox.extend([unknown, old, nan]);
        }
    }
}

#[test]
fn silent_neighbour_and_malformed_messages_are_reported_and_the_team_stops_safely() {
    let sc = free_space();
    let mut sink = MemorySink::default();
    let mut sim = Simulation::with_links(&sc, Faulty, &mut sink);
    while !sim.is_done() {
        sim.step(&mut sink);
    }
    let s = sim.finish(&mut sink);
    assert_eq!(s.messages_dropped, 3);
    let agent_events = |agent: u32| -> Vec<&AgentEvent> {
        sink.events
            .iter()
            .filter(|e: &&EventRecord| e.agent == agent)
            .filter_map(|e| match &e.event {
                EventKind::Agent(a) => Some(a),
                _ => None,
            })
            .collect()
    };
    for nb in [1, 3] {
        assert!(
            agent_events(nb).iter().any(|e| matches!(e, AgentEvent::NeighbourStale { neighbour: AgentId(2), .. })),
            "agent {nb} must flag agent 2 as stale"
        );
    }
    assert_eq!(agent_events(4).iter().filter(|e| matches!(e, AgentEvent::MessageDropped { .. })).count(), 3);
    // A neighbour silent for 100 ms may be a crashed computer whose vehicle stopped: in free
    // flight there is no planner to fly around it, so the alarm stops the whole team (agent 2
    // too: it still hears the others' alarm) and it stays stopped, safely.
    for a in 1..=4 {
        assert!(agent_events(a).iter().any(|e| matches!(e, AgentEvent::EmergencyStop { .. })), "agent {a} must stop");
    }
    assert_eq!(s.collisions, 0);
    assert_eq!(s.limit_violations, 0);
    for a in 1..=4 {
        let last = sink.samples.iter().rev().find(|r| r.agent == a).unwrap();
        assert!(last.state.v.norm() < 1e-3, "agent {a} is at rest: {:?}", last.state.v);
    }
}

/// Regression: without serde_json's `float_roundtrip` feature a JSON round trip moved some
/// floats by one ulp, and a replayed agent diverged from the recorded run at t = 0.11 s.
#[test]
fn regression_json_float_roundtrip_lost_an_ulp() {
    let mut x = 0.1f64;
    for _ in 0..10_000 {
        x = (x * 1.618_033_988_749_895).fract() * 7.3 - 3.1;
        let back: f64 = serde_json::from_str(&serde_json::to_string(&x).unwrap()).unwrap();
        assert_eq!(back.to_bits(), x.to_bits(), "{x:e}");
    }
}

/// Issue 21: the agents of a large team step in parallel (rayon); the run is the sequential
/// run's, bit for bit (samples, events and summary, the measured compute times aside).
#[test]
fn parallel_agents_give_the_sequential_run_bit_for_bit() {
    let mut sc = scenario("forest16");
    sc.duration = 6.0;
    assert!(sc.n() >= skein_sim::fleet::PARALLEL_MIN_AGENTS, "the team is large enough to step in parallel");
    let run = |parallel: bool| {
        let mut sink = MemorySink::default();
        let (mut fleet, events) = skein_sim::fleet::LocalFleet::new(&sc, skein_sim::world::PerfectLinks);
        fleet.set_parallel(parallel);
        let mut sim = Simulation::with_fleet(&sc, fleet, events, &mut sink);
        while !sim.is_done() {
            sim.step(&mut sink);
        }
        let mut summary = sim.finish(&mut sink);
        summary.cycle_compute_ms = None;
        summary.cycle_compute_mean_ms = None;
        summary.wall_time = None;
        (sink.samples, sink.events, serde_json::to_string(&summary).unwrap())
    };
    let (par, seq) = (run(true), run(false));
    assert!(par.0.len() > 1000);
    assert_eq!(par.0, seq.0, "samples");
    assert_eq!(par.1, seq.1, "events");
    assert_eq!(par.2, seq.2, "summary");
}
