//! The agent's side of the region exchange (Sect. 4.1, Algorithm 1 over the steps): where each
//! epoch's own region is seeded, and handing the view, the seeds and the down neighbours' stop
//! boxes to [`super::RegionExchange`].

use crate::dynamics::State;
use crate::graph::AgentId;
use crate::leader::LeaderPlanner;

use super::{stop_boxes, Agent, AgentEvent, AgentInput, AgentOutput, AgentRegionParams, Seeds};

impl<P: LeaderPlanner> Agent<P> {
    /// Algorithm 1 over the steps: a running round closes (its batches are in this step's
    /// inbox); a new epoch grows the own region from the view and sends round 1.
    pub(super) fn region_tick(&mut self, input: &AgentInput<'_>, out: &mut AgentOutput) {
        let Some(rp) = &self.params.regions else { return };
        self.regions.round_tick(self.params.id, rp, self.links.len(), out);
        let Some(epoch) = self.clock.epoch_at(input.t) else { return };
        self.clock.start(epoch);
        // Once per epoch: are the neighbours' reports within the age a round waits for? (Free
        // flight has no control period to time rounds by, and decides nothing on them.)
        if let Some(c) = &self.params.cycle {
            self.links.check_latency(f64::from(rp.round_steps.max(1)) * c.control_period, &mut out.events);
        }
        let Some(view) = input.view else {
            out.events.push(AgentEvent::RegionFailed { epoch, reason: "no sensor view was given".into() });
            return;
        };
        self.see_and_route(Some(view), &input.measured, out);
        let Some(rp) = &self.params.regions else { return };
        let seeds = self.region_seeds(input.t, &input.measured, rp);
        let (t, p) = (input.t, &input.measured.p);
        let boxes = stop_boxes(&self.links, &self.liveness, t, rp.vehicle_radius, p, self.failsafe());
        self.regions.start(epoch, t, self.params.id, rp, view, &seeds, boxes, out);
    }

    /// Where this epoch's own region is seeded. Formation flight: at the leader (so that the
    /// regions intersect around it), ahead of it and at the formation's slots, with Algorithm 1.
    /// Switching / goal seeking: where the agent is, towards its goal, with no exchange.
    fn region_seeds(&self, t: f64, measured: &State, rp: &AgentRegionParams) -> Seeds {
        if let Some(s) = self.flight.switch() {
            let ahead = s.guide.map_or(s.goal, |g| g.point);
            return Seeds { seed: measured.p, ahead: Some(ahead), slots: Vec::new(), rounds: 0 };
        }
        let x0 = self.leader.sample(t).0.p;
        let ahead = if self.cycle.is_some() {
            // Where the leader would be after Δt3 heading straight for its target at v0_max:
            // the region then reaches towards the target whenever that segment is free (a
            // corridor on the way shows up in the region). The planned trajectory would not do:
            // it was planned inside the previous region and never looks past it.
            self.current_target().map(|g| {
                let d = g - x0;
                let reach = self.params.leader_limits.v_max * rp.horizon;
                if d.norm() <= reach {
                    g
                } else {
                    x0 + d * (reach / d.norm())
                }
            })
        } else {
            Some(self.leader.sample(t + rp.horizon).0.p)
        };
        let slots = match &self.cycle {
            Some(cs) => {
                // Not the slots of members counted lost: their vehicles stand elsewhere, in
                // boxes the regions keep out, and a team flies on without their slots.
                let f = &self.params.formations[cs.formation.0 as usize];
                let live = &self.liveness;
                let members = cs.slots.iter().enumerate().filter(|(j, _)| !live.is_lost(AgentId::from_index(*j)));
                members.map(|(_, &k)| x0 + f.offset(k)).collect()
            }
            None => Vec::new(),
        };
        Seeds { seed: x0, ahead: ahead.filter(|_| rp.seed_ahead), slots, rounds: rp.rounds }
    }
}
