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

/// Four vehicles in a square flying from x = 1.5 m to `target` in a 14 m × 6 m world with a
/// 3 m field of view; `planner` and `obstacles` are TOML appended to the scenario.
fn square_to(name: &str, target: [f64; 2], duration: f64, planner: &str, obstacles: &str) -> skein_sim::Scenario {
    let toml = square_toml(name, target, duration, planner, obstacles);
    skein_sim::Scenario::from_toml_str(&toml, std::path::Path::new("square.toml")).unwrap()
}

/// The scenario text of [`square_to`].
fn square_toml(name: &str, target: [f64; 2], duration: f64, planner: &str, obstacles: &str) -> String {
    format!(
        r#"
name = "{name}"
[vehicle]
radius = 0.1
v_max = 2.0
a_max = 3.0
j_max = 5.0
field_of_view = 3.0
[leader]
start = [1.5, 3.0, 1.0]
v_max = 1.0
a_max = 2.0
j_max = 4.0
[[agents]]
id = 1
position = [1.9, 3.4, 1.0]
[[agents]]
id = 2
position = [1.1, 3.4, 1.0]
[[agents]]
id = 3
position = [1.1, 2.6, 1.0]
[[agents]]
id = 4
position = [1.9, 2.6, 1.0]
[graph]
edges = [[1, 2], [2, 3], [3, 4], [4, 1]]
leader_links = [1, 2, 3, 4]
[[formations]]
name = "square"
priority = 1
offsets = [[0.4, 0.4, 0.0], [-0.4, 0.4, 0.0], [-0.4, -0.4, 0.0], [0.4, -0.4, 0.0]]
[targets]
points = [[{x}, {y}, 1.0]]
reach_radius = 0.15
[control]
epsilon = 0.1
mu = 2.0
formation = "square"
[timing]
control_rate = 200.0
planner_rate = 4.0
prediction_rate = 2.0
dt1 = 0.05
dt2 = 0.2
dt3 = 2.0
[simulation]
dt = 0.005
duration = {duration}
seed = 1
record_rate = 10.0
[world]
min = [0.0, 0.0, 0.0]
max = [14.0, 6.0, 2.5]
[regions]
space = "space"
seed_ahead = true
[planner]
leader = "mpc"
steps = 20
{planner}
{obstacles}
"#,
        x = target[0],
        y = target[1],
    )
}

/// Issue 16, item 5: a wall with a door no template fits, the target far beyond it. The team
/// goal-seeks through the door on its routes, but goal seeking ends in the square at a stage
/// past the door (found on the leader's route), and the square flies on in formation to the
/// target — not goal seeking all the way to it.
#[test]
fn after_a_door_no_template_fits_the_team_reforms_and_flies_on_in_formation() {
    let door = r#"
# A wall at x = 5 with a 0.6 m door at y = 3.
[[obstacles]]
kind = "box"
min = [4.8, 0.0, 0.0]
max = [5.2, 2.7, 2.5]
[[obstacles]]
kind = "box"
min = [4.8, 3.3, 0.0]
max = [5.2, 6.0, 2.5]
"#;
    let sc = square_to("door-then-open", [12.0, 3.0], 70.0, "reform_after_bottleneck = true", door);
    let mut sink = skein_sim::MemorySink::default();
    let s = skein_sim::run(&sc, &mut sink, |_, _| {});
    assert_eq!(s.agent_collisions + s.obstacle_contacts + s.limit_violations, 0, "{s:?}");
    assert!(s.success, "the team reached the target: {:?}", s.targets);
    // Goal seeking ended in the square, and after it the team flew in formation for a while
    // before it reached the target.
    let staged = sink
        .events
        .iter()
        .filter(|e| {
            matches!(e.event, skein_sim::sink::EventKind::Agent(skein_core::AgentEvent::GoalSeekingStaged { .. }))
        })
        .count();
    assert_eq!(staged, 4, "every agent re-aimed its goal seeking at the stage once");
    let gs = s.switches.iter().find(|w| w.to == "goal_seeking").expect("goal seeking through the door");
    let reformed = gs.t_end.expect("goal seeking ended");
    let arrived = s.time_to_goal.expect("arrival");
    // Goal seeking ended (every agent at its slot in the square) well before the team was at
    // the target: the rest of the way was formation flight. Without the stage it ends only
    // at the target, after the team's arrival.
    assert!(arrived - reformed > 3.0, "re-formed at {reformed} s, arrived at {arrived} s");
}

