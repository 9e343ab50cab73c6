//! The receding-horizon cycle on the paper's scenario: one epoch (0.25 s, 50 control steps,
//! all 4 agents: sensing, IRIS, Algorithm 1, leader-MPC candidates, agreement, commit and the
//! consensus law or the switching planner), in consensus flight (from t = 1 s) and while
//! switching square → line (from t = 3 s). Per agent per cycle = median / 4.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use skein_sim::{NullSink, Scenario, Simulation};

fn at(sc: &Scenario, t: f64) -> Simulation {
    let mut sink = NullSink;
    let mut sim = Simulation::new(sc, &mut sink);
    while sim.time() < t - 1e-9 {
        sim.step(&mut sink);
    }
    sim
}

fn bench(c: &mut Criterion) {
    let sc = Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")).unwrap();
    let steps = (1.0 / sc.timing.planner_rate / sc.control_period()).round() as usize;
    let mut g = c.benchmark_group("cycle_paper");
    g.sample_size(10);
    for (name, t) in [("epoch_consensus_4_agents", 1.0), ("epoch_switching_4_agents", 3.0)] {
        g.bench_function(name, |b| {
            b.iter_batched(
                || at(&sc, t),
                |mut sim| {
                    let mut sink = NullSink;
                    for _ in 0..steps {
                        sim.step(&mut sink);
                    }
                    black_box(sim.time())
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
