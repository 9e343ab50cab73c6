//! The random cases of each family, written as ordinary scenario files.
//!
//! Every case shares one frame: a 12 m × 8 m × 2.5 m world (for `large`, both lengths × √(N/16)
//! so the team has room), the team at rest on a grid around the leader at the west side, two
//! targets at the east side. What lies between depends on the kind:
//!
//! - `forest`: pillars (boxes of 0.3–0.8 m) at three densities (5, 10, 16 pillars; × N/16 for
//!   `large`), at least 0.6 m apart, never within 1.3 m of a target;
//! - `corridor`: a wall across the world with one gap of random width (0.7–1.6 m), depth
//!   (0.4–1.2 m) and direction (±30° from the direction of travel);
//! - `trap`: a dead end on the way, open towards the team: a U (a back wall and two side walls)
//!   or an L (a back wall and one side wall), 1.2–2.0 m deep and 2.0–3.2 m wide inside, turned
//!   by up to ±20°, with at least 1.6 m of free way around one side;
//! - `doorway`: a wall across the world with one door 0.40–0.75 m wide (wider than one vehicle,
//!   narrower than every template: no column is offered), 0.2–0.6 m deep, turned by up to ±20°;
//! - `rooms`: two walls across the world, each with one or two doors of random widths
//!   (0.5–1.8 m) at random places, so the way leads through three rooms.
//!
//! Templates are random too: the grid (highest priority) always, a wedge and a line across the
//! direction of travel sometimes, and a column along the way through (lowest) except in
//! `doorway`. Every case is deterministic in (family, seed, index).

use std::fmt::Write as _;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Family, Method};

/// One generated case.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// 0-based index in the batch.
    pub index: usize,
    /// "forest", "corridor", "trap", "doorway" or "rooms".
    pub kind: &'static str,
    /// Forest: pillars; corridor and doorway: gap width (m); trap: inner width (m); rooms: the
    /// narrowest door (m).
    pub parameter: f64,
    /// Followers.
    pub agents: usize,
    /// Template names, highest priority first.
    pub templates: Vec<String>,
    /// The scenario file.
    pub toml: String,
}

/// What every case of a batch shares beyond the family.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CaseOptions {
    /// At most this many followers (drawn sizes above it are cut to it; `large` draws at least
    /// 24). None: 16, or 64 for `large`.
    pub max_agents: Option<usize>,
    /// Exactly this many followers instead of drawn ones (4–16, or 24–64 for `large`).
    pub agents: Option<usize>,
    /// The planners' obstacle clearance beyond the vehicle radius (`planner.clearance`, m);
    /// None: the scenario default.
    pub clearance: Option<f64>,
}

fn rng_for(seed: u64, index: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ (index as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

fn v3(p: [f64; 3]) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", p[0], p[1], p[2])
}

/// Offsets of a template (m) in the horizontal plane, centred.
fn centred(mut o: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let n = o.len() as f64;
    let (cx, cy) = (o.iter().map(|p| p[0]).sum::<f64>() / n, o.iter().map(|p| p[1]).sum::<f64>() / n);
    o.iter_mut().for_each(|p| *p = [p[0] - cx, p[1] - cy]);
    o
}

/// The vertices of a box of half sizes `half` (m) centred at `c`, turned by `angle` (rad)
/// about the vertical, from the floor to 2.5 m.
fn box_vertices(c: [f64; 2], half: [f64; 2], angle: f64) -> Vec<[f64; 3]> {
    let (s, co) = angle.sin_cos();
    let mut v = Vec::with_capacity(8);
    for z in [0.0, 2.5] {
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let (dx, dy) = (sx * half[0], sy * half[1]);
            v.push([c[0] + co * dx - s * dy, c[1] + s * dx + co * dy, z]);
        }
    }
    v
}

/// The scenario of case `index` of `family` for base `seed` (deterministic), with at most
/// `max_agents` followers (4–16 are drawn).
pub fn generate(family: Family, seed: u64, index: usize, method: Method, max_agents: usize) -> Case {
    generate_with(family, seed, index, method, &CaseOptions { max_agents: Some(max_agents), ..Default::default() })
}

/// [`generate`] with the team size fixed to `agents` (4–16) instead of drawn.
pub fn generate_sized(
    family: Family,
    seed: u64,
    index: usize,
    method: Method,
    max_agents: usize,
    agents: Option<usize>,
) -> Case {
    generate_with(family, seed, index, method, &CaseOptions { max_agents: Some(max_agents), agents, clearance: None })
}

