//! The virtual leader's MPC (Sect. 4.4, the form of eq. (10)):
//!
//! ```text
//! minimise   (x_N − x_tg)ᵀ Q (x_N − x_tg) + Σ_k r h ‖u_k‖²
//! subject to x_{k+1} = Φ(h) x_k + Γ(h) u_k            (exact zero-order hold, eq. 2)
//!            x_0 = measured/predicted start            (eq. 9)
//!            ‖u_k‖ ≤ j0_max, ‖a‖ ≤ a0_max, ‖v‖ ≤ v0_max in continuous time (see [`super`])
//!            every position(-time) Bézier control point inside the region C (for the centre)
//! ```
//!
//! with Q = diag(q_p I, q_v I, q_a I) and x_tg = (target, 0, 0). The leader's own body only, as
//! in the paper's step 3: whether a formation fits along the plan is decided afterwards.
//!
//! The constraints are built once, in the stage-wise form of [`super::stagewise`], and solved
//! three ways: [`Formulation::Riccati`] (the default) by the stage-wise interior point, with
//! Clarabel when it does not converge; [`Formulation::Sparse`] by Clarabel with the states as
//! variables tied by the dynamics (a banded problem); [`Formulation::Condensed`] by Clarabel
//! with the states eliminated (affine in the jerks). The test suite checks that all three give
//! the same cost.
//!
//! Outcomes are a status, not an error: an infeasible problem or a solver failure is what the
//! cycle handles, by [`braking`] (always within the jerk limit, with the speed and acceleration
//! limits as soft constraints so that even a start that violates them gets the closest motion).

// Index loops mirror the matrix algebra (rows, columns of P).
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::{Deserialize, Serialize};

use super::stagewise::{self, Con, StageProblem, StageSettings, StageWorkspace};
use crate::dynamics::{Limits, State, Vec3};
use crate::geometry::HPolytope;
use crate::poly;
use crate::trajectory::Trajectory;

/// The region the leader's centre must stay in.
#[derive(Debug, Clone, Copy)]
pub enum RegionRef<'a> {
    /// No region (free space).
    None,
    /// A 3-D region (m).
    Space(&'a HPolytope<3>),
    /// A position-time region whose time axis starts `t_offset` s before the plan does.
    PositionTime {
        /// The region.
        region: &'a HPolytope<4>,
        /// Plan start − region start, s.
        t_offset: f64,
    },
}

/// One leader-MPC problem.
#[derive(Debug, Clone, Copy)]
pub struct LeaderProblem<'a> {
    /// Absolute start time of the plan, s.
    pub t0: f64,
    /// The leader's state at t0.
    pub start: State,
    /// Where it is heading, m.
    pub target: Vec3,
    /// Its limits (eq. 15).
    pub limits: Limits,
    /// Where its centre must stay.
    pub region: RegionRef<'a>,
}

/// How the problem is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// The stage-wise interior point of [`super::stagewise`] (Riccati recursion), with Clarabel
    /// (sparse) when it does not converge. The default.
    Riccati,
    /// Clarabel, states are variables, tied by the dynamics (banded).
    Sparse,
    /// States eliminated (affine in the jerks).
    Condensed,
}

/// Settings of the leader MPC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MpcSettings {
    /// Grid steps N.
    pub steps: usize,
    /// Horizon Δt3, s.
    pub horizon: f64,
    /// Terminal weight on position, 1/m².
    pub q_p: f64,
    /// Terminal weight on velocity, s²/m².
    pub q_v: f64,
    /// Terminal weight on acceleration, s⁴/m².
    pub q_a: f64,
    /// Weight on jerk, s⁶/m² per s.
    pub r: f64,
    /// Relative tightening of v, a, j limits (and absolute of region faces, m), so that the
    /// executed plan is inside the true limits despite the solver's tolerance.
    pub tighten: f64,
    /// Formulation.
    pub formulation: Formulation,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            steps: 20,
            horizon: 2.0,
            q_p: 10.0,
            q_v: 1.0,
            q_a: 0.1,
            r: 0.01,
            tighten: 1e-6,
            formulation: Formulation::Riccati,
        }
    }
}

/// What came of a solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum PlanStatus {
    /// Optimal; the plan was checked in continuous time.
    Solved,
    /// The start itself violates a constraint (limit or region), so no plan can satisfy all.
    InfeasibleStart {
        /// Which constraint.
        what: String,
    },
    /// The solver proved the problem infeasible.
    Infeasible,
    /// The solver stopped without a solution (or the check failed).
    Failed {
        /// The solver's status or the failed check.
        reason: String,
    },
}

/// Worst values of a plan, checked in continuous time on the executed (propagated) motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanCheck {
    /// max ‖v‖ / v_max.
    pub speed_ratio: f64,
    /// max ‖a‖ / a_max.
    pub accel_ratio: f64,
    /// max ‖u‖ / j_max.
    pub jerk_ratio: f64,
    /// max over region faces and Bézier control points of aᵀx − b (m; ≤ 0 inside).
    pub region_violation: f64,
}

/// A leader plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Outcome.
    pub status: PlanStatus,
    /// The trajectory (when solved).
    pub trajectory: Option<Trajectory>,
    /// Its cost.
    pub cost: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Continuous-time check of the trajectory.
    pub check: Option<PlanCheck>,
}

/// An affine expression Σ cᵢ zᵢ + c₀ of the decision variables.
#[derive(Debug, Clone, Default)]
struct Lin {
    terms: Vec<(usize, f64)>,
    c: f64,
}

impl Lin {
    fn constant(c: f64) -> Self {
        Self { terms: Vec::new(), c }
    }
    fn var(i: usize) -> Self {
        Self { terms: vec![(i, 1.0)], c: 0.0 }
    }
    /// self + k·other
    fn add(&self, k: f64, other: &Lin) -> Lin {
        let mut out = self.clone();
        out.c += k * other.c;
        for &(i, v) in &other.terms {
            match out.terms.iter_mut().find(|(j, _)| *j == i) {
                Some(t) => t.1 += k * v,
                None => out.terms.push((i, k * v)),
            }
        }
        out
    }
    fn scale(&self, k: f64) -> Lin {
        Lin { terms: self.terms.iter().map(|&(i, v)| (i, k * v)).collect(), c: k * self.c }
    }
}

/// A 3-vector of affine expressions.
type Lin3 = [Lin; 3];

fn lin3_const(v: &Vec3) -> Lin3 {
    [Lin::constant(v.x), Lin::constant(v.y), Lin::constant(v.z)]
}

fn lin3_add(a: &Lin3, k: f64, b: &Lin3) -> Lin3 {
    [a[0].add(k, &b[0]), a[1].add(k, &b[1]), a[2].add(k, &b[2])]
}

