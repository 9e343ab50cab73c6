//! The algebraic Riccati equation (13) that gives the consensus gain of eq. (12).
//!
//! ```text
//! Aᵀ P(ε) + P(ε) A − P(ε) B Bᵀ P(ε) = −ε I        (13)
//! ```
//!
//! For the triple integrator, A = A₃ ⊗ I₃ and B = B₃ ⊗ I₃, so the 9×9 solution separates as
//! P = P₃ ⊗ I₃ with P₃ the solution of the 3×3 equation for one axis; the gain the law uses is then
//! BᵀP = k ⊗ I₃ with k = [k₁, k₂, k₃] the last row of P₃ ([`ConsensusGain`]).
//!
//! The general solver [`solve_care`] works for any small stabilisable model (e.g. a double
//! integrator or a model with drag added later): Newton–Kleinman iterations
//!
//! ```text
//! (A − B Kₖ)ᵀ Pₖ + Pₖ (A − B Kₖ) = −(Q + Kₖᵀ Kₖ),   Kₖ₊₁ = Bᵀ Pₖ,
//! ```
//!
//! each a Lyapunov equation solved exactly through its Kronecker form, started from a
//! stabilising gain found by Bass's method. The result is always checked: controllability of
//! (A, B) before, the residual of (13) after; failures are typed [`RiccatiError`]s.

use nalgebra::{DMatrix, DVector, SMatrix};
use serde::Serialize;
use thiserror::Error;

use crate::dynamics::chain_of_integrators_axis;

/// Why a Riccati solve failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RiccatiError {
    /// ε must be a finite, strictly positive number.
    #[error("epsilon must be finite and > 0, got {0}")]
    InvalidEpsilon(f64),
    /// The matrices do not have compatible shapes.
    #[error("dimension mismatch: A is {a_rows}x{a_cols}, B is {b_rows}x{b_cols}, Q is {q_rows}x{q_cols}")]
    DimensionMismatch {
        /// Rows of A.
        a_rows: usize,
        /// Columns of A.
        a_cols: usize,
        /// Rows of B.
        b_rows: usize,
        /// Columns of B.
        b_cols: usize,
        /// Rows of Q.
        q_rows: usize,
        /// Columns of Q.
        q_cols: usize,
    },
    /// (A, B) is not controllable, so no stabilising solution is guaranteed.
    #[error("(A, B) is not controllable: controllability matrix has rank {rank} < {n}")]
    NotStabilisable {
        /// Numerical rank of [B, AB, …, Aⁿ⁻¹B].
        rank: usize,
        /// State dimension.
        n: usize,
    },
    /// The Newton–Kleinman iteration did not converge.
    #[error("Newton-Kleinman did not converge in {iterations} iterations (residual {residual:e})")]
    NotConverged {
        /// Iterations performed.
        iterations: usize,
        /// Residual ‖AᵀP + PA − PBBᵀP + Q‖_F at the last iterate.
        residual: f64,
    },
    /// A Lyapunov equation along the way was singular (closed loop not Hurwitz).
    #[error("singular Lyapunov equation in iteration {iteration}: the closed loop is not Hurwitz")]
    SingularLyapunov {
        /// Iteration at which it happened.
        iteration: usize,
    },
}

/// A solved Riccati equation: P and the residual it was verified with.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// The stabilising symmetric positive-definite solution P.
    pub p: DMatrix<f64>,
    /// ‖AᵀP + PA − PBBᵀP + Q‖_F.
    pub residual: f64,
    /// Newton–Kleinman iterations used.
    pub iterations: usize,
}

/// Residual tolerance relative to max(1, ‖Q‖_F) below which a solution is accepted.
pub const RESIDUAL_TOL: f64 = 1e-11;

/// ‖AᵀP + PA − PBBᵀP + Q‖_F.
pub fn care_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    (a.transpose() * p + p * a - p * b * b.transpose() * p + q).norm()
}

/// Solves the Lyapunov equation Fᵀ X + X F = −M exactly through its Kronecker form
/// (I ⊗ Fᵀ + Fᵀ ⊗ I) vec X = −vec M. Fine for the small n (≤ ~12) of vehicle models.
fn solve_lyapunov(f: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    let ft = f.transpose();
    let id = DMatrix::<f64>::identity(n, n);
    let k = id.kronecker(&ft) + ft.kronecker(&id);
    let rhs = DVector::from_iterator(n * n, m.iter().map(|x| -x));
    let x = k.lu().solve(&rhs)?;
    let x = DMatrix::from_column_slice(n, n, x.as_slice());
    Some((&x + x.transpose()) * 0.5)
}

