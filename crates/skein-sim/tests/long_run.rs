//! A long run streams its output: memory stays flat however long the flight (issue 15: a
//! `duration = 1e5` run used to abort at 7 GB, the in-memory recorder). One test in its own
//! binary, so that the peak memory it reads is its own.

mod common;

use std::path::Path;

use skein_sim::folder::OwnedFolder;
use skein_sim::output::{RunWriter, PLOT_SAMPLES};
use skein_sim::Scenario;

use common::peak_rss;

fn run(duration: f64, dir: &Path) -> (u64, usize) {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/free-space.toml"))
        .unwrap()
        .replacen("duration = 30.0", &format!("duration = {duration}"), 1)
        .replacen("record_rate = 50.0", "record_rate = 100.0", 1);
    let sc = Scenario::from_toml_str(&text, Path::new("long.toml")).unwrap();
    let out = dir.join(format!("run-{duration}"));
    let folder = OwnedFolder::create(&out, "run").unwrap();
    let mut w = RunWriter::new(&folder).unwrap();
    let summary = skein_sim::run(&sc, &mut w, |_, _| {});
    let kept = w.plot_data().samples.len();
    w.finish(&folder, &text, &sc, &summary, &[]).unwrap();
    folder.commit().unwrap();
    // Counted streaming: reading the file whole would itself be the memory this test watches.
    let f = std::io::BufReader::new(std::fs::File::open(out.join("trajectory.csv")).unwrap());
    let rows = std::io::BufRead::lines(f).count() as u64 - 1;
    assert!(out.join("topview.png").is_file() && out.join("speeds.svg").is_file());
    (rows, kept)
}

#[test]
fn memory_stays_flat_for_a_run_ten_times_longer() {
    let dir = std::env::temp_dir().join(format!("skein-long-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (short_rows, _) = run(300.0, &dir);
    let after_short = peak_rss();
    let (long_rows, kept) = run(3000.0, &dir);
    let after_long = peak_rss();
    // 5 rows (leader + 4 agents) per record instant at 100 Hz (the control rate), plus the final instant.
    assert_eq!(short_rows, 5 * (300 * 100 + 1));
    assert_eq!(long_rows, 5 * (3000 * 100 + 1));
    // The pictures keep between half and all of PLOT_SAMPLES rows, whole instants only.
    assert!(kept <= PLOT_SAMPLES && kept > PLOT_SAMPLES / 2 && kept % 5 == 0, "kept {kept}");
    if let (Some(a), Some(b)) = (after_short, after_long) {
        // In memory, the 1.35 M more rows would take about 190 MB.
        let grew = b - a;
        eprintln!("peak memory after 300 s: {:.0} MB, after 3000 s: {:.0} MB", a / 1e6, b / 1e6);
        assert!(grew < 80e6, "peak memory grew by {:.0} MB", grew / 1e6);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
