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
fn factor_regularised(h: &mut [f64], n: usize) -> bool {
    let mut saved = [0.0f64; PMAX * PMAX];
    saved[..n * n].copy_from_slice(&h[..n * n]);
    if cholesky_factor(&mut h[..n * n], n) {
        return true;
    }
    let scale = (0..n).map(|i| saved[i * n + i].abs()).fold(0.0, f64::max);
    let mut shift = 1e-14 * scale;
    for _ in 0..8 {
        h[..n * n].copy_from_slice(&saved[..n * n]);
        for i in 0..n {
            h[i * n + i] += shift;
        }
        if cholesky_factor(&mut h[..n * n], n) {
            return true;
        }
        shift *= 100.0;
    }
    false
}

/// The Hessian's Cholesky factor, block by block: variables that no face couples form
/// separate blocks (with static obstacles in position-time, the spatial part of the ellipsoid
/// and its time axis decouple exactly), and each block is factored on its own.
struct BlockFactor {
    /// Variables grouped block after block.
    perm: [usize; PMAX],
    /// Block b holds perm[start[b]..start[b + 1]].
    start: [usize; PMAX + 1],
    blocks: usize,
    /// Each block's factor, dense m×m, at offset off[b].
    data: [f64; PMAX * PMAX],
    off: [usize; PMAX],
}

impl BlockFactor {
    fn new() -> Self {
        Self { perm: [0; PMAX], start: [0; PMAX + 1], blocks: 0, data: [0.0; PMAX * PMAX], off: [0; PMAX] }
    }

