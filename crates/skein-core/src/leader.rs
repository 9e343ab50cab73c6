//! The virtual leader (Sect. 3.2 step 3, Sect. 4.4) and the planner seam it uses.
//!
//! The paper plans the leader with an MPC inside the common obstacle-free region. Until that
//! planner exists (and as a baseline beside it), [`StraightLinePlanner`] moves the leader along
//! the straight line to its current target with a jerk-limited rest-to-rest profile (the classic
//! seven-phase "double S"), which respects the leader's limits ‖v‖ ≤ v0_max, ‖a‖ ≤ a0_max,
//! ‖u‖ ≤ j0_max exactly: along a line the Euclidean norms are the scalar profile's magnitudes.
//!
//! Targets are handed out one after another: the next target is given once the leader is inside
//! the reaching radius (paper: 0.15 m) of the current one, checked at the planner rate. A plan
//! made while the leader still moves starts where the current plan ends (at rest on the previous
//! target), so the leader's trajectory is always one continuous, limit-respecting plan.
//!
//! Every agent runs its own [`VirtualLeader`] from the same shared data (targets, limits,
//! planner, start state, time), so all agents compute bit-identical leader states without
//! exchanging them.

use serde::{Deserialize, Serialize};

use crate::dynamics::{Limits, State, Vec3};
use crate::trajectory::Trajectory;

/// What a leader planner is asked for.
#[derive(Debug, Clone, Copy)]
pub struct LeaderPlanRequest<'a> {
    /// Time at which the plan starts, s.
    pub t0: f64,
    /// The leader's state at `t0`.
    pub state: &'a State,
    /// Target position, m.
    pub target: &'a Vec3,
    /// The leader's limits (eq. 15: v0_max, a0_max, j0_max).
    pub limits: &'a Limits,
}

/// The outcome of a leader planning problem (a status, not an error: the cycle handles it).
#[derive(Debug, Clone, PartialEq)]
pub enum LeaderPlanOutcome {
    /// A plan that respects the limits, with its cost (planner-specific; here the duration in s).
    Solved {
        /// The planned motion, starting at `t0`.
        trajectory: Trajectory,
        /// Cost of the plan (lower is better), used to agree on one plan across agents.
        cost: f64,
    },
    /// No plan could be made from this request.
    Infeasible {
        /// Why.
        reason: &'static str,
    },
}

