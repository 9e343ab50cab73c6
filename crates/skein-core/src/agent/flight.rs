//! What the vehicle flies (Sect. 3.2, Fig. 3), one variant per way of flying, each holding its
//! own data:
//!
//! ```text
//!            restart                 alarm                      decided commit
//!   Hover ─────────────┐   Formation ─────▶ Stopping ─────────────────────▶ Formation
//!     │ team switches   │      │  ▲ every agent in T_i             (or a switch, below)
//!     │ (rejoin)        │      │  └──────────────────── Switching / GoalSeeking
//!     └─────────────────┴──────┴── switch / goal seek ───────▶ Switching / GoalSeeking
//! ```
//!
//! - `Formation`: the consensus law (12) around the agent's slot.
//! - `Stopping`: a silence alarm stopped the team: a braking trajectory at the agent's own limits
//!   from its measured state, until the team's next decided commit.
//! - `Hover`: a restarted agent brakes to rest and waits until the team next switches.
//! - `Switching` / `GoalSeeking`: the agent flies its own plans (the switching planner) to its
//!   set T_i in the new formation, or to its goal at the leader's target. Entered at a decided
//!   commit, or on its own: after held commits (the decentralised fallback), or to join a phase
//!   the others fly (agent/fallback.rs).

use crate::dynamics::Vec3;
use crate::formation::FormationId;
use crate::message::{MovedGoal, PassageClaim};
use crate::planner::switching::DeadlockMonitor;
use crate::trajectory::Trajectory;

use super::events::Mode;

/// A switch of formation (or goal seeking) in progress.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    /// The formation being formed.
    pub to: FormationId,
    /// Slot of each agent (by index) in it.
    pub slots: Vec<usize>,
    /// This agent's goal: its slot around `c`, or its moved goal, m.
    pub goal: Vec3,
    /// The reference point of the switch (the leader waits at rest there), m.
    pub c: Vec3,
    /// The placement's goals moved off their slots (an agreed arrival stage, agent/arrival.rs).
    pub moved: Vec<MovedGoal>,
    /// When it started, s.
    pub started: f64,
    /// The agent's own plan, once one was made.
    pub plan: Option<Trajectory>,
    /// Deadlock detection for this switch.
    pub monitor: DeadlockMonitor,
    /// While goal seeking with a route: where the route leads next (agent/guide.rs).
    pub guide: Option<Guide>,
    /// While goal seeking with a route: this agent's claim on the single-file passage next on
    /// it, as of its last route (agent/passage.rs).
    pub passage: Option<PassageClaim>,
    /// While it gives way at a passage: where it waits, m (agent/passage.rs).
    pub hold: Option<Vec3>,
    /// Giving way to a jammed agent, or holding the right of way (agent/give_way.rs).
    pub way: super::give_way::Way,
}

/// A point on the agent's route to its goal, what its own plans aim at while goal seeking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guide {
    /// The point `ahead` metres along the route, at the goal's altitude, m.
    pub point: Vec3,
    /// The route's length from the agent to its goal when it was planned, m (progress is
    /// measured on it, not on the straight distance: a route around a wall first moves away).
    pub remaining: f64,
}

/// What the vehicle flies (module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Flight {
    /// A restarted agent's braking to rest, until it rejoins.
    Hover {
        /// Its braking plan.
        plan: Trajectory,
    },
    /// Formation flight with the consensus law (12).
    Formation,
    /// Formation flight stopped by a silence alarm.
    Stopping {
        /// The own braking plan.
        plan: Trajectory,
    },
    /// Switching formation, to the sets T_i.
    Switching(Switch),
    /// Going to the own goal (no formation fits).
    GoalSeeking(Switch),
}

/// How the jerk of a control step is decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steer {
    /// Eq. (12).
    Law,
    /// This jerk, m/s³.
    Jerk(Vec3),
}

