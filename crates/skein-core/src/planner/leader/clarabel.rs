//! The leader's problem through Clarabel: sparse (states as variables tied by the dynamics) or
//! condensed (states affine in the jerks) — the fallback of the stage-wise solver, the reference
//! it is tested against, and the solver of [`super::braking`] (soft limits with slacks).

// Index loops mirror the matrix algebra (rows, columns of P).
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::super::stagewise::{Con, V9};
use super::{MpcCache, PlanStatus};
use crate::dynamics::{State, Vec3};

/// An affine expression Σ cᵢ zᵢ + c₀ of the decision variables.
#[derive(Debug, Clone, Default)]
pub(super) struct Lin {
    pub(super) terms: Vec<(usize, f64)>,
    pub(super) c: f64,
}

impl Lin {
    pub(super) fn constant(c: f64) -> Self {
        Self { terms: Vec::new(), c }
    }
    pub(super) fn var(i: usize) -> Self {
        Self { terms: vec![(i, 1.0)], c: 0.0 }
    }
    /// self + k·other
    pub(super) fn add(&self, k: f64, other: &Lin) -> Lin {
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
    pub(super) fn scale(&self, k: f64) -> Lin {
        Lin { terms: self.terms.iter().map(|&(i, v)| (i, k * v)).collect(), c: k * self.c }
    }
}

/// A 3-vector of affine expressions.
pub(super) type Lin3 = [Lin; 3];

pub(super) fn lin3_const(v: &Vec3) -> Lin3 {
    [Lin::constant(v.x), Lin::constant(v.y), Lin::constant(v.z)]
}

pub(super) fn lin3_add(a: &Lin3, k: f64, b: &Lin3) -> Lin3 {
    [a[0].add(k, &b[0]), a[1].add(k, &b[1]), a[2].add(k, &b[2])]
}

/// Rows of A z + s = b, s ∈ cones, accumulated in cone order.
#[derive(Default)]
pub(super) struct Rows {
    pub(super) ri: Vec<usize>,
    pub(super) ci: Vec<usize>,
    pub(super) vals: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    pub(super) fn n(&self) -> usize {
        self.b.len()
    }
    /// e(z) = 0.
    pub(super) fn zero(&mut self, e: &Lin) {
        self.push_row(e, 0.0, 1.0);
        self.extend_cone(SupportedConeT::ZeroConeT(1));
    }
    /// e(z) ≤ ub.
    pub(super) fn le(&mut self, e: &Lin, ub: f64) {
        self.push_row(e, ub, 1.0);
        self.extend_cone(SupportedConeT::NonnegativeConeT(1));
    }
    /// ‖w(z)‖ ≤ bound (+ extra(z) if given).
    pub(super) fn soc(&mut self, bound: f64, extra: Option<usize>, w: &Lin3) {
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
    pub(super) fn push_row(&mut self, e: &Lin, rhs: f64, _: f64) {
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
    pub(super) fn extend_cone(&mut self, c: SupportedConeT<f64>) {
        match (self.cones.last_mut(), c) {
            (Some(SupportedConeT::ZeroConeT(n)), SupportedConeT::ZeroConeT(m)) => *n += m,
            (Some(SupportedConeT::NonnegativeConeT(n)), SupportedConeT::NonnegativeConeT(m)) => *n += m,
            (_, c) => self.cones.push(c),
        }
    }
}

/// The upper triangle of a dense symmetric matrix as Clarabel's P.
pub(super) fn upper_csc(pm: &[Vec<f64>]) -> CscMatrix<f64> {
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

/// Clarabel's part of [`MpcCache`]: the solver of the last problem and that problem's structure.
#[derive(Default)]
pub(super) struct ClarabelCache {
    solver: Option<DefaultSolver<f64>>,
    signature: Option<Signature>,
}

/// The structure of a conic problem: variables, sparsity of A and P, cones.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Signature {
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

/// The problem of [`super::solve_plan`] through Clarabel: sparse (states as variables tied by the
/// dynamics) or condensed (states affine in the jerks). Returns the jerks, ½zᵀPz + qᵀz and the
/// iterations, or the status to report.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_clarabel(
    n: usize,
    h: f64,
    x0: &State,
    cons: &[Con],
    wx: &[V9],
    gx: &[V9],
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
        let reuse =
            tol == 1e-8 && cache.clarabel.solver.is_some() && cache.clarabel.signature.as_ref() == Some(&signature);
        let updated = reuse
            && cache.clarabel.solver.as_mut().is_some_and(|sv| {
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
                    cache.clarabel.solver = Some(sv);
                    cache.clarabel.signature = Some(signature);
                    cache.rebuilt += 1;
                }
                Err(e) => return Err(PlanStatus::Failed { reason: e.to_string() }),
            }
        }
        let Some(solver) = cache.clarabel.solver.as_mut() else { unreachable!("set above") };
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
                cache.clarabel.signature = None;
            }
        }
    }
    Err(PlanStatus::Failed { reason: last })
}
