//! Progress without a complete view (agent/fallback.rs), one test per transition: the fallback
//! after held commits, not for a silent member, joining a phase someone flies (once), and with
//! the whole team behind a slow link, goal seeking that completes on late agreements.

use super::*;
use crate::agent::{Flight, FALLBACK_HOLDS};
use crate::cycle::Commit;
use crate::message::SwitchNote;

/// A proposal of agent 2 for `epoch` that merged 1 (the agent under test: the others hear it),
/// 2, 3 and 4 and announces `note`.
fn noted(epoch: u64, note: Option<SwitchNote>) -> Message {
    let mut m = TestAgent::proposal(2, epoch, &[1, 3, 4]);
    if let Payload::Proposal(p) = &mut m.payload {
        p.switch = note;
    }
    m
}

/// Steps agent 1 to `t` (s), hearing its neighbours' reports and, every step, a proposal of the
/// epoch before (late: it mentions everyone, but never completes the running agreement).
fn run_late(a: &mut TestAgent, t: f64) {
    while a.t < t - 1e-9 {
        a.hear_neighbours();
        let epoch = (a.t / 0.25).floor() as u64;
        if epoch > 0 {
            a.send(noted(epoch - 1, None));
        }
        a.step();
    }
}

/// Held commits in a row, for agents heard of but late, make the agent goal-seek on its own.
#[test]
fn after_holds_for_late_agents_the_agent_falls_back_to_goal_seeking() {
    let mut a = TestAgent::cycle();
    run_late(&mut a, 0.25 * f64::from(FALLBACK_HOLDS - 1) + 0.06);
    let mut expected = vec![Commit::Hold; FALLBACK_HOLDS as usize - 1];
    expected.push(Commit::Fallback);
    assert_eq!(a.decisions(), expected);
    assert!(matches!(a.agent.flight(), Flight::GoalSeeking(_)), "{:?}", a.agent.flight());
    assert_eq!(a.count(|e| matches!(e, AgentEvent::Fallback { held } if *held == FALLBACK_HOLDS)), 1);
    // It plans its own path at once, and its next proposal announces the phase.
    assert!(a.agent.own_plan().is_some());
    let mut announced = None;
    while a.t < 0.25 * f64::from(FALLBACK_HOLDS + 1) + 0.06 && announced.is_none() {
        let next = a.t + H;
        run_late(&mut a, next);
        announced = a.out.outbox.iter().find_map(|m| match &m.payload {
            Payload::Proposal(p) => p.switch.map(|n| (n, p.planned.clone())),
            _ => None,
        });
    }
    let (n, planned) = announced.expect("a proposal announces the phase");
    assert!(planned.contains(AgentId(1)), "its plan went out: the others know it has one");
    assert!(n.goal_seek && (n.started - 0.25 * f64::from(FALLBACK_HOLDS - 1) - 0.05).abs() < 1e-9, "{n:?}");
}

/// A hold for a member nobody hears of any more is not a slow link: the agent waits until the
/// member is counted lost (the team then flies on without it, docs/network.md rule 3).
#[test]
fn holds_for_a_silent_member_do_not_count_towards_the_fallback() {
    let mut a = TestAgent::cycle();
    // Agent 3 is never mentioned: every hold misses it, and it is not heard of.
    a.run_until(0.25 * f64::from(FALLBACK_HOLDS) + 0.06, true);
    assert!(a.decisions().iter().all(|d| *d == Commit::Hold), "{:?}", a.decisions());
    assert_eq!(a.count(|e| matches!(e, AgentEvent::Fallback { .. })), 0);
}

/// An agent flying the formation that hears of a switch someone flies joins it at its commit,
/// with the slots of that switch's start, and does not join it again.
#[test]
fn a_formation_agent_joins_the_switch_it_hears_of_once() {
    let mut a = TestAgent::cycle();
    let note = SwitchNote { to: FormationId(1), c: Vec3::new(1.0, 2.0, 1.0), started: 0.0, goal_seek: false };
    while a.t < 0.06 {
        a.hear_neighbours();
        a.send(noted(0, Some(note)));
        a.step();
    }
    assert_eq!(a.decisions(), vec![Commit::Join]);
    let Flight::Switching(s) = a.agent.flight() else { panic!("{:?}", a.agent.flight()) };
    assert_eq!((s.to, s.c, s.started), (FormationId(1), note.c, 0.0));
    assert_eq!(
        a.count(|e| matches!(e, AgentEvent::SwitchJoined { started, goal_seek: false, .. } if *started == 0.0)),
        1
    );
    // The same note again, an epoch later: it flies that switch already.
    while a.t < 0.31 {
        a.hear_neighbours();
        a.send(noted(1, Some(note)));
        a.step();
    }
    assert_eq!(a.count(|e| matches!(e, AgentEvent::SwitchJoined { .. })), 1);
}

