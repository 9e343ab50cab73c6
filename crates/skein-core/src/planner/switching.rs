//! Collision-free formation switching (Sect. 4.3, Problem 3): agent i plans its own
//! trajectory to the set T_i of eq. (14) around its slot p_i^{f2} = c + Δp_i^{f2},
//!
//! ```text
//! T_i = { x : ‖p − p_i^{f2}‖ ≤ r_i, ‖v‖ ≤ ρ_i, ‖a‖ ≤ κ_i }      (paper: 0.05 m, 0.02 m/s, 0.02 m/s²)
//! ```
//!
//! within its own limits, inside its obstacle-free region, and apart from the others.
//!
//! **Inter-agent avoidance: linear safe corridors** (Park & Kim 2022), chosen over the DMPC
//! scheme of Luis & Schoellig because it gives a hard guarantee with simultaneous replanning.
//! Every agent broadcasts its plan; for each neighbour j and each piece k of the horizon, both
//! agents compute the *same* plane from the two previous plans: the max-margin plane between the
//! convex hulls of the Bézier control points of i's and j's previous plans on that piece (the
//! min-norm point of their Minkowski difference, always computed with the lower id first so the
//! two agents get bit-identical planes). Agent i keeps every control point of its new piece k at
//! least r + margin/2 on its side, j on the other; the two curves then stay ≥ 2r + margin apart
//! over the whole piece (convex-hull property), whatever each of them plans.
//!
//! Recursive feasibility: plans end at rest and replanning happens on the plan's grid, so the
//! previous plan, shifted and extended by standing still, satisfies the new planes (its control
//! points are on the far side of the max-margin plane by half the previous separation ≥ r +
//! margin/2) — the problem stays feasible as long as the region does. The first plans are
//! "stay where you are".

use serde::{Deserialize, Serialize};

use super::leader::{solve_plan, Extra, LeaderProblem, MpcCache, MpcSettings, Plan, RegionRef};
use crate::dynamics::{Limits, State, Vec3};
use crate::geometry::minnorm::min_norm_point;
use crate::graph::AgentId;
use crate::trajectory::Trajectory;

/// The set T_i of eq. (14): tolerances around the slot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetSet {
    /// r_i: position tolerance, m.
    pub radius: f64,
    /// ρ_i: speed tolerance, m/s.
    pub speed: f64,
    /// κ_i: acceleration tolerance, m/s².
    pub accel: f64,
}

impl Default for TargetSet {
    fn default() -> Self {
        Self { radius: 0.05, speed: 0.02, accel: 0.02 }
    }
}

impl TargetSet {
    /// Whether `x` is in T_i around `slot` (m).
    pub fn contains(&self, x: &State, slot: &Vec3) -> bool {
        (x.p - slot).norm() <= self.radius && x.v.norm() <= self.speed && x.a.norm() <= self.accel
    }
}

/// The switching condition (Sect. 4.3): the switch ends when every agent is inside its T_i.
/// The worst values are reported with the verdict (for the event the cycle records).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchCheck {
    /// Every agent is in its T_i.
    pub complete: bool,
    /// max ‖p_i − p_i^{f2}‖, m.
    pub max_distance: f64,
    /// max ‖v_i‖, m/s.
    pub max_speed: f64,
    /// max ‖a_i‖, m/s².
    pub max_accel: f64,
}

/// Checks the switching condition for measured `states` and their `slots` (same order).
pub fn switch_check(states: &[State], slots: &[Vec3], target: &TargetSet) -> SwitchCheck {
    let mut c = SwitchCheck { complete: true, max_distance: 0.0, max_speed: 0.0, max_accel: 0.0 };
    for (x, slot) in states.iter().zip(slots) {
        c.complete &= target.contains(x, slot);
        c.max_distance = c.max_distance.max((x.p - slot).norm());
        c.max_speed = c.max_speed.max(x.v.norm());
        c.max_accel = c.max_accel.max(x.a.norm());
    }
    c
}

