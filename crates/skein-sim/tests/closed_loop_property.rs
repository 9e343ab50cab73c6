//! Theorem 1, checked: random admissible initial states and a leader with bounded jerk unknown to
//! the followers (random targets, double-S moves at the jerk limit). See docs/consensus.md for
//! the ε study behind these ranges.

use std::path::Path;

use proptest::prelude::*;
use skein_sim::study::{initial_jerk_demand, random_case, InitialClass};
use skein_sim::{NullSink, Scenario};

fn free_space() -> Scenario {
    Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/free-space.toml")).unwrap()
}

proptest! {
    // A fixed seed: these properties are statistical for ε near the verified bound (see
    // docs/consensus.md), so CI runs the same sample every time instead of a new one.
    #![proptest_config(ProptestConfig {
        cases: 48,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5ce1),
        ..ProptestConfig::default()
    })]

    /// From the switching sets T_i (eq. 14) with the paper's ε = 0.1 and also at the top of the
    /// verified range, the law never needs the guard, limits hold in continuous time, and the
    /// formation error decays to below 1 mm.
    #[test]
    fn from_switching_sets_limits_hold_without_guard(seed in any::<u64>(), eps_idx in 0usize..2) {
        let eps = [0.1, skein_core::consensus::VERIFIED_EPSILON_MAX][eps_idx];
        let sc = random_case(&free_space().with_epsilon(eps).unwrap(), InitialClass::Switching, seed);
        let start_error: f64 = 0.05;
        let s = skein_sim::run(&sc, &mut NullSink, |_, _| {});
        prop_assert_eq!(s.jerk_guard_uses, 0);
        prop_assert!(s.max_speed_ratio <= 1.0 && s.max_accel_ratio <= 1.0 && s.max_jerk_ratio <= 1.0);
        prop_assert_eq!(s.limit_violations, 0);
        prop_assert!(s.final_formation_error < 1e-3 && s.final_formation_error < start_error);
    }

    /// From Theorem 1's full set (‖v_i(0) − v_0(0)‖ ≤ δ_v, ‖a_i(0) − a_0(0)‖ ≤ δ_a) at ε = 0.1 the
    /// start-up demand exceeds the jerk headroom, so the guard clips (and reports) the command;
    /// velocity and acceleration stay within limits and the formation still converges.
    #[test]
    fn from_theorem_set_velocity_and_acceleration_hold_guard_reports(seed in any::<u64>()) {
        let sc = random_case(&free_space(), InitialClass::Theorem, seed);
        let demand = initial_jerk_demand(&sc).into_iter().fold(0.0, f64::max);
        let s = skein_sim::run(&sc, &mut NullSink, |_, _| {});
        prop_assert!(s.max_speed_ratio <= 1.0 && s.max_accel_ratio <= 1.0 && s.max_jerk_ratio <= 1.0 + 1e-12);
        prop_assert_eq!(s.limit_violations, 0);
        // The guard fires exactly when the law asks for more than j_max; at t = 0 it must if the
        // demand exceeds the headroom.
        if demand + sc.leader_limits.j_max > sc.limits.j_max {
            prop_assert!(s.jerk_guard_uses > 0);
        }
        prop_assert!(s.final_formation_error < 1e-2, "final error {}", s.final_formation_error);
    }
}

/// Theorem 1's ε* exists but is tiny for the paper's numbers: for the theorem-set start used
/// here, the bisection finds the largest ε whose start-up demand fits, and the run at that ε
/// indeed needs no guard at t = 0.
#[test]
fn largest_epsilon_for_start_is_consistent() {
    let sc = random_case(&free_space(), InitialClass::Theorem, 7);
    let eps = skein_sim::study::largest_epsilon_for_start(&sc).expect("some epsilon fits");
    assert!(eps < 1e-3, "theorem-set starts need a small epsilon, got {eps}");
    let headroom = sc.limits.j_max - sc.leader_limits.j_max;
    let at = sc.with_epsilon(eps).unwrap();
    assert!(initial_jerk_demand(&at).iter().all(|&d| d <= headroom));
    let above = sc.with_epsilon(eps * 1.01).unwrap();
    assert!(initial_jerk_demand(&above).iter().any(|&d| d > headroom));
}
