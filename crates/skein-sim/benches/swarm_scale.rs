//! Large teams in free space (issue 21): the world's continuous-time pair check for 256
//! followers in a 16 × 16 grid, with the broad phase and all pairs side by side, and whole
//! consensus runs of 64 and 256 followers (grid formation, 8-neighbour graph, 3 s simulated,
//! null sink: the engine alone), the 256 also with its agents stepped on one thread.
//! Real-time factor = 3 s / median.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::dynamics::{Limits, State, Vec3};
use skein_sim::metrics::Metrics;
use skein_sim::{NullSink, Scenario};

/// The scale study's free-space family: `n` followers on a grid (skein_sim::batch).
fn grid_scenario(side: usize, duration: f64) -> Scenario {
    let text = skein_sim::batch::free_space_grid(side * side, duration);
    Scenario::from_toml_str(&text, Path::new("grid.toml")).expect("the grid scenario is valid")
}

fn pairs(c: &mut Criterion) {
    let side = 16;
    let states: Vec<State> = (0..side * side)
        .map(|k| {
            let p = Vec3::new((k % side) as f64 * 0.6, (k / side) as f64 * 0.6, 1.0);
            State { p, v: Vec3::new(1.0, 0.02 * (k % 7) as f64, 0.0), a: Vec3::zeros() }
        })
        .collect();
    let jerks: Vec<Vec3> = (0..side * side).map(|k| Vec3::new(0.0, 0.1 * (k % 5) as f64 - 0.2, 0.0)).collect();
    let limits = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
    // Warmed up by one step, as in a run: every follower's closest approach is known.
    let mut warm = Metrics::new(states.len(), limits, 0.1);
    warm.observe(0.0, 0.01, &states, &jerks, &mut NullSink);
    let mut g = c.benchmark_group("pair_check_256");
    g.bench_function("broad_phase", |b| {
        let mut m = warm.clone();
        b.iter(|| m.observe(0.01, 0.01, black_box(&states), &jerks, &mut NullSink))
    });
    g.bench_function("all_pairs", |b| {
        let mut m = warm.clone();
        b.iter(|| m.observe_exhaustive(0.01, 0.01, black_box(&states), &jerks, &mut NullSink))
    });
    g.finish();
}

fn runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("free_space_swarm_3s");
    g.sample_size(10);
    for side in [8, 16] {
        let sc = grid_scenario(side, 3.0);
        g.bench_function(format!("n{}", side * side), |b| {
            b.iter(|| black_box(skein_sim::run(&sc, &mut NullSink, |_, _| {})))
        });
    }
    // The same 256-agent run with the agents stepped on one thread (the parallel step's share).
    let sc = grid_scenario(16, 3.0);
    g.bench_function("n256_agents_sequential", |b| {
        b.iter(|| {
            let (mut fleet, events) = skein_sim::fleet::LocalFleet::new(&sc, skein_sim::world::PerfectLinks);
            fleet.set_parallel(false);
            let mut sim = skein_sim::Simulation::with_fleet(&sc, fleet, events, &mut NullSink);
            while !sim.is_done() {
                sim.step(&mut NullSink);
            }
            black_box(sim.finish(&mut NullSink))
        })
    });
    g.finish();
}

criterion_group!(benches, pairs, runs);
criterion_main!(benches);
