//! Giving way to a jammed agent (issue 16, item 5): a rule that resolves a deadlock of agents
//! that fly their own plans (switching or goal seeking) by order, not only by detours.
//!
//! The corridors of the switching planner (Park & Kim) keep the agents apart, but they can hold
//! one still against another: in a team of 32 among pillars, one agent whose goal lies behind
//! a row of agents already at theirs presses against one of them, 0.22 m apart and 1 m from its
//! goal, and its detours (a subgoal turned aside for a while) bring it back to the same place
//! for 45 s. The one in its way has arrived and has no reason to move.
//!
//! **Notes.** An agent is *jammed* when its deadlock monitor has seen no progress for its window
//! after a detour that brought none either (the next detour is due: detours were tried and did
//! not help) while it is farther than the target radius from its goal, neither waiting at a
//! passage nor giving way itself. A jam that a detour dissolves is left to the detours: a
//! first version that took every stall for a jam made the teams of the `large` batch give way
//! where they would have jostled through (27.3 → 34.3 s and 28.5 → 41.8 s on its cases 0 and
//! 1). A jammed agent, and one that holds the right of way, puts a [`JamNote`] in its
//! proposal: its *way*, the straight segment from where it is to what it aims at (its route's
//! guide point or its goal), at most [`WAY_AHEAD`] long, and its key, the distance still to go
//! plus [`WAY_PENALTY`] per right of way it held without getting through. The flood merges the
//! notes as a union by agent, so at a commit with a complete view every agent holds the same.
//!
//! **Holders.** In the order (holds first, then key, then agent id), a note's agent gets the
//! right of way unless its way comes within the tube width w = 2r + margin + [`WAY_SLACK`] of
//! the way of one picked before it ([`holders`]): jams far apart are resolved at once, two
//! in one place one after the other. A holder keeps the right of way until it is in T_i, or
//! until it has not come 1 cm closer for [`WAY_PATIENCE`] deadlock windows (then it gives it
//! up, and its key grows by the penalty, so that the others go first).
//!
//! **Giving way.** Every other switching or goal-seeking agent that is within w of a holder's
//! way, arrived or not, moves out of it: to the point beside the way (horizontally, on its own
//! side, or on the other where a known obstacle stands) at w + [`WAY_SLACK`] from it, and waits
//! there until the holder is past it by w along the way, has arrived or has given up — or for
//! at most [`WAY_PATIENCE`] windows (`give_way` when it starts).
//!
//! **Progress.** At every commit with a complete view the first holder has no other agent in
//! its way that does not move out of it, so as long as the planner finds a plan along a way
//! that nobody else is in (the assumption of the passage rule too, agent/passage.rs), it
//! comes closer, keeps the right of way and arrives; an agent gets the right of way again only
//! after the others with smaller keys (the penalty), so every jammed agent gets its turn — not
//! only detours. Safety does not rest on the rule: the plans keep their regions and corridors
//! whatever it says, and an incomplete view only leaves the rule as it was.

use crate::dynamics::{State, Vec3};
use crate::graph::AgentId;
use crate::leader::LeaderPlanner;
use crate::message::JamNote;

use super::guide::{grid_for, plane_bounds};
use super::{Agent, AgentEvent, AgentOutput};

/// The longest way, m: what a holder needs free over the next seconds, not its whole route.
pub const WAY_AHEAD: f64 = 2.0;
/// Added to the key of an agent per right of way it held without getting through, m.
pub const WAY_PENALTY: f64 = 100.0;
/// Room beyond 2r + margin for the tube of a way and for the point beside it, m.
pub const WAY_SLACK: f64 = 0.1;
/// How long, in deadlock windows, a holder may make no progress, and the longest wait of an
/// agent that gives way.
pub const WAY_PATIENCE: f64 = 3.0;

