//! Sensing with a limited field of view (Sect. 2.2): each agent sees only what lies within the
//! sphere of radius R around itself, so different agents hold different obstacle maps — the
//! reason the regions are intersected distributively (Algorithm 1, [`super::common`]).
//!
//! What an agent sees of a polytope obstacle O is O clipped *conservatively*: intersected with a
//! 26-face polytope that contains the ball (faces with normals in {−1, 0, 1}³ at distance R), so
//! the clipped set is never smaller than O ∩ ball. Only the clip faces that cut O are added. A
//! moving obstacle is clipped with the radius R + ‖v‖τ, so that every part of it that can enter
//! the ball during the horizon τ is kept. Point clouds are the points within R.
//!
//! The agent's region lives inside what it has seen: its domain is the world's bounds
//! intersected with a 26-face polytope *inscribed* in the ball ([`inscribed_fov`]).
//!
//! Units: m, m/s, s.

use serde::{Deserialize, Serialize};

use super::Obstacle;
use crate::dynamics::{State, Vec3};
use crate::geometry::minnorm::min_norm_point;
use crate::geometry::{HPolytope, VPolytope};
use crate::graph::AgentId;

/// max ‖v‖ over the vertices of {x : nᵀx ≤ 1 for the 26 unit normals n of {−1,0,1}³ \ 0}:
/// scaling the offsets by 1/κ inscribes the polytope in the unit ball. κ = √(9 − 2√2 − 2√6),
/// at the vertex where the faces with normals (1,0,0), (1,1,0)/√2 and (1,1,1)/√3 meet.
pub const KAPPA: f64 = 1.128_092_810_759_581_8;

/// The 26 unit normals of {−1, 0, 1}³ \ {0}, in a fixed order.
pub fn fov_normals() -> impl Iterator<Item = Vec3> {
    (0..27).filter(|&k| k != 13).map(|k| {
        let v = Vec3::new((k % 3) as f64 - 1.0, ((k / 3) % 3) as f64 - 1.0, (k / 9) as f64 - 1.0);
        v / v.norm()
    })
}

/// A polytope containing the ball of radius `r` (m) around `c`: 26 faces at distance r.
pub fn circumscribed_fov(c: &Vec3, r: f64) -> HPolytope<3> {
    let mut h = HPolytope::new(Vec::with_capacity(26), Vec::with_capacity(26));
    for n in fov_normals() {
        h.push(n, n.dot(c) + r);
    }
    h
}

/// A polytope inside the ball of radius `r` (m) around `c`: 26 faces at distance r/κ.
pub fn inscribed_fov(c: &Vec3, r: f64) -> HPolytope<3> {
    let mut h = HPolytope::new(Vec::with_capacity(26), Vec::with_capacity(26));
    for n in fov_normals() {
        h.push(n, n.dot(c) + r / KAPPA);
    }
    h
}

/// An obstacle of the world: a convex polytope at time 0 moving with constant velocity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovingObstacle {
    /// The shape at t = 0 (with faces, so that it can be clipped), m.
    pub shape: Obstacle<3>,
    /// Constant velocity, m/s.
    pub velocity: Vec3,
}

/// One obstacle as an agent sees it at the sensing time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeenObstacle {
    /// Index of the world obstacle it comes from.
    pub source: usize,
    /// Its (clipped) shape at the sensing time, m.
    pub shape: Obstacle<3>,
    /// Its velocity, m/s.
    pub velocity: Vec3,
}

/// What one agent sees at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorView {
    /// Sensing time, s.
    pub t: f64,
    /// The sensor's position, m.
    pub origin: Vec3,
    /// Field-of-view radius, m.
    pub radius: f64,
    /// Polytope obstacles that meet the field of view, clipped.
    pub obstacles: Vec<SeenObstacle>,
    /// Points of point-cloud obstacles within the field of view, m.
    pub points: Vec<Vec3>,
    /// Team vehicles within the field of view, as the agent's sensors (or an external tracker:
    /// motion capture, the failsafes' reports) measure them at the sensing time. They tell where
    /// a vehicle is whose own messages do not arrive (docs/network.md, rule 3).
    pub vehicles: Vec<SeenVehicle>,
}

/// A team vehicle as another agent's sensor sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeenVehicle {
    /// Whose vehicle it is.
    pub id: AgentId,
    /// Its state at the sensing time: position m, velocity m/s, acceleration m/s².
    pub state: State,
}

/// The vehicles of `team` (id and state, world frame) within `radius` (m) of `origin`, except
/// `me`'s own, in the team's order: what a sensor with that field of view sees of the team.
pub fn sense_vehicles<'a>(
    team: impl IntoIterator<Item = (AgentId, &'a State)>,
    me: AgentId,
    origin: &Vec3,
    radius: f64,
) -> Vec<SeenVehicle> {
    team.into_iter()
        .filter(|(id, x)| *id != me && (x.p - origin).norm() <= radius)
        .map(|(id, x)| SeenVehicle { id, state: *x })
        .collect()
}

