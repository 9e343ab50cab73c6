//! Geometry for obstacle-free convex regions (Sect. 2.2 and 4.1): H-polytopes, V-polytopes,
//! ellipsoids, an exact low-dimensional LP, and the min-norm point of a convex hull.
//!
//! Dimensions are const generics: D = 3 for space, D = 4 for position-time (x, y, z, t). The
//! first three coordinates are spatial; a vehicle of radius r at position-time point x is inside
//! the half-space aᵀx ≤ b iff aᵀx + r‖a_spatial‖ ≤ b (the vehicle is a ball in space only).
//!
//! Units: metres for spatial coordinates, seconds for time.

#![allow(clippy::needless_range_loop)]

pub mod lp;
pub mod minnorm;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A point or direction in D dimensions.
pub type Point<const D: usize> = SVector<f64, D>;

/// ‖a_spatial‖: the norm of the first three (spatial) components (all of them if D < 3).
#[inline]
pub fn spatial_norm<const D: usize>(a: &Point<D>) -> f64 {
    let k = D.min(3);
    a.iter().take(k).map(|v| v * v).sum::<f64>().sqrt()
}

/// An H-polytope {x : aₖᵀx ≤ bₖ for all k}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HPolytope<const D: usize> {
    /// Face normals aₖ (not necessarily unit).
    pub a: Vec<Point<D>>,
    /// Offsets bₖ.
    pub b: Vec<f64>,
}

impl<const D: usize> HPolytope<D> {
    /// The polytope of the given faces.
    pub fn new(a: Vec<Point<D>>, b: Vec<f64>) -> Self {
        assert_eq!(a.len(), b.len(), "one offset per face");
        Self { a, b }
    }

    /// The axis-aligned box [lo, hi].
    pub fn from_box(lo: &Point<D>, hi: &Point<D>) -> Self {
        let mut a = Vec::with_capacity(2 * D);
        let mut b = Vec::with_capacity(2 * D);
        for j in 0..D {
            let mut e = Point::<D>::zeros();
            e[j] = 1.0;
            a.push(e);
            b.push(hi[j]);
            a.push(-e);
            b.push(-lo[j]);
        }
        Self { a, b }
    }

    /// Number of faces.
    pub fn faces(&self) -> usize {
        self.a.len()
    }

    /// Adds the face aᵀx ≤ b.
    pub fn push(&mut self, a: Point<D>, b: f64) {
        self.a.push(a);
        self.b.push(b);
    }

