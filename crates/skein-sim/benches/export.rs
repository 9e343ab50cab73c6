//! `skein export crazyswarm2` (issue 20: the paper run in under 1 s): fitting every follower of
//! the paper run's folder with 7th-order pieces and checking the limits and separation densely.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_sim::export::{export, ExportSettings};
use skein_sim::folder::OwnedFolder;
use skein_sim::output::RunWriter;
use skein_sim::Scenario;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let sc = Scenario::from_file(&path).unwrap();
    let run = std::env::temp_dir().join(format!("skein-bench-export-{}", std::process::id()));
    let folder = OwnedFolder::create(&run, "run").unwrap();
    let mut w = RunWriter::new(&folder).unwrap();
    let summary = skein_sim::run(&sc, &mut w, |_, _| {});
    w.finish(&folder, &text, &sc, &summary, &[]).unwrap();
    folder.commit().unwrap();
    let mut g = c.benchmark_group("export");
    g.sample_size(10);
    g.bench_function("crazyswarm2_paper", |b| {
        b.iter(|| black_box(export(&run, &ExportSettings::default()).unwrap().vehicles.len()))
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&run);
}

criterion_group!(benches, bench);
criterion_main!(benches);
