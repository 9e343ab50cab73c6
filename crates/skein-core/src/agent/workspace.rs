//! The agent's solver workspace (rapier's rule: a workspace is not state). Buffers and solver
//! caches that make the next cycle faster but change no decision: cloning an agent gives a
//! fresh workspace, and agent equality ignores it, so a replayed agent equals the original.

use crate::leader::LeaderEvent;
use crate::planner::leader::MpcCache;
use crate::planner::route::RouteGrid;

/// A route grid and what it was built for.
pub struct GridCache {
    /// The map version it holds.
    pub version: u64,
    /// Altitude, m.
    pub z: f64,
    /// Obstacle growth, m.
    pub inflate: f64,
    /// The cell asked for, m.
    pub cell: f64,
    /// The grid.
    pub grid: RouteGrid,
}

/// Solver caches and buffers of one agent.
#[derive(Default)]
pub struct Workspace {
    /// One leader MPC per template, and one for the leader alone (last).
    pub leader: Vec<MpcCache>,
    /// The switching planner's.
    pub switch: MpcCache,
    /// The leader copy's events of a step.
    pub leader_events: Vec<LeaderEvent>,
    /// Route grids of the known map (the route's own, and the fallback's for passages only one
    /// vehicle fits), kept up to date in place as the map grows.
    pub route_grids: Vec<GridCache>,
}

impl Clone for Workspace {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for Workspace {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace").field("leader", &self.leader).field("switch", &self.switch).finish_non_exhaustive()
    }
}