/// Deadlock detection and resolution. Corridors keep agents apart but can hold them still in
/// symmetric situations (an antipodal swap: everyone waits at the shared planes). An agent that
/// has not come 1 cm closer to its slot for `window` s takes a detour for `detour` s: it plans
/// towards a subgoal turned to the right of its goal direction (in the horizontal plane, z up);
/// all agents turning the same way makes a roundabout that dissolves the jam.
///
/// A perfectly symmetric jam stays symmetric under the same detour for everyone (the ring of an
/// antipodal swap just rotates in place), so two things break it: the windows are staggered by
/// agent, agent i waiting `window · (1 + (i mod 4)/4)` ([`DeadlockMonitor::for_agent`]), and a
/// detour that follows another without 1 cm of progress in between turns 1.6 times as far (at
/// most [`MAX_TURN`]): past a right angle the subgoal points partly outwards, the one direction a
/// tight ring's planes leave free, so the ring opens while it turns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeadlockMonitor {
    /// No-progress time before a detour, s (agent 0's; see [`DeadlockMonitor::for_agent`]).
    pub window: f64,
    /// Duration of a detour, s.
    pub detour: f64,
    /// Turn of the subgoal direction, rad (clockwise seen from above).
    pub turn: f64,
    best: f64,
    since: f64,
    detour_until: f64,
    #[serde(default)]
    stagger: f64,
    /// Detours in a row without 1 cm of progress between them.
    #[serde(default)]
    level: u32,
    /// The closest distance to the slot before the last detour, m.
    #[serde(default = "infinite")]
    before: f64,
}

fn infinite() -> f64 {
    f64::INFINITY
}

/// The largest detour turn, rad.
pub const MAX_TURN: f64 = 2.0;

impl DeadlockMonitor {
    /// A monitor with the given window and detour times (s) and turn (rad).
    pub fn new(window: f64, detour: f64, turn: f64) -> Self {
        Self {
            window,
            detour,
            turn,
            best: f64::INFINITY,
            since: 0.0,
            detour_until: f64::NEG_INFINITY,
            stagger: 0.0,
            level: 0,
            before: f64::INFINITY,
        }
    }

    /// The monitor of agent `index` (0-based): its window is `window · (1 + (index mod 4)/4)`.
    pub fn for_agent(self, index: usize) -> Self {
        Self { stagger: self.window * (index % 4) as f64 / 4.0, ..self }
    }

    /// Whether no progress was made for the window by time `t` (s), outside a detour (a detour
    /// is about to start, or the agent waits).
    pub fn stalled(&self, t: f64) -> bool {
        self.best.is_finite() && t >= self.detour_until && t - self.since > self.window + self.stagger
    }

    /// Whether [`Self::stalled`] holds at `t` (s) after a detour that brought no progress: the
    /// detours have been tried and did not help (the give-way rule's jam, agent/give_way.rs).
    pub fn stalled_again(&self, t: f64) -> bool {
        self.stalled(t) && self.before.is_finite() && self.best >= self.before - 0.01
    }

    /// The point to plan towards at time `t` (s) from position `p` for `slot` (m), and whether a
    /// detour started now (to be reported).
    pub fn goal(&mut self, t: f64, p: &Vec3, slot: &Vec3, target: &TargetSet) -> (Vec3, bool) {
        self.goal_along(t, p, slot, (slot - p).norm(), target)
    }

    /// [`Self::goal`] aiming at `aim` (m) with progress measured on `remaining` (m), the
    /// distance still to go along a route (which may first lead away from the goal).
    pub fn goal_along(&mut self, t: f64, p: &Vec3, aim: &Vec3, remaining: f64, target: &TargetSet) -> (Vec3, bool) {
        let (slot, d) = (aim, remaining);
        let mut started = false;
        // Progress is measured between detours only: a detour moves away on purpose, and
        // counting that as "no progress" chained detours into a runaway (agent 0 of a square →
        // line switch flew 7.8 m off after 17 detours; regression kept in the switch test).
        if t >= self.detour_until {
            if d < self.best - 0.01 {
                self.best = d;
                self.since = t;
            }
            if t - self.since > self.window + self.stagger && d > target.radius {
                // A detour that follows another without progress in between escalates the turn.
                let progressed = self.best < self.before - 0.01;
                self.level = if progressed { 0 } else { self.level + 1 };
                self.before = self.before.min(self.best);
                self.detour_until = t + self.detour;
                // Measured afresh once the detour is over.
                self.best = f64::INFINITY;
                started = true;
            }
        }
        if t < self.detour_until {
            let turn = if self.level == 0 { self.turn } else { (self.turn * 1.6).min(MAX_TURN) };
            let (c, s) = (turn.cos(), turn.sin());
            let dir = slot - p;
            // Clockwise turn about z.
            let turned = Vec3::new(c * dir.x + s * dir.y, -s * dir.x + c * dir.y, dir.z);
            return (p + turned * 0.5, started);
        }
        (*slot, started)
    }
}

