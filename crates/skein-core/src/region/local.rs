//! One agent's obstacle-free region from its own view (Sect. 4.1, first step of Algorithm 1).
//!
//! Seeding as the paper's framework needs it: every agent grows its region from the *same* seed
//! — the virtual leader's position at the cycle's start, which every agent computes identically —
//! optionally with a second seed ahead along the leader's plan (its position at the end of the
//! horizon), so that the intersection of all regions holds the seed. The domain is the world's
//! bounds intersected with the polytope inscribed in the agent's field of view: nothing outside
//! what the agent has seen is claimed free.
//!
//! In position-time (D = 4) time is measured from the sensing instant: the domain is
//! (bounds ∩ field of view) × [0, τ], a seen obstacle moving with velocity v is its sweep over
//! [0, τ] ([`super::sweep`]), and the seeds are (p₀(t₀), 0) and optionally (p₀(t₀ + τ), τ).

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use super::iris::{iris, IrisError, IrisOptions, Region};
use super::sensing::{inscribed_fov, SensorView};
use super::{sweep, Obstacle};
use crate::dynamics::Vec3;
use crate::geometry::{HPolytope, VPolytope};

/// Space of the regions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum RegionSpace {
    /// 3-D regions in space (static obstacles; moving ones at their sensed position).
    Space,
    /// 4-D regions in position-time over the horizon `tau` (s).
    PositionTime {
        /// Horizon τ, s.
        tau: f64,
    },
}

/// What an agent needs to grow its regions (static scenario data).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionSpec {
    /// 3-D or 4-D.
    pub space: RegionSpace,
    /// World bounds, lower corner, m.
    pub bounds_min: Vec3,
    /// World bounds, upper corner, m.
    pub bounds_max: Vec3,
    /// Field-of-view radius, m.
    pub fov_radius: f64,
    /// IRIS options.
    pub iris: IrisOptions,
}

impl RegionSpec {
    /// The spatial domain of an agent at `origin` (m): bounds ∩ inscribed field of view.
    pub fn domain_3d(&self, origin: &Vec3) -> HPolytope<3> {
        HPolytope::from_box(&self.bounds_min, &self.bounds_max).intersect(&inscribed_fov(origin, self.fov_radius))
    }
}

/// The 3-D obstacles of a view: clipped polytopes and single points.
pub fn view_obstacles_3d(view: &SensorView) -> Vec<Obstacle<3>> {
    let mut out: Vec<Obstacle<3>> = view.obstacles.iter().map(|o| o.shape.clone()).collect();
    out.extend(view.points.iter().map(|p| Obstacle { hull: VPolytope::new(vec![*p]), faces: None }));
    out
}

/// The 4-D obstacles of a view over [0, τ]: sweeps of the seen obstacles and of the points.
pub fn view_obstacles_4d(view: &SensorView, tau: f64) -> Vec<Obstacle<4>> {
    let mut out: Vec<Obstacle<4>> = view.obstacles.iter().map(|o| sweep(&o.shape, &o.velocity, tau)).collect();
    out.extend(
        view.points
            .iter()
            .map(|p| sweep(&Obstacle { hull: VPolytope::new(vec![*p]), faces: None }, &Vec3::zeros(), tau)),
    );
    out
}

/// A grown local region in either space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LocalRegion {
    /// 3-D.
    D3(Region<3>),
    /// 4-D position-time.
    D4(Region<4>),
}

/// Grows the region of the agent that produced `view` around the leader's position `seed`
/// (m); `ahead` is the optional second seed (the leader's position at the end of the horizon),
/// used only when the whole segment to it is free of what this agent sees — otherwise the
/// region is grown from `seed` alone (the returned flag says which).
pub fn grow(
    spec: &RegionSpec,
    view: &SensorView,
    seed: &Vec3,
    ahead: Option<&Vec3>,
) -> Result<(LocalRegion, bool), IrisError> {
    let domain3 = spec.domain_3d(&view.origin);
    match spec.space {
        RegionSpace::Space => {
            let obs = view_obstacles_3d(view);
            if let Some(q) = ahead.filter(|q| domain3.contains(q, 0.0)) {
                if let Ok(r) = iris(&domain3, &obs, &[*seed, *q], &spec.iris) {
                    return Ok((LocalRegion::D3(r), true));
                }
            }
            Ok((LocalRegion::D3(iris(&domain3, &obs, &[*seed], &spec.iris)?), false))
        }
        RegionSpace::PositionTime { tau } => {
            let mut domain = HPolytope::<4>::new(Vec::new(), Vec::new());
            for (a, b) in domain3.a.iter().zip(&domain3.b) {
                domain.push(Vector4::new(a.x, a.y, a.z, 0.0), *b);
            }
            domain.push(Vector4::new(0.0, 0.0, 0.0, 1.0), tau);
            domain.push(Vector4::new(0.0, 0.0, 0.0, -1.0), 0.0);
            let obs = view_obstacles_4d(view, tau);
            let s0 = Vector4::new(seed.x, seed.y, seed.z, 0.0);
            if let Some(q) = ahead.filter(|q| domain3.contains(q, 0.0)) {
                let s1 = Vector4::new(q.x, q.y, q.z, tau);
                if let Ok(r) = iris(&domain, &obs, &[s0, s1], &spec.iris) {
                    return Ok((LocalRegion::D4(r), true));
                }
            }
            Ok((LocalRegion::D4(iris(&domain, &obs, &[s0], &spec.iris)?), false))
        }
    }
}
