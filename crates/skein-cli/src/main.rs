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
    /// Run many random scenarios of a family in parallel and write runs.csv, report.json and
    /// report.md (methods side by side).
    Batch {
        /// Family: forest, corridor or mixed.
        family: String,
        /// Number of random cases.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Base seed (case i uses a seed derived from it and i).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Methods, comma-separated: framework, consensus (never switch), mpc (planner only).
        #[arg(long, default_value = "framework,consensus,mpc")]
        methods: String,
        /// Output folder (default: runs/batch-<family>-<seed>); replaced atomically.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Leave compute-time columns empty so that the output is byte-identical across runs.
        #[arg(long)]
        reproducible: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Largest team drawn (cases have 4–16 followers).
        #[arg(long, default_value_t = 16)]
        max_agents: usize,
        /// Exit with status 1 if the framework had a collision or a limit violation.
        #[arg(long)]
        require_safe: bool,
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
        summary.cycle_compute_mean_ms = None;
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

#[allow(clippy::too_many_arguments)]
fn batch(
    family: &str,
    runs: usize,
    seed: u64,
    methods: &str,
    out: Option<PathBuf>,
    reproducible: bool,
    quiet: bool,
    max_agents: usize,
    require_safe: bool,
) -> Result<(), Failure> {
    use skein_sim::batch::{self, Family, Method};
    let fam: Family = family.parse().map_err(|m: String| Failure { code: 2, message: m })?;
    let methods: Vec<Method> = methods
        .split(',')
        .map(|m| m.trim().parse())
        .collect::<Result<_, String>>()
        .map_err(|m| Failure { code: 2, message: m })?;
    if !(4..=16).contains(&max_agents) {
        return Err(Failure { code: 2, message: format!("--max-agents must be in 4..=16, got {max_agents}") });
    }
    if runs == 0 || methods.is_empty() {
        return Err(Failure { code: 2, message: "--runs and --methods must not be empty".into() });
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("batch-{family}-{seed}")));
    check_out_path(&out).map_err(bad_input)?;
    let total = (runs * methods.len()) as u64;
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(total) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} batch {msg} [{bar:40}] {pos}/{len} runs, eta {eta}")
            .map_err(failure)?
            .progress_chars("=> "),
    );
    bar.set_message(family.to_string());
    let start = Instant::now();
    let rows = batch::run_batch(fam, runs, seed, &methods, max_agents, reproducible, || bar.inc(1)).map_err(failure)?;
    bar.finish_and_clear();
    let reports = batch::report(&rows, &methods);
    let mut csv = String::from(batch::CSV_HEADER);
    csv.push('\n');
    for r in &rows {
        csv.push_str(&r.csv());
        csv.push('\n');
    }
    let md = batch::report_markdown(fam, runs, seed, &reports);
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "family": fam, "runs": runs, "seed": seed,
        "wall_time": if reproducible { None } else { Some(start.elapsed().as_secs_f64()) },
        "methods": reports,
    }))
    .map_err(failure)?;
    let mut files =
        vec![("runs.csv".into(), csv), ("report.json".into(), json + "\n"), ("report.md".into(), md.clone())];
    // Every case as a scenario file, so any row can be re-run alone with `skein run`.
    for i in 0..runs {
        for m in &methods {
            let case = batch::generate(fam, seed, i, *m, max_agents);
            files.push((format!("case-{i:04}-{}.toml", m.as_str()), case.toml));
        }
    }
    skein_sim::output::write_files(&out, &files).map_err(failure)?;
    if !quiet {
        println!("{md}");
        println!("{} runs in {:.1} s; wrote {}", rows.len(), start.elapsed().as_secs_f64(), out.display());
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
        Command::Batch { family, runs, seed, methods, out, reproducible, quiet, max_agents, require_safe } => {
            batch(&family, runs, seed, &methods, out, reproducible, quiet, max_agents, require_safe)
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