/// One agent's switching problem for one cycle.
#[derive(Debug, Clone, Copy)]
pub struct SwitchProblem<'a> {
    /// This agent.
    pub me: AgentId,
    /// Plan start, s (on the grid of the previous plans).
    pub t0: f64,
    /// Measured state at t0.
    pub start: State,
    /// The slot p_i^{f2}, m.
    pub slot: Vec3,
    /// Own limits (eq. 3).
    pub limits: Limits,
    /// The agent's region for its centre.
    pub region: RegionRef<'a>,
    /// Own previous plan (as broadcast).
    pub previous: &'a Trajectory,
    /// The neighbours' previous plans (as received).
    pub neighbours: &'a [(AgentId, &'a Trajectory)],
    /// Vehicle radius r, m.
    pub radius: f64,
    /// Extra separation beyond 2r, m.
    pub margin: f64,
}

/// Room, m, in the per-piece locality test of [`plan_switch_cached`]: where a vehicle is against
/// where its path says (tracking) and rounding.
pub const PIECE_SLACK: f64 = 0.1;

/// Points whose convex hull contains `tr` on [ta, tb]: the Bézier control points of every
/// constant-jerk sub-piece (before and after the plan, the held state).
pub fn hull_points(tr: &Trajectory, ta: f64, tb: f64) -> Vec<Vec3> {
    let mut pts = Vec::with_capacity(8);
    let mut t = ta;
    while t < tb {
        // Each sub-piece with the jerk that holds on it; a sliver left by rounding of the grid
        // times (1e-16 s) is a sub-piece too, never merged with its neighbour (whose jerk
        // differs).
        let (x, j) = tr.sample(t);
        let end = tr.segment_at(t).map_or(tb, |s| s.t1().min(tb));
        let end = if end <= t { tb } else { end };
        let h = end - t;
        let e = x.propagate(&j, h);
        pts.extend([x.p, x.p + x.v * (h / 3.0), x.p + x.v * (2.0 * h / 3.0) + x.a * (h * h / 6.0), e.p]);
        t = end;
    }
    if pts.is_empty() {
        pts.push(tr.state_at(ta).p);
    }
    pts
}

/// The corridor of agent `me` against neighbour `other` on [ta, tb]: (n, c) with nᵀP ≥ c + s
/// the side `me` keeps, computed identically by both agents, and the separation of the two
/// previous plans' hulls (m).
pub fn corridor_plane(
    me: AgentId,
    mine: &Trajectory,
    other: AgentId,
    theirs: &Trajectory,
    ta: f64,
    tb: f64,
) -> (Vec3, f64, f64) {
    let (lo_tr, hi_tr) = if me < other { (mine, theirs) } else { (theirs, mine) };
    let lo = hull_points(lo_tr, ta, tb);
    let hi = hull_points(hi_tr, ta, tb);
    let diff: Vec<Vec3> = lo.iter().flat_map(|p| hi.iter().map(move |q| p - q)).collect();
    let mn = min_norm_point(&diff);
    let sep = mn.distance;
    // Degenerate (coincident hulls): any fixed axis; the constraint is then infeasible for one
    // of the two and reported, never silently ignored.
    let n = if sep > 0.0 { mn.point / sep } else { Vec3::x() };
    let lo_min = lo.iter().map(|p| n.dot(p)).fold(f64::INFINITY, f64::min);
    let hi_max = hi.iter().map(|p| n.dot(p)).fold(f64::NEG_INFINITY, f64::max);
    let c = 0.5 * (lo_min + hi_max);
    if me < other {
        (n, c, sep)
    } else {
        (-n, -c, sep)
    }
}

/// Settings of the switching planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchSettings {
    /// The MPC grid and weights (steps, horizon, terminal weights, jerk weight, tightening).
    pub mpc: MpcSettings,
    /// Weight on the distance to the slot along the horizon, 1/m² per s.
    pub running_position: f64,
}

impl Default for SwitchSettings {
    fn default() -> Self {
        Self {
            mpc: MpcSettings { q_p: 20.0, q_v: 1.0, q_a: 0.1, r: 0.02, ..MpcSettings::default() },
            running_position: 5.0,
        }
    }
}

