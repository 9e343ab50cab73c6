//! Faults of the network and of the agents' computers, in-process (docs/network.md, "Faults"):
//! lossy links keep the team safe and on its way, delays beyond the communication part Δt1 make
//! it hold and brake safely, a crashed agent is flown by its failsafe and kept out of the
//! others' regions, and runs with faults are as reproducible as runs without.

use std::path::Path;

use skein_core::agent::{AgentEvent, FALLBACK_HOLDS};
use skein_core::cycle::Commit;
use skein_core::Mode;
use skein_sim::faults::{AgentFault, AgentFaultKind, Faults};
use skein_sim::sink::{EventKind, MemorySink, SimEvent};
use skein_sim::{RunSummary, Scenario};

fn scenario(file: &str) -> Scenario {
    Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(file)).unwrap()
}

fn run(sc: &Scenario) -> (RunSummary, MemorySink) {
    let mut sink = MemorySink::default();
    let s = skein_sim::run(sc, &mut sink, |_, _| {});
    (s, sink)
}

fn assert_safe(s: &RunSummary) {
    assert_eq!(s.agent_collisions, 0, "min pair {}", s.min_pair_distance);
    assert_eq!(s.obstacle_contacts, 0, "min clearance {:?}", s.min_obstacle_clearance);
    assert_eq!(s.limit_violations, 0);
    assert!(s.max_speed_ratio <= 1.0 && s.max_accel_ratio <= 1.0 && s.max_jerk_ratio <= 1.0 + 1e-12);
}

/// The world's agent-fault events, in order.
fn agent_faults(sink: &MemorySink) -> Vec<String> {
    sink.events
        .iter()
        .filter_map(|e| match &e.event {
            EventKind::Sim(SimEvent::AgentFault { fault }) => Some(fault.clone()),
            _ => None,
        })
        .collect()
}

fn count(sink: &MemorySink, f: impl Fn(&EventKind) -> bool) -> usize {
    sink.events.iter().filter(|e| f(&e.event)).count()
}

#[test]
fn the_paper_under_30_percent_loss_is_safe_reaches_every_target_and_is_reproducible() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { loss: 0.3, seed: Some(11), ..Faults::default() };
    let (mut a, sink) = run(&sc);
    assert_safe(&a);
    assert!(a.messages_lost > 1000, "lost {}", a.messages_lost);
    assert_eq!(a.targets_reached, 4, "{:?}", a.formation_timeline);
    let held = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::ViewIncomplete { .. })));
    assert!(held > 0, "some commits must have been held");
    let (mut b, _) = run(&sc);
    // Compute times are wall clock; everything else must repeat.
    for s in [&mut a, &mut b] {
        s.cycle_compute_ms = None;
        s.cycle_compute_mean_ms = None;
    }
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "same faults, same seed: same run");
    sc.faults.seed = Some(12);
    let (c, _) = run(&sc);
    assert_ne!(a.messages_lost, c.messages_lost, "another seed, other losses");
}

/// Every commit decision in formation flight was a hold, and every agent then fell back to
/// goal seeking on its own (agent/fallback.rs) after `FALLBACK_HOLDS` of them.
fn assert_every_formation_commit_held_then_fell_back(sink: &MemorySink) {
    for id in 1..=4 {
        let decisions: Vec<(Mode, Commit)> = sink
            .events
            .iter()
            .filter(|e| e.agent == id)
            .filter_map(|e| match &e.event {
                EventKind::Agent(AgentEvent::CycleDecision { mode, decision, .. }) => Some((*mode, *decision)),
                _ => None,
            })
            .collect();
        let formation: Vec<Commit> = decisions.iter().filter(|(m, _)| *m == Mode::Consensus).map(|(_, d)| *d).collect();
        assert!(formation.iter().all(|d| matches!(d, Commit::Hold | Commit::Fallback)), "agent {id}: {decisions:?}");
        let first: Vec<Commit> = formation.iter().take(FALLBACK_HOLDS as usize).copied().collect();
        let mut expected = vec![Commit::Hold; FALLBACK_HOLDS as usize - 1];
        expected.push(Commit::Fallback);
        assert_eq!(first, expected, "agent {id}: {decisions:?}");
    }
}

