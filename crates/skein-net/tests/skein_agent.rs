//! The vehicle-side binary `skein-agent` end to end: four of them fly the paper's experiment with
//! the world in this process (unpaced), and the run is the in-process run, sample for sample and
//! event for event. Bad input exits 2 with one line.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use skein_net::{run_world, Endpoints, WorldOptions};
use skein_sim::{MemorySink, Scenario};

/// The paper's scenario cut to 3 s, and its file (`tag`: one file per test, tests run at once).
fn paper(tag: &str) -> (Scenario, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("duration = 30.0", "duration = 3.0")
        .replace("plot_at = [1.0, 4.0, 7.0, 10.0, 14.0]", "plot_at = [1.0]");
    let short = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("skein-agent-paper-{tag}.toml"));
    std::fs::write(&short, &text).unwrap();
    let sc = Scenario::from_toml_str(&text, &short).unwrap();
    (sc, short)
}

#[test]
fn four_skein_agent_processes_fly_the_in_process_run() {
    let (sc, file) = paper("fly");
    let port_base = 7720;
    let n = sc.n() as u32;
    let mesh = Endpoints { port_base, connect_timeout_ms: 15_000, ..Default::default() };
    let keys = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("skein-agent-keys-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&keys);
    skein_net::security::init_keys(&keys, &sc.name, sc.n()).unwrap();
    let mut children = Vec::new();
    for id in 1..=n {
        let child = Command::new(env!("CARGO_BIN_EXE_skein-agent"))
            .args(["--scenario", file.to_str().unwrap(), "--id", &id.to_string()])
            .args(["--keys", keys.to_str().unwrap()])
            .args(["--port-base", &port_base.to_string(), "--run-name", "agentbin"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn skein-agent");
        children.push(child);
    }
    let opts = WorldOptions {
        scenario: sc.clone(),
        run: "agentbin".into(),
        net: mesh.config(0, n, false),
        speed: 0.0,
        command_timeout: Duration::from_millis(2000),
        startup_timeout: Duration::from_secs(30),
        security: skein_net::security::load_keys(&keys, sc.n(), 0).unwrap(),
    };
    let mut remote = MemorySink::default();
    let result = run_world(&opts, &mut remote, |_, _| {});
    for c in children {
        let o = c.wait_with_output().expect("agent exits");
        assert!(o.status.success(), "skein-agent exited with {}: {}", o.status, String::from_utf8_lossy(&o.stderr));
    }
    let (summary, net) = result.expect("the world ran");
    assert_eq!(net.garbage, 0, "{:?}", net.dropped);
    std::fs::remove_dir_all(&keys).unwrap();
    let mut local = MemorySink::default();
    let in_process = skein_sim::run(&sc, &mut local, |_, _| {});
    assert_eq!(summary.collisions, 0);
    assert_eq!(remote.samples, local.samples, "trajectories differ from the in-process run");
    assert_eq!(remote.events, local.events, "events differ from the in-process run");
    assert_eq!(summary.min_pair_distance.to_bits(), in_process.min_pair_distance.to_bits());
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let (_, file) = paper("bad");
    for args in [
        vec!["--scenario", file.to_str().unwrap(), "--id", "9"],
        vec!["--scenario", "/nonexistent.toml", "--id", "1"],
        vec!["--scenario", file.to_str().unwrap(), "--id", "1"], // no keys and not --insecure
        vec!["--scenario", file.to_str().unwrap(), "--id", "1", "--keys", "/nonexistent"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_skein-agent")).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.starts_with("error: "), "{err}");
    }
}
