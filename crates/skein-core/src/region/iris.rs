//! IRIS (Deits & Tedrake 2015): a large obstacle-free convex region around seed points, by
//! alternating
//!
//! (a) **separating hyperplanes** — obstacles in order of their distance in the ellipsoid's
//!     metric; for each, the point closest to the ellipsoid (the min-norm point of its vertices
//!     mapped to the unit ball, [`crate::geometry::minnorm`]) and the ellipsoid's tangent plane
//!     there. An obstacle is skipped only when *all* its vertices are already beyond one plane
//!     (testing only the closest point is not enough: Drake fixed that bug in 2022);
//! (b) the **maximum-volume inscribed ellipsoid** of the resulting polytope ([`super::mvie`]);
//!
//! until the ellipsoid's volume grows by less than a relative tolerance.
//!
//! Beyond the original: every required seed point stays inside. When a tangent plane would cut
//! a seed off, the obstacle is separated from the *seed set* instead, by the maximum-margin
//! plane between the obstacle's hull and the seeds' hull in the ellipsoid's metric, placed
//! against the obstacle (restrictive inflation as in FIRI). Every obstacle is processed in every
//! iteration, also when the seed lies on the domain's boundary.
//!
//! Dimensions: D = 3 (space) or D = 4 (position-time; obstacles are 4-D vertex sets such as a box
//! at t = 0 and at t = τ, see [`crate::region::sweep`]).

use serde::{Deserialize, Serialize};

use super::mvie::{mvie, MvieError, MvieSettings};
use super::Obstacle;
use crate::geometry::minnorm::min_norm_point;
use crate::geometry::{Ellipsoid, HPolytope, Point};

/// Why a region could not be grown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IrisError {
    /// No seed was given.
    #[error("no seed point given")]
    NoSeed,
    /// A seed or obstacle vertex contains NaN or ∞.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: String,
    },
    /// A seed lies outside the domain.
    #[error("seed {seed} lies outside the domain (by {violation:e})")]
    SeedOutsideDomain {
        /// Seed index.
        seed: usize,
        /// max(Ax − b) at the seed.
        violation: f64,
    },
    /// An obstacle contains (or touches) a seed, or the seeds' hull.
    #[error("obstacle {obstacle} contains or touches the seed set (seed {seed} is at distance {distance:e})")]
    SeedInObstacle {
        /// Obstacle index.
        obstacle: usize,
        /// Seed index (the closest one).
        seed: usize,
        /// Distance of the seed set from the obstacle.
        distance: f64,
    },
    /// An obstacle has no vertices.
    #[error("obstacle {0} has no vertices")]
    EmptyObstacle(usize),
    /// The domain has an empty interior.
    #[error("the domain has an empty interior or is unbounded")]
    EmptyDomain,
    /// The inscribed-ellipsoid step failed.
    #[error("inscribed ellipsoid: {0}")]
    Mvie(#[from] MvieError),
}

/// IRIS options. The defaults are Drake's (`IrisOptions`), so that regions can be compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IrisOptions {
    /// Stop when the ellipsoid's volume grows by less than this (m³, or m³·s in 4-D; Drake 0.02).
    pub absolute_termination: f64,
    /// … or by less than this fraction of the previous volume (Drake 1e-3).
    pub relative_termination: f64,
    /// At most this many iterations.
    pub max_iterations: usize,
    /// Radius of the initial ball around the first seed (m).
    pub initial_radius: f64,
    /// Settings of the inscribed-ellipsoid solver. IRIS's own termination is relative 1e-3 in
    /// volume, so a duality-gap bound of 1e-7 is ample; warm starts begin at t = 100.
    pub mvie: MvieSettings,
}

impl Default for IrisOptions {
    fn default() -> Self {
        Self {
            absolute_termination: 2e-2,
            relative_termination: 1e-3,
            max_iterations: 100,
            initial_radius: 1e-2,
            mvie: MvieSettings { gap_tol: 1e-7, warm_t: 100.0, ..MvieSettings::default() },
        }
    }
}

/// A grown region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region<const D: usize> {
    /// The obstacle-free polytope (domain faces plus separating planes).
    pub polytope: HPolytope<D>,
    /// Its maximum-volume inscribed ellipsoid.
    pub ellipsoid: Ellipsoid<D>,
    /// Alternations performed.
    pub iterations: usize,
}

