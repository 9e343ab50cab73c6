//! One epoch (one planner cycle, 0.25 s: 50 control steps) of the scale study's scaled forest
//! (issue 21: the `large` family's forest case, world lengths × √(N/16), 3 m field of view,
//! grid + line + column templates, 8-neighbour graph) at N = 16, 64 and 256 followers: every
//! agent's step (regions, Algorithm 1, agreement, planners), the world's checks and the
//! network, with a null sink. Each iteration is the next epoch of one run started 0.5 s before
//! the first (the team is goal seeking among the pillars by then), so the numbers are those of
//! a run in progress. Per-agent cost = median / N.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use skein_sim::batch::{generate_sized, Family, Method};
use skein_sim::{NullSink, Scenario, Simulation};

fn forest(n: usize) -> Scenario {
    let family = if n <= 16 { Family::Forest } else { Family::Large };
    let case = generate_sized(family, 2026, 0, Method::Framework, n.max(16), Some(n));
    // Long enough that the benchmark never reaches the end.
    let text = case.toml.lines().map(|l| if l.starts_with("duration =") { "duration = 600" } else { l });
    let text: String = text.map(|l| format!("{l}\n")).collect();
    Scenario::from_toml_str(&text, Path::new("forest.toml")).expect("the generated case is valid")
}

fn epochs(c: &mut Criterion) {
    let mut g = c.benchmark_group("forest_epoch");
    g.sample_size(10).warm_up_time(Duration::from_millis(1)).measurement_time(Duration::from_secs(5));
    for n in [16usize, 64, 256] {
        let sc = forest(n);
        let steps = (sc.timing.control_rate / sc.timing.planner_rate).round() as usize;
        let mut sim = Simulation::new(&sc, &mut NullSink);
        // Half a second into the run.
        for _ in 0..2 * steps {
            sim.step(&mut NullSink);
        }
        g.bench_function(format!("n{n}"), |b| {
            b.iter_custom(|iters| {
                let start = Instant::now();
                for _ in 0..iters {
                    for _ in 0..steps {
                        sim.step(&mut NullSink);
                    }
                }
                black_box(start.elapsed())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, epochs);
criterion_main!(benches);
