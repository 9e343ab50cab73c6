//! The silence alarm in the own-path modes, switching and goal seeking (docs/network.md, rule 4).
//!
//! In formation flight a neighbour silent for [`SILENCE_ALARM`] stops the team
//! (`Agent::alarm_tick`). An agent that flies its own plan made it against the others' plans,
//! and a neighbour whose computer died no longer flies its plan: its failsafe brakes it off
//! that plan. A vehicle that follows it closely then runs into it before anyone counts it lost
//! (forest16, agent 14 crashed at 3 s while goal seeking: agent 13, 0.7 m behind and faster,
//! came within 0.166 m of it; the others count a member lost after 0.75 s of silence).
//!
//! So an agent in an own-path mode checks its plan against the predicted stop
//! ([`predicted_stop`]) of each neighbour that has just gone silent for [`SILENCE_ALARM`]. If
//! the two come closer than 2r + margin/2 (the corridors keep plans 2r + margin apart), it
//! brakes at once, at its own limits from its measured state, and sends that braking as its plan:
//! a later plan of the same epoch, which the others take in place of the one it replaces
//! ([`super::PathBook::take_replaced`]). An agent that receives such a replacement checks its own
//! plan against it the same way, so the vehicles behind brake in turn. Each is a
//! `braked_for_stop` event (`summary.json`: `braked_for_stops`).
//!
//! Why this is the right way round: a plan kept or flown is safe whatever a *live* neighbour
//! plans (docs/planners.md), so the only danger a silence adds is a dead neighbour's braking.
//! An agent brakes only when its plan runs into that; a neighbour whose messages are only lost
//! then costs a stop, never a contact. After the stop the agent plans on as usual: its region
//! keeps out of the silent neighbour's stop box from the next epoch, and once the neighbour is
//! counted lost its stop is the path everyone plans around.

use crate::dynamics::State;
use crate::graph::AgentId;
use crate::leader::LeaderPlanner;
use crate::message::{Candidate, Message, Payload};
use crate::planner::leader::braking;
use crate::trajectory::Trajectory;

use super::liveness::{predicted_stop, SILENCE_ALARM};
use super::{Agent, AgentEvent, AgentOutput, KnownPath};

/// Sampling step of [`closer_than`], s: two vehicles at 2 m/s close by at most 4 cm in it.
const CHECK_STEP: f64 = 0.01;

/// The closest approach (m) of `mine` and `theirs` from `t` (s) until both are at their ends,
/// sampled every [`CHECK_STEP`], when it is below `gap` (m).
pub fn closer_than(mine: &Trajectory, theirs: &Trajectory, t: f64, gap: f64) -> Option<f64> {
    let end = mine.end_time().max(theirs.end_time());
    let steps = ((end - t) / CHECK_STEP).ceil().clamp(0.0, 1e5) as usize;
    let closest = (0..=steps)
        .map(|k| t + k as f64 * CHECK_STEP)
        .map(|s| (mine.state_at(s).p - theirs.state_at(s).p).norm())
        .fold(f64::INFINITY, f64::min);
    (closest < gap).then_some(closest)
}

impl<P: LeaderPlanner> Agent<P> {
    /// Own-path modes: brakes when the own plan runs into the stop of a neighbour that has just
    /// gone silent, or into a plan another agent replaced within its epoch (module docs).
    pub(super) fn stop_ahead_tick(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let f = self.failsafe();
        let live = &self.liveness;
        let silent = self.links.newly_silent_unchecked(t, SILENCE_ALARM, |n| live.is_lost(n));
        let Some(cs) = &mut self.cycle else { return };
        let replaced = cs.paths.take_replaced();
        let Some(plan) = self.flight.switch().and_then(|sw| sw.plan.as_ref()) else { return };
        if silent.is_empty() && replaced.is_empty() {
            return;
        }
        let gap = 2.0 * cs.p.radius + 0.5 * cs.p.margin;
        let stops = silent
            .iter()
            .filter_map(|&k| self.links.get(k))
            .filter_map(|n| predicted_stop(n, f).map(|(_, stop)| (n.id, stop)));
        let others = replaced.iter().filter_map(|&j| cs.paths.get(j).map(|k| (AgentId::from_index(j), k.path.clone())));
        let hit = stops
            .chain(others)
            .filter_map(|(id, path)| closer_than(plan, &path, t, gap).map(|d| (id, d)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((other, distance)) = hit else { return };
        let me = self.params.id;
        let brake = braking(t, measured, &self.params.limits, &cs.p.switch.mpc).0;
        // Sent under the epoch of the plan it replaces, so that the others take it in its place.
        let (epoch, next) = cs.paths.get(me.index()).map_or((self.clock.current_or_zero(), 0), |k| (k.epoch, k.next));
        let next = next.max(epoch + 1);
        if let Some(m) = crate::cycle::path_message(epoch, me, &brake) {
            let pace = cs.pacing.measured();
            out.outbox.push(Message::new(me, Payload::Paths(vec![Candidate { next, pace, ..m }])));
            cs.paths.set(me.index(), KnownPath { epoch, next, real: true, stop: false, path: brake.clone() });
        }
        out.events.push(AgentEvent::BrakedForStop { other, distance, speed: measured.v.norm() });
        if let Some(sw) = self.flight.switch_mut() {
            sw.plan = Some(brake);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Vec3;

    /// Two vehicles on one line: the closest approach is found (exactly, at rest), and a pair
    /// that stays apart is not reported.
    #[test]
    fn closer_than_finds_the_closest_approach_of_two_plans() {
        // 2 m along x in 4 s, from rest to rest.
        let x = Vec3::new(1.0, 0.0, 0.0);
        let pieces = [(1.0, x), (1.0, -x), (1.0, -x), (1.0, x)];
        let a = Trajectory::from_jerks(0.0, State::at_rest(Vec3::new(0.0, 0.0, 1.0)), &pieces);
        assert!((a.final_state().p.x - 2.0).abs() < 1e-12 && a.final_state().v.norm() < 1e-12);
        let beyond = Trajectory::hold(0.0, State::at_rest(Vec3::new(2.5, 0.0, 1.0)));
        assert_eq!(closer_than(&a, &beyond, 0.0, 0.2), None, "a stops 0.5 m short");
        let near = Trajectory::hold(0.0, State::at_rest(Vec3::new(2.1, 0.0, 1.0)));
        let d = closer_than(&a, &near, 0.0, 0.2).expect("a stops 0.1 m short");
        assert!((d - 0.1).abs() < 1e-9, "closest {d}");
        assert_eq!(closer_than(&a, &near, 0.0, 0.1), None, "not below a gap of 0.1 m");
        // After both ends, their rest points.
        assert!(closer_than(&near, &a, 5.0, 0.2).is_some_and(|d| (d - 0.1).abs() < 1e-9));
        // Crossing: b comes the other way along y = 0.05 and meets a halfway.
        let b = Trajectory::from_jerks(0.0, State::at_rest(Vec3::new(2.0, 0.05, 1.0)), &pieces.map(|(d, j)| (d, -j)));
        assert!(closer_than(&a, &b, 0.0, 0.2).is_some_and(|d| (d - 0.05).abs() < 1e-6));
    }
}
