//! The agent's own path while switching or goal seeking (Sect. 4.3): the switching planner from
//! the measured state to the slot (or a deadlock detour), in the agent's own region, with linear
//! safe corridors against the plans it knows of the others ([`super::PathBook`]).

use crate::cycle;
use crate::dynamics::{State, Vec3};
use crate::graph::AgentId;
use crate::leader::LeaderPlanner;
use crate::message::{Candidate, Message, Payload};
use crate::planner::leader::{braking, PlanStatus};
use crate::planner::switching::{plan_switch_cached, SwitchProblem};
use crate::region::sensing::SensorView;
use crate::trajectory::Trajectory;

use super::{Agent, AgentEvent, AgentOutput};

/// Room, m, beyond the geometric bounds of the locality rule ([`cannot_meet`]) for where a
/// vehicle is against where its path says (tracking) and for rounding.
pub const LOCALITY_SLACK: f64 = 0.1;

/// The locality rule of the switching planner's corridors (issue 21): whether a new plan that
/// stays in the box `mine` (lo, hi, m: the planning agent's region) can meet nothing another
/// agent flies from `t` (s) on — the path `theirs` known for it, or a new plan it makes at the
/// same time, which stays in its own region, grown inside its field of view around where it
/// is: within `reach` (m) of where `theirs` has it at `t`. True when both lie farther than
/// `gap` (m, 2r + margin) from `mine`: then no corridor plane is needed against it. False when
/// `theirs` does not end at rest (it has no bound).
pub fn cannot_meet(mine: &(Vec3, Vec3), theirs: &Trajectory, t: f64, reach: f64, gap: f64) -> bool {
    let Some((lo, hi)) = theirs.bounds_from(t) else { return false };
    let here = theirs.state_at(t).p;
    let (lo, hi) = (lo.inf(&(here - Vec3::repeat(reach))), hi.sup(&(here + Vec3::repeat(reach))));
    // The distance between the boxes, per axis the gap between the intervals.
    let d = (lo - mine.1).sup(&(mine.0 - hi)).sup(&Vec3::zeros());
    d.norm() > gap
}

impl<P: LeaderPlanner> Agent<P> {
    /// Grows the agent's own region around itself (towards its goal) from the view at the
    /// commit instant, so that the first switching plan does not wait for the next epoch.
    pub(super) fn own_region_now(
        &mut self,
        epoch: u64,
        t: f64,
        measured: &State,
        view: Option<&SensorView>,
        out: &mut AgentOutput,
    ) {
        let (Some(view), Some(rp), Some(s)) = (view, &self.params.regions, self.flight.switch()) else { return };
        let ahead = s.hold.or(s.guide.map(|g| g.point)).unwrap_or(s.goal);
        self.regions.hold_own(epoch, t, self.params.id, rp, view, &measured.p, &ahead, out);
    }