/// Issue 18: the paper timed for a 100 ms link (`timing.link_delay`, scenarios/paper-100ms.toml:
/// each round of Algorithm 1 and each hop of the agreement waits 21 control steps) completes
/// its agreements under a 100 ms delay with jitter and reaches every target, as the team; the
/// untimed paper holds every commit under the same delay (the test above).
#[test]
fn the_paper_timed_for_a_100_ms_link_gets_there_under_a_100_ms_delay() {
    let mut sc = scenario("paper-100ms.toml");
    assert!((sc.tolerated_delay() - 0.1).abs() < 1e-12 && sc.admitted_link_delay() == Some(0.105));
    sc.faults = Faults { delay: 0.08, jitter: 0.02, ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "the team reached every target: {:?}", s.targets);
    let incomplete = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::ViewIncomplete { .. })));
    assert_eq!(incomplete, 0, "every view complete at its commit");
    // A step more than it is timed for: every round misses its batches and every commit in
    // formation flight holds; the team goes on by decentralised planning, safely.
    sc.faults = Faults { delay: 0.105, ..Faults::default() };
    sc.duration = 6.0;
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert_every_formation_commit_held_then_fell_back(&sink);
}

/// Regression (issue 18): one-sided holds in consensus flight. With the cycle timed for a
/// 100 ms link, an agent whose view was incomplete braked its copy of the leader while the
/// others flew the agreed plan on for a longer cycle (1 contact in 100 runs at 30 % loss); and
/// an agent stopped by an alarm whose next commit held stayed stopped while the others resumed
/// the formation into it (this run, 50 % loss: 4 contacts). Every hold in formation flight now
/// stops the whole team (a hold alarm, as for a silence).
#[test]
fn regression_a_one_sided_hold_in_formation_flight_stops_the_whole_team() {
    let mut sc = scenario("paper-100ms.toml");
    sc.duration = 20.0;
    sc.faults = Faults { loss: 0.5, delay: 0.1, seed: Some(7), ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let holds = count(
        &sink,
        |e| matches!(e, EventKind::Agent(AgentEvent::LeaderBraking { reason, .. }) if reason.starts_with("hold alarm")),
    );
    let held = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::ViewIncomplete { .. })));
    assert!(holds > 0 && holds == held, "every hold in formation flight raises the alarm: {holds} of {held}");
}

/// Regression (issue 18): with a 100 ms link at 2 Hz the alarm of a hold arrives after the next
/// epoch began. Holding every commit of an epoch in which an alarm was handled then made each
/// hold alarm hold the next commit, for ever: the team stopped and restarted every 0.5 s and the
/// consensus law's restarts from off-slot stops ran agents 2 and 3 together (this run: 3
/// contacts, closest 2.5 mm). A commit now holds only when the agreed plan does not start at the
/// agent's own copy of the leader.
#[test]
fn regression_hold_alarms_that_arrived_after_the_next_epoch_began_held_the_team_for_ever() {
    let mut sc = scenario("paper-100ms.toml");
    sc.faults = Faults { loss: 0.3, delay: 0.1, seed: Some(7_108_175_175_298_867_491), ..Faults::default() };
    let (s, _) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "the team gets there: {:?}", s.targets);
}

/// Issue 18, item 2: with the paper's timing a 100 ms delay leaves no agreement complete by its
/// commit. The team used to hold, brake and wait for ever (0 % success in 300 runs); now every
/// agent falls back to goal seeking on its own after two held commits, completes each
/// goal-seeking phase on an agreement that arrived late, and the team gets to every target.
#[test]
fn a_delay_beyond_the_communication_part_falls_back_to_decentralised_planning_and_gets_there() {
    let mut sc = scenario("paper.toml");
    // Every round of Algorithm 1 misses its batches: no agreement is complete by its commit.
    sc.faults = Faults { delay: 0.1, jitter: 0.02, ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert_every_formation_commit_held_then_fell_back(&sink);
    assert!(s.success, "the team reached every target: {:?}", s.targets);
    let late = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::SwitchCompleted { .. })));
    assert!(late >= 4 * 3, "each agent completed its goal-seeking phases late: {late}");
}

/// Regression: `skein check` said the cycle tolerated delays below Δt1 (50 ms) and `skein faults`
/// warned only from there; a round of Algorithm 1 closes one control step after it was sent,
/// so 4 ms (less than one 5 ms step, but a step late) already holds every commit in formation
/// flight (the team then falls back to decentralised planning).
#[test]
fn regression_a_delay_below_dt1_was_said_to_be_tolerated_but_holds_every_commit() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { delay: 0.004, ..Faults::default() };
    sc.duration = 3.0;
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert_every_formation_commit_held_then_fell_back(&sink);
}

#[test]
fn a_crashed_agent_is_flown_by_its_failsafe_and_the_others_fly_on_safely() {
    let mut sc = scenario("paper.toml");
    sc.faults.agents.push(AgentFault { id: 3, at: 8.0, kind: AgentFaultKind::Crash, restart_after: None });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert_eq!(count(&sink, |e| matches!(e, EventKind::Sim(SimEvent::FailsafeBraking))), 1);
    // Every other agent stops counting on agent 3, and says so once.
    let lost: Vec<u32> = sink
        .events
        .iter()
        .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::AgentLost { member: 3, .. })))
        .map(|e| e.agent)
        .collect();
    assert_eq!(lost, vec![1, 2, 4], "{lost:?}");
    assert_eq!(s.targets_reached, 4, "the three others finish the mission: {:?}", s.formation_timeline);
    // The crashed vehicle stopped and stayed (its failsafe brakes within its limits).
    let last = sink.samples.iter().rev().find(|r| r.agent == 3).unwrap();
    assert!(last.state.v.norm() < 1e-3, "{:?}", last.state.v);
}

