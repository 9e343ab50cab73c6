//! MPC planners (Sect. 3.2 problem (7)–(10), Sect. 4.4): the virtual leader's trajectory
//! inside the common obstacle-free region ([`leader`]), the agents' own plans while switching
//! ([`switching`]), and the global route on a map of obstacle footprints that guides them
//! ([`route`]).
//!
//! Plans are piecewise-constant jerk on a uniform grid of step h over the horizon Δt3, so the
//! executed motion is exactly the triple integrator's (eqs. 1–2). Constraints are imposed so that
//! they hold in *continuous time*, not only at grid points, using the Bézier form of each piece:
//!
//! - acceleration is linear on a piece, so ‖a‖ ≤ a_max at the grid points bounds it everywhere;
//! - velocity is quadratic, with Bézier control points v_k, v_k + a_k h/2, v_{k+1}: ‖·‖ ≤ v_max on
//!   the three bounds ‖v(t)‖ on the whole piece (convex-hull property, ‖·‖ convex);
//! - position is cubic, with control points p_k, p_k + v_k h/3, p_k + 2 v_k h/3 + a_k h²/6,
//!   p_{k+1}: all four inside the (convex) region keep the whole piece inside. In position-time
//!   the time coordinates of the control points are t_k + (0, h/3, 2h/3, h), so the same holds
//!   for the 4-D curve (p(t), t).
//!
//! Norms are second-order cones, so the Euclidean limits of eq. (3) are imposed exactly. The
//! solver is [`stagewise`], an interior point that follows the problems' stage structure (Riccati
//! recursion), with Clarabel (pure Rust interior point) as its tested reference and fallback.

pub mod leader;
pub mod route;
pub mod stagewise;
pub mod switching;

/// Why planner settings cannot be used (names the field and the allowed range).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// A value outside its range.
    #[error("{field} = {value} must be {range}")]
    OutOfRange {
        /// The field, e.g. `leader_mpc.horizon`.
        field: String,
        /// Its value.
        value: f64,
        /// What it must be, e.g. "> 0 and finite".
        range: &'static str,
    },
    /// A formulation this build has no solver for (the Clarabel ones without the `clarabel`
    /// feature).
    #[error("{field} = {value:?} needs skein-core's `clarabel` feature; use \"riccati\"")]
    Unavailable {
        /// The field, e.g. `leader_mpc.formulation`.
        field: String,
        /// The formulation.
        value: leader::Formulation,
    },
}

pub(crate) fn check(table: &str, field: &str, value: f64, ok: bool, range: &'static str) -> Result<(), SettingsError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SettingsError::OutOfRange { field: format!("{table}{field}"), value, range })
    }
}

impl leader::MpcSettings {
    /// Checks the settings: 1..=200 steps, a positive finite horizon, weights ≥ 0, a
    /// tightening in [0, 0.1), and a formulation this build can solve.
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.validate_in("")
    }

    /// [`Self::validate`] with the errors' field names under `table` (e.g. `"leader_mpc."`).
    pub fn validate_in(&self, table: &str) -> Result<(), SettingsError> {
        check(table, "steps", self.steps as f64, (1..=200).contains(&self.steps), "in 1..=200")?;
        check(table, "horizon", self.horizon, self.horizon > 0.0, "> 0 s and finite")?;
        for (field, w) in [("q_p", self.q_p), ("q_v", self.q_v), ("q_a", self.q_a), ("r", self.r)] {
            check(table, field, w, w >= 0.0, ">= 0 and finite")?;
        }
        check(table, "tighten", self.tighten, (0.0..0.1).contains(&self.tighten), "in [0, 0.1)")?;
        if !self.formulation.available() {
            return Err(SettingsError::Unavailable { field: format!("{table}formulation"), value: self.formulation });
        }
        Ok(())
    }
}

impl switching::SwitchSettings {
    /// Checks the MPC grid and weights and the running position weight (≥ 0).
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.mpc.validate_in("mpc.")?;
        check("", "running_position", self.running_position, self.running_position >= 0.0, ">= 0 and finite")
    }
}

impl crate::cycle::CycleParams {
    /// Checks the cycle's settings: both planners', positive target-set tolerances, radius and
    /// control period, margins ≥ 0, at least one step to the commit, prediction every ≥ 1
    /// epochs and a hysteresis of at least 1.
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.leader_mpc.validate_in("leader_mpc.")?;
        self.switch.mpc.validate_in("switch.mpc.")?;
        if let Some(r) = &self.route {
            r.validate()?;
        }
        let rp = self.switch.running_position;
        check("switch.", "running_position", rp, rp >= 0.0, ">= 0 and finite")?;
        let ts = &self.target_set;
        for (field, v) in [("radius", ts.radius), ("speed", ts.speed), ("accel", ts.accel)] {
            check("target_set.", field, v, v > 0.0, "> 0 and finite")?;
        }
        check("", "radius", self.radius, self.radius > 0.0, "> 0 m and finite")?;
        check("", "margin", self.margin, self.margin >= 0.0, ">= 0 m and finite")?;
        check("", "fit_margin", self.fit_margin, self.fit_margin >= 0.0, ">= 0 m and finite")?;
        check("", "control_period", self.control_period, self.control_period > 0.0, "> 0 s and finite")?;
        check("", "commit_steps", f64::from(self.commit_steps), self.commit_steps >= 1, ">= 1")?;
        check("", "prediction_every", self.prediction_every as f64, self.prediction_every >= 1, ">= 1")?;
        check("", "hysteresis", f64::from(self.hysteresis), self.hysteresis >= 1, ">= 1")
    }
}
