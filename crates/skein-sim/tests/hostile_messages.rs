//! Hostile messages at the agent seam (issue 17): forged, malformed, huge or replayed messages
//! that decode are refused by the agent's admission check before any part is used — counted by
//! kind, never a panic — and a run under attack flies exactly the undisturbed run. Then a
//! bounded-time fuzz: byte mutations of every kind of real message, fed to every agent.

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::rc::Rc;

use skein_core::agent::{AgentEvent, DropReason};
use skein_core::dynamics::Vec3;
use skein_core::graph::{AgentId, AgentSet};
use skein_core::message::{Halfspace, Message, PassageClaim, Payload};
use skein_sim::sink::{EventKind, MemorySink};
use skein_sim::world::LinkModel;
use skein_sim::{Scenario, Simulation};

fn paper() -> Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    Scenario::from_file(&p).unwrap()
}

/// One forged variant of a real message (None: does not apply to this payload).
type Forgery = fn(&Message, f64) -> Option<Message>;

fn with(msg: &Message, f: impl FnOnce(&mut Payload) -> bool) -> Option<Message> {
    let mut m = msg.clone();
    f(&mut m.payload).then_some(m)
}

/// The attacks of issue 17 that reach the agent as decodable messages, with the drop reason
/// each must get.
fn forgeries() -> Vec<(&'static str, Forgery, &'static str)> {
    vec![
        // The bug: `c.origin.index()` before the bounds check panicked two agents.
        (
            "paths with origin 0",
            |m, _| {
                with(m, |p| match p {
                    Payload::Paths(l) if !l.is_empty() => {
                        l[0].origin = AgentId(0);
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
        (
            "proposal from the leader's id",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.candidate.origin = AgentId(0);
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
        (
            "sender beyond the team",
            |m, _| {
                let mut x = m.clone();
                x.from = AgentId(u32::MAX);
                Some(x)
            },
            "bad_id",
        ),
        (
            "report stamped 1000 s ahead",
            |m, t| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.stamp = t + 1000.0;
                        true
                    }
                    _ => false,
                })
            },
            "out_of_window",
        ),
        (
            "alarm from the future",
            |m, t| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.alarm = Some(t + 5.0);
                        true
                    }
                    _ => false,
                })
            },
            "out_of_window",
        ),
        (
            "report at 1000 m/s",
            |m, _| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.state.v = Vec3::new(1000.0, 0.0, 0.0);
                        true
                    }
                    _ => false,
                })
            },
            "out_of_range",
        ),
        (
            "report far outside the world",
            |m, _| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.state.p.x = 1e9;
                        true
                    }
                    _ => false,
                })
            },
            "out_of_range",
        ),
        (
            "report with NaN jerk",
            |m, _| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.jerk.y = f64::NAN;
                        true
                    }
                    _ => false,
                })
            },
            "non_finite",
        ),
        (
            "report in a template that does not exist",
            |m, _| {
                with(m, |p| match p {
                    Payload::State(r) => {
                        r.formation.0 = 77;
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
        (
            "paths of a far-future epoch",
            |m, _| {
                with(m, |p| match p {
                    Payload::Paths(l) if !l.is_empty() => {
                        l[0].epoch = u64::MAX;
                        true
                    }
                    _ => false,
                })
            },
            "out_of_window",
        ),
        (
            "plan with 100,000 pieces",
            |m, _| {
                with(m, |p| match p {
                    Payload::Paths(l) if !l.is_empty() => {
                        l[0].jerks = vec![Vec3::zeros(); 100_000];
                        true
                    }
                    _ => false,
                })
            },
            "too_large",
        ),
        (
            "proposal with NaN cost",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.candidate.cost = f64::NAN;
                        true
                    }
                    _ => false,
                })
            },
            "non_finite",
        ),
        (
            "proposal heard by a million agents",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.heard = AgentSet(vec![u64::MAX; 1 << 14]);
                        true
                    }
                    _ => false,
                })
            },
            "too_large",
        ),
        (
            "proposal heard by agent 64",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.heard.insert(AgentId(64));
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
        (
            "passage claim by agent 0",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.passages = vec![PassageClaim {
                            agent: AgentId(0),
                            entry: [0.0; 2],
                            exit: [1.0; 2],
                            to_entry: 1.0,
                            jammed: true,
                        }];
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
        (
            "a verdict for 40 templates",
            |m, _| {
                with(m, |p| match p {
                    Payload::Proposal(pr) => {
                        pr.verdict.at = vec![None; 40];
                        true
                    }
                    _ => false,
                })
            },
            "too_large",
        ),
        (
            "a 5-D face",
            |m, _| {
                with(m, |p| match p {
                    Payload::Planes(b) => {
                        b.planes.push(Halfspace { a: vec![1.0; 5], b: 0.0 });
                        true
                    }
                    _ => false,
                })
            },
            "malformed_planes",
        ),
        (
            "100,000 faces",
            |m, _| {
                with(m, |p| match p {
                    Payload::Planes(b) => {
                        b.planes = vec![Halfspace { a: vec![1.0, 0.0, 0.0], b: 9.0 }; 100_000];
                        true
                    }
                    _ => false,
                })
            },
            "too_large",
        ),
        (
            "a face at infinity",
            |m, _| {
                with(m, |p| match p {
                    Payload::Planes(b) => {
                        b.planes.push(Halfspace { a: vec![1.0, 0.0, 0.0], b: f64::INFINITY });
                        true
                    }
                    _ => false,
                })
            },
            "non_finite",
        ),
        (
            "region batch covering agent 9",
            |m, _| {
                with(m, |p| match p {
                    Payload::Planes(b) => {
                        b.covers.insert(AgentId(9));
                        true
                    }
                    _ => false,
                })
            },
            "bad_id",
        ),
    ]
}