#[test]
fn a_silent_agent_keeps_flying_and_nobody_collides() {
    let mut sc = scenario("paper.toml");
    sc.faults.agents.push(AgentFault { id: 2, at: 6.0, kind: AgentFaultKind::Silent, restart_after: Some(3.0) });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.messages_lost > 0);
    let faults = agent_faults(&sink);
    assert_eq!(faults, ["silent", "heard_again"]);
}

/// Regression: in free flight (no cycle) the three others flew on in formation after agent 2
/// crashed, past its stopped vehicle — safe by luck while a silent neighbour's report was
/// extrapolated for 0.5 s, a contact (0.13 m) once it left the law after 50 ms. Without the
/// cycle there is no planner to fly around a stopped vehicle, and the leader (a function of time)
/// does not wait, so the silence alarm stops the team for good; the restarted agent hovers.
#[test]
fn a_crash_without_the_cycle_stops_the_team_and_the_restarted_agent_hovers() {
    let mut sc = scenario("free-space.toml");
    sc.faults.agents.push(AgentFault { id: 2, at: 5.0, kind: AgentFaultKind::Crash, restart_after: Some(2.0) });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let faults = agent_faults(&sink);
    assert_eq!(faults, ["crash", "restart"]);
    let mut stopped: Vec<u32> = sink
        .events
        .iter()
        .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::EmergencyStop { .. })))
        .map(|e| e.agent)
        .collect();
    stopped.sort_unstable();
    stopped.dedup();
    assert_eq!(stopped.iter().filter(|&&a| a != 2).count(), 3, "the three others stop: {stopped:?}");
    for a in 1..=4 {
        let last = sink.samples.iter().rev().find(|r| r.agent == a).unwrap();
        assert!(last.state.v.norm() < 1e-3, "agent {a} is at rest: {:?}", last.state.v);
    }
}

/// Without the cycle nothing but a neighbour's own reports reaches an agent, so every
/// non-neighbour used to be "lost" at 0.755 s of every fault-free run (63,420 events for 256
/// agents, issue 21), filling the replay page's event list; the neighbours of a crashed agent
/// still count it lost.
#[test]
fn regression_runs_without_the_cycle_counted_every_non_neighbour_lost() {
    let lost = |sink: &MemorySink| -> Vec<(u32, u32)> {
        sink.events
            .iter()
            .filter_map(|e| match e.event {
                EventKind::Agent(AgentEvent::AgentLost { member, .. }) => Some((e.agent, member)),
                _ => None,
            })
            .collect()
    };
    let mut sc = scenario("free-space.toml");
    let (_, sink) = run(&sc);
    assert_eq!(lost(&sink), [], "nobody is lost in a fault-free run");
    sc.faults.agents.push(AgentFault { id: 2, at: 5.0, kind: AgentFaultKind::Crash, restart_after: None });
    let (_, sink) = run(&sc);
    let mut by: Vec<u32> = lost(&sink)
        .iter()
        .map(|&(by, member)| {
            assert_eq!(member, 2, "only the crashed agent is lost");
            by
        })
        .collect();
    by.sort_unstable();
    let neighbours: Vec<u32> = sc.graph.neighbours(skein_core::AgentId(2)).iter().map(|a| a.0).collect();
    assert_eq!(by, neighbours, "each neighbour of the crashed agent counts it lost, once");
}

#[test]
fn a_restarted_agent_in_the_paper_rejoins_at_the_next_switch() {
    let mut sc = scenario("paper.toml");
    sc.faults.agents.push(AgentFault { id: 3, at: 1.0, kind: AgentFaultKind::Crash, restart_after: Some(0.5) });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let rejoined = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::Rejoined { .. })));
    assert_eq!(rejoined, 1, "{:?}", s.formation_timeline);
}

