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
//! bounds: no obstacle-free region holds it; or within the regions' inflation of the box the
//! regions keep out of around a vehicle known to be down (its stop box, as the routes take it
//! too: [`super::liveness::stop_box`]; not the down vehicle's own goal). When
//! one is, the agent proposes another placement: the nearest to c on rings every [`RING_STEP`]
//! out to [`ARRIVAL_REACH`], and at each distance the templates in priority order, whose every
//! goal is **clear**: [`ARRIVAL_ROOM`] beyond the routes' inflation from the known obstacles, from
//! the bounds and from the down vehicles' stop boxes. The placement travels
//! as a [`Stage`] of kind [`StageKind::Arrival`] in the proposal and is agreed by the stages'
//! total order ([`crate::cycle::Agreement`]), so every agent re-aims at the same one at the same
//! commit (`goal_moved`; slots re-assigned from the current goals when the scenario assigns
//! slots).
//!
//! When no whole placement within reach is clear (a dense forest around a large formation:
//! `skein batch large`, 32 agents among 32 pillars, had two goals in a pillar and none clear),
//! the placement stays and only its **blocked goals move**, slot by slot, each to the nearest
//! clear point within [`ARRIVAL_REACH`] of its slot that keeps the template's slot spacing from
//! every other goal. The moved goals travel in the stage ([`crate::message::MovedGoal`]) and are
//! part of the stages' total order, so the team agrees on them as on the placement.
//!
//! **Progress.** Clear is stricter than blocked (the routes' inflation is at least the regions',
//! plus the room), so a placement is never replaced on the map it was found clear on: it is
//! replaced only after the map has grown there (a bounded map grows finitely often) or the set
//! of vehicles known to be down has changed (only when a member is counted lost or back). The
//! phase ends when every agent is in its T_i, as any goal-seeking phase.
//!
//! **Honesty.** Reaching the moved placement is reaching the target (every live follower at its
//! goal), and the summary says by how much the team's goals were moved (`team[k].goal_moved`:
//! the placement's move plus the largest single goal's, an upper bound on any goal's move).

use std::f64::consts::TAU;

