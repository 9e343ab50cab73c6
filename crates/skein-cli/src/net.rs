//! `skein agent`, `skein world` and `skein run --transport zenoh`.

use std::path::Path;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

use skein_core::graph::AgentId;
use skein_net::{AgentExit, AgentNodeOptions, Endpoints, NetConfig, WorldOptions};
use skein_sim::faults::AgentFaultKind;
use skein_sim::Scenario;

use crate::{bad_input, failure, open_run_folder, progress_bar, report_run, Failure, FaultFlags, NetFlags};

/// Exit code of an agent process that crashed on purpose (an injected fault).
pub const CRASH_EXIT: u8 = 3;

fn config(net: &NetFlags, me: u32, n: u32, dial_all: bool) -> NetConfig {
    Endpoints {
        port_base: net.port_base,
        listen: net.listen.clone(),
        connect: net.connect.clone(),
        zenoh_config: net.zenoh_config.clone(),
        connect_timeout_ms: net.connect_timeout_ms,
        quic: net.quic,
        keys: net.keys.clone(),
    }
    .config(me, n, dial_all)
}

fn run_name(sc: &Scenario, net: &NetFlags) -> String {
    skein_net::run_name(&sc.name, net.run_name.as_deref())
}

fn net_failure(e: skein_net::NetError) -> Failure {
    match e {
        skein_net::NetError::Usage(_) | skein_net::NetError::Config(_) => bad_input(e),
        _ => failure(e),
    }
}

/// `skein agent`.
pub fn agent(sc: &Scenario, id: u32, net: &NetFlags, rejoin_at: Option<f64>) -> Result<(), Failure> {
    let n = sc.n() as u32;
    if id == 0 || id > n {
        return Err(bad_input(format!("--id {id}: the scenario has agents 1..={n}")));
    }
    let opts = AgentNodeOptions {
        scenario: sc.clone(),
        id: AgentId(id),
        run: run_name(sc, net),
        net: config(net, id, n, rejoin_at.is_some()),
        message_deadline: Duration::from_millis(net.message_deadline_ms),
        world_timeout: Duration::from_millis(net.command_timeout_ms.max(1000) * 5),
        rejoin_at,
        security: skein_net::security::select(net.keys.as_deref(), net.insecure, n as usize, id).map_err(bad_input)?,
    };
    match skein_net::run_agent(opts).map_err(net_failure)? {
        AgentExit::Finished => Ok(()),
        AgentExit::Crashed(t) => {
            eprintln!("agent {id}: injected crash at t = {t:.3} s");
            std::process::exit(i32::from(CRASH_EXIT));
        }
    }
}

