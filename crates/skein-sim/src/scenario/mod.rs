//! Scenario files: TOML in, a validated [`Scenario`] out (the ripgrep pattern: raw input is
//! resolved into a checked configuration before anything runs).
//!
//! Every field and its unit is documented in `docs/scenario-format.md`. Unknown fields are
//! rejected, numbers must be finite, and each problem is reported as one [`ScenarioError`] that
//! names the file, the field and the value.

mod checks;
pub use checks::{bytes, num, COORD_MAX, MAX_MEMORY_BYTES, MAX_OUTPUT_BYTES, NAME_MAX};
mod validate;

use validate::Ctx;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use skein_core::agent::AgentRegionParams;
use skein_core::consensus::{ConsensusLaw, SignMode};
use skein_core::cycle::{Baseline, CycleParams};
use skein_core::dynamics::{Limits, State, Vec3};
use skein_core::formation::{FormationId, FormationTemplate};
use skein_core::geometry::VPolytope;
use skein_core::graph::{AgentId, CommGraph, GraphError};
use skein_core::planner::leader::MpcSettings;
use skein_core::planner::switching::{DeadlockMonitor, SwitchSettings, TargetSet};
use skein_core::region::iris::IrisOptions;
use skein_core::region::local::{RegionSpace, RegionSpec};
use skein_core::region::sensing::MovingObstacle;
use skein_core::region::Obstacle as RegionObstacle;
use skein_core::riccati::{ConsensusGain, RiccatiError};
use skein_core::AgentParams;
use thiserror::Error;

/// A problem with an input file (scenario TOML, region-scene JSON): what and where.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is malformed or does not match the schema (unknown/missing field, wrong type).
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A value is out of range or inconsistent with others.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted path of the field, e.g. `agents[2].position`.
        field: String,
        /// What is wrong, with the value.
        message: String,
    },
}

