//! Routing of received messages: every drop reason, and the neighbour links of eq. (12).

use super::*;
use crate::message::{Halfspace, PlaneBatch, WIRE_VERSION};

#[test]
fn wrong_version_is_dropped() {
    let mut a = TestAgent::free();
    let mut m = TestAgent::report(2, 0.0);
    m.version = WIRE_VERSION + 1;
    a.send(m);
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::WrongVersion { version: WIRE_VERSION + 1 }]);
}

#[test]
fn a_message_from_a_non_neighbour_is_dropped() {
    let mut a = TestAgent::free();
    a.send(TestAgent::report(3, 0.0)); // 3 is not on agent 1's ring edges
    let mut leader = TestAgent::report(2, 0.0);
    leader.from = AgentId(0); // the leader's id
    a.send(leader);
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::NotNeighbour, DropReason::BadId { id: 0 }]);
}

#[test]
fn a_non_finite_report_is_dropped() {
    let mut a = TestAgent::free();
    let mut m = TestAgent::report(2, 0.0);
    if let Payload::State(r) = &mut m.payload {
        r.state.v.x = f64::NAN;
    }
    a.send(m);
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::NonFinite]);
}

#[test]
fn an_older_report_is_dropped_out_of_order() {
    let mut a = TestAgent::free();
    a.send(TestAgent::report(2, 0.0));
    a.step();
    a.send(TestAgent::report(2, 0.005));
    a.send(TestAgent::report(2, 0.002));
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::OutOfOrder]);
}

fn batch(epoch: u64, from: u32) -> Message {
    let b = PlaneBatch {
        epoch,
        round: 1,
        planes: vec![Halfspace { a: vec![1.0, 0.0, 0.0], b: 3.0 }],
        covers: crate::graph::AgentSet::only(AgentId(from)),
    };
    Message::new(AgentId(from), Payload::Planes(b))
}

#[test]
fn a_region_batch_with_no_exchange_running_is_of_the_wrong_epoch() {
    let mut a = TestAgent::free();
    a.send(batch(7, 2));
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::WrongEpoch { epoch: 7 }]);
}

#[test]
fn a_region_batch_of_another_epoch_is_dropped_and_a_malformed_one_too() {
    let mut a = TestAgent::cycle();
    a.step(); // epoch 0 starts: the exchange runs
    a.send(batch(1, 2));
    a.send(batch(5, 2)); // beyond the next epoch: not even looked at
    let mut bad = batch(0, 4);
    if let Payload::Planes(b) = &mut bad.payload {
        b.planes[0].a = vec![1.0, 0.0]; // a 2-D face in a 3-D exchange
    }
    a.send(bad);
    a.step();
    assert_eq!(
        a.dropped(),
        vec![DropReason::WrongEpoch { epoch: 1 }, DropReason::OutOfWindow, DropReason::MalformedPlanes]
    );
}

#[test]
fn a_proposal_outside_the_running_agreement_is_dropped() {
    let mut a = TestAgent::cycle();
    a.send(TestAgent::proposal(2, 1, &[]));
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::WrongEpoch { epoch: 1 }]);
}

/// `Undecodable` is found by the transport, before the agent: the agent's own routing never
/// produces it, and every message the agent sends decodes back to itself.
#[test]
fn what_an_agent_sends_decodes_so_undecodable_is_the_transports_alone() {
    let mut a = TestAgent::cycle();
    for _ in 0..12 {
        a.hear_neighbours();
        for m in a.step().outbox.clone() {
            assert_eq!(Message::from_wire(&m.to_wire()).ok(), Some(m));
        }
        assert!(!a.dropped().contains(&DropReason::Undecodable));
    }
    assert!(Message::from_wire(&[0xff; 3]).is_err(), "garbage does not decode");
}

#[test]
fn a_neighbour_never_heard_is_reported_missing_once_then_recovers() {
    let mut a = TestAgent::free();
    a.step();
    a.step();
    let missing = |e: &AgentEvent| matches!(e, AgentEvent::NeighbourMissing { .. });
    assert_eq!(a.count(missing), 2, "one event per neighbour, not per step");
    a.hear_neighbours();
    a.step();
    assert_eq!(a.count(|e| matches!(e, AgentEvent::NeighbourRecovered { .. })), 2);
}