use crate::cycle::{by_priority, Baseline};
use crate::dynamics::Vec3;
use crate::formation::FormationTemplate;
use crate::leader::LeaderPlanner;
use crate::message::{MovedGoal, Stage, StageKind};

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
    /// or when neither a whole placement nor single goals within reach are clear.
    pub(super) fn arrival_move(&mut self) -> Option<Stage> {
        // Where the vehicles known to be down come to rest (a crashed computer's vehicle braked
        // by its flight controller, a restarted agent hovering): a goal there is as blocked as
        // one in a pillar. (Crash sweep, agent 1 at 17 s: its vehicle stopped 0.08 m from agent
        // 4's goal, and the phase, and the run, never ended.)
        // The boxes the regions keep out of around them (and the routes), so that a goal no
        // region can hold is blocked, and a clear one leaves room to reach it.
        let down = self.known_stop_boxes();
        let cs = self.cycle.as_ref()?;
        if cs.p.baseline != Baseline::Framework {
            return None;
        }
        let rs = cs.p.route?;
        let rp = self.params.regions.as_ref()?;
        let Flight::GoalSeeking(sw) = &self.flight else { return None };
        let formations = &self.params.formations;
        let current = formations.get(sw.to.0 as usize)?;
        let here = Stage { formation: sw.to, c: sw.c, kind: StageKind::Arrival, moved: sw.moved.clone() };
        // Goal k is near a down vehicle's stop: one that is not its own (a vehicle that went down
        // at its goal blocks nobody's), whatever the placement (the slots' order is kept).
        let down: Vec<(usize, Vec3, Vec3)> =
            down.iter().filter_map(|&(j, lo, hi)| Some((*sw.slots.get(j)?, lo, hi))).collect();
        let to_box = |q: &Vec3, lo: &Vec3, hi: &Vec3| (lo - q).sup(&(q - hi)).sup(&Vec3::zeros()).norm();
        let near_down = |k: usize, q: &Vec3, d: f64| down.iter().any(|(s, lo, hi)| *s != k && to_box(q, lo, hi) < d);
        let c = here.c;
        let (lo, hi) = plane_bounds(rp);
        let margin = |q: &Vec3| (q.x - lo[0]).min(hi[0] - q.x).min(q.y - lo[1]).min(hi[1] - q.y);
        let tight = rp.spec.inflate.min(rs.inflate);
        let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, c.z, &rs);
        let map = &self.map;
        // The grid (obstacles grown by the routes' inflation) rules out most goals at a lookup.
        let blocked = |k: usize, q: &Vec3| {
            margin(q) < tight
                || (grid.is_blocked([q.x, q.y]) && map.distance(q, rs.inflate) < tight)
                || near_down(k, q, tight)
        };
        let goals = here.goals(current);
        if !goals.iter().enumerate().any(|(k, q)| blocked(k, q)) {
            return None;
        }
        let room = rs.inflate + ARRIVAL_ROOM;
        let clear_point = |k: usize, q: &Vec3| {
            margin(q) >= room && grid.clearance_at([q.x, q.y]) >= ARRIVAL_ROOM && !near_down(k, q, room)
        };
        let clear_far = |q: &Vec3| map.distance(q, rs.inflate) >= room;
        let clear = |t: &FormationTemplate, p: &Vec3| {
            let goals = || t.offsets.iter().map(|o| p + o).enumerate();
            goals().all(|(k, q)| clear_point(k, &q)) && goals().all(|(_, q)| clear_far(&q))
        };
        let ring = |r: f64| {
            let n = if r <= 0.0 { 1 } else { (TAU * r / RING_STEP).ceil() as usize };
            (0..n).map(move |a| {
                let th = a as f64 * TAU / n as f64;
                Vec3::new(r * th.cos(), r * th.sin(), 0.0)
            })
        };
        let rings = (ARRIVAL_REACH / RING_STEP).round() as usize;
        let order = by_priority(formations);
        for k in 0..=rings {
            let r = k as f64 * RING_STEP;
            for f in &order {
                let t = &formations[f.0 as usize];
                if let Some(p) = ring(r).map(|d| c + d).find(|p| clear(t, p)) {
                    return Some(Stage { formation: *f, c: p, kind: StageKind::Arrival, moved: Vec::new() });
                }
            }
        }
        // No whole placement is clear (a dense forest around a large formation): keep this one
        // and move only its blocked goals, each to the nearest clear point within reach that
        // keeps the template's slot spacing from every other goal, slot by slot.
        let spacing = current.min_slot_spacing().min(ARRIVAL_REACH);
        let mut goals = goals;
        let mut moved = Vec::new();
        for k in 0..goals.len() {
            if !blocked(k, &goals[k]) {
                if let Some(m) = here.moved.iter().find(|m| m.slot as usize == k) {
                    moved.push(*m);
                }
                continue;
            }
            let q = c + current.offsets[k];
            let apart =
                |p: &Vec3, goals: &[Vec3]| goals.iter().enumerate().all(|(j, g)| j == k || (p - g).norm() >= spacing);
            let at = (0..=rings)
                .flat_map(|i| ring(i as f64 * RING_STEP))
                .map(|d| q + d)
                .find(|p| clear_point(k, p) && clear_far(p) && apart(p, &goals))?;
            goals[k] = at;
            moved.push(MovedGoal { slot: k as u32, at });
        }
        Some(Stage { formation: sw.to, c, kind: StageKind::Arrival, moved })
    }
}

#[cfg(test)]
mod tests {
    use super::super::flight::Switch;
    use super::super::tests::TestAgent;
    use super::*;
    use crate::formation::FormationId;
    use crate::planner::switching::DeadlockMonitor;
    use crate::region::sensing::{sense, MovingObstacle};
    use crate::region::Obstacle;

