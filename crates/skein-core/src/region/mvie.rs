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
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MvieSettings {
    /// Stop when the duality-gap bound 2m/t on log det L is below this (≈ relative volume error).
    pub gap_tol: f64,
    /// Factor by which t grows between centring steps.
    pub t_factor: f64,
    /// Newton decrement² / 2 at which a centring step stops. The decrement is invariant to the
    /// barrier's scale, but at large t rounding keeps it from going much below ~1e-9, so a
    /// tighter value only wastes steps (the final gap bound is set by `gap_tol`).
    pub newton_tol: f64,
    /// Barrier parameter at which a warm-started solve begins (a guess that was optimal for a
    /// nearby polytope is close to the central path only at large t).
    pub warm_t: f64,
}

impl Default for MvieSettings {
    fn default() -> Self {
        Self { gap_tol: 1e-9, t_factor: 50.0, newton_tol: 1e-7, warm_t: 1.0 }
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

/// Cholesky factorisation in place of the lower triangle of the symmetric `h` (row-major,
/// n×n). Returns false if H is not positive definite.
fn cholesky_factor(h: &mut [f64], n: usize) -> bool {
    #[inline(always)]
    fn dot(x: &[f64], y: &[f64]) -> f64 {
        x.iter().zip(y).map(|(a, b)| a * b).sum()
    }
    for j in 0..n {
        let (head, tail) = h.split_at_mut((j + 1) * n);
        let rj = &mut head[j * n..j * n + j + 1];
        let d = rj[j] - dot(&rj[..j], &rj[..j]);
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        rj[j] = d;
        let rj = &rj[..j];
        for i in (j + 1)..n {
            let ri = &mut tail[(i - j - 1) * n..(i - j - 1) * n + j + 1];
            ri[j] = (ri[j] - dot(&ri[..j], rj)) / d;
        }
    }
    true
}

/// Factors the Hessian; if rounding made it indefinite (near the boundary at large t, where
/// its condition number is large), retries with a diagonal shift of growing relative size.
fn factor_regularised(hess: &mut [f64; PMAX * PMAX], np: usize) -> bool {
    let saved = *hess;
    if cholesky_factor(&mut hess[..np * np], np) {
        return true;
    }
    let scale = (0..np).map(|i| saved[i * np + i].abs()).fold(0.0, f64::max);
    let mut shift = 1e-14 * scale;
    for _ in 0..8 {
        *hess = saved;
        for i in 0..np {
            hess[i * np + i] += shift;
        }
        if cholesky_factor(&mut hess[..np * np], np) {
            return true;
        }
        shift *= 100.0;
    }
    false
}

/// Solves L Lᵀ x = g with the factor from [`cholesky_factor`].
fn cholesky_solve(h: &[f64], n: usize, g: &[f64], x: &mut [f64]) {
    for i in 0..n {
        let row = &h[i * n..i * n + i + 1];
        let v = g[i] - row[..i].iter().zip(&x[..i]).map(|(a, b)| a * b).sum::<f64>();
        x[i] = v / row[i];
    }
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in (i + 1)..n {
            v -= h[k * n + i] * x[k];
        }
        x[i] = v / h[i * n + i];
    }
}

/// Variable layout: the lower-triangular entries of L row by row, then d.
struct Layout<const D: usize> {
    /// For each variable: (row of u = (s, w), index into a, sign).
    map: Vec<(usize, usize, f64)>,
    /// Variable index of Lⱼⱼ.
    diag: [usize; 8],
    /// Pairs (p, q), q ≤ p, of variables that enter the same component of u (where the
    /// constraint's Hessian has its diagonal part).
    pairs: Vec<(usize, usize)>,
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
        let mut pairs = Vec::new();
        for pi in 0..map.len() {
            for qi in 0..=pi {
                if map[pi].0 == map[qi].0 {
                    pairs.push((pi, qi));
                }
            }
        }
        Self { map, diag, pairs }
    }
    fn p(&self) -> usize {
        self.map.len()
    }
    fn unpack(&self, z: &DVector<f64>) -> (SMatrix<f64, D, D>, Point<D>) {
        let mut arr = [0.0f64; PMAX];
        arr[..self.p()].copy_from_slice(&z.as_slice()[..self.p()]);
        unpack::<D>(&arr)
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

/// The lower-triangular L and the centre d stored in the variable vector z.
#[inline]
fn unpack<const D: usize>(z: &[f64; PMAX]) -> (SMatrix<f64, D, D>, Point<D>) {
    let mut l = SMatrix::<f64, D, D>::zeros();
    let mut k = 0;
    for i in 0..D {
        for c in 0..=i {
            l[(i, c)] = z[k];
            k += 1;
        }
    }
    (l, Point::<D>::from_fn(|j, _| z[k + j]))
}

/// Barrier value t·(−Σ log Lⱼⱼ) − Σₖ log(sₖ² − ‖wₖ‖²) at z, or None outside the domain.
/// The logarithms are taken of running products (one `ln` per many faces), rescaled before
/// they could leave the floating-point range.
fn barrier<const D: usize>(p: &HPolytope<D>, z: &[f64; PMAX], t: f64) -> Option<f64> {
    let (l, d) = unpack::<D>(z);
    let mut diag = 1.0;
    for j in 0..D {
        let v = l[(j, j)];
        if v <= 0.0 {
            return None;
        }
        diag *= v;
    }
    let mut f = -t * diag.ln();
    let mut prod = 1.0f64;
    for (a, b) in p.a.iter().zip(&p.b) {
        let s = b - a.dot(&d);
        let g = s * s - l.tr_mul(a).norm_squared();
        if s <= 0.0 || g <= 0.0 {
            return None;
        }
        prod *= g;
        if !(1e-150..=1e150).contains(&prod) {
            f -= prod.ln();
            prod = 1.0;
        }
    }
    Some(f - prod.ln())
}

/// Gradient and Hessian (lower triangle, row-major np×np) of the barrier at a feasible z.
fn newton_system<const D: usize>(
    lay: &Layout<D>,
    p: &HPolytope<D>,
    z: &[f64; PMAX],
    t: f64,
    grad: &mut [f64; PMAX],
    hess: &mut [f64; PMAX * PMAX],
) {
    let np = lay.p();
    grad[..np].fill(0.0);
    hess[..np * np].fill(0.0);
    let (l, d) = unpack::<D>(z);
    for j in 0..D {
        let v = l[(j, j)];
        let k = lay.diag[j];
        grad[k] -= t / v;
        hess[k * np + k] += t / (v * v);
    }
    let mut coef = [0.0f64; PMAX];
    let mut y = [0.0f64; PMAX];
    for (a, b) in p.a.iter().zip(&p.b) {
        let s = b - a.dot(&d);
        let w = l.tr_mul(a);
        let g = s * s - w.norm_squared();
        // u = (s, w), Qu = (s, −w), φ = −log(uᵀQu): ∇φ = −(2/g) Qu (chain rule through
        // u = M z) and ∇²φ = (4/g²) Qu Quᵀ − (2/g) Q. With yₚ = (∂u/∂zₚ)ᵀ Qu the Hessian is
        // the rank-one (4/g²) y yᵀ plus −(2/g) Q on pairs of variables in the same component.
        let mut qu = [0.0f64; 5];
        qu[0] = s;
        for c in 0..D {
            qu[1 + c] = -w[c];
        }
        let inv_g = 1.0 / g;
        // Only the variables whose coefficient aⱼ is non-zero enter (faces of boxes and of
        // static obstacles in position-time are sparse).
        let mut nz = [0usize; PMAX];
        let mut nnz = 0;
        for (pi, &(rp, ap, sp)) in lay.map.iter().enumerate() {
            coef[pi] = sp * a[ap];
            y[pi] = coef[pi] * qu[rp];
            if coef[pi] != 0.0 {
                grad[pi] -= 2.0 * inv_g * y[pi];
                nz[nnz] = pi;
                nnz += 1;
            }
        }
        let alpha = 4.0 * inv_g * inv_g;
        let nz = &nz[..nnz];
        for (x, &pi) in nz.iter().enumerate() {
            let ay = alpha * y[pi];
            let row = pi * np;
            for &qi in &nz[..=x] {
                hess[row + qi] += ay * y[qi];
            }
        }
        for &(pi, qi) in &lay.pairs {
            if coef[pi] != 0.0 && coef[qi] != 0.0 {
                let beta = if lay.map[pi].0 == 0 { -2.0 * inv_g } else { 2.0 * inv_g };
                hess[pi * np + qi] += beta * coef[pi] * coef[qi];
            }
        }
    }
}

/// Whether z is strictly inside the barrier's domain (Lⱼⱼ > 0, bₖ − aₖᵀd > ‖Lᵀaₖ‖).
fn feasible<const D: usize>(p: &HPolytope<D>, z: &[f64; PMAX]) -> bool {
    let (l, d) = unpack::<D>(z);
    (0..D).all(|j| l[(j, j)] > 0.0)
        && p.a.iter().zip(&p.b).all(|(a, b)| {
            let s = b - a.dot(&d);
            s > 0.0 && s * s > l.tr_mul(a).norm_squared()
        })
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
///
/// Path following with a predictor: after centring at t, the central path's tangent
/// dz/dt = −H⁻¹∇f₀ (H the barrier's Hessian, already factored) extrapolates z to the next t,
/// using the 1/t behaviour of the path near the optimum, so that each centring needs only one
/// or two Newton corrections.
pub fn mvie<const D: usize>(
    p: &HPolytope<D>,
    guess: Option<&Ellipsoid<D>>,
    settings: &MvieSettings,
) -> Result<MvieSolution<D>, MvieError> {
    let p = &p.normalized();
    let lay = Layout::<D>::new();
    let np = lay.p();
    let e0 = start(p, guess)?;
    let mut z = [0.0f64; PMAX];
    z[..np].copy_from_slice(lay.pack(&e0.c, &e0.d).as_slice());
    let m = p.faces() as f64;
    let nu = 2.0 * m;
    // Start t so that the two parts of the objective are of similar size.
    let mut t = 1.0f64.max(nu / D as f64 * 0.1);
    if guess.is_some() && settings.warm_t > t {
        t = settings.warm_t;
    }
    let mut steps = 0usize;
    // Stack storage for the Newton system (p ≤ 14 for D ≤ 4): no allocation in the loop.
    let mut grad = [0.0f64; PMAX];
    let mut hess = [0.0f64; PMAX * PMAX];
    let mut dz = [0.0f64; PMAX];
    let mut cand = [0.0f64; PMAX];
    loop {
        // Centring by damped Newton. `factored` says whether `hess` holds the Cholesky factor
        // at the current z (needed by the predictor).
        let mut factored = false;
        for _ in 0..50 {
            newton_system(&lay, p, &z, t, &mut grad, &mut hess);
            if !factor_regularised(&mut hess, np) {
                return Err(MvieError::Stalled { t });
            }
            cholesky_solve(&hess[..np * np], np, &grad[..np], &mut dz[..np]);
            factored = true;
            let lambda2: f64 = (0..np).map(|i| grad[i] * dz[i]).sum();
            steps += 1;
            if lambda2 / 2.0 <= settings.newton_tol {
                break;
            }
            // Backtracking line search from the full step: stay in the domain, Armijo decrease.
            let f0 = barrier(p, &z, t).ok_or(MvieError::Stalled { t })?;
            let mut step = 1.0;
            let mut moved = false;
            for _ in 0..60 {
                for i in 0..np {
                    cand[i] = z[i] - step * dz[i];
                }
                if let Some(f) = barrier(p, &cand, t) {
                    if f <= f0 - 0.25 * step * lambda2 {
                        z = cand;
                        moved = true;
                        factored = false;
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
        let t_next = t * settings.t_factor;
        if factored {
            // Predictor: z(t') ≈ z + (dz/dt)·t·(1 − t/t'), with ∇f₀ = −1/Lⱼⱼ on the diagonal.
            let (l, _) = unpack::<D>(&z);
            let mut g0 = [0.0f64; PMAX];
            for j in 0..D {
                g0[lay.diag[j]] = -1.0 / l[(j, j)];
            }
            cholesky_solve(&hess[..np * np], np, &g0[..np], &mut dz[..np]);
            let scale = t * (1.0 - t / t_next);
            let mut step = 1.0;
            for _ in 0..30 {
                for i in 0..np {
                    cand[i] = z[i] - step * scale * dz[i];
                }
                if feasible(p, &cand) {
                    z = cand;
                    break;
                }
                step *= 0.5;
            }
        }
        t = t_next;
    }
    let (l, d) = unpack::<D>(&z);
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

    /// IRIS's settings (gap 1e-7, warm start at t = 100 from the previous ellipsoid, here the
    /// MVIE of the polytope before its last few faces) still agree with Clarabel to 1e-6.
    #[test]
    fn warm_started_iris_settings_match_clarabel() {
        let iris = crate::region::iris::IrisOptions::default().mvie;
        for seed in 1..=40u64 {
            let full = random_polytope::<4>(seed + 77, 6 + (seed as usize % 30));
            let mut before = full.clone();
            before.a.truncate(full.faces() - 3);
            before.b.truncate(full.faces() - 3);
            let guess = mvie(&before, None, &MvieSettings::default()).unwrap().ellipsoid;
            let a = mvie(&full, Some(&guess), &iris).unwrap().ellipsoid;
            let b = mvie_clarabel(&full).unwrap();
            assert!((a.det() / b.det() - 1.0).abs() < 1e-6, "seed {seed}: {} vs {}", a.det(), b.det());
        }
    }

    #[test]
    fn empty_interior_is_an_error() {
        let mut p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(1.0, 1.0, 1.0));
        p.push(Vector3::new(1.0, 0.0, 0.0), -0.5);
        assert_eq!(mvie(&p, None, &MvieSettings::default()).unwrap_err(), MvieError::NoInterior);
    }
}
