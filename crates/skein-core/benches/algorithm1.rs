//! Algorithm 1 (distributed intersection of the agents' regions) on a 4-agent ring and a
//! 32-agent ring with chords, for the graph's diameter rounds; and one agent's IRIS region from
//! a sensed view (26-face field-of-view domain, a few obstacles).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use skein_core::geometry::HPolytope;
use skein_core::graph::CommGraph;
use skein_core::region::common::run_synchronous;
use skein_core::region::iris::iris;
use skein_core::region::local::{grow, RegionSpace, RegionSpec};
use skein_core::region::sensing::{inscribed_fov, sense, MovingObstacle};
use skein_core::region::Obstacle;

/// Each agent's region: bounds ∩ its field of view (centre on a circle around the seed) with
/// the planes IRIS puts against two boxes.
fn regions(n: usize) -> Vec<HPolytope<3>> {
    let bounds = HPolytope::<3>::from_box(&Vector3::new(-4.0, -4.0, 0.0), &Vector3::new(4.0, 4.0, 3.0));
    let obstacles = [
        Obstacle::from_box(&Vector3::new(0.8, -0.5, 0.0), &Vector3::new(1.4, 0.5, 3.0)),
        Obstacle::from_box(&Vector3::new(-1.6, 0.6, 0.0), &Vector3::new(-0.9, 1.5, 3.0)),
    ];
    let seed = Vector3::new(0.0, 0.0, 1.0);
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let c = Vector3::new(0.5 * a.cos(), 0.5 * a.sin(), 1.0);
            let domain = bounds.intersect(&inscribed_fov(&c, 2.5));
            iris(&domain, &obstacles, &[seed], &Default::default()).unwrap().polytope
        })
        .collect()
}

fn ring_with_chords(n: usize) -> (Vec<Vec<usize>>, u32) {
    let mut edges = Vec::new();
    for i in 0..n {
        edges.push((i, (i + 1) % n));
        if n > 8 && i % 4 == 0 {
            edges.push((i, (i + n / 2) % n));
        }
    }
    let mut nb = vec![Vec::new(); n];
    for &(i, j) in &edges {
        nb[i].push(j);
        nb[j].push(i);
    }
    let g =
        CommGraph::from_edges(n, &edges.iter().map(|&(i, j)| (i as u32 + 1, j as u32 + 1)).collect::<Vec<_>>(), &[1])
            .unwrap();
    (nb, g.diameter().unwrap() as u32)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("algorithm1");
    g.sample_size(20);
    for n in [4usize, 32] {
        let rs = regions(n);
        let (nb, d) = ring_with_chords(n);
        g.bench_function(format!("{n}_agents_{d}_rounds"), |b| {
            b.iter(|| black_box(run_synchronous(&rs, &nb, d)).len())
        });
    }
    g.finish();

    let spec = RegionSpec {
        space: RegionSpace::Space,
        bounds_min: Vector3::new(-4.0, -4.0, 0.0),
        bounds_max: Vector3::new(4.0, 4.0, 3.0),
        fov_radius: 2.5,
        iris: Default::default(),
        inflate: 0.1,
    };
    let world: Vec<MovingObstacle> =
        [([0.8, -0.5, 0.0], [1.4, 0.5, 3.0]), ([-1.6, 0.6, 0.0], [-0.9, 1.5, 3.0]), ([2.5, 2.0, 0.0], [3.5, 3.0, 2.0])]
            .iter()
            .map(|(lo, hi)| MovingObstacle {
                shape: Obstacle::from_box(&Vector3::from(*lo), &Vector3::from(*hi)),
                velocity: Vector3::zeros(),
            })
            .collect();
    let origin = Vector3::new(0.4, 0.4, 1.0);
    c.bench_function("sense_and_grow_one_agent", |b| {
        b.iter(|| {
            let view = sense(&world, &[], 0.0, &origin, 2.5, 0.0);
            black_box(grow(&spec, &view, &Vector3::new(0.0, 0.0, 1.0), None, &[]).unwrap())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
