//! The maximum-volume inscribed ellipsoid (MVIE) of an H-polytope, IRIS's step (b).
//!
//! With the ellipsoid written E = {L u + d : ‖u‖ ≤ 1}, L lower-triangular with a positive
//! diagonal (a Cholesky parametrisation, so no PSD cone is needed), E ⊆ {x : aₖᵀx ≤ bₖ} iff
//! ‖Lᵀaₖ‖ ≤ bₖ − aₖᵀd, and the problem is
//!
//! ```text
//! maximise Σⱼ log Lⱼⱼ   subject to   ‖Lᵀaₖ‖ ≤ bₖ − aₖᵀd   (k = 1..m)
//! ```
//!
//! with D(D+1)/2 + D variables (9 in 3-D, 14 in 4-D). [`mvie`] solves it natively by a
//! barrier method: minimise t·(−Σ log Lⱼⱼ) − Σₖ log((bₖ − aₖᵀd)² − ‖Lᵀaₖ‖²) by damped Newton
//! for increasing t, until the duality-gap bound 2m/t is below the tolerance. Each constraint
//! touches every variable through one row only, so the Hessian is assembled in O(m·p²) with
//! p ≤ 14 and solved by a dense Cholesky factorisation. [`mvie_clarabel`] solves the same
//! problem with Clarabel (exponential and second-order cones) as the reference the native
//! solver is tested against.

#![allow(clippy::needless_range_loop)]

use nalgebra::{DVector, SMatrix};

use crate::geometry::{Ellipsoid, HPolytope, Point};

/// Why the MVIE could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MvieError {
    /// The polytope has no interior (or is unbounded, so the LP for a start point failed).
    #[error("the polytope has an empty interior or is unbounded")]
    NoInterior,
    /// Newton's method failed to make progress (numerical trouble).
    #[error("the barrier method stalled (t = {t:e})")]
    Stalled {
        /// Barrier parameter reached.
        t: f64,
    },
    /// The reference solver did not report an optimal solution.
    #[error("the reference solver returned {0}")]
    Reference(String),
}

/// Settings of the native solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MvieSettings {
    /// Stop when the duality-gap bound 2m/t on log det L is below this (≈ relative volume error).
    pub gap_tol: f64,
    /// Factor by which t grows between centring steps.
    pub t_factor: f64,
    /// Newton decrement² / 2 at which a centring step stops. The decrement is invariant to the
    /// barrier's scale, but at large t rounding keeps it from going much below ~1e-9, so a
    /// tighter value only wastes steps (the final gap bound is set by `gap_tol`).
    pub newton_tol: f64,
}

impl Default for MvieSettings {
    fn default() -> Self {
        Self { gap_tol: 1e-9, t_factor: 50.0, newton_tol: 1e-7 }
    }
}

/// The result of an MVIE solve.
#[derive(Debug, Clone, PartialEq)]
pub struct MvieSolution<const D: usize> {
    /// The ellipsoid.
    pub ellipsoid: Ellipsoid<D>,
    /// Newton steps taken.
    pub newton_steps: usize,
}

/// Largest number of variables (D = 4: 10 entries of L and 4 of d).
const PMAX: usize = 14;

