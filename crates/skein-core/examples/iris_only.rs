//! IRIS alone, without agents or the simulator: an obstacle-free region in a room with pillars,
//! in 3-D and in 4-D position-time (a pillar moving at 0.5 m/s over a 2 s horizon).
//!
//! `cargo run --release -p skein-core --example iris_only`

use skein_core::geometry::HPolytope;
use skein_core::region::iris::{iris, IrisOptions};
use skein_core::region::{sweep, Obstacle};
use skein_core::Vec3;

fn main() {
    let room = HPolytope::<3>::from_box(&Vec3::zeros(), &Vec3::new(6.0, 5.0, 2.5));
    let pillars: Vec<Obstacle<3>> = [(1.5, 1.5), (3.0, 3.5), (4.5, 1.0), (2.0, 4.0)]
        .iter()
        .map(|&(x, y)| Obstacle::from_box(&Vec3::new(x - 0.2, y - 0.2, 0.0), &Vec3::new(x + 0.2, y + 0.2, 2.5)))
        .collect();
    let seed = Vec3::new(2.5, 2.0, 1.0);
    let r = iris(&room, &pillars, &[seed], &IrisOptions::default()).expect("a region");
    println!(
        "3-D: {} faces, inscribed ellipsoid {:.3} m³, {} iterations; seed inside: {}",
        r.polytope.faces(),
        r.ellipsoid.volume(),
        r.iterations,
        r.polytope.contains(&seed, 0.0)
    );
    for (k, o) in pillars.iter().enumerate() {
        let centre = o.hull.vertices.iter().sum::<Vec3>() / o.hull.vertices.len() as f64;
        println!("  pillar {k} centre inside the region: {}", r.polytope.contains(&centre, 0.0));
    }

    // Position-time: the same room over [0, 2] s, the first pillar moving +x at 0.5 m/s.
    let tau = 2.0;
    let lo = nalgebra::Vector4::new(0.0, 0.0, 0.0, 0.0);
    let hi = nalgebra::Vector4::new(6.0, 5.0, 2.5, tau);
    let room4 = HPolytope::<4>::from_box(&lo, &hi);
    let moving: Vec<Obstacle<4>> = pillars
        .iter()
        .enumerate()
        .map(|(k, o)| sweep(o, &Vec3::new(if k == 0 { 0.5 } else { 0.0 }, 0.0, 0.0), tau))
        .collect();
    let seed4 = nalgebra::Vector4::new(seed.x, seed.y, seed.z, 0.0);
    let r4 = iris(&room4, &moving, &[seed4], &IrisOptions::default()).expect("a 4-D region");
    println!(
        "4-D: {} faces, inscribed ellipsoid {:.3} m³·s, {} iterations",
        r4.polytope.faces(),
        r4.ellipsoid.volume(),
        r4.iterations
    );
}
