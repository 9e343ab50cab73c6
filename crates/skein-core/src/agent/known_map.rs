//! What the agent has seen of the world, kept beyond its field of view, and what its neighbours
//! told it they have seen: the map its routes are planned on ([`crate::planner::route`]).
//!
//! Each static obstacle the sensor reports (clipped to the field of view) is kept as the convex
//! hull of every footprint seen of it (its vertices projected on the horizontal plane) with the
//! heights it spans. The obstacle is convex, so this hull never exceeds its true footprint and
//! grows towards it as more of it is seen. A view changes the map only where it adds a point
//! more than [`GROW_TOLERANCE`] outside the kept hull (a few centimetres are below the route
//! grid's cell and not worth a message). Moving obstacles are left to the local planners (a
//! static map cannot hold them).
//!
//! **Shared** (issue 16, item 2): every change — seen or heard — is queued once for the
//! neighbours; the agent sends at most [`MAP_BATCH`] queued obstacles per epoch in a
//! [`Payload::Map`](crate::message::Payload::Map) message, and a received obstacle is merged
//! (the hull of both) and queued again only if it changed the map. So new observations flood the
//! graph, each link carries each change about once, and after a few epochs every agent holds the
//! same obstacles. Decisions never rest on the maps being equal: the leader's route travels in
//! the proposal with its plan.
//!
//! Bounded in memory: at most [`MAP_ENTRIES`] obstacles of at most [`HULL_POINTS`] points each.
//! An obstacle beyond the bound replaces the kept one farthest from the vehicle (it is the one
//! least likely to be on the way soon), and the agent reports `map_trimmed`.

use std::collections::{BTreeMap, BTreeSet};

use crate::dynamics::Vec3;
use crate::message::MapEntry;
use crate::planner::route::{convex_hull, distance_to, Footprint};
use crate::region::sensing::SensorView;

/// Most obstacles kept.
pub const MAP_ENTRIES: usize = 4096;
/// Most hull points per obstacle (a longer hull keeps every other point: a smaller hull, still
/// inside the obstacle).
pub const HULL_POINTS: usize = 64;
/// Most obstacles sent per epoch.
pub const MAP_BATCH: usize = 16;
/// A new point changes an obstacle's hull only this far outside it, m.
pub const GROW_TOLERANCE: f64 = 0.03;
/// Largest coordinate accepted from a neighbour, m.
const FAR: f64 = 1e6;

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    hull: Vec<[f64; 2]>,
    z: (f64, f64),
    /// The map version of the last change.
    stamp: u64,
}

/// The obstacles an agent has seen or heard of (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KnownMap {
    entries: BTreeMap<usize, Entry>,
    version: u64,
    /// The version at which an obstacle was last dropped (a grid built before must be rebuilt).
    dropped_at: u64,
    /// Changed obstacles not yet sent to the neighbours.
    outgoing: BTreeSet<usize>,
    /// Where the vehicle was at the last view, m (what "farthest" is measured from).
    here: Vec3,
    /// The last view's radius, m.
    view_radius: f64,
}

/// Why a neighbour's map entry was not merged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapReject {
    /// A coordinate is not finite or beyond 10⁶ m, or the heights are reversed.
    NotFinite,
    /// No points, or more than [`HULL_POINTS`].
    BadHull,
}

