//! The global route (planner::route) on maps of 10, 100 and 1,000 random box footprints:
//! building the grid (blocking + brushfire) and planning across it, separately. The world grows
//! with the obstacle count so the density stays that of a forest (10 boxes in 12 m × 8 m).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::planner::route::{Footprint, RouteGrid, RouteOutcome, RouteSettings};

/// A deterministic pseudo-random sequence in [0, 1) (no dev-dependency needed).
fn lcg(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn map(count: usize) -> ([f64; 2], Vec<Footprint>) {
    let scale = (count as f64 / 10.0).sqrt();
    let size = [12.0 * scale, 8.0 * scale];
    let mut st = 7u64;
    let mut boxes = Vec::with_capacity(count);
    while boxes.len() < count {
        let c = [2.5 + lcg(&mut st) * (size[0] - 5.0), 0.5 + lcg(&mut st) * (size[1] - 1.0)];
        let h = [0.15 + 0.25 * lcg(&mut st), 0.15 + 0.25 * lcg(&mut st)];
        boxes.push(Footprint {
            points: vec![
                [c[0] - h[0], c[1] - h[1]],
                [c[0] + h[0], c[1] - h[1]],
                [c[0] + h[0], c[1] + h[1]],
                [c[0] - h[0], c[1] + h[1]],
            ],
        });
    }
    (size, boxes)
}

fn bench(c: &mut Criterion) {
    let s = RouteSettings { preferred_half_width: 0.6, ..Default::default() };
    for count in [10usize, 100, 1000] {
        let (size, boxes) = map(count);
        c.bench_function(&format!("route_grid_build_{count}"), |b| {
            b.iter(|| black_box(RouteGrid::build([0.0, 0.0], size, black_box(&boxes), &s)))
        });
        let g = RouteGrid::build([0.0, 0.0], size, &boxes, &s);
        let (start, goal) = ([1.0, size[1] / 2.0], [size[0] - 1.0, size[1] / 2.0]);
        assert!(matches!(g.plan(start, goal, &s), RouteOutcome::Found(_)), "{count} boxes: no route");
        c.bench_function(&format!("route_plan_{count}"), |b| b.iter(|| black_box(g.plan(start, goal, &s))));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