/// Regression: a pillar on a slot of the square around the target (the target itself free). The
/// agent of that slot could never reach it, so goal seeking and the run never ended: 7 of the 9
/// failures of `skein batch mixed --runs 200 --seed 2026` (forests). Now the team agrees on the
/// nearest placement whose every goal is clear, flies there, and says by how much it moved.
#[test]
fn regression_a_pillar_on_a_slot_at_the_target_kept_the_team_goal_seeking_to_the_end() {
    let pillar = r#"
[[obstacles]]
kind = "box"
min = [8.2, 3.2, 0.0]
max = [8.7, 3.7, 2.5]
"#;
    let sc = square_to("pillar-on-a-slot", [8.0, 3.0], 30.0, "", pillar);
    let mut sink = skein_sim::MemorySink::default();
    let s = skein_sim::run(&sc, &mut sink, |_, _| {});
    assert_eq!(s.agent_collisions + s.obstacle_contacts + s.limit_violations, 0, "{s:?}");
    assert!(s.success, "the team reached the target: {:?}", s.targets);
    let moved: Vec<&skein_core::AgentEvent> = sink
        .events
        .iter()
        .filter_map(|e| match &e.event {
            skein_sim::sink::EventKind::Agent(a @ skein_core::AgentEvent::GoalMoved { .. }) => Some(a),
            _ => None,
        })
        .collect();
    assert_eq!(moved.len(), 4, "every agent re-aimed at the moved placement once: {moved:?}");
    let shift = s.targets[0].team.goal_moved.expect("the summary says the placement moved");
    assert!(shift > 0.0 && shift <= skein_core::agent::ARRIVAL_REACH, "moved by {shift} m");
    // Goal seeking ended: every agent was in its set T_i.
    let gs = s.switches.iter().find(|w| w.to == "goal_seeking").expect("goal seeking at the target");
    assert!(gs.t_end.is_some(), "goal seeking ended");
}

/// Regression: a 4-agent forest (`skein batch mixed --seed 2026`, case 36) flipped grid → column
/// → grid for the whole run and reached no target: the grid fit again in the region the
/// column's agents saw at rest, and not in the one its own agents saw, and c moved 7 cm. A
/// template given up before a passage is now taken back only once the passage is behind.
#[test]
fn regression_grid_and_column_flipped_in_front_of_a_passage_for_the_whole_run() {
    let case = generate_with(Family::Mixed, 2026, 36, Method::Framework, &CaseOptions::default());
    let row = run_case(&case, Method::Framework, true).unwrap();
    assert_eq!(row.agent_collisions + row.obstacle_contacts + row.limit_violations, 0, "{row:?}");
    assert_eq!(row.agents, 4, "the case is the 4-agent forest");
    assert!(row.success, "{row:?}");
    assert!(row.switches <= 3, "no flipping: {} switches", row.switches);
}

/// Issue 16, item 5: with `planner.passage_order`, goal-seeking agents that jam at a door pass it
/// one at a time in the agreed order, the others waiting outside (`passage_wait`), and the team
/// gets through (a doorway case where the order engages).
#[test]
fn with_the_passage_order_a_jam_at_a_door_is_passed_one_at_a_time() {
    let case = generate_with(Family::Doorway, 2026, 5, Method::Framework, &CaseOptions::default());
    let toml = case.toml.replacen("[planner]\n", "[planner]\npassage_order = true\n", 1);
    assert_ne!(toml, case.toml, "the case has a [planner] table");
    let sc = skein_sim::Scenario::from_toml_str(&toml, std::path::Path::new("door.toml")).unwrap();
    let mut sink = skein_sim::MemorySink::default();
    let s = skein_sim::run(&sc, &mut sink, |_, _| {});
    assert_eq!(s.agent_collisions + s.obstacle_contacts + s.limit_violations, 0, "{s:?}");
    assert!(s.success, "the team got through: {:?}", s.targets);
    let waits = sink
        .events
        .iter()
        .filter(|e| matches!(e.event, skein_sim::sink::EventKind::Agent(skein_core::AgentEvent::PassageWait { .. })))
        .count();
    assert!(waits > 0, "somebody gave way at the door");
}

