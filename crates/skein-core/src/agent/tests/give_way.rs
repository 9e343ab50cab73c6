//! The give-way rule (agent/give_way.rs), one test per transition: a jammed agent notes its
//! way, takes the right of way it is given, keeps it while it comes closer and gives it up when
//! it does not; an agent in a holder's way waits beside it until the holder is past.

use super::*;
use crate::agent::{segment_gap, way_width, Flight, Switch, WAY_PATIENCE, WAY_PENALTY};
use crate::message::JamNote;

/// Agent 1 goal seeking to `goal` (m), at rest at `at` (m).
fn seeking(goal: Vec3, at: Vec3) -> TestAgent {
    let mut a = TestAgent::cycle();
    a.measured = State::at_rest(at);
    a.agent.flight = Flight::GoalSeeking(Switch {
        to: FormationId(0),
        slots: (0..TEAM).collect(),
        goal,
        c: goal,
        moved: Vec::new(),
        started: 0.0,
        plan: None,
        monitor: DeadlockMonitor::new(1.0, 1.0, 1.0),
        guide: None,
        passage: None,
        hold: None,
        way: Default::default(),
    });
    a
}

fn sw(a: &TestAgent) -> &Switch {
    a.agent.flight.switch().expect("a switch")
}

/// Makes agent `a`'s monitor see no progress from `t0` (s) on, after a detour (from t0 − 2 s to
/// t0 − 1 s) that brought none either: at t0 + 1.5 s it is jammed.
fn stall(a: &mut TestAgent, t0: f64) {
    let (p, target) = (a.measured.p, TargetSet::default());
    let s = a.agent.flight.switch_mut().expect("a switch");
    let goal = s.goal;
    let _ = s.monitor.goal(t0 - 3.0, &p, &goal, &target);
    let (_, detour) = s.monitor.goal(t0 - 1.98, &p, &goal, &target);
    let _ = s.monitor.goal(t0, &p, &goal, &target);
    assert!(detour || (goal - p).norm() <= target.radius, "the first stall starts a detour");
}

#[test]
fn a_first_stall_is_left_to_the_detour() {
    let mut a = seeking(Vec3::new(4.0, 2.0, 1.0), Vec3::new(1.0, 2.0, 1.0));
    let (p, target) = (a.measured.p, TargetSet::default());
    let s = a.agent.flight.switch_mut().expect("a switch");
    let goal = s.goal;
    let _ = s.monitor.goal(0.0, &p, &goal, &target);
    assert!(sw(&a).monitor.stalled(1.5));
    assert_eq!(a.agent.jam_note(1.5, &a.measured), None);
}

fn holder(agent: u32, from: [f32; 3], to: [f32; 3]) -> JamNote {
    JamNote { agent: AgentId(agent), from, to, key: 1.0, holds: true }
}

#[test]
fn an_agent_that_moves_notes_nothing_and_a_jammed_one_notes_its_way() {
    let (goal, at) = (Vec3::new(4.0, 2.0, 1.0), Vec3::new(1.0, 2.0, 1.0));
    let mut a = seeking(goal, at);
    stall(&mut a, 0.0);
    assert_eq!(a.agent.jam_note(0.5, &a.measured), None, "within its deadlock window");
    let n = a.agent.jam_note(1.5, &a.measured).expect("jammed");
    assert_eq!((n.agent, n.holds), (AgentId(1), false));
    assert_eq!(n.from, [1.0, 2.0, 1.0]);
    assert_eq!(n.to, [3.0, 2.0, 1.0], "the way is at most WAY_AHEAD long");
    assert!((f64::from(n.key) - 3.0).abs() < 1e-6, "the key is the distance to go: {}", n.key);
    // Within the target radius of its goal an agent only settles: no note.
    let mut near = seeking(goal, goal + Vec3::new(0.03, 0.0, 0.0));
    stall(&mut near, 0.0);
    assert_eq!(near.agent.jam_note(1.5, &near.measured), None);
}

