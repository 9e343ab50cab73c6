//! The receding-horizon cycle end to end on the paper's experiment (Sect. 5): the timeline
//! square → line → square with the last target reached, no collision, every limit respected
//! (continuous-time checks), and one decision for the whole team in every cycle — also when
//! the agents see different amounts of the world.

use std::path::Path;

use skein_core::agent::AgentEvent;
use skein_sim::sink::{EventKind, MemorySink};
use skein_sim::{RunSummary, Scenario};

fn paper_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")).unwrap()
}

fn run(text: &str) -> (RunSummary, MemorySink) {
    let sc = Scenario::from_toml_str(text, Path::new("paper.toml")).unwrap();
    let mut sink = MemorySink::default();
    let s = skein_sim::run(&sc, &mut sink, |_, _| {});
    (s, sink)
}

fn assert_paper_shape(s: &RunSummary) {
    let names: Vec<&str> = s.formation_timeline.iter().map(|e| e.formation.as_str()).collect();
    assert_eq!(names, ["square", "line", "square"], "timeline {:?}", s.formation_timeline);
    assert_eq!(s.switches.len(), 2, "{:?}", s.switches);
    assert!(s.switches.iter().all(|w| w.t_end.is_some_and(|e| e > w.t_start)), "{:?}", s.switches);
    // Paper: square → line at 2.5 s, back at 9.25 s; ours must be before and after the corridor.
    assert!((1.5..4.0).contains(&s.switches[0].t_start), "{:?}", s.switches[0]);
    assert!(s.switches[1].t_start > s.switches[0].t_end.unwrap(), "{:?}", s.switches);
    assert_eq!(s.targets_reached, 4);
    assert_eq!(s.collisions, 0);
    assert_eq!(s.limit_violations, 0);
    assert!(s.min_pair_distance > s.collision_distance);
    assert!(s.min_obstacle_clearance.unwrap() > 0.0);
    assert!(s.max_speed_ratio <= 1.0 && s.max_accel_ratio <= 1.0 && s.max_jerk_ratio <= 1.0 + 1e-12);
    assert_eq!(s.decision_mismatches, 0);
    assert_eq!(s.path_plan_failures, 0);
}

#[test]
fn paper_scenario_square_line_square_safely_to_the_last_target() {
    let (s, sink) = run(&paper_text());
    assert_paper_shape(&s);
    // The line passes the corridor: some agent is between the walls (2.2 ≤ x ≤ 3.8) while the
    // team flies the line with the consensus law.
    let line_at = (s.switches[0].t_end.unwrap(), s.switches[1].t_start);
    let in_corridor = sink
        .samples
        .iter()
        .filter(|r| r.agent > 0 && r.t > line_at.0 && r.t < line_at.1)
        .any(|r| (2.2..=3.8).contains(&r.state.p.x) && r.mode == Some(skein_core::Mode::Consensus));
    assert!(in_corridor, "no agent flew through the corridor in line");
    // Every cycle's decision is the same at every agent (checked per epoch, not only counted).
    let mut by_epoch = std::collections::BTreeMap::<u64, Vec<(skein_core::cycle::Commit, String)>>::new();
    for e in &sink.events {
        if let EventKind::Agent(AgentEvent::CycleDecision { epoch, decision, formation, .. }) = &e.event {
            by_epoch.entry(*epoch).or_default().push((*decision, formation.clone()));
        }
    }
    assert!(by_epoch.len() > 100);
    for (epoch, d) in &by_epoch {
        assert_eq!(d.len(), 4, "epoch {epoch}");
        assert!(d.iter().all(|x| x == &d[0]), "epoch {epoch}: {d:?}");
    }
}

/// Agents with different fields of view see different obstacles and grow different regions;
/// the team still takes one decision per cycle and flies the same timeline safely.
#[test]
fn agents_with_different_fields_of_view_still_decide_as_one() {
    let mut text = paper_text();
    for (k, fov) in ["3.0", "3.5", "3.2", "3.8"].iter().enumerate() {
        let id = format!("id = {}\n", k + 1);
        text = text.replacen(&id, &format!("{id}field_of_view = {fov}\n"), 1);
    }
    // Time for one more switch than the nominal run.
    text = text.replacen("duration = 30.0", "duration = 40.0", 1);
    let (s, _) = run(&text);
    // The views differ, so the regions and the timeline may too (a corner agent that sees less
    // can hold the square back on the last leg); what must hold is one decision per cycle,
    // safety, the line before the corridor, and the mission.
    assert_eq!(s.decision_mismatches, 0);
    assert_eq!(s.collisions, 0);
    assert_eq!(s.limit_violations, 0);
    assert_eq!(s.path_plan_failures, 0);
    assert_eq!(s.formation_timeline[1].formation, "line");
    assert!((1.5..4.0).contains(&s.switches[0].t_start), "{:?}", s.switches);
    assert_eq!(s.targets_reached, 4);
}

/// With the optional slot assignment (Hungarian at every switch) the paper's timeline holds.
#[test]
fn slot_assignment_keeps_the_paper_timeline() {
    let text = paper_text().replacen("assign_slots = false", "assign_slots = true", 1);
    let (s, _) = run(&text);
    assert_paper_shape(&s);
}

/// Position-time (4-D) regions: the same cycle, planned against regions with a time axis —
/// safe, one decision per cycle, square → line before the corridor.
#[test]
fn position_time_regions_fly_the_cycle_safely() {
    let text = paper_text().replacen("space = \"space\"", "space = \"position_time\"", 1);
    let (s, _) = run(&text);
    assert_eq!(s.collisions, 0);
    assert_eq!(s.limit_violations, 0);
    assert_eq!(s.decision_mismatches, 0);
    assert_eq!(s.path_plan_failures, 0);
    assert_eq!(s.formation_timeline[1].formation, "line");
    assert!((1.5..4.0).contains(&s.switches[0].t_start));
    assert!(s.targets_reached >= 2);
}
