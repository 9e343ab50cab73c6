//! Admission: every received message is checked against the scenario before any part of it is
//! used (docs/network.md, "Security").
//!
//! The agent's machines each refuse what they cannot use (another epoch, a face of the wrong
//! dimension), but a message from the network may be malformed, huge, forged or replayed, and
//! one bad value used before its check can crash a vehicle's computer or steer it. So one
//! function looks at the whole message first and names the first thing wrong with it; the
//! machines then see only messages that passed:
//!
//! | check | bound |
//! |---|---|
//! | numbers | every `f64`/`f32` finite ([`DropReason::NonFinite`]) |
//! | ids | every agent id (a candidate's origin, a passage claim, a set member) in 1..=N, a template id below the templates ([`DropReason::BadId`]) |
//! | time | report stamps and alarms at most one control period ahead of the receiver's clock and at most [`PAST_WINDOW`] behind; plan starts within [`PAST_WINDOW`] either way; epochs at most one ahead of the receiver's; a plan's next planning epoch 1..=[`MAX_PLAN_PERIOD`] after its own ([`DropReason::OutOfWindow`]); its pace 1..=[`MAX_PLAN_PERIOD`] ([`DropReason::OutOfRange`]) |
//! | state | a reported state within the world bounds grown by [`BOUNDS_SLACK`] and within the vehicle limits times 1 + [`LIMIT_TOLERANCE`] ([`DropReason::OutOfRange`]) |
//! | lengths | faces ≤ [`MAX_FACES`], plan pieces ≤ [`MAX_PIECES`], paths ≤ N, agent sets ≤ ⌈N/64⌉ words, a verdict per template, route ≤ [`ROUTE_POINTS`], a stage's moved goals ≤ N (slots below N, increasing, inside the bounds grown by [`BOUNDS_SLACK`]), claims ≤ [`PASSAGE_CLAIMS`], map ≤ [`MAP_BATCH`] ([`DropReason::TooLarge`]) |
//!
//! The time window is what stops a replayed or forged far-future report from locking out a
//! neighbour's real ones (reports are taken only if newer); the id check comes before any id is
//! turned into an index.

use crate::dynamics::{Limits, State, Vec3};
use crate::graph::AgentSet;
use crate::message::{
    Candidate, Message, Payload, Proposal, StateReport, MAX_PLAN_PERIOD, PASSAGE_CLAIMS, ROUTE_POINTS,
};

use crate::region::local::RegionSpace;

use super::known_map::{KnownMap, MAP_BATCH};
use super::{AgentParams, DropReason};

/// Most faces in one region batch (a region of a few dozen obstacles has tens).
pub const MAX_FACES: usize = 4096;
/// Most jerk pieces in one plan (a switch of 50 s at 200 Hz).
pub const MAX_PIECES: usize = 10_000;
/// How far behind the receiver's clock a stamp or a plan start may be, and how far ahead a
/// plan may start, s.
pub const PAST_WINDOW: f64 = 60.0;
/// How far outside the world bounds a reported position may be, m (a vehicle braking at the
/// edge of the map).
pub const BOUNDS_SLACK: f64 = 1.0;
/// Reported speeds, accelerations and jerks may exceed the limits by this fraction (the world
/// measures within the limits; the slack is for rounding and an extrapolated report).
pub const LIMIT_TOLERANCE: f64 = 0.1;

/// What a message is checked against: the scenario's team, templates, space and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Admission {
    team: usize,
    templates: usize,
    /// Components of a face normal: 3, or 4 in position-time; None without regions.
    dim: Option<usize>,
    bounds: Option<(Vec3, Vec3)>,
    limits: Limits,
    control_period: f64,
}

impl Admission {
    /// The bounds of `params` (validated).
    pub fn new(params: &AgentParams) -> Self {
        let rp = params.regions.as_ref();
        Self {
            team: params.formations.first().map_or(0, |f| f.offsets.len()),
            templates: params.formations.len(),
            dim: rp.map(|r| match r.spec.space {
                RegionSpace::Space => 3,
                RegionSpace::PositionTime { .. } => 4,
            }),
            bounds: rp.map(|r| (r.spec.bounds_min, r.spec.bounds_max)),
            limits: params.limits,
            control_period: params.cycle.as_ref().map_or(params.planner_period, |c| c.control_period),
        }
    }

