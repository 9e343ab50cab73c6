//! `skein export crazyswarm2` checked by an evaluator written here from the format's description
//! (Crazyswarm2's `uav_trajectory.py`: a header `Duration,x^0,…,yaw^7`, one row per piece, each
//! axis a 7th-order polynomial in the piece's local time), not from the fitting code: at 1 kHz
//! the exported flight stays within 1 cm of every trajectory.csv row (at the export's time
//! scale), keeps every limit and 2r between vehicles; and unsafe, foreign or malformed run
//! folders are refused with the reason.

use std::path::{Path, PathBuf};

use skein_sim::export::{self, ExportError, ExportSettings};
use skein_sim::folder::OwnedFolder;
use skein_sim::output::RunWriter;
use skein_sim::Scenario;

/// One exported trajectory: (duration, [x, y, z, yaw] coefficients of u⁰…u⁷) per piece.
struct Flight(Vec<(f64, [[f64; 8]; 4])>);

impl Flight {
    fn read(path: &Path) -> Flight {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let mut want = String::from("Duration");
        for axis in ["x", "y", "z", "yaw"] {
            for m in 0..8 {
                want.push_str(&format!(",{axis}^{m}"));
            }
        }
        assert_eq!(lines.next(), Some(want.as_str()), "header of {}", path.display());
        Flight(
            lines
                .map(|l| {
                    let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                    assert_eq!(v.len(), 33);
                    assert!(v[0] > 0.0);
                    let mut c = [[0.0; 8]; 4];
                    for (k, x) in v[1..].iter().enumerate() {
                        c[k / 8][k % 8] = *x;
                    }
                    (v[0], c)
                })
                .collect(),
        )
    }

    fn duration(&self) -> f64 {
        self.0.iter().map(|p| p.0).sum()
    }

    /// The d-th time derivative of (x, y, z) at time t from the flight's start.
    fn at(&self, t: f64, d: u32) -> [f64; 3] {
        let mut u = t;
        let mut k = 0;
        while k + 1 < self.0.len() && u > self.0[k].0 {
            u -= self.0[k].0;
            k += 1;
        }
        let (len, c) = &self.0[k];
        let u = u.clamp(0.0, *len);
        let mut out = [0.0; 3];
        for (axis, o) in out.iter_mut().enumerate() {
            for (m, cm) in c[axis].iter().enumerate().skip(d as usize) {
                let falling: f64 = (0..d as usize).map(|q| (m - q) as f64).product();
                *o += cm * falling * u.powi((m - d as usize) as i32);
            }
        }
        out
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn run_folder(scenario: &str, out: &Path) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(scenario);
    let text = std::fs::read_to_string(&path).unwrap();
    let sc = Scenario::from_file(&path).unwrap();
    let folder = OwnedFolder::create(out, "run").unwrap();
    let mut w = RunWriter::new(&folder).unwrap();
    let summary = skein_sim::run(&sc, &mut w, |_, _| {});
    w.finish(&folder, &text, &sc, &summary, &[]).unwrap();
    folder.commit().unwrap();
    sc
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skein-cf-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn the_exported_paper_flight_is_within_a_centimetre_keeps_the_limits_and_2r() {
    let dir = temp("paper");
    let run = dir.join("run");
    let sc = run_folder("paper.toml", &run);
    let e = export::export(&run, &ExportSettings::default()).unwrap();
    let out = dir.join("cf");
    skein_sim::output::write_files(&out, "export", &export::files(&e)).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("export.json")).unwrap()).unwrap();
    let scale = report["time_scale"].as_f64().unwrap();
    assert!(report["uploads"] == 1 && (1.0..1.25).contains(&scale), "{report}");

    // Every follower's rows of trajectory.csv.
    let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        csv.lines().skip(1).map(|l| l.split(',').filter_map(|x| x.parse().ok()).collect()).collect();
    let t0 = rows[0][0];
    let flights: Vec<Flight> = (1..=sc.n()).map(|id| Flight::read(&out.join(format!("cf{id}.csv")))).collect();
    let mut worst = 0.0f64;
    for r in rows.iter().filter(|r| r[1] >= 1.0) {
        // (the mode column does not parse: t, agent, px, py, pz, …)
        let f = &flights[r[1] as usize - 1];
        let p = f.at((r[0] - t0) * scale, 0);
        let err = norm([p[0] - r[2], p[1] - r[3], p[2] - r[4]]);
        worst = worst.max(err);
    }
    assert!(worst <= 0.01, "position error {worst} m");

