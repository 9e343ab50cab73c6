//! Scenario files: TOML in, a validated [`Scenario`] out (the ripgrep pattern: raw input is
//! resolved into a checked configuration before anything runs).
//!
//! Every field and its unit is documented in `docs/scenario-format.md`. Unknown fields are
//! rejected, numbers must be finite, and each problem is reported as one [`ScenarioError`] that
//! names the file, the field and the value.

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
    target_set: Option<[f64; 3]>,
    hysteresis: Option<u32>,
    assign_slots: Option<bool>,
    deadlock_window: Option<f64>,
    baseline: Option<String>,
    clearance: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    min: [f64; 3],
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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeader {
    start: [f64; 3],
    v_max: f64,
    a_max: f64,
    j_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAgent {
    id: u32,
    position: [f64; 3],
    #[serde(default)]
    velocity: [f64; 3],
    #[serde(default)]
    acceleration: [f64; 3],
    field_of_view: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    edges: Option<Vec<[u32; 2]>>,
    comm_radius: Option<f64>,
    leader_links: Vec<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    name: String,
    priority: i32,
    offsets: Vec<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTargets {
    points: Vec<[f64; 3]>,
    reach_radius: f64,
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
        min: [f64; 3],
        max: [f64; 3],
        #[serde(default)]
        velocity: [f64; 3],
    },
    Polytope {
        vertices: Vec<[f64; 3]>,
        #[serde(default)]
        velocity: [f64; 3],
    },
    Points {
        points: Vec<[f64; 3]>,
    },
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
    /// Reaching radius, m.
    pub reach_radius: f64,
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

struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn err(&self, field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { path: self.path.to_path_buf(), field: field.into(), message: message.into() }
    }
    fn finite(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be > 0, got {v}")))
        }
    }
    fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vec3, ScenarioError> {
        for (k, c) in v.iter().enumerate() {
            if !c.is_finite() {
                return Err(self.err(format!("{field}[{k}]"), format!("must be a finite number, got {c}")));
            }
        }
        Ok(Vec3::new(v[0], v[1], v[2]))
    }
    /// A list of vectors, each checked as `{field}[k]`.
    fn vec3s(&self, field: &str, vs: &[[f64; 3]]) -> Result<Vec<Vec3>, ScenarioError> {
        vs.iter().enumerate().map(|(k, v)| self.vec3(&format!("{field}[{k}]"), *v)).collect()
    }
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
        // What every agent will run on passes the core's own check too (the library's rules,
        // not a second copy of them here).
        for a in &sc.agents {
            sc.agent_params(a.id).validate().map_err(|e| c.err(format!("agents[{}]", a.id.index()), e.to_string()))?;
        }
        Ok(sc)
    }

    fn validate(raw: RawScenario, c: &Ctx<'_>) -> Result<Self, ScenarioError> {
        if raw.name.trim().is_empty() {
            return Err(c.err("name", "must not be empty"));
        }
        // Vehicle and leader limits.
        let v = &raw.vehicle;
        let vehicle_radius = c.positive("vehicle.radius", v.radius)?;
        let limits = Limits {
            v_max: c.positive("vehicle.v_max", v.v_max)?,
            a_max: c.positive("vehicle.a_max", v.a_max)?,
            j_max: c.positive("vehicle.j_max", v.j_max)?,
        };
        let field_of_view = v.field_of_view.map(|f| c.positive("vehicle.field_of_view", f)).transpose()?;
        let l = &raw.leader;
        let leader_limits = Limits {
            v_max: c.positive("leader.v_max", l.v_max)?,
            a_max: c.positive("leader.a_max", l.a_max)?,
            j_max: c.positive("leader.j_max", l.j_max)?,
        };
        for (name, lv, fv) in [
            ("v_max", leader_limits.v_max, limits.v_max),
            ("a_max", leader_limits.a_max, limits.a_max),
            ("j_max", leader_limits.j_max, limits.j_max),
        ] {
            if lv >= fv {
                return Err(c.err(
                    format!("leader.{name}"),
                    format!("the leader's limit must be below the followers' (Sect. 4.2): leader {lv} >= vehicle {fv}"),
                ));
            }
        }
        let leader_start = c.vec3("leader.start", l.start)?;

        // Agents: ids must be exactly 1..=N (any order in the file; sorted here).
        if raw.agents.is_empty() {
            return Err(c.err("agents", "at least one agent is required"));
        }
        let n = raw.agents.len();
        let mut agents: Vec<Option<AgentSpec>> = vec![None; n];
        for (k, a) in raw.agents.iter().enumerate() {
            let f = format!("agents[{k}]");
            if a.id == 0 || a.id as usize > n {
                return Err(
                    c.err(format!("{f}.id"), format!("ids must be 1..={n} (0 is the virtual leader), got {}", a.id))
                );
            }
            let slot = &mut agents[a.id as usize - 1];
            if slot.is_some() {
                return Err(c.err(format!("{f}.id"), format!("duplicate agent id {}", a.id)));
            }
            let initial = State {
                p: c.vec3(&format!("{f}.position"), a.position)?,
                v: c.vec3(&format!("{f}.velocity"), a.velocity)?,
                a: c.vec3(&format!("{f}.acceleration"), a.acceleration)?,
            };
            if initial.v.norm() > limits.v_max {
                return Err(c.err(
                    format!("{f}.velocity"),
                    format!("speed {} exceeds vehicle.v_max {}", initial.v.norm(), limits.v_max),
                ));
            }
            if initial.a.norm() > limits.a_max {
                return Err(c.err(
                    format!("{f}.acceleration"),
                    format!("norm {} exceeds vehicle.a_max {}", initial.a.norm(), limits.a_max),
                ));
            }
            let fov = a
                .field_of_view
                .map(|f| c.positive(&format!("agents[{k}].field_of_view"), f))
                .transpose()?
                .filter(|f| *f > vehicle_radius)
                .map(Ok)
                .or_else(|| {
                    a.field_of_view.map(|f| {
                        Err(c.err(
                            format!("agents[{k}].field_of_view"),
                            format!("{f} m must exceed the vehicle radius {vehicle_radius} m"),
                        ))
                    })
                })
                .transpose()?;
            *slot = Some(AgentSpec { id: AgentId(a.id), initial, field_of_view: fov });
        }
        let agents: Vec<AgentSpec> =
            agents.into_iter().map(|a| a.expect("every id 1..=n filled: n distinct ids in range")).collect();
        for i in 0..n {
            for j in (i + 1)..n {
                let d = (agents[i].initial.p - agents[j].initial.p).norm();
                if d < 2.0 * vehicle_radius {
                    return Err(c.err(
                        "agents",
                        format!(
                            "agents {} and {} start {d} m apart, closer than 2 * vehicle.radius = {}",
                            i + 1,
                            j + 1,
                            2.0 * vehicle_radius
                        ),
                    ));
                }
            }
        }

        // Graph.
        let g = &raw.graph;
        let graph_err = |e: GraphError| match e {
            GraphError::UnknownAgent(..) | GraphError::SelfLoop(_) => c.err("graph.edges", e.to_string()),
            GraphError::NoLeaderLink => c.err("graph.leader_links", e.to_string()),
            GraphError::Disconnected(_) => c.err("graph", e.to_string()),
            GraphError::MuTooSmall { .. } => c.err("control.mu", e.to_string()),
        };
        for (k, &id) in g.leader_links.iter().enumerate() {
            if id == 0 || id as usize > n {
                return Err(c.err(format!("graph.leader_links[{k}]"), format!("must name an agent 1..={n}, got {id}")));
            }
        }
        let graph = match (&g.edges, g.comm_radius) {
            (Some(_), Some(_)) => return Err(c.err("graph", "give either edges or comm_radius, not both")),
            (None, None) => return Err(c.err("graph", "give edges = [[i, j], ...] or comm_radius (m)")),
            (Some(edges), None) => {
                let e: Vec<(u32, u32)> = edges.iter().map(|&[i, j]| (i, j)).collect();
                CommGraph::from_edges(n, &e, &g.leader_links).map_err(graph_err)?
            }
            (None, Some(r)) => {
                let r = c.positive("graph.comm_radius", r)?;
                let p: Vec<Vec3> = agents.iter().map(|a| a.initial.p).collect();
                CommGraph::from_radius(&p, r, &g.leader_links).map_err(graph_err)?
            }
        };

        // Formations.
        if raw.formations.is_empty() {
            return Err(c.err("formations", "at least one formation template is required"));
        }
        let mut formations = Vec::new();
        for (k, f) in raw.formations.iter().enumerate() {
            let field = format!("formations[{k}]");
            if f.name.trim().is_empty() {
                return Err(c.err(format!("{field}.name"), "must not be empty"));
            }
            if formations.iter().any(|o: &FormationTemplate| o.name == f.name) {
                return Err(c.err(format!("{field}.name"), format!("duplicate formation name {:?}", f.name)));
            }
            if f.offsets.len() != n {
                return Err(c.err(
                    format!("{field}.offsets"),
                    format!("has {} offsets but there are {n} agents", f.offsets.len()),
                ));
            }
            let offsets = c.vec3s(&format!("{field}.offsets"), &f.offsets)?;
            let t = FormationTemplate { name: f.name.clone(), priority: f.priority, offsets };
            let spacing = t.min_slot_spacing();
            if spacing < 2.0 * vehicle_radius {
                return Err(c.err(
                    format!("{field}.offsets"),
                    format!("slots {spacing} m apart are closer than 2 * vehicle.radius = {}", 2.0 * vehicle_radius),
                ));
            }
            formations.push(t);
        }

        // Targets.
        let t = &raw.targets;
        if t.points.is_empty() {
            return Err(c.err("targets.points", "at least one target is required"));
        }
        let targets = c.vec3s("targets.points", &t.points)?;
        let reach_radius = c.positive("targets.reach_radius", t.reach_radius)?;

        // Control.
        let ctl = &raw.control;
        let epsilon = c.positive("control.epsilon", ctl.epsilon)?;
        let mu = c.positive("control.mu", ctl.mu)?;
        graph.check_mu(mu).map_err(graph_err)?;
        let formation = match formations.iter().position(|f| f.name == ctl.formation) {
            Some(k) => FormationId(k as u32),
            None => {
                let names: Vec<&str> = formations.iter().map(|f| f.name.as_str()).collect();
                return Err(c.err(
                    "control.formation",
                    format!("unknown formation {:?}; templates are {names:?}", ctl.formation),
                ));
            }
        };
        let sign = match ctl.boundary_layer {
            None => SignMode::Exact,
            Some(w) => SignMode::BoundaryLayer { width: c.positive("control.boundary_layer", w)? },
        };
        let gain = ConsensusGain::triple_integrator(epsilon)
            .map_err(|e: RiccatiError| c.err("control.epsilon", e.to_string()))?;

        // Timing.
        let tm = &raw.timing;
        let timing = Timing {
            control_rate: c.positive("timing.control_rate", tm.control_rate)?,
            planner_rate: c.positive("timing.planner_rate", tm.planner_rate)?,
            prediction_rate: c.positive("timing.prediction_rate", tm.prediction_rate)?,
            dt1: c.positive("timing.dt1", tm.dt1)?,
            dt2: c.positive("timing.dt2", tm.dt2)?,
            dt3: c.positive("timing.dt3", tm.dt3)?,
        };
        if timing.dt3 <= timing.dt2 {
            return Err(c.err(
                "timing.dt3",
                format!(
                    "the horizon must exceed the motion part (Remark 1): dt3 = {} <= dt2 = {}",
                    timing.dt3, timing.dt2
                ),
            ));
        }
        let cycle = 1.0 / timing.planner_rate;
        if ((timing.dt1 + timing.dt2) - cycle).abs() > 1e-9 * cycle {
            return Err(c.err(
                "timing.dt2",
                format!("one cycle is dt1 + dt2 = {} s but 1 / planner_rate = {cycle} s", timing.dt1 + timing.dt2),
            ));
        }
        if timing.prediction_rate > timing.planner_rate {
            return Err(c.err(
                "timing.prediction_rate",
                format!(
                    "formations are predicted at most once per cycle: {} Hz > planner_rate {} Hz",
                    timing.prediction_rate, timing.planner_rate
                ),
            ));
        }
        let stale_after = match ctl.stale_after {
            Some(s) => c.positive("control.stale_after", s)?,
            // Ten control periods (50 ms at 200 Hz): eq. (12) extrapolates a report by its age
            // with the jerk it carries, which holds for a few periods, not for the 100 ms of a slow
            // link — on a dense graph (16 agents, up to 8 neighbours) the law then oscillates and
            // diverges. Left out, a late neighbour leaves the agent tracking the leader alone.
            None => (10.0 / timing.control_rate).min(2.0 * cycle),
        };

        // Simulation.
        let s = &raw.simulation;
        let dt = c.positive("simulation.dt", s.dt)?;
        let duration = c.positive("simulation.duration", s.duration)?;
        let control_period = 1.0 / timing.control_rate;
        let ratio = control_period / dt;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "simulation.dt",
                format!("must divide the control period 1/control_rate = {control_period} s, got {dt}"),
            ));
        }
        let planner_ratio = cycle / control_period;
        if (planner_ratio - planner_ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "timing.planner_rate",
                format!("the cycle {cycle} s must be a whole number of control periods ({control_period} s)"),
            ));
        }
        let record_rate = match s.record_rate {
            Some(r) => c.positive("simulation.record_rate", r)?,
            None => timing.control_rate.min(50.0),
        };
        let rec_ratio = timing.control_rate / record_rate;
        if record_rate > timing.control_rate || (rec_ratio - rec_ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "simulation.record_rate",
                format!("must divide control_rate {} Hz, got {record_rate}", timing.control_rate),
            ));
        }
        if duration / control_period > 1e8 {
            return Err(c.err("simulation.duration", format!("{duration} s is more than 1e8 control periods")));
        }

        // Obstacles.
        let mut obstacles = Vec::new();
        for (k, o) in raw.obstacles.iter().enumerate() {
            let f = format!("obstacles[{k}]");
            obstacles.push(match o {
                RawObstacle::Box { min, max, velocity } => {
                    let (lo, hi) = (c.vec3(&format!("{f}.min"), *min)?, c.vec3(&format!("{f}.max"), *max)?);
                    for ax in 0..3 {
                        if lo[ax] >= hi[ax] {
                            return Err(c.err(
                                format!("{f}.max[{ax}]"),
                                format!("must exceed min[{ax}] = {}, got {}", lo[ax], hi[ax]),
                            ));
                        }
                    }
                    Obstacle::Box { min: lo, max: hi, velocity: c.vec3(&format!("{f}.velocity"), *velocity)? }
                }
                RawObstacle::Polytope { vertices, velocity } => {
                    if vertices.len() < 4 {
                        return Err(c.err(
                            format!("{f}.vertices"),
                            format!("a 3-D polytope needs at least 4 vertices, got {}", vertices.len()),
                        ));
                    }
                    let vs = c.vec3s(&format!("{f}.vertices"), vertices)?;
                    if VPolytope::new(vs.clone()).facets().is_err() {
                        return Err(c.err(format!("{f}.vertices"), "are coplanar: the polytope has no interior"));
                    }
                    Obstacle::Polytope { vertices: vs, velocity: c.vec3(&format!("{f}.velocity"), *velocity)? }
                }
                RawObstacle::Points { points } => {
                    if points.is_empty() {
                        return Err(c.err(format!("{f}.points"), "must not be empty"));
                    }
                    let ps = c.vec3s(&format!("{f}.points"), points)?;
                    Obstacle::Points { points: ps }
                }
            });
        }

        // World bounds and regions.
        let world = match &raw.world {
            None => None,
            Some(w) => {
                let (lo, hi) = (c.vec3("world.min", w.min)?, c.vec3("world.max", w.max)?);
                for ax in 0..3 {
                    if lo[ax] >= hi[ax] {
                        return Err(c.err(
                            format!("world.max[{ax}]"),
                            format!("must exceed min[{ax}] = {}, got {}", lo[ax], hi[ax]),
                        ));
                    }
                }
                let inside = |p: &Vec3| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
                if !inside(&leader_start) {
                    return Err(c.err("leader.start", "must lie inside the world bounds"));
                }
                for (k, tp) in targets.iter().enumerate() {
                    if !inside(tp) {
                        return Err(c.err(format!("targets.points[{k}]"), "must lie inside the world bounds"));
                    }
                }
                for (k, a) in agents.iter().enumerate() {
                    if !inside(&a.initial.p) {
                        return Err(c.err(format!("agents[{k}].position"), "must lie inside the world bounds"));
                    }
                }
                Some(WorldBounds { min: lo, max: hi })
            }
        };
        let regions = match &raw.regions {
            None => None,
            Some(r) => {
                let Some(w) = world else {
                    return Err(c.err("regions", "needs a [world] table with the bounds min, max"));
                };
                let Some(fov) = field_of_view else {
                    return Err(c.err("regions", "needs vehicle.field_of_view (the sensing radius, m)"));
                };
                let diag = (w.max - w.min).norm();
                if fov > 100.0 * diag {
                    return Err(c.err(
                        "vehicle.field_of_view",
                        format!("{fov} m is more than 100x the world's diagonal ({diag:.3} m)"),
                    ));
                }
                if fov <= vehicle_radius {
                    return Err(c.err(
                        "vehicle.field_of_view",
                        format!("{fov} m must exceed the vehicle radius {vehicle_radius} m"),
                    ));
                }
                let space = match r.space.as_deref() {
                    None | Some("space") => RegionSpace::Space,
                    Some("position_time") => RegionSpace::PositionTime { tau: timing.dt3 },
                    Some(other) => {
                        return Err(
                            c.err("regions.space", format!("must be \"space\" or \"position_time\", got \"{other}\""))
                        )
                    }
                };
                // Default rounds: the largest hop distance within any connected part.
                let diameter =
                    (0..n).flat_map(|i| graph.hops_from(AgentId::from_index(i))).flatten().max().unwrap_or(0) as u32;
                let rounds = match r.rounds {
                    Some(k) if k > 1000 => {
                        return Err(c.err("regions.rounds", format!("at most 1000, got {k}")));
                    }
                    Some(k) => k,
                    None => diameter,
                };
                let plot_at = r.plot_at.clone().unwrap_or_else(|| vec![0.0, duration / 2.0]);
                for (k, t) in plot_at.iter().enumerate() {
                    if !t.is_finite() || *t < 0.0 || *t > duration {
                        return Err(
                            c.err(format!("regions.plot_at[{k}]"), format!("must be in [0, {duration}] s, got {t}"))
                        );
                    }
                }
                Some(RegionsConfig { space, rounds, seed_ahead: r.seed_ahead.unwrap_or(true), plot_at })
            }
        };
        let mut regions = regions;
        let defaults = PlannerDefaults::default();
        let planning_clearance = match raw.planner.as_ref().and_then(|p| p.clearance) {
            Some(v) if !(v.is_finite() && (0.0..=1.0).contains(&v)) => {
                return Err(c.err("planner.clearance", format!("must be in [0, 1] m, got {v}")))
            }
            v => v.unwrap_or(defaults.clearance),
        };
        let cycle = match &raw.planner {
            None => None,
            Some(pl) => match pl.leader.as_deref() {
                None | Some("mpc") => {
                    let Some(rc) = regions.as_mut() else {
                        return Err(
                            c.err("planner", "the MPC cycle needs a [regions] table (it plans inside the regions)")
                        );
                    };
                    let period = 1.0 / timing.planner_rate;
                    let h = 1.0 / timing.control_rate;
                    let per_epoch = period / h;
                    if (per_epoch - per_epoch.round()).abs() > 1e-6 {
                        return Err(c.err(
                            "timing.planner_rate",
                            format!("the control rate ({} Hz) must be a multiple of it", timing.control_rate),
                        ));
                    }
                    let commit = (timing.dt1 / h).round() as u32;
                    let diameter =
                        (0..n).flat_map(|i| graph.hops_from(AgentId::from_index(i))).flatten().max().unwrap_or(0)
                            as u32;
                    if commit < rc.rounds + diameter || commit as f64 >= per_epoch {
                        return Err(c.err(
                            "timing.dt1",
                            format!(
                                "the communication part must hold {} rounds of Algorithm 1 and {diameter} of agreement \
                                 ({} control steps of {h} s) within one cycle of {period} s, got {} s",
                                rc.rounds,
                                rc.rounds + diameter,
                                timing.dt1
                            ),
                        ));
                    }
                    let steps = pl.steps.unwrap_or(defaults.steps);
                    // The leader's plans start Δt1 into the epoch and span Δt3; switching plans
                    // span `steps` half-cycles from the commit instant.
                    if let RegionSpace::PositionTime { tau } = &mut rc.space {
                        *tau = timing.dt1 + timing.dt3.max(steps as f64 * period / 2.0);
                    }
                    if !(2..=200).contains(&steps) {
                        return Err(c.err("planner.steps", format!("must be in 2..=200, got {steps}")));
                    }
                    let margin = match pl.margin {
                        Some(m) if !(m.is_finite() && m >= 0.0) => {
                            return Err(c.err("planner.margin", format!("must be >= 0 m, got {m}")))
                        }
                        m => m.unwrap_or(defaults.margin),
                    };
                    let fit_margin = match pl.fit_margin {
                        Some(m) if !(m.is_finite() && m >= 0.0) => {
                            return Err(c.err("planner.fit_margin", format!("must be >= 0 m, got {m}")))
                        }
                        m => m.unwrap_or(defaults.fit_margin),
                    };
                    let ts = pl.target_set.unwrap_or(defaults.target_set);
                    for (k, v) in ts.iter().enumerate() {
                        c.positive(&format!("planner.target_set[{k}]"), *v)?;
                    }
                    let window =
                        c.positive("planner.deadlock_window", pl.deadlock_window.unwrap_or(defaults.deadlock_window))?;
                    let leader_mpc = MpcSettings { steps, horizon: timing.dt3, ..MpcSettings::default() };
                    let mut switch = SwitchSettings::default();
                    // Pieces of half a cycle: every re-plan starts on the previous plan's grid
                    // (the corridors' recursive feasibility needs it), every piece is a whole
                    // number of control periods (so the plant flies the plan exactly), and
                    // neighbours in a line moving along it stay apart over a piece.
                    let half = per_epoch.round() / 2.0;
                    if (half - half.round()).abs() > 1e-9 {
                        return Err(c.err(
                            "timing.control_rate",
                            format!(
                                "the switching planner's pieces are half a cycle: the control rate must be \
                                 an even multiple of the planner rate, got {} and {} Hz",
                                timing.control_rate, timing.planner_rate
                            ),
                        ));
                    }
                    switch.mpc.steps = steps;
                    switch.mpc.horizon = steps as f64 * period / 2.0;
                    Some(CycleParams {
                        leader_mpc,
                        switch,
                        target_set: TargetSet { radius: ts[0], speed: ts[1], accel: ts[2] },
                        radius: vehicle_radius,
                        margin,
                        fit_margin,
                        commit_steps: commit,
                        control_period: h,
                        prediction_every: (timing.planner_rate / timing.prediction_rate).round().max(1.0) as u64,
                        hysteresis: pl.hysteresis.unwrap_or(defaults.hysteresis).max(1),
                        assign_slots: pl.assign_slots.unwrap_or(defaults.assign_slots),
                        deadlock: DeadlockMonitor::new(window, window, 1.0),
                        baseline: match pl.baseline.as_deref() {
                            None | Some("framework") => Baseline::Framework,
                            Some("consensus") => Baseline::ConsensusOnly,
                            Some("mpc") => Baseline::MpcOnly,
                            Some(other) => {
                                return Err(c.err(
                                    "planner.baseline",
                                    format!("must be \"framework\", \"consensus\" or \"mpc\", got \"{other}\""),
                                ))
                            }
                        },
                    })
                }
                Some("straight") => None,
                Some(other) => {
                    return Err(c.err("planner.leader", format!("must be \"mpc\" or \"straight\", got \"{other}\"")))
                }
            },
        };
        let faults = raw.faults.unwrap_or_default();
        faults.validate(agents.len()).map_err(|(field, message)| c.err(field, message))?;

        Ok(Self {
            name: raw.name,
            description: raw.description,
            vehicle_radius,
            field_of_view,
            limits,
            leader_limits,
            leader_start,
            agents,
            graph,
            formations,
            formation,
            targets,
            reach_radius,
            epsilon,
            mu,
            sign,
            stale_after,
            gain,
            timing,
            dt,
            duration,
            seed: s.seed,
            record_rate,
            obstacles,
            world,
            regions,
            cycle,
            faults,
            planning_clearance: if cycle.is_some() { planning_clearance } else { 0.0 },
        })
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
