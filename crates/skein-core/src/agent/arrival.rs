//! Goals clear of the known obstacles: where goal seeking ends when a slot around the target
//! lies in an obstacle.
//!
//! Goal seeking heads for the slots of a template around the target (the paper's sets T_i,
//! Sect. 4.3). The target itself is free, but nothing makes every slot around it free: in a
//! forest a pillar can stand on a slot, whose agent then never arrives, so the goal-seeking phase,
//! and the run, never end. (Measured: 7 of the 9 failures of `skein batch mixed --runs 200
//! --seed 2026`; the agent's route said "the goal is within the clearance of a known obstacle".)
//!
//! So each goal-seeking agent checks, every epoch, the placement it heads for (the template and
//! its reference point c) against its known map. A goal is **blocked** when it lies within the
//! regions' inflation (r + clearance) of a known obstacle at its altitude, or as near the world's
//! bounds: no obstacle-free region holds it. When one is, the agent proposes another placement:
//! the nearest to c on rings every [`RING_STEP`] out to [`ARRIVAL_REACH`], and at each distance
//! the templates in priority order, whose every goal is **clear**: [`ARRIVAL_ROOM`] beyond the
//! routes' inflation from the known obstacles and from the bounds. The placement travels as a
//! [`Stage`] of kind [`StageKind::Arrival`] in the proposal and is agreed by the stages' total
//! order ([`crate::cycle::Agreement`]), so every agent re-aims at the same one at the same commit
//! (`goal_moved`; slots re-assigned from the current goals when the scenario assigns slots).
//!
//! **Progress.** Clear is stricter than blocked (the routes' inflation is at least the regions',
//! plus the room), so a placement is never replaced on the map it was found clear on: it is
//! replaced only after the map has grown there, and a bounded map grows finitely often. The phase
//! ends when every agent is in its T_i, as any goal-seeking phase.
//!
//! **Honesty.** Reaching the moved placement is reaching the target (every live follower at its
//! goal), and the summary says by how much the team's goals were moved (`team[k].goal_moved`,
//! never more than [`ARRIVAL_REACH`]).

use std::f64::consts::TAU;

use crate::cycle::{by_priority, Baseline};
use crate::dynamics::Vec3;
use crate::formation::FormationTemplate;
use crate::leader::LeaderPlanner;
use crate::message::{Stage, StageKind};

use super::guide::{grid_for, plane_bounds};
use super::{Agent, Flight};

/// How far the placement may move from the target, m.
pub const ARRIVAL_REACH: f64 = 2.0;
/// The spacing of the rings searched (and of the points on each), m.
pub const RING_STEP: f64 = 0.1;
/// The room beyond the routes' inflation that a new placement's goals keep, m.
pub const ARRIVAL_ROOM: f64 = 0.1;

impl<P: LeaderPlanner> Agent<P> {
    /// A goal-seeking agent's new placement for the proposal, when a goal of the one it heads for
    /// is blocked on its map (module docs); None when none is, for a baseline, without routes,
    /// or when no placement within reach is clear.
    pub(super) fn arrival_move(&mut self) -> Option<Stage> {
        let cs = self.cycle.as_ref()?;
        if cs.p.baseline != Baseline::Framework {
            return None;
        }
        let rs = cs.p.route?;
        let rp = self.params.regions.as_ref()?;
        let Flight::GoalSeeking(sw) = &self.flight else { return None };
        let (to, c) = (sw.to, sw.c);
        let formations = &self.params.formations;
        let current = formations.get(to.0 as usize)?;
        let (lo, hi) = plane_bounds(rp);
        let margin = |q: &Vec3| (q.x - lo[0]).min(hi[0] - q.x).min(q.y - lo[1]).min(hi[1] - q.y);
        let tight = rp.spec.inflate.min(rs.inflate);
        let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, c.z, &rs);
        let map = &self.map;
        // The grid (obstacles grown by the routes' inflation) rules out most goals at a lookup.
        let blocked = current
            .offsets
            .iter()
            .map(|o| c + o)
            .any(|q| margin(&q) < tight || (grid.is_blocked([q.x, q.y]) && map.distance(&q, rs.inflate) < tight));
        if !blocked {
            return None;
        }
        let room = rs.inflate + ARRIVAL_ROOM;
        let clear = |t: &FormationTemplate, p: &Vec3| {
            let goals = || t.offsets.iter().map(|o| p + o);
            goals().all(|q| margin(&q) >= room && grid.clearance_at([q.x, q.y]) >= ARRIVAL_ROOM)
                && goals().all(|q| map.distance(&q, rs.inflate) >= room)
        };
        let order = by_priority(formations);
        let rings = (ARRIVAL_REACH / RING_STEP).round() as usize;
        for k in 0..=rings {
            let r = k as f64 * RING_STEP;
            let n = if k == 0 { 1 } else { (TAU * r / RING_STEP).ceil() as usize };
            for f in &order {
                let t = &formations[f.0 as usize];
                let found = (0..n).map(|a| a as f64 * TAU / n as f64).find_map(|th| {
                    let p = c + Vec3::new(r * th.cos(), r * th.sin(), 0.0);
                    clear(t, &p).then_some(p)
                });
                if let Some(p) = found {
                    return Some(Stage { formation: *f, c: p, kind: StageKind::Arrival });
                }
            }
        }
        None
    }
}
