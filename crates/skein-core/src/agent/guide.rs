//! Routes on the known map ([`super::KnownMap`], [`crate::planner::route`]): where the leader's
//! plan and a goal-seeking agent's own plans aim, instead of straight at the target (the paper's
//! local MPC towards the target, which presses against walls and flies into U-shaped traps).
//!
//! **The leader's route** (formation flight): each agent plans a route for the reference point
//! c from the plan's start x₀(t_k + Δt1) to the target, preferring passages the highest-priority
//! template fits (its smallest half width, [`lead_half_width`], at [`LEAD_NARROW_PENALTY`]); its
//! leader MPC aims at the route's next corner (the target itself while the route is straight, so a free flight is the
//! paper's). The route travels in the proposal with the plan ([`crate::message::Proposal`]), so
//! the agreed plan comes with the route it follows. The route is kept while the map, the target
//! and the leader's place on it hold; it is replanned when one changes.
//!
//! **A goal-seeking agent's route**: its own, from its measured position to its goal, preferring
//! room for two vehicles; its plans and its own region aim `ahead` metres along it ([`Guide`]).
//! Goal-seeking plans are individual, so no agreement is needed.
//!
//! Safety never rests on a route: plans stay in the obstacle-free regions and keep their
//! corridors; a route only chooses where they aim. The grids are rebuilt only when an obstacle
//! was dropped from the map; otherwise new and grown obstacles are added in place.

use crate::cycle::{by_priority, Baseline};
use crate::dynamics::{State, Vec3};
use crate::formation::FormationTemplate;
use crate::leader::LeaderPlanner;
use crate::message::{Stage, StageKind, ROUTE_POINTS};
use crate::planner::route::{Footprint, Route, RouteGrid, RouteOutcome, RouteSettings};
use crate::region::sensing::SensorView;

use super::workspace::GridCache;
use super::{Agent, AgentEvent, AgentOutput, Flight, Guide};

/// The leader's route as last planned: what it was planned for.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderRoute {
    /// The map version, the target (m) and the route.
    version: u64,
    target: Vec3,
    route: Route,
}

/// The horizontal box (min, max corners, m) that stands for a vehicle known to fly no plan
/// (`Agent::stopped_footprints`), before the routes' inflation.
type StopBox = ([f64; 2], [f64; 2]);
/// A leader on its route farther than this from it gets a new one, m.
const OFF_ROUTE: f64 = 0.5;
/// The passages looked at lie within the leader plan's reach (Δt3 · v0_max) and this much more
/// of the route ahead, m (room for the formation's own length).
const LOOK_AHEAD_EXTRA: f64 = 0.5;
/// Room a stage's slots keep from known obstacles and the bounds beyond the route's inflation,
/// m: a vehicle passes beside them, and the formation does not stand in a door's mouth.
pub const STAGE_ROOM: f64 = 0.3;
/// How far along the leader's route a stage past a bottleneck is looked for, m.
pub const STAGE_REACH: f64 = 8.0;
/// The leader aims past a corner once it is this close to it, m.
const PASS_CORNER: f64 = 0.3;
/// The leader's route pays this much extra per metre where the preferred formation does not fit:
/// it takes a detour around a passage only when the detour is shorter than twice the narrow
/// stretch — so a short door or the paper's corridor (which a lower-priority template passes)
/// is kept, and a long narrow way is avoided when a wide one is near.
pub const LEAD_NARROW_PENALTY: f64 = 1.0;

/// The smallest half width of a template in the horizontal plane (over headings every 7.5°):
/// the room beyond the vehicles' own that a passage needs for it, m.
pub fn lead_half_width(t: &FormationTemplate) -> f64 {
    (0..24)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / 24.0;
            let n = [a.cos(), a.sin()];
            let (lo, hi) = t.offsets.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), o| {
                let s = o.x * n[0] + o.y * n[1];
                (lo.min(s), hi.max(s))
            });
            if lo.is_finite() {
                0.5 * (hi - lo)
            } else {
                0.0
            }
        })
        .fold(f64::INFINITY, f64::min)
}