/// A planner for the virtual leader. Implemented by the straight-line planner now and by the
/// MPC of Sect. 4.4 later; must be deterministic (same request, same bits).
pub trait LeaderPlanner {
    /// Plans the leader's motion for the request.
    fn plan(&self, request: &LeaderPlanRequest<'_>) -> LeaderPlanOutcome;
}

/// Phase durations (s) and signed jerk magnitudes (m/s³) of a rest-to-rest jerk-limited move of
/// length `d` (m) with limits `v`, `a`, `j`. The seven phases: jerk up, constant acceleration,
/// jerk down, cruise, and the mirror image.
pub fn double_s_profile(d: f64, v: f64, a: f64, j: f64) -> [(f64, f64); 7] {
    // Acceleration phase that reaches peak speed vp from rest: (jerk time, constant-accel time).
    let phase = |vp: f64| -> (f64, f64) {
        if vp * j >= a * a {
            (a / j, vp / a - a / j)
        } else {
            ((vp / j).sqrt(), 0.0)
        }
    };
    let dist = |vp: f64| {
        let (tj, tc) = phase(vp);
        vp * (2.0 * tj + tc) // accel + decel distance: 2 * vp * T_acc / 2
    };
    let (vp, cruise) = if dist(v) <= d {
        (v, (d - dist(v)) / v)
    } else {
        // Peak speed below v: closed form for each case of phase().
        let vp2 = (d * j.sqrt() / 2.0).powf(2.0 / 3.0);
        let vp = if vp2 * j < a * a {
            vp2
        } else {
            let c = a * a / j;
            0.5 * (-c + (c * c + 4.0 * a * d).sqrt())
        };
        (vp.min(v), 0.0)
    };
    let (tj, tc) = phase(vp);
    [(tj, j), (tc, 0.0), (tj, -j), (cruise, 0.0), (tj, -j), (tc, 0.0), (tj, j)]
}

/// Straight-line, rest-to-rest, jerk-limited leader planner (cost = duration, s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StraightLinePlanner;

/// Speed and acceleration below which the leader counts as at rest for the straight-line planner.
pub const REST_TOL: f64 = 1e-9;

impl LeaderPlanner for StraightLinePlanner {
    fn plan(&self, r: &LeaderPlanRequest<'_>) -> LeaderPlanOutcome {
        if r.state.v.norm() > REST_TOL || r.state.a.norm() > REST_TOL {
            return LeaderPlanOutcome::Infeasible { reason: "the straight-line planner starts from rest" };
        }
        let delta = r.target - r.state.p;
        let d = delta.norm();
        if !d.is_finite() {
            return LeaderPlanOutcome::Infeasible { reason: "target is not finite" };
        }
        if d == 0.0 {
            return LeaderPlanOutcome::Solved { trajectory: Trajectory::hold(r.t0, *r.state), cost: 0.0 };
        }
        let u = delta / d;
        let phases = double_s_profile(d, r.limits.v_max, r.limits.a_max, r.limits.j_max);
        let pieces: Vec<(f64, Vec3)> = phases.iter().map(|&(dt, js)| (dt, u * js)).collect();
        let start = State { p: r.state.p, v: Vec3::zeros(), a: Vec3::zeros() };
        let trajectory = Trajectory::from_jerks(r.t0, start, &pieces);
        let cost = trajectory.end_time() - r.t0;
        LeaderPlanOutcome::Solved { trajectory, cost }
    }
}

/// Something the virtual leader did that belongs in the event log.
#[derive(Debug, Clone, PartialEq)]
pub enum LeaderEvent {
    /// Target `index` (0-based) was reached: the leader is within the reaching radius.
    TargetReached {
        /// 0-based target index.
        index: usize,
        /// Distance from the leader to the target when it was checked, m.
        distance: f64,
    },
    /// The planner could not plan towards target `index`; the leader keeps its current plan
    /// (which ends at rest).
    PlanFailed {
        /// 0-based target index.
        index: usize,
        /// The planner's reason.
        reason: &'static str,
    },
}

/// The virtual leader: targets, reaching radius, limits, its planner and its current plan.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualLeader<P = StraightLinePlanner> {
    planner: P,
    targets: Vec<Vec3>,
    reach_radius: f64,
    limits: Limits,
    planner_period: f64,
    current: usize,
    plan: Trajectory,
    next_tick: u64,
    reached_at: Vec<Option<f64>>,
    /// Plans come from outside (the receding-horizon cycle's MPC), not from `planner`.
    external: bool,
}

impl<P: LeaderPlanner> VirtualLeader<P> {
    /// A leader at rest at `start` (m) at time `t0` (s) that will visit `targets` (m) in order.
    /// `planner_period` (s) is the period at which it checks the reaching radius (4 Hz: 0.25 s).
    pub fn new(
        planner: P,
        t0: f64,
        start: Vec3,
        targets: Vec<Vec3>,
        reach_radius: f64,
        limits: Limits,
        planner_period: f64,
    ) -> (Self, Vec<LeaderEvent>) {
        let n = targets.len();
        let mut leader = Self {
            planner,
            targets,
            reach_radius,
            limits,
            planner_period,
            current: 0,
            plan: Trajectory::hold(t0, State::at_rest(start)),
            next_tick: 0,
            reached_at: vec![None; n],
            external: false,
        };
        let mut events = Vec::new();
        leader.replan(t0, &mut events);
        (leader, events)
    }

    /// Hands planning to the receding-horizon cycle (Sect. 3.2 step 3): the leader is at rest
    /// at its start from `t0` (s) and moves only along plans given by [`Self::adopt`] and
    /// [`Self::park`]; reaching radii are still checked here.
    pub fn with_external_plans(mut self, t0: f64) -> Self {
        let start = self.plan.state_at(t0).p;
        self.plan = Trajectory::hold(t0, State::at_rest(start));
        self.external = true;
        self
    }

