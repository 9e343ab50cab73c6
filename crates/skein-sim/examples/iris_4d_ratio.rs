//! The 4-D/3-D IRIS cost ratio on the shared scenes, measured interleaved: each round grows
//! every seed's region of box6_3d, box6_4d, box50_3d and box50_4d in turn, so machine noise
//! hits all four alike (separate processes on 2 shared cores drift by 2× between scenes).
//!
//!     cargo run --release -p skein-sim --example iris_4d_ratio [ROUNDS]

use std::path::Path;
use std::time::Instant;

use skein_core::region::iris::IrisOptions;
use skein_sim::region_scene::{read_scene, AnyScene};

/// Wall time of growing every seed's region once, per region (ms).
fn per_region_ms(scene: &AnyScene, o: &IrisOptions) -> f64 {
    let t0 = Instant::now();
    let n = match scene {
        AnyScene::D3(s) => (0..s.seeds.len()).filter(|&k| s.grow(k, o).is_ok()).count(),
        AnyScene::D4(s) => (0..s.seeds.len()).filter(|&k| s.grow(k, o).is_ok()).count(),
    };
    t0.elapsed().as_secs_f64() * 1e3 / n.max(1) as f64
}

fn main() {
    let rounds: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let names = ["box6_3d", "box6_4d", "box50_3d", "box50_4d"];
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/regions");
    let scenes: Vec<AnyScene> =
        names.iter().map(|n| read_scene(&dir.join(format!("{n}.json"))).expect("shared scene")).collect();
    let o = IrisOptions::default();
    let mut times = vec![Vec::with_capacity(rounds); names.len()];
    for _ in 0..rounds {
        for (i, s) in scenes.iter().enumerate() {
            times[i].push(per_region_ms(s, &o));
        }
    }
    let med: Vec<f64> = times
        .iter_mut()
        .map(|t| {
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        })
        .collect();
    for (n, m) in names.iter().zip(&med) {
        println!("{n:10} {m:.4} ms/region (median of {rounds})");
    }
    println!("4-D / 3-D: box6 {:.2}x  box50 {:.2}x", med[1] / med[0], med[3] / med[2]);
}