/// The kind of case `index` of `family`.
fn kind_of(family: Family, index: usize) -> &'static str {
    let alternate = if index.is_multiple_of(2) { "forest" } else { "corridor" };
    match family {
        Family::Forest => "forest",
        Family::Corridor => "corridor",
        Family::Mixed | Family::Large => alternate,
        Family::Trap => "trap",
        Family::Doorway => "doorway",
        Family::Rooms => "rooms",
    }
}

/// The scenario of case `index` of `family` for base `seed` with `options` (deterministic).
pub fn generate_with(family: Family, seed: u64, index: usize, method: Method, options: &CaseOptions) -> Case {
    let mut rng = rng_for(seed, index);
    let kind = kind_of(family, index);
    let large = family == Family::Large;
    let (sizes, lo, hi): (&[usize], usize, usize) =
        if large { (&[24, 32, 48, 64], 24, 64) } else { (&[4, 4, 6, 8, 9, 12, 16], 4, 16) };
    let cap = options.max_agents.unwrap_or(hi).clamp(lo, hi);
    let drawn = sizes[rng.random_range(0..sizes.len())].min(cap);
    // A team size asked for explicitly may go to 256 in `large` (the scale study, issue 21);
    // drawn sizes stay as they were.
    let n = options.agents.map_or(drawn, |a| a.clamp(lo, if large { 256 } else { hi }));
    // The frame grows with the team for `large` (1 otherwise, which keeps every number of the
    // other families as it was).
    let s = if large { (n as f64 / 16.0).sqrt() } else { 1.0 };
    let (wx, wy) = (12.0 * s, 8.0 * s);
    let leader = [1.8 * s, 4.0 * s, 1.0];
    let cols = (n as f64).sqrt().ceil() as usize;
    let grid: Vec<[f64; 2]> = centred((0..n).map(|i| [(i % cols) as f64 * 0.8, -((i / cols) as f64) * 0.8]).collect());
    // Keep the targets' slots inside the world.
    let half_extent = grid.iter().map(|p| p[1].abs()).fold(0.0, f64::max) + 0.5;
    let ty = 4.0 * s + rng.random_range(-1.5..1.5) * s;
    let ty2 = (if ty > 4.0 * s { ty - 2.0 * s } else { ty + 2.0 * s }).clamp(half_extent, wy - half_extent);
    let targets = [[10.2 * s, ty, 1.0], [10.2 * s, ty2, 1.0]];
    let mut obstacles: Vec<Vec<[f64; 3]>> = Vec::new();
    let mut axis = 0.0f64; // direction of the way through, rad from +x
    let parameter;
    match kind {
        "forest" => {
            let count = ([5usize, 10, 16][rng.random_range(0..3)] as f64 * s * s).round() as usize;
            parameter = count as f64;
            let mut placed: Vec<([f64; 2], [f64; 2])> = Vec::new();
            let mut tries = 0;
            while placed.len() < count && tries < 2000 * count.div_ceil(16).max(1) {
                tries += 1;
                let c = [rng.random_range(4.0 * s..9.0 * s), rng.random_range(0.6..wy - 0.6)];
                let half = [rng.random_range(0.15..0.4), rng.random_range(0.15..0.4)];
                let gap = |a: &([f64; 2], [f64; 2])| {
                    let dx = (a.0[0] - c[0]).abs() - a.1[0] - half[0];
                    let dy = (a.0[1] - c[1]).abs() - a.1[1] - half[1];
                    dx.max(dy)
                };
                let near_target = targets
                    .iter()
                    .any(|t| ((t[0] - c[0]).powi(2) + (t[1] - c[1]).powi(2)).sqrt() < 1.3 + half[0].max(half[1]));
                if near_target || placed.iter().any(|a| gap(a) < 0.6) {
                    continue;
                }
                placed.push((c, half));
                obstacles.push(box_vertices(c, half, 0.0));
            }
        }
        "corridor" | "doorway" => {
            let (width, depth) = if kind == "corridor" {
                (rng.random_range(0.7..1.6), rng.random_range(0.4..1.2))
            } else {
                (rng.random_range(0.40..0.75), rng.random_range(0.2..0.6))
            };
            axis = if kind == "corridor" { rng.random_range(-0.5..0.5) } else { rng.random_range(-0.35..0.35) };
            parameter = width;
            // The wall runs across the axis through (6, yc); the gap is centred on it.
            let yc = 4.0 * s + rng.random_range(-1.0..1.0);
            let (sn, c) = axis.sin_cos();
            let across = [-sn, c];
            for side in [-1.0, 1.0] {
                let len = 6.0 * s;
                let off = side * (width / 2.0 + len / 2.0);
                let centre = [6.0 * s + across[0] * off, yc + across[1] * off];
                obstacles.push(box_vertices(centre, [depth / 2.0, len / 2.0], axis));
            }
        }
        "trap" => {
            let depth = rng.random_range(1.2..2.0);
            let inner = rng.random_range(2.0..3.2);
            parameter = inner;
            let th = rng.random_range(0.2..0.35);
            let x_mouth = rng.random_range(4.6..5.4);
            let angle: f64 = rng.random_range(-0.35..0.35);
            let u_shape = rng.random::<bool>();
            // On the straight way from the start to the first target, moved so that at least
            // 1.6 m of free way remain around one side.
            let along = (x_mouth - leader[0]) / (targets[0][0] - leader[0]);
            let reach = inner / 2.0 + th + 0.8 * depth * angle.abs().sin();
            let yc = (leader[1] + along * (targets[0][1] - leader[1]) + rng.random_range(-0.5..0.5))
                .clamp(reach + 1.6, (wy - reach - 1.6).max(reach + 1.6));
            let pivot = [x_mouth + depth / 2.0, yc];
            let (sn, co) = angle.sin_cos();
            let place = |local: [f64; 2], half: [f64; 2]| {
                let (dx, dy) = (local[0] - pivot[0], local[1] - pivot[1]);
                box_vertices([pivot[0] + co * dx - sn * dy, pivot[1] + sn * dx + co * dy], half, angle)
            };
            let side_y = inner / 2.0 + th / 2.0;
            // The back wall across the way, then the side walls along it (one for an L).
            obstacles.push(place([x_mouth + depth + th / 2.0, yc], [th / 2.0, inner / 2.0 + th]));
            let sides: &[f64] = if u_shape { &[-1.0, 1.0] } else { &[1.0] };
            let flip = if rng.random::<bool>() { 1.0 } else { -1.0 };
            for &k in sides {
                obstacles.push(place([x_mouth + depth / 2.0, yc + flip * k * side_y], [depth / 2.0, th / 2.0]));
            }
        }
        _ => {
            // Rooms: two walls across the way, each with one or two doors.
            let mut narrowest = f64::INFINITY;
            for x_wall in [4.3 + rng.random_range(-0.3..0.3), 7.3 + rng.random_range(-0.3..0.3)] {
                let th = rng.random_range(0.2..0.4);
                let doors = if rng.random::<bool>() { 2 } else { 1 };
                let mut gaps: Vec<(f64, f64)> = Vec::new();
                while gaps.len() < doors {
                    let w = rng.random_range(0.5..1.8);
                    let c = rng.random_range(1.0..wy - 1.0);
                    let (a, b) = (c - w / 2.0, c + w / 2.0);
                    if a > 0.3 && b < wy - 0.3 && gaps.iter().all(|g| b + 0.6 < g.0 || a - 0.6 > g.1) {
                        gaps.push((a, b));
                        narrowest = narrowest.min(w);
                    }
                }
                gaps.sort_by(|p, q| p.0.total_cmp(&q.0));
                let mut y = 0.0;
                for (a, b) in gaps.iter().copied().chain(std::iter::once((wy, wy))) {
                    if a - y > 1e-6 {
                        obstacles.push(box_vertices([x_wall, (y + a) / 2.0], [th / 2.0, (a - y) / 2.0], 0.0));
                    }
                    y = b;
                }
            }
            parameter = narrowest;
        }
    }
    // Templates: grid first, column (along the way through) last, wedge / line sometimes.
    let (sn, c) = axis.sin_cos();
    let along = |k: f64| [c * k, sn * k];
    let mut templates: Vec<(String, i32, Vec<[f64; 2]>)> = vec![("grid".into(), 4, grid.clone())];
    if rng.random::<bool>() {
        let (hs, hc) = (0.6f64).sin_cos();
        templates.push((
            "wedge".into(),
            3,
            centred(
                (0..n)
                    .map(|i| {
                        let k = i.div_ceil(2) as f64 * 0.7;
                        let side = if i % 2 == 1 { 1.0 } else { -1.0 };
                        [-k * hc, side * k * hs]
                    })
                    .collect(),
            ),
        ));
    }
    if rng.random::<bool>() {
        templates.push(("line".into(), 2, centred((0..n).map(|i| [0.0, -(i as f64) * 0.5]).collect())));
    }
    if kind != "doorway" {
        templates.push(("column".into(), 1, centred((0..n).map(|i| along(-(i as f64) * 0.45)).collect())));
    }

    let mut t = String::new();
    let family_name = if large { "large " } else { "" };
    let _ = writeln!(t, "# Generated by skein batch: family {family_name}{kind}, seed {seed}, case {index}.");
    let name = if large { format!("large-{kind}") } else { kind.to_string() };
    let _ = writeln!(t, "name = \"{name}-{seed}-{index}\"\ndescription = \"random {kind} case\"\n");
    let _ = writeln!(
        t,
        "[vehicle]\nradius = 0.1\nv_max = 2.0\na_max = 3.0\nj_max = 5.0\nfield_of_view = 3.0\n\n[leader]\nstart = {}\nv_max = 1.0\na_max = 2.0\nj_max = 4.0\n",
        v3(leader)
    );
    for (i, o) in grid.iter().enumerate() {
        let _ = writeln!(t, "[[agents]]\nid = {}\nposition = {}", i + 1, v3([leader[0] + o[0], leader[1] + o[1], 1.0]));
    }
    let links: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
    let _ = writeln!(t, "\n[graph]\ncomm_radius = 1.2\nleader_links = [{}]\n", links.join(", "));
    for (name, pri, offs) in &templates {
        let list: Vec<String> = offs.iter().map(|o| v3([o[0], o[1], 0.0])).collect();
        let _ = writeln!(t, "[[formations]]\nname = \"{name}\"\npriority = {pri}\noffsets = [{}]\n", list.join(", "));
    }
    let tl: Vec<String> = targets.iter().map(|p| v3(*p)).collect();
    let path = ((targets[0][0] - leader[0]).powi(2) + (targets[0][1] - leader[1]).powi(2)).sqrt()
        + (targets[1][1] - targets[0][1]).abs();
    let duration = (path / 0.4 + 20.0).round();
    let _ = writeln!(t, "[targets]\npoints = [{}]\nreach_radius = 0.15\n", tl.join(", "));
    let _ = writeln!(t, "[control]\nepsilon = 0.1\nmu = 2.0\nformation = \"grid\"\n");
    // The communication part holds as many rounds of Algorithm 1 and of agreement as the
    // graph's diameter (a grid with 8 neighbours: cols − 1), two control steps per round pair.
    let (dt1, dt2) = if large {
        let dt1 = (0.01 * cols as f64).max(0.05);
        (format!("{dt1:.3}"), format!("{:.3}", 0.25 - dt1))
    } else {
        ("0.05".to_string(), "0.2".to_string())
    };
    let _ = writeln!(
        t,
        "[timing]\ncontrol_rate = 200.0\nplanner_rate = 4.0\nprediction_rate = 2.0\ndt1 = {dt1}\ndt2 = {dt2}\ndt3 = 2.0\n"
    );
    let _ = writeln!(t, "[simulation]\ndt = 0.005\nduration = {duration}\nseed = {seed}\nrecord_rate = 10.0\n");
    let _ = writeln!(t, "[world]\nmin = [0.0, 0.0, 0.0]\nmax = [{wx}, {wy}, 2.5]\n");
    let _ = writeln!(t, "[regions]\nspace = \"space\"\nseed_ahead = true\nplot_at = [0.0]\n");
    // The paper's cycle is the framework without route guidance.
    let (baseline, route) = match method {
        Method::Paper => ("framework", "route = false\n"),
        m => (m.as_str(), ""),
    };
    let _ = write!(t, "[planner]\nleader = \"mpc\"\nbaseline = \"{baseline}\"\n{route}");
    if let Some(c) = options.clearance {
        let _ = writeln!(t, "clearance = {c}");
    }
    let _ = writeln!(t);
    for o in &obstacles {
        let list: Vec<String> = o.iter().map(|p| v3(*p)).collect();
        let _ = writeln!(t, "[[obstacles]]\nkind = \"polytope\"\nvertices = [{}]\n", list.join(", "));
    }
    Case { index, kind, parameter, agents: n, templates: templates.iter().map(|x| x.0.clone()).collect(), toml: t }
}

