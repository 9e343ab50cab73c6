//! The agent's own path while switching or goal seeking (Sect. 4.3): the switching planner from
//! the measured state to the slot (or a deadlock detour), in the agent's own region, with linear
//! safe corridors against the plans it knows of the others ([`super::PathBook`]).

use crate::cycle;
use crate::dynamics::State;
use crate::graph::AgentId;
use crate::leader::LeaderPlanner;
use crate::message::{Candidate, Message, Payload};
use crate::planner::leader::{braking, PlanStatus};
use crate::planner::switching::{plan_switch_cached, SwitchProblem};
use crate::region::sensing::SensorView;
use crate::trajectory::Trajectory;

use super::{Agent, AgentEvent, AgentOutput};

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
        let (goal, detour) = match (sw.hold, sw.guide) {
            // Waiting at a passage (agent/passage.rs).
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
        for (j, known) in cs.paths.iter().filter(|_| !paced) {
            let Some(k) = known.filter(|_| j != me.index()) else { continue };
            // A prediction is the latest only at the commit that made it (the switch's start),
            // or while its agent is known to follow it (its first plan failed): by the next
            // commit j has planned its own path from it, and a plane cut from the prediction is
            // not the one j cuts (a lost first plan at a decentralised fallback ran two agents
            // together, 0.09 m, at 20 % loss and 100 ms).
            let predicted = !k.real && k.epoch < epoch && !followed(AgentId::from_index(j));
            // A plan stands until its author's `next`; after that a newer one may be missing.
            if k.next < epoch || predicted {
                stale_any = true;
                out.events.push(AgentEvent::PathStale { other: AgentId::from_index(j) });
                // j is within 2·v_max·age of where its old plan says (both started from the same
                // state), and both move at most v_max over the horizon.
                let age = (t - k.path.start_time()).max(0.0);
                let reach = reach_speed * (cs.p.switch.mpc.horizon + age) + 2.0 * cs.p.radius + cs.p.margin;
                if stale_near.is_none() && (k.path.state_at(t).p - measured.p).norm() < reach {
                    stale_near = Some(AgentId::from_index(j));
                }
            }
            others.push((AgentId::from_index(j), &k.path));
        }
        // Plans are being lost: this agent's is sent again during the epoch (flood_tick).
        if !paced {
            cs.repeat_paths = stale_any;
        }
        // Settling (agent/fallback.rs): the plan flown ends at rest in T_i; a kept plan is safe
        // whatever the others plan (above), and it is sent again as the latest.
        let settled = sw.settle
            && sw.hold.is_none()
            && sw.plan.as_ref().is_some_and(|p| cs.p.target_set.contains(&p.final_state(), &sw.goal));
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
        let msg = cycle::path_message(epoch, me, &own).map(|m| Candidate { next, ..m });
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
