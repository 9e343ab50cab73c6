//! docs/network.md's fault rules, one test each: coverage (1), complete agreement and hold (2),
//! lost agents (3), the silence alarm (4), restarts (5) and lost plans (6, with the team).

use super::*;
use crate::agent::Flight;
use crate::cycle::Commit;

/// Rule 1: with the neighbours silent, the agent's common region covers only itself.
#[test]
fn rule_1_a_region_that_misses_batches_covers_only_what_it_heard() {
    let mut a = TestAgent::cycle();
    a.run_until(0.03, true);
    let c = a.agent.common_region().expect("the exchange finished");
    assert_eq!(c.epoch, 0);
    let members: Vec<u32> = c.coverage.members().map(|m| m.0).collect();
    assert_eq!(members, vec![1], "no batch of 2 or 4 arrived: not the team's region");
}

/// Rule 2: at the commit, an agreement that has not heard everyone holds (no new decision).
#[test]
fn rule_2_an_incomplete_agreement_holds() {
    let mut a = TestAgent::cycle();
    a.run_until(0.06, true);
    assert_eq!(a.decisions(), vec![Commit::Hold]);
    let missing = a.events.iter().find_map(|(_, e)| match e {
        AgentEvent::ViewIncomplete { missing, regions_complete, .. } => Some((missing.clone(), *regions_complete)),
        _ => None,
    });
    assert_eq!(missing, Some((vec![2, 3, 4], false)));
}

/// Rule 2, its last part: a held plan that runs out makes the leader brake; in formation flight
/// the whole team stops (a hold alarm: the others may fly on with a new plan, and the consensus
/// law does not avoid them).
#[test]
fn rule_2_holding_brakes_the_leader_when_the_plan_runs_out() {
    let mut a = TestAgent::cycle();
    a.run_until(0.06, true);
    assert!(
        a.count(|e| matches!(e, AgentEvent::LeaderBraking { reason, .. } if reason.starts_with("hold alarm at 0.05")))
            == 1,
        "the start has no committed plan: it brakes at the first hold"
    );
    assert!(matches!(a.agent.flight(), Flight::Stopping { .. }), "and stops its own vehicle");
    let reported = a.out.outbox.iter().any(|m| matches!(&m.payload, Payload::State(r) if r.alarm.is_some()));
    assert!(reported, "the alarm goes out in the state reports");
}

/// A commit with no region of its epoch (no view given) has no agreement: keep and brake (in
/// formation flight the whole team: the others may have agreed on a plan).
#[test]
fn no_region_means_no_agreement_keep_and_brake() {
    let mut a = TestAgent::cycle();
    while a.t < 0.06 {
        a.hear_neighbours();
        let inbox = std::mem::take(&mut a.inbox);
        let input = AgentInput { t: a.t, measured: a.measured, inbox: &inbox, view: None };
        a.agent.step(&input, &mut a.out);
        a.events.extend(a.out.events.iter().map(|e| (a.t, e.clone())));
        a.t = ((a.t / H).round() + 1.0) * H;
    }
    assert_eq!(
        a.count(|e| matches!(e, AgentEvent::RegionFailed { reason, .. } if reason == "no sensor view was given")),
        1
    );
    assert_eq!(a.decisions(), vec![Commit::Keep]);
    assert_eq!(
        a.count(
            |e| matches!(e, AgentEvent::LeaderBraking { reason, .. } if reason.starts_with("no agreement at 0.05"))
        ),
        1
    );
    assert!(matches!(a.agent.flight(), Flight::Stopping { .. }));
}