/// Regression: a team that does not start in its formation flew to its slots with the consensus
/// law, which avoids nothing: four agents each started across a wall (with a 0.6 m door) from
/// its slot flew through the wall and each other (4 obstacle contacts, 6 collisions). An agent
/// that starts off its slot now hovers and says so, and at the first decided commit the team
/// forms up by goal seeking (on routes, through the door both ways) to its target.
#[test]
fn regression_agents_started_across_a_wall_from_their_slots_flew_through_it() {
    let toml = r#"
name = "swap-through-a-door"
[vehicle]
radius = 0.1
v_max = 2.0
a_max = 3.0
j_max = 5.0
field_of_view = 3.0
[leader]
start = [5.0, 3.0, 1.0]
v_max = 1.0
a_max = 2.0
j_max = 4.0
[[agents]]
id = 1
position = [6.5, 2.5, 1.0]
[[agents]]
id = 2
position = [6.5, 3.5, 1.0]
[[agents]]
id = 3
position = [3.5, 2.5, 1.0]
[[agents]]
id = 4
position = [3.5, 3.5, 1.0]
[graph]
edges = [[1, 2], [2, 3], [3, 4], [4, 1]]
leader_links = [1, 2, 3, 4]
[[formations]]
name = "swap"
priority = 1
offsets = [[-1.5, -0.5, 0.0], [-1.5, 0.5, 0.0], [1.5, -0.5, 0.0], [1.5, 0.5, 0.0]]
[targets]
points = [[5.0, 3.0, 1.0]]
reach_radius = 0.15
[control]
epsilon = 0.1
mu = 2.0
formation = "swap"
[timing]
control_rate = 200.0
planner_rate = 4.0
prediction_rate = 2.0
dt1 = 0.05
dt2 = 0.2
dt3 = 2.0
[simulation]
dt = 0.005
duration = 14.0
seed = 1
record_rate = 10.0
[world]
min = [0.0, 0.0, 0.0]
max = [10.0, 6.0, 2.5]
[regions]
space = "space"
seed_ahead = true
[planner]
leader = "mpc"
steps = 20
[[obstacles]]
kind = "box"
min = [4.9, 0.0, 0.0]
max = [5.1, 2.7, 2.5]
[[obstacles]]
kind = "box"
min = [4.9, 3.3, 0.0]
max = [5.1, 6.0, 2.5]
"#;
    let sc = skein_sim::Scenario::from_toml_str(toml, std::path::Path::new("swap.toml")).unwrap();
    let mut sink = skein_sim::MemorySink::default();
    let s = skein_sim::run(&sc, &mut sink, |_, _| {});
    assert_eq!(s.agent_collisions + s.obstacle_contacts + s.limit_violations, 0, "{s:?}");
    let off: Vec<u32> = sink
        .events
        .iter()
        .filter(|e| matches!(e.event, skein_sim::sink::EventKind::Agent(skein_core::AgentEvent::OffSlotAtStart { .. })))
        .map(|e| e.agent)
        .collect();
    assert_eq!(off, vec![1, 2, 3, 4], "every agent off its slot said so");
    assert!(s.success, "the team formed up at the target: {:?}", s.targets);
    let gs = s.switches.first().expect("a goal-seeking phase");
    assert!(gs.to == "goal_seeking" && gs.t_start < 0.1 && gs.t_end.is_some(), "{gs:?}");
}

/// Regression (issue 16, item 5): in case 62 of the `large` batch (seed 2026, 32 agents among 32
/// pillars) agent 14's goal lay behind agent 13, already at its own: 14 pressed against 13,
/// 0.22 m apart and 1 m from its goal, and its deadlock detours brought it back there for 45 s.
/// With the give-way rule 14 gets the right of way and 13 waits beside its way.
#[test]
fn regression_an_agent_whose_goal_lay_behind_an_arrived_one_pressed_against_it_to_the_end() {
    let case = skein_sim::batch::generate_sized(Family::Large, 2026, 62, Method::Framework, 32, Some(32));
    let row = run_case(&case, Method::Framework, true).unwrap();
    assert_eq!(row.agent_collisions + row.obstacle_contacts + row.limit_violations, 0, "{row:?}");
    assert_eq!(row.decision_mismatches, 0);
    assert!(row.success, "every follower at its goal: {row:?}");
}