/// Rows of A z + s = b, s ∈ cones, accumulated in cone order.
#[derive(Default)]
struct Rows {
    ri: Vec<usize>,
    ci: Vec<usize>,
    vals: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    fn n(&self) -> usize {
        self.b.len()
    }
    /// e(z) = 0.
    fn zero(&mut self, e: &Lin) {
        self.push_row(e, 0.0, 1.0);
        self.extend_cone(SupportedConeT::ZeroConeT(1));
    }
    /// e(z) ≤ ub.
    fn le(&mut self, e: &Lin, ub: f64) {
        self.push_row(e, ub, 1.0);
        self.extend_cone(SupportedConeT::NonnegativeConeT(1));
    }
    /// ‖w(z)‖ ≤ bound (+ extra(z) if given).
    fn soc(&mut self, bound: f64, extra: Option<usize>, w: &Lin3) {
        // A cone on data only (the first piece's middle velocity control point, v₀ + a₀h/2):
        // no choice of the plan changes it, and it may exceed the bound although the curve
        // itself does not (a Bézier hull is conservative). The start was checked against the
        // limits and the continuous-time check after the solve covers the curve.
        if extra.is_none() && w.iter().all(|e| e.terms.is_empty()) {
            return;
        }
        // s₀ = bound + σ: row −σ with b = bound.
        let r = self.n();
        if let Some(sig) = extra {
            self.ri.push(r);
            self.ci.push(sig);
            self.vals.push(-1.0);
        }
        self.b.push(bound);
        for e in w {
            // s_i = w_i(z) = Σ c z + c₀ → A row −c, b = c₀.
            self.push_row(&e.scale(-1.0), 0.0, 1.0);
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(4));
    }
    /// Pushes the row of e(z) (as A z with b = rhs − e.c) without a cone.
    fn push_row(&mut self, e: &Lin, rhs: f64, _: f64) {
        let r = self.n();
        // Zero coefficients are dropped (they cost time in every factorisation); a kept solver
        // is reused only while the resulting pattern stays the same, which the signature checks.
        for &(i, v) in &e.terms {
            if v != 0.0 {
                self.ri.push(r);
                self.ci.push(i);
                self.vals.push(v);
            }
        }
        self.b.push(rhs - e.c);
    }
    fn extend_cone(&mut self, c: SupportedConeT<f64>) {
        match (self.cones.last_mut(), c) {
            (Some(SupportedConeT::ZeroConeT(n)), SupportedConeT::ZeroConeT(m)) => *n += m,
            (Some(SupportedConeT::NonnegativeConeT(n)), SupportedConeT::NonnegativeConeT(m)) => *n += m,
            (_, c) => self.cones.push(c),
        }
    }
}

/// The upper triangle of a dense symmetric matrix as Clarabel's P.
fn upper_csc(pm: &[Vec<f64>]) -> CscMatrix<f64> {
    let n = pm.len();
    let (mut r, mut c, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            if pm[i][j] != 0.0 {
                r.push(i);
                c.push(j);
                vals.push(pm[i][j]);
            }
        }
    }
    CscMatrix::new_from_triplets(n, n, r, c, vals)
}

/// The faces of the region as (spatial normal, time coefficient, offset, time offset).
fn faces(region: &RegionRef<'_>) -> Vec<(Vec3, f64, f64)> {
    match region {
        RegionRef::None => Vec::new(),
        RegionRef::Space(p) => p.a.iter().zip(&p.b).map(|(a, b)| (*a, 0.0, *b)).collect(),
        RegionRef::PositionTime { region, t_offset } => {
            region.a.iter().zip(&region.b).map(|(a, b)| (Vec3::new(a.x, a.y, a.z), a.w, b - a.w * t_offset)).collect()
        }
    }
}

/// max over faces of aᵀp + a_t t − b at the point (p, t) (t from the plan start).
fn face_violation(faces: &[(Vec3, f64, f64)], p: &Vec3, t: f64) -> f64 {
    faces.iter().map(|(a, at, b)| a.dot(p) + at * t - b).fold(f64::NEG_INFINITY, f64::max)
}

/// The Bézier control points of one piece's position (p0..p3) and of its velocity (v0..v2).
pub(crate) fn control_points(x: &State, u: &Vec3, h: f64) -> ([Vec3; 4], [Vec3; 3]) {
    let end = x.propagate(u, h);
    (
        [x.p, x.p + x.v * (h / 3.0), x.p + x.v * (2.0 * h / 3.0) + x.a * (h * h / 6.0), end.p],
        [x.v, x.v + x.a * (h / 2.0), end.v],
    )
}

/// Checks a trajectory starting at the plan start in continuous time.
pub fn check_plan(tr: &Trajectory, limits: &Limits, region: &RegionRef<'_>) -> PlanCheck {
    let fs = faces(region);
    let t0 = tr.start_time();
    let mut c = PlanCheck { speed_ratio: 0.0, accel_ratio: 0.0, jerk_ratio: 0.0, region_violation: f64::NEG_INFINITY };
    for s in tr.segments() {
        c.speed_ratio = c.speed_ratio.max(poly::max_speed(&s.start, &s.jerk, s.duration) / limits.v_max);
        c.accel_ratio = c.accel_ratio.max(poly::max_accel(&s.start, &s.jerk, s.duration) / limits.a_max);
        c.jerk_ratio = c.jerk_ratio.max(s.jerk.norm() / limits.j_max);
        if !fs.is_empty() {
            let (pc, _) = control_points(&s.start, &s.jerk, s.duration);
            for (k, p) in pc.iter().enumerate() {
                let t = s.t0 - t0 + s.duration * k as f64 / 3.0;
                c.region_violation = c.region_violation.max(face_violation(&fs, p, t));
            }
        }
    }
    if fs.is_empty() {
        c.region_violation = 0.0;
    }
    c
}

/// Constraints beyond the leader's, used by the switching planner.
#[derive(Debug, Clone, Default)]
pub(crate) struct Extra {
    /// (piece k, n, c): every position control point P of piece k satisfies nᵀP ≥ c.
    pub halfspaces: Vec<(usize, Vec3, f64)>,
    /// The plan ends at rest (v_N = a_N = 0).
    pub terminal_rest: bool,
    /// Weight on Σ_k ‖p_k − target‖² h (1/m² per s), pulling the plan towards the target early.
    pub running_position: f64,
}