/// Solves H x = g for the lower triangle of the symmetric positive-definite `h` (row-major,
/// n×n; overwritten by its Cholesky factor). Returns false if H is not positive definite.
fn cholesky_solve(h: &mut [f64], n: usize, g: &[f64], x: &mut [f64]) -> bool {
    for j in 0..n {
        let mut d = h[j * n + j];
        for k in 0..j {
            d -= h[j * n + k] * h[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        h[j * n + j] = d;
        for i in (j + 1)..n {
            let mut v = h[i * n + j];
            for k in 0..j {
                v -= h[i * n + k] * h[j * n + k];
            }
            h[i * n + j] = v / d;
        }
    }
    // L y = g, then Lᵀ x = y.
    for i in 0..n {
        let mut v = g[i];
        for k in 0..i {
            v -= h[i * n + k] * x[k];
        }
        x[i] = v / h[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in (i + 1)..n {
            v -= h[k * n + i] * x[k];
        }
        x[i] = v / h[i * n + i];
    }
    true
}

/// Variable layout: the lower-triangular entries of L row by row, then d.
struct Layout<const D: usize> {
    /// For each variable: (row of u = (s, w), index into a, sign).
    map: Vec<(usize, usize, f64)>,
    /// Variable index of Lⱼⱼ.
    diag: [usize; 8],
}

impl<const D: usize> Layout<D> {
    fn new() -> Self {
        assert!(D <= 4, "the MVIE solver supports up to 4 dimensions");
        let mut map = Vec::new();
        let mut diag = [0usize; 8];
        for i in 0..D {
            for c in 0..=i {
                if c == i {
                    diag[i] = map.len();
                }
                // w_c = Σ_{i ≥ c} L_ic a_i
                map.push((1 + c, i, 1.0));
            }
        }
        for j in 0..D {
            // s = b − aᵀd
            map.push((0, j, -1.0));
        }
        Self { map, diag }
    }
    fn p(&self) -> usize {
        self.map.len()
    }
    fn unpack(&self, z: &DVector<f64>) -> (SMatrix<f64, D, D>, Point<D>) {
        let mut l = SMatrix::<f64, D, D>::zeros();
        let mut k = 0;
        for i in 0..D {
            for c in 0..=i {
                l[(i, c)] = z[k];
                k += 1;
            }
        }
        let d = Point::<D>::from_fn(|j, _| z[k + j]);
        (l, d)
    }
    fn pack(&self, l: &SMatrix<f64, D, D>, d: &Point<D>) -> DVector<f64> {
        let mut z = DVector::zeros(self.p());
        let mut k = 0;
        for i in 0..D {
            for c in 0..=i {
                z[k] = l[(i, c)];
                k += 1;
            }
        }
        for j in 0..D {
            z[k + j] = d[j];
        }
        z
    }
}

/// Barrier value at z, or None outside the domain.
fn barrier<const D: usize>(lay: &Layout<D>, p: &HPolytope<D>, z: &DVector<f64>, t: f64) -> Option<f64> {
    let (l, d) = lay.unpack(z);
    let mut f = 0.0;
    for j in 0..D {
        let v = l[(j, j)];
        if v <= 0.0 {
            return None;
        }
        f -= t * v.ln();
    }
    for (a, b) in p.a.iter().zip(&p.b) {
        let s = b - a.dot(&d);
        let w = l.transpose() * a;
        let g = s * s - w.norm_squared();
        if s <= 0.0 || g <= 0.0 {
            return None;
        }
        f -= g.ln();
    }
    Some(f)
}

/// A strictly feasible start: the given ellipsoid if its centre is strictly inside (shrunk to
/// fit), else a ball at the Chebyshev centre.
fn start<const D: usize>(p: &HPolytope<D>, guess: Option<&Ellipsoid<D>>) -> Result<Ellipsoid<D>, MvieError> {
    if let Some(e) = guess {
        let mut alpha = f64::INFINITY;
        let mut ok = true;
        for (a, b) in p.a.iter().zip(&p.b) {
            let s = b - a.dot(&e.d);
            if s <= 1e-12 * (1.0 + b.abs()) {
                ok = false;
                break;
            }
            let w = (e.c.transpose() * a).norm();
            if w > 0.0 {
                alpha = alpha.min(s / w);
            }
        }
        if ok && alpha.is_finite() && alpha > 1e-9 {
            return Ok(Ellipsoid { c: e.c * (0.95 * alpha).min(1.0), d: e.d });
        }
    }
    let (c, r) = p.chebyshev_center().ok_or(MvieError::NoInterior)?;
    if r <= 1e-12 {
        return Err(MvieError::NoInterior);
    }
    Ok(Ellipsoid::ball(c, 0.9 * r))
}

/// The MVIE of `p` (which must be bounded with a non-empty interior), starting from `guess`
/// when it is strictly inside.
pub fn mvie<const D: usize>(
    p: &HPolytope<D>,
    guess: Option<&Ellipsoid<D>>,
    settings: &MvieSettings,
) -> Result<MvieSolution<D>, MvieError> {
    let p = &p.normalized();
    let lay = Layout::<D>::new();
    let np = lay.p();
    let e0 = start(p, guess)?;
    let mut z = lay.pack(&e0.c, &e0.d);
    let m = p.faces() as f64;
    let nu = 2.0 * m;
    // Start t so that the two parts of the objective are of similar size.
    let mut t = 1.0f64.max(nu / D as f64 * 0.1);
    let mut steps = 0usize;
    // Stack storage for the Newton system (p ≤ 14 for D ≤ 4): no allocation in the loop.
    let mut grad = [0.0f64; PMAX];
    let mut hess = [0.0f64; PMAX * PMAX];
    let mut dz = [0.0f64; PMAX];
    let mut coef = [0.0f64; PMAX];
    let mut hu = [0.0f64; 25];
    loop {
        // Centring by damped Newton.
        for _ in 0..50 {
            grad[..np].fill(0.0);
            hess[..np * np].fill(0.0);
            let (l, d) = lay.unpack(&z);
            for j in 0..D {
                let v = l[(j, j)];
                let k = lay.diag[j];
                grad[k] -= t / v;
                hess[k * np + k] += t / (v * v);
            }
            let r = D + 1;
            for (a, b) in p.a.iter().zip(&p.b) {
                let s = b - a.dot(&d);
                let w = l.transpose() * a;
                let g = s * s - w.norm_squared();
                // u = (s, w), Qu = (s, −w); ∇φ = −(2/g) Qu; ∇²φ = −(2/g) Q + (4/g²) Qu Quᵀ.
                let mut qu = [0.0f64; 5];
                qu[0] = s;
                for c in 0..D {
                    qu[1 + c] = -w[c];
                }
                let inv_g = 1.0 / g;
                for i in 0..r {
                    for j in 0..r {
                        let qd = if i == j {
                            if i == 0 {
                                1.0
                            } else {
                                -1.0
                            }
                        } else {
                            0.0
                        };
                        hu[i * r + j] = -2.0 * inv_g * qd + 4.0 * inv_g * inv_g * qu[i] * qu[j];
                    }
                }
                for (pi, &(rp, ap, sp)) in lay.map.iter().enumerate() {
                    coef[pi] = sp * a[ap];
                    grad[pi] += coef[pi] * (-2.0 * inv_g * qu[rp]);
                }
                for (pi, &(rp, _, _)) in lay.map.iter().enumerate() {
                    let cp = coef[pi];
                    let row = &hu[rp * r..rp * r + r];
                    let hrow = &mut hess[pi * np..pi * np + pi + 1];
                    for (qi, h) in hrow.iter_mut().enumerate() {
                        *h += cp * coef[qi] * row[lay.map[qi].0];
                    }
                }
            }
            if !cholesky_solve(&mut hess[..np * np], np, &grad[..np], &mut dz[..np]) {
                return Err(MvieError::Stalled { t });
            }
            let lambda2: f64 = (0..np).map(|i| grad[i] * dz[i]).sum();
            steps += 1;
            if lambda2 / 2.0 <= settings.newton_tol {
                break;
            }
            // Backtracking line search: stay in the domain, Armijo decrease.
            let f0 = barrier(&lay, p, &z, t).ok_or(MvieError::Stalled { t })?;
            let mut step = 1.0;
            let mut moved = false;
            for _ in 0..60 {
                let cand = DVector::from_fn(np, |i, _| z[i] - step * dz[i]);
                if let Some(f) = barrier(&lay, p, &cand, t) {
                    if f <= f0 - 0.25 * step * lambda2 {
                        z = cand;
                        moved = true;
                        break;
                    }
                }
                step *= 0.5;
            }
            if !moved {
                // No decrease possible at machine precision: centred as well as it gets.
                break;
            }
        }
        if nu / t < settings.gap_tol {
            break;
        }
        t *= settings.t_factor;
    }
    let (l, d) = lay.unpack(&z);
    Ok(MvieSolution { ellipsoid: Ellipsoid { c: l, d }, newton_steps: steps })
}

/// The MVIE solved by Clarabel (exponential cones for log Lⱼⱼ, second-order cones for the
/// containment): the reference for [`mvie`].
pub fn mvie_clarabel<const D: usize>(p: &HPolytope<D>) -> Result<Ellipsoid<D>, MvieError> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::*};
    let p = &p.normalized();
    let lay = Layout::<D>::new();
    let nl = lay.p() - D; // L entries
    let n = lay.p() + D; // + τ_j
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut cones = Vec::new();
    let mut row = 0usize;
    // (τ_j, 1, L_jj) ∈ K_exp: e^{τ_j} ≤ L_jj. Rows: s = b − A x.
    for j in 0..D {
        ri.push(row);
        ci.push(lay.p() + j);
        vi.push(-1.0);
        b.push(0.0);
        b.push(1.0);
        ri.push(row + 2);
        ci.push(lay.diag[j]);
        vi.push(-1.0);
        b.push(0.0);
        row += 3;
        cones.push(ExponentialConeT());
    }
    // (b_k − a_kᵀd, Lᵀa_k) ∈ SOC.
    for (a, bk) in p.a.iter().zip(&p.b) {
        for (var, &(r, ai, sign)) in lay.map.iter().enumerate() {
            // row r of u: u_0 = b − aᵀd (sign −1 on d), u_c = Σ L_ic a_i.
            let coef = sign * a[ai];
            if coef != 0.0 {
                ri.push(row + r);
                ci.push(var);
                vi.push(-coef);
            }
        }
        b.push(*bk);
        b.extend(std::iter::repeat_n(0.0, D));
        row += D + 1;
        cones.push(SecondOrderConeT(D + 1));
    }
    let _ = nl;
    let a_mat = CscMatrix::new_from_triplets(row, n, ri, ci, vi);
    let pm = CscMatrix::zeros((n, n));
    let mut q = vec![0.0; n];
    for qj in q.iter_mut().skip(lay.p()) {
        *qj = -1.0;
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .map_err(|e| MvieError::Reference(e.to_string()))?;
    let mut solver =
        DefaultSolver::new(&pm, &q, &a_mat, &b, &cones, settings).map_err(|e| MvieError::Reference(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        s => return Err(MvieError::Reference(format!("{s:?}"))),
    }
    let z = DVector::from_iterator(lay.p(), solver.solution.x.iter().take(lay.p()).copied());
    let (l, d) = lay.unpack(&z);
    Ok(Ellipsoid { c: l, d })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector3, Vector4};

    #[test]
    fn box_mvie_is_the_inscribed_axis_ellipsoid() {
        let p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(4.0, 2.0, 1.0));
        let s = mvie(&p, None, &MvieSettings::default()).unwrap();
        let e = &s.ellipsoid;
        assert!((e.d - Vector3::new(2.0, 1.0, 0.5)).norm() < 1e-6, "{:?}", e.d);
        assert!((e.det() - 2.0 * 1.0 * 0.5).abs() < 1e-8, "{}", e.det());
    }

    #[test]
    fn simplex_mvie_matches_closed_form() {
        // Regular-ish: the MVIE of the simplex {x ≥ 0, Σx ≤ 1} in 3-D is a ball? No: for the
        // standard simplex the MVIE has centre at the centroid (1/4, 1/4, 1/4).
        let mut p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(10.0, 10.0, 10.0));
        p.push(Vector3::new(1.0, 1.0, 1.0), 1.0);
        let s = mvie(&p, None, &MvieSettings::default()).unwrap();
        assert!((s.ellipsoid.d - Vector3::new(0.25, 0.25, 0.25)).norm() < 1e-6, "{:?}", s.ellipsoid.d);
        let c = mvie_clarabel(&p).unwrap();
        assert!((s.ellipsoid.det() / c.det() - 1.0).abs() < 1e-6);
    }

    fn random_polytope<const D: usize>(seed: u64, m: usize) -> HPolytope<D> {
        let mut s = seed | 1;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s as f64 / u64::MAX as f64) * 2.0 - 1.0
        };
        let mut p = HPolytope::<D>::from_box(&Point::<D>::from_element(-2.0), &Point::<D>::from_element(2.0));
        for _ in 0..m {
            let a = Point::<D>::from_fn(|_, _| rnd());
            p.push(a, 0.3 + rnd().abs() * a.norm());
        }
        p
    }

    #[test]
    fn native_matches_clarabel_on_random_polytopes_3d_and_4d() {
        for seed in 1..=40u64 {
            let p3 = random_polytope::<3>(seed, 4 + (seed as usize % 40));
            let a = mvie(&p3, None, &MvieSettings::default()).unwrap().ellipsoid;
            let b = mvie_clarabel(&p3).unwrap();
            assert!((a.det() / b.det() - 1.0).abs() < 1e-6, "3-D seed {seed}: {} vs {}", a.det(), b.det());
            let p4 = random_polytope::<4>(seed + 1000, 4 + (seed as usize % 40));
            let a = mvie(&p4, None, &MvieSettings::default()).unwrap().ellipsoid;
            let b = mvie_clarabel(&p4).unwrap();
            assert!((a.det() / b.det() - 1.0).abs() < 1e-6, "4-D seed {seed}: {} vs {}", a.det(), b.det());
            // The ellipsoid is inside: support ≤ b on every face.
            for (f, bf) in p4.a.iter().zip(&p4.b) {
                assert!(a.support(f) <= bf + 1e-9);
            }
        }
        let _ = Vector4::<f64>::zeros();
    }

    #[test]
    fn empty_interior_is_an_error() {
        let mut p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(1.0, 1.0, 1.0));
        p.push(Vector3::new(1.0, 0.0, 0.0), -0.5);
        assert_eq!(mvie(&p, None, &MvieSettings::default()).unwrap_err(), MvieError::NoInterior);
    }
}