/// What a forger sent: copies by the reason each must be dropped for, and which attacks applied.
#[derive(Default)]
struct Tally {
    sent: BTreeMap<&'static str, u64>,
    tried: BTreeSet<&'static str>,
}

/// Delivers every message and, to agent 1 from its neighbour 2, a forged copy of each.
struct Forger {
    attacks: Vec<(&'static str, Forgery, &'static str)>,
    /// No forging from then on (s): what is sent in the last step is never received.
    until: f64,
    tally: Rc<RefCell<Tally>>,
}

impl LinkModel for Forger {
    fn transmit(&mut self, t: f64, from: AgentId, to: AgentId, msg: &Message, inbox: &mut Vec<Message>) {
        inbox.push(msg.clone());
        if from != AgentId(2) || to != AgentId(1) || t >= self.until {
            return;
        }
        let mut tally = self.tally.borrow_mut();
        for (name, forge, reason) in &self.attacks {
            if let Some(f) = forge(msg, t) {
                inbox.push(f);
                *tally.sent.entry(reason).or_default() += 1;
                tally.tried.insert(name);
            }
        }
    }
}

fn drops(sink: &MemorySink, agent: u32) -> BTreeMap<&'static str, u64> {
    let mut by = BTreeMap::new();
    for e in sink.events.iter().filter(|e| e.agent == agent) {
        if let EventKind::Agent(AgentEvent::MessageDropped { reason, .. }) = &e.event {
            *by.entry(reason.kind()).or_default() += 1;
        }
    }
    by
}

#[test]
fn forged_messages_are_refused_counted_by_kind_and_the_flight_is_the_undisturbed_one() {
    let sc = paper();
    let mut clean = MemorySink::default();
    let mut sim = Simulation::new(&sc, &mut clean);
    while !sim.is_done() {
        sim.step(&mut clean);
    }
    let clean_summary = sim.finish(&mut clean);

    let tally = Rc::new(RefCell::new(Tally::default()));
    let forger = Forger { attacks: forgeries(), until: sc.duration - 0.1, tally: tally.clone() };
    let mut sink = MemorySink::default();
    let mut sim = Simulation::with_links(&sc, forger, &mut sink);
    while !sim.is_done() {
        sim.step(&mut sink);
    }
    let s = sim.finish(&mut sink);
    let tally = tally.borrow();
    // Every attack was tried (the paper run sends every payload kind from agent 2 to 1).
    let names: BTreeSet<_> = forgeries().iter().map(|a| a.0).collect();
    assert_eq!(tally.tried, names);
    assert_eq!(drops(&sink, 1), tally.sent, "each forged copy dropped once, for its reason");
    assert!(tally.sent.values().sum::<u64>() > 1000);
    assert_eq!(clean.samples, sink.samples, "the flight under attack is the undisturbed flight, bit for bit");
    assert_eq!(s.messages_dropped, tally.sent.values().sum::<u64>());
    assert_eq!(clean_summary.messages_dropped, 0);
    assert_eq!((s.collisions, s.limit_violations), (0, 0));
}

