//! Probe: time and Newton steps of the MVIE on the final polytopes of the region scenes.
use std::path::Path;
use std::time::Instant;

use skein_core::region::iris::IrisOptions;
use skein_core::region::mvie::{mvie, MvieSettings};
use skein_sim::region_scene::{read_scene, AnyScene};

fn main() {
    for name in ["box6_3d", "box50_3d", "box6_4d", "box50_4d"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/regions/{name}.json"));
        match read_scene(&path).unwrap() {
            AnyScene::D3(s) => {
                for k in 0..s.seeds.len() {
                    let r = s.grow(k, &IrisOptions::default()).unwrap();
                    let t0 = Instant::now();
                    let n = 50;
                    let mut steps = 0;
                    for _ in 0..n {
                        steps = mvie(&r.polytope, None, &MvieSettings::default()).unwrap().newton_steps;
                    }
                    let t1 = Instant::now();
                    let mut steps_w = 0;
                    for _ in 0..n {
                        steps_w = mvie(&r.polytope, Some(&r.ellipsoid), &MvieSettings::default()).unwrap().newton_steps;
                    }
                    println!("{name} seed {k}: faces {} cold {:.1} us ({steps} steps) warm {:.1} us ({steps_w} steps); iris {} its",
                        r.polytope.faces(), (t1 - t0).as_secs_f64() / n as f64 * 1e6, t1.elapsed().as_secs_f64() / n as f64 * 1e6, r.iterations);
                }
            }
            AnyScene::D4(s) => {
                for k in 0..s.seeds.len() {
                    let r = s.grow(k, &IrisOptions::default()).unwrap();
                    let t0 = Instant::now();
                    let n = 50;
                    let mut steps = 0;
                    for _ in 0..n {
                        steps = mvie(&r.polytope, None, &MvieSettings::default()).unwrap().newton_steps;
                    }
                    println!(
                        "{name} seed {k}: faces {} cold {:.1} us ({steps} steps)",
                        r.polytope.faces(),
                        t0.elapsed().as_secs_f64() / n as f64 * 1e6
                    );
                }
            }
        }
    }
}
