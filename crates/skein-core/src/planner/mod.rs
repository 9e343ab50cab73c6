//! MPC planners (Sect. 3.2 problem (7)–(10), Sect. 4.4): the virtual leader's trajectory
//! inside the common obstacle-free region ([`leader`]).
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
pub mod stagewise;
pub mod switching;
