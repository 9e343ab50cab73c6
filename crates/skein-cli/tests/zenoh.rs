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
        .args(["--port-base", &port_base.to_string(), "--connect-timeout-ms", "60000"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start an agent")
}

fn world(scenario: &Path, out: &Path, port_base: u16, extra: &[&str]) -> Child {
    Command::new(bin())
        .args(["world", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--port-base", &port_base.to_string(), "--connect-timeout-ms", "60000"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the world")
}

/// A roster and keys for `scenario` in `dir/keys` (`skein keys init`); the `--keys` flag.
fn keys(scenario: &Path, dir: &Path) -> PathBuf {
    let k = dir.join("keys");
    let o = Command::new(bin())
        .args(["keys", "init", "--scenario", scenario.to_str().unwrap(), "--out", k.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    k
}

/// The reference: `scenario` in-process, reproducible, into `out`.
fn run_in_process(scenario: &Path, out: &Path) {
    let o = Command::new(bin())
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--reproducible"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
    run_in_process(&paper, &dir.join("inproc"));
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
    use skein_net::security::Kind;
    const KILL_AT: f64 = 7.0;
    let dir = tmp("kill");
    let paper = repo().join("scenarios/paper.toml");
    let out = dir.join("run");
    let base = 17320;
    let k = keys(&paper, &dir);
    let kf = ["--keys", k.to_str().unwrap()];
    let mut procs = Procs(Vec::new());
    for id in 1..=4 {
        procs.0.push(agent(&paper, id, base, &kf));
    }
    let w = world(&paper, &out, base, &["--speed", "3", kf[0], kf[1]]);
    // The observer reads the ticks with the roster (it checks the world's signature).
    let reader = skein_net::security::load_keys(&k, 4, 1).unwrap();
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
        let Ok(opened) = reader.open(&bytes, Kind::Tick, None) else { continue };
        let Some(tick) = decode::<Tick>(&opened.body) else { continue };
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

/// The attacks of issue 17 from an unauthenticated peer on the mesh (it has the roster, not
/// the keys): forged ticks (`end`, step 10¹²), forged commands (jerk 1000, NaN), bundles with a
/// panicking `Paths` origin 0 and an alarm on agent 2's key, a bundle of agent 2 claiming agent
/// 4's messages, garbage, 1 MB bundles, and replays of real captured ticks and bundles. Every
/// one is dropped before use and counted by kind in network.json, no process fails, and the
/// run is the undisturbed in-process run byte for byte.
#[test]
fn forged_and_replayed_traffic_from_an_unauthenticated_peer_is_refused_and_the_run_is_unchanged() {
    use skein_core::graph::AgentId;
    use skein_core::message::{Candidate, Message, Payload, StateReport};
    use skein_core::{FormationId, State, Vec3};
    use skein_net::protocol::{encode, Bundle, Command as Cmd, Tick, NET_VERSION};
    use skein_net::security::{generate, Kind, Security};
    let dir = tmp("attack");
    let free = repo().join("scenarios/free-space.toml");
    let inproc = dir.join("inproc");
    let o = Command::new(bin())
        .args(["run", free.to_str().unwrap(), "--out", inproc.to_str().unwrap(), "--quiet", "--reproducible"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("run");
    let base = 17340;
    let k = keys(&free, &dir);
    let kf = ["--keys", k.to_str().unwrap()];
    let mut procs = Procs(Vec::new());
    // A long message deadline: the flood loads the machine (and other tests run beside this
    // one), and a neighbour's message that is merely late would change the flight; this test
    // is about what is accepted, not about latency.
    for id in 1..=4 {
        procs.0.push(agent(&free, id, base, &[kf[0], kf[1], "--message-deadline-ms", "5000"]));
    }
    let w = world(&free, &out, base, &["--speed", "4", "--reproducible", "--command-timeout-ms", "5000", kf[0], kf[1]]);
    // The attacker: a fifth peer on the same loopback mesh with keys of its own (a roster of
    // the same size that is not the team's), and plain unsigned payloads.
    let mut cfg = skein_net::NetConfig::loopback(base, 9, 4, true);
    cfg.connect.truncate(5);
    cfg.listen = vec![format!("tcp/127.0.0.1:{}", base + 9)];
    let session = zenoh::open(cfg.zenoh().unwrap()).wait().unwrap();
    let (roster, ids) = generate(4).unwrap();
    let as_member = |i: usize| Security::Keys { roster: roster.clone(), me: Box::new(ids[i].clone()) };
    let report = |alarm: Option<f64>| StateReport {
        stamp: 1.0,
        state: State::at_rest(Vec3::new(0.0, 0.0, 1.0)),
        jerk: Vec3::zeros(),
        formation: FormationId(0),
        offset: Vec3::zeros(),
        hovering: false,
        alarm,
    };
    let origin0 = Candidate {
        epoch: 1,
        next: 2,
        pace: 1,
        cost: 0.0,
        origin: AgentId(0),
        t0: 1.0,
        start: State::at_rest(Vec3::zeros()),
        step: 0.1,
        jerks: vec![Vec3::zeros()],
    };
    let bundle = |from: u32, msgs: Vec<Message>| {
        encode(&Bundle { version: NET_VERSION, from: AgentId(from), k: 5, sent_at: 0.0, messages: msgs, seals: vec![] })
    };
    let tick = |k: u64, end: bool| {
        encode(&Tick {
            version: NET_VERSION,
            k,
            t: 0.005 * k as f64,
            measured: State::at_rest(Vec3::zeros()),
            view: None,
            end,
        })
    };
    let forged: Vec<(String, Vec<u8>, Kind, usize)> = vec![
        ("skein/free-space/agent/1/tick".into(), tick(1, true), Kind::Tick, 0),
        ("skein/free-space/agent/2/tick".into(), tick(1_000_000_000_000, false), Kind::Tick, 0),
        (
            "skein/free-space/agent/2/out".into(),
            bundle(2, vec![Message::new(AgentId(2), Payload::Paths(vec![origin0]))]),
            Kind::Bundle,
            2,
        ),
        (
            "skein/free-space/agent/2/out".into(),
            bundle(2, vec![Message::new(AgentId(2), Payload::State(report(Some(1.0))))]),
            Kind::Bundle,
            2,
        ),
        (
            "skein/free-space/agent/2/out".into(),
            bundle(2, vec![Message::new(AgentId(4), Payload::State(report(None)))]),
            Kind::Bundle,
            2,
        ),
        ("skein/free-space/agent/2/out".into(), vec![0u8; 1 << 20], Kind::Bundle, 2),
    ];
    let mut cmds = Vec::new();
    for jerk in [Vec3::new(1000.0, 0.0, 0.0), Vec3::new(f64::NAN, 0.0, 0.0)] {
        let c = Cmd {
            version: NET_VERSION,
            from: AgentId(3),
            k: 10,
            jerk,
            events: vec![],
            mode: skein_core::Mode::Consensus,
            offset: Vec3::zeros(),
            needs_view_next: false,
            compute: 0.0,
            bytes_sent: 0,
            map_bytes: 0,
            late: 0,
            dropped: Default::default(),
            lost: 0,
            leader: None,
            common: None,
            latency_state: vec![],
            latency_planes: vec![],
        };
        cmds.push(encode(&c));
    }
    // Captures of real traffic, replayed later.
    let tick_sub = session.declare_subscriber("skein/free-space/agent/1/tick").wait().unwrap();
    let out_sub = session.declare_subscriber("skein/free-space/agent/2/out").wait().unwrap();
    let start = Instant::now();
    let mut sent = 0u64;
    let mut captured: Vec<(String, Vec<u8>)> = Vec::new();
    let mut round = 0;
    while start.elapsed() < Duration::from_secs(3) {
        round += 1;
        for (key, body, kind, signer) in &forged {
            if body.len() > 1000 && round % 10 != 1 {
                continue; // the 1 MB payloads now and then
            }
            // Unsigned, signed by a stranger's key, and raw bytes.
            let seq = skein_net::security::now_us();
            session.put(key.as_str(), Security::Insecure { id: *signer as u32 }.seal(*kind, seq, body)).wait().unwrap();
            session.put(key.as_str(), as_member(*signer).seal(*kind, seq, body)).wait().unwrap();
            session.put(key.as_str(), body.clone()).wait().unwrap();
            sent += 3;
        }
        for c in &cmds {
            let seq = skein_net::security::now_us();
            session.put("skein/free-space/agent/3/cmd", as_member(3).seal(Kind::Command, seq, c)).wait().unwrap();
            session.put("skein/free-space/agent/3/cmd", c.clone()).wait().unwrap();
            sent += 2;
        }
        while let Ok(Some(s)) = tick_sub.try_recv() {
            captured.push(("skein/free-space/agent/1/tick".into(), s.payload().to_bytes().into_owned()));
        }
        while let Ok(Some(s)) = out_sub.try_recv() {
            captured.push(("skein/free-space/agent/2/out".into(), s.payload().to_bytes().into_owned()));
        }
        // A forged liveliness token of agent 3 that comes and goes (tokens are not signed:
        // they must not make the world give up on a live agent).
        if round % 5 == 0 {
            let token = session.liveliness().declare_token("skein/free-space/alive/3").wait().unwrap();
            std::thread::sleep(Duration::from_millis(5));
            drop(token);
        }
        for (key, bytes) in captured.iter().rev().take(20) {
            session.put(key.as_str(), bytes.clone()).wait().unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(captured.len() > 20, "captured {} real payloads to replay", captured.len());
    drop((tick_sub, out_sub));
    session.close().wait().unwrap();
    wait_ok(w, "world");
    for (i, c) in procs.0.iter_mut().enumerate() {
        let st = c.wait().unwrap();
        assert!(st.success(), "agent {} exited with {st}", i + 1);
    }
    let s = json(&out.join("summary.json"));
    assert_safe(&s);
    assert_eq!(s["targets_reached"], s["targets_total"]);
    assert_eq!(s["commands_rejected"], 0, "forged commands never reach the plant");
    for f in ["trajectory.csv", "events.jsonl"] {
        let a = std::fs::read(inproc.join(f)).unwrap();
        let b = std::fs::read(out.join(f)).unwrap();
        assert!(a == b, "{f} differs from the undisturbed in-process run");
    }
    let net = json(&out.join("network.json"));
    let dropped = &net["dropped"];
    let count = |k: &str| dropped[k].as_u64().unwrap_or(0);
    assert!(count("unauthenticated") > 0 && count("undecodable") > 0 && count("replayed") > 0, "{net}");
    assert!(count("too_large") > 0, "{net}");
    let total: u64 = dropped.as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert!(total >= sent / 2 && total <= 8 * sent, "{total} dropped of {sent} sent: {net}");
}

fn rss_kb(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next().and_then(|n| n.parse().ok()))
        .unwrap_or(0)
}

/// Bounded memory under a flood that passes the seal (`--insecure`, or a team member gone
/// bad): 100 MB of decodable 1 MB bundles, with steps far ahead and just behind, on agent 2's
/// key. Before the bounds an agent grew from 16 to 351 MB and never shrank; now every input
/// queue, the due queue and the bundle size are bounded, and the agent's RSS stays flat.
#[test]
fn a_flood_of_decodable_junk_leaves_an_agents_memory_flat() {
    use skein_core::graph::AgentId;
    use skein_core::message::{Halfspace, Message, Payload, PlaneBatch};
    use skein_net::protocol::{encode, Bundle, NET_VERSION};
    use skein_net::security::{Kind, Security};
    let dir = tmp("flood");
    let free = repo().join("scenarios/free-space.toml");
    let out = dir.join("run");
    let base = 17380;
    let mut procs = Procs(Vec::new());
    for id in 1..=4 {
        procs.0.push(agent(&free, id, base, &["--insecure"]));
    }
    let w = world(&free, &out, base, &["--speed", "2", "--insecure"]);
    let mut cfg = skein_net::NetConfig::loopback(base, 9, 4, true);
    cfg.connect.truncate(5);
    cfg.listen = vec![format!("tcp/127.0.0.1:{}", base + 9)];
    let session = zenoh::open(cfg.zenoh().unwrap()).wait().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let victim = procs.0[0].id();
    let before = rss_kb(victim);
    // 64 region batches of 2 kB faces each, ~1 MB a bundle.
    let batch = PlaneBatch {
        epoch: 1,
        round: 1,
        planes: vec![Halfspace { a: vec![1.0, 0.0, 0.0], b: 1.0 }; 420],
        covers: Default::default(),
    };
    let messages: Vec<Message> = (0..64).map(|_| Message::new(AgentId(2), Payload::Planes(batch.clone()))).collect();
    let mut bytes = 0;
    for i in 0..120u64 {
        let k = if i % 2 == 0 { 1_000_000_000_000 + i as i64 } else { i as i64 };
        let b = Bundle {
            version: NET_VERSION,
            from: AgentId(2),
            k,
            sent_at: 0.0,
            messages: messages.clone(),
            seals: vec![],
        };
        let body = encode(&b);
        let sealed = Security::Insecure { id: 2 }.seal(Kind::Bundle, skein_net::security::now_us(), &body);
        bytes += sealed.len();
        session.put("skein/free-space/agent/2/out", sealed).wait().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_secs(2));
    let after = rss_kb(victim);
    session.close().wait().unwrap();
    eprintln!("flood of {} MB: agent 1 RSS {} kB before, {} kB after", bytes >> 20, before, after);
    assert!(bytes > 100 << 20, "{bytes} bytes sent");
    assert!(before > 0 && after < before + 30_000, "RSS grew from {before} kB to {after} kB");
    wait_ok(w, "world");
    for (i, c) in procs.0.iter_mut().enumerate() {
        let st = c.wait().unwrap();
        assert!(st.success(), "agent {} exited with {st}", i + 1);
    }
    let net = json(&out.join("network.json"));
    assert!(net["dropped"]["out_of_window"].as_u64().unwrap_or(0) >= 40, "{net}");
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

/// Links between machines (issue 17, transport security): the mesh over QUIC, TLS 1.3 with
/// mutual authentication by the team's own certificate authority (`keys init`). A peer with
/// another team's certificates, or with none, cannot open a link to an agent (the handshake
/// fails before any Zenoh message), and the run is the in-process run byte for byte.
#[test]
fn over_quic_only_the_teams_certificates_open_a_link_and_the_run_is_the_in_process_run() {
    let dir = tmp("quic");
    let free = repo().join("scenarios/free-space.toml");
    run_in_process(&free, &dir.join("inproc"));
    let base = 17420;
    let k = keys(&free, &dir);
    let flags = ["--keys", k.to_str().unwrap(), "--quic"];
    let mut procs = Procs(Vec::new());
    for id in 1..=4 {
        procs.0.push(agent(&free, id, base, &flags));
    }
    let out = dir.join("zenoh");
    let w = world(&free, &out, base, &["--speed", "3", "--reproducible", flags[0], flags[1], flags[2]]);

    // Another team's member (its own authority) and a peer without certificates dial agent 1.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let other_keys = keys(&free, &other);
    let dial = |tls: Option<skein_net::link_tls::TlsFiles>| {
        let mut cfg = skein_net::NetConfig::loopback(base, 9, 4, true);
        // skein refuses a quic/ endpoint without certificates: without, dial it with Zenoh's
        // own defaults for a QUIC client (the system's roots, no client certificate).
        let bare = tls.is_none();
        let proto = if bare { "tcp" } else { "quic" };
        cfg.connect = vec![format!("{proto}/127.0.0.1:{}", base + 1)];
        cfg.listen = vec![format!("tcp/127.0.0.1:{}", base + 9)];
        cfg.connect_timeout_ms = 3000;
        cfg.tls = tls;
        let mut z = cfg.zenoh().unwrap();
        if bare {
            z.insert_json5("connect/endpoints", &format!("[\"quic/127.0.0.1:{}\"]", base + 1)).unwrap();
        }
        zenoh::open(z).wait()
    };
    // First the team's own certificate opens a link (so agent 1 is listening, and the refusals
    // below are its authority's, not an absent listener's).
    let start = Instant::now();
    let member = loop {
        match dial(Some(skein_net::link_tls::files(&k, 3))) {
            Ok(s) => break s,
            Err(e) => assert!(start.elapsed() < Duration::from_secs(30), "a team certificate was refused: {e}"),
        }
    };
    let stranger = dial(Some(skein_net::link_tls::files(&other_keys, 1)));
    assert!(stranger.is_err(), "a peer with another team's certificate opened a link");
    let bare = dial(None);
    assert!(bare.is_err(), "a peer without a certificate opened a link");
    // ca.pem is public: a peer that trusts the team's authority (so it accepts agent 1's
    // certificate) but presents another team's certificate is refused by agent 1 (mutual TLS).
    let mut half = skein_net::link_tls::files(&other_keys, 1);
    half.ca = skein_net::link_tls::files(&k, 1).ca;
    assert!(dial(Some(half)).is_err(), "agent 1 accepted a client certificate of another authority");
    drop(member);

    wait_ok(w, "world");
    for (id, c) in procs.0.iter_mut().enumerate() {
        let status = c.wait().unwrap();
        if !status.success() {
            let mut err = String::new();
            if let Some(mut e) = c.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            panic!("agent {} failed ({status}): {err}", id + 1);
        }
    }
    for f in ["trajectory.csv", "summary.json", "events.jsonl"] {
        let a = std::fs::read(dir.join("inproc").join(f)).unwrap();
        let b = std::fs::read(out.join(f)).unwrap();
        assert!(a == b, "{f} differs between in-process and Zenoh over QUIC");
    }
}