    /// Follows `plan` from its start time on (the executed past is kept). The plan must start
    /// at the leader's state at that time (the cycle plans from it).
    pub fn adopt(&mut self, plan: &Trajectory) {
        let t = plan.start_time();
        self.plan.truncate_after(t);
        self.plan.append(plan);
    }

    /// Mirrors another copy of this leader whose plan changed from piece `idx` on (see
    /// [`Trajectory::replace_from`]); used by observers that are sent the changes.
    pub fn mirror_plan(&mut self, idx: usize, tail: &[crate::trajectory::Segment]) {
        self.plan.replace_from(idx, tail);
    }

    /// Puts the leader at rest at `c` (m) from time `t` (s): the reference point of a formation
    /// switch, from which the consensus law starts again (Sect. 4.3). The leader is virtual, so
    /// this may be a jump; it is recorded as one.
    pub fn park(&mut self, t: f64, c: Vec3) {
        self.plan.truncate_after(t);
        self.plan.push_piece(t, State::at_rest(c), self.planner_period, Vec3::zeros());
    }

    /// Pursues target `index` again (and the ones after it), which the leader was counted to
    /// have reached: placed on it when goal seeking started, but the team now re-forms short of
    /// it (a stage past a bottleneck) and flies on to it. Ignored for a target not yet reached.
    pub fn pursue_again(&mut self, index: usize) {
        if index < self.current {
            for r in &mut self.reached_at[index..self.current] {
                *r = None;
            }
            self.current = index;
        }
    }

    /// Moves target `index` to `to` (m): the team's placement around it moved clear of a known
    /// obstacle (agent/arrival.rs), so once there the leader is where the team is, and after
    /// the last target it holds there instead of pulling the team back towards the old point.
    pub fn move_target(&mut self, index: usize, to: Vec3) {
        if let Some(t) = self.targets.get_mut(index) {
            *t = to;
        }
    }

    fn replan(&mut self, t: f64, events: &mut Vec<LeaderEvent>) {
        if self.external {
            return;
        }
        let Some(target) = self.targets.get(self.current) else {
            return;
        };
        let t0 = t.max(self.plan.end_time());
        let state = self.plan.state_at(t0);
        let req = LeaderPlanRequest { t0, state: &state, target, limits: &self.limits };
        match self.planner.plan(&req) {
            LeaderPlanOutcome::Solved { trajectory, .. } => {
                // Keep the executed past, then the new plan (continuous: it starts at state(t0)).
                let mut merged = self.plan.clone();
                merged.truncate_after(t0);
                merged.append(&trajectory);
                self.plan = merged;
            }
            LeaderPlanOutcome::Infeasible { reason } => {
                events.push(LeaderEvent::PlanFailed { index: self.current, reason });
            }
        }
    }

    /// Advances the leader's bookkeeping to time `t` (s): at each planner tick, checks the
    /// reaching radius and hands out the next target. Returns what happened.
    pub fn update(&mut self, t: f64, events: &mut Vec<LeaderEvent>) {
        // Tick index from the time itself (not an accumulated counter), with a tolerance so that
        // t = k·dt lands on the tick it means.
        let tick = ((t / self.planner_period) + 1e-9).floor() as u64;
        if tick < self.next_tick {
            return;
        }
        self.next_tick = tick + 1;
        if let Some(target) = self.targets.get(self.current) {
            let distance = (self.plan.state_at(t).p - target).norm();
            if distance <= self.reach_radius {
                self.reached_at[self.current] = Some(t);
                events.push(LeaderEvent::TargetReached { index: self.current, distance });
                self.current += 1;
                self.replan(t, events);
            }
        }
    }

    /// The leader's state x₀(t) and its jerk u₀(t).
    pub fn sample(&self, t: f64) -> (State, Vec3) {
        self.plan.sample(t)
    }

    /// The current plan.
    pub fn plan(&self) -> &Trajectory {
        &self.plan
    }

    /// Targets, m.
    pub fn targets(&self) -> &[Vec3] {
        &self.targets
    }

    /// Index of the target being pursued (= number reached so far).
    pub fn current_target(&self) -> usize {
        self.current
    }

