//! The scenario parser on bad files, as a table: every case is an edit of a shipped scenario
//! that must fail with one line that names the file and the field, and says what is allowed.
//! (The CLI prints that line after `error: ` and exits 2; its own tests check a few cases.)

use std::path::Path;

use skein_sim::Scenario;

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The edit that replaces the first `a` by `b`.
fn rep(a: &'static str, b: &'static str) -> Box<dyn Fn(&str) -> String> {
    Box::new(move |s: &str| s.replacen(a, b, 1))
}

/// (name, edit of the base text, text the one-line error must contain)
type BadCase = (&'static str, Box<dyn Fn(&str) -> String>, &'static str);

fn bad_cases() -> Vec<BadCase> {
    vec![
        ("malformed", Box::new(|s: &str| s.replacen("[vehicle]", "[vehicle", 1)), ":7:"),
        ("empty", Box::new(|_: &str| String::new()), "missing field `name`"),
        ("unknown_field", rep("radius = 0.1 ", "radius = 0.1\nspeed = 3.0 "), "vehicle.speed: unknown field `speed`"),
        ("missing_field", rep("j_max = 5.0", ""), "vehicle: missing field `j_max`"),
        ("nan", rep("v_max = 2.0", "v_max = nan"), "vehicle.v_max: must be a finite number, got NaN"),
        ("inf", rep("mu = 2.0", "mu = inf"), "control.mu: must be a finite number, got inf"),
        ("inf_position", rep("position = [0.4, 0.4, 1.0]", "position = [0.4, -inf, 1.0]"), "agents[0].position[1]"),
        ("negative_limit", rep("a_max = 3.0", "a_max = -3.0"), "vehicle.a_max: must be > 0, got -3"),
        ("zero_radius", rep("radius = 0.1", "radius = 0.0"), "vehicle.radius: must be > 0"),
        (
            "leader_not_below",
            rep("v_max = 1.0", "v_max = 2.5"),
            "leader.v_max: the leader's limit must be below the followers'",
        ),
        ("leader_equal", rep("j_max = 4.0", "j_max = 5.0"), "leader.j_max"),
        ("duplicate_id", rep("id = 3", "id = 2"), "agents[2].id: duplicate agent id 2"),
        ("id_zero", rep("id = 1", "id = 0"), "agents[0].id: ids must be 1..=4"),
        (
            "offset_count",
            rep("[-0.4, -0.4, 0.0], [0.4, -0.4, 0.0]]", "[-0.4, -0.4, 0.0]]"),
            "formations[0].offsets: has 3 offsets but there are 4 agents",
        ),
        (
            "disconnected",
            rep(
                "edges = [[1, 2], [2, 3], [3, 4], [4, 1]]\nleader_links = [1, 2, 3, 4]",
                "edges = [[1, 2], [3, 4]]\nleader_links = [1]",
            ),
            "followers [3, 4] are not connected",
        ),
        (
            "unreachable",
            rep(
                "edges = [[1, 2], [2, 3], [3, 4], [4, 1]]\nleader_links = [1, 2, 3, 4]",
                "edges = [[1, 2], [2, 3]]\nleader_links = [1]",
            ),
            "followers [4] are not connected",
        ),
        ("no_leader_link", rep("leader_links = [1, 2, 3, 4]", "leader_links = []"), "graph.leader_links"),
        ("edge_unknown_agent", rep("[4, 1]]", "[4, 7]]"), "graph.edges"),
        ("mu_below_bound", rep("mu = 2.0", "mu = 0.1"), "control.mu: mu = 0.1 is below the smallest admissible value 1/(2*lambda_min(L)) = 0.5; use mu >= 0.5"),
        (
            "unknown_formation",
            rep("formation = \"square\"", "formation = \"circle\""),
            "control.formation: unknown formation \"circle\"",
        ),
        ("horizon", rep("dt3 = 2.0", "dt3 = 0.1"), "timing.dt3"),
        ("cycle", rep("dt1 = 0.05", "dt1 = 0.1"), "timing.dt2: one cycle is dt1 + dt2"),
        ("record_rate", rep("record_rate = 50.0", "record_rate = 33.0"), "simulation.record_rate"),
        ("sim_dt", rep("dt = 0.01 ", "dt = 0.003 "), "simulation.dt: must divide the control period"),
        ("overlap_start", rep("position = [-0.4, 0.4, 1.0]", "position = [0.35, 0.4, 1.0]"), "agents 1 and 2 start"),
        (
            "slots_too_close",
            rep("[[0.0, 0.6, 0.0], [0.0, 0.2, 0.0]", "[[0.0, 0.3, 0.0], [0.0, 0.2, 0.0]"),
            "formations[1].offsets: slots 0 and 1 (agents 1 and 2) are 0.1 m apart, closer than 2 * vehicle.radius = 0.2 m",
        ),
        (
            "wrong_type",
            rep("seed = 1", "seed = \"one\""),
            ":68:8: simulation.seed: invalid type: string \"one\", expected u64",
        ),
        (
            "bad_obstacle",
            Box::new(|s: &str| {
                format!("{s}\n[[obstacles]]\nkind = \"box\"\nmin = [1.0, 1.0, 0.0]\nmax = [0.5, 2.0, 1.0]\n")
            }),
            "obstacles[0].max[0]: must exceed min[0]",
        ),
        (
            "obstacle_kind",
            Box::new(|s: &str| format!("{s}\n[[obstacles]]\nkind = \"sphere\"\n")),
            "unknown variant `sphere`",
        ),
        // Issue 15: the first hour's validation gaps.
        (
            "agent_inside_obstacle",
            Box::new(|s: &str| format!("{s}\n[[obstacles]]\nkind = \"box\"\nmin = [0.3, 0.3, 0.9]\nmax = [0.5, 0.5, 1.1]\n")),
            "agents[0].position: agent 1 starts at [0.4, 0.4, 1], inside obstacles[0]",
        ),
        (
            "agent_within_r_of_obstacle",
            Box::new(|s: &str| format!("{s}\n[[obstacles]]\nkind = \"box\"\nmin = [0.45, 0.3, 0.9]\nmax = [0.6, 0.5, 1.1]\n")),
            "agent 1 starts at [0.4, 0.4, 1], 0.05 m from obstacles[0], closer than vehicle.radius = 0.1 m",
        ),
        (
            "target_inside_obstacle",
            Box::new(|s: &str| format!("{s}\n[[obstacles]]\nkind = \"points\"\npoints = [[4.0, 3.0, 1.5]]\n")),
            "targets.points[1]: target 2 at [4, 3, 1.5] lies inside obstacles[0]",
        ),
        (
            "slot_inside_obstacle",
            // The leader starts 1 m ahead of the team: agent 1's slot is at (1.4, 0.4, 1), clear
            // of every agent's start.
            Box::new(|s: &str| {
                format!(
                    "{}\n[[obstacles]]\nkind = \"polytope\"\nvertices = [[1.35, 0.35, 0.95], [1.45, 0.35, 0.95], [1.35, 0.45, 0.95], [1.35, 0.35, 1.05]]\n",
                    s.replacen("start = [0.0, 0.0, 1.0]", "start = [1.0, 0.0, 1.0]", 1)
                )
            }),
            "formations[0].offsets[0]: agent 1's slot in the starting formation \"square\" around the leader's start is at",
        ),
        (
            "vector_too_long",
            rep("position = [0.4, 0.4, 1.0]", "position = [0.4, 0.4, 1.0, 5.0]"),
            "agents.position: expected exactly 3 numbers [x, y, z], got 4 ([0.4, 0.4, 1.0, 5.0])",
        ),
        ("edge_of_three", rep("[4, 1]]", "[4, 1, 2]]"), "element 3: an edge is two agent ids [i, j], got 3 ([4, 1, 2])"),
        ("vector_too_short", rep("points = [[4.0, 0.0, 1.0],", "points = [[4.0, 0.0],"), "element 0: expected exactly 3 numbers"),
        (
            "huge_coordinate",
            rep("position = [0.4, 0.4, 1.0]", "position = [1e308, 0.4, 1.0]"),
            "agents[0].position[0]: must be within ±1000000 (1000 km), got 1e308",
        ),
        ("huge_offset", rep("[[0.4, 0.4, 0.0]", "[[-1e300, 0.4, 0.0]"), "formations[0].offsets[0][0]: must be within"),
        ("long_name", Box::new(|s: &str| s.replacen("name = \"free-space\"", &format!("name = \"{}\"", "n".repeat(10_000_000)), 1)), "name: is 10000000 characters long; at most 256"),
        ("long_formation_name", rep("name = \"square\"", "name = \"sssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssss\""), "formations[0].name: is 257 characters long; at most 256"),
        ("control_in_name", rep("name = \"free-space\"", "name = \"free\\nspace\""), "name: must not contain control characters"),
        (
            "too_fast_start",
            rep("position = [0.4, 0.4, 1.0]", "position = [0.4, 0.4, 1.0]\nvelocity = [3.0, 0.0, 0.0]"),
            "agents[0].velocity: speed 3 exceeds vehicle.v_max 2",
        ),
    ]
}