#[test]
fn bad_fault_values_are_typed_errors_naming_the_field() {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")).unwrap();
    for (extra, field) in [
        ("[faults]\nloss = 1.5\n", "faults.loss"),
        ("[faults]\ndelay = -1.0\n", "faults.delay"),
        ("[faults]\n[[faults.agents]]\nid = 7\nat = 1.0\nkind = \"crash\"\n", "faults.agents[0].id"),
    ] {
        let e = Scenario::from_toml_str(&format!("{text}\n{extra}"), Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
    let e = Scenario::from_toml_str(&format!("{text}\n[faults]\nlos = 0.1\n"), Path::new("x.toml")).unwrap_err();
    assert!(e.to_string().contains("los"), "{e}");
}

/// Regressions: crash instants of the paper run that ended in an agent–agent contact before the
/// emergency stop and the whole-team rule (docs/network.md, rules 3–4). 4 @ 7 s: the line had
/// just set off and agent 2, not a neighbour of 4, flew on into it (0.004 m); 1 @ 8 s: the line's
/// front vehicle stopped in the corridor and the team resumed the line through it (0.002 m);
/// the others from the same sweep (4 @ 3 s falls in the first switch, where the planners, not
/// the alarm, keep the team clear). In formation flight every live agent stops at the alarm; a
/// formation flown on with a member down leaves its slot out and the stopped vehicle's box out
/// of the regions (issue 18), and flying the line on through the stopped front vehicle (1 @ 8 s)
/// cannot be planned.
#[test]
fn regression_crashes_that_ran_a_team_mate_into_the_stopped_vehicle() {
    let cases = [
        (4, 7.0, 0.004, true),
        (1, 8.0, 0.002, true),
        (2, 7.0, 0.022, true),
        (1, 7.0, 0.074, true),
        (4, 3.0, 0.111, false),
    ];
    for (id, at, contact_before, in_formation) in cases {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id, at, kind: AgentFaultKind::Crash, restart_after: None });
        let (s, sink) = run(&sc);
        assert_eq!(
            s.agent_collisions, 0,
            "agent {id} at {at} s (was {contact_before} m): min pair {}",
            s.min_pair_distance
        );
        assert_safe(&s);
        let stops: Vec<u32> = sink
            .events
            .iter()
            .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::EmergencyStop { .. })))
            .map(|e| e.agent)
            .collect();
        assert!(!stops.contains(&id), "agent {id} at {at} s: stops {stops:?}");
        if in_formation {
            let mut who = stops.clone();
            who.sort_unstable();
            who.dedup();
            assert_eq!(who.len(), 3, "agent {id} at {at} s: every live agent stops: {stops:?}");
        }
    }
}

/// Issue 18, item 4: a team with a member down re-forms with the others and flies on in
/// formation. Before, every commit after the crash goal-seeked (18 goal-seeking starts in this
/// run, the team never flew the square again). And two crash instants at a switch's end
/// (6 s, 15 s) left the team split for the rest of the run: the agent that counted the crashed
/// member lost first completed the switch a commit before the others and flew the formation,
/// whose plans (from a common region the switching agents did not help build, so incomplete)
/// kept them switching, and it holding, for ever. (Agent 2 at 8 s stops in the middle of the
/// corridor once the switches are flown to their end: a route around it, outside the
/// corridor, took the agent behind it 11 s, 3 of 4 targets; a route around a stopped vehicle
/// is taken only when at most 2 m longer than the map's.)
#[test]
fn a_team_with_a_member_down_flies_on_in_formation_without_its_slot() {
    for (id, at) in [(2, 8.0), (3, 6.0), (3, 15.0)] {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id, at, kind: AgentFaultKind::Crash, restart_after: None });
        let (s, sink) = run(&sc);
        assert_safe(&s);
        assert_eq!(s.targets_reached, 4, "agent {id} at {at} s: {:?}", s.formation_timeline);
        assert_eq!(s.live_followers, 3);
        let lost_at = sink
            .events
            .iter()
            .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::AgentLost { .. })))
            .map(|e| e.t)
            .fold(0.0, f64::max);
        for a in (1..=4).filter(|&a| a != id) {
            let of = |e: &&skein_sim::sink::EventRecord| e.agent == a && e.t > lost_at;
            let kept = sink
                .events
                .iter()
                .filter(of)
                .filter(|e| {
                    matches!(&e.event, EventKind::Agent(AgentEvent::CycleDecision { decision: Commit::Keep, .. }))
                })
                .count();
            assert!(kept >= 20, "agent {a} after {id} crashed at {at} s: {kept} commits in formation");
            let seeks = sink
                .events
                .iter()
                .filter(of)
                .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::GoalSeekingStarted { .. })))
                .count();
            assert!(seeks <= 1, "agent {a} after {id} crashed at {at} s: goal seeking {seeks} times");
        }
        // The three finish in formation: at the end each is at its slot (the crashed vehicle
        // is not counted).
        assert!(s.final_formation_error < 0.05, "agent {id} at {at} s: {}", s.final_formation_error);
        // events.jsonl has one `agent` key per line (the lost member is `member`).
        for e in &sink.events {
            let line = serde_json::to_string(e).unwrap();
            let v: serde_json::Value = serde_json::from_str(&line).unwrap();
            assert_eq!(serde_json::to_string(&v).unwrap().len(), line.len(), "a key twice: {line}");
        }
    }
}

