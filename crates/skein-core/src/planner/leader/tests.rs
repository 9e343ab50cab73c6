//! The leader MPC: plans within every constraint, the three formulations agree, bad starts are
//! statuses, braking stays within the jerk limit.

use super::*;

fn limits() -> Limits {
    Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 }
}

#[test]
fn free_space_plan_heads_for_the_target_within_limits() {
    let pr = LeaderProblem {
        t0: 0.0,
        start: State::at_rest(Vec3::new(0.0, 0.0, 1.0)),
        target: Vec3::new(3.0, 1.0, 1.0),
        limits: limits(),
        region: RegionRef::None,
    };
    let plan = plan_leader(&pr, &MpcSettings::default());
    assert_eq!(plan.status, PlanStatus::Solved, "{plan:?}");
    let tr = plan.trajectory.unwrap();
    let end = tr.final_state();
    assert!((end.p - pr.start.p).norm() > 1.0, "moved {:?}", end.p);
    let c = plan.check.unwrap();
    assert!(c.speed_ratio <= 1.0 && c.accel_ratio <= 1.0 && c.jerk_ratio <= 1.0, "{c:?}");
    // The speed limit is used, i.e. the cone is active (per-axis boxes would allow √3).
    assert!(c.speed_ratio > 0.99, "{c:?}");
}

#[cfg(feature = "clarabel")]
fn rnd(s: &mut u64) -> f64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

/// A region around the origin: a box with random cuts that keep the ball of radius 0.3.
#[cfg(feature = "clarabel")]
fn random_region(s: &mut u64, faces: usize) -> HPolytope<3> {
    let mut p = HPolytope::<3>::from_box(&Vec3::new(-3.0, -3.0, 0.0), &Vec3::new(3.0, 3.0, 2.0));
    for _ in 0..faces.saturating_sub(6) {
        let a = Vec3::new(rnd(s) - 0.5, rnd(s) - 0.5, 0.3 * (rnd(s) - 0.5)).normalize();
        p.push(a, a.dot(&Vec3::new(0.0, 0.0, 1.0)) + 0.3 + 2.0 * rnd(s));
    }
    p
}

/// Random starts, targets and ~20-face regions: every solved plan satisfies every constraint
/// (continuous-time check, 1e-7), and the three ways to solve it — the stage-wise interior
/// point, Clarabel on the sparse and on the condensed formulation — agree in cost to 1e-6
/// relative. The stage-wise solver solves every one of them itself (no fallback).
#[cfg(feature = "clarabel")]
#[test]
fn stagewise_sparse_and_condensed_agree_and_plans_satisfy_every_constraint() {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut solved = 0;
    let mut cache = MpcCache::default();
    for case in 0..60 {
        let region = random_region(&mut s, 20);
        let dir = Vec3::new(rnd(&mut s) - 0.5, rnd(&mut s) - 0.5, 0.2 * (rnd(&mut s) - 0.5));
        let start = State {
            p: Vec3::new(0.0, 0.0, 1.0) + 0.1 * dir,
            v: dir * (0.8 * rnd(&mut s)),
            a: Vec3::new(rnd(&mut s) - 0.5, rnd(&mut s) - 0.5, 0.0) * rnd(&mut s),
        };
        let target = Vec3::new(6.0 * rnd(&mut s) - 3.0, 6.0 * rnd(&mut s) - 3.0, 1.0);
        let pr = LeaderProblem { t0: 1.5, start, target, limits: limits(), region: RegionRef::Space(&region) };
        let fallbacks = cache.fallbacks;
        let r = plan_leader_cached(&pr, &MpcSettings::default(), &mut cache);
        let a = plan_leader(&pr, &MpcSettings { formulation: Formulation::Sparse, ..Default::default() });
        let b = plan_leader(&pr, &MpcSettings { formulation: Formulation::Condensed, ..Default::default() });
        assert_eq!(a.status, b.status, "case {case}");
        assert_eq!(r.status, a.status, "case {case}");
        if a.status != PlanStatus::Solved {
            continue;
        }
        assert_eq!(cache.fallbacks, fallbacks, "case {case}: the stage-wise solver did not converge");
        solved += 1;
        for other in [&a, &b] {
            assert!(
                (r.cost - other.cost).abs() <= 1e-6 * r.cost.abs().max(1e-3),
                "case {case}: {} vs {}",
                r.cost,
                other.cost
            );
        }
        for plan in [&r, &a, &b] {
            let c = plan.check.unwrap();
            assert!(c.speed_ratio <= 1.0 + 1e-7 && c.accel_ratio <= 1.0 + 1e-7 && c.jerk_ratio <= 1.0 + 1e-7, "{c:?}");
            assert!(c.region_violation <= 1e-7, "{c:?}");
            // And densely sampled, independent of the Bézier argument.
            let tr = plan.trajectory.as_ref().unwrap();
            for k in 0..=400 {
                let x = tr.state_at(1.5 + 2.0 * k as f64 / 400.0);
                assert!(region.contains(&x.p, 1e-7), "case {case} leaves the region at step {k}");
            }
        }
    }
    assert!(solved >= 45, "only {solved} of 60 solved");
    assert_eq!(cache.stagewise, solved as u64);
}

