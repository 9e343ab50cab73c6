//! Getting there (issue 16): the team's arrival, and what the route adds to the paper's cycle on
//! the cases a local planner is known to fail — U- and L-shaped dead ends, doorways narrower than
//! every template, rooms. Both methods fly the same generated cases; safety is required of both,
//! arrival is compared.

use skein_sim::batch::{generate_with, run_case, CaseOptions, Family, Method};

fn fly(family: Family, index: usize, method: Method) -> skein_sim::batch::BatchRow {
    let options = CaseOptions { agents: Some(4), ..Default::default() };
    let case = generate_with(family, 2026, index, method, &options);
    let row = run_case(&case, method, true).unwrap();
    assert_eq!(row.agent_collisions + row.obstacle_contacts, 0, "{family:?} {index} {method:?}: {row:?}");
    assert_eq!(row.limit_violations, 0, "{family:?} {index} {method:?}: {row:?}");
    assert_eq!(row.decision_mismatches, 0, "{family:?} {index} {method:?}");
    assert!(!row.success || row.targets_reached == row.targets_total);
    row
}

/// Regression: in a U-shaped trap the goal-seeking agents flew straight at their goals and
/// stayed pressed against the back wall; through a doorway narrower than every template they
/// slid along the wall. With their routes they go around and through.
#[test]
fn routes_get_the_team_out_of_traps_and_through_doors_where_the_paper_cycle_stays() {
    let mut framework = 0;
    let mut paper = 0;
    for family in [Family::Trap, Family::Doorway, Family::Rooms] {
        for index in 0..2 {
            let f = fly(family, index, Method::Framework);
            let p = fly(family, index, Method::Paper);
            println!(
                "{family:?} {index}: framework {} ({}/{} targets), paper {} ({}/{})",
                f.success, f.targets_reached, f.targets_total, p.success, p.targets_reached, p.targets_total
            );
            framework += usize::from(f.success);
            paper += usize::from(p.success);
        }
    }
    assert!(framework >= 5, "the route gets the team there in at least 5 of 6 cases, got {framework}");
    assert!(framework > paper, "framework {framework} vs paper {paper}");
}