    /// 0.1 m pillars every 0.5 m over the whole world: no placement of the square (slots 0.8 m
    /// apart) or of the line has every goal ≥ 0.21 m from the pillars, but single points at the
    /// cells' centres are clear.
    fn lattice() -> Vec<MovingObstacle> {
        let mut v = Vec::new();
        // From edge to edge: the strips along the world's bounds are no way out either.
        for i in 0..=12 {
            for j in 0..=10 {
                let (x, y) = (0.5 * i as f64, 0.5 * j as f64);
                let shape =
                    Obstacle::from_box(&Vec3::new(x - 0.05, y - 0.05, 0.0), &Vec3::new(x + 0.05, y + 0.05, 2.5));
                v.push(MovingObstacle { shape, velocity: Vec3::zeros() });
            }
        }
        v
    }

    fn seeking_at(a: &mut TestAgent, c: Vec3, moved: Vec<MovedGoal>) {
        let goal = c + a.agent.params.formations[0].offset(0);
        a.agent.flight = Flight::GoalSeeking(Switch {
            to: FormationId(0),
            slots: vec![0, 1, 2, 3],
            goal,
            c,
            moved,
            started: 0.0,
            plan: None,
            monitor: DeadlockMonitor::new(1.0, 1.0, 1.0),
            guide: None,
            passage: None,
            hold: None,
            way: Default::default(),
        });
    }

    /// Issue 16 (`skein batch large`, case 4: 32 agents in a forest never reached the second
    /// target: two goals in a pillar and no whole placement within 2 m clear).
    #[test]
    fn when_no_whole_placement_is_clear_only_the_blocked_goals_move() {
        let mut a = TestAgent::cycle();
        // Slot 0 of the square around c lies on the pillar at (3.0, 2.5); the other three are
        // 0.15 m or more from every pillar: not blocked, not clear.
        let c = Vec3::new(2.6, 2.1, 1.0);
        a.agent.map.observe(&sense(&lattice(), &[], 0.0, &c, 3.0, 2.0));
        seeking_at(&mut a, c, Vec::new());
        let st = a.agent.arrival_move().expect("a placement");
        assert_eq!((st.formation, st.c, st.kind), (FormationId(0), c, StageKind::Arrival), "the placement stays");
        assert_eq!(st.moved.len(), 1, "only the blocked goal moves: {:?}", st.moved);
        let square = &a.agent.params.formations[0];
        let m = st.moved[0];
        assert_eq!(m.slot, 0);
        let shift = (m.at - c - square.offset(0)).norm();
        assert!(shift > 0.0 && shift <= ARRIVAL_REACH && (st.shift(square) - shift).abs() < 1e-12);
        let inflate = crate::planner::route::RouteSettings::default().inflate;
        assert!(a.agent.map.distance(&m.at, inflate) >= inflate + ARRIVAL_ROOM, "clear of every pillar");
        let goals = st.goals(square);
        for (j, g) in goals.iter().enumerate().skip(1) {
            assert!((g - m.at).norm() >= square.min_slot_spacing() - 1e-12, "apart from goal {j}");
        }
        // Adopted, the placement is not moved again on the same map (progress).
        seeking_at(&mut a, c, st.moved.clone());
        assert_eq!(a.agent.arrival_move(), None);
    }

    /// The whole-placement search still comes first: with one pillar on a slot, a whole
    /// placement (here the line, around the same point) is taken and no goal is moved alone.
    #[test]
    fn one_pillar_on_a_slot_moves_the_whole_placement() {
        let mut a = TestAgent::cycle();
        let c = Vec3::new(2.6, 2.1, 1.0);
        let pillar = Obstacle::from_box(&Vec3::new(2.95, 2.45, 0.0), &Vec3::new(3.05, 2.55, 2.5));
        a.agent.map.observe(&sense(
            &[MovingObstacle { shape: pillar, velocity: Vec3::zeros() }],
            &[],
            0.0,
            &c,
            3.0,
            2.0,
        ));
        seeking_at(&mut a, c, Vec::new());
        let st = a.agent.arrival_move().expect("a placement");
        assert!(st.moved.is_empty() && (st.c != c || st.formation != FormationId(0)), "{st:?}");
        assert!((st.c - c).norm() <= ARRIVAL_REACH);
    }
}
