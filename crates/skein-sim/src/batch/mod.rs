//! Batch evaluation: random scenario families run in parallel, one row of measurements per run
//! and an aggregate report (`skein batch`).
//!
//! Families (the cases themselves: [`generate_with`]; 4–16 quadrotors with the paper's limits
//! (15) and a 3 m field of view, from the west side of the world to two targets at the east
//! side): `forest`, `corridor`, `mixed` (the two alternately), `trap` (U- and L-shaped dead
//! ends), `doorway` (a door narrower than every template), `rooms` (three rooms joined by doors
//! of random widths), and `large` (24–64 quadrotors through forests and corridors in a world
//! grown with the team). Every case is deterministic in (family, seed, index), is written as an
//! ordinary scenario file (so any row can be re-run with `skein run`), and runs through the
//! same [`crate::run`] as a single scenario. Success is the team's (summary `success`: every
//! live follower at its slot around every target, no contact, no violation), never the
//! virtual leader's.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// U- and L-shaped dead ends between the start and the target.
    Trap,
    /// A door narrower than every template but wider than one vehicle.
    Doorway,
    /// Rooms joined by doors of random widths.
    Rooms,
    /// 24–64 agents through forests and corridors.
    Large,
}

impl Family {
    /// Every family, in the order `--help` lists them.
    pub const ALL: [Family; 7] =
        [Family::Forest, Family::Corridor, Family::Mixed, Family::Trap, Family::Doorway, Family::Rooms, Family::Large];

    /// The family's name on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            Family::Forest => "forest",
            Family::Corridor => "corridor",
            Family::Mixed => "mixed",
            Family::Trap => "trap",
            Family::Doorway => "doorway",
            Family::Rooms => "rooms",
            Family::Large => "large",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL.iter().find(|f| f.as_str() == s).copied().ok_or_else(|| {
            let names: Vec<&str> = Family::ALL.iter().map(|f| f.as_str()).collect();
            format!("unknown family \"{s}\" ({})", names.join(", "))
        })
    }
}

/// What runs a case: the framework or a baseline (scenario `[planner] baseline`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The framework of Sect. 3.2 with skein's additions (route guidance while goal seeking).
    Framework,
    /// The paper's cycle alone: the framework without the additions (goal seeking flies
    /// straight at the goal) — the baseline that shows what they add.
    Paper,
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
            Method::Paper => "paper",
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
            "paper" => Ok(Method::Paper),
            "consensus" => Ok(Method::Consensus),
            "mpc" => Ok(Method::Mpc),
            other => Err(format!("unknown method \"{other}\" (framework, paper, consensus, mpc)")),
        }
    }
}

mod generate;
pub use generate::{free_space_grid, generate, generate_sized, generate_with, Case, CaseOptions};

/// The measurements of one run (one CSV row). Timing columns are null in reproducible batches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchRow {
    /// Case index.
    pub index: usize,
    /// The case's kind: "forest", "corridor", "trap", ...
    pub kind: String,
    /// Forest: pillars; corridor: gap width, m.
    pub parameter: f64,
    /// Method.
    pub method: Method,
    /// Followers.
    pub agents: usize,
    /// Templates, highest priority first, joined by '+'.
    pub templates: String,
    /// The team reached every target (every live follower at its slot around it) with no
    /// collision and no limit violation.
    pub success: bool,
    /// Targets the team reached.
    pub targets_reached: usize,
    /// Agent–agent contact episodes.
    pub agent_collisions: u64,
    /// Agent–obstacle contact episodes.
    pub obstacle_contacts: u64,
    /// Limit-violation episodes.
    pub limit_violations: u64,
    /// Time the team reached the last target, s.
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
    /// Targets the virtual leader reached (not the team's result: it jumps onto targets).
    pub leader_targets_reached: usize,
    /// Targets in the case.
    pub targets_total: usize,
    /// Of the bytes, the known map's news per agent per cycle.
    pub map_bytes_per_agent_per_cycle: f64,
    /// Received messages the agents refused (admission; 0 on a fault-free run).
    pub messages_dropped: u64,
}

/// CSV header of [`BatchRow`].
pub const CSV_HEADER: &str = "index,kind,parameter,method,agents,templates,success,targets_reached,agent_collisions,obstacle_contacts,limit_violations,time_to_goal,formation_error_rms,time_consensus,time_switching,time_goal_seeking,switches,min_pair_distance,min_obstacle_clearance,max_ratio,decision_mismatches,cycle_ms_mean,cycle_ms_p99,bytes_per_agent_per_cycle,sim_time,leader_targets_reached,targets_total,map_bytes_per_agent_per_cycle,messages_dropped";

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6}"))
}

