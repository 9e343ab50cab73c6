//! `plan_leader` (the leader MPC, skein_core::planner::leader) and `plan_switch` (the switching
//! planner to the set T_i, skein_core::planner::switching), returning a [`Plan`] whose exact
//! piecewise-constant-jerk trajectory can be sampled at any rate.

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skein_core::geometry::HPolytope;
use skein_core::planner::leader::{
    plan_leader as solve_leader, Formulation, LeaderProblem, MpcSettings, PlanCheck, PlanStatus, RegionRef,
};
use skein_core::planner::switching::{plan_switch as solve_switch, SwitchProblem, SwitchSettings};
use skein_core::trajectory::Trajectory;
use skein_core::{AgentId, Limits, State, Vec3};

use crate::arrays::{cols, polytope, rows, vector};
use crate::bad;

/// Most samples one `sample` call returns.
const MAX_SAMPLES: f64 = 10_000_000.0;

/// A planner's outcome: the status, and when solved the exact trajectory.
#[pyclass(frozen, module = "skein._native")]
pub(crate) struct Plan {
    status: PlanStatus,
    cost: f64,
    iterations: u32,
    check: Option<PlanCheck>,
    trajectory: Option<Trajectory>,
    separation: Option<f64>,
}

fn vec3(v: &[f64]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

#[pymethods]
impl Plan {
    /// A plan that holds still at `p` (m) from time `t` (s): a neighbour that stays put.
    #[staticmethod]
    fn hold(t: f64, p: PyReadonlyArray1<'_, f64>) -> PyResult<Self> {
        let p = vector(&p, "position", Some(3))?;
        if !t.is_finite() {
            return Err(bad("t", format!("must be finite, got {t}")));
        }
        Ok(Self {
            status: PlanStatus::Solved,
            cost: 0.0,
            iterations: 0,
            check: None,
            trajectory: Some(Trajectory::hold(t, State::at_rest(vec3(&p)))),
            separation: None,
        })
    }

    /// "solved", "infeasible_start", "infeasible" or "failed".
    #[getter]
    fn status(&self) -> &'static str {
        match self.status {
            PlanStatus::Solved => "solved",
            PlanStatus::InfeasibleStart { .. } => "infeasible_start",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::Failed { .. } => "failed",
        }
    }

    /// Why it is not solved (None when solved).
    #[getter]
    fn reason(&self) -> Option<String> {
        match &self.status {
            PlanStatus::InfeasibleStart { what } => Some(what.clone()),
            PlanStatus::Failed { reason } => Some(reason.clone()),
            PlanStatus::Infeasible => Some("the solver proved the problem infeasible".into()),
            PlanStatus::Solved => None,
        }
    }

    /// Whether a trajectory is there.
    #[getter]
    fn solved(&self) -> bool {
        self.trajectory.is_some()
    }

    /// The optimal cost.
    #[getter]
    fn cost(&self) -> f64 {
        self.cost
    }

    /// Interior-point iterations.
    #[getter]
    fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The continuous-time check of the executed motion: speed_ratio, accel_ratio, jerk_ratio
    /// (max ‖·‖ / limit) and region_violation (m, ≤ 0 inside); None if there is no trajectory.
    #[getter]
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = self.check else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("speed_ratio", c.speed_ratio)?;
        d.set_item("accel_ratio", c.accel_ratio)?;
        d.set_item("jerk_ratio", c.jerk_ratio)?;
        d.set_item("region_violation", c.region_violation)?;
        Ok(Some(d))
    }

    /// For a switching plan: the smallest separation of the previous plans over the corridors
    /// (m); None for a leader plan.
    #[getter]
    fn separation(&self) -> Option<f64> {
        self.separation
    }

    /// Start time of the trajectory, s (None without one).
    #[getter]
    fn t0(&self) -> Option<f64> {
        self.trajectory.as_ref().map(|t| t.start_time())
    }

    /// End time of its last piece, s (None without one); after it the plan holds its final state.
    #[getter]
    fn t1(&self) -> Option<f64> {
        self.trajectory.as_ref().map(|t| t.end_time())
    }

    /// Samples every `dt` s from t0 to t1 (both included): a dict of arrays t (n,), p, v, a, j
    /// (n, 3), exact (no integration error).
    #[pyo3(signature = (dt=0.01))]
    fn sample<'py>(&self, py: Python<'py>, dt: f64) -> PyResult<Bound<'py, PyDict>> {
        let tr = self.trajectory.as_ref().ok_or_else(|| bad("plan", "has no trajectory (status is not solved)"))?;
        let (t0, t1) = (tr.start_time(), tr.end_time());
        if !(dt.is_finite() && dt > 0.0) || (t1 - t0) / dt > MAX_SAMPLES {
            return Err(bad(
                "dt",
                format!("must be > 0 and give at most {MAX_SAMPLES} samples over {:.3} s, got {dt}", t1 - t0),
            ));
        }
        let n = ((t1 - t0) / dt).floor() as usize + 1;
        let mut ts: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
        if ts.last().is_some_and(|&t| t1 - t > 1e-9 * dt.max(1.0)) {
            ts.push(t1);
        }
        let mut cols: [Vec<Vec<f64>>; 4] = Default::default();
        for &t in &ts {
            let (x, j) = tr.sample(t);
            for (k, v) in [x.p, x.v, x.a, j].iter().enumerate() {
                cols[k].push(v.iter().copied().collect());
            }
        }
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, ts))?;
        for (name, c) in ["p", "v", "a", "j"].iter().zip(&cols) {
            d.set_item(*name, PyArray2::from_vec2(py, c).map_err(|e| bad("sample", e))?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        match &self.trajectory {
            Some(t) => format!(
                "Plan(status={:?}, t0={:.3}, t1={:.3}, cost={:.6}, iterations={})",
                self.status(),
                t.start_time(),
                t.end_time(),
                self.cost,
                self.iterations
            ),
            None => format!("Plan(status={:?}, reason={:?})", self.status(), self.reason().unwrap_or_default()),
        }
    }
}