/// Plans the leader (see the module docs). Never panics on finite input; non-finite input is
/// an infeasible start.
///
/// ```
/// use skein_core::geometry::HPolytope;
/// use skein_core::planner::leader::{plan_leader, LeaderProblem, MpcSettings, PlanStatus, RegionRef};
/// use skein_core::{Limits, State, Vec3};
///
/// // From rest towards a target 5 m away, inside a box, over the default 2 s horizon.
/// let region = HPolytope::<3>::from_box(&Vec3::new(-1.0, -1.0, 0.0), &Vec3::new(6.0, 1.0, 2.0));
/// let limits = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
/// let problem = LeaderProblem {
///     t0: 0.0,
///     start: State::at_rest(Vec3::new(0.0, 0.0, 1.0)),
///     target: Vec3::new(5.0, 0.0, 1.0),
///     limits,
///     region: RegionRef::Space(&region),
/// };
/// let plan = plan_leader(&problem, &MpcSettings::default());
/// assert_eq!(plan.status, PlanStatus::Solved);
/// let tr = plan.trajectory.unwrap();
/// assert!(tr.final_state().p.x > 0.5, "it made progress");
/// let check = plan.check.unwrap();
/// assert!(check.speed_ratio <= 1.0 + 1e-6 && check.jerk_ratio <= 1.0 + 1e-6, "limits hold in continuous time");
/// assert!(check.region_violation <= 1e-9, "inside the region");
/// ```
pub fn plan_leader(problem: &LeaderProblem<'_>, settings: &MpcSettings) -> Plan {
    plan_leader_cached(problem, settings, &mut MpcCache::default())
}

/// [`plan_leader`] with a solver kept between cycles (see [`MpcCache`]).
pub fn plan_leader_cached(problem: &LeaderProblem<'_>, settings: &MpcSettings, cache: &mut MpcCache) -> Plan {
    solve_plan(problem, settings, &Extra::default(), cache)
}

/// The structure of a conic problem: variables, sparsity of A and P, cones.
#[derive(Debug, Clone, PartialEq)]
struct Signature {
    nvar: usize,
    a: (Vec<usize>, Vec<usize>),
    p: (Vec<usize>, Vec<usize>),
    cones: Vec<(u8, usize)>,
}

impl Signature {
    fn of(nvar: usize, a: &CscMatrix<f64>, p: &CscMatrix<f64>, cones: &[SupportedConeT<f64>]) -> Self {
        let cone = |c: &SupportedConeT<f64>| match c {
            SupportedConeT::ZeroConeT(n) => (0, *n),
            SupportedConeT::NonnegativeConeT(n) => (1, *n),
            SupportedConeT::SecondOrderConeT(n) => (2, *n),
            _ => (3, 0),
        };
        Self {
            nvar,
            a: (a.colptr.clone(), a.rowval.clone()),
            p: (p.colptr.clone(), p.rowval.clone()),
            cones: cones.iter().map(cone).collect(),
        }
    }
}

/// A solver kept between cycles (the OpEn-style cache): when the next problem has the same
/// structure (variables, sparsity of A and P, cones — e.g. the same neighbours and no change in
/// the set of region faces that can be reached), Clarabel's data are updated in place instead
/// of building a new solver, which saves the ordering and symbolic factorisation.
#[derive(Default)]
pub struct MpcCache {
    solver: Option<DefaultSolver<f64>>,
    signature: Option<Signature>,
    /// Solves that reused the kept solver.
    pub reused: u64,
    /// Solves that built a new one.
    pub rebuilt: u64,
    /// Solves by the stage-wise interior point.
    pub stagewise: u64,
    /// Problems it handed to Clarabel (not converged: e.g. infeasible).
    pub fallbacks: u64,
    stage: StageWorkspace,
}

impl std::fmt::Debug for MpcCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcCache")
            .field("reused", &self.reused)
            .field("rebuilt", &self.rebuilt)
            .field("stagewise", &self.stagewise)
            .field("fallbacks", &self.fallbacks)
            .finish()
    }
}

