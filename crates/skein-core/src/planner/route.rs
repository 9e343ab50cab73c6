//! A global route on a map of obstacle footprints: the path a local planner is guided along
//! (the systems users compare skein with — EGO-Swarm, MADER, LSC — guide theirs the same way).
//!
//! The map is the horizontal plane at the flight altitude on a grid of `cell` metres. A cell is
//! blocked when its centre lies within `inflate` (the vehicle radius plus the clearance) of an
//! obstacle's footprint or of the world's bounds; space with no known obstacle counts as free.
//! Every free cell also knows its *clearance*: the distance from its centre to the nearest
//! blocked cell (a brushfire over the grid, 8-connected steps of 1 and √2 cells), which is the
//! half width of the passage there beyond the inflation (up to [`CLEARANCE_CAP`]). A grown or new
//! obstacle updates the grid in place ([`RouteGrid::add`]), near the change only.
//!
//! The route is a shortest path by A* (the `pathfinding` crate) over 8-connected cells without
//! cutting corners, with a **width-aware cost**: a step into a cell whose clearance is below
//! `preferred_half_width` (the half width of the formation to prefer) costs `1 + narrow_penalty`
//! times its length, so the route takes a passage that the preferred formation fits whenever the
//! detour costs less than the penalty, and falls back to passages only one vehicle fits when
//! nothing else leads there. The cell path is then shortened by string pulling: a corner is
//! skipped when the straight segment stays on free cells and crosses no narrower cells than the
//! cells it replaces.
//!
//! Outcomes are a status ([`RouteOutcome`]): found, the start or the goal blocked (within the
//! inflation of an obstacle: a target inside an obstacle), or unreachable on the known map.

use pathfinding::prelude::astar;
use serde::{Deserialize, Serialize};

use super::SettingsError;

/// An obstacle's footprint in the horizontal plane: the convex hull of these points (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    /// Points, m; only their convex hull matters.
    pub points: Vec<[f64; 2]>,
}

impl Footprint {
    /// The axis-aligned rectangle from `lo` to `hi` (m), grown by `grow` (m) on every side: it
    /// contains every point within `grow` of the rectangle (the grid takes added footprints as
    /// they are, so a footprint added to a grid is grown by the grid's inflation first).
    pub fn around_box(lo: [f64; 2], hi: [f64; 2], grow: f64) -> Self {
        let (lo, hi) = ([lo[0] - grow, lo[1] - grow], [hi[0] + grow, hi[1] + grow]);
        Self { points: vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]] }
    }
}

/// Route planning settings (defaults in one place: [`Default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RouteSettings {
    /// Grid cell, m.
    pub cell: f64,
    /// Obstacles and the world's bounds are grown by this, m (vehicle radius + clearance).
    pub inflate: f64,
    /// Half width of the passages to prefer, m (beyond `inflate`): the formation's.
    pub preferred_half_width: f64,
    /// Extra cost per metre flown where a passage is narrower than preferred (a factor).
    pub narrow_penalty: f64,
    /// Largest grid, cells; a larger area is planned on coarser cells.
    pub max_cells: usize,
    /// How far along the route the guide point lies ahead of the vehicle, m.
    pub ahead: f64,
}

impl Default for RouteSettings {
    fn default() -> Self {
        Self {
            cell: 0.1,
            inflate: 0.11,
            preferred_half_width: 0.0,
            narrow_penalty: 3.0,
            max_cells: 400_000,
            ahead: 1.5,
        }
    }
}

impl RouteSettings {
    /// Checks every field (names the field and the allowed range).
    pub fn validate(&self) -> Result<(), SettingsError> {
        let bad = |field: &str, value: f64, range: &'static str| {
            Err(SettingsError::OutOfRange { field: format!("route.{field}"), value, range })
        };
        if !(self.cell.is_finite() && self.cell > 0.0) {
            return bad("cell", self.cell, "> 0 and finite");
        }
        if !(self.inflate.is_finite() && self.inflate >= 0.0) {
            return bad("inflate", self.inflate, ">= 0 and finite");
        }
        if !(self.preferred_half_width.is_finite() && self.preferred_half_width >= 0.0) {
            return bad("preferred_half_width", self.preferred_half_width, ">= 0 and finite");
        }
        if !(self.narrow_penalty.is_finite() && self.narrow_penalty >= 0.0) {
            return bad("narrow_penalty", self.narrow_penalty, ">= 0 and finite");
        }
        if !(self.ahead.is_finite() && self.ahead > 0.0) {
            return bad("ahead", self.ahead, "> 0 and finite");
        }
        if self.max_cells < 4 {
            return bad("max_cells", self.max_cells as f64, ">= 4");
        }
        Ok(())
    }
}

/// A route: a polyline from the start to the goal (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Corners, start and goal included, m.
    pub points: Vec<[f64; 2]>,
    /// Length, m.
    pub length: f64,
    /// The smallest clearance of a cell on the way (the narrowest passage's half width beyond
    /// the inflation), m.
    pub narrowest: f64,
}