    /// Checks `msg` at the receiver's time `t` (s) and epoch `epoch` (None: no epochs).
    pub fn check(&self, msg: &Message, t: f64, epoch: Option<u64>) -> Result<(), DropReason> {
        self.id(msg.from.0)?;
        match &msg.payload {
            Payload::State(r) => self.report(r, t),
            Payload::Planes(b) => {
                self.epoch(b.epoch, epoch)?;
                cap(b.planes.len(), MAX_FACES)?;
                self.set(&b.covers)?;
                for h in &b.planes {
                    finite(h.a.iter().copied().chain([h.b]))?;
                    if self.dim.is_some_and(|d| h.a.len() != d) {
                        return Err(DropReason::MalformedPlanes);
                    }
                }
                Ok(())
            }
            Payload::Proposal(p) => self.proposal(p, t, epoch),
            Payload::Paths(list) | Payload::Stops(list) => {
                cap(list.len(), self.team)?;
                list.iter().try_for_each(|c| self.candidate(c, t, epoch))
            }
            Payload::Map(list) => {
                cap(list.len(), MAP_BATCH)?;
                list.iter().try_for_each(|e| KnownMap::check(e).map_err(|_| DropReason::MalformedMap))
            }
        }
    }

    fn id(&self, id: u32) -> Result<(), DropReason> {
        if id == 0 || id as usize > self.team {
            return Err(DropReason::BadId { id });
        }
        Ok(())
    }

    fn template(&self, f: u32) -> Result<(), DropReason> {
        if f as usize >= self.templates {
            return Err(DropReason::BadId { id: f });
        }
        Ok(())
    }

    fn set(&self, s: &AgentSet) -> Result<(), DropReason> {
        cap(s.0.len(), self.team.div_ceil(64))?;
        // Bits beyond the team: members that do not exist.
        match s.members().last() {
            Some(m) => self.id(m.0),
            None => Ok(()),
        }
    }

    fn epoch(&self, got: u64, now: Option<u64>) -> Result<(), DropReason> {
        match now {
            Some(e) if got > e.saturating_add(1) => Err(DropReason::OutOfWindow),
            _ => Ok(()),
        }
    }

    fn stamp(&self, s: f64, t: f64) -> Result<(), DropReason> {
        finite([s])?;
        if s > t + self.control_period + 1e-9 || s < t - PAST_WINDOW {
            return Err(DropReason::OutOfWindow);
        }
        Ok(())
    }

    fn state(&self, x: &State) -> Result<(), DropReason> {
        finite(x.p.iter().chain(x.v.iter()).chain(x.a.iter()).copied())?;
        let k = 1.0 + LIMIT_TOLERANCE;
        if x.v.norm() > k * self.limits.v_max || x.a.norm() > k * self.limits.a_max {
            return Err(DropReason::OutOfRange);
        }
        self.position(&x.p)
    }

    fn position(&self, p: &Vec3) -> Result<(), DropReason> {
        // NaN passes every comparison below: a switch note's NaN point reached the agreement,
        // which refused it as of the wrong epoch (found by the jam-note test's harness).
        finite(p.iter().copied())?;
        if let Some((lo, hi)) = &self.bounds {
            let out = (0..3).any(|i| p[i] < lo[i] - BOUNDS_SLACK || p[i] > hi[i] + BOUNDS_SLACK);
            if out {
                return Err(DropReason::OutOfRange);
            }
        }
        Ok(())
    }

    fn jerk(&self, j: &Vec3) -> Result<(), DropReason> {
        finite(j.iter().copied())?;
        if j.norm() > (1.0 + LIMIT_TOLERANCE) * self.limits.j_max {
            return Err(DropReason::OutOfRange);
        }
        Ok(())
    }

    fn report(&self, r: &StateReport, t: f64) -> Result<(), DropReason> {
        self.stamp(r.stamp, t)?;
        if let Some(a) = r.alarm {
            self.stamp(a, t)?;
        }
        finite(r.offset.iter().copied())?;
        self.template(r.formation.0)?;
        self.state(&r.state)?;
        self.jerk(&r.jerk)
    }

