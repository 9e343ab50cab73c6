//! Under every fault at once, nothing grows without bound (issue 18, "Bad input"): the paper
//! flown for 60 s and for four times as long under 30 % loss with bursts, a 300 ms delay with
//! jitter, a silent agent and a crashed one that both come back, and the peak memory of the
//! longer run is the shorter one's. One test in its own binary, so that the peak memory it
//! reads is its own. Agents keep their queues, maps and memories bounded (docs/network.md); a
//! buffer that grew with time or with lost messages would show here as growth of about three
//! times whatever the first run added.

mod common;

use std::path::Path;

use skein_sim::faults::{AgentFault, AgentFaultKind, Burst, Faults};
use skein_sim::sink::NullSink;
use skein_sim::{RunSummary, Scenario};

use common::peak_rss;

fn run(duration: f64) -> RunSummary {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
    let mut sc = Scenario::from_file(&path).unwrap();
    sc.duration = duration;
    let fault = |id, at, kind, back| AgentFault { id, at, kind, restart_after: Some(back) };
    sc.faults = Faults {
        loss: 0.3,
        burst: Some(Burst { enter: 0.02, exit: 0.3 }),
        delay: 0.3,
        jitter: 0.05,
        seed: Some(5),
        agents: vec![fault(2, 5.0, AgentFaultKind::Silent, 5.0), fault(3, 12.0, AgentFaultKind::Crash, 4.0)],
    };
    skein_sim::run(&sc, &mut NullSink, |_, _| {})
}

#[test]
fn memory_stays_flat_under_every_fault_for_a_run_four_times_longer() {
    let short = run(60.0);
    let after_short = peak_rss();
    let long = run(240.0);
    let after_long = peak_rss();
    for s in [&short, &long] {
        assert_eq!(s.agent_collisions, 0, "min pair {}", s.min_pair_distance);
        assert_eq!(s.obstacle_contacts, 0);
        assert_eq!(s.limit_violations, 0);
        assert!(s.messages_lost > 0, "the faults are on");
    }
    // The longer run lost about four times the messages: the faults went on the whole time.
    assert!(long.messages_lost > 3 * short.messages_lost, "{} vs {}", long.messages_lost, short.messages_lost);
    if let (Some(a), Some(b)) = (after_short, after_long) {
        let grew = b - a;
        eprintln!("peak memory after 60 s: {:.1} MB, after 240 s: {:.1} MB", a / 1e6, b / 1e6);
        assert!(grew < 8e6, "peak memory grew by {:.1} MB", grew / 1e6);
    }
}