/// Crash sweep (issue 18): agent 1 crashed at 4–7 s of the paper, when it was about to lead
/// the line into the corridor, and its vehicle stopped 0.34 m before the entry. The goal-seeking
/// routes did not know the stopped vehicle (it is not an obstacle on the shared map) and led
/// agent 2 to its narrow side, between it and the wall's corner, where it detoured until the
/// end: 1 of 4 targets. The routes now go around the vehicles known to fly no plan.
#[test]
fn regression_a_vehicle_stopped_at_the_corridor_entry_held_a_team_mate_beside_it_to_the_end() {
    for at in [4.0, 5.0] {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id: 1, at, kind: AgentFaultKind::Crash, restart_after: None });
        let (s, _) = run(&sc);
        assert_safe(&s);
        assert_eq!(s.targets_reached, 4, "agent 1 at {at} s: {:?}", s.formation_timeline);
        assert_eq!(s.live_followers, 3);
    }
}

/// Run 62 of `skein faults scenarios/forest16.toml --runs 100 --seed 2026` (30 % loss, no
/// delay): agents 4, 11 and 16 planned their corridors against plans of each other that were
/// epochs old (lost path messages), so each cut a different plane and three new plans met in
/// one gap between pillars (closest pair 0.042 m, 2r = 0.2 m). An agent without the latest plan
/// of one within reach now keeps its own plan. (Since the leader follows a route on the shared
/// map, that loss seed no longer brings lost path messages near each other; this one does.)
#[test]
fn regression_corridor_planes_cut_from_stale_plans_ran_three_agents_together() {
    let mut sc = scenario("forest16.toml");
    sc.faults = Faults { loss: 0.3, seed: Some(8_360_781_595_457_800_699), ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_eq!(s.agent_collisions, 0, "was 3 contacts at 0.042 m: min pair {}", s.min_pair_distance);
    assert_safe(&s);
    let kept = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::PlanKept { .. })));
    let stale = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::PathStale { .. })));
    assert!(kept > 0 && stale >= kept, "the rule must have fired: {kept} plans kept, {stale} stale paths");
}

/// Run 86 of `skein faults scenarios/paper-100ms.toml --runs 100 --seed 2026 --delay 0.1` (30 %
/// loss): agent 2 held the commit at which the others started the switch to the line and stayed
/// in the square, stopped at its slot. When a formation-flying agent's readiness was taken for a
/// switch's, the others completed the line on it (agent 2 was in its T_i, of the square's slot),
/// and the team split for good: 4 contacts, closest pair 0.002 m. A formation-flying agent's
/// plan now counts for a switch only when it starts at rest at that switch's c (the agent
/// completed this very switch).
#[test]
fn regression_a_switch_completed_on_the_readiness_of_an_agent_that_never_joined_it() {
    let mut sc = scenario("paper-100ms.toml");
    sc.faults = Faults { loss: 0.3, delay: 0.1, seed: Some(8_532_638_653_883_634_364), ..Faults::default() };
    let (s, _) = run(&sc);
    assert_eq!(s.agent_collisions, 0, "was 4 contacts at 0.002 m: min pair {}", s.min_pair_distance);
    assert_safe(&s);
}

/// Issue 18, item 1: the agents measure how old their neighbours' reports are on arrival and
/// say when the link is slower than the cycle is timed for (the paper's cycle waits one step
/// per round: 20 ms of delay holds every commit), and stay silent on a link the scenario is
/// timed for (paper-100ms at 100 ms).
#[test]
fn agents_report_a_link_slower_than_the_timing_and_only_then() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { delay: 0.02, ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert_eq!(s.slow_links, 8, "each agent, each of its two neighbours, once");
    let p95: Vec<f64> = sink
        .events
        .iter()
        .filter_map(|e| match &e.event {
            EventKind::Agent(AgentEvent::LinkSlow { p95, budget, .. }) => Some(*p95 - *budget),
            _ => None,
        })
        .collect();
    assert!(p95.iter().all(|d| (d - 0.02).abs() < 1e-9), "measured: the delay beyond the budget, {p95:?}");
    let mut sc = scenario("paper-100ms.toml");
    sc.faults = Faults { delay: 0.1, ..Faults::default() };
    let (s, _) = run(&sc);
    assert_eq!(s.slow_links, 0);
    assert!(s.success, "{:?}", s.formation_timeline);
}

