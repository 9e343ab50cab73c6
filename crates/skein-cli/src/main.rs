//! `skein`: run and check formation-flight scenarios.
//!
//! Exit codes: 0 success, 2 bad input (scenario file, arguments), 1 any other failure.

// The doc comments of the argument structs are clap's `--help` texts, where `<run>` is a
// placeholder the user reads, not an HTML tag.
#![allow(rustdoc::invalid_html_tags)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use skein_sim::folder::{folder_name, OwnedFolder};
use skein_sim::output::{check_out_path, OutputError, RunWriter};
use skein_sim::Scenario;

mod check;
#[cfg(feature = "zenoh")]
mod net;
mod progress;
mod region;
mod study;

#[derive(Parser)]
#[command(name = "skein", version, about = "Distributed formation flight of rotorcraft swarms (Zhou et al.)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write a run folder (trajectory.csv, events.jsonl, summary.json, pictures).
    #[command(
        after_help = "Examples:\n  skein run scenarios/paper.toml                      # the paper's experiment, into runs/paper\n  skein run scenarios/forest16.toml --loss 0.1 --out runs/lossy\n  skein run scenarios/paper.toml --transport zenoh    # one process per agent over Zenoh"
    )]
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
        /// How the agents talk: "inproc" (every agent in this process) or "zenoh" (the world
        /// here, one agent process each, over Zenoh on loopback).
        #[arg(long, default_value = "inproc")]
        transport: String,
        /// Also write run.mcap (Foxglove's schemas: vehicles, obstacles, regions, plans, fields of
        /// view, ‖v‖/‖a‖/‖j‖ and formation error, events) to open in Foxglove.
        #[arg(long)]
        mcap: bool,
        #[command(flatten)]
        faults: FaultFlags,
        #[command(flatten, next_help_heading = "Zenoh transport (only with --transport zenoh)")]
        zenoh: ZenohFlags,
        #[command(flatten, next_help_heading = "Zenoh transport (only with --transport zenoh)")]
        world: WorldFlags,
        #[command(flatten, next_help_heading = "Zenoh transport (only with --transport zenoh)")]
        agent: AgentFlags,
    },
    /// Run one agent as its own process over Zenoh (one per drone computer).
    #[cfg(feature = "zenoh")]
    #[command(
        after_help = "Examples:\n  skein agent --scenario scenarios/paper.toml --id 2                 # loopback mesh from port 7600\n  skein agent --scenario scenarios/paper.toml --id 2 --connect tcp/192.168.1.10:7447"
    )]
    Agent {
        /// Scenario file (TOML), the same for every process.
        #[arg(long)]
        scenario: PathBuf,
        /// This agent's id (1..=N).
        #[arg(long)]
        id: u32,
        #[command(flatten)]
        faults: FaultFlags,
        #[command(flatten, next_help_heading = "Zenoh")]
        zenoh: ZenohFlags,
        #[command(flatten, next_help_heading = "Zenoh")]
        agent: AgentFlags,
        /// A restarted process: join at the first world step at or after this time (s).
        #[arg(long)]
        rejoin_at: Option<f64>,
    },
    /// Run the simulated plant and sensors for agent processes over Zenoh (software in the
    /// loop) and write the run folder.
    #[cfg(feature = "zenoh")]
    #[command(
        after_help = "Examples:\n  skein world --scenario scenarios/paper.toml                # then one `skein agent` per id\n  skein world --scenario scenarios/paper.toml --listen tcp/0.0.0.0:7447 --speed 0"
    )]
    World {
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// Run folder to write (default: runs/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Null the wall-clock fields of summary.json.
        #[arg(long)]
        reproducible: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Also write run.mcap (see `skein run --mcap`).
        #[arg(long)]
        mcap: bool,
        #[command(flatten)]
        faults: FaultFlags,
        #[command(flatten, next_help_heading = "Zenoh")]
        zenoh: ZenohFlags,
        #[command(flatten, next_help_heading = "Zenoh")]
        world: WorldFlags,
    },
    /// Grow one obstacle-free convex region (IRIS) per seed of a region scene (convex-region-boxes/v1 JSON).
    #[command(
        after_help = "Examples:\n  skein region scenarios/regions/box6_3d.json\n  skein region scenarios/regions/box50_4d.json --json regions.json --repeats 1"
    )]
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
    /// Export a run folder for flight: `crazyswarm2` writes one piecewise-polynomial trajectory
    /// per Crazyflie (Crazyswarm2's uploadTrajectory format), crazyflies.yaml, fly.py.
    #[command(
        after_help = "Examples:\n  skein export crazyswarm2 runs/paper --out runs/paper-cf\n  skein export crazyswarm2 runs/forest16 --out cf --max-error 0.005"
    )]
    Export {
        /// Format: crazyswarm2.
        format: String,
        /// The run folder (written by `skein run`).
        run: PathBuf,
        /// Folder to write (default: <RUN>-crazyswarm2); replaced atomically if skein wrote it.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Largest position error of the fitted polynomials against the simulated flight, m.
        #[arg(long, default_value_t = 0.01)]
        max_error: f64,
        /// Most polynomial pieces per upload (the Crazyflie's trajectory memory holds about 31).
        #[arg(long, default_value_t = 31)]
        max_pieces: usize,
    },
    /// Run many random scenarios of a family in parallel and write runs.csv, report.json and
    /// report.md (methods side by side).
    #[command(
        after_help = "Examples:\n  skein batch mixed --runs 20 --seed 7               # 20 cases x 4 methods, a few minutes on 2 cores\n  skein batch doorway --runs 50 --methods framework,mpc --out runs/doors\n  skein batch rooms --runs 100 --methods framework --clearance 0.05"
    )]
    Batch {
        /// Family: forest, corridor, mixed, trap, doorway, rooms or large.
        family: String,
        /// Number of random cases.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Base seed (case i uses a seed derived from it and i).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Methods, comma-separated: framework, paper (the paper's cycle: no route guidance),
        /// consensus (never switch), mpc (planner only).
        #[arg(long, default_value = "framework,paper,consensus,mpc")]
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
        /// Largest team drawn (cases have 4–16 followers; `large` 24–64) [default: 16; 64 for large].
        #[arg(long)]
        max_agents: Option<usize>,
        /// The planners' obstacle clearance beyond the vehicle radius, m, in [0, 1] (every
        /// case's `planner.clearance`) [default: the scenario default, 0.01].
        #[arg(long)]
        clearance: Option<f64>,
        /// Exit with status 1 if the framework had a collision or a limit violation.
        #[arg(long)]
        require_safe: bool,
        /// Take the runs an interrupted batch of the same family, seed and options already
        /// finished from its journal (<out>.journal.jsonl) instead of flying them again.
        #[arg(long)]
        resume: bool,
    },
    /// Safety under network faults: seeded runs of one scenario over a grid of message loss ×
    /// delay (in-process); writes runs.csv, report.json and report.md.
    #[command(
        after_help = "Examples:\n  skein faults scenarios/paper.toml --runs 10        # 10 runs per cell of the default grid\n  skein faults scenarios/forest16.toml --loss 0,0.2 --delay 0,0.02 --runs 20 --resume"
    )]
    Faults {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Runs per cell.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Loss probabilities, comma-separated.
        #[arg(long, default_value = "0.1,0.2,0.3")]
        loss: String,
        /// Delays (s), comma-separated (default 0, 0.1, 0.3; with the MPC cycle any delay of a
        /// control step or more holds every commit, and is warned about).
        #[arg(long)]
        delay: Option<String>,
        /// Base seed of the fault draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder (default: runs/faults-<scenario name>); replaced atomically.
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Exit with status 1 if any run had a contact or a limit violation.
        #[arg(long)]
        require_safe: bool,
        /// Continue an interrupted study: take the runs already in `<out>.journal.jsonl` (written
        /// as each run finishes) and fly only the others. Without it the journal starts afresh.
        #[arg(long)]
        resume: bool,
    },
    /// Validate a scenario and print what the controller will use.
    #[command(
        after_help = "Examples:\n  skein check scenarios/paper.toml\n  skein check scenarios/forest16.toml --json | python3 -m json.tool"
    )]
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Print a JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Make the team's keys: a roster (public keys) and one private key per process.
    #[cfg(feature = "zenoh")]
    #[command(
        after_help = "Examples:\n  skein keys init --scenario scenarios/paper.toml --out keys/paper\n  skein agent --scenario scenarios/paper.toml --id 2 --keys keys/paper   # on drone 2\n\nCopy roster.toml, team.key and ca.pem to every computer, and each process's own files (world.key, world.tls.pem, world.tls.key; agent-<i>.key, agent-<i>.tls.pem, agent-<i>.tls.key) only to its own. quic/ endpoints (or --quic) use the certificates: TLS 1.3 links with mutual authentication."
    )]
    Keys {
        #[command(subcommand)]
        action: KeysAction,
    },
}