pub(crate) fn solve_plan(
    problem: &LeaderProblem<'_>,
    settings: &MpcSettings,
    extra: &Extra,
    cache: &mut MpcCache,
) -> Plan {
    let fail = |status: PlanStatus| Plan { status, trajectory: None, cost: f64::NAN, iterations: 0, check: None };
    let n = settings.steps;
    if n == 0 || !settings.horizon.is_finite() || settings.horizon <= 0.0 {
        return fail(PlanStatus::Failed { reason: "steps must be > 0 and the horizon positive".into() });
    }
    let x0 = problem.start;
    if !x0.is_finite() || !problem.target.iter().all(|v| v.is_finite()) {
        return fail(PlanStatus::InfeasibleStart { what: "start or target is not finite".into() });
    }
    let h = settings.horizon / n as f64;
    let lim = problem.limits;
    let k = 1.0 - settings.tighten;
    let (vmax, amax, jmax) = (lim.v_max * k, lim.a_max * k, lim.j_max * k);
    if x0.v.norm() > lim.v_max || x0.a.norm() > lim.a_max {
        return fail(PlanStatus::InfeasibleStart { what: "the start exceeds v_max or a_max".into() });
    }
    let fs = faces(&problem.region);
    if face_violation(&fs, &x0.p, 0.0) > 0.0 {
        return fail(PlanStatus::InfeasibleStart { what: "the start is outside the region".into() });
    }
    // Faces that no control point can reach within the horizon are dropped (exactly: every
    // control point lies within v_max·T + a_max h² of the start).
    let reach = lim.v_max * settings.horizon + lim.a_max * h * h;
    let fs: Vec<(Vec3, f64, f64)> = fs
        .into_iter()
        .filter(|(a, at, b)| a.dot(&x0.p) + a.norm() * reach + at.max(0.0) * settings.horizon > b - settings.tighten)
        .collect();

    // The constraints, once, in the stage-wise form (see [`super::stagewise`]): every one acts
    // on one grid state through c₀p + c₁v + c₂a (a Bézier control point) or on one jerk.
    const C_P: [f64; 3] = [1.0, 0.0, 0.0];
    let c_p1 = [1.0, h / 3.0, 0.0];
    let c_p2 = [1.0, 2.0 * h / 3.0, h * h / 6.0];
    let x0v = x0.to_vector();
    let at_start = |c: &[f64; 3]| stagewise::comb(c, &x0v);
    let mut cons: Vec<Con> = Vec::new();
    // Region: the position-time Bézier control points of every piece.
    for kk in 0..n {
        let tk = kk as f64 * h;
        for (k, c, t) in [(kk, c_p1, tk + h / 3.0), (kk, c_p2, tk + 2.0 * h / 3.0), (kk + 1, C_P, tk + h)] {
            for (fa, at, fb) in &fs {
                if *fa == Vec3::zeros() {
                    // A pure time face (the region's time span): a constant, checked here.
                    if at * t > fb + 1e-9 {
                        return fail(PlanStatus::InfeasibleStart {
                            what: "the horizon extends beyond the region's time span".into(),
                        });
                    }
                    continue;
                }
                // A control point at time t lies within v_max·t + a_max h² of the start, so a
                // face farther than that from the start cannot be violated there.
                let slack = fb - at * t - fa.dot(&x0.p);
                if slack > fa.norm() * (lim.v_max * t + lim.a_max * h * h) + settings.tighten {
                    continue;
                }
                let b = fb - at * t - settings.tighten;
                if k == 0 {
                    // The first piece's inner control points are fixed by the start; the previous
                    // plan kept them inside up to its solver's tolerance, which the tightening absorbs.
                    if fa.dot(&at_start(&c)) > b + 2.0 * settings.tighten {
                        return fail(PlanStatus::InfeasibleStart {
                            what: "the start's motion leaves the region before the first jerk acts".into(),
                        });
                    }
                    continue;
                }
                cons.push(Con::Le { k, c, n: *fa, b });
            }
        }
    }
    // Extra half-spaces nᵀP ≥ c on every control point of a piece (−nᵀP ≤ −c).
    for &(kk, nrm, c) in &extra.halfspaces {
        if kk >= n {
            continue;
        }
        for (k, cc) in [(kk, C_P), (kk, c_p1), (kk, c_p2), (kk + 1, C_P)] {
            if k == 0 {
                // Fixed by the start: it met the plane when the previous plan was made, up to
                // the solver's tolerance, which the tightening absorbs.
                if -nrm.dot(&at_start(&cc)) > -c + settings.tighten {
                    return fail(PlanStatus::InfeasibleStart { what: "the start violates a separating plane".into() });
                }
                continue;
            }
            cons.push(Con::Le { k, c: cc, n: -nrm, b: -c - settings.tighten });
        }
    }
    if extra.terminal_rest {
        cons.push(Con::EqEnd { c: [0.0, 1.0, 0.0] });
        cons.push(Con::EqEnd { c: [0.0, 0.0, 1.0] });
    }
    // Limits: jerk, acceleration at the grid, velocity at the Bézier points (the first piece's
    // middle velocity point is data: the start was checked, the curve is checked after).
    for kk in 0..n {
        cons.push(Con::SocU { k: kk, bound: jmax });
        cons.push(Con::SocX { k: kk + 1, c: [0.0, 0.0, 1.0], bound: amax });
        if kk >= 1 {
            cons.push(Con::SocX { k: kk, c: [0.0, 1.0, h / 2.0], bound: vmax });
        }
        cons.push(Con::SocX { k: kk + 1, c: [0.0, 1.0, 0.0], bound: vmax });
    }
    // The cost per grid point, ½ xᵀ diag(w) x + gᵀx (+ constants): terminal weights on x_N, the
    // running position weight on p_1..p_N, r h on every jerk.
    let target_v = {
        let mut t = super::stagewise::V9::zeros();
        t.fixed_rows_mut::<3>(0).copy_from(&problem.target);
        t
    };
    let mut wx = vec![super::stagewise::V9::zeros(); n + 1];
    let mut gx = vec![super::stagewise::V9::zeros(); n + 1];
    let wu = vec![Vec3::repeat(2.0 * settings.r * h); n];
    let gu = vec![Vec3::zeros(); n];
    let mut cost0 = settings.q_p * problem.target.norm_squared();
    for i in 0..3 {
        wx[n][i] += 2.0 * settings.q_p;
        wx[n][3 + i] += 2.0 * settings.q_v;
        wx[n][6 + i] += 2.0 * settings.q_a;
    }
    if extra.running_position > 0.0 {
        let w = extra.running_position * h;
        for k in 1..=n {
            for i in 0..3 {
                wx[k][i] += 2.0 * w;
            }
        }
        cost0 += n as f64 * w * problem.target.norm_squared();
    }
    for k in 1..=n {
        for i in 0..9 {
            gx[k][i] = -wx[k][i] * target_v[i];
        }
    }

    let mut solved: Option<(Vec<Vec3>, f64, u32)> = None;
    if settings.formulation == Formulation::Riccati {
        let sp = StageProblem { steps: n, h, x0: x0v, cons: &cons, wx: &wx, gx: &gx, wu: &wu, gu: &gu };
        match stagewise::solve(&sp, &StageSettings::default(), &mut cache.stage) {
            Ok(sol) => {
                cache.stagewise += 1;
                solved =
                    Some((sol.u.iter().map(|u| Vec3::new(u.x, u.y, u.z)).collect(), sol.objective, sol.iterations));
            }
            // Not converged (e.g. infeasible, which this solver cannot tell): Clarabel decides.
            Err(_) => cache.fallbacks += 1,
        }
    }
    if solved.is_none() {
        match solve_clarabel(
            n,
            h,
            &x0,
            &cons,
            &wx,
            &gx,
            &wu,
            &gu,
            settings.formulation == Formulation::Condensed,
            cache,
        ) {
            Ok(s) => solved = Some(s),
            Err(status) => return fail(status),
        }
    }
    let Some((jerks, obj_val, iterations)) = solved else { unreachable!("set above") };
    let pieces: Vec<(f64, Vec3)> = jerks.iter().map(|j| (h, *j)).collect();
    let tr = Trajectory::from_jerks(problem.t0, x0, &pieces);
    let check = check_plan(&tr, &lim, &problem.region);
    // The extra half-spaces on the executed (propagated) motion's control points.
    let worst_halfspace = extra
        .halfspaces
        .iter()
        .filter_map(|&(kk, nrm, c)| {
            let seg = tr.segments().get(kk)?;
            let (pc, _) = control_points(&seg.start, &seg.jerk, seg.duration);
            Some(pc.iter().map(|q| c - nrm.dot(q)).fold(f64::NEG_INFINITY, f64::max))
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let cost = obj_val + cost0;
    let ok = check.speed_ratio <= 1.0 + 1e-9
        && check.accel_ratio <= 1.0 + 1e-9
        && check.jerk_ratio <= 1.0 + 1e-9
        && check.region_violation <= 1e-9
        && worst_halfspace <= 1e-9;
    Plan {
        status: if ok {
            PlanStatus::Solved
        } else {
            PlanStatus::Failed {
                reason: format!("continuous-time check failed: {check:?}, half-spaces {worst_halfspace:e}"),
            }
        },
        trajectory: ok.then_some(tr),
        cost,
        iterations,
        check: Some(check),
    }
}

/// The problem of [`solve_plan`] through Clarabel: sparse (states as variables tied by the
/// dynamics) or condensed (states affine in the jerks). Returns the jerks, ½zᵀPz + qᵀz and the
/// iterations, or the status to report.
#[allow(clippy::too_many_arguments)]
fn solve_clarabel(
    n: usize,
    h: f64,
    x0: &State,
    cons: &[Con],
    wx: &[super::stagewise::V9],
    gx: &[super::stagewise::V9],
    wu: &[Vec3],
    gu: &[Vec3],
    condensed: bool,
    cache: &mut MpcCache,
) -> Result<(Vec<Vec3>, f64, u32), PlanStatus> {
    // Variables: u_k (3 each) first, then (sparse only) x_{k+1} = (p, v, a).
    let nu = 3 * n;
    let nvar = if condensed { nu } else { nu + 9 * n };
    let iu = |k: usize, c: usize| 3 * k + c;
    let ix = |k: usize, part: usize, c: usize| nu + 9 * (k - 1) + 3 * part + c; // k ≥ 1
    let mut rows = Rows::default();
    // States as expressions.
    let mut p: Vec<Lin3> = vec![lin3_const(&x0.p)];
    let mut v: Vec<Lin3> = vec![lin3_const(&x0.v)];
    let mut a: Vec<Lin3> = vec![lin3_const(&x0.a)];
    for kk in 0..n {
        let u: Lin3 = [Lin::var(iu(kk, 0)), Lin::var(iu(kk, 1)), Lin::var(iu(kk, 2))];
        let pn = lin3_add(&lin3_add(&lin3_add(&p[kk], h, &v[kk]), h * h / 2.0, &a[kk]), h * h * h / 6.0, &u);
        let vn = lin3_add(&lin3_add(&v[kk], h, &a[kk]), h * h / 2.0, &u);
        let an = lin3_add(&a[kk], h, &u);
        if condensed {
            p.push(pn);
            v.push(vn);
            a.push(an);
        } else {
            let pv: Lin3 = std::array::from_fn(|c| Lin::var(ix(kk + 1, 0, c)));
            let vv: Lin3 = std::array::from_fn(|c| Lin::var(ix(kk + 1, 1, c)));
            let av: Lin3 = std::array::from_fn(|c| Lin::var(ix(kk + 1, 2, c)));
            for c in 0..3 {
                rows.zero(&pv[c].add(-1.0, &pn[c]));
                rows.zero(&vv[c].add(-1.0, &vn[c]));
                rows.zero(&av[c].add(-1.0, &an[c]));
            }
            p.push(pv);
            v.push(vv);
            a.push(av);
        }
    }
    // c₀p_k + c₁v_k + c₂a_k as expressions.
    let comb = |k: usize, c: &[f64; 3]| -> Lin3 {
        std::array::from_fn(|i| {
            let mut e = Lin::default();
            for (w, part) in c.iter().zip([&p[k][i], &v[k][i], &a[k][i]]) {
                if *w != 0.0 {
                    e = e.add(*w, part);
                }
            }
            e
        })
    };
    for con in cons {
        match con {
            Con::Le { k, c, n: nrm, b } => {
                let pt = comb(*k, c);
                let e = Lin::default().add(nrm.x, &pt[0]).add(nrm.y, &pt[1]).add(nrm.z, &pt[2]);
                rows.le(&e, *b);
            }
            Con::SocX { k, c, bound } => rows.soc(*bound, None, &comb(*k, c)),
            Con::SocU { k, bound } => {
                rows.soc(*bound, None, &[Lin::var(iu(*k, 0)), Lin::var(iu(*k, 1)), Lin::var(iu(*k, 2))])
            }
            Con::EqEnd { c } => {
                for e in comb(n, c) {
                    rows.zero(&e);
                }
            }
        }
    }
    // Cost ½ zᵀPz + qᵀz from Σ ½ w e² + g e per grid coordinate: P += w ccᵀ, q += (w e.c + g) c.
    let mut pm = vec![vec![0.0; nvar]; if condensed { nvar } else { 0 }];
    let mut pdiag = vec![0.0; nvar];
    let mut q = vec![0.0; nvar];
    let mut cost_c = 0.0;
    let mut quad = |e: &Lin, w: f64, g: f64| {
        if w == 0.0 && g == 0.0 {
            return;
        }
        cost_c += 0.5 * w * e.c * e.c + g * e.c;
        for &(i, ci) in &e.terms {
            q[i] += (w * e.c + g) * ci;
            if condensed {
                for &(j, cj) in &e.terms {
                    pm[i][j] += w * ci * cj;
                }
            } else {
                // Sparse formulation: every weighted coordinate is one variable.
                pdiag[i] += w * ci * ci;
            }
        }
    };
    for k in 1..=n {
        for part in 0..3 {
            let ex = [&p[k], &v[k], &a[k]][part];
            for c in 0..3 {
                quad(&ex[c], wx[k][3 * part + c], gx[k][3 * part + c]);
            }
        }
    }
    for k in 0..n {
        for c in 0..3 {
            quad(&Lin::var(iu(k, c)), wu[k][c], gu[k][c]);
        }
    }
    let p_csc = if condensed {
        upper_csc(&pm)
    } else {
        let idx: Vec<usize> = (0..nvar).filter(|&i| pdiag[i] != 0.0).collect();
        CscMatrix::new_from_triplets(nvar, nvar, idx.clone(), idx.clone(), idx.iter().map(|&i| pdiag[i]).collect())
    };
    let a_csc = CscMatrix::new_from_triplets(rows.n(), nvar, rows.ri, rows.ci, rows.vals);
    // Tolerance 1e-8 (the limits are tightened by 1e-6, so this never shows in the motion); on a
    // numerical failure once more at 1e-7. The plan is checked in continuous time either way, so
    // a looser solve cannot slip through.
    let mut last = String::new();
    for tol in [1e-8, 1e-7] {
        let Ok(st) = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            // Needed for updating the data of a kept solver in place.
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .build()
        else {
            return Err(PlanStatus::Failed { reason: "solver settings".into() });
        };
        // The first attempt reuses the cached solver when the structure is unchanged.
        let signature = Signature::of(nvar, &a_csc, &p_csc, &rows.cones);
        let reuse = tol == 1e-8 && cache.solver.is_some() && cache.signature.as_ref() == Some(&signature);
        let updated = reuse
            && cache.solver.as_mut().is_some_and(|sv| {
                sv.update_P(&p_csc).is_ok()
                    && sv.update_A(&a_csc).is_ok()
                    && sv.update_q(&q).is_ok()
                    && sv.update_b(&rows.b).is_ok()
            });
        if updated {
            cache.reused += 1;
        } else {
            match DefaultSolver::new(&p_csc, &q, &a_csc, &rows.b, &rows.cones, st) {
                Ok(sv) => {
                    cache.solver = Some(sv);
                    cache.signature = Some(signature);
                    cache.rebuilt += 1;
                }
                Err(e) => return Err(PlanStatus::Failed { reason: e.to_string() }),
            }
        }
        let Some(solver) = cache.solver.as_mut() else { unreachable!("set above") };
        solver.solve();
        let sol = &solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let jerks = (0..n).map(|k| Vec3::new(sol.x[iu(k, 0)], sol.x[iu(k, 1)], sol.x[iu(k, 2)])).collect();
                // The constant part of the cost in the condensed form (terms of x_0) is not ½zᵀPz + qᵀz.
                return Ok((jerks, sol.obj_val + cost_c, sol.iterations));
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(PlanStatus::Infeasible)
            }
            s => {
                last = format!("{s:?}");
                // The looser retry must not be mistaken for this structure's solver later.
                cache.signature = None;
            }
        }
    }
    Err(PlanStatus::Failed { reason: last })
}

