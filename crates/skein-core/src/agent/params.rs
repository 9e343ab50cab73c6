//! What an agent is configured with: the static, shared data of the scenario. A library user
//! builds [`AgentParams`] by hand; [`AgentParams::validate`] says, with a typed error that names
//! the field and the allowed range, whether the agent can run on them.

use thiserror::Error;

use crate::consensus::ConsensusLaw;
use crate::cycle::CycleParams;
use crate::dynamics::{Limits, Vec3};
use crate::formation::{FormationId, FormationTemplate};
use crate::graph::AgentId;
use crate::region::local::RegionSpec;

/// Everything an agent is configured with (shared, static data of the scenario).
#[derive(Debug, Clone, PartialEq)]
pub struct AgentParams {
    /// This agent.
    pub id: AgentId,
    /// Own limits (eq. 3).
    pub limits: Limits,
    /// The virtual leader's limits (eq. 15).
    pub leader_limits: Limits,
    /// Follower neighbours (a_ij = 1), sorted.
    pub neighbours: Vec<AgentId>,
    /// a_i0: whether this agent uses the leader's state in ζ_i.
    pub leader_link: bool,
    /// Formation templates (shared by all agents).
    pub formations: Vec<FormationTemplate>,
    /// The formation flown.
    pub formation: FormationId,
    /// The consensus law.
    pub law: ConsensusLaw,
    /// The leader's start position (at rest), m.
    pub leader_start: Vec3,
    /// The leader's targets, m.
    pub targets: Vec<Vec3>,
    /// Reaching radius, m.
    pub reach_radius: f64,
    /// Planner period (1 / planner rate), s.
    pub planner_period: f64,
    /// Age beyond which a neighbour's newest report counts as stale, s.
    pub stale_after: f64,
    /// Obstacle-free regions and Algorithm 1 (None: free-space flight, no regions).
    pub regions: Option<AgentRegionParams>,
    /// The receding-horizon cycle with the MPC planners (None: the leader follows straight
    /// lines and the team never changes formation). Needs `regions`.
    pub cycle: Option<CycleParams>,
}

/// How an agent grows and shares its regions (Sect. 4.1).
#[derive(Debug, Clone, PartialEq)]
pub struct AgentRegionParams {
    /// Domain, field of view, space (3-D or 4-D), IRIS options.
    pub spec: RegionSpec,
    /// Time between region epochs (the cycle, 1 / planner rate), s.
    pub period: f64,
    /// Rounds of Algorithm 1 per epoch (default: the graph's diameter).
    pub rounds: u32,
    /// Whether to seed also with the leader's position at the end of the horizon.
    pub seed_ahead: bool,
    /// The horizon Δt3 for that second seed, s.
    pub horizon: f64,
    /// Vehicle radius: the common region is handed on for the vehicle's centre, m.
    pub vehicle_radius: f64,
    /// Control steps per round of Algorithm 1 (≥ 1): a round's batches are awaited this long
    /// before it closes, 1 + the link delay bound in steps (docs/cycle.md, "Timing").
    pub round_steps: u32,
}

