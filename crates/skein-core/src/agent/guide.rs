//! Route guidance while goal seeking: instead of flying straight at its goal (the paper's local
//! MPC towards the target, which slides along walls and into U-shaped traps), the agent plans a
//! route on the obstacles it has seen ([`super::KnownMap`], [`crate::planner::route`]) and aims
//! its own plans and its own region at the point `ahead` metres along it ([`Guide`]).
//!
//! The route is the agent's own: goal-seeking plans are individual (each agent plans in its own
//! region against the others' plans), so no agreement is needed and every decision of the team
//! stays on shared data. Safety does not rest on the route: the plans still stay in the agent's
//! obstacle-free region and keep their corridors; the route only chooses where they aim. It is
//! replanned at every epoch start and at the commit that starts goal seeking; the grid is rebuilt
//! only when the map changed.

use crate::dynamics::{State, Vec3};
use crate::leader::LeaderPlanner;
use crate::planner::route::{RouteGrid, RouteOutcome, RouteSettings};
use crate::region::sensing::SensorView;

use super::{Agent, AgentEvent, AgentOutput, Flight, Guide};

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
        let (Some(cs), Some(rp)) = (&self.cycle, &self.params.regions) else { return };
        let Some(rs) = cs.p.route else { return };
        let Flight::GoalSeeking(sw) = &mut self.flight else { return };
        let goal = sw.goal;
        let (lo, hi) = (rp.spec.bounds_min, rp.spec.bounds_max);
        let version = self.map.version();
        // The route keeps off the walls by more than the regions do; where that leaves no way
        // (a door only one vehicle fits), the fallback grows obstacles only as the regions do,
        // on a grid of half the cell.
        let fallback = RouteSettings { inflate: rp.spec.inflate.min(rs.inflate), cell: rs.cell / 2.0, ..rs };
        let p = [measured.p.x, measured.p.y];
        let before = sw.guide.is_some();
        let mut outcome = RouteOutcome::Unreachable;
        for (k, s) in [rs, fallback].iter().enumerate() {
            if k == 1 && s.inflate >= rs.inflate {
                break;
            }
            let grids = &mut self.workspace.route_grids;
            grids.retain(|(v, z, _, _)| *v == version && *z == goal.z);
            let grid = match grids.iter().position(|g| g.2 == s.inflate) {
                Some(i) => &grids[i].3,
                None => {
                    let footprints = self.map.footprints(goal.z, s.inflate);
                    grids.push((
                        version,
                        goal.z,
                        s.inflate,
                        RouteGrid::build([lo.x, lo.y], [hi.x, hi.y], &footprints, s),
                    ));
                    &grids[grids.len() - 1].3
                }
            };
            outcome = grid.plan(p, [goal.x, goal.y], s);
            if matches!(outcome, RouteOutcome::Found(_)) {
                break;
            }
        }
        match outcome {
            RouteOutcome::Found(route) => {
                let g = route.lookahead(p, rs.ahead);
                sw.guide = Some(Guide { point: Vec3::new(g[0], g[1], goal.z), remaining: route.length });
            }
            other => {
                // Straight at the goal, as without a route; said once per loss of the route.
                sw.guide = None;
                if before || sw.plan.is_none() {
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
        }
    }
}
