//! A stage-wise interior point for the planners' cone programs (Sect. 4.4 and Problem 3).
//!
//! The leader MPC and the switching planner are second-order cone programs of one shape:
//!
//! ```text
//! minimise   Σ_{k=1..N} ½ x_kᵀ diag(w_k) x_k + g_kᵀ x_k + Σ_{k=0..N−1} ½ u_kᵀ diag(ω_k) u_k + γ_kᵀ u_k
//! subject to x_{k+1} = A x_k + B u_k,  x_0 given                 (the exact hold of eq. 2)
//!            nᵀ(c₀ p_k + c₁ v_k + c₂ a_k) ≤ b                     (region faces, separating planes)
//!            ‖c₀ p_k + c₁ v_k + c₂ a_k‖ ≤ β,  ‖u_k‖ ≤ β           (eq. 3 on Bézier control points)
//!            c₀ p_N + c₁ v_N + c₂ a_N = 0                          (the end at rest)
//! ```
//!
//! with x_k = (p_k, v_k, a_k) ∈ R⁹. Every constraint acts on *one* grid state or *one* jerk, through
//! a combination c₀p + c₁v + c₂a (a Bézier control point of the position or the velocity, or the
//! acceleration). A general sparse solver (Clarabel) factorises the whole KKT matrix of such a
//! problem; here the structure is used instead:
//!
//! - the primal–dual Mehrotra predictor–corrector with Nesterov–Todd scaling of CVXOPT's `coneqp`
//!   (Vandenberghe 2010, without the homogeneous embedding) reduces each Newton step to an
//!   equality-constrained LQR problem with stage Hessians H_k = diag(w_k) + Σ Gᵀ W⁻² G,
//!   solved by a Riccati recursion in O(N) with 9 × 9 blocks; the end constraint enters through
//!   its multiplier ν, on which the recursion is affine (one small solve for ν);
//! - a constraint on c₀p + c₁v + c₂a has G = c ⊗ nᵀ or c ⊗ I₃, so its Hessian block is the
//!   Kronecker product (c cᵀ) ⊗ M with a 3 × 3 M, and rows with the same c and stage are summed
//!   in 3 × 3 before the product.
//!
//! The solver does not detect infeasibility (that is what the embedding is for). When it does not
//! converge, the caller hands the problem to Clarabel, which does (see `leader::solve_plan`). Tests
//! check both solvers give the same optimum, and every plan is checked in continuous time anyway.

// Index loops mirror the matrix algebra.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Matrix4, SMatrix, SVector, Vector3, Vector4};

use crate::dynamics::Vec3;

/// A grid state (p, v, a) stacked, m, m/s, m/s².
pub type V9 = SVector<f64, 9>;
type M9 = SMatrix<f64, 9, 9>;
type M39 = SMatrix<f64, 3, 9>;
type M96 = SMatrix<f64, 9, 6>;
type M36 = SMatrix<f64, 3, 6>;
type M6 = SMatrix<f64, 6, 6>;
type V6 = SVector<f64, 6>;

/// One constraint of the stage-wise problem. `k` is a grid index (states 0..=N, jerks 0..N);
/// `c` the weights of (p, v, a) in the combination it constrains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Con {
    /// nᵀ(c₀p_k + c₁v_k + c₂a_k) ≤ b (n dimensionless or 1/m, b in n's units × m).
    Le {
        /// Grid state 1..=N.
        k: usize,
        /// (c₀, c₁, c₂).
        c: [f64; 3],
        /// The normal.
        n: Vec3,
        /// The offset.
        b: f64,
    },
    /// ‖c₀p_k + c₁v_k + c₂a_k‖ ≤ bound.
    SocX {
        /// Grid state 1..=N.
        k: usize,
        /// (c₀, c₁, c₂).
        c: [f64; 3],
        /// The bound (m/s for a velocity point, m/s² for an acceleration).
        bound: f64,
    },
    /// ‖u_k‖ ≤ bound (m/s³).
    SocU {
        /// Jerk 0..N.
        k: usize,
        /// The bound, m/s³.
        bound: f64,
    },
    /// c₀p_N + c₁v_N + c₂a_N = 0 at the last grid point (at most two of these).
    EqEnd {
        /// (c₀, c₁, c₂).
        c: [f64; 3],
    },
}

/// The problem data. Cost arrays are indexed by grid point: `wx[k]`, `gx[k]` for k = 0..=N
/// (index 0 unused, x_0 is fixed), `wu[k]`, `gu[k]` for k = 0..N.
pub struct StageProblem<'a> {
    /// Grid steps N.
    pub steps: usize,
    /// Step h, s.
    pub h: f64,
    /// x_0.
    pub x0: V9,
    /// Constraints (constant ones, on x_0 only, must have been removed by the caller).
    pub cons: &'a [Con],
    /// Diagonal state weights w_k, k = 0..=N (index 0 unused).
    pub wx: &'a [V9],
    /// Linear state weights g_k, k = 0..=N (index 0 unused).
    pub gx: &'a [V9],
    /// Diagonal jerk weights ω_k, k = 0..N.
    pub wu: &'a [Vector3<f64>],
    /// Linear jerk weights γ_k, k = 0..N.
    pub gu: &'a [Vector3<f64>],
}

/// Settings: the stopping tolerances (as Clarabel's: absolute and relative gap, feasibility
/// relative to 1 + the data's size) and the iteration limit.
#[derive(Debug, Clone, Copy)]
pub struct StageSettings {
    /// Stopping tolerance (absolute and relative gap, relative feasibility).
    pub tol: f64,
    /// Iteration limit.
    pub max_iter: u32,
}

impl Default for StageSettings {
    fn default() -> Self {
        Self { tol: 1e-8, max_iter: 50 }
    }
}

/// Why the solver gave up (the caller then asks Clarabel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageFailure {
    /// A constraint index outside the grid or more than two end constraints.
    BadInput,
    /// A Newton system could not be factorised (singular or non-finite).
    Numerical,
    /// The iteration limit was reached (e.g. an infeasible problem).
    NotConverged,
}