// ---------------------------------------------------------------------------------------------
// Raw (as written) form.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    vehicle: RawVehicle,
    leader: RawLeader,
    agents: Vec<RawAgent>,
    graph: RawGraph,
    formations: Vec<RawFormation>,
    targets: RawTargets,
    control: RawControl,
    timing: RawTiming,
    simulation: RawSimulation,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
    world: Option<RawWorld>,
    regions: Option<RawRegions>,
    planner: Option<RawPlanner>,
    faults: Option<crate::faults::Faults>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlanner {
    leader: Option<String>,
    steps: Option<usize>,
    margin: Option<f64>,
    fit_margin: Option<f64>,
    #[serde(default, deserialize_with = "exact::v3_opt")]
    target_set: Option<[f64; 3]>,
    hysteresis: Option<u32>,
    assign_slots: Option<bool>,
    deadlock_window: Option<f64>,
    baseline: Option<String>,
    clearance: Option<f64>,
    route: Option<bool>,
    reform_after_bottleneck: Option<bool>,
    passage_order: Option<bool>,
    give_way: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    #[serde(deserialize_with = "exact::v3")]
    min: [f64; 3],
    #[serde(deserialize_with = "exact::v3")]
    max: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegions {
    #[serde(default)]
    space: Option<String>,
    rounds: Option<u32>,
    seed_ahead: Option<bool>,
    plot_at: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    radius: f64,
    v_max: f64,
    a_max: f64,
    j_max: f64,
    field_of_view: Option<f64>,
    sees_team: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeader {
    #[serde(deserialize_with = "exact::v3")]
    start: [f64; 3],
    v_max: f64,
    a_max: f64,
    j_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAgent {
    id: u32,
    #[serde(deserialize_with = "exact::v3")]
    position: [f64; 3],
    #[serde(default, deserialize_with = "exact::v3")]
    velocity: [f64; 3],
    #[serde(default, deserialize_with = "exact::v3")]
    acceleration: [f64; 3],
    field_of_view: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    #[serde(default, deserialize_with = "exact::edges")]
    edges: Option<Vec<[u32; 2]>>,
    comm_radius: Option<f64>,
    leader_links: Vec<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    name: String,
    priority: i32,
    #[serde(deserialize_with = "exact::v3_list")]
    offsets: Vec<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTargets {
    #[serde(deserialize_with = "exact::v3_list")]
    points: Vec<[f64; 3]>,
    reach_radius: f64,
    team_tolerance: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControl {
    epsilon: f64,
    mu: f64,
    formation: String,
    boundary_layer: Option<f64>,
    stale_after: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTiming {
    control_rate: f64,
    planner_rate: f64,
    prediction_rate: f64,
    dt1: f64,
    dt2: f64,
    dt3: f64,
    #[serde(default)]
    link_delay: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    dt: f64,
    duration: f64,
    seed: u64,
    record_rate: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
enum RawObstacle {
    Box {
        #[serde(deserialize_with = "exact::v3")]
        min: [f64; 3],
        #[serde(deserialize_with = "exact::v3")]
        max: [f64; 3],
        #[serde(default, deserialize_with = "exact::v3")]
        velocity: [f64; 3],
    },
    Polytope {
        #[serde(deserialize_with = "exact::v3_list")]
        vertices: Vec<[f64; 3]>,
        #[serde(default, deserialize_with = "exact::v3")]
        velocity: [f64; 3],
    },
    Points {
        #[serde(deserialize_with = "exact::v3_list")]
        points: Vec<[f64; 3]>,
    },
}

// ---------------------------------------------------------------------------------------------
/// Vectors with exactly three numbers: TOML arrays of another length are errors, not truncated.
mod exact {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer};

    fn three<E: serde::de::Error>(v: Vec<f64>) -> Result<[f64; 3], E> {
        <[f64; 3]>::try_from(v.as_slice())
            .map_err(|_| E::custom(format!("expected exactly 3 numbers [x, y, z], got {} ({v:?})", v.len())))
    }

    pub(super) fn v3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        three(Vec::<f64>::deserialize(d)?)
    }

    pub(super) fn v3_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
        Option::<Vec<f64>>::deserialize(d)?.map(three).transpose()
    }

    /// `[[i, j], …]`: every edge exactly two ids.
    pub(super) fn edges<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[u32; 2]>>, D::Error> {
        let Some(list) = Option::<Vec<Vec<u32>>>::deserialize(d)? else { return Ok(None) };
        list.into_iter()
            .enumerate()
            .map(|(k, e)| {
                <[u32; 2]>::try_from(e.as_slice()).map_err(|_| {
                    D::Error::custom(format!("element {k}: an edge is two agent ids [i, j], got {} ({e:?})", e.len()))
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    pub(super) fn v3_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
        Vec::<Vec<f64>>::deserialize(d)?
            .into_iter()
            .enumerate()
            .map(|(i, v)| three::<D::Error>(v).map_err(|e| D::Error::custom(format!("element {i}: {e}"))))
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Validated form.

/// An obstacle (parsed and validated now; used by the convex-region planner).
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacle {
    /// Axis-aligned box [min, max] (m), moving with constant `velocity` (m/s).
    Box {
        /// Lower corner, m.
        min: Vec3,
        /// Upper corner, m.
        max: Vec3,
        /// Constant velocity, m/s.
        velocity: Vec3,
    },
    /// Convex hull of `vertices` (m), moving with constant `velocity` (m/s).
    Polytope {
        /// Vertices, m.
        vertices: Vec<Vec3>,
        /// Constant velocity, m/s.
        velocity: Vec3,
    },
    /// A static point cloud (m).
    Points {
        /// The points, m.
        points: Vec<Vec3>,
    },
}

impl Obstacle {
    /// Its constant velocity, m/s (zero for a point cloud).
    pub fn velocity(&self) -> Vec3 {
        match self {
            Obstacle::Box { velocity, .. } | Obstacle::Polytope { velocity, .. } => *velocity,
            Obstacle::Points { .. } => Vec3::zeros(),
        }
    }
}

/// The world's bounds (m): the box every region lives in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBounds {
    /// Lower corner, m.
    pub min: Vec3,
    /// Upper corner, m.
    pub max: Vec3,
}

/// Obstacle-free regions and Algorithm 1 (the `[regions]` table).
#[derive(Debug, Clone, PartialEq)]
pub struct RegionsConfig {
    /// 3-D, or 4-D position-time over Δt3.
    pub space: RegionSpace,
    /// Rounds of Algorithm 1 per epoch.
    pub rounds: u32,
    /// Whether the second seed (leader at the end of the horizon) is used.
    pub seed_ahead: bool,
    /// Instants (s) at which the run's top view shows the fields of view and the common region.
    pub plot_at: Vec<f64>,
}

/// The defaults of the `[planner]` table — the one place they are set (docs/cycle.md's table of
/// them is checked against this by a test).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerDefaults {
    /// MPC grid steps.
    pub steps: usize,
    /// Extra distance between vehicles while planning, beyond 2r, m.
    pub margin: f64,
    /// Extra distance between a slot's ball and the region's faces, m.
    pub fit_margin: f64,
    /// r_i (m), ρ_i (m/s), κ_i (m/s²) of the sets T_i.
    pub target_set: [f64; 3],
    /// Prediction epochs before moving up in priority.
    pub hysteresis: u32,
    /// Hungarian slot assignment at a switch.
    pub assign_slots: bool,
    /// No progress for this long starts a detour of the same length, s.
    pub deadlock_window: f64,
    /// Extra obstacle clearance the planners keep beyond the vehicle radius (obstacles are
    /// inflated by r + this for the regions), m: keeps the measured clearance, a lower bound
    /// between samples, off zero.
    pub clearance: f64,
    /// Route guidance while goal seeking (off: the paper's cycle, straight at the goal).
    pub route: bool,
    /// Goal seeking through a bottleneck ends in a formation at a stage past it, not at the
    /// target (with `route`; docs/cycle.md).
    pub reform_after_bottleneck: bool,
    /// Goal-seeking agents pass single-file passages one at a time in an agreed order (with
    /// `route`; docs/cycle.md).
    pub passage_order: bool,
    /// Agents that fly their own plans give way to a jammed one, in an agreed order
    /// (docs/cycle.md).
    pub give_way: bool,
}

impl Default for PlannerDefaults {
    fn default() -> Self {
        Self {
            steps: 20,
            margin: 0.02,
            fit_margin: 0.05,
            target_set: [0.05, 0.02, 0.02],
            hysteresis: 2,
            assign_slots: false,
            deadlock_window: 1.0,
            clearance: 0.01,
            route: true,
            reform_after_bottleneck: false,
            passage_order: false,
            give_way: true,
        }
    }
}

/// One follower's initial condition.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSpec {
    /// Its id (1..=N, in order).
    pub id: AgentId,
    /// Initial state.
    pub initial: State,
    /// Its own field-of-view radius (m), if it differs from `vehicle.field_of_view`.
    pub field_of_view: Option<f64>,
}

/// Timing of the receding-horizon cycle (Sect. 3.2, Remark 1) and of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Consensus-law rate, Hz.
    pub control_rate: f64,
    /// Rate of the algorithm (regions + planners), Hz (paper: 4).
    pub planner_rate: f64,
    /// Rate of formation prediction, Hz (paper: 2).
    pub prediction_rate: f64,
    /// Communication part Δt1 of a cycle, s.
    pub dt1: f64,
    /// Motion part Δt2 of a cycle, s.
    pub dt2: f64,
    /// Prediction horizon Δt3, s (> Δt2).
    pub dt3: f64,
    /// The largest delay of a message between neighbours the cycle is timed for, s (0: the
    /// next control step). Each round of Algorithm 1 and each hop of the agreement then takes
    /// [`Timing::round_steps`] control steps, and Δt1 must hold them (docs/cycle.md, "Timing").
    pub link_delay: f64,
}

impl Timing {
    /// Control steps per round and per hop: 1 + ⌈link_delay · control_rate⌉.
    pub fn round_steps(&self) -> u32 {
        1 + (self.link_delay * self.control_rate - 1e-9).ceil().max(0.0) as u32
    }

    /// The largest link delay (s) a communication part of `commit` control steps holds for
    /// `hops` rounds and hops (None when it cannot hold them even without delay).
    pub fn largest_link_delay(&self, commit: u32, hops: u32) -> Option<f64> {
        let per = commit.checked_div(hops.max(1))?;
        (per >= 1).then(|| f64::from(per - 1) / self.control_rate)
    }
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Vehicle radius r (m): vehicles are balls; two collide when closer than 2r.
    pub vehicle_radius: f64,
    /// Field-of-view radius (m), if given.
    pub field_of_view: Option<f64>,
    /// Whether an agent's sensor sees the team's vehicles within its field of view
    /// (`vehicle.sees_team`, default true): where a vehicle whose messages do not arrive is.
    pub sees_team: bool,
    /// Follower limits (eq. 3).
    pub limits: Limits,
    /// Virtual-leader limits (eq. 15).
    pub leader_limits: Limits,
    /// The leader's start position (at rest), m.
    pub leader_start: Vec3,
    /// Followers 1..=N.
    pub agents: Vec<AgentSpec>,
    /// Communication graph.
    pub graph: CommGraph,
    /// Formation templates.
    pub formations: Vec<FormationTemplate>,
    /// The formation flown from the start.
    pub formation: FormationId,
    /// Leader targets, m.
    pub targets: Vec<Vec3>,
    /// Reaching radius of the virtual leader, m.
    pub reach_radius: f64,
    /// A target counts as reached by the team when every live follower is within this distance
    /// of its slot around it, m (`targets.team_tolerance`, default
    /// [`crate::arrival::DEFAULT_TEAM_TOLERANCE`]).
    pub team_tolerance: f64,
    /// ε of eq. (13).
    pub epsilon: f64,
    /// μ of eq. (12).
    pub mu: f64,
    /// Evaluation of the sign term.
    pub sign: SignMode,
    /// Age beyond which a neighbour report is stale, s.
    pub stale_after: f64,
    /// Riccati solution for ε.
    pub gain: ConsensusGain,
    /// Cycle timing.
    pub timing: Timing,
    /// Plant integration and safety-check step, s (divides the control period).
    pub dt: f64,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed for every random choice of the run.
    pub seed: u64,
    /// Rate at which trajectory.csv rows are written, Hz.
    pub record_rate: f64,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// World bounds (required with `[regions]`).
    pub world: Option<WorldBounds>,
    /// Regions (None: no regions are grown).
    pub regions: Option<RegionsConfig>,
    /// The receding-horizon cycle with the MPC planners (`[planner]` with leader = "mpc").
    pub cycle: Option<CycleParams>,
    /// Network and agent faults (`[faults]`; none by default).
    pub faults: crate::faults::Faults,
    /// Extra obstacle clearance of the planners beyond the vehicle radius (`planner.clearance`),
    /// m; 0 without the cycle.
    pub planning_clearance: f64,
}

/// The dotted field a TOML error points at (`simulation.seed`), from the key on the error's line
/// and the nearest table header above it; `None` if the line holds no `key = value`.
fn field_at(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let here = lines.get(line.checked_sub(1)?)?.trim();
    if here.starts_with('[') {
        return Some(here.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    }
    let key = here.split_once('=')?.0.trim();
    if key.is_empty() || key.starts_with('#') {
        return None;
    }
    let table = lines[..line - 1].iter().rev().map(|l| l.trim()).find(|l| l.starts_with('['));
    Some(match table {
        Some(t) => format!("{}.{key}", t.trim_matches(|c| c == '[' || c == ']').trim()),
        None => key.to_string(),
    })
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates scenario TOML; `path` is only used in error messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            let message = e.message().trim().replace('\n', " ");
            let message = match field_at(text, line) {
                Some(f) => format!("{f}: {message}"),
                None => message,
            };
            ScenarioError::Parse { path: path.to_path_buf(), line, column, message }
        })?;
        let c = Ctx { path };
        let sc = Self::validate(raw, &c)?;
        c.size(&sc)?;
        // A hold's alarm must stop the team before two vehicles can close the gap between their
        // slots (docs/cycle.md, "Timing"): a longer link delay makes the alarm slower.
        if sc.cycle.is_some() && sc.timing.link_delay > 0.0 && sc.hold_closing() > 0.5 * sc.formation_slack() {
            return Err(c.err(
                "timing.link_delay",
                format!(
                    "{} s: a hold's alarm then takes {:.3} s to reach the team ({} hops of {} control steps), in which two \
                     vehicles can close in by {:.3} m (jerk {} m/s³), more than half the smallest gap between slots \
                     beyond 2r ({:.3} m): consensus flight is not safe at this delay; the largest admitted is {}",
                    sc.timing.link_delay,
                    sc.alarm_reach(),
                    sc.diameter(),
                    sc.timing.round_steps(),
                    sc.hold_closing(),
                    sc.limits.j_max,
                    sc.formation_slack(),
                    sc.largest_safe_link_delay().map_or("none".to_string(), |d| format!("{} s", num(d)))
                ),
            ));
        }
        // What every agent will run on passes the core's own check too (the library's rules,
        // not a second copy of them here).
        for a in &sc.agents {
            sc.agent_params(a.id).validate().map_err(|e| c.err(format!("agents[{}]", a.id.index()), e.to_string()))?;
        }
        Ok(sc)
    }

    /// The same scenario with another ε (the gain of eq. 13 is solved again).
    pub fn with_epsilon(&self, epsilon: f64) -> Result<Self, RiccatiError> {
        let mut s = self.clone();
        s.gain = ConsensusGain::triple_integrator(epsilon)?;
        s.epsilon = epsilon;
        Ok(s)
    }

    /// Number of followers N.
    pub fn n(&self) -> usize {
        self.agents.len()
    }

    /// The largest message delay (delay + jitter, s) the cycle is timed for: `timing.link_delay`
    /// rounded up to whole control steps. A message delayed longer misses its round of
    /// Algorithm 1, no common region is known complete, and every commit is held.
    pub fn tolerated_delay(&self) -> f64 {
        f64::from(self.timing.round_steps() - 1) * self.control_period()
    }

    /// The largest `timing.link_delay` (s) this scenario's Δt1 admits for its rounds of
    /// Algorithm 1 and the graph's diameter (None without the cycle).
    pub fn admitted_link_delay(&self) -> Option<f64> {
        let (c, r) = (self.cycle.as_ref()?, self.regions.as_ref()?);
        self.timing.largest_link_delay(c.commit_steps, r.rounds + self.diameter())
    }

    /// The largest message delay (s) under which the decentralised fallback makes progress
    /// (agent/fallback.rs; None without the cycle): a plan sent at a commit must reach every
    /// agent within the graph's diameter before the commit at which the others plan again,
    /// each hop taking one control step plus the delay in whole steps, or they keep their plans
    /// (each ending at rest). On a slow link the own paths stand for up to
    /// [`skein_core::agent::max_period`] epochs (agent/pacing.rs), and so the bound.
    pub fn fallback_delay(&self) -> Option<f64> {
        let c = self.cycle.as_ref()?;
        let h = self.control_period();
        let period = 1.0 / self.timing.planner_rate;
        let epoch = (period / h).round() as u64;
        let stand = skein_core::agent::max_period(c.switch.mpc.horizon, period);
        let per_hop = (stand * epoch) / u64::from(self.diameter().max(1));
        (per_hop >= 1).then(|| (per_hop - 1) as f64 * h)
    }

    /// How long a hold's alarm takes to reach every agent, s: the graph's diameter in hops of
    /// `timing.round_steps()` control steps each, plus the step it is raised in.
    pub fn alarm_reach(&self) -> f64 {
        f64::from(self.diameter() * self.timing.round_steps() + 1) * self.control_period()
    }

    /// How far two vehicles of a formation can close in on each other while a hold's alarm
    /// reaches the team, m: one brakes, the other still accelerates, each with its jerk at j_max
    /// from equal states, for [`Scenario::alarm_reach`]: 2 · j_max·T³/6.
    pub fn hold_closing(&self) -> f64 {
        self.limits.j_max * self.alarm_reach().powi(3) / 3.0
    }

    /// The smallest gap between two vehicles at their slots beyond contact, m: the smallest slot
    /// spacing of any template less 2r.
    pub fn formation_slack(&self) -> f64 {
        self.formations.iter().map(|f| f.min_slot_spacing()).fold(f64::INFINITY, f64::min) - 2.0 * self.vehicle_radius
    }

    /// The largest `timing.link_delay` (s) for which [`Scenario::hold_closing`] stays within half
    /// of [`Scenario::formation_slack`] (None: not even without delay).
    pub fn largest_safe_link_delay(&self) -> Option<f64> {
        let h = self.control_period();
        let t = (1.5 * self.formation_slack() / self.limits.j_max).cbrt();
        let q = ((t / h - 1.0) / f64::from(self.diameter().max(1))).floor();
        (q >= 1.0).then_some((q - 1.0) * h)
    }

    /// The graph's diameter, hops.
    pub fn diameter(&self) -> u32 {
        (0..self.n())
            .flat_map(|i| self.graph.hops_from(skein_core::AgentId::from_index(i)))
            .flatten()
            .max()
            .unwrap_or(0) as u32
    }

    /// The control period 1/control_rate, s.
    pub fn control_period(&self) -> f64 {
        1.0 / self.timing.control_rate
    }

    /// Plant sub-steps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period() / self.dt).round() as usize
    }

    /// Control steps between two recorded rows.
    pub fn record_every(&self) -> usize {
        (self.timing.control_rate / self.record_rate).round() as usize
    }

    /// Number of control steps in the run.
    pub fn steps(&self) -> usize {
        (self.duration * self.timing.control_rate).round() as usize
    }

    /// The consensus law of eq. (12) for this scenario.
    pub fn law(&self) -> ConsensusLaw {
        ConsensusLaw::new(&self.gain, self.mu, self.leader_limits.j_max, self.limits.j_max, self.sign)
    }

    /// The field-of-view radius of follower `id`, m (its own, or the vehicle's).
    pub fn fov_of(&self, id: AgentId) -> f64 {
        self.agents.get(id.index()).and_then(|a| a.field_of_view).or(self.field_of_view).unwrap_or(0.0)
    }

    /// The parameters of follower `id`.
    pub fn agent_params(&self, id: AgentId) -> AgentParams {
        AgentParams {
            id,
            limits: self.limits,
            leader_limits: self.leader_limits,
            neighbours: self.graph.neighbours(id).to_vec(),
            leader_link: self.graph.has_leader_link(id),
            formations: self.formations.clone(),
            formation: self.formation,
            law: self.law(),
            leader_start: self.leader_start,
            targets: self.targets.clone(),
            reach_radius: self.reach_radius,
            planner_period: 1.0 / self.timing.planner_rate,
            stale_after: self.stale_after,
            regions: self.regions.as_ref().zip(self.world.as_ref()).map(|(r, w)| AgentRegionParams {
                spec: RegionSpec {
                    space: r.space,
                    bounds_min: w.min,
                    bounds_max: w.max,
                    fov_radius: self.fov_of(id),
                    iris: IrisOptions::default(),
                    // The cycle's planners run at the region's faces; a centimetre more keeps the
                    // measured clearance (a lower bound between samples) off zero.
                    inflate: self.vehicle_radius + self.planning_clearance,
                },
                period: 1.0 / self.timing.planner_rate,
                rounds: r.rounds,
                seed_ahead: r.seed_ahead,
                horizon: self.timing.dt3,
                vehicle_radius: self.vehicle_radius,
                round_steps: self.timing.round_steps(),
            }),
            cycle: self.cycle,
        }
    }

    /// The obstacles as the sensing model takes them: polytopes (with faces, at t = 0, moving
    /// with their velocity) and the static points of every point cloud.
    pub fn sensing_obstacles(&self) -> (Vec<MovingObstacle>, Vec<Vec3>) {
        let mut polys = Vec::new();
        let mut points = Vec::new();
        for o in &self.obstacles {
            match o {
                Obstacle::Box { min, max, velocity } => {
                    polys.push(MovingObstacle { shape: RegionObstacle::from_box(min, max), velocity: *velocity })
                }
                Obstacle::Polytope { vertices, velocity } => {
                    let hull = VPolytope::new(vertices.clone());
                    let faces = hull.facets().ok();
                    polys.push(MovingObstacle { shape: RegionObstacle { hull, faces }, velocity: *velocity });
                }
                Obstacle::Points { points: p } => points.extend_from_slice(p),
            }
        }
        (polys, points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
        Scenario::from_toml_str(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
    }

    #[test]
    fn agent_params_carry_the_scenario_once() {
        let sc = shipped("paper.toml");
        let p = sc.agent_params(AgentId(2));
        assert_eq!(p.planner_period, 1.0 / sc.timing.planner_rate);
        assert_eq!(p.neighbours, vec![AgentId(1), AgentId(3)], "the ring 1-2-3-4-1");
        let r = p.regions.clone().expect("regions");
        assert_eq!(r.period, p.planner_period, "one epoch per planner period");
        assert_eq!(r.spec.inflate, sc.vehicle_radius + PlannerDefaults::default().clearance);
        let c = p.cycle.expect("cycle");
        assert_eq!(c.commit_steps as f64 * c.control_period, sc.timing.dt1, "the commit at Δt1");
        assert_eq!(p.validate(), Ok(()));
    }

    /// docs/cycle.md's table of `[planner]` defaults says what the code does.
    #[test]
    fn the_documented_planner_defaults_are_the_code_s() {
        let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/cycle.md")).unwrap();
        let row = |key: &str| -> String {
            let line = doc.lines().find(|l| l.starts_with(&format!("| `{key}` |"))).unwrap_or_else(|| panic!("{key}"));
            line.split('|').nth(2).unwrap().trim().to_string()
        };
        let d = PlannerDefaults::default();
        assert_eq!(row("steps"), d.steps.to_string());
        assert_eq!(row("margin"), format!("{} m", d.margin));
        assert_eq!(row("fit_margin"), format!("{} m", d.fit_margin));
        assert_eq!(row("target_set"), format!("{:?}", d.target_set));
        assert_eq!(row("hysteresis"), d.hysteresis.to_string());
        assert_eq!(row("assign_slots"), d.assign_slots.to_string());
        assert_eq!(row("deadlock_window"), format!("{:.1} s", d.deadlock_window));
        assert_eq!(row("clearance"), format!("{} m", d.clearance));
        assert_eq!(row("route"), d.route.to_string());
        assert_eq!(row("reform_after_bottleneck"), d.reform_after_bottleneck.to_string());
        assert_eq!(row("passage_order"), d.passage_order.to_string());
        assert_eq!(row("give_way"), d.give_way.to_string());
    }

    #[test]
    fn the_planning_clearance_is_a_setting() {
        let text =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")).unwrap();
        let sc = Scenario::from_toml_str(
            &text.replace("leader = \"mpc\"", "leader = \"mpc\"\nclearance = 0.03"),
            Path::new("p.toml"),
        )
        .unwrap();
        assert_eq!(sc.agent_params(AgentId(1)).regions.unwrap().spec.inflate, sc.vehicle_radius + 0.03);
        let bad = Scenario::from_toml_str(
            &text.replace("leader = \"mpc\"", "leader = \"mpc\"\nclearance = -1.0"),
            Path::new("p.toml"),
        );
        assert!(bad.unwrap_err().to_string().contains("planner.clearance: must be in [0, 1] m, got -1"));
    }

    #[test]
    fn every_shipped_scenario_parses_and_its_agents_validate() {
        for name in ["paper.toml", "free-space.toml", "forest16.toml", "regions.toml"] {
            let sc = shipped(name);
            for a in &sc.agents {
                assert_eq!(sc.agent_params(a.id).validate(), Ok(()), "{name} agent {}", a.id.0);
            }
        }
    }
}
