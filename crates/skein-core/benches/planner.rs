//! The leader MPC (Sect. 4.4): 20 steps over 2 s inside a 20-face region, both formulations,
//! and the braking fallback.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use skein_core::dynamics::{Limits, State, Vec3};
use skein_core::geometry::HPolytope;
use skein_core::graph::AgentId;
use skein_core::planner::leader::{braking, plan_leader, Formulation, LeaderProblem, MpcSettings, RegionRef};
use skein_core::planner::leader::{plan_leader_cached, MpcCache};
use skein_core::planner::switching::{plan_switch, plan_switch_cached, SwitchProblem, SwitchSettings};
use skein_core::trajectory::Trajectory;

fn region() -> HPolytope<3> {
    let mut p = HPolytope::<3>::from_box(&Vec3::new(-3.0, -3.0, 0.0), &Vec3::new(3.0, 3.0, 2.0));
    for k in 0..14 {
        let ang = k as f64 / 14.0 * std::f64::consts::TAU;
        let a = Vec3::new(ang.cos(), ang.sin(), 0.1 * (k as f64 - 7.0) / 7.0).normalize();
        p.push(a, a.z + 1.2 + 0.5 * ((k * 7) % 5) as f64 / 5.0);
    }
    p
}

fn bench(c: &mut Criterion) {
    let region = region();
    let lim = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
    let pr = LeaderProblem {
        t0: 0.0,
        start: State { p: Vec3::new(0.0, 0.0, 1.0), v: Vec3::new(0.5, 0.2, 0.0), a: Vec3::new(0.3, 0.0, 0.0) },
        target: Vec3::new(5.0, 2.0, 1.0),
        limits: lim,
        region: RegionRef::Space(&region),
    };
    let mut g = c.benchmark_group("leader_mpc");
    g.sample_size(30);
    // The default: the stage-wise interior point (its workspace kept, as in the agent).
    let st = MpcSettings::default();
    let mut cache = MpcCache::default();
    g.bench_function("stagewise_20_steps_20_faces", |b| {
        b.iter(|| black_box(plan_leader_cached(black_box(&pr), &st, &mut cache)).iterations)
    });
    assert_eq!(cache.fallbacks, 0, "the benchmark problem must be solved by the stage-wise solver");
    // Clarabel on the same problem, two formulations, and with its solver kept.
    for (name, f) in [
        ("clarabel_sparse_20_steps_20_faces", Formulation::Sparse),
        ("clarabel_condensed_20_steps_20_faces", Formulation::Condensed),
    ] {
        let st = MpcSettings { formulation: f, ..Default::default() };
        g.bench_function(name, |b| b.iter(|| black_box(plan_leader(black_box(&pr), &st)).iterations));
    }
    let st = MpcSettings { formulation: Formulation::Sparse, ..Default::default() };
    let mut cache = MpcCache::default();
    g.bench_function("clarabel_sparse_20_steps_20_faces_kept_solver", |b| {
        b.iter(|| black_box(plan_leader_cached(black_box(&pr), &st, &mut cache)).iterations)
    });
    g.bench_function("braking", |b| b.iter(|| black_box(braking(0.0, &pr.start, &lim, &st)).1));
    g.finish();

    // One agent's switching plan (square → line) against 3 neighbours' corridors, 20 steps.
    let centre = Vec3::new(1.0, 1.0, 1.0);
    let square = [[0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4], [0.4, -0.4]];
    let plans: Vec<Trajectory> =
        square.iter().map(|o| Trajectory::hold(0.0, State::at_rest(centre + Vec3::new(o[0], o[1], 0.0)))).collect();
    let nb: Vec<(AgentId, &Trajectory)> = (1..4).map(|j| (AgentId::from_index(j), &plans[j])).collect();
    let room = HPolytope::<3>::from_box(&Vec3::new(-2.0, -2.0, 0.0), &Vec3::new(4.0, 4.0, 2.5));
    let fl = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
    let pr = SwitchProblem {
        me: AgentId::from_index(0),
        t0: 0.0,
        start: plans[0].state_at(0.0),
        slot: centre + Vec3::new(0.0, -0.6, 0.0),
        limits: fl,
        region: RegionRef::Space(&room),
        previous: &plans[0],
        neighbours: &nb,
        radius: 0.1,
        margin: 0.02,
    };
    let st = SwitchSettings::default();
    let clarabel = SwitchSettings { mpc: MpcSettings { formulation: Formulation::Sparse, ..st.mpc }, ..st };
    assert!(plan_switch(&pr, &st).0.trajectory.is_some(), "the benchmark problem must solve");
    let mut g = c.benchmark_group("switching_planner");
    g.sample_size(30);
    for (name, settings) in [("stagewise", &st), ("clarabel", &clarabel)] {
        let mut cache = MpcCache::default();
        g.bench_function(format!("{name}_3_neighbours_20_steps"), |b| {
            b.iter(|| black_box(plan_switch_cached(&pr, settings, &mut cache)).1)
        });
    }
    g.finish();

    // Scaling: N agents on a square grid (0.6 m apart) swapping to the mirrored slot; one agent
    // near the middle plans against every agent within 1.5 m (its neighbourhood).
    let mut g = c.benchmark_group("switching_scaling");
    g.sample_size(10);
    for n in [4usize, 16, 64] {
        let side = (n as f64).sqrt().round() as usize;
        let pos: Vec<Vec3> = (0..n).map(|i| Vec3::new(0.6 * (i % side) as f64, 0.6 * (i / side) as f64, 1.0)).collect();
        let plans: Vec<Trajectory> = pos.iter().map(|p| Trajectory::hold(0.0, State::at_rest(*p))).collect();
        let me = (side / 2) * side + side / 2;
        let nb: Vec<(AgentId, &Trajectory)> = (0..n)
            .filter(|&j| j != me && (pos[j] - pos[me]).norm() <= 1.5)
            .map(|j| (AgentId::from_index(j), &plans[j]))
            .collect();
        let far = Vec3::new(0.6 * (side - 1) as f64, 0.6 * (side - 1) as f64, 2.0);
        let pr = SwitchProblem {
            me: AgentId::from_index(me),
            t0: 0.0,
            start: plans[me].state_at(0.0),
            slot: far - pos[me] + Vec3::new(0.0, 0.0, 0.0),
            limits: fl,
            region: RegionRef::None,
            previous: &plans[me],
            neighbours: &nb,
            radius: 0.1,
            margin: 0.02,
        };
        assert!(plan_switch(&pr, &st).0.trajectory.is_some(), "scaling problem {n} must solve");
        for (name, settings) in [("stagewise", &st), ("clarabel", &clarabel)] {
            let mut cache = MpcCache::default();
            g.bench_function(format!("{name}_{n}_agents_{}_neighbours", nb.len()), |b| {
                b.iter(|| black_box(plan_switch_cached(&pr, settings, &mut cache)).1)
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
