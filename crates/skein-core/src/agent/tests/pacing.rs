//! Planning at the link's pace (agent/pacing.rs): behind a link slower than an epoch the own
//! paths stand for several epochs, are sent only in the epochs that are multiples of the period,
//! and the team still gets to its slots; a path that says it stands for longer than the bound,
//! or not even for its own epoch, is refused.

use super::*;
use crate::agent::FALLBACK_HOLDS;
use crate::cycle::Commit;

/// The own paths agent `id` sent, as (time, epoch, next).
fn own_paths(team: &Team, id: u32) -> Vec<(u64, u64)> {
    let mut v: Vec<(u64, u64)> = team.sent.iter().filter(|(a, _)| *a == id).map(|(_, c)| (c.epoch, c.next)).collect();
    v.dedup();
    v
}

/// Every message 300 ms late (60 control steps; two hops are 0.6 s, more than two epochs of
/// 0.25 s): with one plan per epoch every agent lacked someone's latest plan at every commit,
/// kept its own, and the team stopped for good. Now each agent measures the age its
/// neighbours' plans arrive at, plans every third epoch only, and the team falls back, gets to
/// its slots and completes the phase late, never closer than 2r.
#[test]
fn a_team_behind_a_300_ms_link_plans_at_its_pace_and_completes() {
    let mut team = Team::new(Vec::new(), Baseline::Framework);
    team.delay_steps = 60;
    team.record_paths = true;
    let mut closest = f64::INFINITY;
    while team.t < 12.0 {
        team.step();
        closest = closest.min(team.min_distance());
    }
    for id in 1..=TEAM as u32 {
        let (_, e) = team.first(id, |e| matches!(e, AgentEvent::PlanPeriod { .. })).expect("a period");
        let AgentEvent::PlanPeriod { period, age } = e else { unreachable!() };
        assert!(*period >= 3 && *age > 0.3, "agent {id}: {e:?}");
        // After the first, its paths name the next multiple of the period, and new ones are
        // made only there (a path sent again keeps its `next`).
        let paths = own_paths(&team, id);
        let paced: Vec<_> = paths.iter().filter(|(e, n)| n - e > 1).collect();
        assert!(!paced.is_empty(), "agent {id}: {paths:?}");
        assert!(paced.iter().all(|(_, n)| n % period == 0), "agent {id}: {paths:?}");
        let decisions = team.decisions(id);
        // It falls back after holds only (the first ones before anyone is heard of at all).
        let fell = decisions.iter().position(|d| *d == Commit::Fallback).expect("a fallback");
        assert!(fell >= FALLBACK_HOLDS as usize - 1, "agent {id}: {decisions:?}");
        assert!(decisions[..fell].iter().all(|d| *d == Commit::Hold), "agent {id}: {decisions:?}");
        assert!(decisions.contains(&Commit::Complete), "agent {id} completed the phase: {decisions:?}");
    }
    assert!(closest > 0.2, "2r = 0.2 m, closest {closest}");
}

/// A path whose `next` is not after its own epoch, or more than MAX_PLAN_PERIOD after it, is
/// refused before use.
#[test]
fn a_path_that_stands_too_long_or_not_at_all_is_refused() {
    use crate::message::MAX_PLAN_PERIOD;
    for next in [0, 1, 2 + MAX_PLAN_PERIOD + 1, u64::MAX] {
        let mut a = TestAgent::cycle();
        a.step();
        a.send(Message::new(AgentId(2), Payload::Paths(vec![path(3, 1, next)])));
        a.step();
        assert_eq!(a.dropped(), vec![DropReason::OutOfWindow], "next = {next}");
    }
}