/// A scenario (TOML text) of `n` followers on a square grid 0.6 m apart flying consensus behind
/// a straight-line leader in free space to a target 6 m ahead: 8-neighbour graph, every
/// follower linked to the leader, one `grid` template, 3 m field of view, control at 100 Hz,
/// `duration` s. The free-space family of the scale study (issue 21) and its benchmark.
pub fn free_space_grid(n: usize, duration: f64) -> String {
    use std::fmt::Write as _;
    let side = (n as f64).sqrt().ceil().max(1.0) as usize;
    let spacing = 0.6;
    let rows = n.div_ceil(side);
    let (cx, cy) = ((side as f64 - 1.0) / 2.0, (rows as f64 - 1.0) / 2.0);
    let at = |k: usize| (((k % side) as f64 - cx) * spacing, ((k / side) as f64 - cy) * spacing);
    let mut agents = String::new();
    let mut offsets = Vec::with_capacity(n);
    let mut edges = Vec::new();
    for k in 0..n {
        let (x, y) = at(k);
        let _ = write!(agents, "[[agents]]\nid = {}\nposition = [{x}, {y}, 1.0]\n", k + 1);
        offsets.push(format!("[{x}, {y}, 0.0]"));
        let (r, q) = ((k / side) as i64, (k % side) as i64);
        for (dr, dq) in [(0, 1), (1, 0), (1, 1), (1, -1)] {
            let (r2, q2) = (r + dr, q + dq);
            let j = r2 * side as i64 + q2;
            if q2 >= 0 && q2 < side as i64 && j < n as i64 {
                edges.push(format!("[{}, {}]", k + 1, j + 1));
            }
        }
    }
    let links: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
    format!(
        r#"name = "free-space-grid{n}"
description = "{n} followers on a grid in free space, consensus only (the scale study's free-space family)"
[vehicle]
radius = 0.1
v_max = 2.0
a_max = 3.0
j_max = 5.0
field_of_view = 3.0
[leader]
start = [0.0, 0.0, 1.0]
v_max = 1.0
a_max = 2.0
j_max = 4.0
{agents}
[graph]
edges = [{edges}]
leader_links = [{links}]
[[formations]]
name = "grid"
priority = 1
offsets = [{offsets}]
[targets]
points = [[6.0, 0.0, 1.0]]
reach_radius = 0.15
[control]
epsilon = 0.1
mu = 2.0
formation = "grid"
[timing]
control_rate = 100.0
planner_rate = 4.0
prediction_rate = 2.0
dt1 = 0.05
dt2 = 0.2
dt3 = 2.0
[simulation]
dt = 0.01
duration = {duration}
seed = 1
record_rate = 10.0
"#,
        edges = edges.join(", "),
        links = links.join(", "),
        offsets = offsets.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn every_family_gives_valid_deterministic_scenarios() {
        for family in [
            Family::Forest,
            Family::Corridor,
            Family::Trap,
            Family::Doorway,
            Family::Rooms,
            Family::Mixed,
            Family::Large,
        ] {
            for i in 0..12 {
                let a = generate_with(family, 7, i, Method::Framework, &CaseOptions::default());
                assert_eq!(a, generate_with(family, 7, i, Method::Framework, &CaseOptions::default()));
                let sc = Scenario::from_toml_str(&a.toml, std::path::Path::new("case.toml"))
                    .unwrap_or_else(|e| panic!("{family:?} case {i}: {e}\n{}", a.toml));
                let (lo, hi) = if family == Family::Large { (24, 64) } else { (4, 16) };
                assert!((lo..=hi).contains(&sc.n()), "{family:?} case {i}: {} agents", sc.n());
                assert!(sc.cycle.is_some());
                assert!(!sc.obstacles.is_empty(), "{family:?} case {i} has something in the way");
            }
        }
    }

    #[test]
    fn no_template_fits_a_doorway() {
        for i in 0..20 {
            let a = generate_with(Family::Doorway, 3, i, Method::Framework, &CaseOptions::default());
            assert!(!a.templates.iter().any(|t| t == "column"), "{:?}", a.templates);
            assert!((0.40..0.75).contains(&a.parameter));
        }
    }

    #[test]
    fn the_clearance_option_reaches_the_scenario() {
        let o = CaseOptions { clearance: Some(0.05), ..Default::default() };
        let a = generate_with(Family::Rooms, 1, 0, Method::Framework, &o);
        let sc = Scenario::from_toml_str(&a.toml, std::path::Path::new("case.toml")).unwrap();
        assert_eq!(sc.planning_clearance, 0.05);
    }

    #[test]
    fn seeds_differ() {
        assert_ne!(
            generate(Family::Trap, 7, 0, Method::Framework, 16).toml,
            generate(Family::Trap, 8, 0, Method::Framework, 16).toml
        );
    }

    #[test]
    fn the_free_space_grid_is_a_valid_scenario_of_any_size() {
        for n in [1, 2, 9, 10, 64, 256] {
            let text = free_space_grid(n, 5.0);
            let sc = crate::Scenario::from_toml_str(&text, std::path::Path::new("grid.toml")).unwrap();
            assert_eq!(sc.n(), n);
            assert_eq!(sc.duration, 5.0);
        }
    }
}
