//! Obstacle-free convex regions (Sect. 2.2 "position-time obstacles", Sect. 4.1): IRIS
//! ([`iris`]) in 3-D and 4-D position-time, with the maximum-volume inscribed ellipsoid of
//! [`mvie`].
//!
//! In position-time (x, y, z, t) over the horizon [0, τ], a static obstacle O becomes the prism
//! O × [0, τ]; an obstacle moving with constant velocity v sweeps the convex hull of O at t = 0
//! and O + vτ at t = τ, which is exactly the set {(p, t) : p ∈ O + vt, 0 ≤ t ≤ τ} because the
//! motion is affine in t. [`sweep`] builds that 4-D V-polytope from the 3-D vertices.

pub mod common;
pub mod iris;
pub mod local;
pub mod mvie;
pub mod sensing;

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::geometry::{lp, HPolytope, Point, VPolytope};

/// A convex obstacle: its vertices (always) and, when known, its faces. With faces, IRIS can
/// test exactly whether the current region still meets the obstacle (an LP) and skip it if not,
/// which adds fewer planes than the vertex test alone and so grows larger regions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle<const D: usize> {
    /// The obstacle as the hull of its vertices.
    pub hull: VPolytope<D>,
    /// The same set as faces, if known.
    pub faces: Option<HPolytope<D>>,
}

impl<const D: usize> Obstacle<D> {
    /// The hull of `vertices` (faces unknown).
    pub fn from_vertices(vertices: Vec<Point<D>>) -> Self {
        Self { hull: VPolytope::new(vertices), faces: None }
    }

    /// The axis-aligned box [lo, hi], with both representations.
    pub fn from_box(lo: &Point<D>, hi: &Point<D>) -> Self {
        Self { hull: VPolytope::from_box(lo, hi), faces: Some(HPolytope::from_box(lo, hi)) }
    }

    /// Whether `p` certainly does not meet the obstacle: all vertices beyond one face of `p`,
    /// or (with faces) the LP over both face sets is infeasible.
    pub fn excluded_by(&self, p: &HPolytope<D>) -> bool {
        if p.a.iter().zip(&p.b).any(|(a, b)| self.hull.beyond(a, *b)) {
            return true;
        }
        let Some(f) = &self.faces else { return false };
        // Strict separation is needed to skip: an obstacle touching the region (a common face)
        // is excluded already, so infeasibility with a small inward margin is the test.
        let rhs: Vec<f64> = p.b.iter().chain(&f.b).map(|b| b - 1e-12).collect();
        let rows = p.a.iter().chain(&f.a).map(|a| a.as_slice());
        let mut ws = lp::LpWorkspace::default();
        matches!(lp::maximize_with(&[0.0; D], rows, &rhs, &mut ws), lp::LpStatus::Infeasible)
    }
}

impl<const D: usize> From<VPolytope<D>> for Obstacle<D> {
    fn from(hull: VPolytope<D>) -> Self {
        Self { hull, faces: None }
    }
}

/// The position-time set of obstacle `o` (m) moving with constant `velocity` (m/s) over
/// [0, `tau`] (s): the hull of its vertices at t = 0 and at t = τ (static: a prism). Faces
/// aᵀp ≤ b become aᵀp − (aᵀv) t ≤ b, plus 0 ≤ t ≤ τ.
pub fn sweep(o: &Obstacle<3>, velocity: &Vector3<f64>, tau: f64) -> Obstacle<4> {
    let mut v = Vec::with_capacity(2 * o.hull.vertices.len());
    for p in &o.hull.vertices {
        v.push(Vector4::new(p.x, p.y, p.z, 0.0));
        let q = p + velocity * tau;
        v.push(Vector4::new(q.x, q.y, q.z, tau));
    }
    let faces = o.faces.as_ref().map(|f| {
        let mut h = HPolytope::<4>::new(
            f.a.iter().map(|a| Vector4::new(a.x, a.y, a.z, -a.dot(velocity))).collect(),
            f.b.clone(),
        );
        h.push(Vector4::new(0.0, 0.0, 0.0, 1.0), tau);
        h.push(Vector4::new(0.0, 0.0, 0.0, -1.0), 0.0);
        h
    });
    Obstacle { hull: VPolytope::new(v), faces }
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
        let moving = sweep(&Obstacle::from_box(&lo, &hi), &vel, tau);
        let seed = Vector4::new(3.0, 2.0, 1.0, 0.0);
        let r = iris(&domain, &[moving], &[seed], &IrisOptions::default()).unwrap();
        assert!(r.polytope.contains(&seed, 1e-12));
        for k in 0..=200 {
            let t = tau * k as f64 / 200.0;
            let at_t = VPolytope::<3>::from_box(&(lo + vel * t), &(hi + vel * t));
            let beyond = r
                .polytope
                .a
                .iter()
                .zip(&r.polytope.b)
                .any(|(a, b)| at_t.vertices.iter().all(|v| a.dot(&Vector4::new(v.x, v.y, v.z, t)) >= *b - 1e-12));
            assert!(beyond, "region meets the moving box at t = {t}");
        }
        // The seed's spatial point is free at t = 0, but the region must give up (3, 2) later.
        assert!(!r.polytope.contains(&Vector4::new(3.0, 2.0, 1.0, 1.5), 0.0));
    }
}