/// Bad region settings, as edits of scenarios/regions.toml.
fn bad_region_cases() -> Vec<BadCase> {
    vec![
        ("fov_zero", rep("field_of_view = 2.0", "field_of_view = 0.0"), "vehicle.field_of_view: must be > 0"),
        (
            "fov_huge",
            rep("field_of_view = 2.0", "field_of_view = 1e9"),
            "vehicle.field_of_view: 1000000000 m is more than 100x",
        ),
        ("fov_tiny", rep("field_of_view = 2.0", "field_of_view = 0.05"), "must exceed the vehicle radius"),
        ("fov_missing", rep("field_of_view = 2.0", ""), "regions: needs vehicle.field_of_view"),
        (
            "no_world",
            rep("[world]\nmin = [-1.5, -1.5, 0.0]   # m\nmax = [6.5, 4.5, 3.0]     # m", ""),
            "regions: needs a [world] table",
        ),
        ("world_inverted", rep("max = [6.5, 4.5, 3.0]", "max = [6.5, 4.5, -1.0]"), "world.max[2]: must exceed min[2]"),
        (
            "world_nan",
            rep("min = [-1.5, -1.5, 0.0]", "min = [-1.5, nan, 0.0]"),
            "world.min[1]: must be a finite number",
        ),
        (
            "target_outside",
            rep("max = [6.5, 4.5, 3.0]", "max = [3.5, 4.5, 3.0]"),
            "targets.points[0]: [4, 0, 1] must lie inside the world bounds min [-1.5, -1.5, 0] .. max [3.5, 4.5, 3]",
        ),
        (
            "space",
            rep("space = \"space\"", "space = \"time\""),
            "regions.space: must be \"space\" or \"position_time\"",
        ),
        (
            "plot_at",
            rep("plot_at = [2.0, 9.0, 15.0]", "plot_at = [2.0, 99.0]"),
            "regions.plot_at[1]: must be in [0, 30] s",
        ),
        (
            "flat_polytope",
            rep(
                "[5.0, 0.6, 2.5], [5.6, 0.9, 2.5], [5.3, 2.4, 2.5], [4.9, 2.0, 2.5]",
                "[5.0, 0.6, 0.0], [5.6, 0.9, 0.0], [5.3, 2.4, 0.0], [4.9, 2.0, 0.0]",
            ),
            "obstacles[1].vertices: are coplanar",
        ),
        (
            "empty_points",
            rep("points = [[2.0, 4.0, 1.0], [2.0, 4.0, 1.5], [2.05, 4.05, 1.2], [1.95, 4.0, 1.8]]", "points = []"),
            "obstacles[3].points: must not be empty",
        ),
    ]
}

