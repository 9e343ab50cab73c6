//! IRIS on thousands of random scenes: the region never overlaps an obstacle (exact LP: the
//! largest ball inside region ∩ obstacle has radius ≤ 1e-9), always contains every seed, and
//! the ellipsoid lies inside the region. 3-D boxes, 4-D static prisms and 4-D moving boxes.

use nalgebra::{SVector, Vector3, Vector4};
use proptest::prelude::*;
use skein_core::geometry::HPolytope;
use skein_core::region::iris::{iris, IrisError, IrisOptions, Region};
use skein_core::region::{domain_4d, sweep, Obstacle};

fn check<const D: usize>(
    r: &Region<D>,
    obstacles: &[Obstacle<D>],
    seeds: &[SVector<f64, D>],
) -> Result<(), TestCaseError> {
    for s in seeds {
        prop_assert!(r.polytope.contains(s, 1e-12), "seed {:?} outside (violation {:e})", s, r.polytope.violation(s));
    }
    for (k, o) in obstacles.iter().enumerate() {
        let f = o.faces.as_ref().expect("boxes have faces");
        let overlap = r.polytope.intersect(f).chebyshev_center().map_or(0.0, |(_, rad)| rad.max(0.0));
        prop_assert!(overlap <= 1e-9, "obstacle {} overlaps by {:e}", k, overlap);
    }
    for (a, b) in r.polytope.a.iter().zip(&r.polytope.b) {
        prop_assert!(r.ellipsoid.support(a) <= b + 1e-9);
    }
    Ok(())
}

fn boxes(raw: &[(f64, f64, f64, f64, f64, f64)]) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    raw.iter()
        .map(|&(x, y, z, w, h, d)| (Vector3::new(x, y, z), Vector3::new(x + 0.05 + w, y + 0.05 + h, z + 0.05 + d)))
        .collect()
}

fn seed_is_free(s: &Vector3<f64>, bx: &[(Vector3<f64>, Vector3<f64>)]) -> bool {
    bx.iter().all(|(lo, hi)| (0..3).any(|k| s[k] < lo[k] - 0.02 || s[k] > hi[k] + 0.02))
}

/// The 4-D scene of the moving-box property: the boxes of `raw` swept at `vel` over τ = 2 s in
/// the 6 × 5 × 2 m domain, and the seed point at t = 0 and t = 0.1 s.
fn moving_scene(
    raw: &[(f64, f64, f64, f64, f64, f64)],
    vel: &[(f64, f64)],
    s: [f64; 3],
) -> (HPolytope<4>, Vec<Obstacle<4>>, [Vector4<f64>; 2]) {
    let tau = 2.0;
    let domain = domain_4d(&Vector3::zeros(), &Vector3::new(6.0, 5.0, 2.0), tau);
    let obs = boxes(raw)
        .iter()
        .zip(vel)
        .map(|((lo, hi), &(vx, vy))| sweep(&Obstacle::from_box(lo, hi), &Vector3::new(vx, vy, 0.0), tau))
        .collect();
    (domain, obs, [Vector4::new(s[0], s[1], s[2], 0.0), Vector4::new(s[0], s[1], s[2], 0.1)])
}

fn raw_boxes() -> impl Strategy<Value = Vec<(f64, f64, f64, f64, f64, f64)>> {
    proptest::collection::vec((0.0..5.5f64, 0.0..4.5f64, 0.0..1.5f64, 0.0..1.2f64, 0.0..1.2f64, 0.0..1.0f64), 1..30)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]
    #[test]
    fn random_3d_scenes(raw in raw_boxes(), sx in 0.0..6.0f64, sy in 0.0..5.0f64, sz in 0.0..2.0f64) {
        let bx = boxes(&raw);
        let seed = Vector3::new(sx, sy, sz);
        prop_assume!(seed_is_free(&seed, &bx));
        let domain = HPolytope::<3>::from_box(&Vector3::zeros(), &Vector3::new(6.0, 5.0, 2.0));
        let obs: Vec<Obstacle<3>> = bx.iter().map(|(lo, hi)| Obstacle::from_box(lo, hi)).collect();
        let r = iris(&domain, &obs, &[seed], &IrisOptions::default()).unwrap();
        check(&r, &obs, &[seed])?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    /// Moving boxes in 4-D, with a second required seed (the seed point at the horizon's end).
    #[test]
    fn random_4d_moving_scenes(raw in raw_boxes(), vel in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 30),
                               sx in 0.0..6.0f64, sy in 0.0..5.0f64, sz in 0.0..2.0f64) {
        prop_assume!(seed_is_free(&Vector3::new(sx, sy, sz), &boxes(&raw)));
        let (domain, obs, seeds) = moving_scene(&raw, &vel, [sx, sy, sz]);
        match iris(&domain, &obs, &seeds, &IrisOptions::default()) {
            Ok(r) => check(&r, &obs, &seeds)?,
            // A box may sweep over the seed's point within the first 0.1 s.
            Err(IrisError::SeedInObstacle { .. }) => {}
            Err(e) => prop_assert!(false, "{}", e),
        }
    }
}

/// Regression (CI, stop 26): proptest found a 4-D scene in which the inscribed-ellipsoid step
/// reported an empty interior: two identical corner boxes, one moving box, and a static box
/// that leaves the domain, with the seed 0.42 m from it.
#[test]
fn regression_4d_scene_with_a_box_leaving_the_domain_had_an_empty_interior() {
    let raw = [
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (4.1470489220099465, 3.4865958414605895, 0.0, 0.0, 0.0, 0.0),
        (
            3.702011320253146,
            0.49615941711893297,
            0.27349123332338193,
            0.4208006079800216,
            0.7243903023810777,
            0.5458735815168826,
        ),
        (5.353140857245989, 1.566418320011732, 0.0, 0.771440469996956, 0.0, 0.0),
    ];
    let vel = [(0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.8877677880759436, -0.8896941285068651), (0.0, 0.0)];
    let (sx, sy, sz) = (5.950388432839735, 2.0877100991914697, 0.7228533063906902);
    let (domain, obs, seeds) = moving_scene(&raw, &vel, [sx, sy, sz]);
    let r = iris(&domain, &obs, &seeds, &IrisOptions::default()).expect("a region");
    check(&r, &obs, &seeds).unwrap();
}