/// A braking trajectory from `start` at `t0` (s): minimises the speed over a horizon of
/// `settings.horizon` s (ending at rest as far as possible), the jerk within j_max exactly, the
/// speed and acceleration limits as constraints softened by penalised slacks (so that even a
/// start beyond them gets the closest motion), no region. Always returns a trajectory; its
/// continuous-time check says how close to the limits it is.
pub fn braking(t0: f64, start: &State, limits: &Limits, settings: &MpcSettings) -> (Trajectory, PlanCheck) {
    // Twice the planning horizon (long enough to stop from any state within the limits) on a
    // grid of half the resolution: the fallback must be cheap, not fine.
    let n = settings.steps.max(1);
    let h = 2.0 * settings.horizon.max(1e-3) / n as f64;
    let finite = start.is_finite();
    let x0 = if finite { *start } else { State::at_rest(Vec3::zeros()) };
    // Variables: u_k (3n), then slacks σ_v, σ_a (one each per step), states condensed.
    let nu = 3 * n;
    let nvar = nu + 2 * n;
    let mut rows = Rows::default();
    let mut v: Vec<Lin3> = vec![lin3_const(&x0.v)];
    let mut a: Vec<Lin3> = vec![lin3_const(&x0.a)];
    for kk in 0..n {
        let u: Lin3 = std::array::from_fn(|c| Lin::var(3 * kk + c));
        v.push(lin3_add(&lin3_add(&v[kk], h, &a[kk]), h * h / 2.0, &u));
        a.push(lin3_add(&a[kk], h, &u));
        rows.soc(limits.j_max * (1.0 - settings.tighten), None, &u);
    }
    for kk in 0..n {
        rows.soc(limits.a_max, Some(nu + 2 * kk + 1), &a[kk + 1]);
        rows.soc(limits.v_max, Some(nu + 2 * kk), &v[kk + 1]);
        rows.le(&Lin::var(nu + 2 * kk).scale(-1.0), 0.0);
        rows.le(&Lin::var(nu + 2 * kk + 1).scale(-1.0), 0.0);
    }
    // Cost: Σ ‖v_k‖² + ‖a_k‖²·h² + r h‖u‖² + 1e4 Σ σ (exact penalty, linear).
    let mut pm = vec![vec![0.0; nvar]; nvar];
    let mut q = vec![0.0; nvar];
    let mut add_sq = |e: &Lin, w: f64| {
        for &(i, ci) in &e.terms {
            q[i] += 2.0 * w * e.c * ci;
            for &(j, cj) in &e.terms {
                pm[i][j] += 2.0 * w * ci * cj;
            }
        }
    };
    for kk in 1..=n {
        let w = if kk == n { 100.0 } else { 1.0 };
        for c in 0..3 {
            add_sq(&v[kk][c], w);
            add_sq(&a[kk][c], w * h * h);
        }
    }
    for i in 0..nu {
        add_sq(&Lin::var(i), settings.r * h);
    }
    for i in nu..nvar {
        q[i] += 1e4;
    }
    let p_csc = upper_csc(&pm);
    let a_csc = CscMatrix::new_from_triplets(rows.n(), nvar, rows.ri, rows.ci, rows.vals);
    let jerks: Vec<Vec3> = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()
        .and_then(|st| DefaultSolver::new(&p_csc, &q, &a_csc, &rows.b, &rows.cones, st).ok())
        .and_then(|mut s| {
            s.solve();
            matches!(s.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved).then(|| {
                (0..n)
                    .map(|kk| Vec3::new(s.solution.x[3 * kk], s.solution.x[3 * kk + 1], s.solution.x[3 * kk + 2]))
                    .collect()
            })
        })
        .unwrap_or_else(|| {
            // Last resort (solver failure): jerk against the acceleration, clipped to j_max.
            let mut xs = x0;
            (0..n)
                .map(|_| {
                    let want = -(xs.a / h + xs.v / (h * h));
                    let j = if want.norm() > limits.j_max { want * (limits.j_max / want.norm()) } else { want };
                    xs = xs.propagate(&j, h);
                    j
                })
                .collect()
        });
    // Clip to the jerk limit exactly (the solver's tolerance may leave 1e-9 above).
    let pieces: Vec<(f64, Vec3)> = jerks
        .iter()
        .map(|j| {
            let jn = j.norm();
            (h, if jn > limits.j_max { j * (limits.j_max / jn) } else { *j })
        })
        .collect();
    let tr = Trajectory::from_jerks(t0, x0, &pieces);
    let check = check_plan(&tr, limits, &RegionRef::None);
    (tr, check)
}

