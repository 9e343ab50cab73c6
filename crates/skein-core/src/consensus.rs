//! The leader-following consensus control law of eq. (12), Sect. 4.2.
//!
//! For follower i with formation-relative state x̂_i = [p_i − Δp_i, v_i, a_i] (eq. 5),
//!
//! ```text
//! ζ_i = Σ_j a_ij (x̂_i − x̂_j) + a_i0 (x̂_i − x₀)
//! u_i = −μ BᵀP ζ_i − γ f_i,     f_i = BᵀPζ_i / ‖BᵀPζ_i‖  (0 if BᵀPζ_i = 0),   γ = j0_max   (12)
//! ```
//!
//! with P = P₃ ⊗ I₃ from eq. (13), so BᵀPζ_i = k₁ ζ_p + k₂ ζ_v + k₃ ζ_a ([`ConsensusGain::k`]).
//!
//! # The discontinuous term in discrete time
//! f_i is a unit vector that flips direction when BᵀPζ_i crosses zero (a sliding-mode term that
//! dominates the leader's unknown jerk, ‖u₀‖ ≤ γ). The controller runs at a fixed rate and the
//! plant holds each command (zero-order hold), so near ζ_i = 0 the term chatters with amplitude
//! γ at the control rate; the resulting position ripple is of order γ·dt³ (≈ 4·10⁻⁶ m at 100 Hz).
//! By default skein keeps the paper's exact sign ([`SignMode::Exact`]). An optional boundary
//! layer of width φ (m/s³ units of BᵀPζ) replaces f_i by BᵀPζ_i / max(‖BᵀPζ_i‖, φ): continuous,
//! equal to the exact term outside the layer, at the price of a small steady-state error inside it.
//!
//! # The jerk guard
//! Theorem 1 bounds ‖u_i‖ ≤ j_max only when μ‖BᵀPζ_i‖ ≤ j_max − γ. If the law asks for more, the
//! command is clipped to ‖u_i‖ = j_max along the requested direction and the output carries a
//! [`JerkGuard`] record with the numbers, so every use of this safety net is reported.

use serde::{Deserialize, Serialize};

use crate::dynamics::{State, Vec3};
use crate::riccati::ConsensusGain;

/// How the unit-vector term f_i of eq. (12) is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SignMode {
    /// f = s/‖s‖ exactly (s = BᵀPζ), 0 when s = 0: the paper's law.
    #[default]
    Exact,
    /// f = s / max(‖s‖, width): a boundary layer of the given width (same units as BᵀPζ, m/s³).
    BoundaryLayer {
        /// Layer width φ > 0.
        width: f64,
    },
}

/// A use of the jerk guard: the law asked for more than j_max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JerkGuard {
    /// ‖u‖ requested by eq. (12), m/s³.
    pub requested: f64,
    /// ‖u‖ applied (= j_max), m/s³.
    pub applied: f64,
    /// μ‖BᵀPζ_i‖, the linear part that must stay ≤ j_max − γ for Theorem 1, m/s³.
    pub linear_part: f64,
}

/// Parameters of eq. (12) for one follower.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConsensusLaw {
    /// Per-axis gain k = BᵀP (eq. 13).
    pub k: [f64; 3],
    /// μ ≥ 1/(2 λ_min(𝓛)) (dimensionless).
    pub mu: f64,
    /// γ = j0_max, the leader's jerk bound, m/s³.
    pub gamma: f64,
    /// The follower's jerk limit j_max, m/s³ (the guard's threshold).
    pub j_max: f64,
    /// Evaluation of f_i.
    pub sign: SignMode,
}

/// The result of one evaluation of eq. (12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsensusOutput {
    /// Jerk command to apply, m/s³ (‖jerk‖ ≤ j_max always).
    pub jerk: Vec3,
    /// s = BᵀPζ_i, m/s³.
    pub s: Vec3,
    /// Set when the guard clipped the command.
    pub guard: Option<JerkGuard>,
}

/// ζ_i accumulated term by term: Σ_j a_ij (x̂_i − x̂_j) + a_i0 (x̂_i − x₀).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zeta {
    /// Position part, m.
    pub p: Vec3,
    /// Velocity part, m/s.
    pub v: Vec3,
    /// Acceleration part, m/s².
    pub a: Vec3,
}

impl Zeta {
    /// ζ = 0.
    pub fn zero() -> Self {
        Self { p: Vec3::zeros(), v: Vec3::zeros(), a: Vec3::zeros() }
    }
    /// Adds the term (x̂_i − x̂_other) with unit weight.
    #[inline]
    pub fn add_difference(&mut self, own: &State, other: &State) {
        self.p += own.p - other.p;
        self.v += own.v - other.v;
        self.a += own.a - other.a;
    }
}