/// The give-way state of an agent in a switch (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Way {
    /// It holds the right of way.
    pub holds: bool,
    /// While it holds: the least distance still to go, m, and when it was reached, s.
    pub best: f64,
    /// See `best`.
    pub since: f64,
    /// Rights of way it held without getting through.
    pub tries: u16,
    /// Where it waits beside a holder's way, if it gives way.
    pub give: Option<GiveWay>,
}

impl Default for Way {
    fn default() -> Self {
        Self { holds: false, best: f64::INFINITY, since: 0.0, tries: 0, give: None }
    }
}

/// An agent giving way (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiveWay {
    /// The holder it gives way to.
    pub to: AgentId,
    /// Where it waits, m.
    pub point: Vec3,
    /// Its place on the holder's way, m, and the way's direction (unit): the holder is past it
    /// once it is w beyond along the direction.
    pub past: Vec3,
    /// See `past`.
    pub dir: Vec3,
    /// It waits no longer than this, s.
    pub until: f64,
}

/// The tube width of a way for vehicles of radius `radius` with `margin` between them, m.
pub fn way_width(radius: f64, margin: f64) -> f64 {
    2.0 * radius + margin + WAY_SLACK
}

fn v3(p: [f32; 3]) -> Vec3 {
    Vec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

fn f3(p: Vec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// The closest point of the segment a–b to q, and its parameter along it, m.
fn closest_on(a: Vec3, b: Vec3, q: Vec3) -> (Vec3, f64) {
    let d = b - a;
    let len = d.norm();
    if len < 1e-9 {
        return (a, 0.0);
    }
    let s = ((q - a).dot(&d) / len).clamp(0.0, len);
    (a + d * (s / len), s)
}

/// The distance between the segments a–b and c–d, m. The squared distance is a convex
/// quadratic on the unit square of the two parameters: its least value is at the interior
/// critical point, when that lies inside, or on an edge, where it is a point-to-segment one.
pub fn segment_gap(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f64 {
    let on_edges = [
        (closest_on(c, d, a).0 - a).norm(),
        (closest_on(c, d, b).0 - b).norm(),
        (closest_on(a, b, c).0 - c).norm(),
        (closest_on(a, b, d).0 - d).norm(),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min);
    let (u, v, r) = (b - a, d - c, a - c);
    let (uu, uv, vv, ur, vr) = (u.dot(&u), u.dot(&v), v.dot(&v), u.dot(&r), v.dot(&r));
    let det = uu * vv - uv * uv;
    if det > 1e-12 {
        let s = (uv * vr - vv * ur) / det;
        let t = (uu * vr - uv * ur) / det;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
            return on_edges.min(((a + u * s) - (c + v * t)).norm());
        }
    }
    on_edges
}

/// The holders of the right of way among `notes` for the tube width `w` (m): in the order
/// (holds first, key, agent id), each whose way keeps w from the ways picked before it.
pub fn holders(notes: &[JamNote], w: f64) -> Vec<JamNote> {
    let mut order: Vec<&JamNote> = notes.iter().collect();
    order.sort_by(|a, b| (!a.holds).cmp(&!b.holds).then(a.key.total_cmp(&b.key)).then(a.agent.cmp(&b.agent)));
    let mut picked: Vec<JamNote> = Vec::new();
    for n in order {
        let clear = picked.iter().all(|h| segment_gap(v3(n.from), v3(n.to), v3(h.from), v3(h.to)) >= w);
        if clear {
            picked.push(*n);
        }
    }
    picked
}

impl<P: LeaderPlanner> Agent<P> {
    /// This agent's note for the proposal of the commit at `t` (s), when it is jammed or holds
    /// the right of way (module docs).
    pub(super) fn jam_note(&self, t: f64, measured: &State) -> Option<JamNote> {
        let cs = self.cycle.as_ref().filter(|cs| cs.p.gives_way())?;
        let sw = self.flight.switch()?;
        if cs.p.target_set.contains(measured, &sw.goal) {
            return None;
        }
        // As the monitor's detour: within the target radius an agent only settles.
        let near = (sw.goal - measured.p).norm() <= cs.p.target_set.radius;
        let jammed = !near && sw.hold.is_none() && sw.way.give.is_none() && sw.monitor.stalled_again(t);
        if !(jammed || sw.way.holds) {
            return None;
        }
        let aim = sw.guide.map_or(sw.goal, |g| g.point);
        let remaining = sw.guide.map_or((sw.goal - measured.p).norm(), |g| g.remaining);
        let d = aim - measured.p;
        let to = if d.norm() > WAY_AHEAD { measured.p + d * (WAY_AHEAD / d.norm()) } else { aim };
        Some(JamNote {
            agent: self.params.id,
            from: f3(measured.p),
            to: f3(to),
            key: (remaining + WAY_PENALTY * f64::from(sw.way.tries)) as f32,
            holds: sw.way.holds,
        })
    }

    /// At a commit at `t` (s) with a complete view: whether this agent holds the right of way
    /// or gives way, and where, given everyone's `notes` (module docs).
    pub(super) fn give_way(&mut self, notes: &[JamNote], t: f64, measured: &State, out: &mut AgentOutput) {
        let me = self.params.id;
        let Some(cs) = self.cycle.as_ref().filter(|cs| cs.p.gives_way()) else {
            return;
        };
        let (w, patience) = (way_width(cs.p.radius, cs.p.margin), WAY_PATIENCE * cs.p.deadlock.window);
        let (fresh, target, route) = (cs.p.deadlock.for_agent(me.index()), cs.p.target_set, cs.p.route);
        let picked = holders(notes, w);
        // The side of a way to wait on: the one the agent is on, unless a known obstacle stands
        // there (then the other, if that is clear).
        let mut beside = {
            let bounds = self.params.regions.as_ref().map(plane_bounds);
            let (grids, map) = (&mut self.workspace.route_grids, &self.map);
            move |p: Vec3, n: Vec3, z: f64| -> Vec3 {
                let (a, b) = (p + n * (w + WAY_SLACK), p - n * (w + WAY_SLACK));
                let (Some((lo, hi)), Some(rs)) = (bounds, route.as_ref()) else { return a };
                let grid = grid_for(grids, map, lo, hi, z, rs);
                let free = |q: Vec3| grid.clearance_at([q.x, q.y]);
                if free(a) > 0.0 || free(b) <= free(a) {
                    a
                } else {
                    b
                }
            }
        };
        let Some(sw) = self.flight.switch_mut() else { return };
        let remaining = sw.guide.map_or((sw.goal - measured.p).norm(), |g| g.remaining);
        // Holding: kept while it comes closer, given up after its patience.
        let mine = picked.iter().any(|h| h.agent == me);
        if mine && !sw.way.holds {
            (sw.way.holds, sw.way.best, sw.way.since) = (true, remaining, t);
            sw.way.give = None;
            // It goes straight for its aim now: no detour is due.
            sw.monitor = fresh;
            out.events.push(AgentEvent::RightOfWay { to: [sw.goal.x, sw.goal.y, sw.goal.z] });
        } else if !mine {
            sw.way.holds = false;
        }
        if sw.way.holds {
            if remaining < sw.way.best - 0.01 {
                (sw.way.best, sw.way.since) = (remaining, t);
            }
            if target.contains(measured, &sw.goal) {
                sw.way.holds = false;
            } else if t - sw.way.since > patience {
                sw.way.holds = false;
                sw.way.tries = sw.way.tries.saturating_add(1);
            }
            return;
        }
        // Giving way: until the holder is past, has arrived or gave up, or the wait is over.
        if let Some(g) = sw.way.give {
            let passed = picked.iter().find(|h| h.agent == g.to).is_none_or(|h| (v3(h.from) - g.past).dot(&g.dir) > w);
            if passed || t > g.until {
                sw.way.give = None;
                sw.monitor = fresh;
            }
            return;
        }
        let Some((h, at, dir)) = picked.iter().find_map(|h| {
            let (a, b) = (v3(h.from), v3(h.to));
            let (at, _) = closest_on(a, b, measured.p);
            let d = b - a;
            let dir = if d.norm() > 1e-9 { d / d.norm() } else { Vec3::x() };
            ((measured.p - at).norm() < w).then_some((h.agent, at, dir))
        }) else {
            return;
        };
        let off = Vec3::new(measured.p.x - at.x, measured.p.y - at.y, 0.0);
        let left = Vec3::new(-dir.y, dir.x, 0.0);
        let n = if off.norm() > 1e-6 {
            off / off.norm()
        } else if left.norm() > 1e-6 {
            left / left.norm()
        } else {
            Vec3::y()
        };
        let z = sw.goal.z;
        let point = beside(Vec3::new(at.x, at.y, z), n, z);
        sw.way.give = Some(GiveWay { to: h, point, past: at, dir, until: t + patience });
        sw.monitor = fresh;
        out.events.push(AgentEvent::GiveWay { to: h.0, point: [point.x, point.y, point.z] });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn note(agent: u32, from: [f32; 3], to: [f32; 3], key: f32, holds: bool) -> JamNote {
        JamNote { agent: AgentId(agent), from, to, key, holds }
    }

    #[test]
    fn segment_gap_is_the_least_distance_of_sampled_points() {
        let mut seed = 7u64;
        let mut r = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for _ in 0..300 {
            let (a, b, c, d) = (
                Vec3::new(r(), r(), r()),
                Vec3::new(r(), r(), r()),
                Vec3::new(r(), r(), r()),
                Vec3::new(r(), r(), r()),
            );
            let gap = segment_gap(a, b, c, d);
            let sampled = (0..=200)
                .flat_map(|i| (0..=200).map(move |j| (i, j)))
                .map(|(i, j)| ((a + (b - a) * (i as f64 / 200.0)) - (c + (d - c) * (j as f64 / 200.0))).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(gap <= sampled + 1e-9, "{gap} > sampled {sampled}");
            assert!(sampled - gap < 0.05, "{gap} far below sampled {sampled}");
        }
    }

    #[test]
    fn a_holder_keeps_the_right_of_way_over_a_smaller_key_and_far_jams_are_resolved_at_once() {
        let w = 0.4;
        let notes = [
            note(1, [0.0, 0.0, 1.0], [2.0, 0.0, 1.0], 5.0, true),
            note(2, [2.0, 0.2, 1.0], [0.0, 0.2, 1.0], 1.0, false),
            note(3, [10.0, 0.0, 1.0], [12.0, 0.0, 1.0], 9.0, false),
        ];
        let h: Vec<u32> = holders(&notes, w).iter().map(|n| n.agent.0).collect();
        assert_eq!(h, vec![1, 3], "agent 2's way runs along agent 1's: it waits its turn");
        let notes = [notes[1], notes[2]];
        let h: Vec<u32> = holders(&notes, w).iter().map(|n| n.agent.0).collect();
        assert_eq!(h, vec![2, 3], "without a holder the smaller key goes first");
    }

    #[test]
    fn the_order_does_not_depend_on_the_order_notes_are_listed_in() {
        let notes = [
            note(4, [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], 2.0, false),
            note(2, [0.5, 0.1, 1.0], [1.5, 0.1, 1.0], 2.0, false),
            note(9, [0.0, 0.3, 1.0], [1.0, 0.3, 1.0], 1.5, false),
        ];
        let mut rev = notes;
        rev.reverse();
        assert_eq!(holders(&notes, 0.4), holders(&rev, 0.4));
        assert_eq!(holders(&notes, 0.4)[0].agent, AgentId(9));
        assert_eq!(holders(&notes, 0.4).len(), 1);
    }
}
