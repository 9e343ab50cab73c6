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

/// A side × side grid of followers 0.6 m apart flying consensus behind a leader in free space.
pub fn grid_scenario(side: usize, duration: f64) -> Scenario {
    let spacing = 0.6;
    let c = (side as f64 - 1.0) / 2.0;
    let id = |r: usize, q: usize| r * side + q + 1;
    let mut agents = String::new();
    let mut offsets = Vec::new();
    let mut edges = Vec::new();
    for r in 0..side {
        for q in 0..side {
            let (x, y) = ((q as f64 - c) * spacing, (r as f64 - c) * spacing);
            agents.push_str(&format!("[[agents]]\nid = {}\nposition = [{x}, {y}, 1.0]\n", id(r, q)));
            offsets.push(format!("[{x}, {y}, 0.0]"));
            for (dr, dq) in [(0, 1), (1, 0), (1, 1), (1, -1)] {
                let (r2, q2) = (r as i64 + dr, q as i64 + dq);
                if r2 >= 0 && q2 >= 0 && (r2 as usize) < side && (q2 as usize) < side {
                    edges.push(format!("[{}, {}]", id(r, q), id(r2 as usize, q2 as usize)));
                }
            }
        }
    }
    let n = side * side;
    let links: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
    let text = format!(
        r#"name = "grid{n}"
[vehicle]
radius = 0.1
v_max = 2.0
a_max = 3.0
j_max = 5.0
field_of_view = 3.0
[leader]
start = [0.0, 0.0, 1.0]
v_max = 1.0
a_max = 2.0
j_max = 4.0
{agents}
[graph]
edges = [{}]
leader_links = [{}]
[[formations]]
name = "grid"
priority = 1
offsets = [{}]
[targets]
points = [[6.0, 0.0, 1.0]]
reach_radius = 0.15
[control]
epsilon = 0.1
mu = 2.0
formation = "grid"
[timing]
control_rate = 100.0
planner_rate = 4.0
prediction_rate = 2.0
dt1 = 0.05
dt2 = 0.2
dt3 = 2.0
[simulation]
dt = 0.01
duration = {duration}
seed = 1
record_rate = 10.0
"#,
        edges.join(", "),
        links.join(", "),
        offsets.join(", ")
    );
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