impl ConsensusLaw {
    /// The law for follower limits `j_max`, leader jerk bound `gamma`, gain and μ.
    pub fn new(gain: &ConsensusGain, mu: f64, gamma: f64, j_max: f64, sign: SignMode) -> Self {
        Self { k: gain.k, mu, gamma, j_max, sign }
    }

    /// ζ_i from the own formation-relative state, the neighbours' ones and (if a_i0 = 1) the leader's.
    pub fn zeta<'a>(own: &State, neighbours: impl IntoIterator<Item = &'a State>, leader: Option<&State>) -> Zeta {
        let mut z = Zeta::zero();
        for nb in neighbours {
            z.add_difference(own, nb);
        }
        if let Some(l) = leader {
            z.add_difference(own, l);
        }
        z
    }

    /// Evaluates eq. (12) for a given ζ_i.
    #[inline]
    pub fn evaluate(&self, zeta: &Zeta) -> ConsensusOutput {
        let s = zeta.p * self.k[0] + zeta.v * self.k[1] + zeta.a * self.k[2];
        let ns = s.norm();
        let f = match self.sign {
            SignMode::Exact => {
                if ns > 0.0 {
                    s / ns
                } else {
                    Vec3::zeros()
                }
            }
            SignMode::BoundaryLayer { width } => s / ns.max(width),
        };
        let u = -s * self.mu - f * self.gamma;
        let nu = u.norm();
        if nu > self.j_max {
            let jerk = u * (self.j_max / nu);
            ConsensusOutput {
                jerk,
                s,
                guard: Some(JerkGuard { requested: nu, applied: jerk.norm(), linear_part: self.mu * ns }),
            }
        } else {
            ConsensusOutput { jerk: u, s, guard: None }
        }
    }
}

/// The largest ε for which the closed loop was verified (by `examples/epsilon_study.rs`, see
/// docs/consensus.md) to keep μ‖BᵀPζ_i‖ ≤ j_max − γ, i.e. never need the jerk guard, when the
/// followers start in the switching sets T_i of eq. (14) (r = 0.05 m, ρ = 0.02 m/s,
/// κ = 0.02 m/s²) with the paper's limits (eq. 15) and μ = 2: no guard use in 10 000 random
/// cases at ε = 0.3 and 0.4, against 1, 2 and 13 uses in 2 000 cases at ε = 0.5, 0.6 and 0.7.
/// `skein check` warns outside (0, VERIFIED_EPSILON_MAX].
pub const VERIFIED_EPSILON_MAX: f64 = 0.4;

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> ConsensusLaw {
        let g = ConsensusGain::triple_integrator(0.1).unwrap();
        ConsensusLaw::new(&g, 2.0, 4.0, 5.0, SignMode::Exact)
    }

    #[test]
    fn zero_error_gives_zero_jerk() {
        let x = State::at_rest(Vec3::new(1.0, 2.0, 3.0));
        let z = ConsensusLaw::zeta(&x, [&x, &x], Some(&x));
        let out = law().evaluate(&z);
        assert_eq!(out.jerk, Vec3::zeros());
        assert!(out.guard.is_none());
    }

    #[test]
    fn small_error_points_against_s_with_gamma_plus_linear_part() {
        let l = law();
        let own = State::at_rest(Vec3::new(0.1, 0.0, 0.0));
        let leader = State::at_rest(Vec3::zeros());
        let z = ConsensusLaw::zeta(&own, [], Some(&leader));
        let out = l.evaluate(&z);
        // s = k1 * 0.1 along x; u = -(mu*s + gamma) along x.
        let s = l.k[0] * 0.1;
        assert!((out.jerk.x + (2.0 * s + 4.0)).abs() < 1e-15);
        assert_eq!(out.jerk.y, 0.0);
        assert!(out.guard.is_none());
    }

    #[test]
    fn guard_clips_to_j_max_and_reports() {
        let l = law();
        let own = State::at_rest(Vec3::new(3.0, 4.0, 0.0));
        let leader = State::at_rest(Vec3::zeros());
        let out = l.evaluate(&ConsensusLaw::zeta(&own, [], Some(&leader)));
        let g = out.guard.expect("guard must fire");
        assert!((out.jerk.norm() - 5.0).abs() < 1e-12);
        assert!(g.requested > 5.0);
        assert!((g.linear_part - 2.0 * l.k[0] * 5.0).abs() < 1e-12);
        // Direction preserved: along -(3,4).
        assert!((out.jerk.normalize() + Vec3::new(0.6, 0.8, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn boundary_layer_is_continuous_at_zero() {
        let mut l = law();
        l.sign = SignMode::BoundaryLayer { width: 0.1 };
        let own = State::at_rest(Vec3::new(1e-6, 0.0, 0.0));
        let out = l.evaluate(&ConsensusLaw::zeta(&own, [], Some(&State::at_rest(Vec3::zeros()))));
        assert!(out.jerk.norm() < 1e-4);
    }
}
