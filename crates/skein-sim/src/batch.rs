//! Batch evaluation: random scenario families run in parallel, one row of measurements per run
//! and an aggregate report (`skein batch`).
//!
//! Families (all in a 12 m × 8 m × 2.5 m world, 4–16 quadrotors with the paper's limits (15),
//! a 3 m field of view, starting at rest on a grid around the leader at the west side and
//! visiting two targets at the east side):
//!
//! - `forest`: pillars (boxes of 0.3–0.8 m) at three densities (5, 10, 16 pillars), at least
//!   0.6 m apart, never within 1.3 m of a target;
//! - `corridor`: a wall across the world with one gap of random width (0.7–1.6 m), depth
//!   (0.4–1.2 m) and direction (±30° from the direction of travel);
//! - `mixed`: either, alternately.
//!
//! Formation templates are random too: the grid (highest priority) and a column along the way
//! through (lowest) always, a wedge and a line across the direction of travel sometimes. Every
//! case is deterministic in (family, seed, index), is written as an ordinary scenario file
//! (so any row can be re-run with `skein run`), and runs through the same [`crate::run`] as a
//! single scenario.

use std::fmt::Write as _;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::scenario::{Scenario, ScenarioError};
use crate::sink::NullSink;
use crate::world::Simulation;

/// A family of random scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Random pillars at three densities.
    Forest,
    /// A wall with one gap of random width and direction.
    Corridor,
    /// Forest and corridor cases alternately.
    Mixed,
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "forest" => Ok(Family::Forest),
            "corridor" => Ok(Family::Corridor),
            "mixed" => Ok(Family::Mixed),
            other => Err(format!("unknown family \"{other}\" (forest, corridor, mixed)")),
        }
    }
}

/// What runs a case: the framework or a baseline (scenario `[planner] baseline`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The framework of Sect. 3.2.
    Framework,
    /// Consensus only, never switching formation.
    Consensus,
    /// Motion planning only (Remark 2).
    Mpc,
}

impl Method {
    /// The scenario file's name of the method.
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Framework => "framework",
            Method::Consensus => "consensus",
            Method::Mpc => "mpc",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "framework" => Ok(Method::Framework),
            "consensus" => Ok(Method::Consensus),
            "mpc" => Ok(Method::Mpc),
            other => Err(format!("unknown method \"{other}\" (framework, consensus, mpc)")),
        }
    }
}

/// One generated case.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// 0-based index in the batch.
    pub index: usize,
    /// "forest" or "corridor".
    pub kind: &'static str,
    /// Forest: pillars; corridor: gap width (m).
    pub parameter: f64,
    /// Followers.
    pub agents: usize,
    /// Template names, highest priority first.
    pub templates: Vec<String>,
    /// The scenario file.
    pub toml: String,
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

