//! The cycle's transitions: epochs and views, Algorithm 1, the flood, and with the whole team
//! the switch's start and finish, goal seeking, the whole-team rule and a rejoin.

use super::*;
use crate::agent::Flight;
use crate::cycle::Commit;

#[test]
fn the_view_is_asked_for_at_epoch_starts_and_commits_only() {
    let mut a = TestAgent::cycle();
    let mut asked = Vec::new();
    while a.t < 0.3 {
        if a.agent.needs_view(a.t) {
            asked.push((a.t / H).round() as u32);
        }
        a.hear_neighbours();
        a.step();
    }
    assert_eq!(asked, vec![0, 10, 50], "epoch 0, its commit (Δt1 = 50 ms), epoch 1");
}

#[test]
fn an_epoch_grows_the_own_region_and_runs_its_rounds() {
    let mut a = TestAgent::cycle();
    a.step();
    assert!(a.out.events.iter().any(|e| matches!(e, AgentEvent::RegionGrown { epoch: 0, seed_ahead: true, .. })));
    assert!(a.out.outbox.iter().any(|m| matches!(m.payload, Payload::Planes(_))), "round 1 goes out");
    a.run_until(0.03, true);
    let rounds = a.count(|e| matches!(e, AgentEvent::RegionRound { epoch: 0, .. }));
    assert_eq!(rounds, 2, "the rounds of the parameters");
    assert_eq!(a.count(|e| matches!(e, AgentEvent::RegionCommon { epoch: 0, rounds: 2, .. })), 1);
}

#[test]
fn proposals_are_flooded_until_the_commit_and_sent_again_every_other_step() {
    let mut a = TestAgent::cycle();
    let mut sent = Vec::new();
    while a.t < 0.25 {
        a.hear_neighbours();
        let s = (a.t / H).round() as u32;
        if a.step().outbox.iter().any(|m| matches!(m.payload, Payload::Proposal(_))) {
            sent.push(s);
        }
    }
    assert!(!sent.is_empty());
    assert!(sent.iter().all(|&s| s < 10), "nothing after the commit: {sent:?}");
    assert!(sent.windows(2).all(|w| w[1] - w[0] <= 2), "again at least every other step: {sent:?}");
}

fn commits(team: &Team, id: u32) -> Vec<Commit> {
    team.events
        .iter()
        .filter_map(|(_, a, e)| match e {
            AgentEvent::CycleDecision { decision, .. } if *a == id => Some(*decision),
            _ => None,
        })
        .collect()
}

/// With the whole team heard, the agreement is complete and the formation is kept; the team
/// decides the same at every agent.
#[test]
fn a_complete_agreement_keeps_the_formation_at_every_agent() {
    let mut team = Team::new(Vec::new(), Baseline::Framework);
    team.run_until(0.3);
    for id in 1..=4 {
        assert_eq!(commits(&team, id), vec![Commit::Keep], "agent {id}");
    }
    assert!(team.agents.iter().all(|a| matches!(a.flight(), Flight::Formation)));
}

/// The paper's corridor: the square does not pass, the team switches to the line, everyone
/// reaches its set T_i and formation flight resumes in the line — safely.
#[test]
fn the_corridor_starts_a_switch_to_the_line_and_it_completes() {
    let mut team = Team::new(paper_obstacles(), Baseline::Framework);
    let mut closest = f64::INFINITY;
    while team.t < 9.0 && !team.events.iter().any(|(_, _, e)| matches!(e, AgentEvent::SwitchCompleted { .. })) {
        team.step();
        closest = closest.min(team.min_distance());
    }
    let (t0, start) = team.first(1, |e| matches!(e, AgentEvent::SwitchStarted { .. })).expect("a switch");
    assert!(matches!(start, AgentEvent::SwitchStarted { from, to, .. } if from == "square" && to == "line"));
    let (t1, _) = team.first(1, |e| matches!(e, AgentEvent::SwitchCompleted { .. })).expect("completed");
    assert!(t0 < t1, "started {t0} s, completed {t1} s");
    for (id, a) in team.agents.iter().enumerate() {
        assert!(matches!(a.flight(), Flight::Formation), "agent {} back in formation flight", id + 1);
        assert_eq!(a.formation(), FormationId(1));
        assert_eq!(commits(&team, id as u32 + 1).last(), Some(&Commit::Complete));
    }
    assert!(closest > 0.2, "2r = 0.2 m, closest {closest}");
}

/// The planner-only baseline goal-seeks at the first commit; every agent plans its own path.
#[test]
fn goal_seeking_flies_own_plans() {
    let mut team = Team::new(Vec::new(), Baseline::MpcOnly);
    team.run_until(0.3);
    for (i, a) in team.agents.iter().enumerate() {
        assert!(matches!(a.flight(), Flight::GoalSeeking(_)), "agent {}", i + 1);
        assert!(a.own_plan().is_some(), "agent {} planned", i + 1);
        assert_eq!(commits(&team, i as u32 + 1), vec![Commit::GoalSeek]);
    }
}

/// Rule 3: with a member down, a decision to keep the formation becomes goal seeking (the
/// consensus law does not avoid a vehicle standing in the formation).
#[test]
fn rule_3_with_a_member_down_the_team_goal_seeks() {
    let mut team = Team::new(Vec::new(), Baseline::Framework);
    team.run_until(0.5);
    team.down[2] = true; // agent 3's computer stops
    team.run_until(2.5);
    for id in [1, 2, 4] {
        assert!(team.first(id, |e| matches!(e, AgentEvent::AgentLost { member: 3, .. })).is_some(), "agent {id}");
        assert!(commits(&team, id).contains(&Commit::GoalSeek), "agent {id}: {:?}", commits(&team, id));
    }
}

/// Rule 5 with the team: a restarted agent waits while the team keeps its formation, and joins
/// the next switch (here: goal seeking of the planner-only baseline).
#[test]
fn rule_5_a_restarted_agent_rejoins_at_the_next_switch() {
    let mut team = Team::new(Vec::new(), Baseline::MpcOnly);
    let (agent, _) =
        Agent::rejoining(params(2, true, Baseline::MpcOnly), crate::leader::StraightLinePlanner, 0.0, &at_slot(2));
    team.agents[1] = agent;
    team.run_until(0.6);
    let c = commits(&team, 2);
    assert!(c.contains(&Commit::Rejoin), "{c:?}");
    assert!(team.first(2, |e| matches!(e, AgentEvent::Rejoined { .. })).is_some());
    assert!(!team.agents[1].is_rejoining());
    assert!(matches!(team.agents[1].flight(), Flight::GoalSeeking(_)));
}
