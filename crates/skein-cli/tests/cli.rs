//! End-to-end tests of the `skein` binary: the free-space flight, determinism, `check --json`,
//! exit codes and one-line errors (the table of bad scenario files is a parser test in
//! skein-sim), run folders, regions, batches and fault studies.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn skein(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skein")).args(args).output().expect("run skein")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn free_space() -> PathBuf {
    repo().join("scenarios/free-space.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_to(out: &Path, extra: &[&str]) -> Output {
    let scenario = free_space();
    let mut args = vec!["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = skein(&args);
    assert!(o.status.success(), "skein run failed: {}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn free_space_flight_reaches_all_targets_in_formation_within_limits() {
    let dir = tmp("e2e");
    let out = dir.join("run");
    run_to(&out, &[]);
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("summary.json lacks {k}"));
    assert_eq!(s["targets_reached"], s["targets_total"]);
    assert_eq!(s["targets_total"], 4);
    for k in ["max_speed_ratio", "max_accel_ratio", "max_jerk_ratio"] {
        assert!(f(k) <= 1.0, "{k} = {}", f(k));
        assert!(f(k) > 0.3, "{k} = {} (the team should actually move)", f(k));
    }
    assert!(f("final_formation_error") < 0.01, "final formation error {}", f("final_formation_error"));
    assert_eq!(s["jerk_guard_uses"], 0);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["limit_violations"], 0);
    assert!(f("min_pair_distance") > f("collision_distance"));
    assert!(f("sim_time") == 30.0 && f("wall_time") > 0.0);
    for k in [
        "trajectory.csv",
        "events.jsonl",
        "summary.json",
        "scenario.toml",
        "topview.png",
        "topview.svg",
        "speeds.png",
        "speeds.svg",
    ] {
        assert!(out.join(k).is_file(), "{k} missing");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,agent,mode,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz"));
    let rows: Vec<&str> = lines.collect();
    // 50 Hz for 30 s plus the final sample, 5 rows (leader + 4) each.
    assert_eq!(rows.len(), 5 * (30 * 50 + 1));
    assert!(rows.iter().all(|r| r.split(',').count() == 15));
    for line in std::fs::read_to_string(out.join("events.jsonl")).unwrap().lines() {
        let e: Value = serde_json::from_str(line).unwrap();
        assert!(e["t"].is_number() && e["kind"].is_string(), "{line}");
    }
    assert_eq!(&std::fs::read(out.join("topview.png")).unwrap()[..4], b"\x89PNG");
    assert!(std::fs::read_to_string(out.join("topview.svg")).unwrap().contains("<svg"));
    // No temporary folders left behind.
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name() != "run").collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn same_scenario_and_seed_give_byte_identical_outputs() {
    let dir = tmp("det");
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    run_to(&a, &["--reproducible"]);
    run_to(&b, &["--reproducible"]);
    run_to(&c, &[]);
    for f in ["trajectory.csv", "summary.json", "events.jsonl"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    assert_eq!(std::fs::read(a.join("trajectory.csv")).unwrap(), std::fs::read(c.join("trajectory.csv")).unwrap());
    // Without --reproducible only wall_time differs.
    let mut sa: Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    let sc: Value = serde_json::from_str(&std::fs::read_to_string(c.join("summary.json")).unwrap()).unwrap();
    assert!(sa["wall_time"].is_null() && sc["wall_time"].is_number());
    sa["wall_time"] = sc["wall_time"].clone();
    assert_eq!(sa, sc);
    // Re-running into an existing folder replaces it completely.
    run_to(&a, &["--reproducible"]);
    assert_eq!(std::fs::read(a.join("summary.json")).unwrap(), std::fs::read(b.join("summary.json")).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_json_reports_gain_lambda_min_and_mu_min() {
    let o = skein(&["check", free_space().to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let k: Vec<f64> = v["consensus_gain"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let k_ref = [0.316227766017, 1.010484915471, 1.456354981089];
    for i in 0..3 {
        assert!((k[i] - k_ref[i]).abs() < 1e-11);
    }
    // Ring of four plus a leader link on every follower: eigenvalues of L are 1, 3, 3, 5.
    assert!((v["lambda_min"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!((v["mu_min"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert!(v["warnings"].as_array().unwrap().is_empty());
    let text = skein(&["check", free_space().to_str().unwrap()]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("0.316227766017"));
}

#[test]
fn check_warns_when_epsilon_is_outside_the_verified_range() {
    let dir = tmp("warn");
    let base = std::fs::read_to_string(free_space()).unwrap();
    let p = dir.join("eps.toml");
    std::fs::write(&p, base.replace("epsilon = 0.1", "epsilon = 1.0")).unwrap();
    let o = skein(&["check", p.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("warning: epsilon = 1 is outside (0, 0.4]"));
    let fast = base.replace("position = [0.4, 0.4, 1.0]", "position = [0.4, 0.4, 1.0]\nvelocity = [1.0, 0.0, 0.0]");
    std::fs::write(&p, fast).unwrap();
    let o = skein(&["check", p.to_str().unwrap(), "--json"]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = v["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].as_str().unwrap().contains("jerk guard will clip"));
}

/// The regions scenario end to end: every epoch's common region is finished and holds the
/// seed, the obstacles are never touched, and the top view is drawn.
#[test]
fn regions_run_end_to_end() {
    let dir = tmp("regions");
    let out = dir.join("run");
    let o = skein(&[
        "run",
        repo().join("scenarios/regions.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["regions"];
    let epochs = 30 * 4 + 1; // 4 Hz over 30 s, from t = 0 (the last at t = 30 has no time to finish)
    assert_eq!(r["grown"].as_u64().unwrap(), 4 * (epochs - 1));
    assert_eq!(r["common"].as_u64().unwrap(), 4 * (epochs - 1));
    assert_eq!(r["failed"].as_u64().unwrap(), 0);
    assert_eq!(r["seed_outside"].as_u64().unwrap(), 0);
    assert_eq!(r["rounds"].as_u64().unwrap(), 2);
    assert!(r["bytes_sent"].as_u64().unwrap() > 0);
    assert!(s["min_obstacle_clearance"].as_f64().unwrap() > 0.0);
    assert_eq!(s["obstacle_contacts"].as_u64().unwrap(), 0);
    assert_eq!(s["collisions"].as_u64().unwrap(), 0);
    assert_eq!(s["agent_collisions"].as_u64().unwrap(), 0);
    assert_eq!(s["formation_timeline"][0]["formation"], "square");
    assert_eq!(s["formation_timeline"][0]["t"], 0.0);
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    assert_eq!(events.lines().filter(|l| l.contains("\"region_snapshot\"")).count(), 3);
    assert!(events.lines().any(|l| l.contains("\"region_round\"") && l.contains("\"bytes_sent\"")));
    assert_eq!(&std::fs::read(out.join("topview.png")).unwrap()[..4], b"\x89PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_scenarios_give_one_line_errors_exit_2_and_write_nothing() {
    // The whole table of bad files is a parser test (skein-sim/tests/scenario_validation.rs);
    // here a parse error and a validation error go through the binary, `run` and `check`.
    type Edit = Box<dyn Fn(&str) -> String>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        ("malformed", Box::new(|s: &str| s.replacen("[vehicle]", "[vehicle", 1)), ":7:"),
        ("mu_below_bound", Box::new(|s: &str| s.replacen("mu = 2.0", "mu = 0.1", 1)), "control.mu: mu = 0.1"),
    ];
    let dir = tmp("bad");
    let base = std::fs::read_to_string(free_space()).unwrap();
    for (name, edit, expect) in cases {
        let text = edit(&base);
        assert_ne!(text, base, "case {name} did not change the file");
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = dir.join(format!("out-{name}"));
        for cmd in [
            &["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()][..],
            &["check", file.to_str().unwrap()][..],
        ] {
            let o = skein(cmd);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "case {name} ({}): {err}", cmd[0]);
            assert!(!err.contains("panicked"), "case {name}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "case {name}: not one line: {err}");
            assert!(err.starts_with("error: "), "case {name}: {err}");
            assert!(err.contains(expect), "case {name}: expected {expect:?} in {err}");
            assert!(err.contains(&format!("{name}.toml")), "case {name}: error must name the file: {err}");
            assert!(o.stdout.is_empty(), "case {name}: printed to stdout");
        }
        assert!(!out.exists(), "case {name}: output written");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| !e.file_name().to_string_lossy().ends_with(".toml"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_existing_folder_that_is_not_a_run_is_never_replaced() {
    let dir = tmp("keep");
    let precious = dir.join("precious");
    std::fs::create_dir_all(&precious).unwrap();
    std::fs::write(precious.join("thesis.tex"), "years of work").unwrap();
    let scenario = free_space();
    let o = skein(&["run", scenario.to_str().unwrap(), "--out", precious.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a folder skein wrote"));
    assert_eq!(std::fs::read_to_string(precious.join("thesis.tex")).unwrap(), "years of work");
    let file = dir.join("file.txt");
    std::fs::write(&file, "x").unwrap();
    let o = skein(&["run", scenario.to_str().unwrap(), "--out", file.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert_eq!(leftovers.len(), 2, "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_file_and_bad_arguments_exit_2() {
    let o = skein(&["run", "/nonexistent/scenario.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scenario.toml: cannot read"));
    let o = skein(&["fly"]);
    assert_eq!(o.status.code(), Some(2));
    let o = skein(&["run"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn region_command_grows_obstacle_free_regions_and_writes_json() {
    let dir = tmp("region");
    let out = dir.join("box6_3d.json");
    let scene = repo().join("scenarios/regions/box6_3d.json");
    let o = skein(&["region", scene.to_str().unwrap(), "--repeats", "1", "--json", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["scene"], "box6_3d");
    let regions = v["regions"].as_array().unwrap();
    assert_eq!(regions.len(), 5);
    for r in regions {
        for k in [
            "seed_index",
            "A",
            "b",
            "ellipsoid_l",
            "ellipsoid_d",
            "ellipsoid_volume",
            "faces",
            "seed_inside",
            "max_overlap",
            "iterations",
            "cpu_ms",
        ] {
            assert!(!r[k].is_null(), "{k} missing");
        }
        assert_eq!(r["seed_inside"], true);
        assert!(r["max_overlap"].as_f64().unwrap() <= 1e-9);
        assert_eq!(r["A"].as_array().unwrap().len(), r["faces"].as_u64().unwrap() as usize);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_region_scenes_give_one_line_errors_and_exit_2() {
    let dir = tmp("badregion");
    let base = std::fs::read_to_string(repo().join("scenarios/regions/box6_3d.json")).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("malformed", base.replacen("{", "{{", 1), "bad1.json:1:"),
        ("format", base.replacen("convex-region-boxes/v1", "boxes/v9", 1), "format: expected"),
        ("dim", base.replacen("\"dim\": 3", "\"dim\": 5", 1), "dim: must be 3 or 4, got 5"),
        (
            "min_gt_max",
            base.replacen("\"max\": [2.7161, 5.0, 1.7395]", "\"max\": [1.0, 5.0, 1.7395]", 1),
            "obstacles[0].max[0]: must exceed min[0]",
        ),
        (
            "wrong_len",
            base.replacen("[5.2893, 0.3868, 0.5299]", "[5.2893, 0.3868]", 1),
            "seed_points[0]: has 2 coordinates, dim is 3",
        ),
        (
            "seed_outside",
            base.replacen("[5.2893, 0.3868, 0.5299]", "[7.0, 0.3868, 0.5299]", 1),
            "seed_points[0]: seed 0 lies outside the domain",
        ),
        (
            "seed_in_obstacle",
            base.replacen("[5.2893, 0.3868, 0.5299]", "[2.0, 4.8, 1.0]", 1),
            "seed_points[0]: obstacle 0 contains or touches",
        ),
        ("unknown_field", base.replacen("\"notes\"", "\"nodes\"", 1), "unknown field `nodes`"),
    ];
    for (k, (name, text, expect)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{}.json", k + 1));
        std::fs::write(&f, text).unwrap();
        let o = skein(&["region", f.to_str().unwrap(), "--repeats", "1"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(expect), "{name}: expected {expect:?} in {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The README's main command: the paper's experiment, its timeline in summary.json, all the
/// pictures, and byte-identical outputs for the same scenario and seed.
#[test]
fn paper_run_end_to_end_is_deterministic() {
    let dir = tmp("paper");
    let paper = repo().join("scenarios/paper.toml");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = skein(&["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--reproducible", "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["trajectory.csv", "summary.json", "events.jsonl"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    for f in ["topview", "side", "speeds", "modes", "separation", "formation_error"] {
        for ext in ["png", "svg"] {
            assert!(std::fs::metadata(a.join(format!("{f}.{ext}"))).unwrap().len() > 1000, "{f}.{ext}");
        }
    }
    let s: Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    let names: Vec<&str> =
        s["formation_timeline"].as_array().unwrap().iter().map(|e| e["formation"].as_str().unwrap()).collect();
    assert_eq!(names, ["square", "line", "square"]);
    assert_eq!(s["switches"].as_array().unwrap().len(), 2);
    for k in ["collisions", "limit_violations", "decision_mismatches"] {
        assert_eq!(s[k], 0, "{k}");
    }
    assert_eq!(s["targets_reached"], 4);
    assert!(s["cycle_compute_ms"].is_null(), "compute times are left out of reproducible runs");
    // Every events.jsonl line is an object with t and kind.
    for line in std::fs::read_to_string(a.join("events.jsonl")).unwrap().lines() {
        let e: Value = serde_json::from_str(line).unwrap();
        assert!(e["t"].is_number() && e["kind"].is_string(), "{line}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn batch_writes_rows_reports_and_cases_reproducibly() {
    let dir = tmp("batch");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = skein(&[
            "batch",
            "corridor",
            "--runs",
            "2",
            "--seed",
            "3",
            "--methods",
            "framework,consensus",
            "--max-agents",
            "4",
            "--out",
            out.to_str().unwrap(),
            "--reproducible",
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["runs.csv", "report.json", "report.md"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    let csv = std::fs::read_to_string(a.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(csv.lines().next().unwrap().starts_with("index,kind,parameter,method,agents"));
    // Every case is a runnable scenario.
    let case = a.join("case-0001-consensus.toml");
    let o = skein(&["check", case.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (args, expect) in [
        (vec!["batch", "jungle"], "unknown family"),
        (vec!["batch", "forest", "--methods", "framework,magic"], "unknown method"),
        (vec!["batch", "forest", "--max-agents", "3"], "--max-agents must be in 4..=16"),
    ] {
        let o = skein(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(expect), "{args:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Where a study writing to `out` keeps its journal.
fn journal_of(out: &Path) -> PathBuf {
    out.with_file_name(format!("{}.journal.jsonl", out.file_name().unwrap().to_str().unwrap()))
}

/// The JSON of a journal row (a `FaultRun`) rebuilt from a runs.csv line of `skein faults`.
fn fault_row_json(header: &str, line: &str) -> Value {
    let mut o = serde_json::Map::new();
    for (k, v) in header.split(',').zip(line.split(',')) {
        let val = match k {
            "success" => Value::Bool(v == "true"),
            _ if v.is_empty() => Value::Null,
            "loss" | "delay" | "min_pair_distance" | "min_obstacle_clearance" | "time_to_goal" => {
                serde_json::json!(v.parse::<f64>().unwrap())
            }
            _ => serde_json::json!(v.parse::<u64>().unwrap()),
        };
        o.insert(k.to_string(), val);
    }
    Value::Object(o)
}

#[test]
fn fault_study_resumes_from_its_journal_and_writes_the_same_report() {
    let dir = tmp("faults");
    let scenario = free_space();
    let text = std::fs::read_to_string(&scenario).unwrap();
    let study = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "faults",
            scenario.to_str().unwrap(),
            "--runs",
            "2",
            "--loss",
            "0.2",
            "--delay",
            "0",
            "--seed",
            "5",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        skein(&args)
    };
    let a = dir.join("a");
    let o = study(&a, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!journal_of(&a).exists(), "the journal is removed once the report is written");
    let csv = std::fs::read_to_string(a.join("runs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    let row0 = fault_row_json(lines[0], lines[1]);
    let header = |seed: u64| {
        serde_json::json!({"skein_journal": 2, "study": "faults", "version": env!("CARGO_PKG_VERSION"), "seed": seed, "definition": text})
            .to_string()
    };
    let write_journal = |out: &Path, seed: u64, row: &Value, torn: bool| {
        let mut j = format!("{}\n{}\n", header(seed), row);
        if torn {
            j.push_str("{\"loss\":0.2,\"del");
        }
        std::fs::write(journal_of(out), j).unwrap();
    };

    // An interrupted study (run 0 journalled, a torn line after it) resumes to the same report.
    let b = dir.join("b");
    write_journal(&b, 5, &row0, true);
    let o = study(&b, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["runs.csv", "report.md"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    assert!(!journal_of(&b).exists());

    // The journalled run is taken, not flown again: a marked row comes back in runs.csv.
    let mut marked = row0.clone();
    marked["held"] = serde_json::json!(12345);
    let c = dir.join("c");
    write_journal(&c, 5, &marked, false);
    let o = study(&c, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv_c = std::fs::read_to_string(c.join("runs.csv")).unwrap();
    let lc: Vec<&str> = csv_c.lines().collect();
    assert_eq!(fault_row_json(lc[0], lc[1])["held"], 12345, "{csv_c}");
    assert_eq!(lc[2], lines[2], "run 1 is flown as in the uninterrupted study");

    // Without --resume the journal starts afresh.
    write_journal(&c, 5, &marked, false);
    let o = study(&c, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(a.join("runs.csv")).unwrap(), std::fs::read(c.join("runs.csv")).unwrap());

    // A journal of another study is refused with one line, exit 2, nothing written.
    let d = dir.join("d");
    write_journal(&d, 6, &row0, false);
    let o = study(&d, &["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("journal of another study (seed differs)"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!d.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A long batch (`large` runs for hours) is journalled like a fault study: an interrupted batch
/// resumes from `<out>.journal.jsonl`, taking the runs it holds and flying only the others.
#[test]
fn batch_resumes_from_its_journal() {
    use skein_sim::batch::{journal_definition, run_batch, CaseOptions, Family, Method};
    let dir = tmp("batch-journal");
    let batch = |out: &Path, seed: &str, extra: &[&str]| {
        let mut args = vec![
            "batch",
            "forest",
            "--runs",
            "2",
            "--seed",
            seed,
            "--methods",
            "framework",
            "--max-agents",
            "4",
            "--reproducible",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        skein(&args)
    };
    let a = dir.join("a");
    let o = batch(&a, "3", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!journal_of(&a).exists(), "the journal is removed once the report is written");
    let csv_a = std::fs::read_to_string(a.join("runs.csv")).unwrap();

    // Case 0 as the library flies it, marked, in a journal with a torn line after it.
    let options = CaseOptions { max_agents: Some(4), ..Default::default() };
    let row0 = run_batch(Family::Forest, 1, 3, &[Method::Framework], &options, true, &[], |_| {}).unwrap().remove(0);
    let mut marked = serde_json::to_value(&row0).unwrap();
    marked["switches"] = serde_json::json!(12345);
    let header = |seed: u64| {
        serde_json::json!({"skein_journal": 2, "study": "batch", "version": env!("CARGO_PKG_VERSION"), "seed": seed,
            "definition": journal_definition(Family::Forest, &options, true)})
        .to_string()
    };
    let b = dir.join("b");
    std::fs::write(journal_of(&b), format!("{}\n{marked}\n{{\"index\":1,\"ki", header(3))).unwrap();
    let o = batch(&b, "3", &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!journal_of(&b).exists());
    let csv_b = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    let (la, lb): (Vec<&str>, Vec<&str>) = (csv_a.lines().collect(), csv_b.lines().collect());
    let col = la[0].split(',').position(|c| c == "switches").unwrap();
    assert_eq!(lb[1].split(',').nth(col), Some("12345"), "case 0 is taken from the journal: {csv_b}");
    fn unmark(l: &str, col: usize) -> Vec<&str> {
        l.split(',').enumerate().filter(|(i, _)| *i != col).map(|(_, v)| v).collect()
    }
    assert_eq!(unmark(lb[1], col), unmark(la[1], col), "the journalled row is the uninterrupted batch's");
    assert_eq!(lb[2], la[2], "case 1 is flown as in the uninterrupted batch");

    // A journal of another seed is refused with one line, exit 2, nothing written.
    let c = dir.join("c");
    std::fs::write(journal_of(&c), format!("{}\n{marked}\n", header(4))).unwrap();
    let o = batch(&c, "3", &["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("journal of another study (seed differs)"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!c.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_crazyswarm2_writes_the_folder_or_refuses_in_one_line_and_writes_nothing() {
    let d = tmp("export");
    let run = d.join("run");
    run_to(&run, &["--mcap"]);
    assert!(run.join("run.mcap").is_file(), "--mcap writes run.mcap");
    let out = d.join("cf");
    let o = skein(&["export", "crazyswarm2", run.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["cf1.csv", "cf4.csv", "crazyflies.yaml", "fly.py", "export.json", "README.md"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // fly.py is valid Python (compiled, not run: crazyflie_py needs a Crazyswarm2 workspace).
    if let Ok(o) = Command::new("python3").arg("-m").arg("py_compile").arg(out.join("fly.py")).output() {
        assert!(o.status.success(), "fly.py: {}", String::from_utf8_lossy(&o.stderr));
    }
    // A bound no fit meets: exit 2, one line naming the agent and the numbers, nothing written.
    let none = d.join("none");
    let o = skein(&[
        "export",
        "crazyswarm2",
        run.to_str().unwrap(),
        "--out",
        none.to_str().unwrap(),
        "--max-error",
        "1e-7",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("agent 1") && err.contains("nothing was written"), "{err}");
    assert!(!none.exists());
    // Not a run folder; an unknown format.
    let o = skein(&["export", "crazyswarm2", d.to_str().unwrap(), "--out", none.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a run folder written by skein"));
    let o = skein(&["export", "px4", run.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}