/// Grows an obstacle-free region in `domain` around `seeds` (the first seed is where the initial
/// ball is placed; all seeds stay inside the region).
///
/// ```
/// use skein_core::geometry::HPolytope;
/// use skein_core::region::iris::{iris, IrisOptions};
/// use skein_core::region::Obstacle;
/// use skein_core::Vec3;
///
/// // A 4 m × 4 m × 2 m room with one pillar; grow the region around a seed beside it.
/// let room = HPolytope::<3>::from_box(&Vec3::zeros(), &Vec3::new(4.0, 4.0, 2.0));
/// let pillar = Obstacle::from_box(&Vec3::new(1.8, 1.8, 0.0), &Vec3::new(2.2, 2.2, 2.0));
/// let seed = Vec3::new(1.0, 2.0, 1.0);
/// let r = iris(&room, &[pillar], &[seed], &IrisOptions::default()).unwrap();
/// assert!(r.polytope.contains(&seed, 0.0));
/// assert!(!r.polytope.contains(&Vec3::new(2.0, 2.0, 1.0), 0.0), "the pillar is outside");
/// assert!(r.ellipsoid.volume() > 0.0);
/// ```
pub fn iris<const D: usize>(
    domain: &HPolytope<D>,
    obstacles: &[Obstacle<D>],
    seeds: &[Point<D>],
    options: &IrisOptions,
) -> Result<Region<D>, IrisError> {
    if seeds.is_empty() {
        return Err(IrisError::NoSeed);
    }
    for (i, s) in seeds.iter().enumerate() {
        if !s.iter().all(|v| v.is_finite()) {
            return Err(IrisError::NonFinite { what: format!("seed {i}") });
        }
        let viol = domain.violation(s);
        if viol > 1e-9 {
            return Err(IrisError::SeedOutsideDomain { seed: i, violation: viol });
        }
    }
    if domain.a.iter().zip(&domain.b).any(|(a, b)| !(a.iter().all(|v| v.is_finite()) && b.is_finite())) {
        return Err(IrisError::NonFinite { what: "domain".into() });
    }
    for (k, o) in obstacles.iter().enumerate() {
        let o = &o.hull;
        if o.vertices.is_empty() {
            return Err(IrisError::EmptyObstacle(k));
        }
        if !o.vertices.iter().all(|v| v.iter().all(|c| c.is_finite())) {
            return Err(IrisError::NonFinite { what: format!("obstacle {k}") });
        }
        // The seeds' hull must be apart from every obstacle (Euclidean min-norm of the
        // Minkowski difference obstacle − seeds).
        let diff: Vec<Point<D>> = o.vertices.iter().flat_map(|v| seeds.iter().map(move |s| v - s)).collect();
        let mn = min_norm_point(&diff);
        if mn.distance <= 1e-9 {
            let seed = (0..seeds.len())
                .min_by(|&i, &j| {
                    let di = min_norm_point(&o.vertices.iter().map(|v| v - seeds[i]).collect::<Vec<_>>()).distance;
                    let dj = min_norm_point(&o.vertices.iter().map(|v| v - seeds[j]).collect::<Vec<_>>()).distance;
                    di.total_cmp(&dj)
                })
                .unwrap_or(0);
            return Err(IrisError::SeedInObstacle { obstacle: k, seed, distance: mn.distance });
        }
    }
    // A seed strictly inside proves an interior; only otherwise is the (D+1)-variable LP needed.
    if domain.violation(&seeds[0]) >= -1e-12 && domain.chebyshev_center().is_none_or(|(_, r)| r <= 0.0) {
        return Err(IrisError::EmptyDomain);
    }
    let settings = options.mvie;
    let ball = Ellipsoid::ball(seeds[0], options.initial_radius);
    let mut polytope = separating_planes(domain, obstacles, seeds, &ball);
    // The first solve starts from the seed's ball (shrunk to fit) at the cold-start barrier
    // parameter; `mvie` falls back to the Chebyshev centre if the seed is on the boundary.
    let cold = MvieSettings { warm_t: 1.0, ..settings };
    let mut best = mvie(&polytope, Some(&ball), &cold)?.ellipsoid;
    let mut iterations = 1;
    while iterations < options.max_iterations {
        let p_next = separating_planes(domain, obstacles, seeds, &best);
        let e_next = mvie(&p_next, Some(&best), &settings)?.ellipsoid;
        iterations += 1;
        let (v_new, v_old) = (e_next.volume(), best.volume());
        if v_new < v_old {
            // A seed-keeping plane shrank the region: keep the previous polytope, which is
            // obstacle-free and holds every seed too (Drake stops likewise when a plane would
            // cut the seed off).
            break;
        }
        polytope = p_next;
        best = e_next;
        if v_new - v_old <= options.absolute_termination || (v_new - v_old) / v_old <= options.relative_termination {
            break;
        }
    }
    Ok(Region { polytope, ellipsoid: best, iterations })
}

