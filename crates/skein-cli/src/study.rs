//! `skein batch` and `skein faults`: many seeded runs in parallel, journalled so that an
//! interrupted study resumes, with a report folder at the end.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::{bad_input, check, default_out, failure, load, output_error, progress, Failure};
use skein_sim::output::check_out_path;

#[allow(clippy::too_many_arguments)]
pub fn batch(
    family: &str,
    runs: usize,
    seed: u64,
    methods: &str,
    out: Option<PathBuf>,
    reproducible: bool,
    quiet: bool,
    max_agents: Option<usize>,
    clearance: Option<f64>,
    require_safe: bool,
    resume: bool,
) -> Result<(), Failure> {
    use skein_sim::batch::{self, CaseOptions, Family, Journal, Method};
    let fam: Family = family.parse().map_err(|m: String| Failure { code: 2, message: m })?;
    let methods: Vec<Method> = methods
        .split(',')
        .map(|m| m.trim().parse())
        .collect::<Result<_, String>>()
        .map_err(|m| Failure { code: 2, message: m })?;
    let (lo, hi) = if fam == Family::Large { (24, 64) } else { (4, 16) };
    if let Some(m) = max_agents.filter(|m| !(lo..=hi).contains(m)) {
        return Err(Failure {
            code: 2,
            message: format!("--max-agents must be in {lo}..={hi} for family {}, got {m}", fam.as_str()),
        });
    }
    if let Some(c) = clearance.filter(|c| !(0.0..=1.0).contains(c)) {
        return Err(Failure { code: 2, message: format!("--clearance must be in [0, 1] m, got {c}") });
    }
    let options = CaseOptions { max_agents, agents: None, clearance };
    if runs == 0 || methods.is_empty() {
        return Err(Failure { code: 2, message: "--runs and --methods must not be empty".into() });
    }
    let out = out.unwrap_or_else(|| default_out(&format!("{family}-{seed}"), "batch-"));
    check_out_path(&out).map_err(bad_input)?;
    let total = (runs * methods.len()) as u64;
    let definition = batch::journal_definition(fam, &options, reproducible);
    let (journal, mut done, dropped) =
        Journal::open(&out, "batch", &definition, seed, resume).map_err(journal_error)?;
    done.retain(|r| r.index < runs && methods.contains(&r.method));
    let jpath = journal.path().to_path_buf();
    if !quiet {
        eprintln!(
            "journal {} ({} runs taken from it{}); if this batch is interrupted, run the same command with --resume",
            jpath.display(),
            done.len(),
            if dropped > 0 { format!(", {dropped} unreadable lines dropped") } else { String::new() }
        );
    }
    let progress = progress::Progress::new(&format!("batch {family}"), total, done.len() as u64, quiet)?;
    let journal = std::sync::Mutex::new((journal, None::<String>));
    let start = Instant::now();
    let rows = batch::run_batch(fam, runs, seed, &methods, &options, reproducible, &done, |r| {
        progress.run_done(String::new);
        let mut st = journal.lock().unwrap_or_else(|e| e.into_inner());
        let (j, err) = &mut *st;
        if err.is_none() {
            if let Err(e) = j.append(r) {
                *err = Some(e.to_string());
            }
        }
    })
    .map_err(failure)?;
    progress.finish();
    let (journal, err) = journal.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = err {
        return Err(failure(format!("journal: {e}")));
    }
    let wall = (!reproducible).then(|| start.elapsed().as_secs_f64());
    let (files, reports, md) = skein_sim::study_folder::batch_folder(fam, runs, seed, &methods, &options, &rows, wall);
    skein_sim::output::write_files(&out, "batch", &files).map_err(output_error)?;
    journal.remove().map_err(failure)?;
    if !quiet {
        eprintln!("journal {} removed: the batch is complete", jpath.display());
        println!("{md}");
        println!(
            "{} in {:.1} s; wrote {}",
            check::count(rows.len(), "run"),
            start.elapsed().as_secs_f64(),
            out.display()
        );
    }
    if require_safe {
        if let Some(r) = reports.iter().find(|r| r.method == Method::Framework) {
            if r.agent_collisions + r.obstacle_contacts + r.limit_violations > 0 {
                return Err(Failure {
                    code: 1,
                    message: format!(
                        "the framework was not safe: {} agent contacts, {} obstacle contacts, {} limit violations",
                        r.agent_collisions, r.obstacle_contacts, r.limit_violations
                    ),
                });
            }
        }
    }
    Ok(())
}

/// A journal of another study or a foreign file at its path is the user's input (exit 2); an I/O
/// error is a failure.
fn journal_error(e: skein_sim::journal::JournalError) -> Failure {
    use skein_sim::journal::JournalError;
    match e {
        JournalError::Mismatch { .. } | JournalError::Foreign { .. } => bad_input(e),
        JournalError::Io { .. } => failure(e),
    }
}