impl BatchRow {
    /// One CSV line (no newline).
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.6},{:.3},{:.3},{:.3},{},{:.6},{},{:.6},{},{},{},{:.1},{:.3},{},{},{:.1},{}",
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
            self.sim_time,
            self.leader_targets_reached,
            self.targets_total,
            self.map_bytes_per_agent_per_cycle,
            self.messages_dropped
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
    // The team's arrival (every live follower at its slot around each target), never the
    // virtual leader's.
    let success = s.success;
    Ok(BatchRow {
        index: case.index,
        kind: case.kind.to_string(),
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
        leader_targets_reached: s.leader_targets_reached,
        targets_total: s.targets_total,
        map_bytes_per_agent_per_cycle: s.map_bytes_per_agent_per_cycle,
        messages_dropped: s.messages_dropped,
    })
}

/// Runs `runs` cases of `family` from `seed` with every method in `methods`, in parallel. A run
/// already in `done` (same index and method) is taken from there instead of being flown again;
/// `on_row` is called for every run flown here, as it finishes (from the worker threads). Rows
/// come back in (index, method) order.
#[allow(clippy::too_many_arguments)]
pub fn run_batch(
    family: Family,
    runs: usize,
    seed: u64,
    methods: &[Method],
    options: &CaseOptions,
    reproducible: bool,
    done: &[BatchRow],
    on_row: impl Fn(&BatchRow) + Sync,
) -> Result<Vec<BatchRow>, ScenarioError> {
    let jobs: Vec<(usize, Method)> = (0..runs).flat_map(|i| methods.iter().map(move |m| (i, *m))).collect();
    jobs.par_iter()
        .map(|&(i, m)| {
            if let Some(r) = done.iter().find(|r| r.index == i && r.method == m) {
                return Ok(r.clone());
            }
            let case = generate_with(family, seed, i, m, options);
            let row = run_case(&case, m, reproducible)?;
            on_row(&row);
            Ok(row)
        })
        .collect()
}

/// What a batch's journal must agree on to be resumed (beyond the seed): the family, the case
/// options and whether timing columns are kept. The number of runs and the methods may differ —
/// rows are keyed by (index, method).
pub fn journal_definition(family: Family, options: &CaseOptions, reproducible: bool) -> String {
    format!("family={} options={options:?} reproducible={reproducible}", family.as_str())
}

/// The journal of a batch: one [`BatchRow`] per line.
pub type Journal = crate::journal::Journal<BatchRow>;

/// Aggregate of one method over a batch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodReport {
    /// Method.
    pub method: Method,
    /// Runs.
    pub runs: usize,
    /// Fraction of successful runs.
    pub success_rate: f64,
    /// Runs in which the team reached every target (collisions or not).
    pub all_targets: usize,
    /// Runs in which the virtual leader reached every target (it jumps onto targets: this
    /// overstates arrival and is shown only beside the team's count).
    pub leader_all_targets: usize,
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
    /// Of those, the known map's news.
    pub map_bytes_per_agent_per_cycle: f64,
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
                leader_all_targets: r.iter().filter(|x| x.leader_targets_reached == x.targets_total).count(),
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
                map_bytes_per_agent_per_cycle: r.iter().map(|x| x.map_bytes_per_agent_per_cycle).sum::<f64>() / n,
            }
        })
        .collect()
}

/// The report as a Markdown table, methods side by side.
pub fn report_markdown(family: Family, runs: usize, seed: u64, reports: &[MethodReport]) -> String {
    let mut s = format!("# skein batch: {}, {runs} cases, seed {seed}\n\n| | ", family.as_str());
    s += &reports.iter().map(|r| r.method.as_str()).collect::<Vec<_>>().join(" | ");
    s += " |\n|---|";
    s += &"---|".repeat(reports.len());
    s += "\n";
    let row = |name: &str, f: &dyn Fn(&MethodReport) -> String| {
        format!("| {name} | {} |\n", reports.iter().map(f).collect::<Vec<_>>().join(" | "))
    };
    s += &row("success rate", &|r| format!("{:.1} %", 100.0 * r.success_rate));
    s += &row("all targets reached by the team", &|r| format!("{}/{}", r.all_targets, r.runs));
    s += &row("… by the virtual leader (not a result)", &|r| format!("{}/{}", r.leader_all_targets, r.runs));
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
    s += &row("… of them the shared map's", &|r| format!("{:.0}", r.map_bytes_per_agent_per_cycle));
    s
}