#[test]
fn a_jammed_agent_takes_the_right_of_way_keeps_it_while_it_comes_closer_and_drops_it_on_arrival() {
    let (goal, at) = (Vec3::new(4.0, 2.0, 1.0), Vec3::new(1.0, 2.0, 1.0));
    let mut a = seeking(goal, at);
    stall(&mut a, 0.0);
    let n = a.agent.jam_note(1.5, &a.measured).expect("jammed");
    let mut out = AgentOutput::default();
    let m = a.measured;
    a.agent.give_way(&[n], 1.5, &m, &mut out);
    assert!(sw(&a).way.holds);
    assert!(out.events.iter().any(|e| matches!(e, AgentEvent::RightOfWay { .. })));
    assert!(!sw(&a).monitor.stalled(1.5), "no detour is due once it holds the way");
    // It comes closer: it keeps the way, and its note says so.
    a.measured = State::at_rest(Vec3::new(2.0, 2.0, 1.0));
    let n = a.agent.jam_note(2.0, &a.measured).expect("a holder notes its way");
    assert!(n.holds);
    let m = a.measured;
    a.agent.give_way(&[n], 2.0, &m, &mut out);
    assert!(sw(&a).way.holds);
    // At its goal: the way is free again.
    a.measured = State::at_rest(goal);
    assert_eq!(a.agent.jam_note(9.0, &a.measured), None);
    let m = a.measured;
    a.agent.give_way(&[], 9.0, &m, &mut out);
    assert!(!sw(&a).way.holds);
    assert_eq!(sw(&a).way.tries, 0);
}

#[test]
fn a_holder_that_gets_no_closer_gives_the_way_up_and_goes_after_the_others() {
    let (goal, at) = (Vec3::new(4.0, 2.0, 1.0), Vec3::new(1.0, 2.0, 1.0));
    let mut a = seeking(goal, at);
    stall(&mut a, 0.0);
    let n = a.agent.jam_note(1.5, &a.measured).expect("jammed");
    let (mut out, m) = (AgentOutput::default(), a.measured);
    a.agent.give_way(&[n], 1.5, &m, &mut out);
    let n = a.agent.jam_note(2.0, &a.measured).expect("holds");
    a.agent.give_way(&[n], 1.5 + WAY_PATIENCE * 1.0 + 0.1, &m, &mut out);
    assert!(!sw(&a).way.holds, "no progress for its patience");
    assert_eq!(sw(&a).way.tries, 1);
    stall(&mut a, 10.0);
    let n = a.agent.jam_note(11.5, &a.measured).expect("jammed again");
    assert!(f64::from(n.key) > WAY_PENALTY, "it ranks after every first try: {}", n.key);
}

#[test]
fn an_arrived_agent_in_a_holders_way_waits_beside_it_until_the_holder_is_past() {
    // Agent 1 sits at its goal on the way of holder 2, which comes from the left.
    let goal = Vec3::new(2.0, 2.0, 1.0);
    let mut a = seeking(goal, goal + Vec3::new(0.0, 0.05, 0.0));
    let h = holder(2, [1.0, 2.0, 1.0], [3.0, 2.0, 1.0]);
    let (mut out, m) = (AgentOutput::default(), a.measured);
    a.agent.give_way(&[h], 5.0, &m, &mut out);
    let g = sw(&a).way.give.expect("it gives way");
    assert_eq!(g.to, AgentId(2));
    let p = a.agent.params.cycle.as_ref().expect("cycle");
    let w = way_width(p.radius, p.margin);
    let gap = segment_gap(g.point, g.point, Vec3::new(1.0, 2.0, 1.0), Vec3::new(3.0, 2.0, 1.0));
    assert!(gap >= w, "it waits out of the way: {gap} < {w}");
    assert!(g.point.y > 2.0, "on its own side");
    assert!(out.events.iter().any(|e| matches!(e, AgentEvent::GiveWay { to: 2, .. })));
    // The holder is closer but not past: it keeps waiting; its own note of jam is none.
    a.agent.give_way(&[holder(2, [1.8, 2.0, 1.0], [3.0, 2.0, 1.0])], 5.5, &m, &mut out);
    assert!(sw(&a).way.give.is_some());
    assert_eq!(a.agent.jam_note(5.5, &a.measured), None, "an agent that gives way does not compete");
    // Past it by more than the tube width: free to go back.
    a.agent.give_way(&[holder(2, [2.6, 2.0, 1.0], [3.0, 2.0, 1.0])], 6.0, &m, &mut out);
    assert!(sw(&a).way.give.is_none());
}

