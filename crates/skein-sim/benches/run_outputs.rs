//! What a run folder's outputs cost (issue 19: the pictures and replay.html add at most 0.5 s
//! to the paper run): the six pictures (PNG and SVG) of the paper run from its recorded
//! samples, and, side by side in one run, the paper run written to a folder without and with
//! run.mcap (`--mcap`), so that their ratio is what the recording adds.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_sim::folder::OwnedFolder;
use skein_sim::output::RunWriter;
use skein_sim::{MemorySink, Scenario};

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let sc = Scenario::from_file(&path).unwrap();
    let mut sink = MemorySink::default();
    skein_sim::run(&sc, &mut sink, |_, _| {});
    let dir = std::env::temp_dir().join(format!("skein-bench-outputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("run_outputs");
    g.sample_size(10);
    g.bench_function("paper_pictures", |b| {
        b.iter(|| skein_sim::plot::write_plots(&dir, &sc, &sink.samples, &sink.events).unwrap())
    });
    for mcap in [false, true] {
        let name = if mcap { "paper_run_folder_with_mcap" } else { "paper_run_folder" };
        let out = dir.join(name);
        g.bench_function(name, |b| {
            b.iter(|| {
                let folder = OwnedFolder::create(&out, "run").unwrap();
                let mut w = RunWriter::new(&folder).unwrap();
                #[cfg(feature = "mcap")]
                if mcap {
                    w.record_mcap(&folder, &sc).unwrap();
                }
                let summary = skein_sim::run(&sc, &mut w, |_, _| {});
                w.finish(&folder, &text, &sc, &summary, &[]).unwrap();
                folder.commit().unwrap();
                black_box(summary.sim_time)
            })
        });
        if mcap && cfg!(not(feature = "mcap")) {
            eprintln!("(built without the mcap feature: both rows are the same run)");
        }
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
