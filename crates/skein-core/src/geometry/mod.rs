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
mod mesh;
pub mod minnorm;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// How far (m, along unit normals) a polytope must miss every point for
/// [`HPolytope::without_redundant`] to take it for the empty set.
pub const EMPTY_BY: f64 = 1e-7;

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

    /// The empty set in its canonical form: the two faces x₀ ≤ −1 and −x₀ ≤ −1.
    pub fn empty() -> Self {
        let mut e = Point::<D>::zeros();
        e[0] = 1.0;
        Self { a: vec![e, -e], b: vec![-1.0, -1.0] }
    }

    /// The same set with redundant faces removed: face k is dropped when maximising aₖᵀx over
    /// the remaining faces stays within bₖ (exact LP per face, [`lp::maximize`]). Duplicate
    /// faces keep one copy. The polytope must be bounded. An empty polytope becomes
    /// [`Self::empty`]: no face of an empty set is redundant by the LP test (every LP is
    /// infeasible), so without this an empty region would keep, and Algorithm 1 would flood,
    /// every face it was ever cut by (issue 21: 1,451 faces at 64 agents).
    pub fn without_redundant(&self) -> Self {
        let mut p = self.normalized();
        let chebyshev = p.chebyshev_lp();
        // Empty when no point is within 100 nm of every face (the normals are unit): a set empty
        // only by rounding goes the way it always went. Decided by a plain feasibility LP in D
        // variables, not by the Chebyshev LP's status: that LP (D + 1 variables) was found to
        // answer "infeasible" for a region of the regions scenario that holds its seed 0.9 m
        // inside (the regression test below), which only cost the ray certificate before.
        if chebyshev == lp::LpStatus::Infeasible && p.misses_every_point(EMPTY_BY) {
            return Self::empty();
        }
        // Exact duplicates first (the same plane relayed by several neighbours).
        let mut seen: Vec<(Point<D>, f64)> = Vec::with_capacity(p.faces());
        for (a, b) in p.a.iter().zip(&p.b) {
            if !seen.iter().any(|(sa, sb)| sa == a && sb == b) {
                seen.push((*a, *b));
            }
        }
        (p.a, p.b) = seen.into_iter().unzip();
        let m = p.faces();
        let mut keep: Vec<bool> = vec![true; m];
        // A cheap certificate of non-redundancy: from an interior point c, the ray along aₖ
        // leaves the polytope through face k strictly first. Only the other faces need an LP.
        let centre = match chebyshev {
            lp::LpStatus::Optimal { x, .. } if x[D] > 1e-9 => Some(Point::<D>::from_fn(|i, _| x[i])),
            _ => None,
        };
        let mut certain = vec![false; m];
        if let Some(c) = centre {
            for k in 0..m {
                let hit = |j: usize| {
                    let rate = p.a[j].dot(&p.a[k]);
                    if rate > 0.0 {
                        (p.b[j] - p.a[j].dot(&c)) / rate
                    } else {
                        f64::INFINITY
                    }
                };
                let tk = hit(k);
                certain[k] = (0..m).all(|j| j == k || hit(j) > tk * (1.0 + 1e-9) + 1e-12);
            }
        }
        let mut ws = lp::LpWorkspace::default();
        let mut rhs = Vec::with_capacity(m);
        for k in 0..m {
            if certain[k] {
                continue;
            }
            // Bound the probe in the face's own direction so the LP is bounded.
            let idx: Vec<usize> = (0..m).filter(|&j| j != k && keep[j]).collect();
            rhs.clear();
            rhs.extend(idx.iter().map(|&j| p.b[j]));
            rhs.push(p.b[k] + 1.0);
            let rows = idx.iter().map(|&j| p.a[j].as_slice()).chain(std::iter::once(p.a[k].as_slice()));
            if let lp::LpStatus::Optimal { value, .. } = lp::maximize_with(p.a[k].as_slice(), rows, &rhs, &mut ws) {
                if value <= p.b[k] + 1e-9 {
                    keep[k] = false;
                }
            }
        }
        let mut out = Self { a: Vec::new(), b: Vec::new() };
        for k in 0..m {
            if keep[k] {
                out.push(p.a[k], p.b[k]);
            }
        }
        out
    }

    /// The Chebyshev centre: the centre and radius of the largest ball (in all D coordinates)
    /// inside the polytope, by LP. `None` if the polytope is empty or unbounded.
    pub fn chebyshev_center(&self) -> Option<(Point<D>, f64)> {
        match self.chebyshev_lp() {
            lp::LpStatus::Optimal { x, .. } => Some((Point::<D>::from_fn(|i, _| x[i]), x[D])),
            _ => None,
        }
    }

    /// Whether no point satisfies every face relaxed by `slack` (aₖᵀx ≤ bₖ + slack), by an LP
    /// in D variables.
    fn misses_every_point(&self, slack: f64) -> bool {
        let rows: Vec<&[f64]> = self.a.iter().map(|a| a.as_slice()).collect();
        let rhs: Vec<f64> = self.b.iter().map(|b| b + slack).collect();
        let mut c = vec![0.0; D];
        c[0] = 1.0;
        let mut ws = lp::LpWorkspace::default();
        lp::maximize_with(&c, rows.into_iter(), &rhs, &mut ws) == lp::LpStatus::Infeasible
    }

    /// The Chebyshev LP: maximise r over (c, r) with aₖᵀc + r‖aₖ‖ ≤ bₖ, r ≥ 0.
    fn chebyshev_lp(&self) -> lp::LpStatus {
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
        lp::maximize(&c, &rows, &rhs)
    }
}