impl KnownMap {
    /// Adds what `view` shows. Returns how many kept obstacles were dropped to stay within
    /// [`MAP_ENTRIES`].
    pub fn observe(&mut self, view: &SensorView) -> usize {
        let mut dropped = 0;
        self.here = view.origin;
        self.view_radius = if view.radius.is_finite() { view.radius.max(0.0) } else { 0.0 };
        for o in view.obstacles.iter().filter(|o| o.velocity.norm() == 0.0) {
            let v = &o.shape.hull.vertices;
            if v.is_empty() || v.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
                continue;
            }
            let z = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| (a.0.min(p.z), a.1.max(p.z)));
            let pts: Vec<[f64; 2]> = v.iter().map(|p| [p.x, p.y]).collect();
            dropped += self.add(o.source, &pts, z);
        }
        dropped
    }

    /// Merges a neighbour's entry (checked first: nothing from outside is trusted). Returns how
    /// many kept obstacles were dropped for it, or why it was refused.
    pub fn merge(&mut self, e: &MapEntry) -> Result<usize, MapReject> {
        Self::check(e)?;
        let pts: Vec<[f64; 2]> = e.hull.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
        Ok(self.add(e.source as usize, &pts, (e.z[0], e.z[1])))
    }

    /// Whether a neighbour's entry may be merged.
    pub fn check(e: &MapEntry) -> Result<(), MapReject> {
        let ok = |v: f64| v.is_finite() && v.abs() <= FAR;
        if e.hull.is_empty() || e.hull.len() > HULL_POINTS {
            return Err(MapReject::BadHull);
        }
        if !(ok(e.z[0]) && ok(e.z[1]) && e.z[0] <= e.z[1] && e.hull.iter().flatten().all(|&c| ok(c as f64))) {
            return Err(MapReject::NotFinite);
        }
        Ok(())
    }

    /// Grows obstacle `source` by `pts` and the heights `z`, if that adds enough (module docs).
    fn add(&mut self, source: usize, pts: &[[f64; 2]], z: (f64, f64)) -> usize {
        let (hull, z) = match self.entries.get(&source) {
            Some(e) => {
                let grows = pts.iter().any(|&q| distance_to(&e.hull, q) > GROW_TOLERANCE)
                    || z.0 < e.z.0 - GROW_TOLERANCE
                    || z.1 > e.z.1 + GROW_TOLERANCE;
                if !grows {
                    return 0;
                }
                let mut all = e.hull.clone();
                all.extend_from_slice(pts);
                (convex_hull(&all), (e.z.0.min(z.0), e.z.1.max(z.1)))
            }
            None => (convex_hull(pts), z),
        };
        let mut hull = hull;
        while hull.len() > HULL_POINTS {
            hull = hull.iter().step_by(2).copied().collect();
        }
        if hull.is_empty() {
            return 0;
        }
        let mut dropped = 0;
        self.version += 1;
        if !self.entries.contains_key(&source) && self.entries.len() >= MAP_ENTRIES {
            if let Some(far) = self.farthest(&self.here) {
                self.entries.remove(&far);
                self.outgoing.remove(&far);
                self.dropped_at = self.version;
                dropped += 1;
            }
        }
        self.entries.insert(source, Entry { hull, z, stamp: self.version });
        self.outgoing.insert(source);
        dropped
    }

    fn farthest(&self, p: &Vec3) -> Option<usize> {
        let d = |e: &Entry| {
            let c = e.hull.iter().fold([0.0, 0.0], |a, q| [a[0] + q[0], a[1] + q[1]]);
            let n = e.hull.len().max(1) as f64;
            (c[0] / n - p.x).powi(2) + (c[1] / n - p.y).powi(2)
        };
        self.entries.iter().max_by(|a, b| d(a.1).total_cmp(&d(b.1))).map(|(k, _)| *k)
    }

    /// Takes up to [`MAP_BATCH`] changed obstacles to send (the nearest to the vehicle first:
    /// they are the ones the neighbours need soonest). Empty when nothing changed.
    pub fn take_outgoing(&mut self) -> Vec<MapEntry> {
        if self.outgoing.is_empty() {
            return Vec::new();
        }
        let at = self.here;
        let d = |e: &Entry| {
            e.hull.iter().map(|q| (q[0] - at.x).powi(2) + (q[1] - at.y).powi(2)).fold(f64::INFINITY, f64::min)
        };
        let mut queued: Vec<(f64, usize)> =
            self.outgoing.iter().filter_map(|k| self.entries.get(k).map(|e| (d(e), *k))).collect();
        queued.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        queued.truncate(MAP_BATCH);
        queued
            .into_iter()
            .filter_map(|(_, k)| {
                self.outgoing.remove(&k);
                let e = self.entries.get(&k)?;
                Some(MapEntry {
                    source: k as u32,
                    z: [e.z.0, e.z.1],
                    hull: e.hull.iter().map(|p| [p[0] as f32, p[1] as f32]).collect(),
                })
            })
            .collect()
    }

    /// Whether the ball of radius `r` around `p` (m) lay wholly inside the last view: every
    /// obstacle there was seen, so the map is complete there.
    pub fn seen(&self, p: &Vec3, r: f64) -> bool {
        (p - self.here).norm() + r <= self.view_radius
    }

    /// The horizontal distance from `p` (m) to the nearest kept obstacle that reaches the
    /// altitude band [p.z − d, p.z + d], m (∞ when none).
    pub fn distance(&self, p: &Vec3, d: f64) -> f64 {
        self.entries
            .values()
            .filter(|e| e.z.0 <= p.z + d && e.z.1 >= p.z - d)
            .map(|e| distance_to(&e.hull, [p.x, p.y]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Changes so far (a route planned on an older version is outdated).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The version at which an obstacle was last dropped.
    pub fn dropped_at(&self) -> u64 {
        self.dropped_at
    }

    /// Obstacles kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The footprints of the obstacles that reach the altitude band [z − d, z + d] (m).
    pub fn footprints(&self, z: f64, d: f64) -> Vec<Footprint> {
        self.changed_since(0, z, d)
    }

    /// The footprints (as [`Self::footprints`]) of the obstacles changed after version `v`.
    pub fn changed_since(&self, v: u64, z: f64, d: f64) -> Vec<Footprint> {
        self.entries
            .values()
            .filter(|e| e.stamp > v && e.z.0 <= z + d && e.z.1 >= z - d)
            .map(|e| Footprint { points: e.hull.clone() })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::region::sensing::SeenObstacle;
    use crate::region::Obstacle;

    fn seen(source: usize, x0: f64, x1: f64, y0: f64, y1: f64, moving: bool) -> SeenObstacle {
        let mut v = Vec::new();
        for z in [0.0, 2.0] {
            for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
                v.push(Vec3::new(x, y, z));
            }
        }
        SeenObstacle {
            source,
            shape: Obstacle::from_vertices(v),
            velocity: if moving { Vec3::new(0.5, 0.0, 0.0) } else { Vec3::zeros() },
        }
    }

    fn view(obstacles: Vec<SeenObstacle>, at: Vec3) -> SensorView {
        SensorView { t: 0.0, origin: at, radius: 3.0, obstacles, points: Vec::new(), vehicles: Vec::new() }
    }

    #[test]
    fn pieces_of_one_obstacle_grow_its_hull_and_repeats_change_nothing() {
        let mut m = KnownMap::default();
        m.observe(&view(vec![seen(3, 0.0, 1.0, 0.0, 1.0, false)], Vec3::zeros()));
        let v1 = m.version();
        m.observe(&view(vec![seen(3, 0.0, 1.0, 0.0, 1.0, false)], Vec3::zeros()));
        assert_eq!(m.version(), v1, "nothing new");
        m.observe(&view(vec![seen(3, 1.0, 2.0, 0.0, 1.0, false)], Vec3::zeros()));
        assert!(m.version() > v1);
        assert_eq!(m.len(), 1);
        let f = m.footprints(1.0, 0.1);
        let xs: Vec<f64> = f[0].points.iter().map(|p| p[0]).collect();
        assert!(xs.contains(&0.0) && xs.contains(&2.0), "{:?}", f[0].points);
    }

    #[test]
    fn moving_obstacles_and_other_altitudes_are_not_on_the_map() {
        let mut m = KnownMap::default();
        m.observe(&view(vec![seen(1, 0.0, 1.0, 0.0, 1.0, true)], Vec3::zeros()));
        assert!(m.is_empty());
        m.observe(&view(vec![seen(2, 0.0, 1.0, 0.0, 1.0, false)], Vec3::zeros()));
        assert_eq!(m.footprints(1.0, 0.1).len(), 1);
        assert!(m.footprints(5.0, 0.1).is_empty(), "the obstacle ends at 2 m");
    }

    #[test]
    fn the_map_is_bounded_and_drops_the_farthest() {
        let mut m = KnownMap::default();
        let far: Vec<SeenObstacle> =
            (0..MAP_ENTRIES).map(|k| seen(k, 100.0 + k as f64, 100.5 + k as f64, 0.0, 0.5, false)).collect();
        assert_eq!(m.observe(&view(far, Vec3::zeros())), 0);
        assert_eq!(m.len(), MAP_ENTRIES);
        let near = seen(MAP_ENTRIES + 7, 1.0, 1.5, 0.0, 0.5, false);
        assert_eq!(m.observe(&view(vec![near], Vec3::zeros())), 1);
        assert_eq!(m.len(), MAP_ENTRIES);
        // The farthest (the last placed) went; the new one is kept.
        assert!(m.entries.contains_key(&(MAP_ENTRIES + 7)));
        assert!(!m.entries.contains_key(&(MAP_ENTRIES - 1)));
    }

    #[test]
    fn news_flood_once_and_merge_to_the_same_map() {
        // Agent a sees two obstacles; b hears of them from a; c from b. Each link carries each
        // change once; a repeat changes nothing and is not sent again.
        let (mut a, mut b, mut c) = (KnownMap::default(), KnownMap::default(), KnownMap::default());
        a.observe(&view(vec![seen(1, 0.0, 1.0, 0.0, 1.0, false), seen(2, 3.0, 4.0, 0.0, 1.0, false)], Vec3::zeros()));
        let news = a.take_outgoing();
        assert_eq!(news.len(), 2);
        assert!(a.take_outgoing().is_empty(), "sent once");
        for e in &news {
            assert_eq!(b.merge(e), Ok(0));
        }
        let relay = b.take_outgoing();
        assert_eq!(relay.len(), 2, "new to b: relayed");
        for e in &relay {
            c.merge(e).unwrap();
        }
        for e in &news {
            b.merge(e).unwrap();
        }
        assert!(b.take_outgoing().is_empty(), "a repeat is no news");
        let fp = |m: &KnownMap| m.footprints(1.0, 0.1).iter().map(|f| f.points.len()).collect::<Vec<_>>();
        assert_eq!(fp(&a), fp(&c));
        assert_eq!(a.len(), c.len());
        // A piece a small step outside the kept hull is below the tolerance: no change, no news.
        let v = a.version();
        a.observe(&view(vec![seen(1, 0.0, 1.01, 0.0, 1.0, false)], Vec3::zeros()));
        assert_eq!(a.version(), v);
        assert!(a.take_outgoing().is_empty());
    }

    #[test]
    fn hostile_map_entries_are_refused() {
        let mut m = KnownMap::default();
        let e = |hull: Vec<[f32; 2]>, z: [f64; 2]| MapEntry { source: 5, z, hull };
        assert_eq!(m.merge(&e(vec![], [0.0, 1.0])), Err(MapReject::BadHull));
        assert_eq!(m.merge(&e(vec![[0.0, 0.0]; HULL_POINTS + 1], [0.0, 1.0])), Err(MapReject::BadHull));
        assert_eq!(m.merge(&e(vec![[f32::NAN, 0.0]], [0.0, 1.0])), Err(MapReject::NotFinite));
        assert_eq!(m.merge(&e(vec![[1e7, 0.0]], [0.0, 1.0])), Err(MapReject::NotFinite));
        assert_eq!(m.merge(&e(vec![[0.0, 0.0]], [2.0, 1.0])), Err(MapReject::NotFinite), "heights reversed");
        assert!(m.is_empty());
        // Sources beyond the sensor's ids still count against the bound.
        for k in 0..(MAP_ENTRIES as u32 + 3) {
            let f = k as f32;
            m.merge(&MapEntry { source: u32::MAX - k, z: [0.0, 1.0], hull: vec![[f, 0.0], [f + 0.5, 0.0], [f, 0.5]] })
                .unwrap();
        }
        assert_eq!(m.len(), MAP_ENTRIES);
        assert!(m.dropped_at() > 0);
        assert!(m.take_outgoing().len() <= MAP_BATCH);
    }
}