/// A box crossing the leader's path during the horizon: the position-time region excludes
/// it, and the plan never meets the box at any time.
#[test]
fn position_time_region_avoids_a_crossing_obstacle() {
    use crate::region::iris::{iris, IrisOptions};
    use crate::region::{domain_4d, sweep, Obstacle};
    let tau = 2.0;
    let domain = domain_4d(&Vec3::new(-1.0, -2.0, 0.0), &Vec3::new(4.0, 2.0, 2.0), tau);
    let (lo, hi) = (Vec3::new(1.2, -2.0, 0.0), Vec3::new(1.6, -1.4, 2.0));
    let vel = Vec3::new(0.0, 1.5, 0.0); // sweeps across y = 0 around t ≈ 1.1 s
    let obs = sweep(&Obstacle::from_box(&lo, &hi), &vel, tau);
    let seed = nalgebra::Vector4::new(0.0, 0.0, 1.0, 0.0);
    let r = iris(&domain, &[obs], &[seed], &IrisOptions::default()).unwrap();
    let region = r.polytope.shrunk_by(0.1);
    let pr = LeaderProblem {
        t0: 10.0,
        start: State { p: Vec3::new(0.0, 0.0, 1.0), v: Vec3::new(0.8, 0.0, 0.0), a: Vec3::zeros() },
        target: Vec3::new(3.5, 0.0, 1.0),
        limits: limits(),
        region: RegionRef::PositionTime { region: &region, t_offset: 0.0 },
    };
    let plan = plan_leader(&pr, &MpcSettings::default());
    assert_eq!(plan.status, PlanStatus::Solved, "{plan:?}");
    let tr = plan.trajectory.unwrap();
    for k in 0..=400 {
        let t = tau * k as f64 / 400.0;
        let x = tr.state_at(10.0 + t);
        let (blo, bhi) = (lo + vel * t, hi + vel * t);
        let d = Vec3::new(
            (blo.x - x.p.x).max(x.p.x - bhi.x).max(0.0),
            (blo.y - x.p.y).max(x.p.y - bhi.y).max(0.0),
            (blo.z - x.p.z).max(x.p.z - bhi.z).max(0.0),
        )
        .norm();
        assert!(d >= 0.1 - 1e-6, "t = {t}: {d} m from the moving box");
    }
}

#[test]
fn bad_starts_are_statuses_and_braking_stays_within_the_jerk_limit() {
    let region = HPolytope::<3>::from_box(&Vec3::new(0.0, 0.0, 0.0), &Vec3::new(1.0, 1.0, 1.0));
    let base = LeaderProblem {
        t0: 0.0,
        start: State::at_rest(Vec3::new(0.5, 0.5, 0.5)),
        target: Vec3::new(0.9, 0.5, 0.5),
        limits: limits(),
        region: RegionRef::Space(&region),
    };
    let st = MpcSettings::default();
    let outside = LeaderProblem { start: State::at_rest(Vec3::new(2.0, 0.5, 0.5)), ..base };
    assert!(matches!(plan_leader(&outside, &st).status, PlanStatus::InfeasibleStart { .. }));
    let fast = LeaderProblem { start: State { v: Vec3::new(1.5, 0.0, 0.0), ..base.start }, ..base };
    assert!(matches!(plan_leader(&fast, &st).status, PlanStatus::InfeasibleStart { .. }));
    let nan = LeaderProblem { target: Vec3::new(f64::NAN, 0.0, 0.0), ..base };
    assert!(matches!(plan_leader(&nan, &st).status, PlanStatus::InfeasibleStart { .. }));
    // Empty region: the start cannot be inside.
    let mut empty = region.clone();
    empty.push(Vec3::x(), -1.0);
    let e = LeaderProblem { region: RegionRef::Space(&empty), ..base };
    assert!(matches!(plan_leader(&e, &st).status, PlanStatus::InfeasibleStart { .. }));
    // Moving fast towards a wall 0.4 m away: no plan can stop in time.
    let wall = LeaderProblem {
        start: State { p: Vec3::new(0.6, 0.5, 0.5), v: Vec3::new(0.99, 0.0, 0.0), a: Vec3::new(1.9, 0.0, 0.0) },
        ..base
    };
    let mut cache = MpcCache::default();
    let w = plan_leader_cached(&wall, &st, &mut cache);
    assert!(matches!(w.status, PlanStatus::Infeasible | PlanStatus::Failed { .. }), "{:?}", w.status);
    // The stage-wise solver cannot prove infeasibility; it hands the problem to Clarabel.
    assert_eq!((cache.stagewise, cache.fallbacks), (0, 1));
    // Braking from a start beyond the limits: jerk within j_max, finite, slowing down.
    let over = State { p: Vec3::zeros(), v: Vec3::new(1.3, 0.2, 0.0), a: Vec3::new(2.5, 0.0, 0.0) };
    let (tr, c) = braking(0.0, &over, &limits(), &st);
    assert!(c.jerk_ratio <= 1.0 + 1e-12, "{c:?}");
    let end = tr.final_state();
    assert!(end.is_finite() && end.v.norm() < 0.05 && end.a.norm() < 0.05, "{end:?}");
    let (_, c2) = braking(0.0, &State { v: Vec3::new(0.9, 0.0, 0.0), ..State::at_rest(Vec3::zeros()) }, &limits(), &st);
    assert!(c2.speed_ratio <= 1.0 + 1e-7 && c2.accel_ratio <= 1.0 + 1e-7, "{c2:?}");
}
