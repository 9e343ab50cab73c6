//! The braking trajectory: what the leader flies when no plan is found, what a vehicle flies in
//! an emergency stop or while hovering after a restart, and how a down vehicle's failsafe is
//! predicted.
//!
//! With skein-core's `clarabel` feature (the default) the speed and acceleration limits are
//! soft (penalised slacks), so even a start beyond them gets the closest motion. Without it the
//! stage-wise solver brakes with the limits as hard constraints, which is the same optimum
//! whenever the start is within the limits (the slacks are then zero: an exact penalty), and a
//! start beyond them falls to the last-resort law below. Either way the jerk limit holds exactly
//! and the continuous-time check says how close to the other limits the motion is.

// Index loops mirror the matrix algebra (rows, columns of P).
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;

use super::super::stagewise::{self, Con, StageProblem, StageSettings, StageWorkspace, V9};
use super::problem::check_plan;
use super::{MpcSettings, PlanCheck, RegionRef};
use crate::dynamics::{Limits, State, Vec3};
use crate::trajectory::Trajectory;

/// A braking trajectory from `start` at `t0` (s): minimises the speed over a horizon of
/// `settings.horizon` s (ending at rest as far as possible), the jerk within j_max exactly, the
/// speed and acceleration limits as constraints (see the module docs for how they are held), no
/// region. Always returns a trajectory; its continuous-time check says how close to the limits
/// it is.
pub fn braking(t0: f64, start: &State, limits: &Limits, settings: &MpcSettings) -> (Trajectory, PlanCheck) {
    // Twice the planning horizon (long enough to stop from any state within the limits) on a
    // grid of half the resolution: the fallback must be cheap, not fine.
    let n = settings.steps.max(1);
    let h = 2.0 * settings.horizon.max(1e-3) / n as f64;
    let finite = start.is_finite();
    let x0 = if finite { *start } else { State::at_rest(Vec3::zeros()) };
    #[cfg(feature = "clarabel")]
    let solved = soft_jerks(n, h, &x0, limits, settings);
    #[cfg(not(feature = "clarabel"))]
    let solved = inflated_hard_jerks(n, h, &x0, limits, settings);
    let jerks = solved.unwrap_or_else(|| damping_jerks(n, h, &x0, limits));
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

/// The braking jerks by Clarabel with the speed and acceleration limits softened by slacks;
/// `None` on a solver failure.
#[cfg(feature = "clarabel")]
fn soft_jerks(n: usize, h: f64, x0: &State, limits: &Limits, settings: &MpcSettings) -> Option<Vec<Vec3>> {
    use super::clarabel::{lin3_add, lin3_const, upper_csc, Lin, Lin3, Rows};
    use ::clarabel::algebra::CscMatrix;
    use ::clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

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
    DefaultSettingsBuilder::default()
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
}

/// The braking jerks by the stage-wise solver with the speed and acceleration limits hard, the
/// same cost as [`soft_jerks`]; `None` when it does not converge (e.g. a start beyond the
/// limits, from which no motion keeps them).
#[cfg_attr(feature = "clarabel", allow(dead_code))]
fn hard_jerks(n: usize, h: f64, x0: &State, limits: &Limits, settings: &MpcSettings) -> Option<Vec<Vec3>> {
    let mut cons = Vec::with_capacity(3 * n);
    for k in 0..n {
        cons.push(Con::SocU { k, bound: limits.j_max * (1.0 - settings.tighten) });
        cons.push(Con::SocX { k: k + 1, c: [0.0, 1.0, 0.0], bound: limits.v_max });
        cons.push(Con::SocX { k: k + 1, c: [0.0, 0.0, 1.0], bound: limits.a_max });
    }
    // ½ xᵀ diag(w) x per grid state: w = 2 × the weights of Σ ‖v_k‖² + ‖a_k‖² h² (100 × at the end).
    let mut wx = vec![V9::zeros(); n + 1];
    for (k, w) in wx.iter_mut().enumerate().skip(1) {
        let s = if k == n { 100.0 } else { 1.0 };
        for c in 0..3 {
            w[3 + c] = 2.0 * s;
            w[6 + c] = 2.0 * s * h * h;
        }
    }
    let gx = vec![V9::zeros(); n + 1];
    let wu = vec![Vector3::repeat(2.0 * settings.r * h); n];
    let gu = vec![Vector3::zeros(); n];
    let x0v = V9::from_iterator(x0.p.iter().chain(x0.v.iter()).chain(x0.a.iter()).copied());
    let sp = StageProblem { steps: n, h, x0: x0v, cons: &cons, wx: &wx, gx: &gx, wu: &wu, gu: &gu };
    let sol = stagewise::solve(&sp, &StageSettings::default(), &mut StageWorkspace::default()).ok()?;
    Some(sol.u.iter().map(|u| Vec3::new(u.x, u.y, u.z)).collect())
}

/// [`hard_jerks`] within the limits, or else within the speed and acceleration limits scaled by
/// the smallest of a few factors for which the problem is feasible: the stage-wise solver has no
/// slacks, so a start beyond the limits gets the motion that exceeds them least on this ladder.
#[cfg_attr(feature = "clarabel", allow(dead_code))]
fn inflated_hard_jerks(n: usize, h: f64, x0: &State, limits: &Limits, settings: &MpcSettings) -> Option<Vec<Vec3>> {
    [1.0, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0].into_iter().find_map(|s| {
        let wider = Limits { v_max: s * limits.v_max, a_max: s * limits.a_max, j_max: limits.j_max };
        hard_jerks(n, h, x0, &wider, settings)
    })
}

/// Last resort (solver failure): jerk against the acceleration and velocity, clipped to j_max.
fn damping_jerks(n: usize, h: f64, x0: &State, limits: &Limits) -> Vec<Vec3> {
    let mut xs = *x0;
    (0..n)
        .map(|_| {
            let want = -(xs.a / h + xs.v / (h * h));
            let j = if want.norm() > limits.j_max { want * (limits.j_max / want.norm()) } else { want };
            xs = xs.propagate(&j, h);
            j
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 }
    }

    /// Both ways to brake stop a vehicle from the same starts within the limits, within the
    /// limits, to the same optimum (the slacks of the soft form are zero there).
    #[cfg(feature = "clarabel")]
    #[test]
    fn hard_stagewise_braking_matches_the_soft_clarabel_optimum_within_the_limits() {
        let st = MpcSettings::default();
        let n = st.steps;
        let h = 2.0 * st.horizon / n as f64;
        let starts = [
            State { p: Vec3::zeros(), v: Vec3::new(0.9, 0.2, 0.0), a: Vec3::new(0.5, -1.0, 0.3) },
            State { p: Vec3::new(1.0, 2.0, 1.0), v: Vec3::new(-0.5, 0.5, 0.1), a: Vec3::zeros() },
            // Speeding up: peak speed 0.5 + 1.5² / (2 j_max) = 0.78 m/s, within v_max.
            State { p: Vec3::zeros(), v: Vec3::new(0.0, 0.0, 0.5), a: Vec3::new(0.0, 0.0, 1.5) },
        ];
        for x0 in starts {
            let soft = soft_jerks(n, h, &x0, &limits(), &st).expect("clarabel brakes");
            let hard = hard_jerks(n, h, &x0, &limits(), &st).expect("stage-wise brakes");
            let worst = soft.iter().zip(&hard).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            // Interior points to 1e-8 on a flat optimum: the jerks agree to 0.1 % of j_max.
            assert!(worst < 4e-3, "jerks differ by {worst} m/s³ from {x0:?}");
        }
    }

    #[test]
    fn braking_from_within_the_limits_stops_within_them() {
        let st = MpcSettings::default();
        let x0 = State { p: Vec3::zeros(), v: Vec3::new(0.9, 0.2, 0.0), a: Vec3::new(0.5, -1.0, 0.3) };
        let jerks = hard_jerks(st.steps, 0.2, &x0, &limits(), &st).unwrap();
        let tr = Trajectory::from_jerks(0.0, x0, &jerks.iter().map(|j| (0.2, *j)).collect::<Vec<_>>());
        let check = check_plan(&tr, &limits(), &RegionRef::None);
        assert!(check.jerk_ratio <= 1.0 + 1e-6 && check.speed_ratio <= 1.0 + 1e-6, "{check:?}");
        assert!(tr.final_state().v.norm() < 1e-2, "stopped: {:?}", tr.final_state());
        let (tr, check) = braking(0.0, &x0, &limits(), &st);
        assert!(check.speed_ratio <= 1.0 + 1e-6 && check.accel_ratio <= 1.0 + 1e-6 && check.jerk_ratio <= 1.0 + 1e-9);
        assert!(tr.final_state().v.norm() < 1e-2);
    }

    /// A start beyond the speed limit: the hard form has no solution within the limits, and the
    /// braking still returns a motion within the jerk limit that slows down (without Clarabel:
    /// within the least inflated limits that are feasible).
    #[test]
    fn braking_from_beyond_the_limits_still_slows_down() {
        let st = MpcSettings::default();
        let over = State { p: Vec3::zeros(), v: Vec3::new(1.3, 0.2, 0.0), a: Vec3::new(2.5, 0.0, 0.0) };
        assert!(hard_jerks(st.steps, 0.2, &over, &limits(), &st).is_none());
        let jerks = inflated_hard_jerks(st.steps, 0.2, &over, &limits(), &st).expect("some inflation is feasible");
        let tr = Trajectory::from_jerks(0.0, over, &jerks.iter().map(|j| (0.2, *j)).collect::<Vec<_>>());
        let check = check_plan(&tr, &limits(), &RegionRef::None);
        assert!(check.jerk_ratio <= 1.0 + 1e-6 && check.speed_ratio < 3.0, "{check:?}");
        assert!(tr.final_state().v.norm() < 1e-2 && tr.final_state().a.norm() < 1e-2, "{:?}", tr.final_state());
        // The public entry, whichever solver this build has.
        let x0 = State { p: Vec3::zeros(), v: Vec3::new(1.5, 0.0, 0.0), a: Vec3::zeros() };
        let (tr, check) = braking(0.0, &x0, &limits(), &st);
        assert!(check.jerk_ratio <= 1.0 + 1e-9);
        assert!(tr.final_state().v.norm() < 0.1, "{:?}", tr.final_state());
    }
}