/// `skein keys` actions.
#[cfg(feature = "zenoh")]
#[derive(Subcommand)]
enum KeysAction {
    /// Write roster.toml and world.key, agent-1.key, … (0600) into a new or empty folder.
    Init {
        /// Scenario file (TOML): the team size.
        #[arg(long)]
        scenario: PathBuf,
        /// Folder to write (refused if it already holds a roster or keys).
        #[arg(long)]
        out: PathBuf,
    },
}

/// Faults injected on top of the scenario's `[faults]` (both transports).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FaultFlags {
    /// Message loss probability per message and link (i.i.d.), 0–1.
    #[arg(long)]
    pub loss: Option<f64>,
    /// Extra delay of every message, s.
    #[arg(long)]
    pub delay: Option<f64>,
    /// Extra uniform delay in [0, jitter], s.
    #[arg(long)]
    pub jitter: Option<f64>,
    /// An agent crash: ID@T (crash at T s) or ID@T+D (restart D s later). Repeatable.
    #[arg(long)]
    pub crash: Vec<String>,
    /// An agent that stops publishing: ID@T or ID@T+D. Repeatable.
    #[arg(long)]
    pub silent: Vec<String>,
}

/// Where the Zenoh processes meet (every Zenoh subcommand).
#[derive(clap::Args, Debug, Clone)]
pub struct ZenohFlags {
    /// Run name: the key prefix skein/<run>/ (default: the scenario's name).
    #[arg(long)]
    pub run_name: Option<String>,
    /// Loopback mesh: the world listens on 127.0.0.1:<port-base>, agent i on <port-base>+i
    /// (default: `run` picks free ports and prints them; `world` and `agent` use 7600, so that
    /// processes started apart agree).
    #[arg(long)]
    pub port_base: Option<u16>,
    /// Listen on these endpoints instead of the loopback mesh (e.g. tcp/0.0.0.0:7447). Repeatable.
    #[arg(long)]
    pub listen: Vec<String>,
    /// Dial these endpoints instead of the loopback mesh (e.g. tcp/192.168.1.10:7447). Repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// How long opening a session waits for its peers, ms.
    #[arg(long, default_value_t = 15000)]
    pub connect_timeout_ms: u64,
    /// How long the world waits for an agent's command before the failsafe flies it (and, ×5,
    /// how long an agent waits for the world), ms.
    #[arg(long, default_value_t = 2000)]
    pub command_timeout_ms: u64,
    /// The team's keys: a folder from `skein keys init` (roster.toml and this process's own
    /// .key file). `skein run --transport zenoh` makes throwaway keys when not given.
    #[arg(long)]
    pub keys: Option<PathBuf>,
    /// No signatures: anyone on the network can forge any message (debugging only).
    #[arg(long, conflicts_with = "keys")]
    pub insecure: bool,
    /// The loopback mesh over QUIC: TLS 1.3 links with mutual authentication by the team's
    /// certificates (from --keys, or the throwaway keys of `run`) instead of TCP. For links
    /// between machines give quic/ endpoints with --listen/--connect.
    #[arg(long, conflicts_with = "insecure")]
    pub quic: bool,
}