fn controllability_rank(a: &DMatrix<f64>, b: &DMatrix<f64>) -> usize {
    let n = a.nrows();
    let m = b.ncols();
    let mut c = DMatrix::<f64>::zeros(n, n * m);
    let mut blk = b.clone();
    for k in 0..n {
        c.view_mut((0, k * m), (n, m)).copy_from(&blk);
        blk = a * blk;
    }
    let sv = c.singular_values();
    let smax = sv.max();
    let tol = smax * (n.max(n * m) as f64) * f64::EPSILON * 10.0;
    sv.iter().filter(|&&s| s > tol).count()
}

/// Solves Aᵀ P + P A − P B Bᵀ P = −Q for the stabilising P (R = I, as in eq. 13 with Q = εI).
pub fn solve_care(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<CareSolution, RiccatiError> {
    let n = a.nrows();
    if a.ncols() != n || b.nrows() != n || q.nrows() != n || q.ncols() != n {
        return Err(RiccatiError::DimensionMismatch {
            a_rows: a.nrows(),
            a_cols: a.ncols(),
            b_rows: b.nrows(),
            b_cols: b.ncols(),
            q_rows: q.nrows(),
            q_cols: q.ncols(),
        });
    }
    let rank = controllability_rank(a, b);
    if rank < n {
        return Err(RiccatiError::NotStabilisable { rank, n });
    }
    // Bass's method for an initial stabilising gain: with β > max Re λ(A),
    // (A + βI) Z + Z (A + βI)ᵀ = 2 B Bᵀ has Z ≻ 0 and K₀ = Bᵀ Z⁻¹ makes A − B K₀ Hurwitz.
    let beta = a.norm() + 1.0;
    let shifted = a + DMatrix::<f64>::identity(n, n) * beta;
    // Write it as Fᵀ Z + Z F = −M with F = −(A + βI)ᵀ, M = 2BBᵀ.
    let z = solve_lyapunov(&(-shifted.transpose()), &(b * b.transpose() * 2.0))
        .ok_or(RiccatiError::SingularLyapunov { iteration: 0 })?;
    let z_inv = z.try_inverse().ok_or(RiccatiError::SingularLyapunov { iteration: 0 })?;
    let mut k = b.transpose() * z_inv;
    let mut p_prev: Option<DMatrix<f64>> = None;
    let q_scale = q.norm().max(1.0);
    const MAX_IT: usize = 100;
    for it in 1..=MAX_IT {
        let f = a - b * &k;
        let m = q + k.transpose() * &k;
        let p = solve_lyapunov(&f, &m).ok_or(RiccatiError::SingularLyapunov { iteration: it })?;
        k = b.transpose() * &p;
        let converged = p_prev.as_ref().is_some_and(|pp| (&p - pp).norm() <= 1e-15 * p.norm().max(1.0));
        if converged || it == MAX_IT {
            let residual = care_residual(a, b, q, &p);
            if residual <= RESIDUAL_TOL * q_scale {
                return Ok(CareSolution { p, residual, iterations: it });
            }
            if it == MAX_IT {
                return Err(RiccatiError::NotConverged { iterations: it, residual });
            }
        }
        p_prev = Some(p);
    }
    unreachable!("loop returns at MAX_IT")
}

/// The consensus gain of eq. (12) for the triple integrator: P = P₃ ⊗ I₃ and BᵀP = k ⊗ I₃.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConsensusGain {
    /// ε of eq. (13) (dimensionless weight of the state cost).
    pub epsilon: f64,
    /// P₃, the per-axis 3×3 Riccati solution (row-major).
    pub p3: [[f64; 3]; 3],
    /// k = BᵀP per axis = last row of P₃: gains on position (1/s³ scaled), velocity, acceleration.
    pub k: [f64; 3],
    /// Residual of the per-axis equation, ‖A₃ᵀP₃ + P₃A₃ − P₃B₃B₃ᵀP₃ + εI‖_F.
    pub residual: f64,
}