/// The scenario of case `index` of `family` for base `seed` (deterministic), with at most
/// `max_agents` followers (4–16 are drawn).
pub fn generate(family: Family, seed: u64, index: usize, method: Method, max_agents: usize) -> Case {
    generate_sized(family, seed, index, method, max_agents, None)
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
    let mut rng = rng_for(seed, index);
    let kind = match family {
        Family::Forest => "forest",
        Family::Corridor => "corridor",
        Family::Mixed => {
            if index.is_multiple_of(2) {
                "forest"
            } else {
                "corridor"
            }
        }
    };
    let drawn = [4usize, 4, 6, 8, 9, 12, 16][rng.random_range(0..7)].min(max_agents.max(4));
    let n = agents.map_or(drawn, |a| a.clamp(4, 16));
    let (wx, wy) = (12.0, 8.0);
    let leader = [1.8, 4.0, 1.0];
    let cols = (n as f64).sqrt().ceil() as usize;
    let grid: Vec<[f64; 2]> = centred((0..n).map(|i| [(i % cols) as f64 * 0.8, -((i / cols) as f64) * 0.8]).collect());
    let ty = 4.0 + rng.random_range(-1.5..1.5);
    let targets = [[10.2, ty, 1.0], [10.2, if ty > 4.0 { ty - 2.0 } else { ty + 2.0 }, 1.0]];
    let mut obstacles: Vec<Vec<[f64; 3]>> = Vec::new();
    let box_vertices = |c: [f64; 2], half: [f64; 2], angle: f64| -> Vec<[f64; 3]> {
        let (s, co) = angle.sin_cos();
        let mut v = Vec::with_capacity(8);
        for z in [0.0, 2.5] {
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let (dx, dy) = (sx * half[0], sy * half[1]);
                v.push([c[0] + co * dx - s * dy, c[1] + s * dx + co * dy, z]);
            }
        }
        v
    };
    let mut axis = 0.0f64; // direction of the way through, rad from +x
    let parameter;
    if kind == "forest" {
        let count = [5usize, 10, 16][rng.random_range(0..3)];
        parameter = count as f64;
        let mut placed: Vec<([f64; 2], [f64; 2])> = Vec::new();
        let mut tries = 0;
        while placed.len() < count && tries < 2000 {
            tries += 1;
            let c = [rng.random_range(4.0..9.0), rng.random_range(0.6..wy - 0.6)];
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
    } else {
        let width = rng.random_range(0.7..1.6);
        let depth = rng.random_range(0.4..1.2);
        axis = rng.random_range(-0.5..0.5);
        parameter = width;
        // The wall runs across the axis through (6, yc); the gap is centred on it.
        let yc = 4.0 + rng.random_range(-1.0..1.0);
        let (s, c) = axis.sin_cos();
        let across = [-s, c];
        for side in [-1.0, 1.0] {
            let len = 6.0;
            let off = side * (width / 2.0 + len / 2.0);
            let centre = [6.0 + across[0] * off, yc + across[1] * off];
            obstacles.push(box_vertices(centre, [depth / 2.0, len / 2.0], axis));
        }
    }
    // Templates: grid first, column (along the way through) last, wedge / line sometimes.
    let (s, c) = axis.sin_cos();
    let along = |k: f64| [c * k, s * k];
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
    templates.push(("column".into(), 1, centred((0..n).map(|i| along(-(i as f64) * 0.45)).collect())));

    let mut t = String::new();
    let _ = writeln!(t, "# Generated by skein batch: family {kind}, seed {seed}, case {index}.");
    let _ = writeln!(t, "name = \"{kind}-{seed}-{index}\"\ndescription = \"random {kind} case\"\n");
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
    let _ = writeln!(
        t,
        "[timing]\ncontrol_rate = 200.0\nplanner_rate = 4.0\nprediction_rate = 2.0\ndt1 = 0.05\ndt2 = 0.2\ndt3 = 2.0\n"
    );
    let _ = writeln!(t, "[simulation]\ndt = 0.005\nduration = {duration}\nseed = {seed}\nrecord_rate = 10.0\n");
    let _ = writeln!(t, "[world]\nmin = [0.0, 0.0, 0.0]\nmax = [{wx}, {wy}, 2.5]\n");
    let _ = writeln!(t, "[regions]\nspace = \"space\"\nseed_ahead = true\nplot_at = [0.0]\n");
    let _ = writeln!(t, "[planner]\nleader = \"mpc\"\nbaseline = \"{}\"\n", method.as_str());
    for o in &obstacles {
        let list: Vec<String> = o.iter().map(|p| v3(*p)).collect();
        let _ = writeln!(t, "[[obstacles]]\nkind = \"polytope\"\nvertices = [{}]\n", list.join(", "));
    }
    Case { index, kind, parameter, agents: n, templates: templates.iter().map(|x| x.0.clone()).collect(), toml: t }
}