/// Plans one agent's switching trajectory (ends at rest) against its neighbours' corridors.
/// Outcomes are statuses as for the leader; the smallest previous-plan separation over the
/// corridors is returned beside the plan (m).
///
/// ```
/// use skein_core::geometry::HPolytope;
/// use skein_core::planner::leader::{PlanStatus, RegionRef};
/// use skein_core::planner::switching::{plan_switch, SwitchProblem, SwitchSettings};
/// use skein_core::trajectory::Trajectory;
/// use skein_core::{AgentId, Limits, State, Vec3};
///
/// // Agent 1 goes 1 m to its new slot while agent 2 holds still 0.5 m beside its start. The
/// // corridor between their previous plans (the plane y = 0.25 pulled in by r + margin/2)
/// // keeps them apart whatever agent 2 plans in the meantime.
/// let region = HPolytope::<3>::from_box(&Vec3::new(-1.0, -1.0, 0.0), &Vec3::new(2.0, 1.0, 2.0));
/// let start = State::at_rest(Vec3::new(0.0, 0.0, 1.0));
/// let mine = Trajectory::hold(0.0, start);
/// let other = Trajectory::hold(0.0, State::at_rest(Vec3::new(0.0, 0.5, 1.0)));
/// let neighbours = [(AgentId(2), &other)];
/// let problem = SwitchProblem {
///     me: AgentId(1),
///     t0: 0.0,
///     start,
///     slot: Vec3::new(1.0, 0.0, 1.0),
///     limits: Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 },
///     region: RegionRef::Space(&region),
///     previous: &mine,
///     neighbours: &neighbours,
///     radius: 0.1,
///     margin: 0.02,
/// };
/// let mut settings = SwitchSettings::default();
/// settings.mpc.horizon = 4.0; // 20 pieces of 0.2 s
/// let (plan, separation) = plan_switch(&problem, &settings);
/// assert_eq!(plan.status, PlanStatus::Solved);
/// let tr = plan.trajectory.unwrap();
/// let end = tr.final_state().p;
/// assert!((end - Vec3::new(1.0, 0.0, 1.0)).norm() < 0.05, "at its slot: {end}");
/// assert!(separation >= 0.2, "2r apart from the other's plan: {separation}");
/// assert!(tr.final_state().v.norm() < 1e-6, "every plan ends at rest");
/// ```
pub fn plan_switch(problem: &SwitchProblem<'_>, settings: &SwitchSettings) -> (Plan, f64) {
    plan_switch_cached(problem, settings, &mut MpcCache::default())
}

