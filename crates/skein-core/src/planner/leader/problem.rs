//! The MPC problem of the leader (and, with [`Extra`], of the switching planner) as data, built
//! once: the constraints in the stage-wise form of [`super::super::stagewise`] (each acts on one
//! grid state through a Bézier control point c₀p + c₁v + c₂a, or on one jerk), the quadratic cost
//! per grid point, and the continuous-time check of a solution.

// Index loops mirror the matrix algebra (rows, columns of P).
#![allow(clippy::needless_range_loop)]

use super::super::stagewise::{self, Con, V9};
use super::{Extra, LeaderProblem, MpcSettings, PlanCheck, PlanStatus, RegionRef};
use crate::dynamics::{Limits, State, Vec3};
use crate::poly;
use crate::trajectory::Trajectory;

/// The faces of the region as (spatial normal, time coefficient, offset, time offset).
pub(crate) fn faces(region: &RegionRef<'_>) -> Vec<(Vec3, f64, f64)> {
    match region {
        RegionRef::None => Vec::new(),
        RegionRef::Space(p) => p.a.iter().zip(&p.b).map(|(a, b)| (*a, 0.0, *b)).collect(),
        RegionRef::PositionTime { region, t_offset } => {
            region.a.iter().zip(&region.b).map(|(a, b)| (Vec3::new(a.x, a.y, a.z), a.w, b - a.w * t_offset)).collect()
        }
    }
}

/// max over faces of aᵀp + a_t t − b at the point (p, t) (t from the plan start).
pub(crate) fn face_violation(faces: &[(Vec3, f64, f64)], p: &Vec3, t: f64) -> f64 {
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

/// The built problem: grid (n steps of h s), start, constraints and cost
/// ½ Σ xᵀ diag(wx) x + gxᵀx + ½ Σ uᵀ diag(wu) u + guᵀu + cost0.
pub(crate) struct Built {
    pub n: usize,
    pub h: f64,
    pub x0: State,
    pub x0v: V9,
    pub cons: Vec<Con>,
    pub wx: Vec<V9>,
    pub gx: Vec<V9>,
    pub wu: Vec<Vec3>,
    pub gu: Vec<Vec3>,
    pub cost0: f64,
    pub limits: Limits,
}

/// Builds the problem, or says why the start makes it infeasible.
pub(crate) fn build(problem: &LeaderProblem<'_>, settings: &MpcSettings, extra: &Extra) -> Result<Built, PlanStatus> {
    let n = settings.steps;
    if n == 0 || !settings.horizon.is_finite() || settings.horizon <= 0.0 {
        return Err(PlanStatus::Failed { reason: "steps must be > 0 and the horizon positive".into() });
    }
    let x0 = problem.start;
    if !x0.is_finite() || !problem.target.iter().all(|v| v.is_finite()) {
        return Err(PlanStatus::InfeasibleStart { what: "start or target is not finite".into() });
    }
    let h = settings.horizon / n as f64;
    let lim = problem.limits;
    let k = 1.0 - settings.tighten;
    let (vmax, amax, jmax) = (lim.v_max * k, lim.a_max * k, lim.j_max * k);
    if x0.v.norm() > lim.v_max || x0.a.norm() > lim.a_max {
        return Err(PlanStatus::InfeasibleStart { what: "the start exceeds v_max or a_max".into() });
    }
    let fs = faces(&problem.region);
    if face_violation(&fs, &x0.p, 0.0) > 0.0 {
        return Err(PlanStatus::InfeasibleStart { what: "the start is outside the region".into() });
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
                        return Err(PlanStatus::InfeasibleStart {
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
                        return Err(PlanStatus::InfeasibleStart {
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
                    return Err(PlanStatus::InfeasibleStart { what: "the start violates a separating plane".into() });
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
        let mut t = V9::zeros();
        t.fixed_rows_mut::<3>(0).copy_from(&problem.target);
        t
    };
    let mut wx = vec![V9::zeros(); n + 1];
    let mut gx = vec![V9::zeros(); n + 1];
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
    Ok(Built { n, h, x0, x0v, cons, wx, gx, wu, gu, cost0, limits: lim })
}
