//! Benchmarks of the core's per-step work: one evaluation of eq. (12) (ζ_i from two neighbours
//! and the leader, then the law), one full agent step (inbox, leader, law, outbox), and the
//! Riccati solve of eq. (13).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::agent::{Agent, AgentInput, AgentOutput, AgentParams};
use skein_core::consensus::{ConsensusLaw, SignMode};
use skein_core::dynamics::{Limits, State, Vec3};
use skein_core::formation::{FormationId, FormationTemplate};
use skein_core::graph::AgentId;
use skein_core::leader::StraightLinePlanner;
use skein_core::message::{Message, Payload, StateReport};
use skein_core::riccati::ConsensusGain;

fn bench(c: &mut Criterion) {
    let gain = ConsensusGain::triple_integrator(0.1).unwrap();
    let law = ConsensusLaw::new(&gain, 2.0, 4.0, 5.0, SignMode::Exact);
    let own = State { p: Vec3::new(0.41, 0.39, 1.0), v: Vec3::new(0.5, 0.01, 0.0), a: Vec3::new(0.1, 0.0, 0.02) };
    let n1 = State { p: Vec3::new(-0.39, 0.4, 1.0), v: Vec3::new(0.49, 0.0, 0.0), a: Vec3::new(0.1, 0.01, 0.0) };
    let n2 = State { p: Vec3::new(0.4, -0.41, 1.01), v: Vec3::new(0.51, 0.0, 0.0), a: Vec3::new(0.09, 0.0, 0.0) };
    let x0 = State { p: Vec3::new(0.0, 0.0, 1.0), v: Vec3::new(0.5, 0.0, 0.0), a: Vec3::new(0.1, 0.0, 0.0) };
    c.bench_function("consensus_law_eval", |b| {
        b.iter(|| {
            let z = ConsensusLaw::zeta(black_box(&own), [black_box(&n1), black_box(&n2)], Some(black_box(&x0)));
            black_box(law.evaluate(&z))
        })
    });

    let square = FormationTemplate {
        name: "square".into(),
        priority: 2,
        offsets: vec![
            Vec3::new(0.4, 0.4, 0.0),
            Vec3::new(-0.4, 0.4, 0.0),
            Vec3::new(-0.4, -0.4, 0.0),
            Vec3::new(0.4, -0.4, 0.0),
        ],
    };
    let params = AgentParams {
        id: AgentId(1),
        limits: Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 },
        leader_limits: Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 },
        neighbours: vec![AgentId(2), AgentId(4)],
        leader_link: true,
        formations: vec![square.clone()],
        formation: FormationId(0),
        law,
        leader_start: Vec3::new(0.0, 0.0, 1.0),
        targets: vec![Vec3::new(4.0, 0.0, 1.0), Vec3::new(4.0, 3.0, 1.0)],
        reach_radius: 0.15,
        planner_period: 0.25,
        stale_after: 0.5,
        regions: None,
        cycle: None,
    };
    let (mut agent, _) = Agent::new(params, StraightLinePlanner, 0.0);
    let report = |id: u32, x: State, t: f64| {
        Message::new(
            AgentId(id),
            Payload::State(StateReport {
                stamp: t,
                state: x,
                jerk: Vec3::zeros(),
                formation: FormationId(0),
                offset: square.offsets[id as usize - 1],
                hovering: false,
                alarm: None,
            }),
        )
    };
    let mut out = AgentOutput::default();
    let mut k = 0u64;
    let mut inbox = vec![report(2, n1, 0.0), report(4, n2, 0.0)];
    c.bench_function("agent_step", |b| {
        b.iter(|| {
            k += 1;
            let t = k as f64 * 0.01;
            for m in &mut inbox {
                let Payload::State(r) = &mut m.payload else { unreachable!("state reports only") };
                r.stamp = t - 0.01;
            }
            agent.step(&AgentInput { t, measured: own, inbox: black_box(&inbox), view: None }, &mut out);
            black_box(out.jerk)
        })
    });

    c.bench_function("riccati_triple_integrator", |b| {
        b.iter(|| ConsensusGain::triple_integrator(black_box(0.1)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
