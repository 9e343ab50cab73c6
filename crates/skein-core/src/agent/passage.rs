//! Passing a bottleneck in an agreed order (issue 16, item 5): at a passage too narrow for two
//! vehicles side by side, the goal-seeking agents go one at a time; the others wait outside.
//!
//! Goal-seeking plans are individual: each agent plans against the others' plans with linear
//! corridors (Park & Kim), which keeps them apart but lets several press into one door at once,
//! where they hold each other back and fall back on deadlock detours.
//!
//! **Claims.** With its route, a goal-seeking agent finds the first stretch within
//! [`PASSAGE_REACH`] along it whose clearance on the route grid is below the half width that
//! two vehicles side by side need (the goal-seeking routes' `preferred_half_width`, r + margin):
//! its passage, from `entry` to `exit`, and its key, the route length to the entry (inside the
//! passage: the length still to the exit less the reach, negative and smaller deeper in). The
//! claim travels in the agent's proposal; the flood merges claims as a union by agent, so at the
//! commit every agent holds the same claims.
//!
//! **Order.** Two claims are on the same passage when the segments entry–exit come within
//! [`SAME_PASSAGE`] of each other (either direction: the order holds for opposite flows too).
//! The order is kept on a passage while a claim on it is *jammed*: its agent made no progress for
//! its deadlock window, or waits there; a flow that moves needs no order. Then an agent gives way
//! to every claim on its passage with a smaller (key, agent id), except one passing the same way
//! that is already inside (it goes away: this one follows it); the first has the right of way.
//! One that gives way waits on the line from the entry towards itself, at
//! 2·(2r + margin) from the entry plus (2r + margin) per claim ahead of it (it comes up to that
//! point along its route, or backs off to it from the mouth), and follows its route again as
//! soon as nobody is ahead (`passage_wait` when it starts waiting).
//!
//! **Progress.** At every commit with a complete view the claim with the smallest key of all on
//! a jammed passage has nobody ahead of it, so some agent always has the right of way, and the others of its
//! passage wait outside it: its way through is free of them. Its key falls as it goes in and,
//! once it is out, that passage has one claim fewer; a route to a fixed goal does not lead back
//! through a passage it has passed. So the claims on each passage run out, one at a time, as long
//! as the planner finds a plan through a passage that nobody else is in — not only detours.
//! Safety does not rest on the order: plans keep their regions and corridors whatever it says.
//!
//! Off by default (`planner.passage_order`): measured on 12 `doorway` cases (seed 2026), it
//! engaged in 5 and cost time in all 5 (for example 23.0 → 32.0 s with 16 agents) against the
//! local planners' own jostling and detours, which got every team through there too.

use crate::dynamics::{State, Vec3};
use crate::leader::LeaderPlanner;
use crate::message::PassageClaim;
use crate::planner::route::{distance_to, Route, RouteSettings};

use super::guide::{grid_for, plane_bounds};
use super::{Agent, AgentEvent, AgentOutput, Flight};

/// How far along its route an agent looks for its next passage, m.
pub const PASSAGE_REACH: f64 = 3.0;
/// Two passages closer than this are the same one, m.
pub const SAME_PASSAGE: f64 = 0.5;

impl<P: LeaderPlanner> Agent<P> {
    /// This agent's claim on the next passage along `route` from `p` (m) at altitude `z` (m), on
    /// the grid of `rs` (module docs); None when there is none within reach.
    pub(super) fn claim_on(&mut self, route: &Route, p: [f64; 2], z: f64, rs: &RouteSettings) -> Option<PassageClaim> {
        let rp = self.params.regions.as_ref()?;
        let (lo, hi) = plane_bounds(rp);
        let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, z, rs);
        let step = 0.5 * grid.cell();
        let samples = route.samples_ahead(p, PASSAGE_REACH, step);
        let narrow = |q: &[f64; 2]| grid.clearance_at(*q) < rs.preferred_half_width;
        let first = samples.iter().position(|(q, _)| narrow(q))?;
        let last = samples[first..].iter().position(|(q, _)| !narrow(q)).map_or(samples.len() - 1, |k| first + k);
        let to_entry = if first == 0 { last as f64 * step - PASSAGE_REACH - step } else { first as f64 * step };
        let f = |q: [f64; 2]| [q[0] as f32, q[1] as f32];
        Some(PassageClaim {
            agent: self.params.id,
            entry: f(samples[first].0),
            exit: f(samples[last].0),
            to_entry: to_entry as f32,
            jammed: false,
        })
    }

    /// At a commit with a complete view: whether this goal-seeking agent waits at its passage,
    /// and where, given everyone's `claims` (module docs).
    pub(super) fn right_of_way(&mut self, claims: &[PassageClaim], measured: &State, out: &mut AgentOutput) {
        let me = self.params.id;
        let Some(cs) = &self.cycle else { return };
        let gap = 2.0 * cs.p.radius + cs.p.margin;
        let fresh = cs.p.deadlock.for_agent(me.index());
        let order = cs.p.passage_order && cs.p.baseline == crate::cycle::Baseline::Framework;
        let Flight::GoalSeeking(sw) = &mut self.flight else { return };
        let mine = sw.passage.filter(|_| order);
        let ahead = mine.as_ref().map_or_else(Vec::new, |m| ahead_of(claims, m));
        let (Some(m), Some(first)) =
            (mine, ahead.iter().min_by(|a, b| a.to_entry.total_cmp(&b.to_entry).then(a.agent.cmp(&b.agent))))
        else {
            if sw.hold.take().is_some() {
                sw.monitor = fresh;
            }
            return;
        };
        let e = Vec3::new(f64::from(m.entry[0]), f64::from(m.entry[1]), sw.goal.z);
        let x = Vec3::new(f64::from(m.exit[0]), f64::from(m.exit[1]), sw.goal.z);
        let away = Vec3::new(measured.p.x - e.x, measured.p.y - e.y, 0.0);
        let dir = if away.norm() > 1e-6 {
            away / away.norm()
        } else if (e - x).norm() > 1e-6 {
            (e - x) / (e - x).norm()
        } else {
            Vec3::x()
        };
        let hold = e + dir * (2.0 * gap + (ahead.len() - 1) as f64 * gap);
        if sw.hold.is_none() {
            sw.monitor = fresh;
            out.events.push(AgentEvent::PassageWait { entry: [e.x, e.y], behind: first.agent.0 });
        }
        sw.hold = Some(hold);
    }
}