impl<P: LeaderPlanner> Agent<P> {
    /// Puts what `view` shows on the known map (reporting what its bound dropped), then
    /// replans the route of a goal-seeking agent from `measured` and updates its guide point.
    pub(super) fn see_and_route(&mut self, view: Option<&SensorView>, measured: &State, out: &mut AgentOutput) {
        if let Some(v) = view {
            let dropped = self.map.observe(v);
            if dropped > 0 {
                out.events.push(AgentEvent::MapTrimmed { dropped });
            }
        }
        let Some(rs) = self.cycle.as_ref().and_then(|cs| cs.p.route) else { return };
        let Flight::GoalSeeking(sw) = &self.flight else { return };
        let (goal, before, planned) = (sw.goal, sw.guide.is_some(), sw.plan.is_some());
        let p = [measured.p.x, measured.p.y];
        let stopped = self.stopped_footprints(goal.z);
        let found = self.route_on_map(p, goal, &rs, &stopped, Some(rs.ahead));
        let (outcome, sight) = match found {
            Some((o, g)) => (Some(o), g),
            None => (None, None),
        };
        let ordered = self.cycle.as_ref().is_some_and(|cs| cs.p.passage_order && cs.p.baseline == Baseline::Framework);
        let claim = match &outcome {
            Some(RouteOutcome::Found(route)) if ordered => self.claim_on(route, p, goal.z, &rs),
            _ => None,
        };
        let Flight::GoalSeeking(sw) = &mut self.flight else { return };
        sw.passage = claim;
        match outcome {
            Some(RouteOutcome::Found(route)) => {
                let g = sight.unwrap_or_else(|| route.lookahead(p, rs.ahead));
                sw.guide = Some(Guide { point: Vec3::new(g[0], g[1], goal.z), remaining: route.length });
            }
            Some(other) => {
                // Straight at the goal, as without a route; said once per loss of the route.
                sw.guide = None;
                if before || !planned {
                    out.events.push(AgentEvent::RouteNotFound {
                        goal: [goal.x, goal.y, goal.z],
                        reason: match other {
                            RouteOutcome::StartBlocked => "the agent is within the clearance of a known obstacle",
                            RouteOutcome::GoalBlocked => "the goal is within the clearance of a known obstacle",
                            _ => "no way to the goal on the known map",
                        }
                        .into(),
                    });
                }
            }
            None => sw.guide = None,
        }
    }

    /// Where the leader plan from `from` (m) aims on its way to `target` (m), the route, and
    /// the templates that fit its passages ahead (module docs): the route's next corner, or
    /// `target` itself when the route is straight, unknown, or routes are off (then every
    /// template counts as fitting ahead).
    pub(super) fn leader_aim(&mut self, from: Vec3, target: Vec3) -> (Vec3, Vec<Vec3>, u32) {
        let Some(cs) = &self.cycle else { return (target, Vec::new(), u32::MAX) };
        let Some(rs) = cs.p.route else { return (target, Vec::new(), u32::MAX) };
        let reach = cs.p.leader_mpc.horizon * self.params.leader_limits.v_max + LOOK_AHEAD_EXTRA;
        let version = self.map.version();
        let p = [from.x, from.y];
        let keep = cs
            .leader_route
            .as_ref()
            .is_some_and(|lr| lr.version == version && lr.target == target && lr.route.distance(p) <= OFF_ROUTE);
        if !keep {
            let lead =
                RouteSettings { preferred_half_width: self.lead_width(), narrow_penalty: LEAD_NARROW_PENALTY, ..rs };
            let planned = match self.route_on_map(p, target, &lead, &[], None).map(|(o, _)| o) {
                Some(RouteOutcome::Found(route)) => Some(LeaderRoute { version, target, route }),
                _ => None,
            };
            if let Some(cs) = &mut self.cycle {
                cs.leader_route = planned;
            }
        }
        let ahead = self.fits_ahead(p, target.z, &rs, reach);
        let Some(lr) = self.cycle.as_ref().and_then(|cs| cs.leader_route.as_ref()) else {
            return (target, Vec::new(), ahead);
        };
        let at_z = |q: [f64; 2]| Vec3::new(q[0], q[1], target.z);
        let corners = &lr.route.points[..lr.route.points.len().saturating_sub(1)];
        let route: Vec<Vec3> = corners.iter().take(ROUTE_POINTS - 1).map(|q| at_z(*q)).chain([target]).collect();
        if lr.route.points.len() <= 2 {
            return (target, route, ahead);
        }
        let corner = lr.route.next_corner(p, PASS_CORNER);
        let last = lr.route.points[lr.route.points.len() - 1];
        (if corner == last { target } else { at_z(corner) }, route, ahead)
    }