    // At 1 kHz: the limits, and 2r between every pair.
    let l = &sc.limits;
    let end = flights.iter().map(|f| f.duration()).fold(0.0, f64::max);
    let steps = (end * 1000.0).ceil() as usize;
    let mut closest = f64::INFINITY;
    for i in 0..=steps {
        let t = end * i as f64 / steps as f64;
        let pos: Vec<[f64; 3]> = flights.iter().map(|f| f.at(t, 0)).collect();
        for (k, f) in flights.iter().enumerate() {
            assert!(norm(f.at(t, 1)) <= l.v_max * (1.0 + 1e-9), "agent {} ‖v‖ at {t}", k + 1);
            assert!(norm(f.at(t, 2)) <= l.a_max * (1.0 + 1e-9), "agent {} ‖a‖ at {t}", k + 1);
            assert!(norm(f.at(t, 3)) <= l.j_max * (1.0 + 1e-6), "agent {} ‖j‖ {} at {t}", k + 1, norm(f.at(t, 3)));
            for q in &pos[k + 1..] {
                closest = closest.min(norm([pos[k][0] - q[0], pos[k][1] - q[1], pos[k][2] - q[2]]));
            }
        }
    }
    assert!(closest >= 2.0 * sc.vehicle_radius, "closest pair {closest}");
    // At most 31 pieces each; the start where the simulation started.
    for (k, f) in flights.iter().enumerate() {
        assert!(f.0.len() <= 31, "agent {}: {} pieces", k + 1, f.0.len());
        let first = rows.iter().find(|r| r[1] as usize == k + 1).unwrap();
        assert!(norm([f.at(0.0, 0)[0] - first[2], f.at(0.0, 0)[1] - first[3], f.at(0.0, 0)[2] - first[4]]) < 1e-9);
    }
    let yaml = std::fs::read_to_string(out.join("crazyflies.yaml")).unwrap();
    assert!(yaml.contains("cf4:") && yaml.contains("initial_position"));
    assert!(std::fs::read_to_string(out.join("fly.py"))
        .unwrap()
        .contains("startTrajectory(0, timescale=1.0, relative=False)"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unsafe_foreign_and_malformed_run_folders_are_refused_with_the_reason() {
    let dir = temp("refuse");
    let run = dir.join("run");
    run_folder("free-space.toml", &run);
    let refused = |why: &str| match export::export(&run, &ExportSettings::default()) {
        Err(e @ (ExportError::Refused { .. } | ExportError::Csv { .. })) => {
            assert!(e.to_string().contains(why), "{e} (expected {why:?})")
        }
        other => panic!("expected a refusal ({why}), got {:?}", other.map(|e| e.vehicles.len())),
    };
    // A run with a contact.
    let summary = run.join("summary.json");
    let good = std::fs::read_to_string(&summary).unwrap();
    std::fs::write(&summary, good.replacen("\"collisions\": 0", "\"collisions\": 2", 1)).unwrap();
    refused("2 collisions");
    std::fs::write(&summary, &good).unwrap();
    // A NaN in trajectory.csv, named by line.
    let traj = run.join("trajectory.csv");
    let csv = std::fs::read_to_string(&traj).unwrap();
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let fields: Vec<&str> = lines[7].split(',').collect();
    lines[7] = [&fields[..3], &["NaN"], &fields[4..]].concat().join(",");
    std::fs::write(&traj, lines.join("\n")).unwrap();
    refused(":8:");
    std::fs::write(&traj, &csv).unwrap();
    assert!(export::export(&run, &ExportSettings::default()).is_ok());
    // Another version's folder, and a folder skein did not write.
    let marker = run.join(".skein-folder");
    let m = std::fs::read_to_string(&marker).unwrap();
    std::fs::write(
        &marker,
        m.replacen(&format!("\"version\":\"{}\"", env!("CARGO_PKG_VERSION")), "\"version\":\"0.0.1\"", 1),
    )
    .unwrap();
    refused("written by skein 0.0.1");
    std::fs::remove_file(&marker).unwrap();
    refused("not a run folder written by skein");
    // Settings out of range.
    let bad = ExportSettings { max_error: 0.0, ..ExportSettings::default() };
    assert!(matches!(export::export(&run, &bad), Err(ExportError::Settings { .. })));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_flight_longer_than_the_memory_is_split_into_uploads_at_the_same_instants() {
    let dir = temp("split");
    let run = dir.join("run");
    run_folder("paper.toml", &run);
    let st = ExportSettings { max_pieces: 6, ..ExportSettings::default() };
    let e = export::export(&run, &st).unwrap();
    assert!(!e.splits.is_empty(), "the paper's 30 s need more than 6 pieces");
    for v in &e.vehicles {
        assert_eq!(v.uploads.len(), e.splits.len() + 1);
        assert!(v.uploads.iter().all(|p| p.pieces.len() <= 6));
        // Each upload starts where the previous ended, at the team's split instant.
        for (k, w) in v.uploads.windows(2).enumerate() {
            assert!((w[0].end() - e.splits[k]).abs() < 1e-9 && (w[1].start - e.splits[k]).abs() < 1e-9);
            let (a, b) = (w[0].at(w[0].end(), 0), w[1].at(w[1].start, 0));
            assert!(norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]) < 1e-9);
        }
        assert!(v.max_error <= 0.01);
    }
    let names: Vec<String> = export::files(&e).into_iter().map(|f| f.0).collect();
    assert!(names.contains(&"cf1_part2.csv".to_string()), "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