/// The claims `mine` gives way to (module docs): on its passage, while a claim there (its own
/// too) is jammed, with a smaller (key, agent id), except one that passes the same way and is
/// already inside (it goes away from `mine`: that one follows it).
fn ahead_of<'a>(claims: &'a [PassageClaim], mine: &PassageClaim) -> Vec<&'a PassageClaim> {
    let ordered = mine.jammed || claims.iter().any(|c| c.jammed && same_passage(c, mine));
    claims
        .iter()
        .filter(|c| ordered && c.agent != mine.agent && same_passage(c, mine))
        .filter(|c| c.to_entry >= 0.0 || !same_way(c, mine))
        .filter(|c| c.to_entry.total_cmp(&mine.to_entry).then(c.agent.cmp(&mine.agent)).is_lt())
        .collect()
}

/// Whether two claims are on the same passage (module docs).
fn same_passage(a: &PassageClaim, b: &PassageClaim) -> bool {
    let seg = |c: &PassageClaim| {
        [[f64::from(c.entry[0]), f64::from(c.entry[1])], [f64::from(c.exit[0]), f64::from(c.exit[1])]]
    };
    let (sa, sb) = (seg(a), seg(b));
    // Two segments that do not cross are nearest at an end of one of them.
    let d = sa
        .iter()
        .map(|q| distance_to(&sb, *q))
        .chain(sb.iter().map(|q| distance_to(&sa, *q)))
        .fold(f64::INFINITY, f64::min);
    d < SAME_PASSAGE || crosses(sa, sb)
}

/// Whether two claims pass their passage the same way.
fn same_way(a: &PassageClaim, b: &PassageClaim) -> bool {
    let d = |c: &PassageClaim| [f64::from(c.exit[0] - c.entry[0]), f64::from(c.exit[1] - c.entry[1])];
    let (da, db) = (d(a), d(b));
    da[0] * db[0] + da[1] * db[1] > 0.0
}

/// Whether two segments cross.
fn crosses(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> bool {
    let side = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
    let (d1, d2) = (side(a[0], a[1], b[0]), side(a[0], a[1], b[1]));
    let (d3, d4) = (side(b[0], b[1], a[0]), side(b[0], b[1], a[1]));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::AgentId;

    /// A claim of agent `a` on the passage from x = `from` to x = `to` along y = 3.
    fn claim(a: u32, from: f32, to: f32, to_entry: f32, jammed: bool) -> PassageClaim {
        PassageClaim { agent: AgentId(a), entry: [from, 3.0], exit: [to, 3.0], to_entry, jammed }
    }

    fn waits_for(claims: &[PassageClaim], a: u32) -> Vec<u32> {
        let mine = claims.iter().find(|c| c.agent.0 == a).unwrap();
        ahead_of(claims, mine).iter().map(|c| c.agent.0).collect()
    }

    #[test]
    fn the_nearest_goes_first_and_the_others_wait_while_the_passage_is_jammed() {
        let claims = [claim(1, 5.0, 5.4, 1.2, true), claim(2, 5.0, 5.4, 0.4, false), claim(3, 5.0, 5.4, 0.8, false)];
        assert!(waits_for(&claims, 2).is_empty(), "the nearest has the right of way");
        assert_eq!(waits_for(&claims, 3), vec![2]);
        assert_eq!(waits_for(&claims, 1), vec![2, 3]);
        // Nobody jammed: no order, everyone flies its route.
        let free = claims.map(|c| PassageClaim { jammed: false, ..c });
        assert!((1..=3).all(|a| waits_for(&free, a).is_empty()));
    }

    #[test]
    fn one_inside_is_followed_the_same_way_and_waited_for_the_other_way() {
        // Agent 2 is inside (negative key), passing towards +x.
        let inside = claim(2, 5.1, 5.4, -2.0, true);
        assert!(waits_for(&[inside, claim(1, 5.0, 5.4, 0.5, false)], 1).is_empty(), "follows it");
        assert_eq!(waits_for(&[inside, claim(3, 5.4, 5.0, 0.5, false)], 3), vec![2], "the other way: waits");
    }

    #[test]
    fn ties_go_to_the_lower_id_and_other_passages_do_not_count() {
        let claims = [claim(4, 5.0, 5.4, 0.5, true), claim(2, 5.0, 5.4, 0.5, true), claim(3, 9.0, 9.4, 0.1, true)];
        assert_eq!(waits_for(&claims, 4), vec![2]);
        assert!(waits_for(&claims, 2).is_empty());
        assert!(waits_for(&claims, 3).is_empty(), "a passage 3.6 m away is another one");
        // Crossing segments are one passage whatever their ends.
        let a = PassageClaim { entry: [5.0, 2.0], exit: [5.0, 4.0], ..claim(5, 0.0, 0.0, 0.2, true) };
        let b = PassageClaim { entry: [4.0, 3.0], exit: [6.0, 3.0], ..claim(6, 0.0, 0.0, 0.3, false) };
        assert!(same_passage(&a, &b));
    }
}