/// The world process's own flags.
#[derive(clap::Args, Debug, Clone)]
pub struct WorldFlags {
    /// Simulated seconds per wall-clock second (1 = real time, 0 = unpaced).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

/// An agent process's own flags.
#[derive(clap::Args, Debug, Clone)]
pub struct AgentFlags {
    /// How long a step waits for the neighbours' messages of the step before, ms.
    #[arg(long, default_value_t = 100)]
    pub message_deadline_ms: u64,
}

/// Everything the Zenoh code needs, assembled from the subcommand's flags.
#[derive(Debug, Clone)]
pub struct NetFlags {
    /// See [`ZenohFlags`].
    pub run_name: Option<String>,
    /// 0: pick free ports (`run` only).
    pub port_base: u16,
    /// See [`ZenohFlags`].
    pub listen: Vec<String>,
    /// See [`ZenohFlags`].
    pub connect: Vec<String>,
    /// See [`ZenohFlags`].
    pub zenoh_config: Option<PathBuf>,
    /// See [`ZenohFlags`].
    pub connect_timeout_ms: u64,
    /// See [`WorldFlags`].
    pub speed: f64,
    /// See [`ZenohFlags`].
    pub command_timeout_ms: u64,
    /// See [`AgentFlags`].
    pub message_deadline_ms: u64,
    /// See [`ZenohFlags`].
    pub keys: Option<PathBuf>,
    /// See [`ZenohFlags`].
    pub insecure: bool,
    /// See [`ZenohFlags`].
    pub quic: bool,
    /// Also write run.mcap (`--mcap`; the world's run folder).
    pub mcap: bool,
}

/// The loopback port base of processes started apart.
pub const DEFAULT_PORT_BASE: u16 = 7600;

impl NetFlags {
    fn new(z: ZenohFlags, world: Option<WorldFlags>, agent: Option<AgentFlags>, default_port: u16) -> Self {
        Self {
            run_name: z.run_name,
            port_base: z.port_base.unwrap_or(default_port),
            listen: z.listen,
            connect: z.connect,
            zenoh_config: z.zenoh_config,
            connect_timeout_ms: z.connect_timeout_ms,
            speed: world.map_or(1.0, |w| w.speed),
            command_timeout_ms: z.command_timeout_ms,
            message_deadline_ms: agent.map_or(100, |a| a.message_deadline_ms),
            keys: z.keys,
            insecure: z.insecure,
            quic: z.quic,
            mcap: false,
        }
    }
}

impl FaultFlags {
    /// Applies the flags to the scenario's faults (validated like the file).
    pub fn apply(&self, sc: &mut Scenario) -> Result<(), Failure> {
        use skein_sim::faults::{AgentFault, AgentFaultKind};
        let f = &mut sc.faults;
        if let Some(v) = self.loss {
            f.loss = v;
        }
        if let Some(v) = self.delay {
            f.delay = v;
        }
        if let Some(v) = self.jitter {
            f.jitter = v;
        }
        for (list, kind, flag) in
            [(&self.crash, AgentFaultKind::Crash, "--crash"), (&self.silent, AgentFaultKind::Silent, "--silent")]
        {
            for spec in list {
                let bad = || bad_input(format!("{flag} {spec}: expected ID@T or ID@T+D (e.g. 3@8.0+4.0)"));
                let (id, rest) = spec.split_once('@').ok_or_else(bad)?;
                let (at, restart) = match rest.split_once('+') {
                    Some((a, d)) => (a, Some(d.trim().parse::<f64>().map_err(|_| bad())?)),
                    None => (rest, None),
                };
                f.agents.push(AgentFault {
                    id: id.trim().parse().map_err(|_| bad())?,
                    at: at.trim().parse().map_err(|_| bad())?,
                    kind,
                    restart_after: restart,
                });
            }
        }
        let n = sc.n();
        sc.faults.validate(n).map_err(|(field, message)| bad_input(format!("{field}: {message}")))
    }
}

/// A failure with its exit code.
pub struct Failure {
    code: u8,
    message: String,
}

/// A bad-input failure (exit code 2).
pub fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure { code: 2, message: e.to_string() }
}