/// The solution: the jerks u_0..u_{N−1} (the states follow from x_0 by the dynamics), the
/// objective of the problem's cost (without constants) and the iterations.
#[derive(Debug, Clone, Default)]
pub struct StageSolution {
    /// The jerks u_0..u_{N−1}, m/s³.
    pub u: Vec<Vector3<f64>>,
    /// The objective without constants.
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

#[derive(Debug, Clone, Copy)]
struct Group {
    k: usize,
    c: [f64; 3],
    rows: (usize, usize),
}

#[derive(Debug, Clone, Copy)]
enum SocOn {
    X(usize, [f64; 3]),
    U(usize),
}

/// NT scaling of one second-order cone: W, W⁻¹, W⁻² and λ = W z.
#[derive(Debug, Clone, Copy, Default)]
struct SocScale {
    w: Matrix4<f64>,
    winv: Matrix4<f64>,
    w2inv: Matrix4<f64>,
    lambda: Vector4<f64>,
}

/// Reusable storage (allocated once per problem size, so the control loop does not allocate).
#[derive(Debug, Default)]
pub struct StageWorkspace {
    // Structure.
    lin_n: Vec<Vec3>,
    lin_b: Vec<f64>,
    groups: Vec<Group>,
    soc_on: Vec<SocOn>,
    soc_bound: Vec<f64>,
    end: Vec<[f64; 3]>,
    order: Vec<usize>,
    // Iterate.
    x: Vec<V9>,
    u: Vec<Vector3<f64>>,
    y: Vec<V9>,
    nu: V6,
    s: Vec<f64>,
    z: Vec<f64>,
    ss: Vec<Vector4<f64>>,
    zs: Vec<Vector4<f64>>,
    // Residuals.
    rx: Vec<V9>,
    ru: Vec<Vector3<f64>>,
    rdyn: Vec<V9>,
    rterm: V6,
    rz: Vec<f64>,
    rzs: Vec<Vector4<f64>>,
    // Scaling.
    lam: Vec<f64>,
    wl: Vec<f64>,
    sc: Vec<SocScale>,
    // Newton system and its Riccati factorisation.
    hx: Vec<M9>,
    hu: Vec<Matrix3<f64>>,
    pnext: Vec<M9>,
    quu_inv: Vec<Matrix3<f64>>,
    qux: Vec<M39>,
    kx: Vec<M39>,
    u_nu: Vec<M36>,
    x_nu: Vec<M96>,
    ex_inv: M6,
    // Directions (two: the affine one and the combined one).
    gx: Vec<V9>,
    gu: Vec<Vector3<f64>>,
    dx: Vec<V9>,
    du: Vec<Vector3<f64>>,
    dy: Vec<V9>,
    dnu: V6,
    dz: Vec<f64>,
    ds: Vec<f64>,
    dzs: Vec<Vector4<f64>>,
    dss: Vec<Vector4<f64>>,
    dz_a: Vec<f64>,
    ds_a: Vec<f64>,
    dzs_a: Vec<Vector4<f64>>,
    dss_a: Vec<Vector4<f64>>,
    t: Vec<f64>,
    ts: Vec<Vector4<f64>>,
    // Iterative refinement: the reduced system's residual and the first solution.
    res_x: Vec<V9>,
    res_u: Vec<Vector3<f64>>,
    res_dyn: Vec<V9>,
    sol_x: Vec<V9>,
    sol_u: Vec<Vector3<f64>>,
    sol_y: Vec<V9>,
}

/// The hold of eq. (2) over h, x⁺ = A x + B u with A = [I hI h²/2·I; 0 I hI; 0 0 I] and
/// B = [h³/6·I; h²/2·I; hI]: products with A and B by blocks (a few additions per entry
/// instead of a dense 9 × 9 product).
#[derive(Debug, Clone, Copy)]
struct Hold {
    h: f64,
    h2: f64,
    h3: f64,
}

impl Hold {
    fn new(h: f64) -> Self {
        Self { h, h2: h * h / 2.0, h3: h * h * h / 6.0 }
    }
    /// A M.
    fn a_mul<const C: usize>(&self, m: &SMatrix<f64, 9, C>) -> SMatrix<f64, 9, C> {
        let mut r = *m;
        for c in 0..C {
            for i in 0..3 {
                r[(i, c)] += self.h * m[(3 + i, c)] + self.h2 * m[(6 + i, c)];
                r[(3 + i, c)] += self.h * m[(6 + i, c)];
            }
        }
        r
    }
    /// Aᵀ M.
    fn at_mul<const C: usize>(&self, m: &SMatrix<f64, 9, C>) -> SMatrix<f64, 9, C> {
        let mut r = *m;
        for c in 0..C {
            for i in 0..3 {
                r[(3 + i, c)] += self.h * m[(i, c)];
                r[(6 + i, c)] += self.h2 * m[(i, c)] + self.h * m[(3 + i, c)];
            }
        }
        r
    }
    /// M A.
    fn mul_a<const R: usize>(&self, m: &SMatrix<f64, R, 9>) -> SMatrix<f64, R, 9> {
        let mut r = *m;
        for i in 0..3 {
            for row in 0..R {
                r[(row, 3 + i)] += self.h * m[(row, i)];
                r[(row, 6 + i)] += self.h2 * m[(row, i)] + self.h * m[(row, 3 + i)];
            }
        }
        r
    }
    /// B M.
    fn b_mul<const C: usize>(&self, m: &SMatrix<f64, 3, C>) -> SMatrix<f64, 9, C> {
        let mut r = SMatrix::<f64, 9, C>::zeros();
        for c in 0..C {
            for i in 0..3 {
                r[(i, c)] = self.h3 * m[(i, c)];
                r[(3 + i, c)] = self.h2 * m[(i, c)];
                r[(6 + i, c)] = self.h * m[(i, c)];
            }
        }
        r
    }
    /// Bᵀ M.
    fn bt_mul<const C: usize>(&self, m: &SMatrix<f64, 9, C>) -> SMatrix<f64, 3, C> {
        let mut r = SMatrix::<f64, 3, C>::zeros();
        for c in 0..C {
            for i in 0..3 {
                r[(i, c)] = self.h3 * m[(i, c)] + self.h2 * m[(3 + i, c)] + self.h * m[(6 + i, c)];
            }
        }
        r
    }
    /// M B.
    fn mul_b<const R: usize>(&self, m: &SMatrix<f64, R, 9>) -> SMatrix<f64, R, 3> {
        let mut r = SMatrix::<f64, R, 3>::zeros();
        for i in 0..3 {
            for row in 0..R {
                r[(row, i)] = self.h3 * m[(row, i)] + self.h2 * m[(row, 3 + i)] + self.h * m[(row, 6 + i)];
            }
        }
        r
    }
}

/// c₀p + c₁v + c₂a of a stacked state.
pub(crate) fn comb(c: &[f64; 3], x: &V9) -> Vec3 {
    Vec3::new(
        c[0] * x[0] + c[1] * x[3] + c[2] * x[6],
        c[0] * x[1] + c[1] * x[4] + c[2] * x[7],
        c[0] * x[2] + c[1] * x[5] + c[2] * x[8],
    )
}

/// g += c ⊗ w (the adjoint of [`comb`]).
fn add_kron(g: &mut V9, c: &[f64; 3], w: &Vec3) {
    for j in 0..3 {
        for i in 0..3 {
            g[3 * j + i] += c[j] * w[i];
        }
    }
}

/// H += (c cᵀ) ⊗ M.
fn add_kron_hess(hm: &mut M9, c: &[f64; 3], m: &Matrix3<f64>) {
    for a in 0..3 {
        for b in 0..3 {
            let cc = c[a] * c[b];
            if cc == 0.0 {
                continue;
            }
            for i in 0..3 {
                for j in 0..3 {
                    hm[(3 * a + i, 3 * b + j)] += cc * m[(i, j)];
                }
            }
        }
    }
}

fn lower3(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(1, 1).into_owned()
}

fn tail(v: &Vector4<f64>) -> Vec3 {
    Vec3::new(v[1], v[2], v[3])
}

/// x₀² − ‖x₁‖².
fn jdot(x: &Vector4<f64>) -> f64 {
    // As a product, which keeps its relative accuracy near the boundary.
    let r = tail(x).norm();
    (x[0] - r) * (x[0] + r)
}

/// The Nesterov–Todd scaling of s, z ∈ int K (CVXOPT's `compute_scaling`): W z = W⁻¹ s = λ.
fn soc_scaling(s: &Vector4<f64>, z: &Vector4<f64>) -> Option<SocScale> {
    let (js, jz) = (jdot(s), jdot(z));
    if js <= 0.0 || jz <= 0.0 || !js.is_finite() || !jz.is_finite() {
        return None;
    }
    let sb = s / js.sqrt();
    let zb = z / jz.sqrt();
    let gamma = ((1.0 + sb.dot(&zb)) / 2.0).sqrt();
    let wb = Vector4::new(sb[0] + zb[0], sb[1] - zb[1], sb[2] - zb[2], sb[3] - zb[3]) / (2.0 * gamma);
    let eta = (js / jz).sqrt().sqrt();
    // W̄ = [w₀ w₁ᵀ; w₁ I + w₁w₁ᵀ/(1 + w₀)], W̄⁻¹ = J W̄ J, W̄² = 2w̄w̄ᵀ − J.
    let w1 = tail(&wb);
    let mut wbar = Matrix4::zeros();
    wbar[(0, 0)] = wb[0];
    let blk = Matrix3::identity() + w1 * w1.transpose() / (1.0 + wb[0]);
    for i in 0..3 {
        wbar[(0, 1 + i)] = w1[i];
        wbar[(1 + i, 0)] = w1[i];
        for j in 0..3 {
            wbar[(1 + i, 1 + j)] = blk[(i, j)];
        }
    }
    let mut winv_bar = wbar;
    for i in 0..3 {
        winv_bar[(0, 1 + i)] = -w1[i];
        winv_bar[(1 + i, 0)] = -w1[i];
    }
    let w = wbar * eta;
    let winv = winv_bar / eta;
    let w2inv = winv * winv;
    let lambda = w * z;
    Some(SocScale { w, winv, w2inv, lambda })
}

/// x ∘ y in the Jordan algebra of the cone.
fn soc_prod(x: &Vector4<f64>, y: &Vector4<f64>) -> Vector4<f64> {
    Vector4::new(x.dot(y), x[0] * y[1] + y[0] * x[1], x[0] * y[2] + y[0] * x[2], x[0] * y[3] + y[0] * x[3])
}

/// v with λ ∘ v = r.
fn soc_div(l: &Vector4<f64>, r: &Vector4<f64>) -> Vector4<f64> {
    let l1 = tail(l);
    let r1 = tail(r);
    let v0 = (l[0] * r[0] - l1.dot(&r1)) / jdot(l);
    let v1 = (r1 - l1 * v0) / l[0];
    Vector4::new(v0, v1[0], v1[1], v1[2])
}

/// The largest α ≥ 0 with x + α d in the cone (∞ if unbounded); x in the cone.
fn soc_step(x: &Vector4<f64>, d: &Vector4<f64>) -> f64 {
    let mut amax = f64::INFINITY;
    if d[0] < 0.0 {
        amax = -x[0] / d[0];
    }
    let a = jdot(d);
    let b = x[0] * d[0] - x[1] * d[1] - x[2] * d[2] - x[3] * d[3];
    let c = jdot(x).max(0.0);
    let disc = b * b - a * c;
    if disc >= 0.0 && (a < 0.0 || b < 0.0) {
        // The smallest positive root of aα² + 2bα + c, in the stable form c / (−b + √disc).
        let den = -b + disc.sqrt();
        if den > 0.0 {
            amax = amax.min(c / den);
        }
    }
    amax.max(0.0)
}

fn lin_step(x: &[f64], d: &[f64]) -> f64 {
    x.iter().zip(d).filter(|(_, d)| **d < 0.0).map(|(x, d)| -x / d).fold(f64::INFINITY, f64::min).max(0.0)
}

fn resize<T: Clone + Default>(v: &mut Vec<T>, n: usize) {
    v.clear();
    v.resize(n, T::default());
}

fn inf_norm9(v: &[V9]) -> f64 {
    v.iter().map(|x| x.amax()).fold(0.0, f64::max)
}

impl StageWorkspace {
    fn setup(&mut self, pr: &StageProblem<'_>) -> Result<(), StageFailure> {
        let n = pr.steps;
        if pr.wx.len() != n + 1 || pr.gx.len() != n + 1 || pr.wu.len() != n || pr.gu.len() != n {
            return Err(StageFailure::BadInput);
        }
        // Linear rows grouped by (stage, c) so that their Hessians sum in 3 × 3.
        self.order.clear();
        self.order.extend(pr.cons.iter().enumerate().filter(|(_, c)| matches!(c, Con::Le { .. })).map(|(i, _)| i));
        let key = |i: usize| match pr.cons[i] {
            Con::Le { k, c, .. } => (k, c),
            _ => unreachable!("only Le rows are ordered"),
        };
        self.order.sort_by(|&i, &j| {
            let ((ki, ci), (kj, cj)) = (key(i), key(j));
            ki.cmp(&kj).then(ci[0].total_cmp(&cj[0])).then(ci[1].total_cmp(&cj[1])).then(ci[2].total_cmp(&cj[2]))
        });
        self.lin_n.clear();
        self.lin_b.clear();
        self.groups.clear();
        for &i in &self.order {
            let Con::Le { k, c, n: nrm, b } = pr.cons[i] else { unreachable!("filtered") };
            if k == 0 || k > n {
                return Err(StageFailure::BadInput);
            }
            let r = self.lin_n.len();
            match self.groups.last_mut() {
                Some(g) if g.k == k && g.c == c => g.rows.1 = r + 1,
                _ => self.groups.push(Group { k, c, rows: (r, r + 1) }),
            }
            self.lin_n.push(nrm);
            self.lin_b.push(b);
        }
        self.soc_on.clear();
        self.soc_bound.clear();
        self.end.clear();
        for con in pr.cons {
            match *con {
                Con::SocX { k, c, bound } => {
                    if k == 0 || k > n {
                        return Err(StageFailure::BadInput);
                    }
                    self.soc_on.push(SocOn::X(k, c));
                    self.soc_bound.push(bound);
                }
                Con::SocU { k, bound } => {
                    if k >= n {
                        return Err(StageFailure::BadInput);
                    }
                    self.soc_on.push(SocOn::U(k));
                    self.soc_bound.push(bound);
                }
                Con::EqEnd { c } => self.end.push(c),
                Con::Le { .. } => {}
            }
        }
        if self.end.len() > 2 {
            return Err(StageFailure::BadInput);
        }
        let (m, q) = (self.lin_n.len(), self.soc_on.len());
        for v in [&mut self.x, &mut self.rx, &mut self.rdyn, &mut self.y, &mut self.gx] {
            resize(v, n + 1);
        }
        for v in [&mut self.dx, &mut self.dy, &mut self.res_x, &mut self.res_dyn, &mut self.sol_x, &mut self.sol_y] {
            resize(v, n + 1);
        }
        resize(&mut self.res_u, n);
        resize(&mut self.sol_u, n);
        for v in [&mut self.u, &mut self.ru, &mut self.gu, &mut self.du] {
            resize(v, n);
        }
        for v in [&mut self.s, &mut self.z, &mut self.rz, &mut self.lam, &mut self.wl] {
            resize(v, m);
        }
        for v in [&mut self.dz, &mut self.ds, &mut self.dz_a, &mut self.ds_a, &mut self.t] {
            resize(v, m);
        }
        for v in [&mut self.ss, &mut self.zs, &mut self.rzs, &mut self.dzs, &mut self.dss] {
            resize(v, q);
        }
        for v in [&mut self.dzs_a, &mut self.dss_a, &mut self.ts] {
            resize(v, q);
        }
        resize(&mut self.sc, q);
        resize(&mut self.hx, n + 1);
        resize(&mut self.pnext, n + 1);
        resize(&mut self.hu, n);
        resize(&mut self.quu_inv, n);
        resize(&mut self.qux, n);
        resize(&mut self.kx, n);
        resize(&mut self.u_nu, n);
        resize(&mut self.x_nu, n + 1);
        Ok(())
    }

