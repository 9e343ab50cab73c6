//! The point of a convex hull closest to the origin (Wolfe's algorithm, 1976).
//!
//! IRIS's separating-hyperplane step maps the ellipsoid to the unit ball, so "the point of the
//! obstacle closest to the ellipsoid" becomes the min-norm point of the mapped vertices' hull.
//! Wolfe's method keeps a corral of at most D + 1 affinely independent points, alternates a
//! major step (add the point most opposed to the current iterate) and minor steps (the affine
//! min-norm point of the corral, clipped back into its convex hull), and stops when no point
//! improves by more than a relative tolerance.

use nalgebra::{DMatrix, DVector};

use super::Point;

/// Result: the min-norm point and its distance from the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinNorm<const D: usize> {
    /// The point of conv(points) closest to the origin.
    pub point: Point<D>,
    /// Its norm.
    pub distance: f64,
}

/// Min-norm point of conv(`points`). `points` must be non-empty.
pub fn min_norm_point<const D: usize>(points: &[Point<D>]) -> MinNorm<D> {
    assert!(!points.is_empty(), "min_norm_point of an empty set");
    let scale = points.iter().map(|p| p.norm_squared()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let tol = 1e-12 * scale;
    let first =
        (0..points.len()).min_by(|&i, &j| points[i].norm_squared().total_cmp(&points[j].norm_squared())).unwrap();
    let mut corral: Vec<usize> = vec![first];
    let mut lambda: Vec<f64> = vec![1.0];
    let mut x = points[first];
    for _major in 0..(50 * (D + 1) + points.len()) {
        // Major step: the point most opposed to x.
        let (j, xp) = points.iter().enumerate().map(|(k, p)| (k, x.dot(p))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        if x.norm_squared() - xp <= tol || corral.contains(&j) {
            break;
        }
        if corral.len() == D + 1 {
            // Cannot happen in exact arithmetic (x would be 0); numerically, stop here.
            break;
        }
        corral.push(j);
        lambda.push(0.0);
        // Minor steps.
        for _minor in 0..(D + 2) {
            let Some(alpha) = affine_min_norm(points, &corral) else {
                // Affinely dependent corral: drop the newest point and stop.
                corral.pop();
                lambda.pop();
                break;
            };
            if alpha.iter().all(|&a| a > 1e-14) {
                lambda = alpha;
                break;
            }
            // Move from λ towards α until a weight hits zero.
            let mut theta = 1.0f64;
            for (l, a) in lambda.iter().zip(&alpha) {
                if *a <= 1e-14 && l - a > 0.0 {
                    theta = theta.min(l / (l - a));
                }
            }
            for (l, a) in lambda.iter_mut().zip(&alpha) {
                *l = (1.0 - theta) * *l + theta * a;
            }
            let mut k = 0;
            while k < corral.len() {
                if lambda[k] <= 1e-14 {
                    corral.swap_remove(k);
                    lambda.swap_remove(k);
                } else {
                    k += 1;
                }
            }
            let s: f64 = lambda.iter().sum();
            lambda.iter_mut().for_each(|l| *l /= s);
        }
        x = corral.iter().zip(&lambda).fold(Point::<D>::zeros(), |acc, (&i, &l)| acc + points[i] * l);
    }
    MinNorm { point: x, distance: x.norm() }
}

/// Weights α (Σα = 1) of the min-norm point of the affine hull of the corral.
fn affine_min_norm<const D: usize>(points: &[Point<D>], corral: &[usize]) -> Option<Vec<f64>> {
    let k = corral.len();
    let mut m = DMatrix::<f64>::zeros(k + 1, k + 1);
    for (r, &i) in corral.iter().enumerate() {
        for (c, &j) in corral.iter().enumerate() {
            m[(r, c)] = points[i].dot(&points[j]);
        }
        m[(r, k)] = 1.0;
        m[(k, r)] = 1.0;
    }
    let mut rhs = DVector::<f64>::zeros(k + 1);
    rhs[k] = 1.0;
    let ok = |sol: &DVector<f64>| {
        let resid = (&m * sol - &rhs).norm();
        resid.is_finite() && resid <= 1e-9 && sol.iter().all(|v| v.is_finite())
    };
    if let Some(sol) = m.clone().lu().solve(&rhs).filter(|s| ok(s)) {
        return Some(sol.iter().take(k).copied().collect());
    }
    // Affinely dependent corral (coplanar or repeated points, common in Minkowski differences):
    // the min-norm point of the affine hull is still unique; the least-squares solution gives
    // one set of weights for it, and the minor steps carry on from there.
    let scale = m.amax().max(1.0);
    let sol = m.clone().svd(true, true).solve(&rhs, 1e-12 * scale).ok()?;
    ok(&sol).then(|| sol.iter().take(k).copied().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn closest_point_of_a_box() {
        // Box [1,2]×[−1,1]×[−1,1]: closest point (1,0,0).
        let lo = Vector3::new(1.0, -1.0, -1.0);
        let hi = Vector3::new(2.0, 1.0, 1.0);
        let v = super::super::VPolytope::from_box(&lo, &hi);
        let r = min_norm_point(&v.vertices);
        assert!((r.point - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{:?}", r.point);
        // Box [1,2]×[1,2]×[−1,1]: closest point (1,1,0).
        let v = super::super::VPolytope::from_box(&Vector3::new(1.0, 1.0, -1.0), &Vector3::new(2.0, 2.0, 1.0));
        let r = min_norm_point(&v.vertices);
        assert!((r.point - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12, "{:?}", r.point);
    }

    #[test]
    fn origin_inside_gives_zero() {
        let v = super::super::VPolytope::from_box(&Vector3::new(-1.0, -1.0, -1.0), &Vector3::new(1.0, 2.0, 1.0));
        assert!(min_norm_point(&v.vertices).distance < 1e-9);
    }

    /// Repeated and coplanar points (Minkowski differences of Bézier control points of agents
    /// at rest look like this): affinely dependent corrals must not end the search early.
    #[test]
    fn repeated_and_coplanar_points_still_give_the_min_norm_point() {
        let mut pts = Vec::new();
        for k in 0..4 {
            for _ in 0..4 {
                pts.push(Vector3::new(0.22, -0.3 + 0.2 * k as f64, 0.0));
                pts.push(Vector3::new(0.25, 0.1 * k as f64 - 0.1, 0.0));
            }
        }
        let r = min_norm_point(&pts);
        assert!((r.point - Vector3::new(0.22, 0.0, 0.0)).norm() < 1e-12, "{:?}", r.point);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 500, ..Default::default() })]
        /// Optimality: for the returned x, every point p satisfies x·p ≥ ‖x‖² (x is the
        /// projection of the origin), and x lies in the hull (it is built as a convex combination).
        #[test]
        fn optimality_condition(c in proptest::collection::vec(-3.0f64..3.0, 3..=48)) {
            let pts: Vec<Point<3>> = c.chunks(3).filter(|w| w.len() == 3).map(|w| Vector3::new(w[0] + 4.0, w[1], w[2])).collect();
            let r = min_norm_point(&pts);
            let x2 = r.point.norm_squared();
            for p in &pts {
                proptest::prop_assert!(r.point.dot(p) >= x2 - 1e-9 * (1.0 + x2), "{} < {}", r.point.dot(p), x2);
            }
            proptest::prop_assert!(r.distance <= pts.iter().map(|p| p.norm()).fold(f64::INFINITY, f64::min) + 1e-12);
        }
    }
}
