//! IRIS on the peer-comparison scenes (scenarios/regions/, copies of ../shared/peers/drake_iris
//! scenes): one region per seed, and the MVIE of each final polytope alone.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::region::iris::IrisOptions;
use skein_core::region::mvie::{mvie, MvieSettings};
use skein_sim::region_scene::{read_scene, AnyScene};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("iris");
    g.sample_size(20);
    for name in ["box6_3d", "box50_3d", "box6_4d", "box50_4d"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/regions/{name}.json"));
        let scene = read_scene(&path).unwrap();
        let opts = IrisOptions::default();
        // One iteration = all seeds of the scene; per region = median / seeds.
        match &scene {
            AnyScene::D3(s) => {
                g.bench_function(format!("{name}_all_seeds"), |b| {
                    b.iter(|| {
                        (0..s.seeds.len()).map(|k| black_box(s.grow(k, &opts).unwrap().iterations)).sum::<usize>()
                    })
                });
                let polys: Vec<_> = (0..s.seeds.len()).map(|k| s.grow(k, &opts).unwrap().polytope).collect();
                g.bench_function(format!("{name}_mvie_final_polytopes"), |b| {
                    b.iter(|| {
                        polys
                            .iter()
                            .map(|p| black_box(mvie(p, None, &MvieSettings::default()).unwrap().newton_steps))
                            .sum::<usize>()
                    })
                });
            }
            AnyScene::D4(s) => {
                g.bench_function(format!("{name}_all_seeds"), |b| {
                    b.iter(|| {
                        (0..s.seeds.len()).map(|k| black_box(s.grow(k, &opts).unwrap().iterations)).sum::<usize>()
                    })
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
