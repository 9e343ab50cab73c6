//! Vehicle dynamics: the triple integrator of eqs. (1)–(2) and the limits of eq. (3).
//!
//! Every vehicle (and the virtual leader) is modelled as
//!
//! ```text
//! ẋ = A x + B u,   x = [p, v, a] ∈ R⁹,   u = jerk ∈ R³,
//! A = [[0, I, 0], [0, 0, I], [0, 0, 0]],   B = [0, 0, I]ᵀ,
//! ```
//!
//! with the Euclidean limits ‖v‖ ≤ v_max, ‖a‖ ≤ a_max, ‖u‖ ≤ j_max (eq. 3).
//!
//! The plant is integrated with the *exact* zero-order-hold solution for a jerk held constant
//! over the step (a cubic polynomial in time), never with Euler steps, so that the simulated
//! motion is the motion a piecewise-constant jerk command really produces. The same closed form
//! is used by trajectories ([`crate::trajectory`]) and by the continuous-time safety checks
//! ([`crate::poly`]).
//!
//! Units: metres, seconds; p in m, v in m/s, a in m/s², jerk in m/s³. World frame right-handed, z up.

use nalgebra::{SMatrix, Vector3};
use serde::{Deserialize, Serialize};

/// 3-vector in the world frame (m, m/s, m/s² or m/s³ depending on use).
pub type Vec3 = Vector3<f64>;

/// State of a triple integrator: position (m), velocity (m/s), acceleration (m/s²), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Position, m.
    pub p: Vec3,
    /// Velocity, m/s.
    pub v: Vec3,
    /// Acceleration, m/s².
    pub a: Vec3,
}

impl State {
    /// A state at rest (zero velocity and acceleration) at position `p` (m).
    pub fn at_rest(p: Vec3) -> Self {
        Self { p, v: Vec3::zeros(), a: Vec3::zeros() }
    }

    /// Exact state after holding the jerk `j` (m/s³) for `dt` seconds (zero-order hold):
    ///
    /// p(t+τ) = p + vτ + aτ²/2 + jτ³/6,  v(t+τ) = v + aτ + jτ²/2,  a(t+τ) = a + jτ.
    #[inline]
    pub fn propagate(&self, j: &Vec3, dt: f64) -> Self {
        let dt2 = dt * dt;
        let dt3 = dt2 * dt;
        Self {
            p: self.p + self.v * dt + self.a * (dt2 / 2.0) + j * (dt3 / 6.0),
            v: self.v + self.a * dt + j * (dt2 / 2.0),
            a: self.a + j * dt,
        }
    }

    /// The state stacked as x = [p, v, a] ∈ R⁹.
    pub fn to_vector(&self) -> SMatrix<f64, 9, 1> {
        let mut x = SMatrix::<f64, 9, 1>::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&self.p);
        x.fixed_rows_mut::<3>(3).copy_from(&self.v);
        x.fixed_rows_mut::<3>(6).copy_from(&self.a);
        x
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.p.iter().chain(self.v.iter()).chain(self.a.iter()).all(|c| c.is_finite())
    }
}

/// Euclidean limits of eq. (3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Maximum speed ‖v‖, m/s.
    pub v_max: f64,
    /// Maximum acceleration norm ‖a‖, m/s².
    pub a_max: f64,
    /// Maximum jerk norm ‖u‖, m/s³.
    pub j_max: f64,
}

impl Limits {
    /// The margins δ_v = v_max − v0_max and δ_a = a_max − a0_max of Sect. 4.2 between these
    /// (follower) limits and the leader's.
    pub fn margins_over(&self, leader: &Limits) -> (f64, f64) {
        (self.v_max - leader.v_max, self.a_max - leader.a_max)
    }
}

/// The continuous-time model matrices (A, B) of eq. (2) for one axis: a chain of three
/// integrators. The 9-state model is A₃ ⊗ I₃, B₃ ⊗ I₃.
pub fn chain_of_integrators_axis() -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 1>) {
    let a = SMatrix::<f64, 3, 3>::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let b = SMatrix::<f64, 3, 1>::new(0.0, 0.0, 1.0);
    (a, b)
}

/// Zero-order-hold discretisation of one axis of the triple integrator over `dt` seconds:
/// x⁺ = Φ x + Γ u with Φ = e^{A dt} and Γ = ∫₀^dt e^{A s} ds B (both exact, closed form).
pub fn zoh_axis(dt: f64) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 1>) {
    let phi = SMatrix::<f64, 3, 3>::new(1.0, dt, dt * dt / 2.0, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
    let gamma = SMatrix::<f64, 3, 1>::new(dt * dt * dt / 6.0, dt * dt / 2.0, dt);
    (phi, gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ZOH map must agree with the analytic polynomial solution of ẋ = Ax + Bu with u constant,
    /// and with the matrix exponential computed by a long Taylor series.
    #[test]
    fn zoh_matches_analytic_polynomial_and_matrix_exponential() {
        let (a, b) = chain_of_integrators_axis();
        for &dt in &[1e-3, 0.01, 0.25, 1.0, 3.7] {
            let (phi, gamma) = zoh_axis(dt);
            // e^{A dt} by Taylor series (A is nilpotent: A³ = 0, so the series is exact after 3 terms,
            // but we sum more to test that independently).
            let mut term = SMatrix::<f64, 3, 3>::identity();
            let mut expm = SMatrix::<f64, 3, 3>::identity();
            for k in 1..12 {
                term = term * a * dt / (k as f64);
                expm += term;
            }
            assert!((phi - expm).norm() < 1e-14, "Φ({dt})");
            // Γ = ∫ e^{As} ds B by composite Simpson with many panels.
            let n = 2000;
            let h = dt / n as f64;
            let mut integral = SMatrix::<f64, 3, 1>::zeros();
            for k in 0..=n {
                let s = k as f64 * h;
                let w = if k == 0 || k == n {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let e = SMatrix::<f64, 3, 3>::new(1.0, s, s * s / 2.0, 0.0, 1.0, s, 0.0, 0.0, 1.0);
                integral += e * b * w;
            }
            integral *= h / 3.0;
            assert!((gamma - integral).norm() < 1e-10 * (1.0 + dt.powi(3)), "Γ({dt})");
        }
    }

    #[test]
    fn propagate_equals_zoh_per_axis_and_composes() {
        let x = State { p: Vec3::new(1.0, -2.0, 0.5), v: Vec3::new(0.3, 0.1, -0.2), a: Vec3::new(-0.5, 0.7, 0.05) };
        let j = Vec3::new(2.0, -1.0, 0.25);
        let dt = 0.37;
        let y = x.propagate(&j, dt);
        let (phi, gamma) = zoh_axis(dt);
        for axis in 0..3 {
            let xa = SMatrix::<f64, 3, 1>::new(x.p[axis], x.v[axis], x.a[axis]);
            let ya = phi * xa + gamma * j[axis];
            assert!((ya[0] - y.p[axis]).abs() < 1e-15);
            assert!((ya[1] - y.v[axis]).abs() < 1e-15);
            assert!((ya[2] - y.a[axis]).abs() < 1e-15);
        }
        // Holding the same jerk over two half steps equals one full step (semigroup property).
        let z = x.propagate(&j, dt / 2.0).propagate(&j, dt / 2.0);
        assert!((z.p - y.p).norm() < 1e-14 && (z.v - y.v).norm() < 1e-14 && (z.a - y.a).norm() < 1e-14);
    }

    #[test]
    fn margins() {
        let f = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
        let l = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
        assert_eq!(f.margins_over(&l), (1.0, 1.0));
    }
}