/// Regression, issue 18 item 4: an agent silent for good (its radio does not send, its computer
/// runs) is counted lost by the others, who fly around the stop they predict for it; it went on
/// flying the formation, or goal seeking, into that space (paper, agent 1 silent from 2 s: 3
/// contacts, closest 0.032 m; agent 2 from 6 s: 0.004 m; in all 8 of 24 instants from 2 to 22 s
/// had contacts). Unmentioned by the others for as long as they take to count it lost, it now
/// stops and hovers, and waits to be heard again.
#[test]
fn regression_an_agent_silent_for_good_flew_into_the_stop_the_others_predicted_for_it() {
    for (id, at) in [(1, 2.0), (2, 6.0)] {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id, at, kind: AgentFaultKind::Silent, restart_after: None });
        let (s, sink) = run(&sc);
        assert_eq!(s.agent_collisions, 0, "agent {id} silent from {at} s: min pair {}", s.min_pair_distance);
        assert_safe(&s);
        let unheard: Vec<u32> = sink
            .events
            .iter()
            .filter(|e| matches!(e.event, EventKind::Agent(AgentEvent::Unheard { .. })))
            .map(|e| e.agent)
            .collect();
        assert_eq!(unheard, vec![id], "agent {id} silent from {at} s");
        let last = sink.samples.iter().rev().find(|r| r.agent == id).unwrap();
        assert!(last.state.v.norm() < 1e-3, "it hovers: {:?}", last.state.v);
    }
}

/// Regression, issue 18 (the silent sweep): an agent whose messages do not get through still
/// hears the others, and merged their proposals into an agreement that looked complete to it:
/// agent 4, silent from 10 s, decided to goal-seek while the others held, and grazed agent 3
/// later (0.180 m, 2r = 0.2 m); agent 3 from 22 s likewise (0.188 m). An agent the others do not
/// mention for a cycle now makes no decision and does not fall back: it holds, and hovers once
/// it knows it is unheard.
#[test]
fn regression_a_silent_agent_decided_on_a_merge_that_only_looked_complete() {
    for (id, at) in [(4, 10.0), (3, 22.0)] {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id, at, kind: AgentFaultKind::Silent, restart_after: None });
        let (s, sink) = run(&sc);
        assert_eq!(s.agent_collisions, 0, "agent {id} silent from {at} s: min pair {}", s.min_pair_distance);
        assert_safe(&s);
        let decided = sink.events.iter().any(|e| {
            e.agent == id
                && e.t > at + 0.3
                && matches!(
                    &e.event,
                    EventKind::Agent(AgentEvent::CycleDecision { decision, .. })
                        if !matches!(decision, skein_core::cycle::Commit::Hold | skein_core::cycle::Commit::Wait)
                )
        });
        assert!(!decided, "agent {id} decided while nobody heard it");
    }
}

/// Regression (issue 18: the paper at 300 ms of delay and 10 % loss, 3 of 4 targets in the 30 s).
/// Goal seeking aimed at the route's next corner, which in the narrow band beside the
/// corridor's wall lies a few centimetres ahead (the route turns to the corridor's middle
/// there); every plan ends at rest at its aim, and with paths standing for three epochs on this
/// link each vehicle stopped there until its next plan: 0.1–0.5 m/s, 11.9 s for the corridor's
/// leg. The guide point now lies as far along the route as the vehicle can see (4.7 s).
#[test]
fn regression_at_300_ms_every_vehicle_braked_to_a_corner_just_ahead_in_the_corridor() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { loss: 0.1, delay: 0.3, ..Faults::default() };
    let (s, _) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "every target, as the team: {:?}", s.targets);
    assert!(s.time_to_goal.is_some_and(|t| t < 28.0), "{:?}", s.time_to_goal);
}

/// Regression (issue 18: the 16-agent forest at 300 ms of delay and 10 % loss, 0 of 2 targets
/// in 46 s). Agents in the middle of the graph measured a plan period of 3 epochs, those at its
/// edges 4 (their plans cross one more hop); at every planning epoch of one the other's newest
/// plan was missing, and 335 plans were kept. Own paths now stand for the largest pace heard
/// (docs/cycle.md, "Plan at the link's pace").
#[test]
fn regression_at_300_ms_agents_planning_at_different_periods_kept_their_plans() {
    let mut sc = scenario("forest16.toml");
    sc.faults = Faults { loss: 0.1, delay: 0.3, ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "both targets, as the team: {:?}", s.targets);
    let kept = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::PlanKept { .. })));
    assert!(kept < 120, "{kept} plans kept (335 before)");
    // The period each agent flies last (the middle ones start at 3, before they hear a pace).
    let mut last = std::collections::BTreeMap::new();
    for e in &sink.events {
        if let EventKind::Agent(AgentEvent::PlanPeriod { period, .. }) = &e.event {
            last.insert(e.agent, *period);
        }
    }
    let periods: Vec<u64> = last.values().copied().collect();
    assert!(periods.len() == 16 && periods.iter().all(|&d| d == periods[0] && d > 1), "one period: {last:?}");
}