fn list(flag: &str, text: &str, lo: f64, hi: f64) -> Result<Vec<f64>, Failure> {
    text.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && (lo..=hi).contains(x))
                .ok_or_else(|| bad_input(format!("{flag}: {v:?} is not a number in [{lo}, {hi}]")))
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
pub fn faults_study(
    scenario: &Path,
    runs: usize,
    loss: &str,
    delay: Option<&str>,
    seed: u64,
    out: Option<PathBuf>,
    quiet: bool,
    require_safe: bool,
    resume: bool,
) -> Result<(), Failure> {
    use skein_sim::fault_study::{self, Journal};
    use skein_sim::study_folder::{CellProgress, Grid};
    let (sc, text) = load(scenario)?;
    let losses = list("--loss", loss, 0.0, 1.0)?;
    let tolerated = sc.tolerated_delay();
    let delays = match delay {
        Some(d) => list("--delay", d, 0.0, 60.0)?,
        None => vec![0.0, 0.1, 0.3],
    };
    if sc.cycle.is_some() && !quiet {
        for d in delays.iter().filter(|d| **d + sc.faults.jitter > tolerated + 1e-12) {
            eprintln!(
                "warning: --delay {d}: beyond the delay the cycle is timed for ({tolerated} s: timing.link_delay = {} s in \
                 whole control steps) no region exchange completes and every commit is held (docs/cycle.md, \
                 \"Timing\"); expect 0 % success in that column, or time the scenario for it",
                sc.timing.link_delay
            );
        }
    }
    if runs == 0 {
        return Err(bad_input("--runs must be at least 1"));
    }
    let out = out.unwrap_or_else(|| default_out(&sc.name, "faults-"));
    check_out_path(&out).map_err(bad_input)?;
    let total = (runs * losses.len() * delays.len()) as u64;
    let (journal, mut done, dropped) = Journal::open(&out, "faults", &text, seed, resume).map_err(journal_error)?;
    let grid = Grid { losses, delays, runs };
    done.retain(|r| grid.holds(r));
    let jpath = journal.path().to_path_buf();
    if !quiet {
        let reused = done.len();
        // On stderr and also when the bar is hidden (no terminal, e.g. a study under nohup).
        eprintln!(
            "journal {} ({reused} runs taken from it{}); if this study is interrupted, run the same command with --resume",
            jpath.display(),
            if dropped > 0 { format!(", {dropped} unreadable lines dropped") } else { String::new() }
        );
    }
    let progress = CellProgress::new(&grid, &done);
    let bar = progress::Progress::new(&format!("faults {}", sc.name), total, done.len() as u64, quiet)?;
    let state = std::sync::Mutex::new((journal, progress, None::<String>));
    let start = Instant::now();
    let rows = fault_study::run_fault_study(&sc, &grid.losses, &grid.delays, runs, seed, &done, |r| {
        bar.run_done(|| format!("loss {}, delay {} s, run {}", r.loss, r.delay, r.run));
        let mut st = state.lock().unwrap_or_else(|e| e.into_inner());
        let (journal, progress, err) = &mut *st;
        if err.is_none() {
            if let Err(e) = journal.append(r) {
                *err = Some(e.to_string());
            }
        }
        if let Some(c) = progress.add(r).filter(|_| !quiet) {
            bar.line(&format!(
                "cell loss {:.0} %, delay {} s: success {:.0} %, {} with a contact, {} with a violation, closest pair {:.3} m",
                100.0 * c.loss,
                c.delay,
                c.success_percent,
                check::count(c.runs_with_contact, "run"),
                c.runs_with_violation,
                c.min_pair_distance
            ));
        }
    });
    bar.finish();
    let (journal, _, err) = state.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = err {
        return Err(failure(format!("journal: {e}")));
    }
    let (files, md) =
        skein_sim::study_folder::fault_study_folder(&sc.name, seed, &grid, &rows, start.elapsed().as_secs_f64());
    skein_sim::output::write_files(&out, "faults", &files).map_err(output_error)?;
    journal.remove().map_err(failure)?;
    if !quiet {
        eprintln!("journal {} removed: the study is complete", jpath.display());
        println!("{md}");
        println!(
            "{} in {:.1} s; wrote {}",
            check::count(rows.len(), "run"),
            start.elapsed().as_secs_f64(),
            out.display()
        );
    }
    let unsafe_runs = rows.iter().filter(|r| r.agent_collisions + r.obstacle_contacts + r.limit_violations > 0).count();
    if require_safe && unsafe_runs > 0 {
        return Err(failure(format!("{unsafe_runs} runs had a contact or a limit violation")));
    }
    Ok(())
}