/// Any other failure (exit code 1).
pub fn failure(e: impl std::fmt::Display) -> Failure {
    Failure { code: 1, message: e.to_string() }
}

fn load(path: &Path) -> Result<(Scenario, String), Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| bad_input(format!("{}: cannot read: {e}", path.display())))?;
    let sc = Scenario::from_toml_str(&text, path).map_err(bad_input)?;
    Ok((sc, text))
}

/// A progress bar over the simulated steps of `sc` (hidden when `quiet`).
pub fn progress_bar(sc: &Scenario, quiet: bool) -> Result<ProgressBar, Failure> {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(sc.steps() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {percent:>3}% sim {prefix} eta {eta}")
            .map_err(failure)?
            .progress_chars("=> "),
    );
    bar.set_message(sc.name.clone());
    Ok(bar)
}

#[allow(clippy::too_many_arguments)]
fn run(
    scenario: &Path,
    out: Option<PathBuf>,
    reproducible: bool,
    quiet: bool,
    transport: &str,
    faults: &FaultFlags,
    net: &NetFlags,
) -> Result<(), Failure> {
    let (mut sc, text) = load(scenario)?;
    faults.apply(&mut sc)?;
    let out = out.unwrap_or_else(|| default_out(&sc.name, ""));
    check_out_path(&out).map_err(bad_input)?;
    match transport {
        "inproc" => {}
        #[cfg(feature = "zenoh")]
        "zenoh" => return net::run_zenoh(scenario, &sc, &text, &out, reproducible, quiet, faults, net),
        other => {
            return Err(bad_input(format!(
                "--transport must be \"inproc\"{}, got \"{other}\"",
                if cfg!(feature = "zenoh") { " or \"zenoh\"" } else { " (this build has no zenoh feature)" }
            )))
        }
    }
    let (folder, mut sink) = open_run_folder(&out, quiet, net.mcap.then_some(&sc))?;
    let bar = progress_bar(&sc, quiet)?;
    let period = sc.control_period();
    let start = Instant::now();
    let summary = skein_sim::run(&sc, &mut sink, |done, _total| {
        bar.set_position(done as u64);
        bar.set_prefix(format!("{:.1} s", done as f64 * period));
    });
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    report_run(&sc, &text, folder, sink, summary, wall, reproducible, quiet, &[])
}

