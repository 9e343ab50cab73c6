//! `skein check`: what the controller will use, without running.

use serde_json::json;
use skein_sim::Scenario;

/// Prints the check report (text or JSON) to stdout.
pub fn check(sc: &Scenario, as_json: bool) -> Result<(), String> {
    let lambda_min = sc.graph.lambda_min();
    let mu_min = sc.graph.mu_min();
    let (dv, da) = sc.limits.margins_over(&sc.leader_limits);
    let headroom = sc.limits.j_max - sc.leader_limits.j_max;
    let demand = skein_sim::study::initial_jerk_demand(sc);
    let worst = demand.iter().copied().fold(0.0, f64::max);
    let eps_start = skein_sim::study::largest_epsilon_for_start(sc);
    let warnings = crate::check::warnings(sc, worst, headroom, eps_start);
    if as_json {
        let v = json!({
            "scenario": sc.name,
            "agents": sc.n(),
            "consensus_gain": sc.gain.k,
            "p3": sc.gain.p3,
            "riccati_residual": sc.gain.residual,
            "epsilon": sc.epsilon,
            "mu": sc.mu,
            "lambda_min": lambda_min,
            "mu_min": mu_min,
            "delta_v": dv,
            "delta_a": da,
            "jerk_headroom": headroom,
            "initial_jerk_demand": demand,
            "epsilon_max_for_start": eps_start,
            "edges": sc.graph.edges().iter().map(|(i, j)| [i.0, j.0]).collect::<Vec<_>>(),
            "leader_links": (1..=sc.n() as u32).filter(|&i| sc.graph.has_leader_link(skein_core::AgentId(i))).collect::<Vec<_>>(),
            "targets": sc.targets.len(),
            "obstacles": sc.obstacles.len(),
            "warnings": warnings,
        });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{}: ok ({} agents, {} targets, {} obstacles, {} formations)",
            sc.name,
            sc.n(),
            sc.targets.len(),
            sc.obstacles.len(),
            sc.formations.len()
        );
        println!(
            "  consensus gain B'P per axis (eps = {}): [{:.12}, {:.12}, {:.12}]",
            sc.epsilon, sc.gain.k[0], sc.gain.k[1], sc.gain.k[2]
        );
        println!("  Riccati residual {:.2e}", sc.gain.residual);
        println!("  lambda_min(L) = {lambda_min:.12}  smallest admissible mu = {mu_min:.12}  (mu = {})", sc.mu);
        println!("  delta_v = {dv} m/s  delta_a = {da} m/s^2  jerk headroom j_max - j0_max = {headroom} m/s^3");
        println!("  start-up jerk demand mu*|B'P zeta_i(0)| = {worst:.4} m/s^3 (must be <= headroom); largest epsilon for this start: {}", eps_start.map_or("none".to_string(), |e| format!("{e:.3}")));
        for w in &warnings {
            println!("  warning: {w}");
        }
    }
    Ok(())
}

/// Warnings about ε for this scenario.
pub fn warnings(sc: &Scenario, worst_demand: f64, headroom: f64, eps_start: Option<f64>) -> Vec<String> {
    let mut w = Vec::new();
    if worst_demand > headroom {
        w.push(format!(
            "at t = 0 the linear part of the consensus law asks mu*|B'P zeta| = {worst_demand:.3} m/s^3 > j_max - j0_max = {headroom} m/s^3: \
             the jerk guard will clip the command (Theorem 1's bound needs epsilon <= {} for this start, or initial states closer to the formation)",
            eps_start.map_or("< 1e-12".to_string(), |e| format!("{e:.3e}"))
        ));
    }
    let verified = skein_core::consensus::VERIFIED_EPSILON_MAX;
    if sc.epsilon > verified {
        w.push(format!(
            "epsilon = {} is outside (0, {verified}], the range over which the closed loop was verified to stay within the jerk limit \
             from the switching sets T_i with the paper's limits (docs/consensus.md)",
            sc.epsilon
        ));
    }
    w
}