/// Solves M x = r by Gaussian elimination with partial pivoting; None if M is (numerically)
/// singular.
fn solve_square<const D: usize>(mut m: SMatrix<f64, D, D>, mut r: SVector<f64, D>) -> Option<SVector<f64, D>> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    for c in 0..D {
        let piv = (c..D).max_by(|&i, &j| m[(i, c)].abs().total_cmp(&m[(j, c)].abs()))?;
        if m[(piv, c)].abs() <= 1e-12 * scale {
            return None;
        }
        m.swap_rows(c, piv);
        r.swap_rows(c, piv);
        for i in c + 1..D {
            let f = m[(i, c)] / m[(c, c)];
            for j in c..D {
                m[(i, j)] -= f * m[(c, j)];
            }
            r[i] -= f * r[c];
        }
    }
    for c in (0..D).rev() {
        let mut v = r[c];
        for j in c + 1..D {
            v -= m[(c, j)] * r[j];
        }
        r[c] = v / m[(c, c)];
    }
    Some(r)
}

impl<const D: usize> HPolytope<D> {
    /// The vertices of a bounded polytope, by enumerating every choice of D faces whose
    /// hyperplanes meet in one point inside all faces (O(m^D) — meant for the small polytopes
    /// of sensing and plotting). Points closer than `1e-9·(1 + scale)` are merged.
    pub fn vertices(&self) -> Vec<Point<D>> {
        let p = self.normalized();
        let m = p.faces();
        let mut out: Vec<Point<D>> = Vec::new();
        if m < D {
            return out;
        }
        let scale = p.b.iter().fold(1.0f64, |s, b| s.max(b.abs()));
        let tol = 1e-9 * scale;
        let mut idx: Vec<usize> = (0..D).collect();
        loop {
            let mut mat = SMatrix::<f64, D, D>::zeros();
            let mut rhs = SVector::<f64, D>::zeros();
            for (r, &k) in idx.iter().enumerate() {
                mat.set_row(r, &p.a[k].transpose());
                rhs[r] = p.b[k];
            }
            if let Some(x) = solve_square(mat, rhs) {
                if x.iter().all(|v| v.is_finite())
                    && p.contains(&x, tol)
                    && !out.iter().any(|v| (v - x).norm() <= 10.0 * tol)
                {
                    out.push(x);
                }
            }
            // Next combination of D indices out of m.
            let mut i = D;
            loop {
                if i == 0 {
                    return out;
                }
                i -= 1;
                if idx[i] < m - D + i {
                    idx[i] += 1;
                    for j in i + 1..D {
                        idx[j] = idx[j - 1] + 1;
                    }
                    break;
                }
            }
        }
    }