/// The measurements of one run (one CSV row). Timing columns are null in reproducible batches.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchRow {
    /// Case index.
    pub index: usize,
    /// "forest" or "corridor".
    pub kind: &'static str,
    /// Forest: pillars; corridor: gap width, m.
    pub parameter: f64,
    /// Method.
    pub method: Method,
    /// Followers.
    pub agents: usize,
    /// Templates, highest priority first, joined by '+'.
    pub templates: String,
    /// Every target reached with no collision and no limit violation.
    pub success: bool,
    /// Targets reached.
    pub targets_reached: usize,
    /// Agent–agent contact episodes.
    pub agent_collisions: u64,
    /// Agent–obstacle contact episodes.
    pub obstacle_contacts: u64,
    /// Limit-violation episodes.
    pub limit_violations: u64,
    /// Time the last target was reached, s.
    pub time_to_goal: Option<f64>,
    /// RMS formation error in consensus flight, m.
    pub formation_error_rms: f64,
    /// Seconds in consensus / switching / goal seeking (agent 1).
    pub time_consensus: f64,
    /// Seconds switching.
    pub time_switching: f64,
    /// Seconds goal seeking.
    pub time_goal_seeking: f64,
    /// Formation switches (and goal-seeking phases).
    pub switches: usize,
    /// Closest approach of two followers, m.
    pub min_pair_distance: f64,
    /// Smallest obstacle clearance, m.
    pub min_obstacle_clearance: Option<f64>,
    /// Max ‖v‖/v_max, ‖a‖/a_max, ‖u‖/j_max.
    pub max_ratio: f64,
    /// Decisions that differed between agents (must be 0).
    pub decision_mismatches: u64,
    /// Cycle compute time per agent, mean, ms.
    pub cycle_ms_mean: Option<f64>,
    /// Cycle compute time per agent, p99, ms.
    pub cycle_ms_p99: Option<f64>,
    /// Bytes broadcast per agent per cycle.
    pub bytes_per_agent_per_cycle: f64,
    /// Simulated time, s (runs stop 2 s after the mission is complete).
    pub sim_time: f64,
}

/// CSV header of [`BatchRow`].
pub const CSV_HEADER: &str = "index,kind,parameter,method,agents,templates,success,targets_reached,agent_collisions,obstacle_contacts,limit_violations,time_to_goal,formation_error_rms,time_consensus,time_switching,time_goal_seeking,switches,min_pair_distance,min_obstacle_clearance,max_ratio,decision_mismatches,cycle_ms_mean,cycle_ms_p99,bytes_per_agent_per_cycle,sim_time";

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6}"))
}

impl BatchRow {
    /// One CSV line (no newline).
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.6},{:.3},{:.3},{:.3},{},{:.6},{},{:.6},{},{},{},{:.1},{:.3}",
            self.index,
            self.kind,
            self.parameter,
            self.method.as_str(),
            self.agents,
            self.templates,
            self.success,
            self.targets_reached,
            self.agent_collisions,
            self.obstacle_contacts,
            self.limit_violations,
            opt(self.time_to_goal),
            self.formation_error_rms,
            self.time_consensus,
            self.time_switching,
            self.time_goal_seeking,
            self.switches,
            self.min_pair_distance,
            opt(self.min_obstacle_clearance),
            self.max_ratio,
            self.decision_mismatches,
            opt(self.cycle_ms_mean),
            opt(self.cycle_ms_p99),
            self.bytes_per_agent_per_cycle,
            self.sim_time
        )
    }
}

/// Runs one case to completion (or its duration) and measures it.
pub fn run_case(case: &Case, method: Method, reproducible: bool) -> Result<BatchRow, ScenarioError> {
    let sc = Scenario::from_toml_str(&case.toml, std::path::Path::new(&format!("case-{}.toml", case.index)))?;
    let mut sink = NullSink;
    let mut sim = Simulation::new(&sc, &mut sink);
    while !sim.is_done() && sim.complete_for() < 2.0 {
        sim.step(&mut sink);
    }
    let s = sim.finish(&mut sink);
    let success = s.targets_reached == s.targets_total && s.collisions == 0 && s.limit_violations == 0;
    Ok(BatchRow {
        index: case.index,
        kind: case.kind,
        parameter: case.parameter,
        method,
        agents: case.agents,
        templates: case.templates.join("+"),
        success,
        targets_reached: s.targets_reached,
        agent_collisions: s.agent_collisions,
        obstacle_contacts: s.obstacle_contacts,
        limit_violations: s.limit_violations,
        time_to_goal: s.time_to_goal,
        formation_error_rms: s.formation_error_rms,
        time_consensus: s.time_in_mode.consensus,
        time_switching: s.time_in_mode.switching,
        time_goal_seeking: s.time_in_mode.goal_seeking,
        switches: s.switches.len(),
        min_pair_distance: s.min_pair_distance,
        min_obstacle_clearance: s.min_obstacle_clearance,
        max_ratio: s.max_speed_ratio.max(s.max_accel_ratio).max(s.max_jerk_ratio),
        decision_mismatches: s.decision_mismatches,
        cycle_ms_mean: if reproducible { None } else { s.cycle_compute_mean_ms },
        cycle_ms_p99: if reproducible { None } else { s.cycle_compute_ms.map(|c| c[1]) },
        bytes_per_agent_per_cycle: s.bytes_per_agent_per_cycle,
        sim_time: s.sim_time,
    })
}