    /// When each target was reached (s), if it was.
    pub fn reached_at(&self) -> &[Option<f64>] {
        &self.reached_at
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly;

    fn leader_limits() -> Limits {
        Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 }
    }

    /// Checks a trajectory against limits exactly per segment (continuous in time).
    fn check_limits(tr: &Trajectory, l: &Limits) {
        for s in tr.segments() {
            assert!(s.jerk.norm() <= l.j_max * (1.0 + 1e-12));
            assert!(poly::max_speed(&s.start, &s.jerk, s.duration) <= l.v_max * (1.0 + 1e-9), "speed");
            assert!(poly::max_accel(&s.start, &s.jerk, s.duration) <= l.a_max * (1.0 + 1e-9), "accel");
        }
    }

    #[test]
    fn double_s_reaches_target_at_rest_within_limits_for_many_distances() {
        let l = leader_limits();
        for &d in &[1e-4, 0.01, 0.1, 0.5, 1.0, 1.5, 2.0, 3.0, 10.0, 100.0] {
            let x0 = State::at_rest(Vec3::new(0.5, -1.0, 1.0));
            let target = x0.p + Vec3::new(2.0, 1.0, -0.5).normalize() * d;
            let LeaderPlanOutcome::Solved { trajectory, cost } =
                StraightLinePlanner.plan(&LeaderPlanRequest { t0: 1.0, state: &x0, target: &target, limits: &l })
            else {
                panic!("infeasible")
            };
            let xf = trajectory.final_state();
            assert!((xf.p - target).norm() < 1e-9 * d.max(1.0), "d {d}: miss {}", (xf.p - target).norm());
            assert!(xf.v.norm() < 1e-9 && xf.a.norm() < 1e-9, "d {d}: not at rest");
            check_limits(&trajectory, &l);
            assert!(cost > 0.0);
            // Long moves must actually use the speed limit (time-optimal profile).
            if d >= 10.0 {
                let peak = trajectory
                    .segments()
                    .iter()
                    .map(|s| poly::max_speed(&s.start, &s.jerk, s.duration))
                    .fold(0.0, f64::max);
                assert!((peak - l.v_max).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn not_at_rest_is_a_status_not_a_panic() {
        let mut x0 = State::at_rest(Vec3::zeros());
        x0.v.x = 0.1;
        let out = StraightLinePlanner.plan(&LeaderPlanRequest {
            t0: 0.0,
            state: &x0,
            target: &Vec3::x(),
            limits: &leader_limits(),
        });
        assert!(matches!(out, LeaderPlanOutcome::Infeasible { .. }));
    }

    #[test]
    fn leader_visits_targets_in_order_and_stays_within_limits() {
        let targets = vec![Vec3::new(2.0, 0.0, 1.0), Vec3::new(2.0, 2.0, 1.0), Vec3::new(0.0, 0.0, 1.5)];
        let (mut leader, ev) = VirtualLeader::new(
            StraightLinePlanner,
            0.0,
            Vec3::new(0.0, 0.0, 1.0),
            targets.clone(),
            0.15,
            leader_limits(),
            0.25,
        );
        assert!(ev.is_empty());
        let dt = 0.01;
        let mut events = Vec::new();
        for k in 0..=3000 {
            leader.update(k as f64 * dt, &mut events);
        }
        let reached: Vec<usize> = events
            .iter()
            .filter_map(|e| match e {
                LeaderEvent::TargetReached { index, distance } => {
                    assert!(*distance <= 0.15);
                    Some(*index)
                }
                _ => None,
            })
            .collect();
        assert_eq!(reached, vec![0, 1, 2]);
        check_limits(leader.plan(), &leader_limits());
        assert!((leader.plan().final_state().p - targets[2]).norm() < 1e-9);
        // Continuity of the merged plan: each segment starts where the previous ended.
        for w in leader.plan().segments().windows(2) {
            let e = w[0].end();
            assert!((e.p - w[1].start.p).norm() < 1e-12 && (e.v - w[1].start.v).norm() < 1e-12);
            assert!((w[0].t1() - w[1].t0).abs() < 1e-12);
        }
    }
}