    /// The 2-D slice in the first two coordinates with the others fixed to `rest`
    /// (z in 3-D; z, t in 4-D): {(x, y) : aₖ,xy·(x, y) ≤ bₖ − aₖ,rest·rest}.
    pub fn slice_xy(&self, rest: &[f64]) -> HPolytope<2> {
        assert_eq!(rest.len() + 2, D, "slice_xy fixes every coordinate after x and y");
        let mut out = HPolytope::<2>::new(Vec::new(), Vec::new());
        for (a, b) in self.a.iter().zip(&self.b) {
            let shift: f64 = rest.iter().enumerate().map(|(j, r)| a[2 + j] * r).sum();
            out.push(Point::<2>::new(a[0], a[1]), b - shift);
        }
        out
    }
}

impl HPolytope<2> {
    /// The vertices of a bounded polygon in counter-clockwise order (empty if it is empty).
    pub fn polygon(&self) -> Vec<Point<2>> {
        let mut v = self.vertices();
        if v.is_empty() {
            return v;
        }
        let c = v.iter().sum::<Point<2>>() / v.len() as f64;
        v.sort_by(|p, q| (p.y - c.y).atan2(p.x - c.x).total_cmp(&(q.y - c.y).atan2(q.x - c.x)));
        v
    }
}

/// Why a set of points does not span a full-dimensional hull.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the points are coplanar (their hull has no interior)")]
pub struct DegenerateHull;