/// A report displaced by 1 m in x from its slot, stamped `t`.
fn displaced(from: u32, t: f64, hovering: bool) -> Message {
    let mut m = TestAgent::report(from, t);
    if let Payload::State(r) = &mut m.payload {
        r.state.p.x += 1.0;
        r.hovering = hovering;
    }
    m
}

#[test]
fn a_stale_neighbour_leaves_eq_12_and_comes_back() {
    // a holds a displaced report of 4 that goes stale; b never hears 4 (missing, not in ζ).
    let (mut a, mut b) = (TestAgent::free(), TestAgent::free());
    a.send(displaced(4, 0.0, false));
    let mut differs = Vec::new();
    while a.t < 0.1 {
        a.send(TestAgent::report(2, a.t));
        b.send(TestAgent::report(2, b.t));
        a.step();
        b.step();
        differs.push((a.t, a.out.jerk != b.out.jerk));
    }
    assert!(differs[0].1, "the displaced term is in ζ_1 while fresh");
    assert!(differs.iter().filter(|(t, _)| *t > 0.06).all(|(_, d)| !d), "left out once stale: {differs:?}");
    assert_eq!(a.count(|e| matches!(e, AgentEvent::NeighbourStale { neighbour: AgentId(4), .. })), 1);
    a.send(TestAgent::report(4, a.t));
    a.step();
    assert_eq!(a.count(|e| matches!(e, AgentEvent::NeighbourRecovered { neighbour: AgentId(4) })), 1);
}

#[test]
fn a_hovering_neighbour_is_left_out_of_eq_12() {
    let jerk = |m: Option<Message>| {
        let mut a = TestAgent::free();
        a.send(TestAgent::report(4, 0.0));
        if let Some(m) = m {
            a.send(m);
        }
        a.step();
        a.out.jerk
    };
    let without = jerk(None);
    assert_ne!(jerk(Some(displaced(2, 0.0, false))), without, "a displaced neighbour pulls");
    assert_eq!(jerk(Some(displaced(2, 0.0, true))), without, "a hovering one does not");
}

/// Issue 17: paths whose origin is the leader's id 0 made agents panic (`AgentId::index`).
#[test]
fn regression_paths_from_origin_0_are_skipped_not_a_panic() {
    let mut a = TestAgent::cycle();
    let c = path(0, 0, 1);
    a.send(Message::new(AgentId(2), Payload::Paths(vec![c])));
    a.step();
    assert!(!a.out.outbox.iter().any(|m| matches!(m.payload, Payload::Paths(_))), "nothing relayed");
}

#[test]
fn a_new_plan_of_another_agent_is_relayed_once() {
    let mut a = TestAgent::cycle();
    let c = path(3, 0, 1);
    let relayed = |a: &TestAgent| a.out.outbox.iter().filter(|m| matches!(m.payload, Payload::Paths(_))).count();
    a.send(Message::new(AgentId(2), Payload::Paths(vec![c.clone()])));
    a.step();
    assert_eq!(relayed(&a), 1);
    a.send(Message::new(AgentId(4), Payload::Paths(vec![c])));
    a.step();
    assert_eq!(relayed(&a), 0, "the same plan again is not news");
}

#[test]
fn a_malformed_or_oversized_map_batch_is_dropped_and_a_good_one_kept() {
    use crate::agent::MAP_BATCH;
    use crate::message::MapEntry;
    let entry =
        |source: u32, x: f32| MapEntry { source, z: [0.0, 2.0], hull: vec![[x, 0.0], [x + 0.5, 0.0], [x, 0.5]] };
    let mut a = TestAgent::cycle();
    a.send(Message::new(AgentId(2), Payload::Map((0..=MAP_BATCH as u32).map(|k| entry(k, k as f32)).collect())));
    a.send(Message::new(
        AgentId(2),
        Payload::Map(vec![MapEntry { hull: vec![[f32::INFINITY, 0.0]], ..entry(1, 0.0) }]),
    ));
    a.step();
    assert_eq!(a.dropped(), vec![DropReason::TooLarge, DropReason::MalformedMap]);
    assert!(a.agent.map.is_empty(), "nothing of either was kept");
    a.send(Message::new(AgentId(2), Payload::Map(vec![entry(1, 3.0)])));
    a.step();
    assert!(a.dropped().is_empty());
    assert_eq!(a.agent.map.len(), 1);
}