    /// max_k (aₖᵀx − bₖ): ≤ 0 iff x is inside (negative = strictly inside).
    pub fn violation(&self, x: &Point<D>) -> f64 {
        self.a.iter().zip(&self.b).map(|(a, b)| a.dot(x) - b).fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether x is inside, with slack `tol` on every face.
    pub fn contains(&self, x: &Point<D>, tol: f64) -> bool {
        self.a.iter().zip(&self.b).all(|(a, b)| a.dot(x) <= b + tol)
    }

    /// Whether the spatial ball of radius r around x is inside (aₖᵀx + r‖aₖ,spatial‖ ≤ bₖ).
    pub fn contains_ball(&self, x: &Point<D>, r: f64, tol: f64) -> bool {
        self.a.iter().zip(&self.b).all(|(a, b)| a.dot(x) + r * spatial_norm(a) <= b + tol)
    }

    /// The polytope for a vehicle's centre: every face pulled in by r‖aₖ,spatial‖.
    pub fn shrunk_by(&self, r: f64) -> Self {
        Self { a: self.a.clone(), b: self.a.iter().zip(&self.b).map(|(a, b)| b - r * spatial_norm(a)).collect() }
    }

    /// The intersection (faces of both; redundant faces are kept — see [`Self::without_redundant`]).
    pub fn intersect(&self, other: &Self) -> Self {
        let mut p = self.clone();
        p.a.extend_from_slice(&other.a);
        p.b.extend_from_slice(&other.b);
        p
    }

    /// Each face scaled to a unit normal (faces with a zero normal are dropped when 0 ≤ b,
    /// kept as an infeasible 0 ≤ b < 0 otherwise).
    pub fn normalized(&self) -> Self {
        let mut out = Self { a: Vec::with_capacity(self.faces()), b: Vec::with_capacity(self.faces()) };
        for (a, b) in self.a.iter().zip(&self.b) {
            let n = a.norm();
            if n > 0.0 {
                out.push(a / n, b / n);
            } else if *b < 0.0 {
                out.push(*a, *b);
            }
        }
        out
    }

    /// The same set with redundant faces removed: face k is dropped when maximising aₖᵀx over
    /// the remaining faces stays within bₖ (exact LP per face, [`lp::maximize`]). Duplicate
    /// faces keep one copy. The polytope must be bounded and non-empty.
    pub fn without_redundant(&self) -> Self {
        let p = self.normalized();
        let mut keep: Vec<bool> = vec![true; p.faces()];
        for k in 0..p.faces() {
            let mut rows = Vec::with_capacity(p.faces());
            let mut rhs = Vec::with_capacity(p.faces());
            for j in 0..p.faces() {
                if j != k && keep[j] {
                    rows.push(p.a[j].iter().copied().collect::<Vec<f64>>());
                    rhs.push(p.b[j]);
                }
            }
            // Bound the probe in the face's own direction so the LP is bounded.
            rows.push(p.a[k].iter().copied().collect());
            rhs.push(p.b[k] + 1.0);
            let c: Vec<f64> = p.a[k].iter().copied().collect();
            if let lp::LpStatus::Optimal { value, .. } = lp::maximize(&c, &rows, &rhs) {
                if value <= p.b[k] + 1e-9 {
                    keep[k] = false;
                }
            }
        }
        let mut out = Self { a: Vec::new(), b: Vec::new() };
        for k in 0..p.faces() {
            if keep[k] {
                out.push(p.a[k], p.b[k]);
            }
        }
        out
    }

    /// The Chebyshev centre: the centre and radius of the largest ball (in all D coordinates)
    /// inside the polytope, by LP. `None` if the polytope is empty or unbounded.
    pub fn chebyshev_center(&self) -> Option<(Point<D>, f64)> {
        let rows: Vec<Vec<f64>> =
            self.a.iter().map(|a| a.iter().copied().chain(std::iter::once(a.norm())).collect()).collect();
        let mut c = vec![0.0; D + 1];
        c[D] = 1.0;
        let mut rows = rows;
        let mut rhs = self.b.clone();
        // r ≥ 0 keeps an empty polytope from returning a negative radius as "optimal".
        let mut neg_r = vec![0.0; D + 1];
        neg_r[D] = -1.0;
        rows.push(neg_r);
        rhs.push(0.0);
        match lp::maximize(&c, &rows, &rhs) {
            lp::LpStatus::Optimal { x, .. } => Some((Point::<D>::from_fn(|i, _| x[i]), x[D])),
            _ => None,
        }
    }
}

/// A V-polytope: the convex hull of its vertices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VPolytope<const D: usize> {
    /// The points whose convex hull is the set.
    pub vertices: Vec<Point<D>>,
}

impl<const D: usize> VPolytope<D> {
    /// The convex hull of `vertices`.
    pub fn new(vertices: Vec<Point<D>>) -> Self {
        Self { vertices }
    }

    /// The 2^D corners of the box [lo, hi].
    pub fn from_box(lo: &Point<D>, hi: &Point<D>) -> Self {
        let mut vertices = Vec::with_capacity(1 << D);
        for mask in 0..(1usize << D) {
            vertices.push(Point::<D>::from_fn(|j, _| if mask >> j & 1 == 1 { hi[j] } else { lo[j] }));
        }
        Self { vertices }
    }

    /// Whether every vertex satisfies aᵀv ≥ b, i.e. the whole polytope lies beyond the face.
    pub fn beyond(&self, a: &Point<D>, b: f64) -> bool {
        self.vertices.iter().all(|v| a.dot(v) >= b)
    }
}

/// An ellipsoid {C u + d : ‖u‖ ≤ 1} with C lower-triangular with a positive diagonal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ellipsoid<const D: usize> {
    /// The shape matrix C (lower-triangular, positive diagonal).
    pub c: SMatrix<f64, D, D>,
    /// The centre d.
    pub d: Point<D>,
}

impl<const D: usize> Ellipsoid<D> {
    /// A ball of radius r around d.
    pub fn ball(d: Point<D>, r: f64) -> Self {
        Self { c: SMatrix::<f64, D, D>::identity() * r, d }
    }

    /// Volume relative to the unit ball: det C (the actual volume is det C · vol(B_D)).
    pub fn det(&self) -> f64 {
        (0..D).map(|j| self.c[(j, j)]).product()
    }

    /// Volume: det C · π^{D/2} / Γ(D/2 + 1).
    pub fn volume(&self) -> f64 {
        self.det() * unit_ball_volume(D)
    }

    /// Maps x to ellipsoid coordinates u = C⁻¹(x − d).
    pub fn to_unit(&self, x: &Point<D>) -> Point<D> {
        // Forward substitution with the lower-triangular C.
        let r = x - self.d;
        let mut u = Point::<D>::zeros();
        for i in 0..D {
            let mut s = r[i];
            for j in 0..i {
                s -= self.c[(i, j)] * u[j];
            }
            u[i] = s / self.c[(i, i)];
        }
        u
    }