/// Runs `runs` cases of `family` from `seed` with every method in `methods`, in parallel,
/// calling `progress()` after each run. Rows come back in (index, method) order.
pub fn run_batch(
    family: Family,
    runs: usize,
    seed: u64,
    methods: &[Method],
    max_agents: usize,
    reproducible: bool,
    progress: impl Fn() + Sync,
) -> Result<Vec<BatchRow>, ScenarioError> {
    let jobs: Vec<(usize, Method)> = (0..runs).flat_map(|i| methods.iter().map(move |m| (i, *m))).collect();
    jobs.par_iter()
        .map(|&(i, m)| {
            let case = generate(family, seed, i, m, max_agents);
            let row = run_case(&case, m, reproducible);
            progress();
            row
        })
        .collect()
}

/// Aggregate of one method over a batch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodReport {
    /// Method.
    pub method: Method,
    /// Runs.
    pub runs: usize,
    /// Fraction of successful runs.
    pub success_rate: f64,
    /// Runs with every target reached (collisions or not).
    pub all_targets: usize,
    /// Agent–agent contact episodes, all runs.
    pub agent_collisions: u64,
    /// Agent–obstacle contact episodes, all runs.
    pub obstacle_contacts: u64,
    /// Limit-violation episodes, all runs.
    pub limit_violations: u64,
    /// Runs with a collision of any kind.
    pub runs_with_collision: usize,
    /// Decision mismatches, all runs.
    pub decision_mismatches: u64,
    /// Median time to the last target over the runs that reached it, s.
    pub median_time_to_goal: Option<f64>,
    /// Mean RMS formation error, m.
    pub mean_formation_error_rms: f64,
    /// Mean share of time in consensus / switching / goal seeking.
    pub time_share: [f64; 3],
    /// Mean switches per run.
    pub mean_switches: f64,
    /// Mean and p99 over runs of the mean cycle compute time per agent, ms.
    pub cycle_ms: Option<[f64; 2]>,
    /// Mean bytes per agent per cycle.
    pub bytes_per_agent_per_cycle: f64,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| v[v.len() / 2])
}

/// Aggregates the rows of each method.
pub fn report(rows: &[BatchRow], methods: &[Method]) -> Vec<MethodReport> {
    methods
        .iter()
        .map(|&m| {
            let r: Vec<&BatchRow> = rows.iter().filter(|x| x.method == m).collect();
            let n = r.len().max(1) as f64;
            let total: f64 =
                r.iter().map(|x| x.time_consensus + x.time_switching + x.time_goal_seeking).sum::<f64>().max(1e-9);
            let mut cyc: Vec<f64> = r.iter().filter_map(|x| x.cycle_ms_mean).collect();
            cyc.sort_by(f64::total_cmp);
            MethodReport {
                method: m,
                runs: r.len(),
                success_rate: r.iter().filter(|x| x.success).count() as f64 / n,
                all_targets: r.iter().filter(|x| x.time_to_goal.is_some()).count(),
                agent_collisions: r.iter().map(|x| x.agent_collisions).sum(),
                obstacle_contacts: r.iter().map(|x| x.obstacle_contacts).sum(),
                limit_violations: r.iter().map(|x| x.limit_violations).sum(),
                runs_with_collision: r.iter().filter(|x| x.agent_collisions + x.obstacle_contacts > 0).count(),
                decision_mismatches: r.iter().map(|x| x.decision_mismatches).sum(),
                median_time_to_goal: median(r.iter().filter_map(|x| x.time_to_goal).collect()),
                mean_formation_error_rms: r.iter().map(|x| x.formation_error_rms).sum::<f64>() / n,
                time_share: [
                    r.iter().map(|x| x.time_consensus).sum::<f64>() / total,
                    r.iter().map(|x| x.time_switching).sum::<f64>() / total,
                    r.iter().map(|x| x.time_goal_seeking).sum::<f64>() / total,
                ],
                mean_switches: r.iter().map(|x| x.switches as f64).sum::<f64>() / n,
                cycle_ms: (!cyc.is_empty()).then(|| {
                    [cyc.iter().sum::<f64>() / cyc.len() as f64, cyc[((cyc.len() - 1) as f64 * 0.99).round() as usize]]
                }),
                bytes_per_agent_per_cycle: r.iter().map(|x| x.bytes_per_agent_per_cycle).sum::<f64>() / n,
            }
        })
        .collect()
}