/// Min-cost agreement on the leader trajectory (Sect. 3.2 step 4) as a state machine: each
/// agent starts with its own candidate, broadcasts the best it knows, and keeps the lower of
/// (cost, origin id) among what it receives. After d rounds every agent holds the best
/// candidate within d hops — with d the graph's diameter, the same plan everywhere, bit for bit
/// (the plan travels in the message, so nobody recomputes it).
#[derive(Debug, Clone, PartialEq)]
pub struct MinCostAgreement {
    best: crate::message::Candidate,
}

impl MinCostAgreement {
    /// Starts with the agent's own candidate (an infeasible plan enters with cost +∞).
    pub fn new(own: crate::message::Candidate) -> Self {
        Self { best: own }
    }

    /// The candidate to broadcast this round.
    pub fn outgoing(&self) -> &crate::message::Candidate {
        &self.best
    }

    /// Takes a neighbour's candidate of the same epoch; returns whether it replaced the best.
    /// Candidates with a NaN cost, another epoch, or non-finite data are ignored.
    pub fn receive(&mut self, c: &crate::message::Candidate) -> bool {
        let finite = c.start.is_finite()
            && c.t0.is_finite()
            && c.step > 0.0
            && c.jerks.iter().all(|j| j.iter().all(|v| v.is_finite()));
        if c.epoch != self.best.epoch || c.cost.is_nan() || !finite {
            return false;
        }
        let better = c.cost < self.best.cost || (c.cost == self.best.cost && c.origin < self.best.origin);
        if better {
            self.best = c.clone();
        }
        better
    }

    /// The agreed candidate so far.
    pub fn best(&self) -> &crate::message::Candidate {
        &self.best
    }

    /// The agreed plan as a trajectory.
    pub fn trajectory(&self) -> Trajectory {
        let b = &self.best;
        Trajectory::from_jerks(b.t0, b.start, &b.jerks.iter().map(|j| (b.step, *j)).collect::<Vec<_>>())
    }
}

