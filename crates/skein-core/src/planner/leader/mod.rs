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

mod braking;
#[cfg(feature = "clarabel")]
mod clarabel;
mod problem;
#[cfg(test)]
mod tests;

pub use braking::braking;
pub use problem::check_plan;
pub(crate) use problem::control_points;

use serde::{Deserialize, Serialize};

use super::stagewise::{self, StageProblem, StageSettings, StageWorkspace};
use crate::dynamics::{Limits, State, Vec3};
use crate::geometry::HPolytope;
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

/// A solver workspace kept between cycles (the OpEn-style cache): the stage-wise solver's
/// buffers and, when the next problem has the same structure (variables, sparsity of A and P,
/// cones — e.g. the same neighbours and no change in the set of region faces that can be
/// reached), Clarabel's solver, whose data are then updated in place instead of building a new
/// one, which saves the ordering and symbolic factorisation.
#[derive(Default)]
pub struct MpcCache {
    #[cfg(feature = "clarabel")]
    clarabel: clarabel::ClarabelCache,
    /// Solves that reused the kept Clarabel solver.
    pub reused: u64,
    /// Solves that built a new one.
    pub rebuilt: u64,
    /// Solves by the stage-wise interior point.
    pub stagewise: u64,
    /// Problems it handed on down the chain (not converged: e.g. infeasible).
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

/// The solvers of a formulation, tried in order until one returns a plan (a dispatcher chain):
/// the stage-wise interior point first, then Clarabel, which also tells infeasibility apart.
/// Without skein-core's `clarabel` feature the chain is the stage-wise solver alone, and the
/// Clarabel formulations have no solver ([`MpcSettings::validate`] says so).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Solver {
    /// [`stagewise::solve`] (Riccati recursion).
    Stagewise,
    /// Clarabel, sparse or condensed.
    #[cfg(feature = "clarabel")]
    Clarabel { condensed: bool },
}

impl Solver {
    #[cfg(feature = "clarabel")]
    fn chain(f: Formulation) -> &'static [Solver] {
        match f {
            Formulation::Riccati => &[Solver::Stagewise, Solver::Clarabel { condensed: false }],
            Formulation::Sparse => &[Solver::Clarabel { condensed: false }],
            Formulation::Condensed => &[Solver::Clarabel { condensed: true }],
        }
    }

    #[cfg(not(feature = "clarabel"))]
    fn chain(f: Formulation) -> &'static [Solver] {
        match f {
            Formulation::Riccati => &[Solver::Stagewise],
            Formulation::Sparse | Formulation::Condensed => &[],
        }
    }
}

impl Formulation {
    /// Whether this build has a solver for the formulation (the Clarabel ones need skein-core's
    /// `clarabel` feature, on by default).
    pub fn available(&self) -> bool {
        !Solver::chain(*self).is_empty()
    }
}

/// Builds the problem ([`problem::build`]), solves it through the chain of its formulation and
/// checks the solution in continuous time.
pub(crate) fn solve_plan(
    problem: &LeaderProblem<'_>,
    settings: &MpcSettings,
    extra: &Extra,
    cache: &mut MpcCache,
) -> Plan {
    let fail = |status: PlanStatus| Plan { status, trajectory: None, cost: f64::NAN, iterations: 0, check: None };
    let problem::Built { n, h, x0, x0v, cons, wx, gx, wu, gu, cost0, limits: lim } =
        match problem::build(problem, settings, extra) {
            Ok(b) => b,
            Err(status) => return fail(status),
        };
    let mut solved: Option<(Vec<Vec3>, f64, u32)> = None;
    for solver in Solver::chain(settings.formulation) {
        match solver {
            Solver::Stagewise => {
                let sp = StageProblem { steps: n, h, x0: x0v, cons: &cons, wx: &wx, gx: &gx, wu: &wu, gu: &gu };
                match stagewise::solve(&sp, &StageSettings::default(), &mut cache.stage) {
                    Ok(sol) => {
                        cache.stagewise += 1;
                        let u = sol.u.iter().map(|u| Vec3::new(u.x, u.y, u.z)).collect();
                        solved = Some((u, sol.objective, sol.iterations));
                    }
                    // Not converged (e.g. infeasible, which this solver cannot tell): the next
                    // solver in the chain decides.
                    Err(_) => cache.fallbacks += 1,
                }
            }
            #[cfg(feature = "clarabel")]
            Solver::Clarabel { condensed } => {
                match clarabel::solve_clarabel(n, h, &x0, &cons, &wx, &gx, &wu, &gu, *condensed, cache) {
                    Ok(s) => solved = Some(s),
                    Err(status) => return fail(status),
                }
            }
        }
        if solved.is_some() {
            break;
        }
    }
    let Some((jerks, obj_val, iterations)) = solved else {
        return fail(PlanStatus::Failed { reason: "no solver of the chain returned a plan".into() });
    };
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