/// Rule 3: a member nobody mentions for max(stale_after, 3 cycles) is lost, and back when heard.
/// In free flight only a neighbour's own reports reach the agent, so only neighbours are judged:
/// the non-neighbour 3, of whom nothing could be heard, is never counted lost (it was, at 0.75 s
/// of every run without the cycle, issue 21).
#[test]
fn rule_3_a_silent_member_is_lost_then_back() {
    let mut a = TestAgent::free();
    // 2 reports throughout; the neighbour 4 falls silent from 0.1 s to 1.2 s; 3 is not a
    // neighbour.
    while a.t < 1.6 {
        a.send(TestAgent::report(2, a.t));
        if a.t < 0.1 || a.t >= 1.2 {
            a.send(TestAgent::report(4, a.t));
        }
        a.step();
    }
    let changes: Vec<(f64, u32, bool)> = a
        .events
        .iter()
        .filter_map(|(t, e)| match e {
            AgentEvent::AgentLost { member, .. } => Some((*t, *member, true)),
            AgentEvent::AgentBack { member } => Some((*t, *member, false)),
            _ => None,
        })
        .collect();
    assert_eq!(changes.iter().map(|c| (c.1, c.2)).collect::<Vec<_>>(), [(4, true), (4, false)], "{changes:?}");
    assert!((changes[0].0 - 0.85).abs() <= 2.0 * H, "lost after 3 cycles of 0.25 s of silence, at {}", changes[0].0);
    assert!((changes[1].0 - 1.2).abs() <= 2.0 * H, "back when heard, at {}", changes[1].0);
    assert!(!a.agent.liveness.is_lost(AgentId(3)) && !a.agent.liveness.is_lost(AgentId(4)));
}

/// Rule 3: a lost neighbour's stop is relayed to everyone at once (as a plan at rest).
#[test]
fn rule_3_a_lost_neighbours_stop_is_relayed() {
    let mut a = TestAgent::cycle();
    while a.t < 1.0 {
        a.send(TestAgent::report(2, a.t));
        if a.t < 0.1 {
            a.send(TestAgent::report(4, a.t));
        }
        a.step();
        if a.out.events.iter().any(|e| matches!(e, AgentEvent::AgentLost { member: 4, .. })) {
            let relayed = a.out.outbox.iter().any(|m| match &m.payload {
                Payload::Stops(list) => list.iter().any(|c| c.origin == AgentId(4) && c.start.v == Vec3::zeros()),
                _ => false,
            });
            assert!(relayed, "the stop of 4 goes out, as a stop, in the step it is lost");
            return;
        }
    }
    panic!("4 was never counted lost");
}

/// Rule 4: a neighbour heard before that goes silent for 100 ms in formation flight raises the
/// alarm: the agent stops at once, reports the alarm, and brakes its leader copy.
#[test]
fn rule_4_a_silent_neighbour_raises_the_alarm_and_the_agent_stops() {
    // Free flight: in the cycle the lone test agent's first commit holds and stops it first.
    let mut a = TestAgent::with(params(1, false, Baseline::Framework));
    while a.t < 0.2 {
        a.send(TestAgent::report(2, a.t));
        if a.t < 0.05 {
            a.send(TestAgent::report(4, a.t));
        }
        a.step();
    }
    let stop = a.events.iter().find_map(|(t, e)| match e {
        AgentEvent::EmergencyStop { alarm, .. } => Some((*t, *alarm)),
        _ => None,
    });
    let (t, alarm) = stop.expect("an emergency stop");
    assert!(t > 0.144 && t < 0.151, "100 ms after the last message of 4 (at 0.045 s): {t}");
    assert_eq!(alarm, t);
    assert!(matches!(a.agent.flight(), Flight::Stopping { .. }));
    let reported = a.out.outbox.iter().any(|m| matches!(&m.payload, Payload::State(r) if r.alarm == Some(alarm)));
    assert!(reported, "the alarm goes out in the state reports");
}

/// Rule 4: only a neighbour heard before can go silent (a slow link at the start is not a crash).
#[test]
fn rule_4_a_neighbour_never_heard_raises_no_alarm() {
    let mut a = TestAgent::free();
    while a.t < 0.3 {
        a.send(TestAgent::report(2, a.t));
        a.step();
    }
    assert_eq!(a.count(|e| matches!(e, AgentEvent::EmergencyStop { .. })), 0);
    assert!(matches!(a.agent.flight(), Flight::Formation));
}