/// The report as a Markdown table, methods side by side.
pub fn report_markdown(family: Family, runs: usize, seed: u64, reports: &[MethodReport]) -> String {
    let mut s = format!("# skein batch: {family:?}, {runs} cases, seed {seed}\n\n| | ");
    s += &reports.iter().map(|r| r.method.as_str()).collect::<Vec<_>>().join(" | ");
    s += " |\n|---|";
    s += &"---|".repeat(reports.len());
    s += "\n";
    let row = |name: &str, f: &dyn Fn(&MethodReport) -> String| {
        format!("| {name} | {} |\n", reports.iter().map(f).collect::<Vec<_>>().join(" | "))
    };
    s += &row("success rate", &|r| format!("{:.1} %", 100.0 * r.success_rate));
    s += &row("all targets reached", &|r| format!("{}/{}", r.all_targets, r.runs));
    s += &row("runs with a collision", &|r| r.runs_with_collision.to_string());
    s += &row("agent–agent contacts", &|r| r.agent_collisions.to_string());
    s += &row("agent–obstacle contacts", &|r| r.obstacle_contacts.to_string());
    s += &row("limit violations", &|r| r.limit_violations.to_string());
    s += &row("decision mismatches", &|r| r.decision_mismatches.to_string());
    s += &row("median time to goal (s)", &|r| r.median_time_to_goal.map_or("–".into(), |t| format!("{t:.1}")));
    s += &row("mean formation error RMS (m)", &|r| format!("{:.4}", r.mean_formation_error_rms));
    s += &row("time consensus / switching / goal seeking", &|r| {
        format!("{:.0} / {:.0} / {:.0} %", 100.0 * r.time_share[0], 100.0 * r.time_share[1], 100.0 * r.time_share[2])
    });
    s += &row("mean switches per run", &|r| format!("{:.2}", r.mean_switches));
    s += &row("cycle compute per agent, mean / p99 over runs (ms)", &|r| {
        r.cycle_ms.map_or("–".into(), |c| format!("{:.2} / {:.2}", c[0], c[1]))
    });
    s += &row("bytes per agent per cycle", &|r| format!("{:.0}", r.bytes_per_agent_per_cycle));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_cases_are_valid_deterministic_scenarios() {
        for family in [Family::Forest, Family::Corridor] {
            for i in 0..20 {
                let a = generate(family, 7, i, Method::Framework, 16);
                assert_eq!(a, generate(family, 7, i, Method::Framework, 16));
                let sc = Scenario::from_toml_str(&a.toml, std::path::Path::new("case.toml"))
                    .unwrap_or_else(|e| panic!("{family:?} case {i}: {e}\n{}", a.toml));
                assert!((4..=16).contains(&sc.n()));
                assert!(sc.cycle.is_some());
            }
        }
        assert_ne!(
            generate(Family::Forest, 7, 0, Method::Framework, 16).toml,
            generate(Family::Forest, 8, 0, Method::Framework, 16).toml
        );
    }
}