/// A plan's jerk over the control period [t, t + h] (s), read at the period's middle: plan
/// pieces are whole periods long and their end times carry rounding, so reading at t itself
/// could take the previous piece's jerk for one period. Zero once the plan has ended (at rest).
fn plan_jerk(plan: &Trajectory, t: f64, h: f64) -> Vec3 {
    if t + 0.5 * h < plan.end_time() {
        plan.sample(t + 0.5 * h).1
    } else {
        Vec3::zeros()
    }
}

impl Flight {
    /// The mode written to trajectory.csv (a hovering or stopping agent is in formation flight).
    pub fn mode(&self) -> Mode {
        match self {
            Flight::Hover { .. } | Flight::Formation | Flight::Stopping { .. } => Mode::Consensus,
            Flight::Switching(_) => Mode::Switching,
            Flight::GoalSeeking(_) => Mode::GoalSeeking,
        }
    }

    /// The switch in progress, if switching or goal seeking.
    pub fn switch(&self) -> Option<&Switch> {
        match self {
            Flight::Switching(s) | Flight::GoalSeeking(s) => Some(s),
            _ => None,
        }
    }

    /// The switch in progress, mutably.
    pub fn switch_mut(&mut self) -> Option<&mut Switch> {
        match self {
            Flight::Switching(s) | Flight::GoalSeeking(s) => Some(s),
            _ => None,
        }
    }

    /// Whether the agent flies the formation with the consensus law (or is stopped in it).
    pub fn in_formation(&self) -> bool {
        matches!(self, Flight::Formation | Flight::Stopping { .. })
    }

    /// Whether the agent is a restarted one that has not rejoined yet.
    pub fn is_hovering(&self) -> bool {
        matches!(self, Flight::Hover { .. })
    }

    /// What decides the jerk over the control period [t, t + h] (s).
    pub fn steer(&self, t: f64, h: f64) -> Steer {
        match self {
            Flight::Formation => Steer::Law,
            Flight::Hover { plan } | Flight::Stopping { plan } => Steer::Jerk(plan_jerk(plan, t, h)),
            Flight::Switching(s) | Flight::GoalSeeking(s) => {
                Steer::Jerk(s.plan.as_ref().map_or(Vec3::zeros(), |p| p.sample(t + 0.5 * h).1))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::State;

    fn plan() -> Trajectory {
        Trajectory::from_jerks(0.0, State::at_rest(Vec3::zeros()), &[(0.1, Vec3::x()), (0.1, -Vec3::x())])
    }

    #[test]
    fn plans_are_read_at_the_middle_of_the_period_and_end_at_rest() {
        let f = Flight::Stopping { plan: plan() };
        assert_eq!(f.steer(0.095, 0.01), Steer::Jerk(-Vec3::x()), "the next piece at the boundary");
        assert_eq!(f.steer(0.3, 0.01), Steer::Jerk(Vec3::zeros()), "after the plan: at rest");
        assert_eq!(Flight::Formation.steer(0.0, 0.01), Steer::Law);
    }

    #[test]
    fn modes_as_written_to_the_trajectory() {
        assert_eq!(Flight::Hover { plan: plan() }.mode(), Mode::Consensus);
        assert!(Flight::Stopping { plan: plan() }.in_formation());
        assert!(!Flight::Hover { plan: plan() }.in_formation());
        let s = Switch {
            to: FormationId(1),
            slots: vec![0, 1],
            goal: Vec3::zeros(),
            c: Vec3::zeros(),
            moved: Vec::new(),
            started: 0.0,
            plan: None,
            monitor: DeadlockMonitor::new(1.0, 0.5, 1.6),
            guide: None,
            passage: None,
            hold: None,
            way: Default::default(),
        };
        assert_eq!(Flight::GoalSeeking(s.clone()).mode(), Mode::GoalSeeking);
        assert_eq!(Flight::Switching(s).steer(0.0, 0.01), Steer::Jerk(Vec3::zeros()), "no plan yet");
    }
}