/// `skein export FORMAT RUN`: fits, checks, writes the folder and prints what it did.
fn export(format: &str, run: &Path, out: Option<PathBuf>, max_error: f64, max_pieces: usize) -> Result<(), Failure> {
    use skein_sim::export::{ExportError, ExportSettings};
    if format != "crazyswarm2" {
        return Err(bad_input(format!("export format must be \"crazyswarm2\", got \"{format}\"")));
    }
    let settings = ExportSettings { max_error, max_pieces, ..ExportSettings::default() };
    let start = Instant::now();
    let e = skein_sim::export::export(run, &settings).map_err(|e| match e {
        ExportError::Io { .. } => failure(e),
        _ => bad_input(e),
    })?;
    let out = out.unwrap_or_else(|| {
        let name = run.file_name().map_or("run".into(), |n| n.to_string_lossy().into_owned());
        run.with_file_name(format!("{name}-crazyswarm2"))
    });
    check_out_path(&out).map_err(bad_input)?;
    skein_sim::output::write_files(&out, "export", &skein_sim::export::files(&e)).map_err(output_error)?;
    let worst = e.vehicles.iter().map(|v| v.max_error).fold(0.0, f64::max);
    let pieces: Vec<String> = e
        .vehicles
        .iter()
        .map(|v| v.uploads.iter().map(|p| p.pieces.len().to_string()).collect::<Vec<_>>().join("+"))
        .collect();
    println!(
        "{}: {} vehicles, {} upload(s), pieces per vehicle {}; position error ≤ {:.4} m (bound {}), closest pair {:.3} m; {:.2} s",
        out.display(),
        e.vehicles.len(),
        e.splits.len() + 1,
        pieces.join(" "),
        worst,
        settings.max_error,
        e.min_pair_distance,
        start.elapsed().as_secs_f64()
    );
    if e.time_scale > 1.0 {
        println!(
            "  flown {:.3} times slower than simulated (the same paths, all vehicles alike): the polynomials cannot follow the planner's jerk steps and would exceed a limit at full speed",
            e.time_scale
        );
    }
    Ok(())
}

