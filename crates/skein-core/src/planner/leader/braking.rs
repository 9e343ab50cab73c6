//! The braking trajectory: what the leader flies when no plan is found, what a vehicle flies in
//! an emergency stop or while hovering after a restart, and how a down vehicle's failsafe is
//! predicted.

// Index loops mirror the matrix algebra (rows, columns of P).
#![allow(clippy::needless_range_loop)]

use ::clarabel::algebra::CscMatrix;
use ::clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

use super::clarabel::{lin3_add, lin3_const, upper_csc, Lin, Lin3, Rows};
use super::problem::check_plan;
use super::{MpcSettings, PlanCheck, RegionRef};
use crate::dynamics::{Limits, State, Vec3};
use crate::trajectory::Trajectory;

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