/// Bad `[planner]` settings and cycle timing, as edits of scenarios/paper.toml.
fn bad_planner_cases() -> Vec<BadCase> {
    vec![
        ("leader", rep("leader = \"mpc\"", "leader = \"magic\""), "planner.leader: must be \"mpc\" or \"straight\""),
        (
            "baseline",
            rep("assign_slots = false", "assign_slots = false\nbaseline = \"none\""),
            "planner.baseline: must be",
        ),
        ("steps", rep("steps = 20 ", "steps = 1 "), "planner.steps: must be in 2..=200, got 1"),
        ("margin", rep("margin = 0.02 ", "margin = -0.1 "), "planner.margin: must be >= 0 m"),
        ("fit_margin", rep("fit_margin = 0.05", "fit_margin = nan"), "planner.fit_margin"),
        (
            "target_set",
            rep("target_set = [0.05, 0.02, 0.02]", "target_set = [0.05, 0.0, 0.02]"),
            "planner.target_set[1]: must be > 0",
        ),
        (
            "dt1_short",
            Box::new(|s: &str| s.replacen("dt1 = 0.05 ", "dt1 = 0.01 ", 1).replacen("dt2 = 0.2 ", "dt2 = 0.24 ", 1)),
            "timing.dt1: the communication part must hold 2 rounds of Algorithm 1",
        ),
        (
            "link_delay_beyond_dt1",
            rep("dt2 = 0.2 ", "link_delay = 0.03\ndt2 = 0.2 "),
            "(28 control steps of 0.005 s, 7 per round at timing.link_delay = 0.03 s) within one cycle of 0.25 s, got 0.05 s; \
             this dt1 holds a link delay of at most 0.005 s (timing.link_delay)",
        ),
        (
            "link_delay_beyond_what_the_alarm_can_stop",
            Box::new(|s: &str| {
                s.replacen("planner_rate = 4.0 ", "planner_rate = 0.8 ", 1)
                    .replacen("prediction_rate = 2.0 ", "prediction_rate = 0.8 ", 1)
                    .replacen("dt1 = 0.05 ", "dt1 = 1.225 ", 1)
                    .replacen("dt2 = 0.2 ", "link_delay = 0.3\ndt2 = 0.025 ", 1)
            }),
            "timing.link_delay: 0.3 s: a hold's alarm then takes 0.615 s to reach the team (2 hops of 61 control steps), \
             in which two vehicles can close in by 0.388 m (jerk 5 m/s³), more than half the smallest gap between slots \
             beyond 2r (0.200 m): consensus flight is not safe at this delay; the largest admitted is 0.185 s",
        ),
        ("link_delay_negative", rep("dt2 = 0.2 ", "link_delay = -0.1\ndt2 = 0.2 "), "timing.link_delay: must be in [0, 60] s"),
        ("link_delay_nan", rep("dt2 = 0.2 ", "link_delay = nan\ndt2 = 0.2 "), "timing.link_delay: must be in [0, 60] s"),
        (
            "odd_rate",
            rep("control_rate = 200.0", "control_rate = 100.0"),
            "timing.control_rate: the switching planner's pieces are half a cycle",
        ),
        (
            "no_regions",
            rep("[regions]\nspace = \"space\"\nseed_ahead = true\nplot_at = [1.0, 4.0, 7.0, 10.0, 14.0]", ""),
            "planner: the MPC cycle needs a [regions] table",
        ),
        (
            "agent_fov",
            rep("id = 2\n", "id = 2\nfield_of_view = 0.05\n"),
            "agents[1].field_of_view: 0.05 m must exceed the vehicle radius",
        ),
    ]
}