fn limits(l: &PyReadonlyArray1<'_, f64>) -> PyResult<Limits> {
    let v = vector(l, "limits", Some(3))?;
    for (k, name) in ["v_max", "a_max", "j_max"].iter().enumerate() {
        if v[k] <= 0.0 {
            return Err(bad(&format!("limits.{name}"), format!("must be > 0, got {}", v[k])));
        }
    }
    Ok(Limits { v_max: v[0], a_max: v[1], j_max: v[2] })
}

fn state(s: &PyReadonlyArray2<'_, f64>) -> PyResult<State> {
    let r = rows(s, "start", 3)?;
    if r.len() != 3 {
        return Err(bad("start", format!("has {} rows, expected 3 (position, velocity, acceleration)", r.len())));
    }
    Ok(State { p: vec3(&r[0]), v: vec3(&r[1]), a: vec3(&r[2]) })
}

/// The region argument: none, a 3-D polytope, or a position-time polytope (4 columns).
enum Region {
    None,
    Space(HPolytope<3>),
    Time(HPolytope<4>, f64),
}

impl Region {
    fn parse(
        a: Option<PyReadonlyArray2<'_, f64>>,
        b: Option<PyReadonlyArray1<'_, f64>>,
        t_offset: f64,
    ) -> PyResult<Self> {
        match (a, b) {
            (None, None) => Ok(Region::None),
            (Some(a), Some(b)) => match cols(&a) {
                3 => Ok(Region::Space(polytope::<3>(&a, &b, "region.A", "region.b")?)),
                4 => {
                    if !t_offset.is_finite() {
                        return Err(bad("t_offset", format!("must be finite, got {t_offset}")));
                    }
                    Ok(Region::Time(polytope::<4>(&a, &b, "region.A", "region.b")?, t_offset))
                }
                d => Err(bad("region.A", format!("has {d} columns, expected 3 (x, y, z) or 4 (x, y, z, t)"))),
            },
            _ => Err(bad("region", "give both A and b, or neither")),
        }
    }

    fn as_ref(&self) -> RegionRef<'_> {
        match self {
            Region::None => RegionRef::None,
            Region::Space(p) => RegionRef::Space(p),
            Region::Time(p, t) => RegionRef::PositionTime { region: p, t_offset: *t },
        }
    }
}

/// The MPC settings from keyword arguments over `base` (None keeps the planner's default).
#[allow(clippy::too_many_arguments)]
fn settings(
    base: MpcSettings,
    steps: Option<i64>,
    horizon: Option<f64>,
    q_p: Option<f64>,
    q_v: Option<f64>,
    q_a: Option<f64>,
    r: Option<f64>,
    formulation: &str,
) -> PyResult<MpcSettings> {
    let mut s = base;
    if let Some(n) = steps {
        if !(1..=1000).contains(&n) {
            return Err(bad("steps", format!("must be in [1, 1000], got {n}")));
        }
        s.steps = n as usize;
    }
    s.horizon = horizon.unwrap_or(s.horizon);
    s.q_p = q_p.unwrap_or(s.q_p);
    s.q_v = q_v.unwrap_or(s.q_v);
    s.q_a = q_a.unwrap_or(s.q_a);
    s.r = r.unwrap_or(s.r);
    s.formulation = match formulation {
        "riccati" => Formulation::Riccati,
        "sparse" => Formulation::Sparse,
        "condensed" => Formulation::Condensed,
        other => {
            return Err(bad("formulation", format!("must be \"riccati\", \"sparse\" or \"condensed\", got {other:?}")))
        }
    };
    s.validate().map_err(|e| bad("settings", e))?;
    Ok(s)
}

fn finite(field: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(field, format!("must be finite, got {v}")))
    }
}

fn plan_of(p: skein_core::planner::leader::Plan, separation: Option<f64>) -> Plan {
    Plan {
        status: p.status,
        cost: p.cost,
        iterations: p.iterations,
        check: p.check,
        trajectory: p.trajectory,
        separation,
    }
}