    /// Maps u back: x = C u + d.
    pub fn from_unit(&self, u: &Point<D>) -> Point<D> {
        self.c * u + self.d
    }

    /// max over the ellipsoid of aᵀx: aᵀd + ‖Cᵀa‖.
    pub fn support(&self, a: &Point<D>) -> f64 {
        a.dot(&self.d) + (self.c.transpose() * a).norm()
    }
}

/// Volume of the unit ball in `n` dimensions.
pub fn unit_ball_volume(n: usize) -> f64 {
    match n {
        1 => 2.0,
        2 => std::f64::consts::PI,
        3 => 4.0 / 3.0 * std::f64::consts::PI,
        4 => std::f64::consts::PI * std::f64::consts::PI / 2.0,
        _ => {
            // V_n = 2π/n · V_{n−2}
            2.0 * std::f64::consts::PI / n as f64 * unit_ball_volume(n - 2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn box_containment_and_ball() {
        let p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(2.0, 1.0, 1.0));
        assert!(p.contains(&Vector3::new(1.0, 0.5, 0.5), 0.0));
        assert!(p.contains_ball(&Vector3::new(1.0, 0.5, 0.5), 0.5, 1e-12));
        assert!(!p.contains_ball(&Vector3::new(1.0, 0.5, 0.5), 0.51, 0.0));
        let s = p.shrunk_by(0.25);
        assert!(s.contains(&Vector3::new(0.25, 0.25, 0.25), 1e-12));
        assert!(!s.contains(&Vector3::new(0.2, 0.5, 0.5), 0.0));
        let (c, r) = p.chebyshev_center().unwrap();
        assert!((r - 0.5).abs() < 1e-9 && (c.y - 0.5).abs() < 1e-9 && (c.z - 0.5).abs() < 1e-9);
    }

    #[test]
    fn spatial_norm_ignores_time() {
        let a = nalgebra::Vector4::new(3.0, 0.0, 4.0, 100.0);
        assert_eq!(spatial_norm(&a), 5.0);
        let p = HPolytope::<4>::new(vec![a], vec![10.0]);
        // At x = 0 the face is 10 away in a·x units; a ball of radius 2 uses 2·5 = 10.
        assert!(p.contains_ball(&nalgebra::Vector4::zeros(), 2.0, 1e-12));
        assert!(!p.contains_ball(&nalgebra::Vector4::zeros(), 2.01, 0.0));
    }

    #[test]
    fn redundant_faces_are_removed() {
        let mut p = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(1.0, 1.0, 1.0));
        p.push(Vector3::new(1.0, 0.0, 0.0), 5.0); // redundant
        p.push(Vector3::new(2.0, 0.0, 0.0), 2.0); // duplicate of x ≤ 1
        p.push(Vector3::new(1.0, 1.0, 1.0), 2.5); // cuts a corner: keeps
        p.push(Vector3::new(1.0, 1.0, 0.0), 2.0); // touches an edge only: redundant
        let r = p.without_redundant();
        assert_eq!(r.faces(), 7, "{r:?}");
        // Same set: check points.
        for x in [Vector3::new(0.9, 0.9, 0.9), Vector3::new(0.5, 0.5, 0.5), Vector3::new(1.0, 1.0, 0.4)] {
            assert_eq!(p.contains(&x, 1e-12), r.contains(&x, 1e-12));
        }
    }

    #[test]
    fn ellipsoid_maps_and_support() {
        let mut e = Ellipsoid::<3>::ball(Vector3::new(1.0, 2.0, 3.0), 1.0);
        e.c[(0, 0)] = 2.0;
        e.c[(1, 0)] = 0.5;
        let x = Vector3::new(0.3, -0.2, 4.0);
        assert!((e.from_unit(&e.to_unit(&x)) - x).norm() < 1e-14);
        let a = Vector3::new(1.0, 0.0, 0.0);
        // Cᵀa is the first row of C: (2, 0, 0).
        assert!((e.support(&a) - 3.0).abs() < 1e-12);
        let a2 = Vector3::new(0.0, 1.0, 0.0);
        assert!((e.support(&a2) - (2.0 + (0.25f64 + 1.0).sqrt())).abs() < 1e-12);
        assert!((e.volume() - 2.0 * 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!((unit_ball_volume(4) - std::f64::consts::PI.powi(2) / 2.0).abs() < 1e-15);
        assert!((unit_ball_volume(5) - 8.0 * std::f64::consts::PI.powi(2) / 15.0).abs() < 1e-12);
    }
}