impl VPolytope<3> {
    /// The facets of the hull of the vertices (brute force over vertex triples, O(n⁴) for the
    /// few vertices of an obstacle): each plane through three vertices with all others on one
    /// side, oriented outwards; duplicate planes are merged.
    pub fn facets(&self) -> Result<HPolytope<3>, DegenerateHull> {
        let v = &self.vertices;
        let n = v.len();
        let scale = v.iter().fold(1.0f64, |s, p| s.max(p.amax()));
        let tol = 1e-9 * scale;
        let mut h = HPolytope::<3>::new(Vec::new(), Vec::new());
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let nrm = (v[j] - v[i]).cross(&(v[k] - v[i]));
                    let len = nrm.norm();
                    if len <= tol * scale {
                        continue;
                    }
                    let a = nrm / len;
                    let b = a.dot(&v[i]);
                    let (mut above, mut below) = (false, false);
                    for p in v {
                        let s = a.dot(p) - b;
                        above |= s > tol;
                        below |= s < -tol;
                    }
                    let (a, b) = match (above, below) {
                        (false, true) => (a, b),
                        (true, false) => (-a, -b),
                        _ => continue,
                    };
                    if !h.a.iter().zip(&h.b).any(|(a2, b2)| (a2 - a).norm() < 1e-9 && (b2 - b).abs() <= tol) {
                        h.push(a, b);
                    }
                }
            }
        }
        if h.faces() < 4 {
            return Err(DegenerateHull);
        }
        Ok(h)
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
    fn an_empty_polytope_becomes_the_canonical_empty_set_of_two_faces() {
        // Two disjoint boxes and a pile of further faces: every LP of the redundancy test is
        // infeasible, so all faces used to be kept.
        let mut p = HPolytope::<3>::from_box(&Vector3::zeros(), &Vector3::from_element(1.0));
        p = p.intersect(&HPolytope::from_box(&Vector3::from_element(2.0), &Vector3::from_element(3.0)));
        for k in 0..40 {
            let t = k as f64 * 0.3;
            p.push(Vector3::new(t.cos(), t.sin(), 0.2), 4.0);
        }
        let e = p.without_redundant();
        assert_eq!(e, HPolytope::empty());
        assert_eq!(e.without_redundant(), e);
        assert!(e.chebyshev_center().is_none());
        // 4-D as well, and a point is never inside.
        let e4 = HPolytope::<4>::from_box(&nalgebra::Vector4::zeros(), &nalgebra::Vector4::from_element(1.0))
            .intersect(&HPolytope::new(vec![-nalgebra::Vector4::x()], vec![-2.0]))
            .without_redundant();
        assert_eq!(e4, HPolytope::empty());
        for x in [-1.0, 0.0, 1.0] {
            assert!(!e.contains(&Vector3::new(x, 0.0, 0.0), 1e-9));
        }
        // A thin but non-empty polytope is not empty.
        let thin = HPolytope::<3>::from_box(&Vector3::zeros(), &Vector3::new(1.0, 1.0, 0.0));
        assert_ne!(thin.without_redundant(), HPolytope::empty());
    }

    /// Regression: the regions scenario's agent 2 at 4.26 s held a region of 56 faces that holds
    /// the seed 0.9 m inside, and the Chebyshev LP (4 variables) called it infeasible; taking that
    /// for an empty region made three agents' common regions empty. Emptiness is decided by a
    /// feasibility LP in 3 variables now.
    #[test]
    #[allow(clippy::approx_constant)] // faces as the run printed them
    fn regression_a_region_the_chebyshev_lp_called_infeasible_is_not_empty() {
        const FACES: [[f64; 4]; 56] = [
            [-0.0, -0.0, -1.0, -0.1],
            [0.0, -0.7071067811865476, -0.7071067811865476, 0.6829542789046162],
            [0.5773502691896258, -0.5773502691896258, -0.5773502691896258, 2.7971878397767695],
            [0.7071067811865476, 0.0, -0.7071067811865476, 3.332707630344334],
            [0.0, 0.7071067811865476, -0.7071067811865476, 1.2486397038538544],
            [0.5773502691896258, 0.5773502691896258, -0.5773502691896258, 3.2590680551284703],
            [0.0, -1.0, 0.0, 1.2729037725657824],
            [0.7071067811865476, -0.7071067811865476, 0.0, 3.7569716990562627],
            [0.0, 1.0, 0.0, 2.0729037725657826],
            [0.7071067811865476, 0.7071067811865476, 0.0, 4.322657124005501],
            [-0.5773502691896258, -0.5773502691896258, 0.5773502691896258, 0.08673949000309497],
            [0.0, -0.7071067811865476, 0.7071067811865476, 2.0971678412777113],
            [0.5773502691896258, -0.5773502691896258, 0.5773502691896258, 3.951888378156021],
            [-0.7071067811865476, 0.0, 0.7071067811865476, 0.013099914787231591],
            [0.0, 0.0, 1.0, 2.6729037725657823],
            [0.7071067811865476, 0.0, 0.7071067811865476, 4.74692119271743],
            [-0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 0.5486197053547958],
            [0.0, 0.7071067811865476, 0.7071067811865476, 2.6628532662269495],
            [0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 4.413768593507722],
            [0.997458699830735, 0.07124704998791019, 0.0, 4.9300417291464225],
            [-0.5585453916705131, -0.8294739570617231, 0.0, -1.0827095963653794],
            [-0.9747576972530045, 0.22326538389553335, 0.0, -2.4309069370771326],
            [-0.5773502691896258, -0.5773502691896258, -0.5773502691896258, -1.5298412637278564],
            [0.5773502691896258, -0.5773502691896258, -0.5773502691896258, 3.2590680551284694],
            [-0.7071067811865476, 0.0, -0.7071067811865476, -1.966799072535101],
            [-0.5773502691896258, 0.5773502691896258, -0.5773502691896258, -1.0679610483761557],
            [0.5773502691896258, 0.5773502691896258, -0.5773502691896258, 3.72094827048017],
            [-0.7071067811865476, -0.7071067811865476, 0.0, -1.5425350038231724],
            [0.7071067811865476, -0.7071067811865476, 0.0, 4.3226571240055005],
            [-1.0, 0.0, 0.0, -2.474413353983828],
            [-0.7071067811865476, 0.7071067811865476, 0.0, -0.9768495788739344],
            [-0.5773502691896258, -0.5773502691896258, 0.5773502691896258, -0.3751407253486049],
            [0.5773502691896258, -0.5773502691896258, 0.5773502691896258, 4.413768593507721],
            [-0.7071067811865476, 0.0, 0.7071067811865476, -0.5525855101620059],
            [0.7071067811865476, 0.0, 0.7071067811865476, 5.312606617666667],
            [-0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 0.08673949000309586],
            [0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 4.875648808859422],
            [0.997458699830735, 0.07124704998790975, 0.0, 4.930041729146422],
            [-0.9799027606314732, 0.1994757622038774, 0.0, -2.466209267721488],
            [-0.5648609845226911, -0.8251860809320866, 0.0, -1.1072522514729353],
            [-0.0, -1.0, -0.0, 1.4],
            [0.5773502691896258, -0.5773502691896258, -0.5773502691896258, 3.2590680551284703],
            [-0.7071067811865476, 0.0, -0.7071067811865476, -1.4011136475858637],
            [0.0, 0.7071067811865476, -0.7071067811865476, 0.6829542789046162],
            [0.5773502691896258, 0.5773502691896258, -0.5773502691896258, 2.7971878397767695],
            [0.7071067811865476, -0.7071067811865476, 0.0, 4.322657124005501],
            [1.0, 0.0, 0.0, 5.020220899115394],
            [0.0, 1.0, 0.0, 1.2729037725657824],
            [0.7071067811865476, 0.7071067811865476, 0.0, 3.7569716990562627],
            [0.0, -0.7071067811865476, 0.7071067811865476, 2.6628532662269495],
            [0.5773502691896258, -0.5773502691896258, 0.5773502691896258, 4.413768593507722],
            [-0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 0.08673949000309497],
            [0.0, 0.7071067811865476, 0.7071067811865476, 2.0971678412777113],
            [0.5773502691896258, 0.5773502691896258, 0.5773502691896258, 3.951888378156021],
            [-0.728893445333872, 0.6846271579110179, 0.0, -1.3518478602815387],
            [-0.4811100286213955, -0.8766602194464627, 0.0, -0.786641146233254],
        ];
        let p = HPolytope::<3>::new(
            FACES.iter().map(|f| Vector3::new(f[0], f[1], f[2])).collect(),
            FACES.iter().map(|f| f[3]).collect(),
        );
        let seed = Vector3::new(3.7487, 0.0, 1.0);
        assert!(p.violation(&seed) < -0.8);
        let r = p.without_redundant();
        assert_ne!(r, HPolytope::empty());
        assert!(r.contains(&seed, 0.0) && r.faces() < p.faces());
        assert!(!p.misses_every_point(0.0));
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

    #[test]
    fn vertices_facets_and_slices_round_trip() {
        let lo = Vector3::new(-1.0, 0.0, 0.5);
        let hi = Vector3::new(2.0, 1.0, 1.5);
        let h = HPolytope::<3>::from_box(&lo, &hi);
        let v = h.vertices();
        assert_eq!(v.len(), 8);
        let f = VPolytope::new(v).facets().unwrap();
        assert_eq!(f.faces(), 6);
        for corner in VPolytope::<3>::from_box(&lo, &hi).vertices {
            assert!(f.contains(&corner, 1e-9));
        }
        assert!(!f.contains(&Vector3::new(2.1, 0.5, 1.0), 1e-9));
        // A tetrahedron: 4 facets, 4 vertices back.
        let tet = VPolytope::new(vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.1, 0.1, 0.1), // interior point: not a vertex
        ]);
        let th = tet.facets().unwrap();
        assert_eq!(th.faces(), 4);
        assert_eq!(th.vertices().len(), 4);
        // Coplanar points have no hull with an interior.
        let flat = VPolytope::new(vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::new(1.0, 1.0, 0.0)]);
        assert_eq!(flat.facets(), Err(DegenerateHull));
        // The slice of the box at z = 1 is its xy rectangle, counter-clockwise.
        let poly = h.slice_xy(&[1.0]).polygon();
        assert_eq!(poly.len(), 4);
        let area: f64 = (0..4)
            .map(|i| {
                let (p, q) = (poly[i], poly[(i + 1) % 4]);
                p.x * q.y - q.x * p.y
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 3.0).abs() < 1e-12, "{area}");
        assert!(h.slice_xy(&[2.0]).polygon().is_empty());
    }
}