/// Why [`AgentParams`] cannot run (each names the field and what it must be).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamsError {
    /// A value that must be a positive finite number is not.
    #[error("{field} = {value} must be a positive finite number")]
    NotPositive {
        /// The field, e.g. `limits.v_max`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value that must be a finite number, zero or more, is not.
    #[error("{field} = {value} must be finite and at least 0")]
    Negative {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The agent id is the virtual leader's or beyond the team.
    #[error("id = {id} must be a follower, 1..={team}")]
    BadId {
        /// The id given.
        id: u32,
        /// Team size (offsets per template).
        team: usize,
    },
    /// A neighbour is the agent itself, the leader, beyond the team, or out of order.
    #[error("neighbours: {neighbour} must be another follower in 1..={team}, sorted, without repeats")]
    BadNeighbour {
        /// The offending neighbour.
        neighbour: u32,
        /// Team size.
        team: usize,
    },
    /// No formation templates, more than 32 (verdicts are bit sets), or templates of different
    /// team sizes.
    #[error("formations: {count} templates of sizes {sizes:?}; need 1..=32 templates of one team size")]
    BadTemplates {
        /// Templates given.
        count: usize,
        /// Offsets per template.
        sizes: Vec<usize>,
    },
    /// The formation flown is not one of the templates.
    #[error("formation = {index} must be below the {count} templates")]
    BadFormation {
        /// Index given.
        index: u32,
        /// Templates.
        count: usize,
    },
    /// A position (start or target) has a non-finite coordinate.
    #[error("{field} = [{}, {}, {}] must be finite", value.x, value.y, value.z)]
    NonFinite {
        /// The field, e.g. `targets`.
        field: &'static str,
        /// The value.
        value: Vec3,
    },
    /// The cycle's settings are out of range.
    #[error("cycle.{0}")]
    Cycle(#[from] crate::planner::SettingsError),
    /// The cycle needs regions (its planners fly in them).
    #[error("cycle is set but regions is not: the planners need the common region")]
    CycleWithoutRegions,
    /// The commit instant is not inside the epoch.
    #[error("cycle.commit_steps = {steps} × control_period {control_period} s must be in (0, {period}] s (the epoch)")]
    CommitOutsideEpoch {
        /// Steps to the commit.
        steps: u32,
        /// Control period, s.
        control_period: f64,
        /// Epoch length, s.
        period: f64,
    },
}

fn positive(field: &'static str, value: f64) -> Result<(), ParamsError> {
    (value.is_finite() && value > 0.0).then_some(()).ok_or(ParamsError::NotPositive { field, value })
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ParamsError> {
    (value.is_finite() && value >= 0.0).then_some(()).ok_or(ParamsError::Negative { field, value })
}

fn finite(field: &'static str, value: &Vec3) -> Result<(), ParamsError> {
    value.iter().all(|c| c.is_finite()).then_some(()).ok_or(ParamsError::NonFinite { field, value: *value })
}

fn limits(prefix: [&'static str; 3], l: &Limits) -> Result<(), ParamsError> {
    positive(prefix[0], l.v_max)?;
    positive(prefix[1], l.a_max)?;
    positive(prefix[2], l.j_max)
}

impl AgentParams {
    /// Checks that an agent can run on these parameters: positive finite limits and periods,
    /// a follower id and sorted follower neighbours within the team, 1..=32 templates of one
    /// team size, the flown formation among them, finite positions, and a cycle only with
    /// regions and with its commit inside the epoch.
    ///
    /// ```
    /// # use skein_core::agent::{AgentParams, ParamsError};
    /// # fn check(p: &AgentParams) -> Result<(), ParamsError> {
    /// p.validate()?; // Err(ParamsError::NotPositive { field: "limits.v_max", .. }) for v_max = 0
    /// # Ok(()) }
    /// ```
    pub fn validate(&self) -> Result<(), ParamsError> {
        let sizes: Vec<usize> = self.formations.iter().map(|f| f.offsets.len()).collect();
        let team = sizes.first().copied().unwrap_or(0);
        if sizes.is_empty() || sizes.len() > 32 || sizes.iter().any(|&s| s != team) || team == 0 {
            return Err(ParamsError::BadTemplates { count: sizes.len(), sizes });
        }
        if self.formation.0 as usize >= sizes.len() {
            return Err(ParamsError::BadFormation { index: self.formation.0, count: sizes.len() });
        }
        if self.id.0 == 0 || self.id.0 as usize > team {
            return Err(ParamsError::BadId { id: self.id.0, team });
        }
        let mut last = 0;
        for n in &self.neighbours {
            if n.0 == 0 || n.0 as usize > team || *n == self.id || n.0 <= last {
                return Err(ParamsError::BadNeighbour { neighbour: n.0, team });
            }
            last = n.0;
        }
        limits(["limits.v_max", "limits.a_max", "limits.j_max"], &self.limits)?;
        limits(["leader_limits.v_max", "leader_limits.a_max", "leader_limits.j_max"], &self.leader_limits)?;
        finite("leader_start", &self.leader_start)?;
        for t in &self.targets {
            finite("targets", t)?;
        }
        non_negative("reach_radius", self.reach_radius)?;
        positive("planner_period", self.planner_period)?;
        non_negative("stale_after", self.stale_after)?;
        if let Some(r) = &self.regions {
            positive("regions.period", r.period)?;
            non_negative("regions.horizon", r.horizon)?;
            non_negative("regions.vehicle_radius", r.vehicle_radius)?;
            positive("regions.spec.fov_radius", r.spec.fov_radius)?;
        }
        match (&self.cycle, &self.regions) {
            (Some(_), None) => return Err(ParamsError::CycleWithoutRegions),
            (Some(c), Some(r)) => {
                c.validate()?;
                let commit = c.commit_steps as f64 * c.control_period;
                if c.commit_steps == 0 || commit > r.period * (1.0 + 1e-9) {
                    return Err(ParamsError::CommitOutsideEpoch {
                        steps: c.commit_steps,
                        control_period: c.control_period,
                        period: r.period,
                    });
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Team size: the offsets of the first template (every template has the same).
    pub fn team_size(&self) -> usize {
        self.formations.first().map_or(0, |f| f.offsets.len())
    }
}
