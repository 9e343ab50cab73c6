use skein_core::region::iris::IrisOptions;
use skein_sim::region_scene::{read_scene, AnyScene};
use std::time::Instant;
fn main() {
    for name in ["box6_3d", "box50_3d", "box6_4d", "box50_4d"] {
        let scene = read_scene(std::path::Path::new(&format!("scenarios/regions/{name}.json"))).unwrap();
        let mut res = vec![vec![]; 3];
        for rep in 0..60 {
            for (vi, wt) in [1.0, 100.0, 1000.0].iter().enumerate() {
                let mut o = IrisOptions::default();
                o.mvie.warm_t = *wt;
                let t0 = Instant::now();
                match &scene {
                    AnyScene::D3(s) => {
                        for k in 0..s.seeds.len() {
                            s.grow(k, &o).unwrap();
                        }
                    }
                    AnyScene::D4(s) => {
                        for k in 0..s.seeds.len() {
                            s.grow(k, &o).unwrap();
                        }
                    }
                }
                if rep > 0 {
                    res[vi].push(t0.elapsed().as_secs_f64() * 1e3 / 5.0);
                }
            }
        }
        for r in res.iter_mut() {
            r.sort_by(|a, b| a.total_cmp(b));
        }
        println!(
            "{name}: median ms/region warm_t 1: {:.3}  100: {:.3}  1000: {:.3}",
            res[0][29], res[1][29], res[2][29]
        );
    }
}