impl Route {
    /// The point `ahead` metres along the route beyond the point of the route closest to `p`
    /// (the goal when less remains), but not past the end of that segment: the next corner, so
    /// that the way from `p` to the point is straight and on the route (for a route planned
    /// from `p` it is free).
    pub fn lookahead(&self, p: [f64; 2], ahead: f64) -> [f64; 2] {
        let pts = &self.points;
        if pts.len() < 2 {
            return pts.first().copied().unwrap_or(p);
        }
        // The closest point: segment index and distance along it.
        let (mut best, mut seg, mut along) = (f64::INFINITY, 0usize, 0.0);
        for k in 0..pts.len() - 1 {
            let (a, b) = (pts[k], pts[k + 1]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let len2 = d[0] * d[0] + d[1] * d[1];
            let s =
                if len2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let q = [a[0] + s * d[0], a[1] + s * d[1]];
            let dist = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            if dist < best {
                (best, seg, along) = (dist, k, s * len2.sqrt());
            }
        }
        let (a, b) = (pts[seg], pts[seg + 1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let left = ahead + along;
        if left < len && len > 0.0 {
            let s = left / len;
            return [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
        }
        b
    }
}

impl Route {
    /// The farthest point within `ahead` metres along the route beyond the point closest to
    /// `p` (m) — across corners, sampled every `step` m, and the goal when less remains — to
    /// which the straight way from `p` is free by `sees`; at least [`Self::lookahead`] (the
    /// next corner, whose way is free for a route planned from `p`).
    ///
    /// Why past corners: every plan ends at rest at its aim, so an aim at a corner a few
    /// centimetres ahead (a route that leaves a narrow band beside a wall for the middle of a
    /// corridor turns there) brakes the vehicle to it, and on a slow link, where a path stands
    /// for several epochs (agent/pacing.rs), the vehicle stops there until its next plan (the
    /// paper at 300 ms: 0.1–0.2 m aims in its corridor, 0.1–0.5 m/s).
    pub fn lookahead_in_sight(
        &self,
        p: [f64; 2],
        ahead: f64,
        step: f64,
        sees: impl Fn([f64; 2], [f64; 2]) -> bool,
    ) -> [f64; 2] {
        let corner = self.lookahead(p, ahead);
        let pts = &self.points;
        if pts.len() < 2 || step.is_nan() || step <= 0.0 || !ahead.is_finite() {
            return corner;
        }
        let k0 = self.closest_segment(p);
        // Walk the route from the projection of p, keeping the points beyond the first
        // segment's end (the corner) in order.
        let (a, b) = (pts[k0], pts[k0 + 1]);
        let len0 = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let along0 = if len0 > 0.0 {
            (((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / len0).clamp(0.0, len0)
        } else {
            0.0
        };
        let mut left = ahead - (len0 - along0);
        let mut beyond: Vec<[f64; 2]> = Vec::new();
        for k in (k0 + 1)..pts.len() - 1 {
            if left <= 0.0 {
                break;
            }
            let (a, b) = (pts[k], pts[k + 1]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let mut s = step.min(len);
            while s <= len.min(left) + 1e-12 {
                let f = if len > 0.0 { s / len } else { 1.0 };
                beyond.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
                s += step;
            }
            if len <= left && beyond.last() != Some(&b) {
                beyond.push(b);
            }
            left -= len;
        }
        beyond.into_iter().rev().find(|&q| sees(p, q)).unwrap_or(corner)
    }

    /// The corner to aim at from `p` (m): the end of the segment closest to `p`, or a later
    /// corner while that one is within `pass` (m) of `p` — a vehicle that comes to a corner
    /// aims at the next one, instead of settling on the corner (where both segments are equally
    /// close).
    pub fn next_corner(&self, p: [f64; 2], pass: f64) -> [f64; 2] {
        let pts = &self.points;
        if pts.len() < 2 {
            return pts.first().copied().unwrap_or(p);
        }
        let near = |q: [f64; 2]| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let mut k = (0..pts.len() - 1)
            .map(|k| (k, segment_distance(pts[k], pts[k + 1], p)))
            .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b })
            .0
            + 1;
        while k + 1 < pts.len() && near(pts[k]) <= pass {
            k += 1;
        }
        pts[k]
    }

    /// Points every `step` metres along the route for `reach` metres from the point of the
    /// route closest to `p` (m), each with the unit heading of its segment.
    pub fn samples_ahead(&self, p: [f64; 2], reach: f64, step: f64) -> Vec<([f64; 2], [f64; 2])> {
        let pts = &self.points;
        let mut out = Vec::new();
        if pts.len() < 2 || step.is_nan() || step <= 0.0 || !reach.is_finite() {
            return out;
        }
        let k0 = self.closest_segment(p);
        let mut left = reach;
        for k in k0..pts.len() - 1 {
            let (a, b) = (pts[k], pts[k + 1]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            if len <= 0.0 {
                continue;
            }
            let d = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
            // On the first segment, start from the projection of p.
            let s0 = if k == k0 { ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]).clamp(0.0, len) } else { 0.0 };
            let mut s = s0;
            while s <= len && left >= 0.0 {
                out.push(([a[0] + s * d[0], a[1] + s * d[1]], d));
                s += step;
                left -= step;
            }
            if left < 0.0 {
                break;
            }
        }
        out
    }

    /// The index of the segment closest to `p` (m), the first of equals (the route has two
    /// points or more).
    fn closest_segment(&self, p: [f64; 2]) -> usize {
        let pts = &self.points;
        (0..pts.len().saturating_sub(1))
            .map(|k| (k, segment_distance(pts[k], pts[k + 1], p)))
            .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b })
            .0
    }

    /// Distance from `p` (m) to the polyline, m.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match self.points.len() {
            0 => f64::INFINITY,
            1 => segment_distance(self.points[0], self.points[0], p),
            _ => self.points.windows(2).map(|w| segment_distance(w[0], w[1], p)).fold(f64::INFINITY, f64::min),
        }
    }
}