/// Run 87 of `skein faults scenarios/paper.toml --runs 100 --seed 2026` at 10 % loss and 300 ms
/// (one of 18 such runs of 300 at 300 ms, no target in 30 s): at 0.87 s agent 3 took itself for unheard
/// (the first floods, two hops of 300 ms, had not come round), braked and hovered; a hovering
/// agent rejoined only on a complete agreement, of which a link this slow has none, so it
/// hovered to the end, and the others, without its plans, kept theirs. A hovering agent that
/// the team mentions again now joins the phase the others fly, as a formation agent does.
#[test]
fn regression_an_agent_that_took_itself_for_unheard_at_the_start_hovered_to_the_end() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { loss: 0.1, delay: 0.3, seed: Some(15_586_945_200_575_621_461), ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let unheard = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::Unheard { .. })));
    let joined = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::SwitchJoined { .. })));
    assert!(unheard >= 1 && joined >= 1, "the case: {unheard} unheard, {joined} joined");
    assert!(s.success, "every target, as the team: {:?}", s.targets);
}

/// Run 56 of `skein faults scenarios/paper.toml --runs 100 --seed 2026` at 30 % loss and no
/// delay (1 of 4 targets): at the line → square switch the first plans of agents 1 and 4 failed
/// (their measured starts violated a plane cut from the predictions), so each flew the
/// prediction restarted from where it was — a path it cannot send, not being on the plan grid —
/// and each took the other's prediction for a missing plan and kept its own: the pair stood for
/// 20 s. A prediction its agent is known to follow (the flood says it did not plan) now stands
/// while it lasts, and the two plan against each other's.
#[test]
fn regression_two_agents_whose_first_switching_plans_failed_kept_their_plans_for_good() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { loss: 0.3, seed: Some(13_786_733_399_825_925_292), ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let failed = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::PathPlanFailed { .. })));
    assert!(failed >= 2, "the case: first plans failed ({failed})");
    let kept = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::PlanKept { .. })));
    assert!(kept < 20, "{kept} plans kept (154 before)");
    assert!(s.success, "every target, as the team: {:?}", s.targets);
}

/// Run 1 of `skein faults scenarios/paper.toml --runs 100 --seed 2026` at 30 % loss and 100 ms
/// (2 of 4 targets): agent 2 missed the note of the goal-seeking phase the others started at
/// 4.8 s and started the same phase, to the same target, at 5.05 s. When all four had flown it,
/// the three took agent 2's later note for a new phase and flew it again; agent 3 never
/// completed it and the team split. A note that announces the phase an agent flew last (same
/// template, same point, same kind) is that phase, whenever it started.
#[test]
fn regression_agents_flew_a_completed_phase_again_under_a_late_starters_note() {
    let mut sc = scenario("paper.toml");
    sc.faults = Faults { loss: 0.3, delay: 0.1, seed: Some(18_340_610_677_787_035_067), ..Faults::default() };
    let (s, sink) = run(&sc);
    assert_safe(&s);
    let started = |e: &EventKind| matches!(e, EventKind::Agent(AgentEvent::GoalSeekingStarted { .. }));
    let first: Vec<f64> =
        sink.events.iter().filter(|e| started(&e.event) && e.t > 4.0 && e.t < 6.0).map(|e| e.t).collect();
    assert!(first.iter().any(|&t| t < 5.0) && first.iter().any(|&t| t > 5.0), "the case: one late starter {first:?}");
    let joined = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::SwitchJoined { .. })));
    assert_eq!(joined, 0, "a phase flown already was joined again");
    assert!(s.success, "every target, as the team: {:?}", s.targets);
}

/// The crash sweep, agents 1 and 2 at 17 s (3 of 4 targets): the crashed vehicle came to rest
/// 0.08 m from a team mate's goal-seeking goal at the third target. The team mate stopped
/// 0.22 m from it, 0.15 m short of its goal, for the rest of the run; the phase never ended and
/// the last target was never given. A goal near where a vehicle known to be down rests is
/// blocked like a goal in a pillar: the placement moves (agent/arrival.rs).
#[test]
fn regression_a_vehicle_down_on_a_team_mates_goal_kept_the_phase_open_for_good() {
    for id in [1, 2] {
        let mut sc = scenario("paper.toml");
        sc.faults.agents.push(AgentFault { id, at: 17.0, kind: AgentFaultKind::Crash, restart_after: None });
        let (s, sink) = run(&sc);
        assert_safe(&s);
        assert!(s.success, "agent {id} down at 17 s: every target with the others: {:?}", s.targets);
        // Here the square's placement gives way to the line's around the same point.
        let moved = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::GoalMoved { .. })));
        assert!(moved >= 3, "agent {id}: the three live agents' goals moved ({moved} events)");
    }
}