/// `skein world` (and the world part of `skein run --transport zenoh`).
pub fn world(
    sc: &Scenario,
    text: &str,
    out: &Path,
    reproducible: bool,
    quiet: bool,
    net: &NetFlags,
    children: Option<&mut Vec<(u32, Child)>>,
) -> Result<(), Failure> {
    // (children: processes to stop if the world fails; `skein run` stops its own.)
    let n = sc.n() as u32;
    let opts = WorldOptions {
        scenario: sc.clone(),
        run: run_name(sc, net),
        net: config(net, 0, n, false),
        speed: net.speed.max(0.0),
        command_timeout: Duration::from_millis(net.command_timeout_ms),
        startup_timeout: Duration::from_millis(net.connect_timeout_ms.max(5000) * 2),
        security: skein_net::security::select(net.keys.as_deref(), net.insecure, n as usize, 0).map_err(bad_input)?,
    };
    let (folder, mut sink) = open_run_folder(out, quiet, net.mcap.then_some(sc))?;
    let bar = progress_bar(sc, quiet)?;
    let period = sc.control_period();
    let start = Instant::now();
    let result = skein_net::run_world(&opts, &mut sink, |done, _| {
        bar.set_position(done as u64);
        bar.set_prefix(format!("{:.1} s", done as f64 * period));
    });
    bar.finish_and_clear();
    let (summary, netsum) = match result {
        Ok(x) => x,
        Err(e) => {
            if let Some(ch) = children {
                for (_, c) in ch.iter_mut() {
                    let _ = c.kill();
                }
            }
            return Err(net_failure(e));
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let mut netjson = serde_json::to_value(&netsum).map_err(failure)?;
    if reproducible {
        // Wall-clock numbers differ run to run; the reproducible folder leaves them out.
        // The drop counts stay: they are what the receivers refused (0 on an undisturbed run).
        netjson = serde_json::json!({
            "transport": "zenoh",
            "garbage": netsum.garbage,
            "dropped": netsum.dropped,
        });
    }
    let extra = vec![("network.json".to_string(), serde_json::to_string_pretty(&netjson).map_err(failure)? + "\n")];
    if !quiet {
        let f = |l: &Option<skein_net::world_node::LatencyStats>| {
            l.map_or("n/a".to_string(), |l| format!("median {:.3} ms, p99 {:.3} ms", l.median_ms, l.p99_ms))
        };
        println!(
            "  zenoh: state messages {}; hyperplane rounds {}; tick→command {}; late commands {}, late messages {}, dropped {} {:?}, agents lost {}",
            f(&netsum.state_message),
            f(&netsum.hyperplane_round),
            f(&netsum.tick_to_command),
            netsum.late_commands,
            netsum.late_messages,
            netsum.garbage,
            netsum.dropped,
            netsum.agents_lost
        );
    }
    report_run(sc, text, folder, sink, summary, wall, reproducible, quiet, &extra)
}

/// A throwaway keys folder, removed (with only the files `keys init` wrote) when dropped.
struct TempKeys(std::path::PathBuf);

impl Drop for TempKeys {
    fn drop(&mut self) {
        for name in std::fs::read_dir(&self.0).into_iter().flatten().flatten().map(|e| e.file_name()) {
            let s = name.to_string_lossy();
            if s == "roster.toml" || s == "ca.pem" || s.ends_with(".key") || s.ends_with(".tls.pem") {
                let _ = std::fs::remove_file(self.0.join(&name));
            }
        }
        let _ = std::fs::remove_dir(&self.0);
    }
}

/// `skein run --transport zenoh`: this process is the world; one child process per agent.
#[allow(clippy::too_many_arguments)]
pub fn run_zenoh(
    scenario: &Path,
    sc: &Scenario,
    text: &str,
    out: &Path,
    reproducible: bool,
    quiet: bool,
    faults: &FaultFlags,
    net: &NetFlags,
) -> Result<(), Failure> {
    let n = sc.n() as u32;
    let mut net = net.clone();
    if net.port_base == 0 {
        net.port_base = free_port_base(n + 1, net.quic)?;
        if !quiet {
            eprintln!(
                "zenoh: loopback ports {}..={} (--port-base to choose)",
                net.port_base,
                u32::from(net.port_base) + n
            );
        }
    }
    // Secure by default: a throwaway roster for this run, in a private temporary folder that
    // is removed when the run ends (the keys never enter the run folder).
    let _keys_folder = if net.keys.is_none() && !net.insecure {
        let dir =
            std::env::temp_dir().join(format!("skein-keys-{}-{}", std::process::id(), skein_net::security::now_us()));
        skein_net::security::init_keys(&dir, &sc.name, n as usize).map_err(failure)?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).map_err(failure)?;
        }
        net.keys = Some(dir.clone());
        Some(TempKeys(dir))
    } else {
        None
    };
    let net = &net;
    for p in 0..=n {
        let port = u32::from(net.port_base) + p;
        if port > 65535 || !port_free(port as u16, net.quic) {
            return Err(bad_input(format!(
                "--port-base {}: port {port} on 127.0.0.1 is not free (the run needs {} ports from the base)",
                net.port_base,
                n + 1
            )));
        }
    }
    let exe = std::env::current_exe().map_err(failure)?;
    let spawn = |id: u32, rejoin_at: Option<f64>| -> Result<Child, Failure> {
        let mut cmd = Process::new(&exe);
        cmd.arg("agent").arg("--scenario").arg(scenario).arg("--id").arg(id.to_string());
        cmd.args(["--port-base", &net.port_base.to_string()]);
        cmd.args(["--run-name", &run_name(sc, net)]);
        cmd.args(["--connect-timeout-ms", &net.connect_timeout_ms.to_string()]);
        cmd.args(["--command-timeout-ms", &net.command_timeout_ms.to_string()]);
        cmd.args(["--message-deadline-ms", &net.message_deadline_ms.to_string()]);
        if let Some(f) = &net.zenoh_config {
            cmd.arg("--zenoh-config").arg(f);
        }
        if let Some(k) = &net.keys {
            cmd.arg("--keys").arg(k);
        }
        if net.quic {
            cmd.arg("--quic");
        }
        if net.insecure {
            cmd.arg("--insecure");
        }
        for (flag, v) in [("--loss", faults.loss), ("--delay", faults.delay), ("--jitter", faults.jitter)] {
            if let Some(v) = v {
                cmd.args([flag, &v.to_string()]);
            }
        }
        for c in &faults.crash {
            cmd.args(["--crash", c]);
        }
        for c in &faults.silent {
            cmd.args(["--silent", c]);
        }
        if let Some(t) = rejoin_at {
            cmd.args(["--rejoin-at", &t.to_string()]);
        }
        cmd.stdin(Stdio::null()).stdout(Stdio::null());
        cmd.spawn().map_err(|e| failure(format!("cannot start agent {id}: {e}")))
    };
    let mut children: Vec<(u32, Child)> = Vec::new();
    for id in 1..=n {
        children.push((id, spawn(id, None)?));
    }
    // A watcher restarts agents that crash on purpose with a restart time; it runs beside the
    // world in this process.
    let restarts: Vec<(u32, f64)> = sc
        .faults
        .agents
        .iter()
        .filter(|f| f.kind == AgentFaultKind::Crash)
        .filter_map(|f| f.restart_after.map(|d| (f.id, f.at + d)))
        .collect();
    let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
    let watched = std::sync::Mutex::new(children);
    let spawn = &spawn;
    let restarts = &restarts;
    let watched_ref = &watched;
    let (result, watch) = std::thread::scope(|scope| {
        let h = scope.spawn(move || {
            let mut done: Vec<u32> = Vec::new();
            loop {
                if stop_rx.recv_timeout(Duration::from_millis(50)).is_ok() {
                    return Ok::<(), Failure>(());
                }
                let mut list = watched_ref.lock().expect("children");
                let mut respawn = Vec::new();
                for (id, c) in list.iter_mut() {
                    if let Ok(Some(status)) = c.try_wait() {
                        if status.code() == Some(i32::from(CRASH_EXIT)) && !done.contains(id) {
                            if let Some(&(_, at)) = restarts.iter().find(|(r, _)| r == id) {
                                respawn.push((*id, at));
                                done.push(*id);
                            }
                        }
                    }
                }
                for (id, at) in respawn {
                    let child = spawn(id, Some(at))?;
                    list.push((id, child));
                }
            }
        });
        let r = world(sc, text, out, reproducible, quiet, net, None);
        let _ = stop_tx.send(());
        let w = h.join().unwrap_or(Ok(()));
        (r, w)
    });
    let mut list = watched.lock().expect("children");
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut failed = Vec::new();
    for (id, c) in list.iter_mut() {
        loop {
            match c.try_wait() {
                Ok(Some(status)) => {
                    if !status.success() && status.code() != Some(i32::from(CRASH_EXIT)) {
                        failed.push(format!("agent {id} exited with {status}"));
                    }
                    break;
                }
                Ok(None) if Instant::now() < deadline && result.is_ok() => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                _ => {
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
            }
        }
    }
    result?;
    watch?;
    if !failed.is_empty() {
        return Err(failure(failed.join("; ")));
    }
    Ok(())
}

/// A base port from which `count` consecutive loopback ports are free now (tried from a
/// PID-dependent start in 20000..60000, so that runs side by side pick different ranges).
fn free_port_base(count: u32, quic: bool) -> Result<u16, Failure> {
    let start = std::process::id().wrapping_mul(7919);
    for attempt in 0..200u32 {
        let base = 20_000 + (start.wrapping_add(attempt.wrapping_mul(613)) % 40_000);
        if base + count > 65_535 {
            continue;
        }
        if (0..count).all(|p| port_free((base + p) as u16, quic)) {
            return Ok(base as u16);
        }
    }
    Err(failure(format!("no {count} consecutive free loopback ports found in 20000..65535; give --port-base")))
}

/// Whether `port` on 127.0.0.1 is free now for the mesh's links (UDP for QUIC, TCP otherwise).
fn port_free(port: u16, quic: bool) -> bool {
    if quic {
        std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok()
    } else {
        std::net::TcpListener::bind(("127.0.0.1", port)).is_ok()
    }
}