#[test]
fn an_agent_out_of_every_way_or_waiting_past_its_patience_does_not_give_way() {
    let goal = Vec3::new(2.0, 3.0, 1.0);
    let mut a = seeking(goal, goal);
    let h = holder(2, [1.0, 2.0, 1.0], [3.0, 2.0, 1.0]);
    let (mut out, m) = (AgentOutput::default(), a.measured);
    a.agent.give_way(&[h], 5.0, &m, &mut out);
    assert!(sw(&a).way.give.is_none(), "1 m beside the way is out of it");
    let mut b = seeking(Vec3::new(2.0, 2.0, 1.0), Vec3::new(2.0, 2.0, 1.0));
    let m = b.measured;
    b.agent.give_way(&[h], 5.0, &m, &mut out);
    let until = sw(&b).way.give.expect("in the way").until;
    assert!((until - (5.0 + WAY_PATIENCE)).abs() < 1e-9);
    b.agent.give_way(&[h], until + 0.01, &m, &mut out);
    assert!(sw(&b).way.give.is_none(), "a wait has an end");
}

#[test]
fn the_paper_cycle_has_no_give_way() {
    let mut a = seeking(Vec3::new(4.0, 2.0, 1.0), Vec3::new(1.0, 2.0, 1.0));
    if let Some(cs) = a.agent.cycle.as_mut() {
        cs.p.route = None;
    }
    stall(&mut a, 0.0);
    assert_eq!(a.agent.jam_note(1.5, &a.measured), None);
    let h = holder(2, [0.0, 2.0, 1.0], [3.0, 2.0, 1.0]);
    let (mut out, m) = (AgentOutput::default(), a.measured);
    a.agent.give_way(&[h], 5.0, &m, &mut out);
    assert!(sw(&a).way.give.is_none());
}

/// A jam note of an agent outside the team, with a non-finite point, or outside the world is
/// refused with the proposal that carries it (docs/network.md, "Admission"); a good one is not.
#[test]
fn a_malformed_jam_note_is_refused() {
    let good = JamNote { agent: AgentId(3), from: [1.0, 2.0, 1.0], to: [2.0, 2.0, 1.0], key: 1.0, holds: false };
    let bad = [
        (JamNote { agent: AgentId(9), ..good }, "agent"),
        (JamNote { from: [f32::NAN, 2.0, 1.0], ..good }, "nan"),
        (JamNote { to: [1e6, 2.0, 1.0], ..good }, "outside"),
        (JamNote { key: f32::INFINITY, ..good }, "key"),
    ];
    let with = |n: JamNote| {
        let mut m = TestAgent::proposal(2, 0, &[1, 3, 4]);
        if let Payload::Proposal(p) = &mut m.payload {
            p.jams = vec![n];
        }
        m
    };
    for (note, what) in bad {
        let mut a = TestAgent::agreeing();
        a.send(with(note));
        a.step();
        let d = a.dropped();
        assert_eq!(d.len(), 1, "{what}: {d:?}");
        assert!(!matches!(d[0], DropReason::WrongEpoch { .. }), "{what}: {d:?}");
    }
    let mut a = TestAgent::agreeing();
    a.send(with(good));
    a.step();
    assert!(a.dropped().is_empty(), "{:?}", a.out.events);
}
