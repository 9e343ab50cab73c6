//! `skein check`: what the controller will use, without running.

use serde_json::json;
use skein_sim::Scenario;

/// Prints the check report (text or JSON) to stdout.
pub fn check(sc: &Scenario, as_json: bool) -> Result<(), String> {
    let lambda_min = sc.graph.lambda_min();
    let mu_min = sc.graph.mu_min();
    let (dv, da) = sc.limits.margins_over(&sc.leader_limits);
    let headroom = sc.limits.j_max - sc.leader_limits.j_max;
    let warnings = skein_core::consensus::epsilon_warnings(sc.epsilon, &sc.limits, &sc.leader_limits);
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
            "edges": sc.graph.edges().iter().map(|(i, j)| [i.0, j.0]).collect::<Vec<_>>(),
            "leader_links": (1..=sc.n() as u32).filter(|&i| sc.graph.has_leader_link(skein_core::AgentId(i))).collect::<Vec<_>>(),
            "targets": sc.targets.len(),
            "obstacles": sc.obstacles.len(),
            "warnings": warnings,
        });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        println!("{}: ok ({} agents, {} targets, {} obstacles, {} formations)", sc.name, sc.n(), sc.targets.len(), sc.obstacles.len(), sc.formations.len());
        println!("  consensus gain B'P per axis (eps = {}): [{:.12}, {:.12}, {:.12}]", sc.epsilon, sc.gain.k[0], sc.gain.k[1], sc.gain.k[2]);
        println!("  Riccati residual {:.2e}", sc.gain.residual);
        println!("  lambda_min(L) = {lambda_min:.12}  smallest admissible mu = {mu_min:.12}  (mu = {})", sc.mu);
        println!("  delta_v = {dv} m/s  delta_a = {da} m/s^2  jerk headroom j_max - j0_max = {headroom} m/s^3");
        for w in &warnings {
            println!("  warning: {w}");
        }
    }
    Ok(())
}