/// [`plan_switch`] with a solver kept between cycles (see [`MpcCache`]).
pub fn plan_switch_cached(problem: &SwitchProblem<'_>, settings: &SwitchSettings, cache: &mut MpcCache) -> (Plan, f64) {
    let n = settings.mpc.steps.max(1);
    let h = settings.mpc.horizon / n as f64;
    let keep = problem.radius + 0.5 * problem.margin;
    let mut halfspaces = Vec::with_capacity(n * problem.neighbours.len());
    let mut min_sep = f64::INFINITY;
    let v = problem.limits.v_max;
    let apart = 2.0 * problem.radius + problem.margin + PIECE_SLACK;
    for &(id, theirs) in problem.neighbours {
        let here = theirs.state_at(problem.t0).p;
        for k in 0..n {
            let ta = problem.t0 + k as f64 * h;
            // Per piece (issue 21): over [ta, ta + h] this plan stays within v_max·(ta + h − t0)
            // of its start (its speed is held to v_max), and the other flies its known piece or,
            // planning at the same instant from where that path has it, stays as near its start
            // (the team's vehicles share their limits). Boxes of both farther apart than
            // 2r + margin: this piece cannot meet the other's, whatever either plans — no plane.
            let reach = v * (ta + h - problem.t0) + PIECE_SLACK;
            let mine = (problem.start.p - Vec3::repeat(reach), problem.start.p + Vec3::repeat(reach));
            if let Some((lo, hi)) = theirs.bounds_between(ta, ta + h) {
                let (lo, hi) = (lo.inf(&(here - Vec3::repeat(reach))), hi.sup(&(here + Vec3::repeat(reach))));
                let d = (lo - mine.1).sup(&(mine.0 - hi)).sup(&Vec3::zeros());
                if d.norm() > apart {
                    continue;
                }
            }
            let (nrm, c, sep) = corridor_plane(problem.me, problem.previous, id, theirs, ta, ta + h);
            min_sep = min_sep.min(sep);
            halfspaces.push((k, nrm, c + keep));
        }
    }
    let leader_like = LeaderProblem {
        t0: problem.t0,
        start: problem.start,
        target: problem.slot,
        limits: problem.limits,
        region: problem.region,
    };
    let extra = Extra { halfspaces, terminal_rest: true, running_position: settings.running_position };
    (solve_plan(&leader_like, &settings.mpc, &extra, cache), min_sep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::HPolytope;
    use crate::planner::leader::PlanStatus;
    use crate::poly;

    fn rnd(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    struct Outcome {
        min_distance: f64,
        max_ratios: [f64; 3],
        arrived_at: Option<f64>,
        failures: usize,
        detours: usize,
        stagewise: u64,
        fallbacks: u64,
    }

    /// Synchronous team: every `cycle` s each agent replans from its measured state against the
    /// others' previous plans and flies its plan for one cycle. Distances and limits are
    /// checked on the executed motion in continuous time.
    fn fly(starts: &[Vec3], slots: &[Vec3], radius: f64, time_limit: f64, region: Option<&HPolytope<3>>) -> Outcome {
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
        let st = SwitchSettings::default();
        let h = st.mpc.horizon / st.mpc.steps as f64;
        let cycle = 2.0 * h;
        let n = starts.len();
        let mut states: Vec<State> = starts.iter().map(|p| State::at_rest(*p)).collect();
        let mut plans: Vec<Trajectory> = states.iter().map(|x| Trajectory::hold(0.0, *x)).collect();
        let target = TargetSet::default();
        let mut out = Outcome {
            min_distance: f64::INFINITY,
            max_ratios: [0.0; 3],
            arrived_at: None,
            failures: 0,
            detours: 0,
            stagewise: 0,
            fallbacks: 0,
        };
        let mut monitors: Vec<DeadlockMonitor> =
            (0..n).map(|i| DeadlockMonitor::new(1.0, 1.0, 1.6).for_agent(i)).collect();
        let mut caches: Vec<MpcCache> = (0..n).map(|_| MpcCache::default()).collect();
        let mut t = 0.0;
        while t < time_limit {
            if switch_check(&states, slots, &target).complete {
                out.arrived_at = Some(t);
                break;
            }
            let mut next = Vec::with_capacity(n);
            for i in 0..n {
                let nb: Vec<(AgentId, &Trajectory)> =
                    (0..n).filter(|&j| j != i).map(|j| (AgentId::from_index(j), &plans[j])).collect();
                let (goal, started) = monitors[i].goal(t, &states[i].p, &slots[i], &target);
                out.detours += usize::from(started);
                let pr = SwitchProblem {
                    me: AgentId::from_index(i),
                    t0: t,
                    start: states[i],
                    slot: goal,
                    limits: lim,
                    region: region.map_or(RegionRef::None, RegionRef::Space),
                    previous: &plans[i],
                    neighbours: &nb,
                    radius,
                    margin: 0.02,
                };
                let (plan, _) = plan_switch_cached(&pr, &st, &mut caches[i]);
                if t < 0.5 {
                    // The kept solver gives the plan a fresh solver gives.
                    let (fresh, _) = plan_switch(&pr, &st);
                    assert_eq!(fresh.status, plan.status);
                    assert!((fresh.cost - plan.cost).abs() <= 1e-6 * plan.cost.abs().max(1e-3) || plan.cost.is_nan());
                }
                match (plan.status, plan.trajectory) {
                    (PlanStatus::Solved, Some(tr)) => next.push(tr),
                    _ => {
                        // Keep flying the previous plan (feasible and corridor-safe).
                        out.failures += 1;
                        next.push(plans[i].clone());
                    }
                }
            }
            plans = next;
            // Fly one cycle on the common grid, checking every pair piece by piece.
            for step in 0..2 {
                let ta = t + step as f64 * h;
                let xs: Vec<(State, Vec3)> = plans.iter().map(|p| p.sample(ta)).collect();
                for i in 0..n {
                    let (x, j) = xs[i];
                    out.max_ratios[0] = out.max_ratios[0].max(poly::max_speed(&x, &j, h) / lim.v_max);
                    out.max_ratios[1] = out.max_ratios[1].max(poly::max_accel(&x, &j, h) / lim.a_max);
                    out.max_ratios[2] = out.max_ratios[2].max(j.norm() / lim.j_max);
                    for (xk, jk) in &xs[i + 1..] {
                        let d = poly::min_distance(&x, &j, xk, jk, h);
                        out.min_distance = out.min_distance.min(d);
                    }
                }
            }
            t += cycle;
            for i in 0..n {
                states[i] = plans[i].state_at(t);
            }
        }
        out.stagewise = caches.iter().map(|c| c.stagewise).sum();
        out.fallbacks = caches.iter().map(|c| c.fallbacks).sum();
        out
    }

    /// Regression: grid times that differ by rounding (a piece boundary 3e-16 s after the
    /// corridor's start) made `hull_points` cover the whole piece with the previous piece's
    /// jerk, so corridors were built from wrong hulls and plans later lost feasibility.
    #[test]
    fn hull_points_of_a_sliver_use_each_pieces_own_jerk() {
        let x0 = State::at_rest(Vec3::zeros());
        let tr = Trajectory::from_jerks(
            0.0,
            x0,
            &[(0.1 + 3e-16, Vec3::new(1.0, 0.0, 0.0)), (0.1, Vec3::new(-5.0, 2.0, 0.0))],
        );
        let pts = hull_points(&tr, 0.1, 0.2);
        let end = tr.state_at(0.2).p;
        let last = pts.last().unwrap();
        assert!((last - end).norm() < 1e-12, "{last:?} vs {end:?}");
        // Every sampled point of the curve is in the hull's bounding box at least.
        for k in 0..=100 {
            let p = tr.state_at(0.1 + 0.001 * k as f64).p;
            for ax in 0..3 {
                let lo = pts.iter().map(|q| q[ax]).fold(f64::INFINITY, f64::min);
                let hi = pts.iter().map(|q| q[ax]).fold(f64::NEG_INFINITY, f64::max);
                assert!(p[ax] >= lo - 1e-12 && p[ax] <= hi + 1e-12);
            }
        }
    }

    /// Square ↔ line for 4 agents around random reference points with random slot
    /// assignments: never closer than 2r (continuous time), within limits, every agent in T_i
    /// within a bounded time.
    #[test]
    fn square_line_switches_are_collision_free_and_end_in_the_target_sets() {
        let square = [[0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4], [0.4, -0.4]];
        let line = [[0.0, 0.6], [0.0, 0.2], [0.0, -0.2], [0.0, -0.6]];
        let r = 0.1;
        let mut s = 0x0bad_5eed_1234_5678u64;
        for case in 0..12 {
            let c = Vec3::new(4.0 * rnd(&mut s), 4.0 * rnd(&mut s), 1.0 + 0.5 * rnd(&mut s));
            let (from, to) = if case % 2 == 0 { (square, line) } else { (line, square) };
            // A random assignment of agents to the new slots.
            let mut perm = [0usize, 1, 2, 3];
            for i in (1..4).rev() {
                perm.swap(i, (rnd(&mut s) * (i + 1) as f64) as usize);
            }
            let starts: Vec<Vec3> = from.iter().map(|o| c + Vec3::new(o[0], o[1], 0.0)).collect();
            let slots: Vec<Vec3> = perm.iter().map(|&k| c + Vec3::new(to[k][0], to[k][1], 0.0)).collect();
            let o = fly(&starts, &slots, r, 20.0, None);
            // 2r plus the 0.02 m margin, less the 2·1e-6 m tightening absorbed at the start.
            assert!(o.min_distance >= 2.0 * r + 0.02 - 1e-5, "case {case}: {} m", o.min_distance);
            assert_eq!(o.failures, 0, "case {case}: recursive feasibility lost");
            // The stage-wise solver does all the work (before its refinement step, one solve of
            // case 6 stalled and went to Clarabel).
            assert!(
                o.stagewise > 0 && o.fallbacks == 0,
                "case {case}: {} stage-wise solves, {} fallbacks",
                o.stagewise,
                o.fallbacks
            );
            assert!(o.max_ratios.iter().all(|&q| q <= 1.0 + 1e-7), "case {case}: {:?}", o.max_ratios);
            assert!(o.arrived_at.is_some(), "case {case}: not in T_i after 20 s ({} failed plans)", o.failures);
        }
    }

    /// Antipodal swaps of 8 and 16 agents inside a narrow slab (0.3 m of height for vehicles
    /// of radius 0.1): everyone's straight path crosses the centre, the corridors alone would
    /// hold the team still there, and the deadlock monitor's detours dissolve the jam. No pair
    /// closer than 2r + margin, no planning failure, everyone in T_i.
    #[test]
    fn eight_and_sixteen_agent_swaps_in_a_narrow_region_without_collision_or_deadlock() {
        for (n, rad, limit) in [(8usize, 1.0, 20.0), (16, 1.6, 25.0)] {
            let region = HPolytope::<3>::from_box(&Vec3::new(-2.5, -2.5, 0.85), &Vec3::new(2.5, 2.5, 1.15));
            let starts: Vec<Vec3> = (0..n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    Vec3::new(rad * a.cos(), rad * a.sin(), 1.0)
                })
                .collect();
            let slots: Vec<Vec3> = (0..n).map(|i| starts[(i + n / 2) % n]).collect();
            let o = fly(&starts, &slots, 0.1, limit, Some(&region));
            assert!(o.min_distance >= 0.22 - 1e-5, "{n} agents: {} m", o.min_distance);
            assert_eq!(o.failures, 0, "{n} agents");
            assert!(o.max_ratios.iter().all(|&q| q <= 1.0 + 1e-7), "{n} agents: {:?}", o.max_ratios);
            assert!(o.arrived_at.is_some(), "{n} agents: deadlocked ({} detours)", o.detours);
            assert!(o.detours > 0, "{n} agents: the symmetric swap should need detours");
        }
    }

    /// Goal seeking (the paper's third branch): the same planner takes each agent to its own
    /// goal — here random points in a room — with the same avoidance.
    #[test]
    fn goal_seeking_takes_every_agent_to_its_own_goal_safely() {
        let mut s = 0xfeed_beef_0123_4567u64;
        let room = HPolytope::<3>::from_box(&Vec3::new(-3.0, -3.0, 0.5), &Vec3::new(3.0, 3.0, 2.0));
        for case in 0..3 {
            let mut pick = |taken: &Vec<Vec3>| loop {
                let p = Vec3::new(5.0 * rnd(&mut s) - 2.5, 5.0 * rnd(&mut s) - 2.5, 0.8 + 0.9 * rnd(&mut s));
                if taken.iter().all(|q| (p - q).norm() > 0.5) {
                    break p;
                }
            };
            let mut starts = Vec::new();
            for _ in 0..6 {
                let p = pick(&starts);
                starts.push(p);
            }
            let mut goals = Vec::new();
            for _ in 0..6 {
                let p = pick(&goals);
                goals.push(p);
            }
            let o = fly(&starts, &goals, 0.1, 25.0, Some(&room));
            assert!(o.min_distance >= 0.22 - 1e-5, "case {case}: {}", o.min_distance);
            assert_eq!(o.failures, 0, "case {case}");
            assert!(o.arrived_at.is_some(), "case {case}: goals not reached");
        }
    }

    /// Locality per piece: a neighbour that no piece can reach adds no plane (the separation
    /// of the previous plans over the kept planes is then infinite); one within reach of the
    /// late pieces only adds planes for those, and the plan keeps 2r + margin from it.
    #[test]
    fn pieces_that_cannot_meet_the_neighbours_add_no_plane() {
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
        let st = SwitchSettings::default();
        let prev = Trajectory::hold(0.0, State::at_rest(Vec3::new(0.0, 0.0, 1.0)));
        let plan_against = |other: &Trajectory| {
            let nb = [(AgentId(2), other)];
            let pr = SwitchProblem {
                me: AgentId(1),
                t0: 0.0,
                start: prev.state_at(0.0),
                slot: Vec3::new(2.0, 0.0, 1.0),
                limits: lim,
                region: RegionRef::None,
                previous: &prev,
                neighbours: &nb,
                radius: 0.1,
                margin: 0.02,
            };
            plan_switch(&pr, &st)
        };
        // 20 m away: out of reach over the whole horizon.
        let far = Trajectory::hold(0.0, State::at_rest(Vec3::new(20.0, 0.0, 1.0)));
        let (plan, sep) = plan_against(&far);
        assert!(plan.trajectory.is_some() && sep == f64::INFINITY, "{sep}");
        // 2.5 m away, just beyond the slot: the early pieces cannot reach it, the late ones keep
        // their planes.
        let mid = Trajectory::hold(0.0, State::at_rest(Vec3::new(2.5, 0.0, 1.0)));
        let (plan, sep) = plan_against(&mid);
        let tr = plan.trajectory.expect("a plan");
        assert!(sep.is_finite());
        let closest = (0..=3000).map(|k| (tr.state_at(k as f64 * 1e-3).p - Vec3::new(2.5, 0.0, 1.0)).norm());
        assert!(closest.fold(f64::INFINITY, f64::min) >= 0.22 - 1e-6);
    }

    /// Infeasible starts are statuses, never panics or NaN: beyond the speed limit, outside an
    /// empty region, non-finite.
    #[test]
    fn infeasible_switching_starts_are_statuses() {
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
        let prev = Trajectory::hold(0.0, State::at_rest(Vec3::new(0.0, 0.0, 1.0)));
        let other = Trajectory::hold(0.0, State::at_rest(Vec3::new(1.0, 0.0, 1.0)));
        let nb = [(AgentId(2), &other)];
        let mut empty = HPolytope::<3>::from_box(&Vec3::new(-1.0, -1.0, 0.0), &Vec3::new(1.0, 1.0, 2.0));
        empty.push(Vec3::z(), -1.0);
        let base = SwitchProblem {
            me: AgentId(1),
            t0: 0.0,
            start: prev.state_at(0.0),
            slot: Vec3::new(0.0, 1.0, 1.0),
            limits: lim,
            region: RegionRef::None,
            previous: &prev,
            neighbours: &nb,
            radius: 0.1,
            margin: 0.02,
        };
        let st = SwitchSettings::default();
        let fast = SwitchProblem { start: State { v: Vec3::new(2.5, 0.0, 0.0), ..base.start }, ..base };
        let in_empty = SwitchProblem { region: RegionRef::Space(&empty), ..base };
        let nan = SwitchProblem { start: State { p: Vec3::new(f64::NAN, 0.0, 1.0), ..base.start }, ..base };
        for (name, pr) in [("fast", fast), ("empty", in_empty), ("nan", nan)] {
            let (plan, _) = plan_switch(&pr, &st);
            assert!(matches!(plan.status, PlanStatus::InfeasibleStart { .. }), "{name}: {:?}", plan.status);
            assert!(plan.trajectory.is_none(), "{name}");
        }
        assert!(plan_switch(&base, &st).0.trajectory.is_some());
        let c = switch_check(&[base.start], &[base.start.p], &TargetSet::default());
        assert!(c.complete && c.max_distance == 0.0);
    }

    /// The switching problem (separating planes, the end at rest, the running position weight)
    /// through the stage-wise solver and through Clarabel: the same status and cost (1e-6
    /// relative) on random team configurations, moving neighbours and regions.
    #[cfg(feature = "clarabel")]
    #[test]
    fn stagewise_and_clarabel_give_the_same_switching_plans() {
        use crate::planner::leader::Formulation;
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
        let room = HPolytope::<3>::from_box(&Vec3::new(-3.0, -3.0, 0.5), &Vec3::new(3.0, 3.0, 2.0));
        let st = SwitchSettings::default();
        let clarabel = SwitchSettings { mpc: MpcSettings { formulation: Formulation::Sparse, ..st.mpc }, ..st };
        let mut s = 0x5eed_0f5a_17c4_e5f0_u64;
        let mut compared = 0;
        for case in 0..40 {
            let me = Vec3::new(2.0 * rnd(&mut s), 2.0 * rnd(&mut s), 1.2 + 0.3 * rnd(&mut s));
            let start = State { p: me, v: Vec3::new(rnd(&mut s), rnd(&mut s), 0.0) * 0.8, a: Vec3::zeros() };
            let previous = Trajectory::from_jerks(0.0, start, &[(2.0, Vec3::zeros())]);
            let others: Vec<Trajectory> = (0..3)
                .map(|_| {
                    let mut p = me;
                    while (p - me).norm() < 0.45 {
                        p = me + Vec3::new(rnd(&mut s), rnd(&mut s), 0.2 * rnd(&mut s));
                    }
                    let x = State { p, v: Vec3::new(rnd(&mut s), rnd(&mut s), 0.0) * 0.3, a: Vec3::zeros() };
                    Trajectory::from_jerks(0.0, x, &[(2.0, Vec3::zeros())])
                })
                .collect();
            let nb: Vec<(AgentId, &Trajectory)> =
                others.iter().enumerate().map(|(j, t)| (AgentId::from_index(j + 1), t)).collect();
            let pr = SwitchProblem {
                me: AgentId::from_index(0),
                t0: 0.0,
                start,
                slot: me + Vec3::new(2.0 * rnd(&mut s), 2.0 * rnd(&mut s), 0.0),
                limits: lim,
                region: if case % 2 == 0 { RegionRef::Space(&room) } else { RegionRef::None },
                previous: &previous,
                neighbours: &nb,
                radius: 0.1,
                margin: 0.02,
            };
            let (a, _) = plan_switch(&pr, &st);
            let (b, _) = plan_switch(&pr, &clarabel);
            assert_eq!(a.status, b.status, "case {case}");
            if a.status == PlanStatus::Solved {
                compared += 1;
                assert!(
                    (a.cost - b.cost).abs() <= 1e-6 * a.cost.abs().max(1e-3),
                    "case {case}: {} vs {}",
                    a.cost,
                    b.cost
                );
            }
        }
        assert!(compared >= 30, "only {compared} of 40 solved");
    }
}