    /// Where the team re-forms after the bottleneck ahead (issue 16, item 5), for the proposal:
    /// for the templates in priority order, on the leader's route within [`STAGE_REACH`] of
    /// `from` (m), past the first stretch that the template does not fit across, the first
    /// route point at least the template's radius beyond it where every slot is [`STAGE_ROOM`]
    /// beyond the route's inflation from the known obstacles and the bounds, with every slot (and its clearance) inside the agent's
    /// last view — so no obstacle the map does not hold can be there. None without such a
    /// bottleneck, without a route, for a
    /// baseline, or when the point is within 1 m of `target` (m): then goal seeking leads to the
    /// target, as in the paper.
    pub(super) fn stage_after_passage(&mut self, from: Vec3, target: Vec3) -> Option<Stage> {
        let route = self.cycle.as_ref()?.leader_route.as_ref()?.route.clone();
        self.stage_on(&route, [from.x, from.y], target)
    }

    /// A goal-seeking agent's stage for the proposal, while goal seeking still leads to the
    /// target (a stage is agreed once): on its own route for the leader from where the leader
    /// was when goal seeking started (the same point for every agent) to the target, on its
    /// current map — so the first bottleneck is the one the team was stopped by, and walls
    /// seen since are on the route.
    /// A goal-seeking agent whose placement has a blocked goal proposes a new one first
    /// (agent/arrival.rs).
    pub(super) fn seek_stage(&mut self) -> Option<Stage> {
        if let Some(moved) = self.arrival_move() {
            return Some(moved);
        }
        let cs = self.cycle.as_ref().filter(|cs| cs.p.reform_after_bottleneck)?;
        let rs = cs.p.route?;
        let from = cs.seek_from?;
        let Flight::GoalSeeking(sw) = &self.flight else { return None };
        // The goal-seeking phase's target (the leader copy, placed on it, already heads for the
        // next one).
        let target = sw.c;
        if cs.staged {
            return None;
        }
        let version = self.map.version();
        if cs.seek_plan.as_ref().is_none_or(|(v, _)| *v != version) {
            let lead =
                RouteSettings { preferred_half_width: self.lead_width(), narrow_penalty: LEAD_NARROW_PENALTY, ..rs };
            let planned = match self.route_on_map([from.x, from.y], target, &lead, &[], None).map(|(o, _)| o) {
                Some(RouteOutcome::Found(route)) => Some((version, route)),
                _ => None,
            };
            if let Some(cs) = &mut self.cycle {
                cs.seek_plan = planned;
            }
        }
        let route = self.cycle.as_ref()?.seek_plan.as_ref()?.1.clone();
        self.stage_on(&route, [from.x, from.y], target)
    }

    /// The smallest half width of the highest-priority template, m.
    fn lead_width(&self) -> f64 {
        self.params
            .formations
            .iter()
            .max_by(|a, b| a.priority.cmp(&b.priority).then(b.name.cmp(&a.name)))
            .map_or(0.0, lead_half_width)
    }