    /// G x per linear row (nᵀ(c ⊗ x_k)) into `out`, and per cone (0, c ⊗ x_k or u_k).
    fn g_times(&self, x: &[V9], u: &[Vector3<f64>], out: &mut [f64], outs: &mut [Vector4<f64>]) {
        for g in &self.groups {
            let y = comb(&g.c, &x[g.k]);
            for r in g.rows.0..g.rows.1 {
                out[r] = self.lin_n[r].dot(&y);
            }
        }
        for (j, on) in self.soc_on.iter().enumerate() {
            let w = match *on {
                SocOn::X(k, c) => comb(&c, &x[k]),
                SocOn::U(k) => u[k],
            };
            outs[j] = Vector4::new(0.0, w[0], w[1], w[2]);
        }
    }

    /// gx += Gᵀ v (linear rows and cones).
    fn gt_times(&self, v: &[f64], vs: &[Vector4<f64>], gx: &mut [V9], gu: &mut [Vector3<f64>]) {
        for g in &self.groups {
            let mut w = Vec3::zeros();
            for r in g.rows.0..g.rows.1 {
                w += self.lin_n[r] * v[r];
            }
            add_kron(&mut gx[g.k], &g.c, &w);
        }
        for (j, on) in self.soc_on.iter().enumerate() {
            let w = tail(&vs[j]);
            match *on {
                SocOn::X(k, c) => add_kron(&mut gx[k], &c, &w),
                SocOn::U(k) => gu[k] += w,
            }
        }
    }