/// `runs/<prefix><scenario name as a folder name>`: a scenario's name never makes a path.
pub fn default_out(name: &str, prefix: &str) -> PathBuf {
    PathBuf::from("runs").join(folder_name(&format!("{prefix}{name}")))
}

fn output_error(e: OutputError) -> Failure {
    match e {
        OutputError::NotOurs { .. } | OutputError::BadPath(_) => bad_input(e),
        _ => failure(e),
    }
}

/// Starts writing the run folder `out` (before the run, so that a folder that may not be
/// replaced is refused before any time is spent) with its streaming writer.
/// With `mcap`, the writer records run.mcap too.
pub fn open_run_folder(out: &Path, quiet: bool, mcap: Option<&Scenario>) -> Result<(OwnedFolder, RunWriter), Failure> {
    if cfg!(not(feature = "mcap")) && mcap.is_some() {
        return Err(bad_input("--mcap: this build of skein has no mcap feature (build it with --features mcap)"));
    }
    let folder = OwnedFolder::create(out, "run").map_err(output_error)?;
    note_cleaned(&folder, quiet);
    #[allow(unused_mut)] // written to only with the mcap feature
    let mut writer = RunWriter::new(&folder).map_err(failure)?;
    #[cfg(feature = "mcap")]
    if let Some(sc) = mcap {
        writer.record_mcap(&folder, sc).map_err(failure)?;
    }
    Ok((folder, writer))
}

fn note_cleaned(folder: &OwnedFolder, quiet: bool) {
    if !quiet {
        for p in folder.cleaned() {
            eprintln!("removed {}, the temporary folder of a skein run that did not finish", p.display());
        }
    }
}

