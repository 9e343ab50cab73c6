//! The distributed runtime end to end: agent processes over Zenoh on loopback (docs/network.md).
//!
//! Every test uses its own port range on 127.0.0.1, peers with explicit endpoints, no
//! multicast or gossip scouting, and connect timeouts, so parallel tests never meet and a
//! missing peer fails instead of hanging. They check delivery, order and safety, never latency.
#![cfg(feature = "zenoh")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use zenoh::Wait;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_skein")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

fn assert_safe(s: &Value) {
    assert_eq!(s["agent_collisions"], 0, "min pair {}", s["min_pair_distance"]);
    assert_eq!(s["obstacle_contacts"], 0);
    assert_eq!(s["limit_violations"], 0);
    for k in ["max_speed_ratio", "max_accel_ratio", "max_jerk_ratio"] {
        assert!(s[k].as_f64().unwrap() <= 1.0 + 1e-12, "{k} = {}", s[k]);
    }
}

/// Kills the children if a test fails half-way.
struct Procs(Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn agent(scenario: &Path, id: u32, port_base: u16, extra: &[&str]) -> Child {
    Command::new(bin())
        .args(["agent", "--scenario", scenario.to_str().unwrap(), "--id", &id.to_string()])
        .args(["--port-base", &port_base.to_string(), "--connect-timeout-ms", "20000"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start an agent")
}

fn world(scenario: &Path, out: &Path, port_base: u16, extra: &[&str]) -> Child {
    Command::new(bin())
        .args(["world", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--port-base", &port_base.to_string(), "--connect-timeout-ms", "20000"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the world")
}

fn wait_ok(c: Child, what: &str) {
    let o = c.wait_with_output().unwrap();
    assert!(o.status.success(), "{what} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// The paper over Zenoh, four agent processes and the world: the same run as in-process,
/// byte for byte (every message arrived within its step's deadline; the agents order their
/// inboxes as the in-process network does).
#[test]
fn the_paper_over_zenoh_with_four_agent_processes_is_the_in_process_run() {
    let dir = tmp("paper");
    let paper = repo().join("scenarios/paper.toml");
    let o = Command::new(bin())
        .args(["run", paper.to_str().unwrap(), "--out", dir.join("inproc").to_str().unwrap(), "--quiet"])
        .arg("--reproducible")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // No --port-base: `run` picks free loopback ports and says which (issue 15).
    let o = Command::new(bin())
        .args(["run", paper.to_str().unwrap(), "--out", dir.join("zenoh").to_str().unwrap()])
        .args(["--reproducible", "--transport", "zenoh", "--speed", "0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("zenoh: loopback ports "),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = json(&dir.join("zenoh/summary.json"));
    assert_safe(&s);
    let names: Vec<&str> =
        s["formation_timeline"].as_array().unwrap().iter().map(|e| e["formation"].as_str().unwrap()).collect();
    assert_eq!(names, ["square", "line", "square"]);
    assert_eq!(s["targets_reached"], 4);
    assert_eq!(s["decision_mismatches"], 0);
    for f in ["trajectory.csv", "summary.json", "events.jsonl"] {
        let a = std::fs::read(dir.join("inproc").join(f)).unwrap();
        let b = std::fs::read(dir.join("zenoh").join(f)).unwrap();
        assert!(a == b, "{f} differs between in-process and Zenoh");
    }
    assert!(dir.join("zenoh/network.json").is_file() && dir.join("zenoh/topview.png").is_file());
}

/// An agent process killed mid-flight (SIGKILL, no goodbye): the world's failsafe flies its
/// vehicle, the others lose it and fly on; nobody collides and no limit is broken. The test
/// joins the mesh as an observer and kills agent 4 when the world's tick to it reaches 7.0 s
/// of simulated time (the line has just formed and sets off: the vehicle behind it has the
/// least room), so the instant does not depend on how fast the machine is.
#[test]
fn killing_one_agent_process_leaves_the_rest_of_the_team_safe() {
    use skein_net::protocol::{decode, Tick};
    const KILL_AT: f64 = 7.0;
    let dir = tmp("kill");
    let paper = repo().join("scenarios/paper.toml");
    let out = dir.join("run");
    let base = 17320;
    let mut procs = Procs(Vec::new());
    for id in 1..=4 {
        procs.0.push(agent(&paper, id, base, &[]));
    }
    let w = world(&paper, &out, base, &["--speed", "3"]);
    let mut cfg = skein_net::NetConfig::loopback(base, 9, 4, true);
    cfg.connect.truncate(5);
    cfg.listen = vec![format!("tcp/127.0.0.1:{}", base + 9)];
    let session = zenoh::open(cfg.zenoh().unwrap()).wait().unwrap();
    let ticks = session.declare_subscriber("skein/paper/agent/4/tick").wait().unwrap();
    let start = Instant::now();
    let killed_at = loop {
        assert!(start.elapsed() < Duration::from_secs(120), "no tick reached {KILL_AT} s");
        let Ok(Some(sample)) = ticks.recv_timeout(Duration::from_millis(200)) else { continue };
        let bytes = sample.payload().to_bytes();
        let Some(tick) = decode::<Tick>(&bytes) else { continue };
        if tick.t >= KILL_AT {
            break tick.t;
        }
    };
    let victim = &mut procs.0[3];
    assert!(victim.try_wait().unwrap().is_none(), "agent 4 ended early");
    victim.kill().unwrap();
    victim.wait().unwrap();
    drop(ticks);
    session.close().wait().unwrap();
    wait_ok(w, "world");
    for (i, c) in procs.0.iter_mut().enumerate() {
        if i != 3 {
            let st = c.wait().unwrap();
            assert!(st.success(), "agent {} exited with {st}", i + 1);
        }
    }
    let s = json(&out.join("summary.json"));
    assert_safe(&s);
    let net = json(&out.join("network.json"));
    assert_eq!(net["agents_lost"], 1, "{net}");
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    assert!(events.contains("\"kind\":\"failsafe_braking\""), "the failsafe must take over (killed at {killed_at} s)");
    assert!(events.contains("\"kind\":\"agent_lost\""), "the others must notice");
    assert!(events.contains("\"kind\":\"emergency_stop\""), "the formation must stop");
}

/// Garbage on an agent's key (bytes that do not decode, a bundle claiming another sender, a
/// message of another schema version) is dropped and counted; no agent crashes.
#[test]
fn garbage_and_forged_messages_are_dropped_and_counted() {
    use skein_net::protocol::{encode, Bundle, NET_VERSION};
    let dir = tmp("garbage");
    let free = repo().join("scenarios/free-space.toml");
    let out = dir.join("run");
    let base = 17340;
    let mut procs = Procs(Vec::new());
    for id in 1..=4 {
        procs.0.push(agent(&free, id, base, &[]));
    }
    let w = world(&free, &out, base, &["--speed", "4"]);
    // The injector: a fifth peer on the same loopback mesh.
    let mut cfg = skein_net::NetConfig::loopback(base, 9, 4, true);
    cfg.connect.truncate(5);
    cfg.listen = vec![format!("tcp/127.0.0.1:{}", base + 9)];
    let session = zenoh::open(cfg.zenoh().unwrap()).wait().unwrap();
    let key = "skein/free-space/agent/2/out";
    let forged =
        Bundle { version: NET_VERSION, from: skein_core::graph::AgentId(9), k: 3, sent_at: 0.0, messages: vec![] };
    let mut wrong_version = forged.clone();
    wrong_version.from = skein_core::graph::AgentId(2);
    wrong_version.version = NET_VERSION + 7;
    let start = Instant::now();
    let mut sent = 0;
    while start.elapsed() < Duration::from_secs(3) {
        session.put(key, b"\x00\xffnot a bundle".to_vec()).wait().unwrap();
        session.put(key, encode(&forged)).wait().unwrap();
        session.put(key, encode(&wrong_version)).wait().unwrap();
        sent += 3;
        std::thread::sleep(Duration::from_millis(20));
    }
    session.close().wait().unwrap();
    wait_ok(w, "world");
    for (i, c) in procs.0.iter_mut().enumerate() {
        let st = c.wait().unwrap();
        assert!(st.success(), "agent {} exited with {st}", i + 1);
    }
    let s = json(&out.join("summary.json"));
    assert_safe(&s);
    assert_eq!(s["targets_reached"], s["targets_total"]);
    let net = json(&out.join("network.json"));
    let garbage = net["garbage"].as_u64().unwrap();
    assert!(garbage > 0 && garbage <= 4 * sent as u64, "garbage {garbage} of {sent} sent");
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    assert!(events.contains("\"reason\":\"undecodable\""));
}

/// A peer that never comes up is an error within the connect timeout, not a hang.
#[test]
fn an_agent_whose_peers_never_come_up_fails_within_its_timeout() {
    let free = repo().join("scenarios/free-space.toml");
    let start = Instant::now();
    let o = Command::new(bin())
        .args(["agent", "--scenario", free.to_str().unwrap(), "--id", "3"])
        .args(["--port-base", "17360", "--connect-timeout-ms", "1500"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.starts_with("error: "), "{err}");
    assert!(start.elapsed() < Duration::from_secs(15), "took {:?}", start.elapsed());
    // A bad id is bad input.
    let o = Command::new(bin()).args(["agent", "--scenario", free.to_str().unwrap(), "--id", "9"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}