/// Rule 4: an alarm heard in a neighbour's report stops the agent with that alarm's time; a
/// future alarm time (forged, or a clock ahead) is ignored.
#[test]
fn rule_4_an_alarm_heard_stops_the_agent_and_a_future_one_is_ignored() {
    let mut a = TestAgent::free();
    a.hear_neighbours();
    a.step();
    let mut future = TestAgent::report(2, a.t);
    if let Payload::State(r) = &mut future.payload {
        r.alarm = Some(a.t + 1000.0);
    }
    a.send(future);
    a.send(TestAgent::report(4, a.t));
    a.step();
    assert!(matches!(a.agent.flight(), Flight::Formation), "an alarm from the future is not heard");
    let mut heard = TestAgent::report(2, a.t);
    let alarm = a.t - H;
    if let Payload::State(r) = &mut heard.payload {
        r.alarm = Some(alarm);
    }
    a.send(heard);
    a.send(TestAgent::report(4, a.t));
    a.step();
    assert_eq!(a.count(|e| matches!(e, AgentEvent::EmergencyStop { alarm: x, .. } if *x == alarm)), 1);
    assert!(matches!(a.agent.flight(), Flight::Stopping { .. }));
}

/// Rule 4, free flight: no planner to fly around a stopped vehicle, the team stays stopped.
#[test]
fn rule_4_in_free_flight_the_stop_lasts() {
    let mut a = TestAgent::free();
    a.measured.v = Vec3::new(0.5, 0.0, 0.0);
    while a.t < 3.0 {
        a.send(TestAgent::report(2, a.t));
        if a.t < 0.05 {
            a.send(TestAgent::report(4, a.t));
        }
        a.step();
        let j = a.out.jerk;
        // Fly the command so that the stop brings the vehicle to rest.
        a.measured = a.measured.propagate(&j, H);
    }
    assert!(matches!(a.agent.flight(), Flight::Stopping { .. }), "still stopped at 3 s");
    // Plans are read at the control steps, not at their pieces' ends: at rest to 1 mm/s.
    assert!(a.measured.v.norm() < 1e-3, "at rest: {}", a.measured.v.norm());
}

/// Rule 5: a restarted agent hovers (braking to rest), says so in its reports, and in free
/// flight keeps hovering.
#[test]
fn rule_5_a_restarted_agent_hovers_and_says_so() {
    let mut measured = at_slot(1);
    measured.v = Vec3::new(0.3, 0.0, 0.0);
    let (agent, _) =
        Agent::rejoining(params(1, false, Baseline::Framework), crate::leader::StraightLinePlanner, 5.0, &measured);
    let mut a = TestAgent { agent, t: 5.0, measured, ..TestAgent::free() };
    assert!(a.agent.is_rejoining());
    for _ in 0..400 {
        a.hear_neighbours();
        a.step();
        let j = a.out.jerk;
        a.measured = a.measured.propagate(&j, H);
        assert!(a.out.outbox.iter().any(|m| matches!(&m.payload, Payload::State(r) if r.hovering)));
    }
    assert!(a.measured.v.norm() < 1e-3, "braked to rest: {}", a.measured.v.norm());
    assert!(a.agent.is_rejoining(), "no planner to rejoin with in free flight");
}

/// Rule 5: while hovering, its proposals abstain (an empty candidate, ready) and its commits wait.
#[test]
fn rule_5_a_hovering_agent_abstains_and_waits() {
    let measured = at_slot(1);
    let (agent, _) =
        Agent::rejoining(params(1, true, Baseline::Framework), crate::leader::StraightLinePlanner, 0.0, &measured);
    let mut a = TestAgent { agent, ..TestAgent::cycle() };
    let mut abstained = false;
    while a.t < 0.06 {
        a.hear_neighbours();
        for m in a.step().outbox.clone() {
            if let Payload::Proposal(p) = &m.payload {
                assert!(p.candidate.jerks.is_empty() && p.ready);
                abstained = true;
            }
        }
    }
    assert!(abstained);
    assert_eq!(a.decisions(), vec![Commit::Wait]);
}

/// Rule 6: an agent that lacks the latest plan of one within reach keeps its own plan (the
/// corridor plane it would cut is not the one the other cuts) and sends it again.
#[test]
fn rule_6_without_a_near_agents_latest_plan_the_own_plan_is_kept() {
    let mut team = Team::new(Vec::new(), Baseline::MpcOnly);
    team.run_until(0.3); // goal seeking from the first commit, plans exchanged
    team.lose_plans_of = Some(AgentId(3));
    team.run_until(1.1);
    for id in [2, 4] {
        let kept = team.first(id, |e| matches!(e, AgentEvent::PlanKept { other: AgentId(3), .. }));
        assert!(kept.is_some(), "neighbour {id} of 3 kept its plan");
        assert!(team.first(id, |e| matches!(e, AgentEvent::PathStale { other: AgentId(3) })).is_some());
    }
    assert!(team.min_distance() > 0.2);
}

