//! What an agent tells its host (the simulator, a Zenoh node, a test): read-only views of its
//! state, and the state report it broadcasts every step.

use crate::dynamics::{State, Vec3};
use crate::formation::FormationId;
use crate::graph::AgentId;
use crate::leader::{LeaderPlanner, VirtualLeader};
use crate::message::{Message, Payload, StateReport};
use crate::trajectory::Trajectory;

use super::{Agent, AgentParams, CommonSnapshot, Flight, Mode};

impl<P: LeaderPlanner> Agent<P> {
    /// Whether the agent is a restarted one that has not rejoined yet.
    pub fn is_rejoining(&self) -> bool {
        self.flight.is_hovering()
    }

    /// This agent's id.
    pub fn id(&self) -> AgentId {
        self.params.id
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.flight.mode()
    }

    /// What the vehicle flies.
    pub fn flight(&self) -> &Flight {
        &self.flight
    }

    /// The agent's parameters.
    pub fn params(&self) -> &AgentParams {
        &self.params
    }

    /// The agent's own copy of the virtual leader.
    pub fn leader(&self) -> &VirtualLeader<P> {
        &self.leader
    }

    /// Whether the next step at time `t` (s) needs the sensor's view in [`super::AgentInput::view`]:
    /// a region epoch starts, or it is the cycle's commit instant.
    pub fn needs_view(&self, t: f64) -> bool {
        self.clock.needs_view(t)
    }

    /// The slot offset Δp_i this agent flies (or heads for while switching), m.
    pub fn offset(&self) -> Vec3 {
        self.offset
    }

    /// The formation flown, or being formed while switching.
    pub fn formation(&self) -> FormationId {
        match &self.cycle {
            Some(c) => self.flight.switch().map_or(c.formation, |s| s.to),
            None => self.params.formation,
        }
    }

    /// The agent's own planned path while switching or goal seeking.
    pub fn own_plan(&self) -> Option<&Trajectory> {
        self.flight.switch().and_then(|s| s.plan.as_ref())
    }

    /// The latest finished common region (for the vehicle's centre).
    pub fn common_region(&self) -> Option<&CommonSnapshot> {
        self.regions.common()
    }

    /// The message an agent sends before its first step, so that neighbours start with a state.
    pub fn announce(&self, t: f64, measured: &State) -> Message {
        self.report(t, measured, Vec3::zeros())
    }

    /// The state report of a step: the measured state, the jerk commanded, the formation and
    /// slot, whether hovering, and the latest alarm.
    pub(super) fn report(&self, t: f64, measured: &State, jerk: Vec3) -> Message {
        Message::new(
            self.params.id,
            Payload::State(StateReport {
                stamp: t,
                state: *measured,
                jerk,
                formation: self.formation(),
                offset: self.offset,
                hovering: self.flight.is_hovering(),
                alarm: self.liveness.alarm(),
            }),
        )
    }
}