/// The virtual leader's MPC from `start` towards `target` inside `region`.
#[pyfunction]
#[pyo3(signature = (start, target, limits_vaj, region_a=None, region_b=None, *, t0=0.0, t_offset=0.0, steps=None,
                    horizon=None, q_p=None, q_v=None, q_a=None, r=None, formulation="riccati"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_leader(
    py: Python<'_>,
    start: PyReadonlyArray2<'_, f64>,
    target: PyReadonlyArray1<'_, f64>,
    limits_vaj: PyReadonlyArray1<'_, f64>,
    region_a: Option<PyReadonlyArray2<'_, f64>>,
    region_b: Option<PyReadonlyArray1<'_, f64>>,
    t0: f64,
    t_offset: f64,
    steps: Option<i64>,
    horizon: Option<f64>,
    q_p: Option<f64>,
    q_v: Option<f64>,
    q_a: Option<f64>,
    r: Option<f64>,
    formulation: &str,
) -> PyResult<Plan> {
    let start = state(&start)?;
    let target = vec3(&vector(&target, "target", Some(3))?);
    let limits = limits(&limits_vaj)?;
    let region = Region::parse(region_a, region_b, t_offset)?;
    let st = settings(MpcSettings::default(), steps, horizon, q_p, q_v, q_a, r, formulation)?;
    let t0 = finite("t0", t0)?;
    let plan = py.detach(|| {
        let problem = LeaderProblem { t0, start, target, limits, region: region.as_ref() };
        solve_leader(&problem, &st)
    });
    Ok(plan_of(plan, None))
}

/// One agent's switching plan to its slot, against its neighbours' previous plans.
#[pyfunction]
#[pyo3(signature = (start, slot, limits_vaj, region_a=None, region_b=None, *, previous=None, neighbours=Vec::new(),
                    me=1, radius=0.1, margin=0.02, t0=0.0, t_offset=0.0, steps=None, horizon=None, q_p=None,
                    q_v=None, q_a=None, r=None, running_position=None, formulation="riccati"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_switch(
    py: Python<'_>,
    start: PyReadonlyArray2<'_, f64>,
    slot: PyReadonlyArray1<'_, f64>,
    limits_vaj: PyReadonlyArray1<'_, f64>,
    region_a: Option<PyReadonlyArray2<'_, f64>>,
    region_b: Option<PyReadonlyArray1<'_, f64>>,
    previous: Option<PyRef<'_, Plan>>,
    neighbours: Vec<(u32, PyRef<'_, Plan>)>,
    me: u32,
    radius: f64,
    margin: f64,
    t0: f64,
    t_offset: f64,
    steps: Option<i64>,
    horizon: Option<f64>,
    q_p: Option<f64>,
    q_v: Option<f64>,
    q_a: Option<f64>,
    r: Option<f64>,
    running_position: Option<f64>,
    formulation: &str,
) -> PyResult<Plan> {
    let start = state(&start)?;
    let slot = vec3(&vector(&slot, "slot", Some(3))?);
    let limits = limits(&limits_vaj)?;
    let region = Region::parse(region_a, region_b, t_offset)?;
    let base = SwitchSettings::default();
    let mut st = SwitchSettings { mpc: settings(base.mpc, steps, horizon, q_p, q_v, q_a, r, formulation)?, ..base };
    st.running_position = running_position.unwrap_or(st.running_position);
    st.validate().map_err(|e| bad("settings", e))?;
    let t0 = finite("t0", t0)?;
    if !(radius.is_finite() && radius > 0.0) {
        return Err(bad("radius", format!("must be finite and > 0, got {radius}")));
    }
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(bad("margin", format!("must be finite and ≥ 0, got {margin}")));
    }
    let previous = match previous {
        Some(p) => p.trajectory.clone().ok_or_else(|| bad("previous", "has no trajectory"))?,
        None => Trajectory::hold(t0, start),
    };
    let mut others = Vec::with_capacity(neighbours.len());
    for (k, (id, p)) in neighbours.iter().enumerate() {
        if *id == me {
            return Err(bad(&format!("neighbours[{k}]"), format!("has this agent's own id {me}")));
        }
        let tr = p.trajectory.clone().ok_or_else(|| bad(&format!("neighbours[{k}]"), "has no trajectory"))?;
        others.push((AgentId(*id), tr));
    }
    let (plan, sep) = py.detach(|| {
        let refs: Vec<(AgentId, &Trajectory)> = others.iter().map(|(i, t)| (*i, t)).collect();
        let problem = SwitchProblem {
            me: AgentId(me),
            t0,
            start,
            slot,
            limits,
            region: region.as_ref(),
            previous: &previous,
            neighbours: &refs,
            radius,
            margin,
        };
        solve_switch(&problem, &st)
    });
    Ok(plan_of(plan, Some(sep)))
}