/// A path whose pace is 0 or beyond MAX_PLAN_PERIOD (which would hold every own path of the
/// team to it) is refused before use.
#[test]
fn a_path_with_a_pace_out_of_range_is_refused() {
    use crate::message::MAX_PLAN_PERIOD;
    for pace in [0, MAX_PLAN_PERIOD + 1, u64::MAX] {
        let mut a = TestAgent::cycle();
        a.step();
        a.send(Message::new(AgentId(2), Payload::Paths(vec![Candidate { pace, ..path(3, 1, 2) }])));
        a.step();
        assert_eq!(a.dropped(), vec![DropReason::OutOfRange], "pace = {pace}");
    }
    let mut a = TestAgent::cycle();
    a.step();
    a.send(Message::new(AgentId(2), Payload::Paths(vec![Candidate { pace: MAX_PLAN_PERIOD, ..path(3, 1, 2) }])));
    a.step();
    assert!(a.dropped().is_empty(), "the longest pace is admitted: {:?}", a.dropped());
}

/// Whether agent `id` of `team`, switching to `goal` (m) in a phase that completed at `done`
/// (s), flew the first plan it sent that ends at rest in T_i to its end: every path it sent
/// after that one is the same plan (sent again under later epochs). None: no plan ended in T_i.
fn settled_on(team: &Team, id: u32, goal: &Vec3, done: f64) -> Option<bool> {
    let ts = TargetSet::default();
    let paths: Vec<&Candidate> = team.sent.iter().filter(|(a, c)| *a == id && c.t0 < done).map(|(_, c)| c).collect();
    let ends_in = |c: &Candidate| ts.contains(&crate::cycle::candidate_trajectory(c).final_state(), goal);
    let k = paths.iter().position(|c| ends_in(c))?;
    let same = |c: &Candidate| (c.t0, c.start, &c.jerks) == (paths[k].t0, paths[k].start, &paths[k].jerks);
    Some(paths[k..].iter().all(|c| same(c)))
}

/// In a phase entered by the fallback (100 ms of delay), a plan that ends at rest in T_i is
/// flown to its end, not replanned.
#[test]
fn a_fallback_phase_flies_a_plan_that_ends_in_t_i_to_its_end() {
    let mut team = Team::new(Vec::new(), Baseline::Framework);
    team.delay_steps = 20;
    team.record_paths = true;
    team.run_until(8.0);
    let mut settled = 0;
    for id in 1..=TEAM as u32 {
        let (_, e) = team.first(id, |e| matches!(e, AgentEvent::GoalSeekingStarted { .. })).expect("goal seeking");
        let AgentEvent::GoalSeekingStarted { goal } = e else { unreachable!() };
        let (done, _) = team.first(id, |e| matches!(e, AgentEvent::SwitchCompleted { .. })).expect("completed");
        if let Some(flown) = settled_on(&team, id, &Vec3::from(*goal), done) {
            assert!(flown, "agent {id} replanned after a plan that ends in T_i");
            settled += 1;
        }
    }
    assert!(settled > 0, "some agent's plan ended in T_i before the phase completed");
}

/// So is every other phase: the paper's switch square → line on an agreement, with no delay
/// (replanning from centimetres away took 1 s more per switch, and 3.7 s after a member was
/// lost in the crash sweep).
#[test]
fn a_switch_flies_a_plan_that_ends_in_t_i_to_its_end() {
    let mut team = Team::new(paper_obstacles(), Baseline::Framework);
    team.record_paths = true;
    let mut goals = [None; TEAM];
    while team.t < 9.0 && !team.events.iter().any(|(_, _, e)| matches!(e, AgentEvent::SwitchCompleted { .. })) {
        team.step();
        for (g, a) in goals.iter_mut().zip(&team.agents) {
            *g = g.or(a.flight().switch().map(|s| s.goal));
        }
    }
    let mut settled = 0;
    for id in 1..=TEAM as u32 {
        let goal = goals[id as usize - 1].expect("a switch");
        let (done, _) = team.first(id, |e| matches!(e, AgentEvent::SwitchCompleted { .. })).expect("completed");
        if let Some(flown) = settled_on(&team, id, &goal, done) {
            assert!(flown, "agent {id} replanned after a plan that ends in T_i");
            settled += 1;
        }
    }
    assert_eq!(settled, TEAM, "every agent's plan ended in T_i before the switch completed");
}
