//! What authentication costs (skein-net security): sealing (Ed25519 signature) and opening
//! (envelope, signer, kind, signature check) a payload the size of a typical bundle — a step of
//! state reports and a proposal (300 B), a round of Algorithm 1 (1 kB), a 64-agent region
//! (50 kB) — and the replay guard. Per agent and 0.25 s epoch at 200 Hz an agent seals 50
//! bundles and 50 commands and opens 50 ticks and 50 bundles per neighbour. And the authors'
//! seals of plans (crate::plan_seals): signing an own plan of a 2.5 s switch at 0.1 s pieces,
//! the first check of a relayed one, and a copy heard again (digest only); per epoch an agent
//! signs its plan once and checks each other plan once.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;
use skein_core::message::{Candidate, Message, Payload};
use skein_net::plan_seals::PlanSeals;
use skein_net::security::{generate, Kind, ReplayGuard, Security};

fn bench(c: &mut Criterion) {
    let (roster, ids) = generate(4).unwrap();
    let me = Security::Keys { roster: roster.clone(), me: Box::new(ids[2].clone()) };
    let other = Security::Keys { roster, me: Box::new(ids[1].clone()) };
    let mut g = c.benchmark_group("seal");
    for size in [300usize, 1000, 50_000] {
        let body = vec![7u8; size];
        g.bench_function(format!("seal {size} B"), |b| b.iter(|| black_box(me.seal(Kind::Bundle, 42, &body))));
        let sealed = me.seal(Kind::Bundle, 42, &body);
        g.bench_function(format!("open {size} B"), |b| {
            b.iter(|| black_box(other.open(&sealed, Kind::Bundle, Some(2)).unwrap()))
        });
    }
    let sealed = me.seal(Kind::Bundle, 42, &[7u8; 300]);
    let opened = other.open(&sealed, Kind::Bundle, Some(2)).unwrap();
    g.bench_function("replay guard", |b| {
        let mut guard = ReplayGuard::new(0);
        let mut o = opened.clone();
        b.iter(|| {
            o.seq += 1;
            black_box(guard.admit(&o)).unwrap();
        })
    });
    g.finish();
    let mut g = c.benchmark_group("plan seals");
    let plan = Candidate {
        epoch: 7,
        next: 8,
        pace: 1,
        cost: 1.0,
        origin: AgentId(2),
        t0: 0.0,
        start: State::at_rest(Vec3::new(1.0, 2.0, 1.0)),
        step: 0.1,
        jerks: vec![Vec3::new(0.1, -0.2, 0.0); 25],
    };
    let msgs = vec![Message::new(AgentId(2), Payload::Paths(vec![plan]))];
    g.bench_function("sign own plan", |b| b.iter(|| black_box(PlanSeals::default().outgoing(&me, AgentId(2), &msgs))));
    let seals = PlanSeals::default().outgoing(&me, AgentId(2), &msgs);
    g.bench_function("check relayed plan (first copy)", |b| {
        b.iter(|| {
            let mut m = msgs.clone();
            black_box(PlanSeals::default().incoming(&other, &mut m, &seals))
        })
    });
    let mut kept = PlanSeals::default();
    kept.incoming(&other, &mut msgs.clone(), &seals);
    g.bench_function("check relayed plan (copy heard again)", |b| {
        b.iter(|| {
            let mut m = msgs.clone();
            black_box(kept.incoming(&other, &mut m, &seals))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
