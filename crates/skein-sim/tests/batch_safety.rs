//! Fifty seeded random scenarios (forests at three densities and corridors of random width and
//! direction, 4–8 agents here — up to 16 in `skein batch` — random template sets) through the full framework: no agent–agent
//! or agent–obstacle contact, no limit violation (continuous-time checks), one decision per
//! cycle for the whole team. Success (every target reached) is measured and printed, not
//! required: a random forest may have no way through for a formation or for a goal.

use skein_sim::batch::{report, report_markdown, run_batch, CaseOptions, Family, Method};

#[test]
fn fifty_seeded_random_runs_have_no_collision_and_no_limit_violation() {
    let methods = [Method::Framework];
    let options = CaseOptions { max_agents: Some(8), ..Default::default() };
    let rows = run_batch(Family::Mixed, 50, 2026, &methods, &options, true, &[], |_| {}).unwrap();
    assert_eq!(rows.len(), 50);
    let r = &report(&rows, &methods)[0];
    println!("{}", report_markdown(Family::Mixed, 50, 2026, &report(&rows, &methods)));
    for row in &rows {
        assert_eq!(row.agent_collisions + row.obstacle_contacts, 0, "case {}: {row:?}", row.index);
        assert_eq!(row.limit_violations, 0, "case {}: {row:?}", row.index);
        assert_eq!(row.decision_mismatches, 0, "case {}", row.index);
        assert_eq!(row.messages_dropped, 0, "case {}: the agents refused a teammate's message", row.index);
        assert!(row.max_ratio <= 1.0 + 1e-9, "case {}: {}", row.index, row.max_ratio);
        assert!(row.min_pair_distance >= 0.2, "case {}", row.index);
    }
    assert!(r.success_rate > 0.3, "success rate {}", r.success_rate);
}

/// The dead ends, doorways and rooms: safe in every case (arrival is measured, not required:
/// these are the families a local planner is known to fail in).
#[test]
fn traps_doorways_and_rooms_are_flown_without_contact_or_violation() {
    let methods = [Method::Framework];
    let options = CaseOptions { max_agents: Some(6), ..Default::default() };
    for family in [Family::Trap, Family::Doorway, Family::Rooms] {
        let rows = run_batch(family, 4, 2026, &methods, &options, true, &[], |_| {}).unwrap();
        println!("{}", report_markdown(family, 4, 2026, &report(&rows, &methods)));
        for row in &rows {
            assert_eq!(row.agent_collisions + row.obstacle_contacts, 0, "{family:?} case {}: {row:?}", row.index);
            assert_eq!(row.limit_violations, 0, "{family:?} case {}: {row:?}", row.index);
            assert_eq!(row.decision_mismatches, 0, "{family:?} case {}", row.index);
            assert_eq!(row.messages_dropped, 0, "{family:?} case {}", row.index);
            assert!(!row.success || row.targets_reached == row.targets_total, "{family:?} case {}", row.index);
        }
    }
}

/// Regression: in case 88 of the mixed family at seed 2026, an agent whose first goal-seeking
/// plan failed braked off the path its neighbours had planned their corridors against, and two
/// agents touched (0.19994 m for 2r = 0.2 m). It now keeps to the predicted path.
#[test]
fn regression_failed_first_plan_braked_off_the_predicted_path() {
    let case = skein_sim::batch::generate(Family::Mixed, 2026, 88, Method::Framework, 16);
    let row = skein_sim::batch::run_case(&case, Method::Framework, true).unwrap();
    assert_eq!(row.agent_collisions + row.obstacle_contacts, 0, "{row:?}");
    assert_eq!(row.limit_violations, 0, "{row:?}");
}