/// Distance from `q` to the segment a–b, m.
fn segment_distance(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let s = if len2 > 0.0 { (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((q[0] - a[0] - s * d[0]).powi(2) + (q[1] - a[1] - s * d[1]).powi(2)).sqrt()
}

/// What route planning found.
#[derive(Debug, Clone, PartialEq)]
pub enum RouteOutcome {
    /// A route.
    Found(Route),
    /// The start is within the inflation of an obstacle and no free cell is next to it.
    StartBlocked,
    /// The goal is within the inflation of an obstacle (or outside the bounds).
    GoalBlocked,
    /// No way on the known map.
    Unreachable,
}

/// The map as a grid: every cell's clearance (0 where it is blocked).
#[derive(Debug, Clone, PartialEq)]
pub struct RouteGrid {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// The obstacles' growth, m.
    inflate: f64,
    /// Per cell, µm, 0 exactly on blocked cells (a free cell is one step or more from the
    /// nearest blocked one): the brushfire's integer distances as they are, read as m by
    /// [`RouteGrid::clear`], the same f64 the distance over 1e6 always was. 4 bytes a cell,
    /// where a blocked flag and an f64 took 9: an agent of a 256-member team keeps two grids of
    /// up to 400,000 cells.
    clearance: Vec<u32>,
}

/// [`CLEARANCE_CAP`] in the grid's unit, µm.
const CAP_UM: u32 = (CLEARANCE_CAP * 1e6) as u32;

/// Clearances are computed up to this, m: wider than any formation's half width; beyond it a
/// passage counts as open space, and a change far away leaves a cell's clearance alone.
pub const CLEARANCE_CAP: f64 = 4.0;

/// The convex hull of `points` (m), counter-clockwise, non-finite points left out.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.iter().copied().filter(|q| q[0].is_finite() && q[1].is_finite()).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// Distance from `q` to the convex polygon `h` (counter-clockwise hull), 0 inside, m.
pub fn distance_to(h: &[[f64; 2]], q: [f64; 2]) -> f64 {
    let seg = |a: [f64; 2], b: [f64; 2]| segment_distance(a, b, q);
    match h.len() {
        0 => f64::INFINITY,
        1 => seg(h[0], h[0]),
        _ => {
            let n = h.len();
            let inside = n >= 3
                && (0..n).all(|k| {
                    let (a, b) = (h[k], h[(k + 1) % n]);
                    (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= 0.0
                });
            if inside {
                0.0
            } else {
                (0..n).map(|k| seg(h[k], h[(k + 1) % n])).fold(f64::INFINITY, f64::min)
            }
        }
    }
}

impl RouteGrid {
    /// The grid over the box [`min`, `max`] (m) with these obstacle footprints.
    pub fn build(min: [f64; 2], max: [f64; 2], obstacles: &[Footprint], s: &RouteSettings) -> Self {
        let (w, h) = ((max[0] - min[0]).max(0.0), (max[1] - min[1]).max(0.0));
        let cell = s.cell.max((w * h / s.max_cells.max(4) as f64).sqrt());
        let nx = ((w / cell).ceil() as usize).max(1);
        let ny = ((h / cell).ceil() as usize).max(1);
        let mut g = Self { origin: min, cell, nx, ny, inflate: s.inflate, clearance: vec![CAP_UM; nx * ny] };
        // The bounds, grown by the inflation, block too.
        for j in 0..ny {
            for i in 0..nx {
                let c = g.centre(i, j);
                let to_bounds = (c[0] - min[0]).min(max[0] - c[0]).min(c[1] - min[1]).min(max[1] - c[1]);
                if to_bounds <= s.inflate {
                    g.clearance[j * nx + i] = 0;
                }
            }
        }
        for o in obstacles {
            g.block(o);
        }
        let seeds: Vec<usize> = (0..g.clearance.len()).filter(|&k| g.blocked_cell(k)).collect();
        g.spread(seeds);
        g
    }

    /// Adds obstacles (new ones, or known ones grown: a footprint only grows, so no cell is
    /// freed) and lowers the clearances around the cells they block — work near the change
    /// only, not over the whole grid. Equal to a fresh [`Self::build`] with every footprint.
    pub fn add(&mut self, obstacles: &[Footprint]) {
        let mut seeds = Vec::new();
        for o in obstacles {
            seeds.extend(self.block(o));
        }
        self.spread(seeds);
    }

    /// Blocks the cells within the inflation of the footprint; returns those newly blocked.
    fn block(&mut self, o: &Footprint) -> Vec<usize> {
        let hl = convex_hull(&o.points);
        let mut new = Vec::new();
        if hl.is_empty() {
            return new;
        }
        let r = self.inflate;
        let lo = hl.iter().fold([f64::INFINITY; 2], |a, p| [a[0].min(p[0]), a[1].min(p[1])]);
        let hi = hl.iter().fold([f64::NEG_INFINITY; 2], |a, p| [a[0].max(p[0]), a[1].max(p[1])]);
        if !self.overlaps([lo[0] - r, lo[1] - r], [hi[0] + r, hi[1] + r]) {
            return new;
        }
        let (i0, j0) = self.index_clamped([lo[0] - r, lo[1] - r]);
        let (i1, j1) = self.index_clamped([hi[0] + r, hi[1] + r]);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let k = j * self.nx + i;
                if !self.blocked_cell(k) && distance_to(&hl, self.centre(i, j)) <= r {
                    self.clearance[k] = 0;
                    new.push(k);
                }
            }
        }
        new
    }

    /// Whether the box [lo, hi] (m) meets the grid.
    fn overlaps(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        let top = [self.origin[0] + self.nx as f64 * self.cell, self.origin[1] + self.ny as f64 * self.cell];
        hi[0] >= self.origin[0] && hi[1] >= self.origin[1] && lo[0] <= top[0] && lo[1] <= top[1]
    }

    /// Dijkstra from the `seeds` (blocked cells) over 8-connected steps: each cell's distance to
    /// the nearest blocked cell (0 on blocked cells), m, up to [`CLEARANCE_CAP`]. A brushfire
    /// from new blocked cells only lowers values, so it stops where the old ones are lower.
    fn spread(&mut self, seeds: Vec<usize>) {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let mut heap = BinaryHeap::with_capacity(seeds.len());
        for k in seeds {
            self.clearance[k] = 0;
            heap.push(Reverse((0u64, k)));
        }
        let unit = 1e6 * self.cell;
        let cap = u64::from(CAP_UM);
        while let Some(Reverse((d, k))) = heap.pop() {
            if d > u64::from(self.clearance[k]) {
                continue;
            }
            let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
            for (di, dj) in NEIGHBOURS {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                    continue;
                }
                let step = if di != 0 && dj != 0 { unit * std::f64::consts::SQRT_2 } else { unit };
                // At least 1 µm, so that only blocked cells are at 0 (cells under 1 µm).
                let nd = d + (step.round() as u64).max(1);
                let m = b as usize * self.nx + a as usize;
                if nd < cap && nd < u64::from(self.clearance[m]) {
                    // nd < cap ≤ u32::MAX.
                    self.clearance[m] = nd as u32;
                    heap.push(Reverse((nd, m)));
                }
            }
        }
    }

    fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [self.origin[0] + (i as f64 + 0.5) * self.cell, self.origin[1] + (j as f64 + 0.5) * self.cell]
    }

    fn index_clamped(&self, p: [f64; 2]) -> (usize, usize) {
        let f = |v: f64, o: f64, n: usize| (((v - o) / self.cell).floor().max(0.0) as usize).min(n - 1);
        (f(p[0], self.origin[0], self.nx), f(p[1], self.origin[1], self.ny))
    }

    fn inside(&self, p: [f64; 2]) -> bool {
        let (x, y) = ((p[0] - self.origin[0]) / self.cell, (p[1] - self.origin[1]) / self.cell);
        x >= 0.0 && y >= 0.0 && x < self.nx as f64 && y < self.ny as f64
    }

    /// The cell size used, m (coarser than asked for when the area exceeds `max_cells`).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Whether the point's cell is blocked (outside the grid counts as blocked).
    pub fn is_blocked(&self, p: [f64; 2]) -> bool {
        if !self.inside(p) {
            return true;
        }
        let (i, j) = self.index_clamped(p);
        self.blocked_cell(j * self.nx + i)
    }

    /// Whether cell `k` is blocked.
    fn blocked_cell(&self, k: usize) -> bool {
        self.clearance[k] == 0
    }

    /// The clearance of the point's cell, m (0 when blocked or outside).
    pub fn clearance_at(&self, p: [f64; 2]) -> f64 {
        if !self.inside(p) {
            return 0.0;
        }
        let (i, j) = self.index_clamped(p);
        self.clear(j * self.nx + i)
    }

    /// The clearance of cell `k`, m.
    fn clear(&self, k: usize) -> f64 {
        f64::from(self.clearance[k]) / 1e6
    }

    /// A free cell at or next to `p` (within two cells), if any.
    fn free_near(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        if !self.inside(p) {
            return None;
        }
        let (i, j) = self.index_clamped(p);
        let mut best: Option<((usize, usize), f64)> = None;
        for dj in -2i64..=2 {
            for di in -2i64..=2 {
                let (a, b) = (i as i64 + di, j as i64 + dj);
                if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                    continue;
                }
                let (a, b) = (a as usize, b as usize);
                if self.blocked_cell(b * self.nx + a) {
                    continue;
                }
                let c = self.centre(a, b);
                let d = (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2);
                if best.is_none_or(|x| d < x.1) {
                    best = Some(((a, b), d));
                }
            }
        }
        best.map(|b| b.0)
    }

    /// The route from `start` to `goal` (m).
    pub fn plan(&self, start: [f64; 2], goal: [f64; 2], s: &RouteSettings) -> RouteOutcome {
        let Some(from) = self.free_near(start) else { return RouteOutcome::StartBlocked };
        // The goal as the start: a goal clear of the obstacles by r + clearance can still lie
        // in a blocked cell, whose centre is nearer (a moved goal 0.107 m above a pillar, for
        // 0.11 m of inflation: 0.1 m cells). Said blocked, it had no route, and its agent flew
        // straight at it into the pillar in front (a `large` batch case, 45 s stuck).
        let Some(to) = self.free_near(goal) else { return RouteOutcome::GoalBlocked };
        let unit = 1e6 * self.cell;
        let narrow = |k: usize| self.clear(k) < s.preferred_half_width;
        let goal_c = self.centre(to.0, to.1);
        let found = astar(
            &from,
            |&(i, j)| {
                let mut next = Vec::with_capacity(8);
                for (di, dj) in NEIGHBOURS {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                        continue;
                    }
                    let (a, b) = (a as usize, b as usize);
                    let k = b * self.nx + a;
                    // No corner cutting: a diagonal step needs both cells beside it free.
                    let corner = di != 0
                        && dj != 0
                        && (self.blocked_cell(j * self.nx + a) || self.blocked_cell(b * self.nx + i));
                    if self.blocked_cell(k) || corner {
                        continue;
                    }
                    let len = if di != 0 && dj != 0 { unit * std::f64::consts::SQRT_2 } else { unit };
                    let factor = if narrow(k) { 1.0 + s.narrow_penalty } else { 1.0 };
                    next.push(((a, b), (len * factor).round() as u64));
                }
                next
            },
            |&(i, j)| {
                let c = self.centre(i, j);
                (1e6 * ((c[0] - goal_c[0]).powi(2) + (c[1] - goal_c[1]).powi(2)).sqrt()).floor() as u64
            },
            |&c| c == to,
        );
        let Some((cells, _)) = found else { return RouteOutcome::Unreachable };
        let narrowest = cells.iter().map(|&(i, j)| self.clear(j * self.nx + i)).fold(f64::INFINITY, f64::min);
        let pts: Vec<[f64; 2]> = cells.iter().map(|&(i, j)| self.centre(i, j)).collect();
        let mut points = self.pull(&pts, s);
        if let Some(first) = points.first_mut() {
            if !self.is_blocked(start) {
                *first = start;
            }
        }
        if let Some(last) = points.last_mut() {
            *last = goal;
        }
        let length =
            points.windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt()).sum();
        RouteOutcome::Found(Route { points, length, narrowest })
    }

    /// Whether the straight segment a → b (m) crosses no blocked cell (sampled every half
    /// cell) beyond one cell from `a`: a vehicle on it keeps the inflation from every obstacle
    /// on the grid once it is off its own cell (which it may share with the inflation when it
    /// flies close to a wall: the planners keep the radius and clearance, the grid's cells
    /// round them up).
    pub fn sees(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if !len.is_finite() {
            return false;
        }
        let n = ((len / (0.5 * self.cell)).ceil() as usize).max(1);
        (0..=n).all(|k| {
            let s = k as f64 / n as f64;
            s * len < self.cell || !self.is_blocked([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])])
        })
    }

    /// The smallest clearance on the straight segment a → b, sampled every half cell, or None
    /// if it crosses a blocked cell.
    fn segment_clearance(&self, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = ((len / (0.5 * self.cell)).ceil() as usize).max(1);
        let mut m = f64::INFINITY;
        for k in 0..=n {
            let s = k as f64 / n as f64;
            let p = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
            if self.is_blocked(p) {
                return None;
            }
            m = m.min(self.clearance_at(p));
        }
        Some(m)
    }

    /// String pulling: from each corner, the farthest later point reachable in a straight line
    /// that is free and, where the cells it replaces were all wide enough, stays wide enough.
    fn pull(&self, pts: &[[f64; 2]], s: &RouteSettings) -> Vec<[f64; 2]> {
        let Some(&first) = pts.first() else { return Vec::new() };
        let mut out = vec![first];
        let mut k = 0;
        while k + 1 < pts.len() {
            let mut next = k + 1;
            let mut worst = f64::INFINITY;
            for m in (k + 1)..pts.len() {
                worst = worst.min(self.clearance_at(pts[m]));
                let keep_wide = worst >= s.preferred_half_width;
                match self.segment_clearance(pts[k], pts[m]) {
                    Some(c) if !keep_wide || c >= s.preferred_half_width => next = m,
                    _ => {}
                }
            }
            out.push(pts[next]);
            k = next;
        }
        out
    }
}