    /// [`Self::stage_after_passage`] on `route` from `from` (m).
    fn stage_on(&mut self, route: &Route, from: [f64; 2], target: Vec3) -> Option<Stage> {
        let cs = self.cycle.as_ref()?;
        if cs.p.baseline != Baseline::Framework || !cs.p.reform_after_bottleneck {
            return None;
        }
        let rs = cs.p.route?;
        let rp = self.params.regions.as_ref()?;
        let (lo, hi) = plane_bounds(rp);
        let formations = &self.params.formations;
        let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, target.z, &rs);
        let step = 0.5 * grid.cell();
        let samples = route.samples_ahead(from, STAGE_REACH, step);
        let fits = |t: &FormationTemplate, (q, d): &([f64; 2], [f64; 2])| grid.clearance_at(*q) >= half_across(t, d);
        for f in by_priority(formations) {
            let t = &formations[f.0 as usize];
            // The first stretch of the route that this template does not fit across.
            let Some(first) = samples.iter().position(|s| !fits(t, s)) else { continue };
            let Some(end) = samples[first..].iter().position(|s| fits(t, s)).map(|k| first + k) else { continue };
            let radius = t.offsets.iter().map(|o| o.x.hypot(o.y)).fold(0.0, f64::max);
            let skip = (radius / step).ceil() as usize;
            let map = &self.map;
            let room = rs.inflate + STAGE_ROOM;
            let in_bounds = |q: &Vec3| (q.x - lo[0]).min(hi[0] - q.x).min(q.y - lo[1]).min(hi[1] - q.y) >= room;
            // Clear on the grid (a quick test), then every slot clear of the known obstacles by
            // the exact distance, and seen: no obstacle there that the map does not hold.
            let found = samples.iter().skip(end + skip).map(|s| Vec3::new(s.0[0], s.0[1], target.z)).find(|c| {
                grid.clearance_at([c.x, c.y]) >= radius + grid.cell()
                    && t.offsets.iter().all(|o| {
                        let q = c + o;
                        in_bounds(&q) && map.distance(&q, rs.inflate) >= room && map.seen(&q, room)
                    })
            });
            if let Some(c) = found {
                return ((c - target).norm() >= 1.0).then_some(Stage {
                    formation: f,
                    c,
                    kind: StageKind::Passage,
                    moved: Vec::new(),
                });
            }
        }
        None
    }

    /// The templates that fit every passage on the leader's route within `reach` metres of
    /// `p` (m): at route points every half cell, the template's half width across the route's
    /// heading there is within the point's clearance on the route's grid (obstacles grown by
    /// r + clearance + margin + 5 cm). Bit per template; all set without a route. A hint for
    /// the choice only: whether a template fits is still decided in the common region.
    fn fits_ahead(&mut self, p: [f64; 2], z: f64, rs: &RouteSettings, reach: f64) -> u32 {
        let Some(route) = self.cycle.as_ref().and_then(|cs| cs.leader_route.as_ref()).map(|lr| lr.route.clone()) else {
            return u32::MAX;
        };
        let Some(rp) = self.params.regions.as_ref() else { return u32::MAX };
        let (lo, hi) = plane_bounds(rp);
        let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, z, rs);
        let samples = route.samples_ahead(p, reach, 0.5 * grid.cell());
        let mut mask = 0u32;
        for (f, t) in self.params.formations.iter().enumerate().take(32) {
            let fits = samples.iter().all(|(q, d)| grid.clearance_at(*q) >= half_across(t, d));
            if fits {
                mask |= 1 << f;
            }
        }
        mask
    }

    /// A route from `p` (m, horizontal) to `goal` (m) on the known map at the goal's altitude:
    /// with the obstacles grown as `rs` says, and where that leaves no way (a door only one
    /// vehicle fits) grown only as the regions grow them, on cells of half the size. With
    /// `stopped` (the boxes of vehicles that fly no plan, [`Self::stopped_footprints`], grown
    /// like the map's obstacles) the route goes around them too, and takes the map's route only
    /// when there is no way around: a way past a stopped vehicle that the grown box closes is
    /// one no region can hold (the regions keep out of the same box), however much longer the
    /// way around is (the crash sweep, agent 4 down at 8 s in the paper's corridor: the agent
    /// behind it took the way beside it, 0.13 m wide, and stood there to the end). None without
    /// regions (no bounds, no sensor: no map). With `ahead` (m), also the guide point on the
    /// route found, checked on the grid it was planned on ([`Route::lookahead_in_sight`]).
    fn route_on_map(
        &mut self,
        p: [f64; 2],
        goal: Vec3,
        rs: &RouteSettings,
        stopped: &[StopBox],
        ahead: Option<f64>,
    ) -> Option<(RouteOutcome, Option<[f64; 2]>)> {
        if !stopped.is_empty() {
            let around = self.route_with(p, goal, rs, stopped, ahead)?;
            if matches!(around.0, RouteOutcome::Found(_)) {
                return Some(around);
            }
        }
        self.route_with(p, goal, rs, &[], ahead)
    }

    /// [`Self::route_on_map`] on the map with `extra` boxes added, grown by each grid's
    /// inflation (on a copy of the cached grid: a stopped vehicle moves on when it restarts,
    /// the map's obstacles do not).
    fn route_with(
        &mut self,
        p: [f64; 2],
        goal: Vec3,
        rs: &RouteSettings,
        extra: &[StopBox],
        ahead: Option<f64>,
    ) -> Option<(RouteOutcome, Option<[f64; 2]>)> {
        let rp = self.params.regions.as_ref()?;
        let (lo, hi) = plane_bounds(rp);
        let fallback = RouteSettings { inflate: rp.spec.inflate.min(rs.inflate), cell: rs.cell / 2.0, ..*rs };
        let mut outcome = RouteOutcome::Unreachable;
        let mut sight = None;
        let guide = |grid: &RouteGrid, o: &RouteOutcome| match (o, ahead) {
            (RouteOutcome::Found(r), Some(a)) => {
                Some(r.lookahead_in_sight(p, a, 0.5 * grid.cell(), |x, y| grid.sees(x, y)))
            }
            _ => None,
        };
        for (k, s) in [*rs, fallback].iter().enumerate() {
            if k == 1 && s.inflate >= rs.inflate {
                break;
            }
            let grid = grid_for(&mut self.workspace.route_grids, &self.map, lo, hi, goal.z, s);
            if extra.is_empty() {
                outcome = grid.plan(p, [goal.x, goal.y], s);
                sight = guide(grid, &outcome);
            } else {
                // Grown here: the grid takes added footprints as they are (the map's come grown).
                let grown: Vec<Footprint> =
                    extra.iter().map(|(lo, hi)| Footprint::around_box(*lo, *hi, s.inflate)).collect();
                let mut g = grid.clone();
                g.add(&grown);
                outcome = g.plan(p, [goal.x, goal.y], s);
                sight = guide(&g, &outcome);
            }
            if matches!(outcome, RouteOutcome::Found(_)) {
                break;
            }
        }
        Some((outcome, sight))
    }

    /// The boxes of the vehicles this agent knows to fly no plan (their stops, relayed by
    /// whoever found them down, or a hovering agent's: [`super::KnownPath::stop`]) near the
    /// altitude `z` (m): the boxes the regions keep out of ([`super::liveness::stop_box`]: the
    /// way each brakes, grown by its radius and a margin), horizontal.
    fn stopped_footprints(&self, z: f64) -> Vec<StopBox> {
        let r = self.params.regions.as_ref().map_or(0.0, |rp| rp.vehicle_radius);
        self.known_stop_boxes()
            .into_iter()
            .filter(|(_, lo, hi)| lo.z <= z + r && hi.z >= z - r)
            .map(|(_, lo, hi)| ([lo.x, lo.y], [hi.x, hi.y]))
            .collect()
    }

    /// Per vehicle this agent knows to fly no plan (index and box, m): the box the regions keep
    /// out of around its stop ([`super::liveness::stop_box`]), from the stops in the path book
    /// (relayed by whoever found it down, or a hovering agent's: [`super::KnownPath::stop`]).
    /// The one source of the routes' and the goals' view of down vehicles.
    pub(super) fn known_stop_boxes(&self) -> Vec<(usize, Vec3, Vec3)> {
        let Some(rp) = self.params.regions.as_ref() else { return Vec::new() };
        let Some(cs) = self.cycle.as_ref() else { return Vec::new() };
        let own = self.params.id.index();
        let (r, v_max) = (rp.vehicle_radius, self.params.limits.v_max);
        cs.paths
            .iter()
            .filter_map(|(j, k)| k.filter(|k| k.stop && j != own).map(|k| (j, k)))
            .map(|(j, k)| {
                let (lo, hi) = super::liveness::stop_box(&k.path, &k.path.state_at(k.path.start_time()).p, r, v_max);
                (j, lo, hi)
            })
            .filter(|(_, lo, hi)| lo.iter().chain(hi.iter()).all(|v| v.is_finite()))
            .collect()
    }
}