    /// The end constraint E x_N (padded to 6 rows).
    fn end_times(&self, x: &V9) -> V6 {
        let mut r = V6::zeros();
        for (i, c) in self.end.iter().enumerate() {
            let w = comb(c, x);
            for j in 0..3 {
                r[3 * i + j] = w[j];
            }
        }
        r
    }

    /// Eᵀν added to g.
    fn end_adjoint(&self, nu: &V6, g: &mut V9) {
        for (i, c) in self.end.iter().enumerate() {
            add_kron(g, c, &Vec3::new(nu[3 * i], nu[3 * i + 1], nu[3 * i + 2]));
        }
    }

    /// Factorises the Newton system whose stage Hessians are in `hx`, `hu` (Riccati, backward),
    /// with the end multiplier's part carried as 6 extra columns.
    fn factor(&mut self, n: usize, d: &Hold) -> Result<(), StageFailure> {
        let ends = !self.end.is_empty();
        let mut p = self.hx[n];
        let mut s = M96::zeros();
        for (i, c) in self.end.iter().enumerate() {
            for j in 0..3 {
                for part in 0..3 {
                    s[(3 * part + j, 3 * i + j)] = c[part];
                }
            }
        }
        for k in (0..n).rev() {
            self.pnext[k + 1] = p;
            let pb = d.mul_b(&p);
            let quu = self.hu[k] + d.bt_mul(&pb);
            let qux = d.mul_a(&pb.transpose());
            let Some(ch) = quu.cholesky() else { return Err(StageFailure::Numerical) };
            let kx = -ch.solve(&qux);
            let ks = if ends { -ch.solve(&d.bt_mul(&s)) } else { M36::zeros() };
            self.quu_inv[k] = ch.inverse();
            self.qux[k] = qux;
            self.kx[k] = kx;
            self.u_nu[k] = ks;
            if k >= 1 {
                let pn = self.hx[k] + d.at_mul(&d.mul_a(&p)) + qux.transpose() * kx;
                p = (pn + pn.transpose()) * 0.5;
                if ends {
                    s = d.at_mul(&s) + qux.transpose() * ks;
                }
            }
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(StageFailure::Numerical);
        }
        if !ends {
            return Ok(());
        }
        // The end multiplier's part of the motion: X_{k+1} = A X_k + B (K_k X_k + KS_k).
        self.x_nu[0] = M96::zeros();
        for k in 0..n {
            let u_nu = self.kx[k] * self.x_nu[k] + self.u_nu[k];
            self.u_nu[k] = u_nu;
            self.x_nu[k + 1] = d.a_mul(&self.x_nu[k]) + d.b_mul(&u_nu);
        }
        let mut ex = M6::identity();
        for (i, c) in self.end.iter().enumerate() {
            for j in 0..3 {
                for col in 0..6 {
                    ex[(3 * i + j, col)] = (0..3).map(|part| c[part] * self.x_nu[n][(3 * part + j, col)]).sum();
                }
            }
        }
        let me = 3 * self.end.len();
        for r in me..6 {
            for col in 0..6 {
                ex[(r, col)] = if r == col { 1.0 } else { 0.0 };
                ex[(col, r)] = if r == col { 1.0 } else { 0.0 };
            }
        }
        self.ex_inv = ex.try_inverse().ok_or(StageFailure::Numerical)?;
        if !self.ex_inv.iter().all(|v| v.is_finite()) {
            return Err(StageFailure::Numerical);
        }
        Ok(())
    }