    /// Factors the lower triangle of `hess` (n×n); false if a block is not positive definite.
    fn factor(&mut self, hess: &[f64; PMAX * PMAX], n: usize) -> bool {
        // Connected components of the sparsity graph (union-find on ≤ 14 variables).
        let mut parent = [0usize; PMAX];
        for (i, p) in parent.iter_mut().enumerate() {
            *p = i;
        }
        fn root(parent: &mut [usize; PMAX], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for p in 0..n {
            for q in 0..p {
                if hess[p * n + q] != 0.0 {
                    let (rp, rq) = (root(&mut parent, p), root(&mut parent, q));
                    if rp != rq {
                        parent[rp.max(rq)] = rp.min(rq);
                    }
                }
            }
        }
        let mut k = 0;
        self.blocks = 0;
        for r in 0..n {
            if root(&mut parent, r) != r {
                continue;
            }
            self.start[self.blocks] = k;
            for v in r..n {
                if root(&mut parent, v) == r {
                    self.perm[k] = v;
                    k += 1;
                }
            }
            self.blocks += 1;
        }
        self.start[self.blocks] = k;
        let mut off = 0;
        for b in 0..self.blocks {
            let idx = &self.perm[self.start[b]..self.start[b + 1]];
            let m = idx.len();
            self.off[b] = off;
            let blk = &mut self.data[off..off + m * m];
            for (x, &p) in idx.iter().enumerate() {
                for (y, &q) in idx[..=x].iter().enumerate() {
                    blk[x * m + y] = hess[p * n + q];
                }
            }
            if !factor_regularised(blk, m) {
                return false;
            }
            off += m * m;
        }
        true
    }

    /// Solves H x = g with the blocks' factors.
    fn solve(&self, g: &[f64], x: &mut [f64]) {
        let mut gb = [0.0f64; PMAX];
        let mut xb = [0.0f64; PMAX];
        for b in 0..self.blocks {
            let idx = &self.perm[self.start[b]..self.start[b + 1]];
            let m = idx.len();
            for (x2, &p) in idx.iter().enumerate() {
                gb[x2] = g[p];
            }
            cholesky_solve(&self.data[self.off[b]..self.off[b] + m * m], m, &gb[..m], &mut xb[..m]);
            for (x2, &p) in idx.iter().enumerate() {
                x[p] = xb[x2];
            }
        }
    }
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
    #[cfg(feature = "clarabel")]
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

/// Gradient and Hessian (lower triangle, row-major np×np) of the barrier at a feasible z;
/// returns the barrier's value there (as [`barrier`] computes it), which the line search needs.
fn newton_system<const D: usize>(
    lay: &Layout<D>,
    p: &HPolytope<D>,
    z: &[f64; PMAX],
    t: f64,
    grad: &mut [f64; PMAX],
    hess: &mut [f64; PMAX * PMAX],
) -> f64 {
    let np = lay.p();
    let mut diag = 1.0;
    let mut prod = 1.0f64;
    let mut f = 0.0;
    grad[..np].fill(0.0);
    hess[..np * np].fill(0.0);
    let (l, d) = unpack::<D>(z);
    for j in 0..D {
        let v = l[(j, j)];
        let k = lay.diag[j];
        grad[k] -= t / v;
        hess[k * np + k] += t / (v * v);
        diag *= v;
    }
    f -= t * diag.ln();
    // Variable index of L_ic (row by row) and of d_j.
    let li = |i: usize, c: usize| i * (i + 1) / 2 + c;
    let nl = D * (D + 1) / 2;
    let mut y = [0.0f64; PMAX];
    let mut nz = [0usize; PMAX];
    for (a, b) in p.a.iter().zip(&p.b) {
        let s = b - a.dot(&d);
        let w = l.tr_mul(a);
        let g = s * s - w.norm_squared();
        // u = (s, w) with s = b − aᵀd and w_c = Σ_{i ≥ c} L_ic a_i; φ = −log(s² − ‖w‖²):
        // ∇φ = −(2/g) y with y(L_ic) = −a_i w_c and y(d_j) = −a_j s, and
        // ∇²φ = (4/g²) y yᵀ + (2/g)·(a_i a_k on pairs L_ic, L_kc) − (2/g)·(a_j a_k on d_j, d_k).
        // Only variables with a non-zero a_i enter (faces of boxes, and of static obstacles in
        // position-time, are sparse).
        let inv_g = 1.0 / g;
        prod *= g;
        if !(1e-150..=1e150).contains(&prod) {
            f -= prod.ln();
            prod = 1.0;
        }
        let mut nnz = 0;
        for i in 0..D {
            if a[i] != 0.0 {
                for c in 0..=i {
                    let v = li(i, c);
                    y[v] = -a[i] * w[c];
                    nz[nnz] = v;
                    nnz += 1;
                }
            }
        }
        for j in 0..D {
            if a[j] != 0.0 {
                y[nl + j] = -a[j] * s;
                nz[nnz] = nl + j;
                nnz += 1;
            }
        }
        // nz is ascending except that the L indices of row i come before those of later rows,
        // which li() already orders; d follows every L.
        let nz = &nz[..nnz];
        let alpha = 4.0 * inv_g * inv_g;
        for (x, &pi) in nz.iter().enumerate() {
            grad[pi] -= 2.0 * inv_g * y[pi];
            let ay = alpha * y[pi];
            let row = pi * np;
            for &qi in &nz[..=x] {
                hess[row + qi] += ay * y[qi];
            }
        }
        let beta = 2.0 * inv_g;
        for i in 0..D {
            if a[i] == 0.0 {
                continue;
            }
            for k in 0..=i {
                let aik = beta * a[i] * a[k];
                if aik == 0.0 {
                    continue;
                }
                for c in 0..=k {
                    hess[li(i, c) * np + li(k, c)] += aik;
                }
                hess[(nl + i) * np + nl + k] -= aik;
            }
        }
    }
    f - prod.ln()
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
///
/// ```
/// use skein_core::geometry::HPolytope;
/// use skein_core::region::mvie::{mvie, MvieSettings};
/// use skein_core::Vec3;
///
/// // The largest ellipsoid in a 2 × 1 × 1 box has semi-axes 1, ½, ½ and volume 4π/3 · ¼.
/// let b = HPolytope::<3>::from_box(&Vec3::zeros(), &Vec3::new(2.0, 1.0, 1.0));
/// let e = mvie(&b, None, &MvieSettings::default()).unwrap().ellipsoid;
/// let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.25;
/// assert!((e.volume() - exact).abs() < 1e-4 * exact);
/// assert!((e.d - Vec3::new(1.0, 0.5, 0.5)).norm() < 1e-5, "centred");
/// ```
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
    let mut factor = BlockFactor::new();
    loop {
        // Centring by damped Newton. `factored` says whether `hess` holds the Cholesky factor
        // at the current z (needed by the predictor).
        let mut factored = false;
        for _ in 0..50 {
            let f0 = newton_system(&lay, p, &z, t, &mut grad, &mut hess);
            if !factor.factor(&hess, np) {
                return Err(MvieError::Stalled { t });
            }
            factor.solve(&grad[..np], &mut dz[..np]);
            factored = true;
            let lambda2: f64 = (0..np).map(|i| grad[i] * dz[i]).sum();
            steps += 1;
            if lambda2 / 2.0 <= settings.newton_tol {
                break;
            }
            // Backtracking line search from the full step: stay in the domain, Armijo decrease.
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
            factor.solve(&g0[..np], &mut dz[..np]);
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
/// containment): the reference for [`mvie`]. Needs skein-core's `clarabel` feature (default).
#[cfg(feature = "clarabel")]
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
    use nalgebra::Vector3;
    #[cfg(feature = "clarabel")]
    use nalgebra::Vector4;

    #[test]
    fn box_mvie_is_the_inscribed_axis_ellipsoid() {
        let p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(4.0, 2.0, 1.0));
        let s = mvie(&p, None, &MvieSettings::default()).unwrap();
        let e = &s.ellipsoid;
        assert!((e.d - Vector3::new(2.0, 1.0, 0.5)).norm() < 1e-6, "{:?}", e.d);
        assert!((e.det() - 2.0 * 1.0 * 0.5).abs() < 1e-8, "{}", e.det());
    }

    #[cfg(feature = "clarabel")]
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

    #[cfg(feature = "clarabel")]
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

    #[cfg(feature = "clarabel")]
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
    #[cfg(feature = "clarabel")]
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

    /// The block factor finds the decoupled groups of an interleaved block-diagonal matrix and
    /// solves like the dense factor.
    #[test]
    fn block_factor_splits_decoupled_variables() {
        let n = 7;
        let groups = [0usize, 1, 0, 2, 1, 0, 2];
        let mut h = [0.0f64; PMAX * PMAX];
        for p in 0..n {
            for q in 0..=p {
                if groups[p] == groups[q] {
                    h[p * n + q] = if p == q { 4.0 + p as f64 } else { 0.5 + 0.1 * (p + q) as f64 };
                }
            }
        }
        let g: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut bf = BlockFactor::new();
        assert!(bf.factor(&h, n));
        assert_eq!(bf.blocks, 3);
        let mut x = [0.0; PMAX];
        bf.solve(&g, &mut x[..n]);
        let mut dense = h;
        assert!(cholesky_factor(&mut dense[..n * n], n));
        let mut y = [0.0; PMAX];
        cholesky_solve(&dense[..n * n], n, &g, &mut y[..n]);
        for i in 0..n {
            assert!((x[i] - y[i]).abs() < 1e-12, "{i}: {} vs {}", x[i], y[i]);
        }
    }

    /// Prisms P × [0, τ] (faces exactly spatial or exactly temporal): the decoupled solve agrees
    /// with Clarabel.
    #[cfg(feature = "clarabel")]
    #[test]
    fn prism_mvie_matches_clarabel() {
        for seed in 1..=20u64 {
            let p3 = random_polytope::<3>(seed + 500, 4 + (seed as usize % 20));
            let mut p4 =
                HPolytope::<4>::new(p3.a.iter().map(|a| Vector4::new(a.x, a.y, a.z, 0.0)).collect(), p3.b.clone());
            p4.push(Vector4::new(0.0, 0.0, 0.0, 1.0), 2.0);
            p4.push(Vector4::new(0.0, 0.0, 0.0, -1.0), 0.0);
            let a = mvie(&p4, None, &MvieSettings::default()).unwrap().ellipsoid;
            let b = mvie_clarabel(&p4).unwrap();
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
