//! Obstacle-free convex regions (Sect. 2.2 "position-time obstacles", Sect. 4.1): IRIS
//! ([`iris`]) in 3-D and 4-D position-time, with the maximum-volume inscribed ellipsoid of
//! [`mvie`].
//!
//! In position-time (x, y, z, t) over the horizon [0, τ], a static obstacle O becomes the prism
//! O × [0, τ]; an obstacle moving with constant velocity v sweeps the convex hull of O at t = 0
//! and O + vτ at t = τ, which is exactly the set {(p, t) : p ∈ O + vt, 0 ≤ t ≤ τ} because the
//! motion is affine in t. [`sweep`] builds that 4-D V-polytope from the 3-D vertices.

pub mod iris;
pub mod mvie;

use nalgebra::{Vector3, Vector4};

use crate::geometry::{HPolytope, VPolytope};

/// The position-time set of obstacle `o` (m) moving with constant `velocity` (m/s) over
/// [0, `tau`] (s): the hull of its vertices at t = 0 and at t = τ (static: a prism).
pub fn sweep(o: &VPolytope<3>, velocity: &Vector3<f64>, tau: f64) -> VPolytope<4> {
    let mut v = Vec::with_capacity(2 * o.vertices.len());
    for p in &o.vertices {
        v.push(Vector4::new(p.x, p.y, p.z, 0.0));
        let q = p + velocity * tau;
        v.push(Vector4::new(q.x, q.y, q.z, tau));
    }
    VPolytope::new(v)
}

/// The 4-D domain: the spatial box [lo, hi] (m) × [0, τ] (s).
pub fn domain_4d(lo: &Vector3<f64>, hi: &Vector3<f64>, tau: f64) -> HPolytope<4> {
    HPolytope::from_box(&Vector4::new(lo.x, lo.y, lo.z, 0.0), &Vector4::new(hi.x, hi.y, hi.z, tau))
}

#[cfg(test)]
mod tests {
    use super::iris::{iris, IrisOptions};
    use super::*;

    /// A box crossing the corridor during the horizon: the 4-D region around a seed in its path
    /// must not meet the box at any time in [0, τ] (checked on a fine time grid, exactly per
    /// instant by the slice's LP-free test: the box's vertices at time t are all beyond a face).
    #[test]
    fn crossing_obstacle_is_avoided_at_every_time() {
        let tau = 2.0;
        let domain = domain_4d(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(6.0, 4.0, 2.0), tau);
        let lo = Vector3::new(0.0, 1.5, 0.0);
        let hi = Vector3::new(0.6, 2.5, 2.0);
        let vel = Vector3::new(2.0, 0.0, 0.0); // crosses x = 3 at t ≈ 1.35
        let moving = sweep(&VPolytope::from_box(&lo, &hi), &vel, tau);
        let seed = Vector4::new(3.0, 2.0, 1.0, 0.0);
        let r = iris(&domain, &[moving], &[seed], &IrisOptions::default()).unwrap();
        assert!(r.polytope.contains(&seed, 1e-12));
        for k in 0..=200 {
            let t = tau * k as f64 / 200.0;
            let at_t = VPolytope::<3>::from_box(&(lo + vel * t), &(hi + vel * t));
            let beyond = r.polytope.a.iter().zip(&r.polytope.b).any(|(a, b)| {
                at_t.vertices.iter().all(|v| a.dot(&Vector4::new(v.x, v.y, v.z, t)) >= *b - 1e-12)
            });
            assert!(beyond, "region meets the moving box at t = {t}");
        }
        // The seed's spatial point is free at t = 0, but the region must give up (3, 2) later.
        assert!(!r.polytope.contains(&Vector4::new(3.0, 2.0, 1.0, 1.5), 0.0));
    }
}
