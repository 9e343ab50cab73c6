//! A 60 s, 4-agent free-space run at the default control rate (100 Hz), end to end through the
//! simulator: with a sink that drops everything (the engine alone) and with the in-memory
//! recorder the CLI uses. Real-time factor = 60 s / median time.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_sim::{MemorySink, NullSink, Scenario};

fn bench(c: &mut Criterion) {
    let mut sc =
        Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/free-space.toml")).unwrap();
    sc.duration = 60.0;
    let mut g = c.benchmark_group("free_space_60s");
    g.sample_size(20);
    g.bench_function("engine_null_sink", |b| b.iter(|| black_box(skein_sim::run(&sc, &mut NullSink, |_, _| {}))));
    g.bench_function("engine_memory_sink", |b| {
        b.iter(|| {
            let mut sink = MemorySink::default();
            let s = skein_sim::run(&sc, &mut sink, |_, _| {});
            black_box((s, sink.samples.len()))
        })
    });
    g.bench_function("engine_and_csv_text", |b| {
        b.iter(|| {
            let mut sink = MemorySink::default();
            let s = skein_sim::run(&sc, &mut sink, |_, _| {});
            black_box((s, skein_sim::output::trajectory_csv(&sink).len()))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