    /// Plans this agent's own path (switching or goal seeking) from its measured state.
    pub(super) fn plan_own(&mut self, epoch: u64, t: f64, measured: &State, out: &mut AgentOutput) {
        let me = self.params.id;
        let someone_down = self.relay_down(epoch, t);
        let snap = self.regions.of_epoch(epoch);
        let (epoch_len, h) = (self.clock.period(), self.clock.control_period());
        let (Some(cs), Some(sw)) = (&mut self.cycle, self.flight.switch_mut()) else { return };
        // On a slow link the own path stands for a period of epochs (agent/pacing.rs): in
        // between, the agent flies the path it made and sends none (the others cut their planes
        // against it until its `next`).
        let paced = !cs.pacing.due(epoch);
        // Giving way to a jammed agent (agent/give_way.rs): no longer than the wait allows.
        if sw.way.give.is_some_and(|g| t > g.until) {
            sw.way.give = None;
        }
        let (goal, detour) = match (sw.hold.or(sw.way.give.map(|g| g.point)), sw.guide) {
            // Waiting at a passage (agent/passage.rs) or beside a holder's way.
            (Some(h), _) => sw.monitor.goal(t, &measured.p, &h, &cs.p.target_set),
            (None, Some(g)) => sw.monitor.goal_along(t, &measured.p, &g.point, g.remaining, &cs.p.target_set),
            (None, None) => sw.monitor.goal(t, &measured.p, &sw.goal, &cs.p.target_set),
        };
        if detour {
            out.events.push(AgentEvent::DeadlockDetour { distance: (measured.p - sw.goal).norm() });
        }
        let previous = match (&sw.plan, cs.paths.get(me.index())) {
            (Some(p), _) => p.clone(),
            (None, Some(k)) => k.path.clone(),
            (None, None) => Trajectory::hold(t, *measured),
        };
        // Corridor planes are safe when both agents cut them from the same two previous plans
        // (Park & Kim). Without j's latest plan, the plane cut here is not the one j cuts, and
        // two new plans on the two sides of two different planes can meet (a 30 % loss run of
        // the 16-agent forest did: 0.04 m). A kept plan is safe whatever j does: j's new plan
        // keeps r + margin/2 on its side of the plane through the two previous plans, and the
        // kept one lies at least as far on the other. So an agent that lacks the latest plan of
        // one that may come within reach over the horizon keeps its plan (and sends it again
        // under this epoch, so that the others have it as latest).
        let reach_speed = 2.0 * self.params.limits.v_max;
        let mut stale_near: Option<AgentId> = None;
        let mut others: Vec<(AgentId, &Trajectory)> = Vec::new();
        let mut stale_any = false;
        // Who planned at the last commit, as this epoch's proposals say (`planned`).
        let flood = cs.agreement.as_ref().filter(|a| a.epoch() == epoch).map(cycle::Agreement::proposal);
        let followed = |j: AgentId| flood.is_some_and(|p| p.heard.contains(j) && !p.planned.contains(j));
        // Locality (issue 21): the new plan stays in this agent's region (`mine`), and another
        // agent j flies, whatever it plans at the same time, either the path known for it or a
        // new plan in its own region, which is grown inside its field of view around where it
        // is (within the last epoch): a ball of radius fov + v_max·epoch around where its path
        // has it now. When both lie farther than 2r + margin from the region, no plan either
        // makes can meet the other's, so no corridor plane is cut (a plan j makes later is cut
        // by j against this one). The QP's rows then follow the neighbours that can matter, not
        // the team's size.
        let mine = snap.and_then(|s| s.region.spatial_bounds());
        let their_reach = self
            .params
            .regions
            .as_ref()
            .map(|rp| rp.spec.fov_radius + self.params.limits.v_max * epoch_len + LOCALITY_SLACK);
        let apart = 2.0 * cs.p.radius + cs.p.margin + LOCALITY_SLACK;
        let far = |k: &super::KnownPath| match (&mine, their_reach) {
            (Some(mine), Some(reach)) => cannot_meet(mine, &k.path, t, reach, apart),
            _ => false,
        };
        for (j, known) in cs.paths.iter().filter(|_| !paced) {
            let Some(k) = known.filter(|_| j != me.index()) else { continue };
            // A prediction is the latest only at the commit that made it (the switch's start),
            // or while its agent is known to follow it (its first plan failed): by the next
            // commit j has planned its own path from it, and a plane cut from the prediction is
            // not the one j cuts (a lost first plan at a decentralised fallback ran two agents
            // together, 0.09 m, at 20 % loss and 100 ms).
            let follows = !k.real && followed(AgentId::from_index(j));
            let predicted = !k.real && k.epoch < epoch && !follows;
            // A plan stands until its author's `next`; after that a newer one may be missing —
            // except a prediction its agent is known to follow (its plans failed, it sent none:
            // it flies the prediction restarted from where it is), while the prediction lasts.
            // Two agents whose first switching plans failed (the start violated a plane) each
            // took the other's prediction for a missing plan, kept their own — which they could
            // not send, not being on the grid — and the pair stood for 20 s (run 56 of the
            // paper at 30 % loss, no delay).
            let standing = k.next >= epoch || (follows && t < k.path.end_time());
            if !standing || predicted {
                // j is within 2·v_max·age of where its old plan says (both started from the same
                // state), and both move at most v_max over the horizon.
                let age = (t - k.path.start_time()).max(0.0);
                let reach = reach_speed * (cs.p.switch.mpc.horizon + age) + 2.0 * cs.p.radius + cs.p.margin;
                if (k.path.state_at(t).p - measured.p).norm() >= reach {
                    // Beyond the reach j cannot meet this agent over the horizon, whatever
                    // either plans: no plane against a plan it no longer flies.
                    continue;
                }
                stale_any = true;
                out.events.push(AgentEvent::PathStale { other: AgentId::from_index(j) });
                if stale_near.is_none() {
                    stale_near = Some(AgentId::from_index(j));
                }
            }
            if far(k) {
                continue;
            }
            others.push((AgentId::from_index(j), &k.path));
        }
        // Plans are being lost: this agent's is sent again during the epoch (flood_tick).
        if !paced {
            cs.repeat_paths = stale_any;
        }
        // Settling: a plan flown that ends at rest in T_i, and that the vehicle follows, is
        // flown to its end instead of replanned. Replanning from a few centimetres away
        // converges slowly (the crash sweep's phases after a member was lost: 3.7 s from 0.3 m
        // to T_i's 0.02 m/s; a fallback at 100 ms of delay: 2.5–3.4 s from 5 cm), and the phase
        // completes only when everyone is in T_i. A kept plan is safe whatever the others plan
        // (above), and it is sent again as the latest. Not while it waits at a passage or
        // beside a holder's way: it must leave its goal then.
        let follows = |p: &Trajectory| (p.state_at(t).p - measured.p).norm() <= 0.5 * cs.p.target_set.radius;
        let settled = sw.hold.is_none()
            && sw.way.give.is_none()
            && sw.plan.as_ref().is_some_and(|p| cs.p.target_set.contains(&p.final_state(), &sw.goal) && follows(p));
        let plan = match (stale_near, snap) {
            _ if paced || settled => None,
            (Some(other), _) => {
                out.events.push(AgentEvent::PlanKept { epoch, other });
                None
            }
            (None, Some(snap)) => {
                let pr = SwitchProblem {
                    me,
                    t0: t,
                    start: *measured,
                    slot: goal,
                    limits: self.params.limits,
                    region: snap.region.for_plan(t - snap.t0),
                    previous: &previous,
                    neighbours: &others,
                    radius: cs.p.radius,
                    margin: cs.p.margin,
                };
                let (plan, _) = plan_switch_cached(&pr, &cs.p.switch, &mut self.workspace.switch);
                match (plan.status, plan.trajectory) {
                    (PlanStatus::Solved, Some(tr)) => Some(tr),
                    (status, _) => {
                        out.events.push(AgentEvent::PathPlanFailed { epoch, reason: format!("{status:?}") });
                        None
                    }
                }
            }
            (None, None) => {
                out.events.push(AgentEvent::PathPlanFailed { epoch, reason: "no region this epoch".into() });
                None
            }
        };
        let own = match (plan, sw.plan.take()) {
            (Some(p), _) => p,
            // Keep flying the previous plan: it ends at rest and keeps to its corridors.
            (None, Some(prev)) => prev,
            // No plan yet: keep to the path every other agent predicted for this one (the
            // leader's plan moved by the slot offset, whose corridors they planned against),
            // flown from the measured state, then brake at its end (every plan ends at rest).
            // Braking at once would leave that path and could meet a neighbour; it is the last
            // resort. (Not when a neighbour is down: the formation's path may run into it.)
            (None, None) => match cs.paths.get(me.index()) {
                // Its own plan or stop, sent and still standing (as the others know it).
                Some(k) if k.real && k.next >= epoch => k.path.clone(),
                Some(k) if !k.real && k.path.end_time() > t && !someone_down => {
                    let mut follow = k.path.restarted(t, *measured);
                    let tail =
                        braking(follow.end_time(), &follow.final_state(), &self.params.limits, &cs.p.switch.mpc).0;
                    follow.append(&tail);
                    follow
                }
                _ => braking(t, measured, &self.params.limits, &cs.p.switch.mpc).0,
            },
        };
        if paced {
            sw.plan = Some(own);
            return;
        }
        // How long this path stands: long enough for the plans of those within reach to arrive.
        let cap = super::pacing::max_period(cs.p.switch.mpc.horizon, epoch_len);
        let near_reach = reach_speed * (cs.p.switch.mpc.horizon + super::pacing::PACE_MEMORY) + 2.0 * cs.p.radius;
        let paths = &cs.paths;
        let near =
            |a: AgentId| paths.get(a.index()).is_some_and(|k| (k.path.state_at(t).p - measured.p).norm() < near_reach);
        let (period, age) = cs.pacing.period(t, epoch_len, h, cap, near);
        if period != cs.pacing.current() && (period > 1 || cs.pacing.current() > 1) {
            out.events.push(AgentEvent::PlanPeriod { period, age });
        }
        let next = cs.pacing.stand(epoch, period);
        let pace = cs.pacing.measured();
        let msg = cycle::path_message(epoch, me, &own).map(|m| Candidate { next, pace, ..m });
        cs.sent_plan = msg.is_some();
        if let Some(msg) = msg {
            out.outbox.push(Message::new(me, Payload::Paths(vec![msg])));
            // As the others know it: a switch that starts while it stands finds it here too (the
            // first corridors of both sides are cut from the same previous plans).
            cs.paths.set(me.index(), super::KnownPath { epoch, next, real: true, stop: false, path: own.clone() });
        }
        sw.plan = Some(own);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule's claim, sampled: whenever it says two agents cannot meet, every point of the
    /// box and every point the other can be at (on its path from `t`, or within `reach` of
    /// where the path has it at `t`) are more than `gap` apart.
    #[test]
    fn cannot_meet_holds_for_every_point_of_both_sides() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (reach, gap) = (1.5, 0.35);
        let (mut apart, mut near) = (0, 0);
        for _ in 0..400 {
            let c = Vec3::new(rnd() * 10.0, rnd() * 10.0, 1.0);
            let mine = (c - Vec3::new(rnd(), rnd(), 0.3), c + Vec3::new(rnd(), rnd(), 0.3));
            let start = State::at_rest(Vec3::new(rnd() * 10.0, rnd() * 10.0, 1.0));
            let j = Vec3::new(rnd() - 0.5, rnd() - 0.5, 0.0) * 8.0;
            let theirs = Trajectory::from_jerks(0.0, start, &[(0.5, j), (1.0, -j), (0.5, j)]);
            let t = rnd() * 2.0;
            if !cannot_meet(&mine, &theirs, t, reach, gap) {
                near += 1;
                continue;
            }
            apart += 1;
            let here = theirs.state_at(t).p;
            let clamp = |p: &Vec3| p.sup(&mine.0).inf(&mine.1);
            for k in 0..300 {
                let p = theirs.state_at(t + k as f64 * 0.01).p;
                assert!((p - clamp(&p)).norm() > gap, "on the path");
            }
            for _ in 0..50 {
                let u = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                let p = here + u.normalize() * reach * rnd();
                assert!((p - clamp(&p)).norm() > gap, "in the other's reach");
            }
        }
        assert!(apart > 50 && near > 50, "both outcomes drawn: {apart} apart, {near} near");
        // A path that does not end at rest has no bound: never skipped.
        let drifting = Trajectory::from_jerks(0.0, State::at_rest(Vec3::repeat(50.0)), &[(0.5, Vec3::x())]);
        assert!(!cannot_meet(&(Vec3::zeros(), Vec3::repeat(1.0)), &drifting, 0.0, reach, gap));
    }
}
