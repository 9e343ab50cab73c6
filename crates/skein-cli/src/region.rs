//! `skein region SCENE.json`: one IRIS region per seed of a `convex-region-boxes/v1` scene, with
//! the numbers the peer comparison needs (faces, ellipsoid volume, seed containment, exact
//! overlap, iterations, median CPU time per region).

use std::path::Path;

use skein_core::region::iris::IrisOptions;
use skein_sim::region_scene::{read_scene, AnyScene, RegionReport, Scene, SceneError};

/// CPU time of this process, s.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_PROCESS_CPUTIME_ID is valid on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn grow_all<const D: usize>(scene: &Scene<D>, path: &Path, repeats: usize) -> Result<Vec<RegionReport>, SceneError> {
    let options = IrisOptions::default();
    let mut out = Vec::new();
    for k in 0..scene.seeds.len() {
        let mut times = Vec::with_capacity(repeats);
        let mut region = None;
        for _ in 0..repeats {
            let t0 = cpu_seconds();
            let r =
                scene.grow(k, &options).map_err(|source| SceneError::Region { path: path.into(), seed: k, source })?;
            times.push((cpu_seconds() - t0) * 1e3);
            region = Some(r);
        }
        let region = region.expect("repeats >= 1");
        let mut rep = scene.report(k, &region);
        rep.cpu_ms = median(times);
        out.push(rep);
    }
    Ok(out)
}

/// Runs the command; Err carries (exit code, message).
pub fn region(path: &Path, json: Option<&Path>, repeats: usize) -> Result<(), (u8, String)> {
    if repeats == 0 {
        return Err((2, "--repeats must be at least 1".into()));
    }
    let scene = read_scene(path).map_err(|e| (2, e.to_string()))?;
    let reports = match &scene {
        AnyScene::D3(s) => grow_all(s, path, repeats),
        AnyScene::D4(s) => grow_all(s, path, repeats),
    }
    .map_err(|e| (2, e.to_string()))?;
    println!("{}: {} regions (median CPU time over {repeats} repeats)", scene.name(), reports.len());
    println!(
        "{:>5} {:>6} {:>12} {:>7} {:>11} {:>5} {:>9}",
        "seed", "faces", "ellipsoid", "inside", "overlap", "iter", "cpu_ms"
    );
    for r in &reports {
        println!(
            "{:>5} {:>6} {:>12.6} {:>7} {:>11.3e} {:>5} {:>9.4}",
            r.seed_index, r.faces, r.ellipsoid_volume, r.seed_inside, r.max_overlap, r.iterations, r.cpu_ms
        );
    }
    if let Some(out) = json {
        let doc = serde_json::json!({ "scene": scene.name(), "regions": reports });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| (1, e.to_string()))?;
        let tmp = out.with_extension("json.tmp");
        std::fs::write(&tmp, text + "\n").map_err(|e| (1, format!("{}: {e}", tmp.display())))?;
        std::fs::rename(&tmp, out).map_err(|e| (1, format!("{}: {e}", out.display())))?;
    }
    Ok(())
}