const NEIGHBOURS: [(i64, i64); 8] = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Footprint {
        Footprint { points: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]] }
    }

    fn found(o: RouteOutcome) -> Route {
        match o {
            RouteOutcome::Found(r) => r,
            other => panic!("no route: {other:?}"),
        }
    }

    #[test]
    fn free_space_gives_the_straight_line() {
        let s = RouteSettings::default();
        let g = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &[], &s);
        let r = found(g.plan([1.0, 3.0], [9.0, 3.0], &s));
        assert_eq!(r.points.len(), 2, "{:?}", r.points);
        assert!((r.length - 8.0).abs() < 1e-9);
    }

    #[test]
    fn a_u_shaped_trap_is_flown_around_not_into() {
        // Regression (issue 16): the leader flew the straight line into a U open towards it.
        let s = RouteSettings::default();
        let u = [rect(5.0, 1.5, 5.3, 4.5), rect(3.5, 1.5, 5.3, 1.8), rect(3.5, 4.2, 5.3, 4.5)];
        let g = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &u, &s);
        let r = found(g.plan([1.0, 3.0], [9.0, 3.0], &s));
        assert!(r.length > 8.5, "goes around: {}", r.length);
        // Every segment of the route is free.
        for w in r.points.windows(2) {
            assert!(g.segment_clearance(w[0], w[1]).is_some(), "{w:?}");
        }
        // It never enters the cup's inside.
        for p in &r.points {
            assert!(!(p[0] > 3.5 && p[0] < 5.0 && p[1] > 1.8 && p[1] < 4.2), "{p:?} in the cup");
        }
    }

    #[test]
    fn the_route_prefers_the_passage_the_formation_fits() {
        // A wall at x = 5 with a narrow gap on the straight way (0.5 m) and a wide one (2 m)
        // off it. Without a preferred width the narrow gap is taken; with a half width of 0.5 m
        // the wide one, and with the wide one closed the narrow one is the fallback.
        let wall = |gaps: &[(f64, f64)]| {
            let mut v = Vec::new();
            let mut y = 0.0;
            for &(a, b) in gaps {
                v.push(rect(4.8, y, 5.2, a));
                y = b;
            }
            v.push(rect(4.8, y, 5.2, 10.0));
            v
        };
        let both = wall(&[(4.75, 5.25), (7.5, 9.5)]);
        let mut s = RouteSettings::default();
        let g = RouteGrid::build([0.0, 0.0], [10.0, 10.0], &both, &s);
        let through = |r: &Route| {
            // Where the route crosses x = 5.
            r.points.windows(2).find(|w| (w[0][0] - 5.0) * (w[1][0] - 5.0) <= 0.0).map(|w| {
                let t = (5.0 - w[0][0]) / (w[1][0] - w[0][0]);
                w[0][1] + t * (w[1][1] - w[0][1])
            })
        };
        let direct = found(g.plan([1.0, 5.0], [9.0, 5.0], &s));
        assert!((through(&direct).unwrap() - 5.0).abs() < 0.3, "{:?}", direct.points);
        s.preferred_half_width = 0.5;
        let g = RouteGrid::build([0.0, 0.0], [10.0, 10.0], &both, &s);
        let wide = found(g.plan([1.0, 5.0], [9.0, 5.0], &s));
        assert!(through(&wide).unwrap() > 7.4, "{:?}", wide.points);
        assert!(wide.narrowest > direct.narrowest, "{} vs {}", wide.narrowest, direct.narrowest);
        let narrow_only = wall(&[(4.75, 5.25)]);
        let g = RouteGrid::build([0.0, 0.0], [10.0, 10.0], &narrow_only, &s);
        let fallback = found(g.plan([1.0, 5.0], [9.0, 5.0], &s));
        assert!((through(&fallback).unwrap() - 5.0).abs() < 0.3, "{:?}", fallback.points);
        assert!(fallback.narrowest < 0.5);
    }

    #[test]
    fn regression_a_goal_clear_of_the_obstacle_in_a_blocked_cell_has_a_route() {
        let s = RouteSettings::default();
        // 0.115 m above the box's top, more than the 0.11 m of inflation; its cell's centre is
        // 0.07 m above it.
        let g = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &[rect(4.0, 1.0, 5.0, 2.48), rect(2.0, 2.0, 2.4, 3.4)], &s);
        let goal = [4.5, 2.595];
        assert!(g.is_blocked(goal), "the case: the goal's cell is blocked");
        let RouteOutcome::Found(r) = g.plan([1.0, 2.6], goal, &s) else { panic!("no route to a clear goal") };
        assert_eq!(r.points.last(), Some(&goal));
        assert!(r.length < 4.5, "around the pillar in front, not far: {}", r.length);
    }

    #[test]
    fn blocked_goals_and_closed_walls_are_statuses_not_panics() {
        let s = RouteSettings::default();
        let g = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &[rect(4.8, -1.0, 5.2, 7.0), rect(8.0, 2.0, 9.0, 4.0)], &s);
        assert_eq!(g.plan([1.0, 3.0], [8.5, 3.0], &s), RouteOutcome::GoalBlocked);
        assert_eq!(g.plan([1.0, 3.0], [7.0, 3.0], &s), RouteOutcome::Unreachable);
        assert_eq!(g.plan([5.0, 3.0], [1.0, 3.0], &s), RouteOutcome::StartBlocked);
        assert_eq!(g.plan([1.0, 3.0], [50.0, 3.0], &s), RouteOutcome::GoalBlocked);
        // Degenerate footprints and NaN points are ignored, not trusted.
        let odd = [Footprint { points: vec![] }, Footprint { points: vec![[f64::NAN, 1.0]] }];
        let g = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &odd, &s);
        assert!(matches!(g.plan([1.0, 3.0], [9.0, 3.0], &s), RouteOutcome::Found(_)));
    }

    #[test]
    fn lookahead_walks_along_the_route_from_the_closest_point() {
        let r = Route { points: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]], length: 8.0, narrowest: 1.0 };
        assert_eq!(r.lookahead([1.0, 0.5], 1.0), [2.0, 0.0]);
        assert_eq!(r.lookahead([3.5, 0.0], 2.5), [4.0, 0.0], "not past the corner");
        assert_eq!(r.lookahead([4.0, 1.0], 2.0), [4.0, 3.0]);
        assert_eq!(r.lookahead([4.0, 3.9], 100.0), [4.0, 4.0]);
        // Regression (issue 16): a leader aiming at the corner settled on it for good.
        assert_eq!(r.next_corner([1.0, 0.5], 0.3), [4.0, 0.0]);
        assert_eq!(r.next_corner([3.999, 0.0], 0.3), [4.0, 4.0], "at the corner: the next one");
        assert_eq!(r.next_corner([4.0, 3.9], 0.3), [4.0, 4.0], "the goal is the last");
        assert!((r.distance([2.0, 1.0]) - 1.0).abs() < 1e-12);
        let ahead = r.samples_ahead([3.0, 0.2], 2.0, 0.5);
        assert_eq!(ahead.first().map(|s| s.0), Some([3.0, 0.0]));
        assert!(ahead.iter().any(|s| s.1 == [0.0, 1.0]), "round the corner: {ahead:?}");
        assert!(ahead.len() <= 5 && ahead.iter().all(|s| s.0[1] <= 1.0 + 1e-9), "{ahead:?}");
    }

    #[test]
    fn a_grown_box_holds_every_point_within_its_growth_of_the_box() {
        let (lo, hi, grow) = ([1.0, -2.0], [1.5, -1.8], 0.11);
        let hull = convex_hull(&Footprint::around_box(lo, hi, grow).points);
        assert_eq!(hull.len(), 4);
        for k in 0..64 {
            let a = f64::from(k) * std::f64::consts::PI / 32.0;
            for corner in [lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]] {
                let q = [corner[0] + grow * a.cos(), corner[1] + grow * a.sin()];
                assert!(distance_to(&hull, q) < 1e-12, "{q:?}");
            }
        }
        // And no more: the middle of a side lies `grow` beyond the box.
        assert!(distance_to(&hull, [1.25, -2.0 - grow - 1e-6]) > 0.0);
    }

    #[test]
    fn the_guide_point_in_sight_passes_the_corners_it_can_see_past() {
        let r = Route { points: vec![[0.0, 0.0], [0.2, 0.2], [3.0, 0.2]], length: 3.08, narrowest: 1.0 };
        let d = |q: [f64; 2], x: f64, y: f64| ((q[0] - x).powi(2) + (q[1] - y).powi(2)).sqrt();
        let all = r.lookahead_in_sight([0.0, 0.0], 1.5, 0.05, |_, _| true);
        let along = 1.5 - 0.2 * std::f64::consts::SQRT_2;
        assert!(d(all, 0.2 + along, 0.2) < 0.05 + 1e-9, "1.5 m along, past the corner: {all:?}");
        let walled = r.lookahead_in_sight([0.0, 0.0], 1.5, 0.05, |_, b| b[0] <= 1.0);
        assert!(d(walled, 1.0, 0.2) < 0.05 + 1e-9, "the farthest in sight: {walled:?}");
        assert_eq!(r.lookahead_in_sight([0.0, 0.0], 1.5, 0.05, |_, _| false), [0.2, 0.2], "at least the corner");
        assert_eq!(r.lookahead_in_sight([2.9, 0.2], 1.5, 0.05, |_, _| true), [3.0, 0.2], "the goal when less remains");
        assert_eq!(r.lookahead_in_sight([0.0, 0.0], 0.1, 0.05, |_, _| true), r.lookahead([0.0, 0.0], 0.1));
        for step in [0.0, -1.0, f64::NAN] {
            assert_eq!(r.lookahead_in_sight([0.0, 0.0], 1.5, step, |_, _| true), [0.2, 0.2], "step {step}");
        }
    }

    /// Regression (issue 18: the paper at 300 ms of delay): in the narrow band beside a
    /// corridor's wall the route turns towards the corridor's middle a few centimetres ahead,
    /// the guide point was that corner, and every plan (each ends at rest at its aim) braked to
    /// it: 0.1–0.5 m/s through the corridor, 11.9 s for its leg instead of 4.7 s.
    #[test]
    fn regression_the_guide_point_was_a_corner_a_few_centimetres_ahead() {
        let s = RouteSettings { preferred_half_width: 0.12, ..RouteSettings::default() };
        let walls = [rect(1.0, 0.0, 5.0, 0.55), rect(1.0, 1.45, 5.0, 2.0)];
        let grid = RouteGrid::build([0.0, 0.0], [7.0, 2.0], &walls, &s);
        let p = [2.0, 0.69];
        let r = found(grid.plan(p, [6.5, 0.7], &s));
        let d = |q: [f64; 2]| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let corner = r.lookahead(p, s.ahead);
        assert!(d(corner) < 0.5, "the route turns just ahead: {corner:?} on {:?}", r.points);
        let sight = r.lookahead_in_sight(p, s.ahead, 0.5 * grid.cell(), |a, b| grid.sees(a, b));
        assert!(d(sight) > 1.2 && grid.sees(p, sight), "{sight:?}");
        assert!(!grid.sees(p, [3.0, 0.5]) && grid.sees(p, [3.0, 0.8]), "sight is the inflated grid's");
        assert!(!grid.sees(p, [f64::NAN, 0.8]));
    }

    #[test]
    fn obstacles_added_in_place_give_the_grid_built_with_them() {
        // Two pillars, one of them seen in two pieces (a hull that grows), added one by one to
        // a grid built empty, equal a grid built with all of them — blocked cells and clearances.
        let s = RouteSettings { preferred_half_width: 0.5, ..Default::default() };
        let all = [rect(2.0, 2.0, 2.5, 2.5), rect(6.0, 1.0, 7.0, 3.0), rect(6.0, 1.0, 7.0, 5.0)];
        let built = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &all, &s);
        let mut grown = RouteGrid::build([0.0, 0.0], [10.0, 6.0], &[], &s);
        for o in &all {
            grown.add(std::slice::from_ref(o));
        }
        assert_eq!(grown.clearance, built.clearance);
        assert!((0..built.clearance.len()).all(|k| built.clear(k) <= CLEARANCE_CAP));
        assert_eq!(grown.plan([1.0, 3.0], [9.0, 3.0], &s), built.plan([1.0, 3.0], [9.0, 3.0], &s));
        // An obstacle wholly outside the grid changes nothing.
        grown.add(&[rect(50.0, 50.0, 51.0, 51.0)]);
    }

    #[test]
    fn huge_areas_are_planned_on_coarser_cells() {
        let s = RouteSettings { max_cells: 10_000, ..Default::default() };
        let g = RouteGrid::build([0.0, 0.0], [1000.0, 1000.0], &[], &s);
        assert!((g.cell() - 10.0).abs() < 1e-9);
        assert!(matches!(g.plan([50.0, 50.0], [950.0, 950.0], &s), RouteOutcome::Found(_)));
    }

    #[test]
    fn settings_are_validated() {
        assert!(RouteSettings::default().validate().is_ok());
        let e = RouteSettings { cell: 0.0, ..Default::default() }.validate().unwrap_err();
        assert!(e.to_string().contains("route.cell"), "{e}");
        assert!(RouteSettings { narrow_penalty: f64::NAN, ..Default::default() }.validate().is_err());
    }
}
