//! `skein`: run and check formation-flight scenarios.
//!
//! Exit codes: 0 success, 2 bad input (scenario file, arguments), 1 any other failure.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use skein_sim::output::{check_out_path, write_run_folder, OutputError};
use skein_sim::{MemorySink, Scenario};

mod check;
mod region;

#[derive(Parser)]
#[command(name = "skein", version, about = "Distributed formation flight of rotorcraft swarms (Zhou et al.)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write a run folder (trajectory.csv, events.jsonl, summary.json, pictures).
    Run {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Run folder to write (default: runs/<scenario name>); replaced atomically if it exists.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write `wall_time` as null so that summary.json is byte-identical across runs.
        #[arg(long)]
        reproducible: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Grow one obstacle-free convex region (IRIS) per seed of a region scene (convex-region-boxes/v1 JSON).
    Region {
        /// Scene file (JSON).
        scene: PathBuf,
        /// Also write the regions to this JSON file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Timed repeats per region (the median CPU time is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
    },
    /// Validate a scenario and print what the controller will use.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Print a JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    message: String,
}

fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure { code: 2, message: e.to_string() }
}

fn failure(e: impl std::fmt::Display) -> Failure {
    Failure { code: 1, message: e.to_string() }
}

fn load(path: &Path) -> Result<(Scenario, String), Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| bad_input(format!("{}: cannot read: {e}", path.display())))?;
    let sc = Scenario::from_toml_str(&text, path).map_err(bad_input)?;
    Ok((sc, text))
}

fn run(scenario: &Path, out: Option<PathBuf>, reproducible: bool, quiet: bool) -> Result<(), Failure> {
    let (sc, text) = load(scenario)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&sc.name));
    check_out_path(&out).map_err(bad_input)?;
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(sc.steps() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {percent:>3}% sim {prefix} eta {eta}")
            .map_err(failure)?
            .progress_chars("=> "),
    );
    bar.set_message(sc.name.clone());
    let period = sc.control_period();
    let mut sink = MemorySink::default();
    let start = Instant::now();
    let mut summary = skein_sim::run(&sc, &mut sink, |done, _total| {
        bar.set_position(done as u64);
        bar.set_prefix(format!("{:.1} s", done as f64 * period));
    });
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    summary.wall_time = if reproducible { None } else { Some(wall) };
    if reproducible {
        summary.cycle_compute_ms = None;
    }
    write_run_folder(&out, &text, &sc, &sink, &summary).map_err(|e| match e {
        OutputError::NotARunFolder(_) | OutputError::BadPath(_) => bad_input(e),
        _ => failure(e),
    })?;
    if !quiet {
        println!(
            "{}: {:.1} s simulated in {:.3} s ({:.0}x real time)",
            sc.name,
            summary.sim_time,
            wall,
            summary.sim_time / wall.max(1e-9)
        );
        println!(
            "  targets {}/{}  min pair distance {:.3} m (2r = {:.3})  max |v|/v_max {:.3}  |a|/a_max {:.3}  |j|/j_max {:.3}",
            summary.targets_reached,
            summary.targets_total,
            summary.min_pair_distance,
            summary.collision_distance,
            summary.max_speed_ratio,
            summary.max_accel_ratio,
            summary.max_jerk_ratio
        );
        println!(
            "  final formation error {:.2e} m  jerk guard uses {}  limit violations {}  collisions {}",
            summary.final_formation_error, summary.jerk_guard_uses, summary.limit_violations, summary.collisions
        );
        if let Some(c) = summary.min_obstacle_clearance {
            println!("  min obstacle clearance {c:.3} m  obstacle contacts {}", summary.obstacle_contacts);
        }
        if let Some(r) = &summary.regions {
            println!(
                "  regions: {} grown, {} common ({} without the seed), {} failed; Algorithm 1 {} rounds, {} bytes sent",
                r.grown, r.common, r.seed_outside, r.failed, r.rounds, r.bytes_sent
            );
        }
        if sc.cycle.is_some() {
            let tl: Vec<String> =
                summary.formation_timeline.iter().map(|e| format!("{} at {:.2} s", e.formation, e.t)).collect();
            println!("  formations: {}", tl.join(" -> "));
            for sw in &summary.switches {
                let end = sw.t_end.map_or("not finished".to_string(), |t| format!("formed at {t:.2} s"));
                println!("  switch {} -> {}: decided at {:.2} s, {end}", sw.from, sw.to, sw.t_start);
            }
            let m = &summary.time_in_mode;
            println!(
                "  time in mode: consensus {:.2} s, switching {:.2} s, goal seeking {:.2} s; leader braking {} cycles; \
                 plan failures {}; detours {}; decision mismatches {}",
                m.consensus,
                m.switching,
                m.goal_seeking,
                summary.leader_braking,
                summary.path_plan_failures,
                summary.deadlock_detours,
                summary.decision_mismatches
            );
            if let Some([med, p99, max]) = summary.cycle_compute_ms {
                println!(
                    "  cycle compute per agent: median {med:.2} ms, p99 {p99:.2} ms, max {max:.2} ms; {:.0} bytes/agent/cycle",
                    summary.bytes_per_agent_per_cycle
                );
            }
        }
        println!("  wrote {}", out.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Run { scenario, out, reproducible, quiet } => run(&scenario, out, reproducible, quiet),
        Command::Region { scene, json, repeats } => {
            region::region(&scene, json.as_deref(), repeats).map_err(|(code, message)| Failure { code, message })
        }
        Command::Check { scenario, json } => {
            load(&scenario).and_then(|(sc, _)| check::check(&sc, json).map_err(failure))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