    /// Solves min ½ dᵀHd + gᵀd s.t. dx_{k+1} = A dx_k + B du_k − rdyn_k, dx_0 = 0,
    /// E dx_N = −rterm (g in `gx`, `gu`), with the multipliers dy (dynamics) and dν (end).
    fn solve(&mut self, n: usize, d: &Hold) {
        // Backward: the linear part of the cost-to-go.
        let mut p = self.gx[n];
        for k in (0..n).rev() {
            let pc = self.pnext[k + 1] * (-self.rdyn[k]) + p;
            let qu = self.gu[k] + d.bt_mul(&pc);
            // kff = −Quu⁻¹ qu, kept in du for the forward pass.
            let kff = -(self.quu_inv[k] * qu);
            self.du[k] = kff;
            if k >= 1 {
                p = self.gx[k] + d.at_mul(&pc) + self.qux[k].transpose() * kff;
            }
        }
        // Forward.
        self.dx[0] = V9::zeros();
        for k in 0..n {
            let uk = self.kx[k] * self.dx[k] + self.du[k];
            self.du[k] = uk;
            self.dx[k + 1] = d.a_mul(&self.dx[k]) + d.b_mul(&uk) - self.rdyn[k];
        }
        // The end multiplier: E (x_N + X_N ν) = −rterm.
        let mut dnu = V6::zeros();
        if !self.end.is_empty() {
            let mut rhs = -self.rterm - self.end_times(&self.dx[n]);
            for r in 3 * self.end.len()..6 {
                rhs[r] = 0.0;
            }
            dnu = self.ex_inv * rhs;
            for k in 0..n {
                self.du[k] += self.u_nu[k] * dnu;
            }
            for k in 1..=n {
                self.dx[k] += self.x_nu[k] * dnu;
            }
        }
        self.dnu = dnu;
        // Costates from stationarity in x_k: dy_k = Aᵀ dy_{k+1} − H_k dx_k − g_k.
        let mut g = self.gx[n];
        self.end_adjoint(&dnu, &mut g);
        self.dy[n] = -(self.hx[n] * self.dx[n]) - g;
        for k in (1..n).rev() {
            self.dy[k] = d.at_mul(&self.dy[k + 1]) - self.hx[k] * self.dx[k] - self.gx[k];
        }
    }
}

impl StageWorkspace {
    /// [`Self::solve`] and, when the reduced system's residual is not small, one step of
    /// iterative refinement with the same factorisation. Near the optimum the Hessians hold
    /// W⁻² terms of 1e10 and more, and the Riccati recursion's cancellations then leave a
    /// residual in the jerks' stationarity that stalled the dual residual at 1e-3 (once in
    /// ~5 000 switching solves before this step).
    fn solve_refined(&mut self, n: usize, d: &Hold) {
        self.solve(n, d);
        // ρ = K d + rhs: stationarity in x (zero by the costate recursion up to rounding) and u,
        // the dynamics (exact by the forward pass up to rounding) and the end.
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 1.0;
        for k in 0..n {
            let r = self.hu[k] * self.du[k] + self.gu[k] - d.bt_mul(&self.dy[k + 1]);
            worst = worst.max(r.amax());
            scale = scale.max(self.gu[k].amax());
            self.res_u[k] = r;
        }
        for k in 1..=n {
            let mut r = self.hx[k] * self.dx[k] + self.gx[k] + self.dy[k];
            if k < n {
                r -= d.at_mul(&self.dy[k + 1]);
            } else {
                self.end_adjoint(&self.dnu, &mut r);
            }
            worst = worst.max(r.amax());
            scale = scale.max(self.gx[k].amax());
            self.res_x[k] = r;
        }
        if worst <= 1e-12 * scale {
            return;
        }
        for k in 0..n {
            self.res_dyn[k] = self.dx[k + 1] - d.a_mul(&self.dx[k]) - d.b_mul(&self.du[k]) + self.rdyn[k];
        }
        let res_term = self.end_times(&self.dx[n]) + self.rterm;
        // Keep the first solution and the right-hand side; solve K δ = −ρ in their place.
        self.sol_x.copy_from_slice(&self.dx);
        self.sol_u.copy_from_slice(&self.du);
        self.sol_y.copy_from_slice(&self.dy);
        let sol_nu = self.dnu;
        std::mem::swap(&mut self.gx, &mut self.res_x);
        std::mem::swap(&mut self.gu, &mut self.res_u);
        std::mem::swap(&mut self.rdyn, &mut self.res_dyn);
        let rterm = std::mem::replace(&mut self.rterm, res_term);
        self.res_x[0] = V9::zeros();
        self.gx[0] = V9::zeros();
        self.solve(n, d);
        std::mem::swap(&mut self.gx, &mut self.res_x);
        std::mem::swap(&mut self.gu, &mut self.res_u);
        std::mem::swap(&mut self.rdyn, &mut self.res_dyn);
        self.rterm = rterm;
        for k in 0..=n {
            self.dx[k] += self.sol_x[k];
            self.dy[k] += self.sol_y[k];
        }
        for k in 0..n {
            self.du[k] += self.sol_u[k];
        }
        self.dnu += sol_nu;
    }
}

/// Solves the stage-wise problem (see the module docs). A researcher's own stage-structured
/// cone program of this shape can be solved with it directly; the workspace keeps buffers
/// between solves (it changes no result).
///
/// ```
/// use nalgebra::Vector3;
/// use skein_core::planner::stagewise::{solve, Con, StageProblem, StageSettings, StageWorkspace, V9};
///
/// // From rest at the origin, 20 jerk pieces of 0.1 s, a terminal weight pulling p_N to
/// // (1, 0, 0) and v_N, a_N to 0; ‖u‖ ≤ 5 m/s³, ‖v‖ ≤ 1 m/s at every grid point.
/// let (n, h) = (20, 0.1);
/// let mut wx = vec![V9::zeros(); n + 1];
/// let mut gx = vec![V9::zeros(); n + 1];
/// for i in 0..9 {
///     wx[n][i] = 20.0;
/// }
/// gx[n][0] = -20.0; // ½·20‖p − (1, 0, 0)‖² up to a constant
/// let wu = vec![Vector3::repeat(0.02); n];
/// let gu = vec![Vector3::zeros(); n];
/// let mut cons = Vec::new();
/// for k in 0..n {
///     cons.push(Con::SocU { k, bound: 5.0 });
///     cons.push(Con::SocX { k: k + 1, c: [0.0, 1.0, 0.0], bound: 1.0 });
/// }
/// let pr = StageProblem { steps: n, h, x0: V9::zeros(), cons: &cons, wx: &wx, gx: &gx, wu: &wu, gu: &gu };
/// let sol = solve(&pr, &StageSettings::default(), &mut StageWorkspace::default()).unwrap();
/// assert_eq!(sol.u.len(), n);
/// assert!(sol.u.iter().all(|u| u.norm() <= 5.0 + 1e-6));
/// ```
pub fn solve(
    pr: &StageProblem<'_>,
    st: &StageSettings,
    ws: &mut StageWorkspace,
) -> Result<StageSolution, StageFailure> {
    ws.setup(pr)?;
    let n = pr.steps;
    let d = Hold::new(pr.h);
    let (m, q) = (ws.lin_n.len(), ws.soc_on.len());
    let degree = (m + q) as f64;

    // Start (CVXOPT): the least-squares point of the KKT system with W = I, shifted into the cones.
    for k in 1..=n {
        ws.hx[k] = M9::from_diagonal(&pr.wx[k]);
    }
    for k in 0..n {
        ws.hu[k] = Matrix3::from_diagonal(&pr.wu[k]);
    }
    for g in &ws.groups {
        let mut msum = Matrix3::zeros();
        for r in g.rows.0..g.rows.1 {
            msum += ws.lin_n[r] * ws.lin_n[r].transpose();
        }
        let c = g.c;
        add_kron_hess(&mut ws.hx[g.k], &c, &msum);
    }
    for on in &ws.soc_on {
        match *on {
            SocOn::X(k, c) => add_kron_hess(&mut ws.hx[k], &c, &Matrix3::identity()),
            SocOn::U(k) => ws.hu[k] += Matrix3::identity(),
        }
    }
    ws.factor(n, &d)?;
    // g = q − Gᵀh (h: b on linear rows, (β, 0) on cones, whose G has a zero first row).
    for k in 0..=n {
        ws.gx[k] = pr.gx[k];
    }
    for k in 0..n {
        ws.gu[k] = pr.gu[k];
    }
    for g in &ws.groups {
        let mut w = Vec3::zeros();
        for r in g.rows.0..g.rows.1 {
            w -= ws.lin_n[r] * ws.lin_b[r];
        }
        add_kron(&mut ws.gx[g.k], &g.c, &w);
    }
    // At the origin the dynamics residual is −A x_0 at k = 0.
    for k in 0..n {
        ws.rdyn[k] = V9::zeros();
    }
    ws.rdyn[0] = -d.a_mul(&pr.x0);
    ws.rterm = V6::zeros();
    ws.solve(n, &d);
    ws.x[0] = pr.x0;
    for k in 1..=n {
        ws.x[k] = ws.dx[k];
    }
    for k in 0..n {
        ws.u[k] = ws.du[k];
    }
    for k in 1..=n {
        ws.y[k] = ws.dy[k];
    }
    ws.nu = ws.dnu;
    {
        let (mut gxv, mut gxs) = (std::mem::take(&mut ws.rz), std::mem::take(&mut ws.rzs));
        ws.g_times(&ws.x, &ws.u, &mut gxv, &mut gxs);
        for r in 0..m {
            ws.s[r] = ws.lin_b[r] - gxv[r];
        }
        for j in 0..q {
            ws.ss[j] = Vector4::new(ws.soc_bound[j], 0.0, 0.0, 0.0) - gxs[j];
        }
        ws.rz = gxv;
        ws.rzs = gxs;
    }
    for r in 0..m {
        ws.z[r] = -ws.s[r];
    }
    for j in 0..q {
        ws.zs[j] = -ws.ss[j];
    }
    let shift = |lin: &mut [f64], socs: &mut [Vector4<f64>]| {
        let alpha =
            lin.iter().map(|v| -v).chain(socs.iter().map(|s| tail(s).norm() - s[0])).fold(f64::NEG_INFINITY, f64::max);
        if alpha >= -1e-8 {
            let d = 1.0 + alpha.max(0.0);
            lin.iter_mut().for_each(|v| *v += d);
            socs.iter_mut().for_each(|s| s[0] += d);
        }
    };
    shift(&mut ws.s, &mut ws.ss);
    shift(&mut ws.z, &mut ws.zs);

    let hnorm = ws.lin_b.iter().chain(&ws.soc_bound).fold(pr.x0.amax(), |m, v| m.max(v.abs()));
    let qnorm = pr.gx.iter().map(|g| g.amax()).chain(pr.gu.iter().map(|g| g.amax())).fold(0.0, f64::max);

    for it in 0..st.max_iter {
        // Residuals: r_x = Pz + q + Eᵀy + Gᵀz, r_dyn, r_term, r_z = Gx + s − h.
        for k in 1..=n {
            ws.rx[k] = pr.wx[k].component_mul(&ws.x[k]) + pr.gx[k] + ws.y[k];
            if k < n {
                ws.rx[k] -= d.at_mul(&ws.y[k + 1]);
            }
        }
        ws.rx[0] = V9::zeros();
        let mut last = ws.rx[n];
        ws.end_adjoint(&ws.nu, &mut last);
        ws.rx[n] = last;
        for k in 0..n {
            ws.ru[k] = pr.wu[k].component_mul(&ws.u[k]) + pr.gu[k] - d.bt_mul(&ws.y[k + 1]);
        }
        {
            let (mut rx, mut ru) = (std::mem::take(&mut ws.rx), std::mem::take(&mut ws.ru));
            ws.gt_times(&ws.z, &ws.zs, &mut rx, &mut ru);
            ws.rx = rx;
            ws.ru = ru;
        }
        for k in 0..n {
            ws.rdyn[k] = ws.x[k + 1] - d.a_mul(&ws.x[k]) - d.b_mul(&ws.u[k]);
        }
        ws.rterm = ws.end_times(&ws.x[n]);
        {
            let (mut rz, mut rzs) = (std::mem::take(&mut ws.rz), std::mem::take(&mut ws.rzs));
            ws.g_times(&ws.x, &ws.u, &mut rz, &mut rzs);
            for r in 0..m {
                rz[r] += ws.s[r] - ws.lin_b[r];
            }
            for j in 0..q {
                rzs[j] += ws.ss[j] - Vector4::new(ws.soc_bound[j], 0.0, 0.0, 0.0);
            }
            ws.rz = rz;
            ws.rzs = rzs;
        }
        let gap: f64 = ws.s.iter().zip(&ws.z).map(|(s, z)| s * z).sum::<f64>()
            + ws.ss.iter().zip(&ws.zs).map(|(s, z)| s.dot(z)).sum::<f64>();
        let objective = objective(pr, &ws.x, &ws.u);
        let pres = inf_norm9(&ws.rdyn)
            .max(ws.rterm.amax())
            .max(ws.rz.iter().fold(0.0, |m, v| m.max(v.abs())))
            .max(ws.rzs.iter().fold(0.0, |m, v| m.max(v.amax())))
            / (1.0 + hnorm);
        let dres = inf_norm9(&ws.rx).max(ws.ru.iter().fold(0.0, |m, v| m.max(v.amax()))) / (1.0 + qnorm);
        if !(gap.is_finite() && pres.is_finite() && dres.is_finite()) {
            return Err(StageFailure::Numerical);
        }
        if pres <= st.tol && dres <= st.tol && (gap <= st.tol || gap <= st.tol * objective.abs()) {
            return Ok(StageSolution { u: ws.u.clone(), objective, iterations: it });
        }
        let mu = gap / degree.max(1.0);

        // Scaling and the Newton system's Hessians.
        for r in 0..m {
            if ws.s[r] <= 0.0 || ws.z[r] <= 0.0 {
                return Err(StageFailure::Numerical);
            }
            ws.wl[r] = (ws.s[r] / ws.z[r]).sqrt();
            ws.lam[r] = (ws.s[r] * ws.z[r]).sqrt();
        }
        for j in 0..q {
            ws.sc[j] = soc_scaling(&ws.ss[j], &ws.zs[j]).ok_or(StageFailure::Numerical)?;
        }
        for k in 1..=n {
            ws.hx[k] = M9::from_diagonal(&pr.wx[k]);
        }
        for k in 0..n {
            ws.hu[k] = Matrix3::from_diagonal(&pr.wu[k]);
        }
        for g in &ws.groups {
            let mut msum = Matrix3::zeros();
            for r in g.rows.0..g.rows.1 {
                let d = ws.z[r] / ws.s[r];
                msum += ws.lin_n[r] * ws.lin_n[r].transpose() * d;
            }
            let c = g.c;
            add_kron_hess(&mut ws.hx[g.k], &c, &msum);
        }
        for (j, on) in ws.soc_on.iter().enumerate() {
            let mm = lower3(&ws.sc[j].w2inv);
            match *on {
                SocOn::X(k, c) => add_kron_hess(&mut ws.hx[k], &c, &mm),
                SocOn::U(k) => ws.hu[k] += mm,
            }
        }
        ws.factor(n, &d)?;

        // Affine (predictor) direction: r_c = −λ∘λ, so λ \ r_c = −λ.
        for r in 0..m {
            ws.t[r] = -ws.lam[r];
        }
        for j in 0..q {
            ws.ts[j] = -ws.sc[j].lambda;
        }
        newton(ws, n, &d);
        ws.dz_a.copy_from_slice(&ws.dz);
        ws.ds_a.copy_from_slice(&ws.ds);
        ws.dzs_a.copy_from_slice(&ws.dzs);
        ws.dss_a.copy_from_slice(&ws.dss);
        let alpha_a = step_length(ws).min(1.0);
        let sigma = (1.0 - alpha_a).powi(3);

        // Combined direction: r_c = −λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe.
        for r in 0..m {
            let corr = (ws.ds_a[r] / ws.wl[r]) * (ws.dz_a[r] * ws.wl[r]);
            let rc = -ws.lam[r] * ws.lam[r] - corr + sigma * mu;
            ws.t[r] = rc / ws.lam[r];
        }
        for j in 0..q {
            let sc = &ws.sc[j];
            let corr = soc_prod(&(sc.winv * ws.dss_a[j]), &(sc.w * ws.dzs_a[j]));
            let rc = -soc_prod(&sc.lambda, &sc.lambda) - corr + Vector4::new(sigma * mu, 0.0, 0.0, 0.0);
            ws.ts[j] = soc_div(&sc.lambda, &rc);
        }
        newton(ws, n, &d);
        let mut alpha = (0.99 * step_length(ws)).min(1.0);
        // The boundary step is a root of a quadratic; near a degenerate cone its rounding can
        // overshoot, so the step is shortened until every iterate is strictly inside.
        for _ in 0..30 {
            if interior_after(ws, alpha) {
                break;
            }
            alpha *= 0.5;
        }
        if alpha.is_nan() || alpha <= 1e-10 || !interior_after(ws, alpha) {
            return Err(StageFailure::Numerical);
        }
        for k in 1..=n {
            ws.x[k] += ws.dx[k] * alpha;
            ws.y[k] += ws.dy[k] * alpha;
        }
        for k in 0..n {
            ws.u[k] += ws.du[k] * alpha;
        }
        ws.nu += ws.dnu * alpha;
        for r in 0..m {
            ws.s[r] += alpha * ws.ds[r];
            ws.z[r] += alpha * ws.dz[r];
        }
        for j in 0..q {
            ws.ss[j] += ws.dss[j] * alpha;
            ws.zs[j] += ws.dzs[j] * alpha;
        }
    }
    Err(StageFailure::NotConverged)
}

/// The cost of the problem (without constants) at (x, u).
fn objective(pr: &StageProblem<'_>, x: &[V9], u: &[Vector3<f64>]) -> f64 {
    let mut j = 0.0;
    for k in 1..=pr.steps {
        j += 0.5 * pr.wx[k].dot(&x[k].component_mul(&x[k])) + pr.gx[k].dot(&x[k]);
    }
    for k in 0..pr.steps {
        j += 0.5 * pr.wu[k].dot(&u[k].component_mul(&u[k])) + pr.gu[k].dot(&u[k]);
    }
    j
}

/// One Newton direction for the current right-hand side t = λ \ r_c (in `t`, `ts`):
/// dx from H dx + Eᵀdy = −r_x − Gᵀ(W⁻² r_z + W⁻¹ t), then dz = W⁻¹(W⁻¹(G dx + r_z) + t) and
/// ds = −(G dx + r_z).
fn newton(ws: &mut StageWorkspace, n: usize, d: &Hold) {
    let (m, q) = (ws.lin_n.len(), ws.soc_on.len());
    // v = W⁻² r_z + W⁻¹ t, kept in dz/dzs for now.
    for r in 0..m {
        let w = ws.wl[r];
        ws.dz[r] = ws.rz[r] / (w * w) + ws.t[r] / w;
    }
    for j in 0..q {
        ws.dzs[j] = ws.sc[j].w2inv * ws.rzs[j] + ws.sc[j].winv * ws.ts[j];
    }
    for k in 0..=n {
        ws.gx[k] = ws.rx[k];
    }
    for k in 0..n {
        ws.gu[k] = ws.ru[k];
    }
    {
        let (mut gx, mut gu) = (std::mem::take(&mut ws.gx), std::mem::take(&mut ws.gu));
        ws.gt_times(&ws.dz, &ws.dzs, &mut gx, &mut gu);
        ws.gx = gx;
        ws.gu = gu;
    }
    ws.solve_refined(n, d);
    // dz = W⁻²(G dx + r_z) + W⁻¹ t, ds = W t − W² dz.
    {
        let (mut gd, mut gds) = (std::mem::take(&mut ws.ds), std::mem::take(&mut ws.dss));
        ws.g_times(&ws.dx, &ws.du, &mut gd, &mut gds);
        // W dz = W⁻¹(G dx + r_z) + t, and then W t − W² dz is −(G dx + r_z) exactly, which is
        // how ds is computed (the product form loses the primal residual when W is ill-conditioned).
        for r in 0..m {
            let w = ws.wl[r];
            let e = gd[r] + ws.rz[r];
            ws.dz[r] = (e / w + ws.t[r]) / w;
            gd[r] = -e;
        }
        for j in 0..q {
            let sc = &ws.sc[j];
            let e = gds[j] + ws.rzs[j];
            ws.dzs[j] = sc.winv * (sc.winv * e + ws.ts[j]);
            gds[j] = -e;
        }
        ws.ds = gd;
        ws.dss = gds;
    }
}

/// Whether s + α ds and z + α dz are strictly inside their cones.
fn interior_after(ws: &StageWorkspace, alpha: f64) -> bool {
    let lin = |x: &[f64], d: &[f64]| x.iter().zip(d).all(|(x, d)| x + alpha * d > 0.0);
    let soc = |x: &[Vector4<f64>], d: &[Vector4<f64>]| {
        x.iter().zip(d).all(|(x, d)| {
            let y = x + d * alpha;
            y[0] > 0.0 && jdot(&y) > 0.0
        })
    };
    lin(&ws.s, &ws.ds) && lin(&ws.z, &ws.dz) && soc(&ws.ss, &ws.dss) && soc(&ws.zs, &ws.dzs)
}

/// The largest step that keeps s and z in their cones.
fn step_length(ws: &StageWorkspace) -> f64 {
    let mut a = lin_step(&ws.s, &ws.ds).min(lin_step(&ws.z, &ws.dz));
    for j in 0..ws.ss.len() {
        a = a.min(soc_step(&ws.ss[j], &ws.dss[j])).min(soc_step(&ws.zs[j], &ws.dzs[j]));
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd(s: &mut u64) -> f64 {
        *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn interior(s: &mut u64) -> Vector4<f64> {
        let t = Vec3::new(rnd(s), rnd(s), rnd(s)) * 3.0;
        Vector4::new(t.norm() + 0.01 + rnd(s).abs(), t.x, t.y, t.z)
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_point_and_inverts() {
        let mut seed = 7;
        for _ in 0..200 {
            let (s, z) = (interior(&mut seed), interior(&mut seed));
            let sc = soc_scaling(&s, &z).expect("interior points");
            let l2 = sc.winv * s;
            assert!((sc.lambda - l2).norm() <= 1e-9 * (1.0 + sc.lambda.norm()), "{:?} vs {:?}", sc.lambda, l2);
            assert!((sc.w * sc.winv - Matrix4::identity()).norm() < 1e-9);
            assert!((sc.w - sc.w.transpose()).norm() < 1e-12);
        }
    }

    #[test]
    fn jordan_division_inverts_the_product_and_steps_stop_at_the_boundary() {
        let mut seed = 11;
        for _ in 0..200 {
            let (l, v) =
                (interior(&mut seed), Vector4::new(rnd(&mut seed), rnd(&mut seed), rnd(&mut seed), rnd(&mut seed)));
            let r = soc_prod(&l, &v);
            assert!((soc_div(&l, &r) - v).norm() < 1e-9);
            let x = interior(&mut seed);
            let d = Vector4::new(rnd(&mut seed), rnd(&mut seed), rnd(&mut seed), rnd(&mut seed)) * 5.0;
            let a = soc_step(&x, &d);
            if a.is_finite() {
                let y = x + d * a;
                assert!(jdot(&y).abs() < 1e-9 * (1.0 + y.norm_squared()) || y[0].abs() < 1e-9, "{y:?}");
                assert!(jdot(&(x + d * (0.999 * a))) >= -1e-12);
            } else {
                assert!(jdot(&(x + d * 1e6)) >= 0.0 && d[0] >= 0.0);
            }
        }
    }
}