/// Replaces, deletes or inserts bytes of a message's encoding; returns the mutant if it still
/// decodes (most do not; those are the transport's garbage, not the agent's concern).
fn mutate(msg: &Message, rng: &mut u64) -> Option<Message> {
    let mut b = msg.to_wire();
    let edits = 1 + next(rng) % 4;
    for _ in 0..edits {
        let i = (next(rng) as usize) % (b.len() + 1);
        let byte = [0x00, 0x01, 0x7f, 0x80, 0xff, 0x3f, 0xc0][(next(rng) % 7) as usize];
        match next(rng) % 3 {
            0 if i < b.len() => b[i] = byte,
            1 if i < b.len() => {
                b.remove(i);
            }
            _ => b.insert(i, byte),
        }
    }
    Message::from_wire(&b).ok()
}

/// splitmix64: a fixed stream, so the fuzz is the same in every CI run.
fn next(s: &mut u64) -> u64 {
    *s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *s;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

struct Mutator {
    rng: u64,
    by_payload: Rc<RefCell<BTreeMap<&'static str, u64>>>,
}

impl LinkModel for Mutator {
    fn transmit(&mut self, _t: f64, _from: AgentId, _to: AgentId, msg: &Message, inbox: &mut Vec<Message>) {
        inbox.push(msg.clone());
        // Every proposal, batch, path and map message; one state report in 16.
        if matches!(msg.payload, Payload::State(_)) && !next(&mut self.rng).is_multiple_of(16) {
            return;
        }
        for _ in 0..4 {
            if let Some(m) = mutate(msg, &mut self.rng) {
                let kind = match m.payload {
                    Payload::State(_) => "state",
                    Payload::Planes(_) => "planes",
                    Payload::Proposal(_) => "proposal",
                    Payload::Paths(_) => "paths",
                    Payload::Stops(_) => "stops",
                    Payload::Map(_) => "map",
                };
                *self.by_payload.borrow_mut().entry(kind).or_default() += 1;
                inbox.push(m);
            }
        }
    }
}

/// No panic from any decodable message, whatever its values (the agents then fly on whatever
/// the mutants said that passed admission: this test is about crashes, not about safety against
/// an insider, which authentication is for).
#[test]
fn byte_mutations_of_every_message_kind_never_panic_an_agent() {
    for sc in [paper(), {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/forest16.toml");
        let mut s = Scenario::from_file(&p).unwrap();
        s.duration = s.duration.min(12.0);
        s
    }] {
        let by_payload = Rc::new(RefCell::new(BTreeMap::new()));
        let m = Mutator { rng: 2026, by_payload: by_payload.clone() };
        let mut sink = MemorySink::default();
        let mut sim = Simulation::with_links(&sc, m, &mut sink);
        while !sim.is_done() {
            sim.step(&mut sink);
        }
        let s = sim.finish(&mut sink);
        let by_payload = by_payload.borrow();
        let decodable: u64 = by_payload.values().sum();
        assert!(decodable > 1000, "{decodable} mutants decoded");
        for kind in ["state", "planes", "proposal", "paths"] {
            assert!(by_payload.get(kind).copied().unwrap_or(0) > 10, "{kind}: {by_payload:?}");
        }
        assert!(s.messages_dropped > 0);
    }
}

#[test]
fn drop_reasons_have_distinct_kinds() {
    let all = [
        DropReason::WrongVersion { version: 1 },
        DropReason::NotNeighbour,
        DropReason::NonFinite,
        DropReason::OutOfOrder,
        DropReason::WrongEpoch { epoch: 1 },
        DropReason::MalformedPlanes,
        DropReason::MalformedMap,
        DropReason::Undecodable,
        DropReason::BadId { id: 0 },
        DropReason::OutOfWindow,
        DropReason::OutOfRange,
        DropReason::TooLarge,
        DropReason::Unauthenticated,
        DropReason::Replayed,
    ];
    let kinds: std::collections::BTreeSet<_> = all.iter().map(DropReason::kind).collect();
    assert_eq!(kinds.len(), all.len());
}
