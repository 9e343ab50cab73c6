//! What the agent has seen of the world, kept beyond its field of view: the map its route is
//! planned on ([`crate::planner::route`]).
//!
//! Each static obstacle the sensor reports (clipped to the field of view) is kept as the convex
//! hull of every footprint seen of it (its vertices projected on the horizontal plane) with the
//! heights it spans. The obstacle is convex, so this hull never exceeds its true footprint and
//! grows towards it as more of it is seen; a new view changes the map only when it adds to a
//! hull. Moving obstacles are left to the local planners (a static map cannot hold them).
//!
//! Bounded in memory: at most [`MAP_ENTRIES`] obstacles of at most [`HULL_POINTS`] points each.
//! An obstacle seen beyond the bound replaces the kept one farthest from the vehicle (it is the
//! one least likely to be on the way soon), and the agent reports `map_trimmed`.

use std::collections::BTreeMap;

use crate::dynamics::Vec3;
use crate::planner::route::{convex_hull, Footprint};
use crate::region::sensing::SensorView;

/// Most obstacles kept.
pub const MAP_ENTRIES: usize = 4096;
/// Most hull points per obstacle (a longer hull keeps every other point: a smaller hull, still
/// inside the obstacle).
pub const HULL_POINTS: usize = 64;

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    hull: Vec<[f64; 2]>,
    z: (f64, f64),
}

/// The obstacles an agent has seen (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KnownMap {
    entries: BTreeMap<usize, Entry>,
    version: u64,
}

impl KnownMap {
    /// Adds what `view` shows. Returns how many kept obstacles were dropped to stay within
    /// [`MAP_ENTRIES`].
    pub fn observe(&mut self, view: &SensorView) -> usize {
        let mut dropped = 0;
        for o in view.obstacles.iter().filter(|o| o.velocity.norm() == 0.0) {
            let v = &o.shape.hull.vertices;
            if v.is_empty() || v.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
                continue;
            }
            let z = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| (a.0.min(p.z), a.1.max(p.z)));
            let mut pts: Vec<[f64; 2]> = v.iter().map(|p| [p.x, p.y]).collect();
            if let Some(e) = self.entries.get(&o.source) {
                pts.extend_from_slice(&e.hull);
            }
            let mut hull = convex_hull(&pts);
            while hull.len() > HULL_POINTS {
                hull = hull.iter().step_by(2).copied().collect();
            }
            let z = match self.entries.get(&o.source) {
                Some(e) => (e.z.0.min(z.0), e.z.1.max(z.1)),
                None => z,
            };
            let entry = Entry { hull, z };
            if self.entries.get(&o.source) == Some(&entry) {
                continue;
            }
            if !self.entries.contains_key(&o.source) && self.entries.len() >= MAP_ENTRIES {
                if let Some(far) = self.farthest(&view.origin) {
                    self.entries.remove(&far);
                    dropped += 1;
                }
            }
            self.entries.insert(o.source, entry);
            self.version += 1;
        }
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

    /// Changes so far (a route planned on an older version is outdated).
    pub fn version(&self) -> u64 {
        self.version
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
        self.entries
            .values()
            .filter(|e| e.z.0 <= z + d && e.z.1 >= z - d)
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
        SensorView { t: 0.0, origin: at, radius: 3.0, obstacles, points: Vec::new() }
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
}