    fn candidate(&self, c: &Candidate, t: f64, epoch: Option<u64>) -> Result<(), DropReason> {
        self.id(c.origin.0)?;
        self.epoch(c.epoch, epoch)?;
        // A plan stands for at least its own epoch and at most MAX_PLAN_PERIOD epochs.
        if c.next <= c.epoch || c.next - c.epoch > MAX_PLAN_PERIOD {
            return Err(DropReason::OutOfWindow);
        }
        // A pace beyond the longest period would hold the whole team's paths to it.
        if c.pace == 0 || c.pace > MAX_PLAN_PERIOD {
            return Err(DropReason::OutOfRange);
        }
        cap(c.jerks.len(), MAX_PIECES)?;
        finite([c.t0, c.step])?;
        // +∞: "no plan" (a braking leader); never NaN or −∞ (a solver's cost may be −1e-13).
        if c.cost.is_nan() || c.cost == f64::NEG_INFINITY {
            return Err(DropReason::NonFinite);
        }
        if c.step <= 0.0 || (t - c.t0).abs() > PAST_WINDOW {
            return Err(DropReason::OutOfWindow);
        }
        self.state(&c.start)?;
        // The leader's and the followers' plans stay within the followers' limits.
        c.jerks.iter().try_for_each(|j| self.jerk(j))
    }

    fn proposal(&self, p: &Proposal, t: f64, epoch: Option<u64>) -> Result<(), DropReason> {
        self.candidate(&p.candidate, t, epoch)?;
        self.set(&p.heard)?;
        self.set(&p.members)?;
        self.set(&p.planned)?;
        if p.verdict.at.len() != self.templates {
            return Err(DropReason::TooLarge);
        }
        if self.templates < 32 && p.verdict.along >> self.templates != 0 {
            return Err(DropReason::BadId { id: p.verdict.along });
        }
        finite(p.verdict.at.iter().flatten().flat_map(|q| q.iter().copied()))?;
        cap(p.route.len(), ROUTE_POINTS)?;
        finite(p.route.iter().flat_map(|q| q.iter().copied()))?;
        if let Some(st) = &p.stage {
            finite(st.c.iter().copied())?;
            self.template(st.formation.0)?;
            // Every template has one slot per agent.
            cap(st.moved.len(), self.team)?;
            if !st.moved_valid(self.team) {
                return Err(DropReason::OutOfRange);
            }
            st.moved.iter().try_for_each(|m| self.position(&m.at))?;
        }
        cap(p.passages.len(), PASSAGE_CLAIMS.min(self.team))?;
        for cl in &p.passages {
            self.id(cl.agent.0)?;
            finite(cl.entry.iter().chain(&cl.exit).chain([&cl.to_entry]).map(|&v| f64::from(v)))?;
        }
        cap(p.jams.len(), PASSAGE_CLAIMS.min(self.team))?;
        for n in &p.jams {
            self.id(n.agent.0)?;
            finite(n.from.iter().chain(&n.to).chain([&n.key]).map(|&v| f64::from(v)))?;
            let v3 = |q: [f32; 3]| Vec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
            self.position(&v3(n.from))?;
            self.position(&v3(n.to))?;
        }
        if let Some(n) = &p.switch {
            self.template(n.to.0)?;
            self.position(&n.c)?;
            // A switch starts at a commit already made, not ahead of the receiver's clock (it may
            // have started long ago: a goal-seeking phase lasts as long as it takes).
            finite([n.started])?;
            if n.started > t + self.control_period + 1e-9 {
                return Err(DropReason::OutOfWindow);
            }
        }
        Ok(())
    }
}

fn cap(len: usize, most: usize) -> Result<(), DropReason> {
    if len > most {
        return Err(DropReason::TooLarge);
    }
    Ok(())
}

fn finite(v: impl IntoIterator<Item = f64>) -> Result<(), DropReason> {
    if v.into_iter().all(f64::is_finite) {
        Ok(())
    } else {
        Err(DropReason::NonFinite)
    }
}
