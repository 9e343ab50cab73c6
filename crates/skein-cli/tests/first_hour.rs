//! Issue 15, "the first hour": what a new user meets first, each finding as a test of the
//! binary. (The scenario-file findings are table tests of the parser in skein-sim's
//! `tests/scenario_validation.rs`; the output-folder rules have unit tests in `folder.rs`.)

use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn skein_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skein")).current_dir(cwd).args(args).output().expect("run skein")
}

fn skein(args: &[&str]) -> Output {
    skein_in(Path::new(env!("CARGO_TARGET_TMPDIR")), args)
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(name: &str) -> String {
    repo().join("scenarios").join(name).to_str().unwrap().to_string()
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("first-hour-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_folder_that_merely_looks_like_a_run_folder_is_never_replaced() {
    let dir = tmp("lookalike");
    let out = dir.join("paper");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["summary.json", "trajectory.csv", "thesis.tex"] {
        std::fs::write(out.join(f), "mine").unwrap();
    }
    let o = skein(&["run", &scenario("free-space.toml"), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is not a folder skein wrote (no valid .skein-folder marker)"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(out.join("thesis.tex")).unwrap(), "mine");
    assert_eq!(names(&dir), ["paper"], "nothing left beside it");
}

#[test]
fn a_run_folder_is_replaced_but_not_once_a_foreign_file_is_put_into_it() {
    let dir = tmp("rerun");
    let out = dir.join("run");
    let args = ["run", &scenario("free-space.toml"), "--out", out.to_str().unwrap(), "--quiet"];
    assert!(skein(&args).status.success());
    assert!(skein(&args).status.success(), "a folder skein wrote is replaced");
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = skein(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("holds \"notes.txt\", which skein did not write"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
}

#[test]
fn a_scenario_name_is_a_name_not_a_path() {
    let dir = tmp("names");
    let cwd = dir.join("work");
    std::fs::create_dir_all(&cwd).unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/free-space.toml")).unwrap();
    for (name, folder) in [("../../escape", "_.._escape"), ("/abs/path", "_abs_path")] {
        let file = dir.join("named.toml");
        std::fs::write(&file, text.replacen("name = \"free-space\"", &format!("name = {name:?}"), 1)).unwrap();
        let o = skein_in(&cwd, &["run", file.to_str().unwrap(), "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(cwd.join("runs").join(folder).join("summary.json").is_file(), "{name} -> runs/{folder}");
    }
    assert_eq!(names(&dir), ["named.toml", "work"], "nothing written outside runs/");
    assert_eq!(names(&cwd), ["runs"]);
    assert!(!Path::new("/abs/path").exists());
}

#[test]
fn a_dead_runs_temporary_folder_is_removed_by_the_next_run_into_the_same_parent() {
    let dir = tmp("leftover");
    // What a run killed by SIGKILL leaves: its temporary folder with skein's marker.
    let dead = dir.join(".free.tmp-4000000000");
    std::fs::create_dir_all(&dead).unwrap();
    std::fs::write(
        dead.join(".skein-folder"),
        r#"{"skein_folder":1,"version":"0.1.0","kind":"run","pid":4000000000,"files":[]}"#,
    )
    .unwrap();
    std::fs::write(dead.join("trajectory.csv"), "t,agent\n").unwrap();
    // And a hidden folder of the user's that looks alike but has no marker.
    let mine = dir.join(".notes.tmp-4000000001");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("draft.md"), "mine").unwrap();
    let o = skein(&["run", &scenario("free-space.toml"), "--out", dir.join("free").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("the temporary folder of a skein run that did not finish"), "{}", stderr(&o));
    assert!(!dead.exists());
    assert_eq!(std::fs::read_to_string(mine.join("draft.md")).unwrap(), "mine");
}

#[test]
fn check_piped_into_a_closed_pipe_ends_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_skein"))
        .args(["check", &scenario("paper.toml")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // `| head -0`: the reader goes away before skein writes.
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(status.code(), Some(101), "a panic's exit code");
}

#[test]
fn region_on_a_scenario_file_says_that_a_json_scene_is_expected() {
    let o = skein(&["region", &scenario("paper.toml")]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains("a region scene is a JSON object") && e.contains("`skein run` or `skein check`"), "{e}");
}

#[test]
fn check_counts_with_the_right_plural_and_guides_each_template() {
    let dir = tmp("plural");
    let text = std::fs::read_to_string(repo().join("scenarios/free-space.toml")).unwrap();
    let one = text.replacen(
        "points = [[4.0, 0.0, 1.0], [4.0, 3.0, 1.5], [0.0, 3.0, 1.5], [0.0, 0.0, 1.0]]",
        "points = [[4.0, 0.0, 1.0]]",
        1,
    );
    let file = dir.join("one.toml");
    std::fs::write(&file, one).unwrap();
    let o = skein(&["check", file.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("(4 agents, 1 target, 0 obstacles, 2 formations)"), "{out}");
    // Guidance: the paper's square is 1.2 m across; it fits passages of 1.2 + 2 × (r + margins).
    let o = skein(&["check", &scenario("paper.toml"), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let t = v["templates"].as_array().unwrap();
    assert!(!t.is_empty());
    for g in t {
        let (across, passage, margin) = (
            g["across_m"].as_f64().unwrap(),
            g["narrowest_passage_m"].as_f64().unwrap(),
            g["slot_margin_m"].as_f64().unwrap(),
        );
        assert!((passage - across - 2.0 * margin).abs() < 1e-12 && margin > 0.15, "{g}");
        assert!(g["fits_field_of_view"].is_boolean(), "{g}");
    }
    assert!(v["memory_estimate_bytes"].as_f64().unwrap() > 1e6);
    // Not dt1: a round closes one control step after it was sent (crates/skein-sim/tests/faults.rs).
    assert_eq!(v["agreement_delay_limit_s"].as_f64(), Some(0.0));
    assert_eq!(v["link_delay_safe_s"].as_f64(), Some(0.185));
    // Own paths stand for up to 5 epochs (half the 2.5 s horizon) of 50 steps, over 2 hops: 125 steps a
    // hop, one of them the step itself.
    assert!((v["fallback_delay_s"].as_f64().unwrap() - 0.62).abs() < 1e-12, "{v}");
    let text = String::from_utf8_lossy(&skein(&["check", &scenario("paper.toml")]).stdout).into_owned();
    assert!(
        text.contains("fits a passage on that leg at least")
            && text.contains("network: the cycle is timed for message delays (delay + jitter) up to 0 s")
            && text.contains("a hold's alarm (reaching the team in 0.015 s now) up to 0.185 s")
            && text.contains("which makes progress under delays up to 0.62 s"),
        "{text}"
    );
}

#[test]
fn each_subcommand_lists_only_its_own_flags_with_examples() {
    let help = |cmd: &str| String::from_utf8_lossy(&skein(&[cmd, "--help"]).stdout).into_owned();
    let agent = help("agent");
    let world = help("world");
    let run = help("run");
    assert!(!agent.contains("--speed") && agent.contains("--message-deadline-ms"), "{agent}");
    assert!(!world.contains("--message-deadline-ms") && world.contains("--speed"), "{world}");
    assert!(run.contains("Zenoh transport (only with --transport zenoh)"), "{run}");
    for cmd in ["run", "agent", "world", "region", "batch", "faults", "check"] {
        let h = help(cmd);
        assert!(h.contains("Examples:\n  skein "), "{cmd}: {h}");
    }
}

#[test]
fn a_fault_study_without_a_terminal_reports_each_run_and_never_suggests_resume_at_the_end() {
    let dir = tmp("faults");
    let out = dir.join("study");
    let o = skein(&[
        "faults",
        &scenario("free-space.toml"),
        "--runs",
        "2",
        "--loss",
        "0,0.1",
        "--delay",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("faults free-space: 1/4 runs done"), "{e}");
    assert!(e.contains("runs take about"), "an estimate of the total: {e}");
    let last = e.lines().last().unwrap();
    assert!(last.contains("removed: the study is complete"), "{e}");
    assert!(!dir.join("study.journal.jsonl").exists());
}

#[test]
fn a_delay_of_a_control_step_or_more_is_warned_about() {
    let dir = tmp("delaywarn");
    let o = skein(&[
        "faults",
        &scenario("paper.toml"),
        "--runs",
        "1",
        "--loss",
        "0",
        "--delay",
        "0,0.01",
        "--out",
        dir.join("s").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("warning: --delay 0.01: beyond the delay the cycle is timed for (0 s: timing.link_delay = 0 s"),
        "{e}"
    );
    assert!(!e.contains("--delay 0:"), "no delay, no warning: {e}");
}

#[test]
fn a_batch_without_a_terminal_reports_each_run_and_an_estimate() {
    let dir = tmp("batch");
    let out = dir.join("b");
    let o = skein(&[
        "batch",
        "forest",
        "--runs",
        "2",
        "--max-agents",
        "4",
        "--methods",
        "consensus",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("batch forest: 1/2 runs done") && e.contains("batch forest: 2/2 runs done"), "{e}");
    assert!(e.contains("batch forest: 2 runs take about"), "{e}");
    assert!(out.join("report.md").is_file() && out.join(".skein-folder").is_file());
}

#[test]
fn a_file_where_the_journal_would_go_is_never_overwritten() {
    let dir = tmp("journal");
    let mine = dir.join("study.journal.jsonl");
    std::fs::write(&mine, "my notes\n").unwrap();
    let out = dir.join("study");
    let o =
        skein(&["faults", &scenario("free-space.toml"), "--runs", "1", "--loss", "0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is not a skein study journal"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "my notes\n");
}