/// The crash sweep, agent 4 at 8 s (1 of 4 targets): it went down in the paper's corridor, and
/// the agent behind it routed through the 0.13 m between the stopped vehicle and the wall — the
/// route grid took the vehicle's footprint ungrown, and a way around the whole corridor was
/// "too long" — where no region could hold it, and stood there for 21 s. The routes now keep
/// out of the box the regions keep out of, grown like the map's obstacles, and go around
/// whenever there is a way.
#[test]
fn regression_a_route_beside_a_vehicle_down_in_the_corridor_ran_through_a_gap_no_region_held() {
    let mut sc = scenario("paper.toml");
    sc.faults.agents.push(AgentFault { id: 4, at: 8.0, kind: AgentFaultKind::Crash, restart_after: None });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "every target with the others: {:?}", s.targets);
    let detours = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::DeadlockDetour { .. })));
    assert!(detours <= 1, "{detours} deadlock detours (5 before)");
}

/// A crash sweep of forest16 (agents 2, 5, …, 16 at 3, 6, …, 18 s), agent 14 at 3 s: it went
/// down while goal seeking with agent 13 0.7 m behind it and faster, and 13 flew on on the plan
/// it had made against 14's, into 14's braking vehicle (0.166 m; the others count a member lost
/// after 0.75 s of silence, the formation's silence alarm did not apply). Now an agent flying
/// its own plan checks it against the predicted stop of a neighbour silent for 100 ms and
/// brakes when the two meet (agent/stop_ahead.rs).
#[test]
fn regression_an_agent_goal_seeking_behind_one_that_crashed_ran_into_its_braking_vehicle() {
    let mut sc = scenario("forest16.toml");
    sc.duration = 8.0;
    sc.faults.agents.push(AgentFault { id: 14, at: 3.0, kind: AgentFaultKind::Crash, restart_after: None });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.braked_for_stops >= 1, "the safety net fired and is counted");
    let braked: Vec<(u32, u32)> = sink
        .events
        .iter()
        .filter_map(|e| match e.event {
            EventKind::Agent(AgentEvent::BrakedForStop { other, .. }) => Some((e.agent, other.0)),
            _ => None,
        })
        .collect();
    assert!(braked.contains(&(13, 14)), "agent 13 braked for 14's stop: {braked:?}");
    assert_eq!(braked.len() as u64, s.braked_for_stops);
}

/// The crash sweep, agent 4 at 1 s, once the vehicles see each other (`vehicle.sees_team`): its
/// stop box shrank to where it really stopped, and agent 1's goal, 0.245 m from it, was beyond
/// the 2r + margin that blocked goals but inside what the regions keep out of (the box grown by
/// their inflation): agent 1 stood 1 cm short of it to the end (1 of 4 targets). Goals near a
/// down vehicle are now blocked and cleared by the same box the regions and routes use.
#[test]
fn regression_a_goal_beside_a_down_vehicle_that_no_region_could_hold_kept_the_phase_open() {
    let mut sc = scenario("paper.toml");
    assert!(sc.sees_team, "the default");
    sc.faults.agents.push(AgentFault { id: 4, at: 1.0, kind: AgentFaultKind::Crash, restart_after: None });
    let (s, sink) = run(&sc);
    assert_safe(&s);
    assert!(s.success, "every target with the others: {:?}", s.targets);
    let moved = count(&sink, |e| matches!(e, EventKind::Agent(AgentEvent::GoalMoved { .. })));
    assert!(moved >= 3, "the live agents' goals moved off the stopped vehicle ({moved} events)");
}

/// Without `vehicle.sees_team` the views carry no vehicles and a down neighbour is predicted
/// from its last report alone; with it, from where it is seen. Both are safe; the predictions
/// differ (the crashed vehicle's stop box), so the runs do.
#[test]
fn the_team_is_seen_unless_the_scenario_says_otherwise_and_both_are_safe() {
    let mut seen = scenario("paper.toml");
    seen.duration = 14.0;
    seen.faults.agents.push(AgentFault { id: 3, at: 8.0, kind: AgentFaultKind::Crash, restart_after: None });
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace("[vehicle]\n", "[vehicle]\nsees_team = false\n");
    let mut blind = Scenario::from_toml_str(&text, &path).unwrap();
    assert!(!blind.sees_team);
    blind.duration = seen.duration;
    blind.faults = seen.faults.clone();
    let (a, sa) = run(&seen);
    let (b, sb) = run(&blind);
    assert_safe(&a);
    assert_safe(&b);
    assert_ne!(sa.samples, sb.samples, "the sightings change the predicted stop, hence the flight");
}
