//! What authentication costs (skein-net security): sealing (Ed25519 signature) and opening
//! (envelope, signer, kind, signature check) a payload the size of a typical bundle — a step of
//! state reports and a proposal (300 B), a round of Algorithm 1 (1 kB), a 64-agent region
//! (50 kB) — and the replay guard. Per agent and 0.25 s epoch at 200 Hz an agent seals 50
//! bundles and 50 commands and opens 50 ticks and 50 bundles per neighbour.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