impl ConsensusGain {
    /// Solves (13) for the triple integrator with weight ε, exploiting P = P₃ ⊗ I₃.
    pub fn triple_integrator(epsilon: f64) -> Result<Self, RiccatiError> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(RiccatiError::InvalidEpsilon(epsilon));
        }
        let (a3, b3) = chain_of_integrators_axis();
        let a = DMatrix::from_column_slice(3, 3, a3.as_slice());
        let b = DMatrix::from_column_slice(3, 1, b3.as_slice());
        let q = DMatrix::<f64>::identity(3, 3) * epsilon;
        let sol = solve_care(&a, &b, &q)?;
        let mut p3 = [[0.0; 3]; 3];
        for (r, row) in p3.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = sol.p[(r, c)];
            }
        }
        Ok(Self { epsilon, p3, k: p3[2], residual: sol.residual })
    }

    /// P₃ as a matrix.
    pub fn p3_matrix(&self) -> SMatrix<f64, 3, 3> {
        SMatrix::<f64, 3, 3>::from_fn(|r, c| self.p3[r][c])
    }

    /// The full 9×9 P = P₃ ⊗ I₃ in the state ordering x = [p, v, a].
    pub fn p9(&self) -> DMatrix<f64> {
        let p3 = DMatrix::from_fn(3, 3, |r, c| self.p3[r][c]);
        p3.kronecker(&DMatrix::<f64>::identity(3, 3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P3_REF: [[f64; 3]; 3] = [
        [0.319543387413, 0.460539882197, 0.316227766017],
        [0.460539882197, 1.155396973944, 1.010484915471],
        [0.316227766017, 1.010484915471, 1.456354981089],
    ];

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn reference_values_eps_0_1() {
        let g = ConsensusGain::triple_integrator(0.1).unwrap();
        let k_ref = [0.316227766017, 1.010484915471, 1.456354981089];
        for i in 0..3 {
            assert!((g.k[i] - k_ref[i]).abs() < 1e-11, "k[{i}] = {}", g.k[i]);
            for j in 0..3 {
                assert!((g.p3[i][j] - P3_REF[i][j]).abs() < 1e-11, "P3[{i}][{j}] = {}", g.p3[i][j]);
            }
        }
        assert!(g.residual < 1e-12, "residual {}", g.residual);
    }

    #[test]
    fn exact_identities_and_residual_for_several_epsilons() {
        for &eps in &[1e-4, 1e-3, 0.01, 0.05, 0.1, 0.3, 1.0, 4.0, 25.0] {
            let g = ConsensusGain::triple_integrator(eps).unwrap();
            assert!(g.residual < 1e-12 * eps.max(1.0), "eps {eps}: residual {}", g.residual);
            // k1 = sqrt(eps) exactly (from the (1,1) entry of the ARE: k1² = ε).
            assert!((g.k[0] - eps.sqrt()).abs() < 1e-12 * eps.sqrt().max(1.0), "eps {eps}");
            // P must be symmetric positive definite.
            let p = g.p3_matrix();
            assert!((p - p.transpose()).norm() < 1e-14);
            assert!(p.symmetric_eigenvalues().iter().all(|&l| l > 0.0));
            // Closed loop A - B k must be Hurwitz.
            let (a, b) = chain_of_integrators_axis();
            let kk = nalgebra::SMatrix::<f64, 1, 3>::new(g.k[0], g.k[1], g.k[2]);
            let cl = a - b * kk;
            assert!(cl.complex_eigenvalues().iter().all(|l| l.re < 0.0), "eps {eps}");
        }
        let g = ConsensusGain::triple_integrator(1.0).unwrap();
        let r2 = 2f64.sqrt();
        assert!((g.k[0] - 1.0).abs() < 1e-13);
        assert!((g.k[1] - (1.0 + r2)).abs() < 1e-13);
        assert!((g.k[2] - (1.0 + r2)).abs() < 1e-13);
    }

    #[test]
    fn full_nine_state_equation_is_solved_by_kronecker_product() {
        let g = ConsensusGain::triple_integrator(0.1).unwrap();
        let (a3, b3) = chain_of_integrators_axis();
        let i3 = DMatrix::<f64>::identity(3, 3);
        let a = DMatrix::from_column_slice(3, 3, a3.as_slice()).kronecker(&i3);
        let b = DMatrix::from_column_slice(3, 1, b3.as_slice()).kronecker(&i3);
        let q = DMatrix::<f64>::identity(9, 9) * 0.1;
        assert!(care_residual(&a, &b, &q, &g.p9()) < 1e-12);
        // The general solver on the 9x9 problem gives the same P.
        let sol = solve_care(&a, &b, &q).unwrap();
        assert!((sol.p - g.p9()).norm() < 1e-11);
    }

    #[test]
    fn general_solver_on_double_integrator_matches_closed_form() {
        // Double integrator, Q = qI: P = [[sqrt(q)*sqrt(q+2 sqrt q)... ]] -> check k = [sqrt q, sqrt(q + 2 sqrt q)].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        for &qv in &[0.1, 1.0, 9.0] {
            let q = DMatrix::<f64>::identity(2, 2) * qv;
            let sol = solve_care(&a, &b, &q).unwrap();
            let k = b.transpose() * &sol.p;
            assert!((k[0] - qv.sqrt()).abs() < 1e-12);
            assert!((k[1] - (qv + 2.0 * qv.sqrt()).sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn rejects_uncontrollable_and_bad_input() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let q = DMatrix::<f64>::identity(2, 2);
        assert!(matches!(solve_care(&a, &b, &q), Err(RiccatiError::NotStabilisable { rank: 1, n: 2 })));
        let q3 = DMatrix::<f64>::identity(3, 3);
        assert!(matches!(solve_care(&a, &b, &q3), Err(RiccatiError::DimensionMismatch { .. })));
        assert!(matches!(ConsensusGain::triple_integrator(0.0), Err(RiccatiError::InvalidEpsilon(_))));
        assert!(matches!(ConsensusGain::triple_integrator(f64::NAN), Err(RiccatiError::InvalidEpsilon(_))));
    }
}
