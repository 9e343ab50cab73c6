//! Issue 19, item 1: the replay page of a run, opened in a real browser (headless Chromium).
//!
//! The page checks itself at a time given in its address (`#selftest=T`): it seeks there, reads
//! back the pixel at the centre of every vehicle it drew and reports where it drew each one and
//! with which world-to-pixel transform, and every console error. This test then compares the
//! drawn positions with trajectory.csv's rows at T. Chromium is Debian's `chromium` package
//! (`.ci/run` installs it when missing and sets `SKEIN_REQUIRE_BROWSER=1`, so that in CI a
//! missing browser fails the test instead of skipping it); `SKEIN_CHROMIUM` names another binary.
//! A screenshot of the page goes into the run folder (`replay.png`).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("replay-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SKEIN_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

/// Headless Chromium on `url` with the flags this machine needs (no sandbox as root, no
/// background networking on a closed network), a fresh profile, and `extra`.
fn browse(bin: &Path, url: &str, extra: &[String]) -> std::process::Output {
    let profile = tmp("profile");
    let mut args = vec![
        "--headless".to_string(),
        "--no-sandbox".into(),
        "--disable-gpu".into(),
        "--disable-quic".into(),
        "--no-first-run".into(),
        "--disable-background-networking".into(),
        "--disable-component-update".into(),
        "--disable-sync".into(),
        "--hide-scrollbars".into(),
        format!("--user-data-dir={}", profile.display()),
        "--window-size=1400,900".into(),
        "--virtual-time-budget=5000".into(),
    ];
    args.extend_from_slice(extra);
    args.push(url.to_string());
    Command::new(bin).args(&args).output().expect("run chromium")
}

/// trajectory.csv's position (x, y) of every agent at the recorded instant `t`.
fn positions_at(csv: &str, t: f64) -> Vec<(u32, f64, f64)> {
    csv.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let ti: f64 = f[0].parse().ok()?;
            ((ti - t).abs() < 1e-9).then(|| (f[1].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap()))
        })
        .collect()
}

#[test]
fn the_replay_page_draws_every_vehicle_where_trajectory_csv_has_it() {
    let dir = tmp("paper");
    let run = dir.join("paper");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_skein"))
        .args(["run", scenario.to_str().unwrap(), "--out", run.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = std::fs::read_to_string(run.join("replay.html")).expect("replay.html in the run folder");
    assert!(page.len() < 2_000_000, "{} bytes", page.len());
    assert!(!page.contains("http://") && !page.contains("https://"), "the page loads nothing from the network");

    let Some(bin) = chromium() else {
        assert!(
            std::env::var_os("SKEIN_REQUIRE_BROWSER").is_none(),
            "SKEIN_REQUIRE_BROWSER is set but no Chromium was found (install Debian's chromium)"
        );
        eprintln!("skipped the browser part: no Chromium (Debian's chromium package; .ci/run installs it)");
        return;
    };
    // At a recorded instant mid-flight (12.5 s: the line in the corridor) and at the start.
    for t in [12.5, 0.0] {
        let url = format!("file://{}#selftest={t}", run.join("replay.html").display());
        let o = browse(&bin, &url, &["--dump-dom".into()]);
        let dom = String::from_utf8_lossy(&o.stdout);
        let start =
            dom.find("<pre id=\"selftest\">").unwrap_or_else(|| panic!("no self-test in the page: {dom:.2000}"));
        let body = &dom[start + "<pre id=\"selftest\">".len()..];
        let json = &body[..body.find("</pre>").expect("end of the self-test")];
        let r: Value = serde_json::from_str(&json.replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
            .unwrap_or_else(|e| panic!("{e}: {json}"));
        assert_eq!(r["errors"], serde_json::json!([]), "console errors at {t} s");
        let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
        let truth = positions_at(&csv, t);
        assert_eq!(truth.len(), 5, "the leader and four followers recorded at {t} s");
        let vehicles = r["vehicles"].as_array().unwrap();
        assert_eq!(vehicles.len(), truth.len(), "every vehicle drawn at {t} s: {r}");
        let tf = &r["transform"];
        let (ox, oy, s, u0, v1) = (
            tf["ox"].as_f64().unwrap(),
            tf["oy"].as_f64().unwrap(),
            tf["s"].as_f64().unwrap(),
            tf["u0"].as_f64().unwrap(),
            tf["v1"].as_f64().unwrap(),
        );
        for (id, x, y) in truth {
            let v = vehicles.iter().find(|v| v["id"].as_u64() == Some(u64::from(id))).expect("drawn");
            let (px, py) = (ox + (x - u0) * s, oy + (v1 - y) * s);
            let (dx, dy) = (v["px"].as_f64().unwrap() - px, v["py"].as_f64().unwrap() - py);
            assert!(dx.hypot(dy) < 1.0, "agent {id} at {t} s drawn {dx:.2}, {dy:.2} px off: {v}");
            assert_eq!(v["painted"], true, "agent {id}'s disc is on the canvas at its centre: {v}");
        }
    }
    // A screenshot for the run folder (CI keeps it as an artefact).
    let shot = run.join("replay.png");
    let url = format!("file://{}#t=12.5", run.join("replay.html").display());
    let o = browse(&bin, &url, &[format!("--screenshot={}", shot.display())]);
    assert!(
        shot.exists() && std::fs::metadata(&shot).unwrap().len() > 10_000,
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    if let Some(keep) = std::env::var_os("SKEIN_ARTEFACTS") {
        let keep = PathBuf::from(keep);
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&shot, keep.join("replay.png")).unwrap();
        std::fs::copy(run.join("replay.html"), keep.join("replay.html")).unwrap();
    }
}
