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
            "output_estimate_bytes": sc.output_estimate(),
            "memory_estimate_bytes": sc.memory_estimate(),
            "agreement_delay_limit_s": sc.cycle.as_ref().map(|_| sc.tolerated_delay()),
            "link_delay_admitted_s": sc.admitted_link_delay(),
            "link_delay_safe_s": sc.cycle.as_ref().and(sc.largest_safe_link_delay()),
            "fallback_delay_s": sc.fallback_delay(),
            "templates": guidance(sc).iter().map(|g| g.json()).collect::<Vec<_>>(),
            "warnings": warnings,
        });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{}: ok ({}, {}, {}, {})",
            sc.name,
            count(sc.n(), "agent"),
            count(sc.targets.len(), "target"),
            count(sc.obstacles.len(), "obstacle"),
            count(sc.formations.len(), "formation")
        );
        println!(
            "  consensus gain B'P per axis (eps = {}): [{:.12}, {:.12}, {:.12}]",
            sc.epsilon, sc.gain.k[0], sc.gain.k[1], sc.gain.k[2]
        );
        println!("  Riccati residual {:.2e}", sc.gain.residual);
        println!("  lambda_min(L) = {lambda_min:.12}  smallest admissible mu = {mu_min:.12}  (mu = {})", sc.mu);
        println!("  delta_v = {dv} m/s  delta_a = {da} m/s^2  jerk headroom j_max - j0_max = {headroom} m/s^3");
        println!("  start-up jerk demand mu*|B'P zeta_i(0)| = {worst:.4} m/s^3 (must be <= headroom); largest epsilon for this start: {}", eps_start.map_or("none".to_string(), |e| format!("{e:.3}")));
        println!(
            "  output about {} (trajectory.csv), memory about {}",
            skein_sim::scenario::bytes(sc.output_estimate()),
            skein_sim::scenario::bytes(sc.memory_estimate())
        );
        if sc.cycle.is_some() {
            println!(
                "  network: the cycle is timed for message delays (delay + jitter) up to {} s (timing.link_delay = {} s, in \
                 whole control steps: {} per round of Algorithm 1 and per hop of the agreement); a longer delay holds every \
                 commit; dt1 = {} s admits timing.link_delay up to {} s, a hold's alarm (reaching the team in {} s now) \
                 up to {} s",
                skein_sim::scenario::num(sc.tolerated_delay()),
                skein_sim::scenario::num(sc.timing.link_delay),
                sc.timing.round_steps(),
                skein_sim::scenario::num(sc.timing.dt1),
                sc.admitted_link_delay().map_or("none".into(), skein_sim::scenario::num),
                skein_sim::scenario::num(sc.alarm_reach()),
                sc.largest_safe_link_delay().map_or("none".into(), skein_sim::scenario::num)
            );
            println!(
                "  beyond it, after {} held commits every agent goal-seeks on its own plans (the decentralised fallback), \
                 which makes progress under delays up to {} s (a plan must reach every agent, {} hops away at most, before \
                 the others plan again: on a slow link the own paths stand for up to {} epochs)",
                skein_core::agent::FALLBACK_HOLDS,
                sc.fallback_delay().map_or("none".into(), skein_sim::scenario::num),
                sc.diameter(),
                sc.cycle.as_ref().map_or(1, |c| skein_core::agent::max_period(c.switch.mpc.horizon, 1.0 / sc.timing.planner_rate))
            );
        }
        for g in guidance(sc) {
            println!("  {}", g.text());
        }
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
    let out = sc.output_estimate();
    if out > 1e9 {
        w.push(format!(
            "trajectory.csv will be about {} ({} agents, {} s at {} Hz); simulation.record_rate sets its size",
            skein_sim::scenario::bytes(out),
            sc.n(),
            skein_sim::scenario::num(sc.duration),
            skein_sim::scenario::num(sc.record_rate)
        ));
    }
    for f in &sc.formations {
        let o = &f.offsets;
        let closest = (0..o.len())
            .flat_map(|i| ((i + 1)..o.len()).map(move |k| (i, k)))
            .map(|(i, k)| ((o[i] - o[k]).norm(), i, k))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, i, k)) = closest.filter(|c| c.0 <= sc.team_tolerance) {
            w.push(format!(
                "formation {:?}: slots {} and {} are {} m apart, within targets.team_tolerance = {} m: a follower at the other's                  slot would count as arrived",
                f.name,
                i + 1,
                k + 1,
                skein_sim::scenario::num(d),
                skein_sim::scenario::num(sc.team_tolerance)
            ));
        }
    }
    let mem = sc.memory_estimate();
    if mem > 4e9 {
        w.push(format!(
            "{} agents need about {} of memory (estimated from measured cluttered runs)",
            sc.n(),
            skein_sim::scenario::bytes(mem)
        ));
    }
    w
}

