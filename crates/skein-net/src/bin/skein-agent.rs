//! `skein-agent`: one agent of a team as its own process over Zenoh — the program for a
//! vehicle's computer. The same node as `skein agent`, built from skein-net alone, so it links
//! the pure core, the scenario parser and the network runtime, and none of the simulator's
//! plotting and reporting code (`cargo build --release -p skein-net --bin skein-agent`).
//!
//! Exit codes: 0 the world ended the run, 2 bad input (file, arguments), 1 any other failure,
//! 3 an injected crash (the scenario's `[faults]`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use skein_core::graph::AgentId;
use skein_net::{run_agent, run_name, AgentExit, AgentNodeOptions, Endpoints, NetError};
use skein_sim::Scenario;

/// One agent over Zenoh (docs/network.md).
#[derive(Parser)]
#[command(name = "skein-agent", version, about = "One skein agent over Zenoh, for a vehicle's computer")]
struct Args {
    /// Scenario file (TOML), the same for every process.
    #[arg(long)]
    scenario: PathBuf,
    /// This agent's id (1..=N).
    #[arg(long)]
    id: u32,
    /// A restarted process: join at the first world step at or after this time (s).
    #[arg(long)]
    rejoin_at: Option<f64>,
    /// Run name: the key prefix skein/RUN/ (default: the scenario's name).
    #[arg(long)]
    run_name: Option<String>,
    /// Loopback mesh: the world listens on 127.0.0.1:PORT_BASE, agent i on PORT_BASE + i.
    #[arg(long, default_value_t = 7600)]
    port_base: u16,
    /// Listen on these endpoints instead of the loopback mesh (e.g. tcp/0.0.0.0:7447). Repeatable.
    #[arg(long)]
    listen: Vec<String>,
    /// Dial these endpoints instead of the loopback mesh (e.g. tcp/192.168.1.10:7447). Repeatable.
    #[arg(long)]
    connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// How long opening a session waits for its peers, ms.
    #[arg(long, default_value_t = 15000)]
    connect_timeout_ms: u64,
    /// How long a step waits for the neighbours' messages of the step before, ms.
    #[arg(long, default_value_t = 100)]
    message_deadline_ms: u64,
    /// How long without a tick from the world before giving up, ms.
    #[arg(long, default_value_t = 10000)]
    world_timeout_ms: u64,
    /// The team's keys: a folder from `skein keys init` (roster.toml and `agent-<id>.key`).
    #[arg(long)]
    keys: Option<PathBuf>,
    /// The loopback mesh over QUIC (TLS 1.3 with mutual authentication by the team's
    /// certificates; needs --keys) instead of TCP.
    #[arg(long, requires = "keys")]
    quic: bool,
    /// No signatures: anyone on the network can forge any message (debugging only).
    #[arg(long, conflicts_with = "keys")]
    insecure: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let sc = match std::fs::read_to_string(&args.scenario)
        .map_err(|e| format!("{}: cannot read: {e}", args.scenario.display()))
        .and_then(|text| Scenario::from_toml_str(&text, &args.scenario).map_err(|e| e.to_string()))
    {
        Ok(sc) => sc,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let n = sc.n() as u32;
    if args.id == 0 || args.id > n {
        eprintln!("error: --id {}: the scenario has agents 1..={n}", args.id);
        return ExitCode::from(2);
    }
    let security = match skein_net::security::select(args.keys.as_deref(), args.insecure, n as usize, args.id) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let endpoints = Endpoints {
        port_base: args.port_base,
        listen: args.listen,
        connect: args.connect,
        zenoh_config: args.zenoh_config,
        connect_timeout_ms: args.connect_timeout_ms,
        quic: args.quic,
        keys: args.keys.clone(),
    };
    let opts = AgentNodeOptions {
        run: run_name(&sc.name, args.run_name.as_deref()),
        net: endpoints.config(args.id, n, args.rejoin_at.is_some()),
        scenario: sc,
        id: AgentId(args.id),
        message_deadline: Duration::from_millis(args.message_deadline_ms),
        world_timeout: Duration::from_millis(args.world_timeout_ms),
        rejoin_at: args.rejoin_at,
        security,
    };
    match run_agent(opts) {
        Ok(AgentExit::Finished) => ExitCode::SUCCESS,
        Ok(AgentExit::Crashed(t)) => {
            eprintln!("agent {}: injected crash at t = {t:.3} s", args.id);
            ExitCode::from(3)
        }
        Err(e @ (NetError::Usage(_) | NetError::Config(_))) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