/// A normal with its rounding-level components (≤ 1e-12 of the largest) set to zero, so that
/// planes which are exactly spatial in theory (static obstacles in position-time) are so in
/// floating point too, and the inscribed-ellipsoid solver sees the block structure.
fn snap<const D: usize>(mut a: Point<D>) -> Point<D> {
    let m = a.amax();
    for v in a.iter_mut() {
        if v.abs() <= 1e-12 * m {
            *v = 0.0;
        }
    }
    a
}

/// Step (a): the domain's faces plus one plane per obstacle not already excluded.
pub fn separating_planes<const D: usize>(
    domain: &HPolytope<D>,
    obstacles: &[Obstacle<D>],
    seeds: &[Point<D>],
    e: &Ellipsoid<D>,
) -> HPolytope<D> {
    let mut p = domain.clone();
    // C⁻ᵀ n for a u-space normal n: solve Cᵀ a = n (Cᵀ is upper-triangular).
    let back = |n: &Point<D>| -> Point<D> {
        let mut a = Point::<D>::zeros();
        for i in (0..D).rev() {
            let mut s = n[i];
            for j in (i + 1)..D {
                s -= e.c[(j, i)] * a[j];
            }
            a[i] = s / e.c[(i, i)];
        }
        a
    };
    let seeds_u: Vec<Point<D>> = seeds.iter().map(|s| e.to_unit(s)).collect();
    // Every seed strictly on the near side of the plane through the obstacle's nearest vertex.
    let seeds_below = |a: &Point<D>, o: &crate::geometry::VPolytope<D>| {
        let b = o.vertices.iter().map(|v| a.dot(v)).fold(f64::INFINITY, f64::min);
        seeds.iter().all(|s| a.dot(s) < b)
    };
    let mut order: Vec<(usize, f64, Point<D>, Vec<Point<D>>)> = obstacles
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let u: Vec<Point<D>> = o.hull.vertices.iter().map(|v| e.to_unit(v)).collect();
            let mn = min_norm_point(&u);
            (k, mn.distance, mn.point, u)
        })
        .collect();
    order.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
    for (k, dist, ustar, u) in order {
        // The closest point is a point of the obstacle: strictly inside the current polytope
        // it proves the obstacle still meets the region, without the exclusion LP.
        let xstar = e.from_unit(&ustar);
        let meets = p.a.iter().zip(&p.b).all(|(a, b)| a.dot(&xstar) < b - 1e-12);
        if !meets && obstacles[k].excluded_by(&p) {
            continue;
        }
        let o = &obstacles[k].hull;
        // Tangent plane of the ellipsoid's level set at the closest point x* = C u* + d.
        let mut plane = None;
        if dist > 1e-12 {
            let a = snap(back(&ustar));
            let b = a.dot(&e.from_unit(&ustar));
            if seeds.iter().all(|s| a.dot(s) <= b) {
                // Exactness: place the plane on the obstacle's nearest vertex if rounding put
                // any vertex on the near side.
                let bmin = o.vertices.iter().map(|v| a.dot(v)).fold(f64::INFINITY, f64::min);
                plane = Some((a, b.min(bmin)));
            }
        }
        let (a, b) = plane.unwrap_or_else(|| {
            // Restrictive plane: max-margin separation of obstacle and seed hulls (u-space).
            let diff: Vec<Point<D>> = u.iter().flat_map(|uv| seeds_u.iter().map(move |us| uv - us)).collect();
            let w = min_norm_point(&diff).point;
            let raw = back(&w);
            let snapped = snap(raw);
            let a = if seeds_below(&snapped, o) { snapped } else { raw };
            let b = o.vertices.iter().map(|v| a.dot(v)).fold(f64::INFINITY, f64::min);
            (a, b)
        });
        p.push(a, b);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn boxv(lo: [f64; 3], hi: [f64; 3]) -> Obstacle<3> {
        Obstacle::from_box(&Vector3::from(lo), &Vector3::from(hi))
    }

    #[test]
    fn two_boxes_corridor() {
        let domain = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(6.0, 5.0, 2.0));
        let obs = vec![boxv([2.0, 0.0, 0.0], [3.0, 2.0, 2.0]), boxv([2.0, 3.0, 0.0], [3.0, 5.0, 2.0])];
        let seed = Vector3::new(2.5, 2.5, 1.0);
        let r = iris(&domain, &obs, &[seed], &IrisOptions::default()).unwrap();
        assert!(r.polytope.contains(&seed, 0.0));
        // The corridor region must stay between the boxes: y within [2, 3] at x = 2.5.
        assert!(!r.polytope.contains(&Vector3::new(2.5, 1.9, 1.0), 1e-9));
        assert!(!r.polytope.contains(&Vector3::new(2.5, 3.1, 1.0), 1e-9));
        for o in &obs {
            assert!(r.polytope.a.iter().zip(&r.polytope.b).any(|(a, b)| o.hull.beyond(a, *b)));
        }
        assert!(r.ellipsoid.volume() > 0.1, "{}", r.ellipsoid.volume());
    }

    #[test]
    fn seed_on_domain_boundary_still_processes_every_obstacle() {
        let domain = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(4.0, 4.0, 2.0));
        let obs = vec![boxv([1.0, 1.0, 0.0], [2.0, 2.0, 2.0])];
        let seed = Vector3::new(0.5, 0.5, 0.0); // on the floor
        let r = iris(&domain, &obs, &[seed], &IrisOptions::default()).unwrap();
        assert!(r.polytope.contains(&seed, 1e-12));
        assert!(r.polytope.faces() > domain.faces(), "the obstacle must get a plane");
        assert!(r.polytope.a.iter().zip(&r.polytope.b).any(|(a, b)| obs[0].hull.beyond(a, *b)));
    }

    #[test]
    fn extra_seeds_are_kept_by_restrictive_planes() {
        let domain = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(6.0, 6.0, 2.0));
        let obs = vec![boxv([2.0, 2.5, 0.0], [3.0, 3.5, 2.0])];
        // Seeds on both sides of the obstacle's x-range, below it: the tangent plane from the
        // first seed's ball would cut the far seed.
        let seeds = [Vector3::new(1.0, 2.0, 1.0), Vector3::new(4.5, 2.0, 1.0), Vector3::new(2.5, 1.0, 1.0)];
        let r = iris(&domain, &obs, &seeds, &IrisOptions::default()).unwrap();
        for s in &seeds {
            assert!(r.polytope.contains(s, 1e-12), "{s:?}");
        }
        assert!(r.polytope.a.iter().zip(&r.polytope.b).any(|(a, b)| obs[0].hull.beyond(a, *b)));
    }

    #[test]
    fn bad_seeds_are_typed_errors() {
        let domain = HPolytope::<3>::from_box(&Vector3::new(0.0, 0.0, 0.0), &Vector3::new(4.0, 4.0, 2.0));
        let obs = vec![boxv([1.0, 1.0, 0.0], [2.0, 2.0, 2.0])];
        let o = IrisOptions::default();
        assert!(matches!(iris(&domain, &obs, &[], &o), Err(IrisError::NoSeed)));
        assert!(matches!(
            iris(&domain, &obs, &[Vector3::new(1.5, 1.5, 1.0)], &o),
            Err(IrisError::SeedInObstacle { obstacle: 0, seed: 0, .. })
        ));
        assert!(matches!(
            iris(&domain, &obs, &[Vector3::new(5.0, 1.0, 1.0)], &o),
            Err(IrisError::SeedOutsideDomain { seed: 0, .. })
        ));
        assert!(matches!(
            iris(&domain, &obs, &[Vector3::new(f64::NAN, 1.0, 1.0)], &o),
            Err(IrisError::NonFinite { .. })
        ));
        assert!(matches!(
            iris(&domain, &[Obstacle::from_vertices(vec![])], &[Vector3::new(0.5, 0.5, 0.5)], &o),
            Err(IrisError::EmptyObstacle(0))
        ));
        // Seeds whose hull crosses the obstacle.
        assert!(matches!(
            iris(&domain, &obs, &[Vector3::new(0.5, 1.5, 1.0), Vector3::new(3.5, 1.5, 1.0)], &o),
            Err(IrisError::SeedInObstacle { obstacle: 0, .. })
        ));
    }
}