/// Every case, an edit of `base_file`, fails to parse with one line naming the file and
/// containing its text; no case panics.
fn assert_one_line_errors(base_file: &str, cases: Vec<BadCase>) {
    let base = std::fs::read_to_string(repo().join(base_file)).unwrap();
    assert!(Scenario::from_toml_str(&base, Path::new(base_file)).is_ok(), "{base_file} itself parses");
    for (name, edit, expect) in cases {
        let text = edit(&base);
        assert_ne!(text, base, "case {name} did not change the file");
        let file = format!("{name}.toml");
        let err = match Scenario::from_toml_str(&text, Path::new(&file)) {
            Ok(_) => panic!("case {name}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(err.len() < 1000, "case {name}: a message of {} bytes", err.len());
        assert_eq!(err.lines().count(), 1, "case {name}: not one line: {err}");
        assert!(err.starts_with(&file), "case {name}: must name the file: {err}");
        assert!(err.contains(expect), "case {name}: expected {expect:?} in {err}");
    }
}

#[test]
fn bad_scenarios_give_one_line_errors() {
    assert_one_line_errors("scenarios/free-space.toml", bad_cases());
}

#[test]
fn bad_region_settings_give_one_line_errors() {
    assert_one_line_errors("scenarios/regions.toml", bad_region_cases());
}

#[test]
fn bad_planner_settings_give_one_line_errors() {
    assert_one_line_errors("scenarios/paper.toml", bad_planner_cases());
}

/// 10 000 agents (a 100 × 100 grid, 8-neighbour radius graph): the file is validated in
/// seconds, not the minutes and 1.6 GB of a dense eigen-decomposition for λ_min (issue 15).
#[test]
fn ten_thousand_agents_are_checked_in_seconds() {
    use std::fmt::Write as _;
    let base = std::fs::read_to_string(repo().join("scenarios/free-space.toml")).unwrap();
    let head = &base[..base.find("[[agents]]").unwrap()];
    let side = 100;
    let mut s = head.to_string();
    let mut offsets = Vec::new();
    for k in 0..side * side {
        let (x, y) = ((k % side) as f64, (k / side) as f64);
        let _ = write!(s, "[[agents]]\nid = {}\nposition = [{x}, {y}, 1.0]\n\n", k + 1);
        offsets.push(format!("[{x}, {y}, 0.0]"));
    }
    let links: Vec<String> = (1..=side * side).map(|i| i.to_string()).collect();
    let _ = write!(
        s,
        "[graph]\ncomm_radius = 1.5\nleader_links = [{}]\n\n[[formations]]\nname = \"grid\"\npriority = 1\noffsets = [{}]\n\n",
        links.join(", "),
        offsets.join(", ")
    );
    let tail = &base[base.find("[targets]").unwrap()..];
    s.push_str(&tail.replacen("formation = \"square\"", "formation = \"grid\"", 1));
    let t = std::time::Instant::now();
    let sc = Scenario::from_toml_str(&s, Path::new("big.toml")).unwrap_or_else(|e| panic!("{e}"));
    let took = t.elapsed().as_secs_f64();
    assert_eq!(sc.n(), 10_000);
    assert!(sc.graph.lambda_min() >= 1.0 - 1e-9);
    assert!(took < 60.0, "validation took {took:.1} s");
    eprintln!("10 000 agents validated in {took:.2} s");
}
