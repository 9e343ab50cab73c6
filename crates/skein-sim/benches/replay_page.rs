//! Writing `replay.html` (issue 19: at most 0.5 s added to the paper run; a 64-agent minute
//! under 20 MB): the page of the paper run (4 followers, 30 s at 50 Hz) from its recorded
//! samples and events, and the page's size printed once.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_sim::{MemorySink, Scenario};

fn bench(c: &mut Criterion) {
    let sc = Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")).unwrap();
    let mut sink = MemorySink::default();
    skein_sim::run(&sc, &mut sink, |_, _| {});
    let page = skein_sim::replay::page(&sc, &sink.samples, &sink.events);
    println!("paper: {} samples, {} events, page {} bytes", sink.samples.len(), sink.events.len(), page.len());
    let mut g = c.benchmark_group("replay_page");
    g.sample_size(20);
    g.bench_function("paper", |b| {
        b.iter(|| black_box(skein_sim::replay::page(&sc, &sink.samples, &sink.events).len()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