/// Writes the run folder (plus `extra` files) and prints the run's numbers.
#[allow(clippy::too_many_arguments)]
pub fn report_run(
    sc: &Scenario,
    text: &str,
    folder: OwnedFolder,
    sink: RunWriter,
    mut summary: skein_sim::RunSummary,
    wall: f64,
    reproducible: bool,
    quiet: bool,
    extra: &[(String, String)],
) -> Result<(), Failure> {
    summary.wall_time = if reproducible { None } else { Some(wall) };
    if reproducible {
        summary.cycle_compute_ms = None;
        summary.cycle_compute_mean_ms = None;
    }
    let out = folder.out().to_path_buf();
    sink.finish(&folder, text, sc, &summary, extra).map_err(failure)?;
    folder.commit().map_err(output_error)?;
    if !quiet {
        println!(
            "{}: {:.1} s simulated in {:.3} s ({:.0}x real time)",
            sc.name,
            summary.sim_time,
            wall,
            summary.sim_time / wall.max(1e-9)
        );
        let leader = if summary.leader_targets_reached != summary.targets_reached {
            format!(" (the virtual leader {}/{})", summary.leader_targets_reached, summary.targets_total)
        } else {
            String::new()
        };
        println!(
            "  {}: the team reached targets {}/{}{leader}{}",
            if summary.success { "success" } else { "no success" },
            summary.targets_reached,
            summary.targets_total,
            summary.time_to_goal.map_or(String::new(), |t| format!(", the last at {t:.2} s")),
        );
        for t in summary.targets.iter().filter(|t| t.team.goal_moved.is_some()) {
            let by = t.team.goal_moved.unwrap_or(0.0);
            println!(
                "  target {}: a goal around it lay in a known obstacle; the team's placement moved {by:.2} m",
                t.index + 1
            );
        }
        println!(
            "  min pair distance {:.3} m (2r = {:.3})  max |v|/v_max {:.3}  |a|/a_max {:.3}  |j|/j_max {:.3}",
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
            if summary.braked_for_stops > 0 {
                println!(
                    "  braked for stops: {} (a plan ran into a silent neighbour's predicted stop, or into a plan braked onto)",
                    summary.braked_for_stops
                );
            }
            if summary.slow_links > 0 {
                println!(
                    "  slow links: {} (state reports arrived later than the cycle is timed for: raise timing.link_delay, \
                     see the link_slow events and docs/cycle.md \"Timing\")",
                    summary.slow_links
                );
            }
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
    // `skein check x | head`: a closed pipe ends the process quietly, as for any Unix tool,
    // instead of a panic in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Run { scenario, out, reproducible, quiet, transport, mcap, faults, zenoh, world, agent } => {
            let mut net = NetFlags::new(zenoh, Some(world), Some(agent), 0);
            net.mcap = mcap;
            run(&scenario, out, reproducible, quiet, &transport, &faults, &net)
        }
        #[cfg(feature = "zenoh")]
        Command::Agent { scenario, id, faults, zenoh, agent, rejoin_at } => load(&scenario).and_then(|(mut sc, _)| {
            faults.apply(&mut sc)?;
            let net = NetFlags::new(zenoh, None, Some(agent), DEFAULT_PORT_BASE);
            net::agent(&sc, id, &net, rejoin_at)
        }),
        #[cfg(feature = "zenoh")]
        Command::World { scenario, out, reproducible, quiet, mcap, faults, zenoh, world } => {
            let mut net = NetFlags::new(zenoh, Some(world), None, DEFAULT_PORT_BASE);
            net.mcap = mcap;
            load(&scenario).and_then(|(mut sc, text)| {
                faults.apply(&mut sc)?;
                let out = out.unwrap_or_else(|| default_out(&sc.name, ""));
                check_out_path(&out).map_err(bad_input)?;
                net::world(&sc, &text, &out, reproducible, quiet, &net, None)
            })
        }
        Command::Export { format, run, out, max_error, max_pieces } => export(&format, &run, out, max_error, max_pieces),
        Command::Region { scene, json, repeats } => {
            region::region(&scene, json.as_deref(), repeats).map_err(|(code, message)| Failure { code, message })
        }
        Command::Batch {
            family,
            runs,
            seed,
            methods,
            out,
            reproducible,
            quiet,
            max_agents,
            clearance,
            require_safe,
            resume,
        } => study::batch(&family, runs, seed, &methods, out, reproducible, quiet, max_agents, clearance, require_safe, resume),
        Command::Faults { scenario, runs, loss, delay, seed, out, quiet, require_safe, resume } => {
            study::faults_study(&scenario, runs, &loss, delay.as_deref(), seed, out, quiet, require_safe, resume)
        }
        Command::Check { scenario, json } => {
            load(&scenario).and_then(|(sc, _)| check::check(&sc, json).map_err(failure))
        }
        #[cfg(feature = "zenoh")]
        Command::Keys { action: KeysAction::Init { scenario, out } } => load(&scenario).and_then(|(sc, _)| {
            let roster = skein_net::security::init_keys(&out, &sc.name, sc.n()).map_err(|e| match e {
                skein_net::security::SecurityError::Exists(_) => bad_input(e),
                _ => failure(e),
            })?;
            println!(
                "wrote {}: roster.toml and ca.pem (public: every computer), team.key (0600: every computer of the team), world.key and agent-1.key … agent-{n}.key with their .tls.pem/.tls.key (private, 0600: each to its own computer only); {roster:?}",
                out.display(),
                n = sc.n()
            );
            Ok(())
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