/// What an agent at `origin` (m) with field-of-view radius `radius` (m) sees at time `t` (s),
/// for regions over a horizon of `horizon` s. `points` is the world's static point cloud.
pub fn sense(
    obstacles: &[MovingObstacle],
    points: &[Vec3],
    t: f64,
    origin: &Vec3,
    radius: f64,
    horizon: f64,
) -> SensorView {
    let mut seen = Vec::new();
    for (k, o) in obstacles.iter().enumerate() {
        let shift = o.velocity * t;
        let rel: Vec<Vec3> = o.shape.hull.vertices.iter().map(|v| v + shift - origin).collect();
        if rel.is_empty() || min_norm_point(&rel).distance > radius {
            continue;
        }
        let verts: Vec<Vec3> = o.shape.hull.vertices.iter().map(|v| v + shift).collect();
        let faces = o
            .shape
            .faces
            .as_ref()
            .map(|f| HPolytope::new(f.a.clone(), f.a.iter().zip(&f.b).map(|(a, b)| b + a.dot(&shift)).collect()));
        let shape = match faces {
            None => Obstacle { hull: VPolytope::new(verts), faces: None },
            Some(f) => {
                let clip_r = radius + o.velocity.norm() * horizon;
                let clip = circumscribed_fov(origin, clip_r);
                let mut cut = f.clone();
                for (a, b) in clip.a.iter().zip(&clip.b) {
                    if verts.iter().any(|v| a.dot(v) > *b) {
                        cut.push(*a, *b);
                    }
                }
                if cut.faces() == f.faces() {
                    Obstacle { hull: VPolytope::new(verts), faces: Some(f) }
                } else {
                    Obstacle { hull: VPolytope::new(cut.vertices()), faces: Some(cut) }
                }
            }
        };
        seen.push(SeenObstacle { source: k, shape, velocity: o.velocity });
    }
    let pts = points.iter().filter(|p| (*p - origin).norm() <= radius).copied().collect();
    SensorView { t, origin: *origin, radius, obstacles: seen, points: pts, vehicles: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kappa_inscribes_the_fov_polytope() {
        let v = inscribed_fov(&Vec3::zeros(), 1.0).vertices();
        let max = v.iter().map(|p| p.norm()).fold(0.0, f64::max);
        assert!((max - 1.0).abs() < 1e-12, "{max:.17}");
        // The circumscribed one contains the unit ball: every face at distance 1.
        let c = circumscribed_fov(&Vec3::zeros(), 1.0);
        assert!(c.contains_ball(&Vec3::zeros(), 1.0, 1e-12));
    }

    fn rnd(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Clipping is conservative: every point of O within the field of view is in the clipped O,
    /// and nothing of the clipped O lies outside O.
    #[test]
    fn clipping_never_loses_the_part_in_range() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        for _case in 0..200 {
            let lo = Vec3::new(rnd(&mut s) * 4.0 - 2.0, rnd(&mut s) * 4.0 - 2.0, rnd(&mut s) * 2.0 - 1.0);
            let hi = lo + Vec3::new(0.2 + rnd(&mut s) * 3.0, 0.2 + rnd(&mut s) * 3.0, 0.2 + rnd(&mut s) * 2.0);
            let o = MovingObstacle { shape: Obstacle::from_box(&lo, &hi), velocity: Vec3::zeros() };
            let origin = Vec3::new(rnd(&mut s) * 2.0 - 1.0, rnd(&mut s) * 2.0 - 1.0, 0.0);
            let r = 0.5 + rnd(&mut s) * 2.0;
            let view = sense(std::slice::from_ref(&o), &[], 0.0, &origin, r, 2.0);
            let full = o.shape.faces.as_ref().unwrap();
            let dist = min_norm_point(&o.shape.hull.vertices.iter().map(|v| v - origin).collect::<Vec<_>>()).distance;
            assert_eq!(view.obstacles.len(), usize::from(dist <= r));
            let Some(seen) = view.obstacles.first() else { continue };
            let clipped = seen.shape.faces.as_ref().unwrap();
            for _ in 0..200 {
                let p = Vec3::new(
                    lo.x + rnd(&mut s) * (hi.x - lo.x),
                    lo.y + rnd(&mut s) * (hi.y - lo.y),
                    lo.z + rnd(&mut s) * (hi.z - lo.z),
                );
                if (p - origin).norm() <= r {
                    assert!(clipped.contains(&p, 1e-9), "in-range point lost");
                }
            }
            for v in &seen.shape.hull.vertices {
                assert!(full.contains(v, 1e-9), "clipped vertex outside the obstacle");
                assert!(clipped.contains(v, 1e-9));
            }
        }
    }

    #[test]
    fn point_clouds_and_moving_obstacles() {
        let pts = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)];
        let o = MovingObstacle {
            shape: Obstacle::from_box(&Vec3::new(5.0, -0.5, 0.0), &Vec3::new(6.0, 0.5, 1.0)),
            velocity: Vec3::new(-1.0, 0.0, 0.0),
        };
        let v0 = sense(std::slice::from_ref(&o), &pts, 0.0, &Vec3::zeros(), 2.0, 1.0);
        assert_eq!(v0.points.len(), 1);
        assert!(v0.obstacles.is_empty(), "5 m away at t = 0");
        // At t = 3.5 the box spans x ∈ [1.5, 2.5]: seen, and clipped with R + ‖v‖τ = 3 m.
        let v1 = sense(std::slice::from_ref(&o), &pts, 3.5, &Vec3::zeros(), 2.0, 1.0);
        assert_eq!(v1.obstacles.len(), 1);
        let seen = &v1.obstacles[0].shape;
        assert!(seen.hull.vertices.iter().all(|v| v.x >= 1.5 - 1e-12 && v.x <= 2.5 + 1e-12));
        assert_eq!(v1.obstacles[0].velocity, o.velocity);
    }
}