/// "1 target", "2 targets".
pub fn count(n: usize, noun: &str) -> String {
    format!("{n} {noun}{}", if n == 1 { "" } else { "s" })
}

/// What `check` says about one formation template: its size across and along the direction of
/// flight, the narrowest passage it fits, and whether the field of view holds it.
pub struct Guidance {
    name: String,
    priority: i64,
    /// Extents of the slot centres across (horizontal, ⊥ flight), along and vertically, m.
    across: f64,
    along: f64,
    height: f64,
    /// Extents along the world's x and y axes, m (templates are not rotated).
    extent_x: f64,
    extent_y: f64,
    /// r + planning clearance + fit_margin, m: the room each outer slot needs beyond its centre.
    margin: f64,
    /// The narrowest passage (wall to wall) the template fits through, m.
    passage: f64,
    /// The largest distance between two slots, m.
    diameter: f64,
    /// The field of view, m (None: no regions).
    fov: Option<f64>,
}

impl Guidance {
    fn text(&self) -> String {
        use skein_sim::scenario::num;
        let mut s = format!(
            "template {:?} (priority {}): slot centres {} m across x {} m along the first leg (leader's start to target 1), {} m high; \
             fits a passage on that leg at least {} m wide, one along x {} m, along y {} m (slot extent + 2 x {} m: radius, planning clearance, fit_margin)",
            self.name,
            self.priority,
            num(self.across),
            num(self.along),
            num(self.height),
            num(self.passage),
            num(self.extent_y + 2.0 * self.margin),
            num(self.extent_x + 2.0 * self.margin),
            num(self.margin)
        );
        if let Some(fov) = self.fov {
            let spare = fov - self.diameter - self.margin;
            s += &if spare > 0.0 {
                format!(
                    "; its farthest slots are {} m apart: every member sees the whole formation (field of view {} m, {} m to spare ahead)",
                    num(self.diameter),
                    num(fov),
                    num(spare)
                )
            } else {
                format!(
                    "; its farthest slots are {} m apart, beyond the field of view {} m less {} m: the common region cannot hold it and it never keeps up",
                    num(self.diameter),
                    num(fov),
                    num(self.margin)
                )
            };
        }
        s
    }

    fn json(&self) -> serde_json::Value {
        json!({
            "name": self.name,
            "priority": self.priority,
            "across_m": self.across,
            "along_m": self.along,
            "height_m": self.height,
            "slot_margin_m": self.margin,
            "narrowest_passage_m": self.passage,
            "passage_along_x_m": self.extent_y + 2.0 * self.margin,
            "passage_along_y_m": self.extent_x + 2.0 * self.margin,
            "diameter_m": self.diameter,
            "field_of_view_m": self.fov,
            "fits_field_of_view": self.fov.map(|f| f - self.diameter - self.margin > 0.0),
        })
    }
}

/// [`Guidance`] for every template of the scenario.
pub fn guidance(sc: &Scenario) -> Vec<Guidance> {
    use skein_core::Vec3;
    let d = sc.targets.first().map_or(Vec3::x(), |t| t - sc.leader_start);
    let flat = Vec3::new(d.x, d.y, 0.0);
    let along_dir = if flat.norm() > 1e-9 { flat / flat.norm() } else { Vec3::x() };
    let across_dir = Vec3::new(-along_dir.y, along_dir.x, 0.0);
    let fit_margin = sc.cycle.as_ref().map_or(0.0, |c| c.fit_margin);
    let margin = sc.vehicle_radius + sc.planning_clearance + fit_margin;
    // The narrowest field of view of the team (agents may have their own).
    let fov = sc.regions.as_ref().map(|_| sc.agents.iter().map(|a| sc.fov_of(a.id)).fold(f64::INFINITY, f64::min));
    sc.formations
        .iter()
        .map(|f| {
            let extent = |dir: &Vec3| {
                let (lo, hi) = f
                    .offsets
                    .iter()
                    .map(|o| o.dot(dir))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
                if lo.is_finite() {
                    hi - lo
                } else {
                    0.0
                }
            };
            let across = extent(&across_dir);
            let mut diameter: f64 = 0.0;
            for (i, a) in f.offsets.iter().enumerate() {
                for b in &f.offsets[i + 1..] {
                    diameter = diameter.max((a - b).norm());
                }
            }
            Guidance {
                name: f.name.clone(),
                priority: f.priority as i64,
                across,
                along: extent(&along_dir),
                height: extent(&Vec3::z()),
                extent_x: extent(&Vec3::x()),
                extent_y: extent(&Vec3::y()),
                margin,
                passage: across + 2.0 * margin,
                diameter,
                fov,
            }
        })
        .collect()
}