/// The candidate message of a plan (cost +∞ when it did not solve).
pub fn candidate(
    epoch: u64,
    origin: crate::graph::AgentId,
    plan: &Plan,
    step: f64,
) -> Option<crate::message::Candidate> {
    let tr = plan.trajectory.as_ref()?;
    Some(crate::message::Candidate {
        epoch,
        cost: if plan.status == PlanStatus::Solved { plan.cost } else { f64::INFINITY },
        origin,
        t0: tr.start_time(),
        start: tr.segments().first().map_or(tr.final_state(), |s| s.start),
        step,
        jerks: tr.segments().iter().map(|s| s.jerk).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 }
    }

    #[test]
    fn free_space_plan_heads_for_the_target_within_limits() {
        let pr = LeaderProblem {
            t0: 0.0,
            start: State::at_rest(Vec3::new(0.0, 0.0, 1.0)),
            target: Vec3::new(3.0, 1.0, 1.0),
            limits: limits(),
            region: RegionRef::None,
        };
        let plan = plan_leader(&pr, &MpcSettings::default());
        assert_eq!(plan.status, PlanStatus::Solved, "{plan:?}");
        let tr = plan.trajectory.unwrap();
        let end = tr.final_state();
        assert!((end.p - pr.start.p).norm() > 1.0, "moved {:?}", end.p);
        let c = plan.check.unwrap();
        assert!(c.speed_ratio <= 1.0 && c.accel_ratio <= 1.0 && c.jerk_ratio <= 1.0, "{c:?}");
        // The speed limit is used, i.e. the cone is active (per-axis boxes would allow √3).
        assert!(c.speed_ratio > 0.99, "{c:?}");
    }

    fn rnd(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A region around the origin: a box with random cuts that keep the ball of radius 0.3.
    fn random_region(s: &mut u64, faces: usize) -> HPolytope<3> {
        let mut p = HPolytope::<3>::from_box(&Vec3::new(-3.0, -3.0, 0.0), &Vec3::new(3.0, 3.0, 2.0));
        for _ in 0..faces.saturating_sub(6) {
            let a = Vec3::new(rnd(s) - 0.5, rnd(s) - 0.5, 0.3 * (rnd(s) - 0.5)).normalize();
            p.push(a, a.dot(&Vec3::new(0.0, 0.0, 1.0)) + 0.3 + 2.0 * rnd(s));
        }
        p
    }

    /// Random starts, targets and ~20-face regions: every solved plan satisfies every constraint
    /// (continuous-time check, 1e-7), and the three ways to solve it — the stage-wise interior
    /// point, Clarabel on the sparse and on the condensed formulation — agree in cost to 1e-6
    /// relative. The stage-wise solver solves every one of them itself (no fallback).
    #[test]
    fn stagewise_sparse_and_condensed_agree_and_plans_satisfy_every_constraint() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut solved = 0;
        let mut cache = MpcCache::default();
        for case in 0..60 {
            let region = random_region(&mut s, 20);
            let dir = Vec3::new(rnd(&mut s) - 0.5, rnd(&mut s) - 0.5, 0.2 * (rnd(&mut s) - 0.5));
            let start = State {
                p: Vec3::new(0.0, 0.0, 1.0) + 0.1 * dir,
                v: dir * (0.8 * rnd(&mut s)),
                a: Vec3::new(rnd(&mut s) - 0.5, rnd(&mut s) - 0.5, 0.0) * rnd(&mut s),
            };
            let target = Vec3::new(6.0 * rnd(&mut s) - 3.0, 6.0 * rnd(&mut s) - 3.0, 1.0);
            let pr = LeaderProblem { t0: 1.5, start, target, limits: limits(), region: RegionRef::Space(&region) };
            let fallbacks = cache.fallbacks;
            let r = plan_leader_cached(&pr, &MpcSettings::default(), &mut cache);
            let a = plan_leader(&pr, &MpcSettings { formulation: Formulation::Sparse, ..Default::default() });
            let b = plan_leader(&pr, &MpcSettings { formulation: Formulation::Condensed, ..Default::default() });
            assert_eq!(a.status, b.status, "case {case}");
            assert_eq!(r.status, a.status, "case {case}");
            if a.status != PlanStatus::Solved {
                continue;
            }
            assert_eq!(cache.fallbacks, fallbacks, "case {case}: the stage-wise solver did not converge");
            solved += 1;
            for other in [&a, &b] {
                assert!(
                    (r.cost - other.cost).abs() <= 1e-6 * r.cost.abs().max(1e-3),
                    "case {case}: {} vs {}",
                    r.cost,
                    other.cost
                );
            }
            for plan in [&r, &a, &b] {
                let c = plan.check.unwrap();
                assert!(
                    c.speed_ratio <= 1.0 + 1e-7 && c.accel_ratio <= 1.0 + 1e-7 && c.jerk_ratio <= 1.0 + 1e-7,
                    "{c:?}"
                );
                assert!(c.region_violation <= 1e-7, "{c:?}");
                // And densely sampled, independent of the Bézier argument.
                let tr = plan.trajectory.as_ref().unwrap();
                for k in 0..=400 {
                    let x = tr.state_at(1.5 + 2.0 * k as f64 / 400.0);
                    assert!(region.contains(&x.p, 1e-7), "case {case} leaves the region at step {k}");
                }
            }
        }
        assert!(solved >= 45, "only {solved} of 60 solved");
        assert_eq!(cache.stagewise, solved as u64);
    }

    /// A box crossing the leader's path during the horizon: the position-time region excludes
    /// it, and the plan never meets the box at any time.
    #[test]
    fn position_time_region_avoids_a_crossing_obstacle() {
        use crate::region::iris::{iris, IrisOptions};
        use crate::region::{domain_4d, sweep, Obstacle};
        let tau = 2.0;
        let domain = domain_4d(&Vec3::new(-1.0, -2.0, 0.0), &Vec3::new(4.0, 2.0, 2.0), tau);
        let (lo, hi) = (Vec3::new(1.2, -2.0, 0.0), Vec3::new(1.6, -1.4, 2.0));
        let vel = Vec3::new(0.0, 1.5, 0.0); // sweeps across y = 0 around t ≈ 1.1 s
        let obs = sweep(&Obstacle::from_box(&lo, &hi), &vel, tau);
        let seed = nalgebra::Vector4::new(0.0, 0.0, 1.0, 0.0);
        let r = iris(&domain, &[obs], &[seed], &IrisOptions::default()).unwrap();
        let region = r.polytope.shrunk_by(0.1);
        let pr = LeaderProblem {
            t0: 10.0,
            start: State { p: Vec3::new(0.0, 0.0, 1.0), v: Vec3::new(0.8, 0.0, 0.0), a: Vec3::zeros() },
            target: Vec3::new(3.5, 0.0, 1.0),
            limits: limits(),
            region: RegionRef::PositionTime { region: &region, t_offset: 0.0 },
        };
        let plan = plan_leader(&pr, &MpcSettings::default());
        assert_eq!(plan.status, PlanStatus::Solved, "{plan:?}");
        let tr = plan.trajectory.unwrap();
        for k in 0..=400 {
            let t = tau * k as f64 / 400.0;
            let x = tr.state_at(10.0 + t);
            let (blo, bhi) = (lo + vel * t, hi + vel * t);
            let d = Vec3::new(
                (blo.x - x.p.x).max(x.p.x - bhi.x).max(0.0),
                (blo.y - x.p.y).max(x.p.y - bhi.y).max(0.0),
                (blo.z - x.p.z).max(x.p.z - bhi.z).max(0.0),
            )
            .norm();
            assert!(d >= 0.1 - 1e-6, "t = {t}: {d} m from the moving box");
        }
    }

    #[test]
    fn bad_starts_are_statuses_and_braking_stays_within_the_jerk_limit() {
        let region = HPolytope::<3>::from_box(&Vec3::new(0.0, 0.0, 0.0), &Vec3::new(1.0, 1.0, 1.0));
        let base = LeaderProblem {
            t0: 0.0,
            start: State::at_rest(Vec3::new(0.5, 0.5, 0.5)),
            target: Vec3::new(0.9, 0.5, 0.5),
            limits: limits(),
            region: RegionRef::Space(&region),
        };
        let st = MpcSettings::default();
        let outside = LeaderProblem { start: State::at_rest(Vec3::new(2.0, 0.5, 0.5)), ..base };
        assert!(matches!(plan_leader(&outside, &st).status, PlanStatus::InfeasibleStart { .. }));
        let fast = LeaderProblem { start: State { v: Vec3::new(1.5, 0.0, 0.0), ..base.start }, ..base };
        assert!(matches!(plan_leader(&fast, &st).status, PlanStatus::InfeasibleStart { .. }));
        let nan = LeaderProblem { target: Vec3::new(f64::NAN, 0.0, 0.0), ..base };
        assert!(matches!(plan_leader(&nan, &st).status, PlanStatus::InfeasibleStart { .. }));
        // Empty region: the start cannot be inside.
        let mut empty = region.clone();
        empty.push(Vec3::x(), -1.0);
        let e = LeaderProblem { region: RegionRef::Space(&empty), ..base };
        assert!(matches!(plan_leader(&e, &st).status, PlanStatus::InfeasibleStart { .. }));
        // Moving fast towards a wall 0.4 m away: no plan can stop in time.
        let wall = LeaderProblem {
            start: State { p: Vec3::new(0.6, 0.5, 0.5), v: Vec3::new(0.99, 0.0, 0.0), a: Vec3::new(1.9, 0.0, 0.0) },
            ..base
        };
        let mut cache = MpcCache::default();
        let w = plan_leader_cached(&wall, &st, &mut cache);
        assert!(matches!(w.status, PlanStatus::Infeasible | PlanStatus::Failed { .. }), "{:?}", w.status);
        // The stage-wise solver cannot prove infeasibility; it hands the problem to Clarabel.
        assert_eq!((cache.stagewise, cache.fallbacks), (0, 1));
        // Braking from a start beyond the limits: jerk within j_max, finite, slowing down.
        let over = State { p: Vec3::zeros(), v: Vec3::new(1.3, 0.2, 0.0), a: Vec3::new(2.5, 0.0, 0.0) };
        let (tr, c) = braking(0.0, &over, &limits(), &st);
        assert!(c.jerk_ratio <= 1.0 + 1e-12, "{c:?}");
        let end = tr.final_state();
        assert!(end.is_finite() && end.v.norm() < 0.05 && end.a.norm() < 0.05, "{end:?}");
        let (_, c2) =
            braking(0.0, &State { v: Vec3::new(0.9, 0.0, 0.0), ..State::at_rest(Vec3::zeros()) }, &limits(), &st);
        assert!(c2.speed_ratio <= 1.0 + 1e-7 && c2.accel_ratio <= 1.0 + 1e-7, "{c2:?}");
    }

    /// Random connected graphs and costs: after diameter rounds every agent holds the global
    /// minimum (ties to the lower id), and the adopted trajectory is bit-identical everywhere.
    #[test]
    fn min_cost_agreement_reaches_the_global_minimum_after_diameter_rounds() {
        use crate::graph::{AgentId, CommGraph};
        use crate::message::Candidate;
        let mut s = 0x1357_9bdf_2468_ace0u64;
        for case in 0..50 {
            let n = 2 + case % 12;
            let mut edges = Vec::new();
            for i in 1..n {
                edges.push(((rnd(&mut s) * i as f64) as usize, i));
            }
            let graph = CommGraph::from_edges(
                n,
                &edges.iter().map(|&(i, j)| (i as u32 + 1, j as u32 + 1)).collect::<Vec<_>>(),
                &[1],
            )
            .unwrap();
            let d = graph.diameter().unwrap();
            let mut agents: Vec<MinCostAgreement> = (0..n)
                .map(|i| {
                    // Some ties and some infeasible (∞) candidates.
                    let cost = match (rnd(&mut s) * 5.0) as u32 {
                        0 => f64::INFINITY,
                        1 => 1.0,
                        _ => 1.0 + rnd(&mut s),
                    };
                    MinCostAgreement::new(Candidate {
                        epoch: 7,
                        cost,
                        origin: AgentId::from_index(i),
                        t0: 0.0,
                        start: State::at_rest(Vec3::new(i as f64, 0.0, 0.0)),
                        step: 0.1,
                        jerks: vec![Vec3::new(rnd(&mut s), 0.0, 0.0); 3],
                    })
                })
                .collect();
            let best = agents
                .iter()
                .map(|a| a.best().clone())
                .min_by(|a, b| a.cost.total_cmp(&b.cost).then(a.origin.cmp(&b.origin)))
                .unwrap();
            for _ in 0..d {
                let out: Vec<Candidate> = agents.iter().map(|a| a.outgoing().clone()).collect();
                for (i, a) in agents.iter_mut().enumerate() {
                    for &nb in graph.neighbours(AgentId::from_index(i)) {
                        a.receive(&out[nb.index()]);
                    }
                }
            }
            for a in &agents {
                assert_eq!(a.best(), &best, "case {case}");
                assert_eq!(a.trajectory(), agents[0].trajectory());
            }
            // Other epochs and NaN costs never win.
            let mut a = agents[0].clone();
            assert!(!a.receive(&Candidate { epoch: 8, cost: -1.0, ..best.clone() }));
            assert!(!a.receive(&Candidate { cost: f64::NAN, ..best.clone() }));
        }
    }
}