/// Parameters a library user gets wrong are named with the allowed range.
#[test]
fn params_validate_names_the_field() {
    assert_eq!(params(1, true, Baseline::Framework).validate(), Ok(()));
    assert_eq!(params(1, false, Baseline::Framework).validate(), Ok(()));
    let mut p = params(1, true, Baseline::Framework);
    p.limits.v_max = 0.0;
    assert_eq!(p.validate(), Err(crate::agent::ParamsError::NotPositive { field: "limits.v_max", value: 0.0 }));
    let mut p = params(1, true, Baseline::Framework);
    p.neighbours = vec![AgentId(4), AgentId(2)];
    assert!(matches!(p.validate(), Err(crate::agent::ParamsError::BadNeighbour { neighbour: 2, team: 4 })));
    let mut p = params(1, true, Baseline::Framework);
    p.regions = None;
    assert_eq!(p.validate(), Err(crate::agent::ParamsError::CycleWithoutRegions));
    let mut p = params(5, false, Baseline::Framework);
    p.neighbours.clear();
    assert!(p.validate().unwrap_err().to_string().contains("1..=4"));
    let mut p = params(1, true, Baseline::Framework);
    p.cycle.as_mut().unwrap().commit_steps = 60;
    assert!(matches!(p.validate(), Err(crate::agent::ParamsError::CommitOutsideEpoch { .. })));
    let mut p = params(1, true, Baseline::Framework);
    p.cycle.as_mut().unwrap().switch.mpc.horizon = -1.0;
    assert_eq!(p.validate().unwrap_err().to_string(), "cycle.switch.mpc.horizon = -1 must be > 0 s and finite");
    let mut p = params(1, true, Baseline::Framework);
    p.cycle.as_mut().unwrap().target_set.speed = 0.0;
    assert_eq!(p.validate().unwrap_err().to_string(), "cycle.target_set.speed = 0 must be > 0 and finite");
}

/// A proposal of agent 2 for the epoch running at `t` that merged `heard`.
fn flood_of_2(t: f64, heard: &[u32]) -> Message {
    TestAgent::proposal(2, (t / 0.25).floor() as u64, heard)
}

/// Rule 5: an agent that nobody mentions (no proposal's heard set, no region batch's cover names
/// it) for as long as the others take to count it lost, while their floods still merge each
/// other, stops and hovers: its own messages are not getting through. Its neighbours' state
/// reports alone do not count (they say nothing of it); floods that merge nobody (a link too
/// slow for them) do not make it unheard.
#[test]
fn rule_5_an_agent_nobody_mentions_stops_and_hovers() {
    let mut slow = TestAgent::cycle();
    while slow.t < 1.2 {
        slow.send(TestAgent::report(2, slow.t));
        slow.send(TestAgent::report(4, slow.t));
        slow.send(flood_of_2(slow.t, &[]));
        slow.step();
    }
    assert_eq!(slow.count(|e| matches!(e, AgentEvent::Unheard { .. })), 0, "no flood merges anyone");
    let mut a = TestAgent::cycle();
    let mut unheard_at = None;
    while a.t < 1.2 {
        a.send(TestAgent::report(2, a.t));
        a.send(TestAgent::report(4, a.t));
        a.send(flood_of_2(a.t, &[4]));
        a.step();
        if unheard_at.is_none() && a.out.events.iter().any(|e| matches!(e, AgentEvent::Unheard { .. })) {
            unheard_at = Some(a.t);
        }
    }
    let at = unheard_at.expect("the agent must find itself unheard");
    assert!((at - 0.75).abs() <= 3.0 * H, "after 3 cycles of 0.25 s, at {at}");
    assert!(a.agent.flight().is_hovering());
    assert_eq!(a.count(|e| matches!(e, AgentEvent::Unheard { .. })), 1, "said once");
}