/// The world's horizontal bounds, m.
pub(super) fn plane_bounds(rp: &super::AgentRegionParams) -> ([f64; 2], [f64; 2]) {
    ([rp.spec.bounds_min.x, rp.spec.bounds_min.y], [rp.spec.bounds_max.x, rp.spec.bounds_max.y])
}

/// A template's half width across the unit heading `d` (horizontal), m: its farthest slot from
/// the line of travel through c.
fn half_across(t: &FormationTemplate, d: &[f64; 2]) -> f64 {
    let n = [-d[1], d[0]];
    t.offsets.iter().map(|o| (o.x * n[0] + o.y * n[1]).abs()).fold(0.0, f64::max)
}

/// The grid of `map` at altitude `z` (m) for the settings `s`, brought up to date: built when
/// none is kept or an obstacle was dropped since, else grown by the obstacles changed since.
pub(super) fn grid_for<'a>(
    grids: &'a mut Vec<GridCache>,
    map: &super::KnownMap,
    lo: [f64; 2],
    hi: [f64; 2],
    z: f64,
    s: &RouteSettings,
) -> &'a RouteGrid {
    grids.retain(|g| g.z == z);
    let version = map.version();
    let i = match grids.iter().position(|g| g.inflate == s.inflate && g.cell == s.cell) {
        Some(i) if grids[i].version >= map.dropped_at() => {
            let g = &mut grids[i];
            if g.version < version {
                g.grid.add(&map.changed_since(g.version, z, s.inflate));
                g.version = version;
            }
            i
        }
        found => {
            let grid = RouteGrid::build(lo, hi, &map.footprints(z, s.inflate), s);
            let fresh = GridCache { version, z, inflate: s.inflate, cell: s.cell, grid };
            match found {
                Some(i) => {
                    grids[i] = fresh;
                    i
                }
                None => {
                    grids.push(fresh);
                    grids.len() - 1
                }
            }
        }
    };
    &grids[i].grid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_widths_of_templates() {
        let line = FormationTemplate::line("line", 1, 4, 0.6);
        assert!(lead_half_width(&line) < 1e-9, "a line is one vehicle wide across");
        let sq = FormationTemplate::grid("square", 2, 4, 1.0);
        let h = lead_half_width(&sq);
        assert!((h - 0.5).abs() < 1e-9, "a 1 m square: {h}");
    }
}