/// A hovering agent (restarted, or one that took itself for unheard) that the team mentions
/// again joins the phase it hears of, as a formation agent does: on a link too slow for a
/// complete agreement, the one it would otherwise rejoin on, it hovered to the end (the paper
/// at 300 ms; regression test in skein-sim/tests/faults.rs). Not while nobody mentions it.
#[test]
fn a_hovering_agent_the_team_mentions_joins_the_phase_it_hears_of() {
    let note = SwitchNote { to: FormationId(1), c: Vec3::new(1.0, 2.0, 1.0), started: 0.0, goal_seek: true };
    let hovering = || {
        let measured = at_slot(1);
        let p = params(1, true, Baseline::Framework);
        let (agent, _) = Agent::rejoining(p, crate::leader::StraightLinePlanner, 0.0, &measured);
        TestAgent { agent, ..TestAgent::cycle() }
    };
    let mut a = hovering();
    while a.t < 0.06 {
        a.hear_neighbours();
        a.send(noted(0, Some(note)));
        a.step();
    }
    assert_eq!(a.decisions(), vec![Commit::Join]);
    assert!(!a.agent.flight().is_hovering(), "{:?}", a.agent.flight());
    assert_eq!(a.count(|e| matches!(e, AgentEvent::SwitchJoined { goal_seek: true, .. })), 1);
    // Nobody has mentioned it since it began to hover (the proposal's heard set lacks it): it
    // does not join on the note (it may still rejoin on a complete agreement, as before).
    let mut b = hovering();
    while b.t < 0.06 {
        b.hear_neighbours();
        let mut m = TestAgent::proposal(2, 0, &[3, 4]);
        if let Payload::Proposal(p) = &mut m.payload {
            p.switch = Some(note);
        }
        b.send(m);
        b.step();
    }
    assert!(!b.decisions().contains(&Commit::Join), "{:?}", b.decisions());
    assert_eq!(b.count(|e| matches!(e, AgentEvent::SwitchJoined { .. })), 0);
}

/// The flood settles on the earliest phase announced, whatever order the notes arrive in.
#[test]
fn the_agreement_keeps_the_earliest_switch_note() {
    let early = SwitchNote { to: FormationId(1), c: Vec3::new(1.0, 2.0, 1.0), started: 1.0, goal_seek: false };
    let late = SwitchNote { started: 2.0, goal_seek: true, ..early };
    for order in [[early, late], [late, early]] {
        let mut ag = crate::cycle::Agreement::new(match noted(0, None).payload {
            Payload::Proposal(p) => *p,
            _ => unreachable!(),
        });
        for n in order {
            let Payload::Proposal(p) = noted(0, Some(n)).payload else { unreachable!() };
            ag.receive(&p, templates().len());
        }
        assert_eq!(ag.proposal().switch, Some(early));
    }
}

/// A note naming a template the team does not have, or a start ahead of the receiver's clock,
/// is refused with the proposal that carries it.
#[test]
fn a_malformed_switch_note_is_refused() {
    let bad = [
        (SwitchNote { to: FormationId(7), c: Vec3::new(1.0, 2.0, 1.0), started: 0.0, goal_seek: false }, "template"),
        (SwitchNote { to: FormationId(1), c: Vec3::new(1.0, 2.0, 1.0), started: 5.0, goal_seek: false }, "future"),
        (SwitchNote { to: FormationId(1), c: Vec3::new(f64::NAN, 2.0, 1.0), started: 0.0, goal_seek: false }, "nan"),
    ];
    for (note, what) in bad {
        // In the running agreement: refused for the note, not for the epoch (the first version
        // of this test sent it before the agreement ran and passed on `wrong_epoch` alone).
        let mut a = TestAgent::agreeing();
        a.send(noted(0, Some(note)));
        a.step();
        let d = a.dropped();
        assert_eq!(d.len(), 1, "{what}: {:?}", a.out.events);
        assert!(!matches!(d[0], DropReason::WrongEpoch { .. }), "{what}: {d:?}");
    }
    let mut a = TestAgent::agreeing();
    let fine = SwitchNote { to: FormationId(1), c: Vec3::new(1.0, 2.0, 1.0), started: 0.0, goal_seek: false };
    a.send(noted(0, Some(fine)));
    a.step();
    assert!(a.dropped().is_empty(), "{:?}", a.out.events);
}

/// With every message 100 ms late (the paper's cycle is timed for none), no agreement is ever
/// complete by its commit: the team used to hold and wait for ever. Now every agent falls back,
/// flies its own plans to its slot at the target, completes the phase on a late agreement, and
/// no two vehicles come within 2r.
#[test]
fn a_team_behind_a_slow_link_falls_back_and_completes_late() {
    let mut team = Team::new(Vec::new(), Baseline::Framework);
    team.delay_steps = 20;
    let mut closest = f64::INFINITY;
    while team.t < 8.0 {
        team.step();
        closest = closest.min(team.min_distance());
    }
    for id in 1..=TEAM as u32 {
        let c = team.decisions(id);
        let mut first = vec![Commit::Hold; FALLBACK_HOLDS as usize - 1];
        first.push(Commit::Fallback);
        assert_eq!(&c[..FALLBACK_HOLDS as usize], &first[..], "agent {id}: {c:?}");
        assert!(c.contains(&Commit::Complete), "agent {id} completed the phase late: {c:?}");
    }
    assert!(closest > 0.2, "2r = 0.2 m, closest {closest}");
}
