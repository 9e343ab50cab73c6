//! Random closed-loop cases for checking Theorem 1 (used by the property test and by
//! `examples/epsilon_study.rs`), and the start-up jerk demand that `skein check` reports.
//!
//! Theorem 1 promises ‖v_i‖ ≤ v_max, ‖a_i‖ ≤ a_max, ‖u_i‖ ≤ j_max for ε small enough, given
//! ‖v_i(0) − v_0(0)‖ ≤ δ_v and ‖a_i(0) − a_0(0)‖ ≤ δ_a. The proof needs the linear part of (12)
//! to stay within the jerk headroom, μ‖BᵀPζ_i‖ ≤ j_max − γ; at t = 0 that is a condition on ε
//! and the initial states which [`initial_jerk_demand`] evaluates exactly.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skein_core::consensus::ConsensusLaw;
use skein_core::dynamics::{State, Vec3};
use skein_core::riccati::ConsensusGain;

use crate::scenario::Scenario;

/// Which initial states a random case draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialClass {
    /// Theorem 1's set: ‖v_i(0)‖ ≤ δ_v, ‖a_i(0)‖ ≤ δ_a (leader at rest), positions within 0.1 m
    /// of the slots.
    Theorem,
    /// The switching set T_i of eq. (14) with the paper's r_i = 0.05 m, ρ_i = 0.02 m/s,
    /// κ_i = 0.02 m/s².
    Switching,
}

fn in_ball(rng: &mut ChaCha8Rng, radius: f64) -> Vec3 {
    loop {
        let v = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        if v.norm() <= 1.0 {
            // Half the draws on the sphere itself: the boundary is where limits are tested.
            return if rng.random::<bool>() && v.norm() > 0.0 { v.normalize() * radius } else { v * radius };
        }
    }
}

/// A copy of `base` with random admissible initial states of `class` and three random leader
/// targets within 3 m, deterministic in `seed`.
pub fn random_case(base: &Scenario, class: InitialClass, seed: u64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sc = base.clone();
    let (dv, da) = sc.limits.margins_over(&sc.leader_limits);
    let (rp, rv, ra) = match class {
        InitialClass::Theorem => (0.1, dv, da),
        InitialClass::Switching => (0.05, 0.02, 0.02),
    };
    let formation = sc.formations[sc.formation.0 as usize].clone();
    let start = sc.leader_start;
    for (i, a) in sc.agents.iter_mut().enumerate() {
        a.initial = State {
            p: start + formation.offset(i) + in_ball(&mut rng, rp),
            v: in_ball(&mut rng, rv),
            a: in_ball(&mut rng, ra),
        };
    }
    let mut p = start;
    sc.targets = (0..3)
        .map(|_| {
            p += in_ball(&mut rng, 3.0);
            p
        })
        .collect();
    sc.seed = seed;
    sc
}

/// μ‖BᵀPζ_i(0)‖ for each follower at the start of `sc` (m/s³): the linear part of eq. (12) that
/// must stay within j_max − j0_max for the jerk bound of Theorem 1, evaluated with the gain `gain`.
pub fn initial_jerk_demand_with(sc: &Scenario, gain: &ConsensusGain) -> Vec<f64> {
    let formation = &sc.formations[sc.formation.0 as usize];
    let rel: Vec<State> = sc
        .agents
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let mut x = a.initial;
            x.p -= formation.offset(i);
            x
        })
        .collect();
    let x0 = State::at_rest(sc.leader_start);
    let law = ConsensusLaw::new(gain, sc.mu, sc.leader_limits.j_max, sc.limits.j_max, sc.sign);
    (0..sc.n())
        .map(|i| {
            let id = skein_core::AgentId::from_index(i);
            let nbs = sc.graph.neighbours(id).iter().map(|j| &rel[j.index()]);
            let leader = sc.graph.has_leader_link(id).then_some(&x0);
            let z = ConsensusLaw::zeta(&rel[i], nbs, leader);
            let s = z.p * law.k[0] + z.v * law.k[1] + z.a * law.k[2];
            sc.mu * s.norm()
        })
        .collect()
}

/// [`initial_jerk_demand_with`] for the scenario's own ε.
pub fn initial_jerk_demand(sc: &Scenario) -> Vec<f64> {
    initial_jerk_demand_with(sc, &sc.gain)
}

/// The largest ε ≤ 1 (to 3 significant digits) for which the start-up jerk demand of every
/// follower is within j_max − j0_max, or `None` if even ε = 10⁻¹² is not enough. The gain grows
/// with ε, so the demand is monotone and bisection applies.
pub fn largest_epsilon_for_start(sc: &Scenario) -> Option<f64> {
    let headroom = sc.limits.j_max - sc.leader_limits.j_max;
    let ok = |eps: f64| {
        ConsensusGain::triple_integrator(eps)
            .map(|g| initial_jerk_demand_with(sc, &g).iter().all(|&d| d <= headroom))
            .unwrap_or(false)
    };
    if ok(1.0) {
        return Some(1.0);
    }
    let (mut lo, mut hi) = (1e-12f64, 1.0f64);
    if !ok(lo) {
        return None;
    }
    // Bisection in log space.
    while hi / lo > 1.001 {
        let mid = (lo * hi).sqrt();
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}
