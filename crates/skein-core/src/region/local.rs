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
    /// Obstacles are grown by this distance before IRIS (m; the vehicle radius), so that the
    /// region is one for the vehicle's *centre*: a face offset by d for obstacles given by
    /// faces, a cube of half-side d around each vertex otherwise — both contain the obstacle's
    /// Minkowski sum with the ball of radius d (conservative, exact on faces).
    #[serde(default)]
    pub inflate: f64,
}

/// An obstacle grown by `d` (m): see [`RegionSpec::inflate`].
pub fn inflate(o: &Obstacle<3>, d: f64) -> Obstacle<3> {
    if d <= 0.0 {
        return o.clone();
    }
    if let Some(f) = &o.faces {
        let grown = HPolytope::new(f.a.clone(), f.a.iter().zip(&f.b).map(|(a, b)| b + d * a.norm()).collect());
        let v = grown.vertices();
        if v.len() >= 4 {
            return Obstacle { hull: VPolytope::new(v), faces: Some(grown) };
        }
    }
    let mut v = Vec::with_capacity(8 * o.hull.vertices.len());
    for p in &o.hull.vertices {
        for k in 0..8 {
            let s = |b: usize| if k & (1 << b) != 0 { d } else { -d };
            v.push(p + Vec3::new(s(0), s(1), s(2)));
        }
    }
    Obstacle { hull: VPolytope::new(v), faces: None }
}

impl RegionSpec {
    /// The spatial domain of an agent at `origin` (m): bounds ∩ inscribed field of view, both
    /// pulled in by [`Self::inflate`].
    pub fn domain_3d(&self, origin: &Vec3) -> HPolytope<3> {
        let d = Vec3::repeat(self.inflate.max(0.0));
        let fov = inscribed_fov(origin, self.fov_radius);
        // For the vehicle's centre: the bounds and the edge of what was seen pulled in by d.
        let fov = if self.inflate > 0.0 { fov.shrunk_by(self.inflate) } else { fov };
        HPolytope::from_box(&(self.bounds_min + d), &(self.bounds_max - d)).intersect(&fov)
    }
}

/// The 3-D obstacles of a view: clipped polytopes and single points.
pub fn view_obstacles_3d(view: &SensorView, d: f64) -> Vec<Obstacle<3>> {
    let mut out: Vec<Obstacle<3>> = view.obstacles.iter().map(|o| inflate(&o.shape, d)).collect();
    out.extend(view.points.iter().map(|p| inflate(&Obstacle { hull: VPolytope::new(vec![*p]), faces: None }, d)));
    out
}

/// The 4-D obstacles of a view over [0, τ]: sweeps of the seen obstacles and of the points.
pub fn view_obstacles_4d(view: &SensorView, tau: f64, d: f64) -> Vec<Obstacle<4>> {
    let mut out: Vec<Obstacle<4>> =
        view.obstacles.iter().map(|o| sweep(&inflate(&o.shape, d), &o.velocity, tau)).collect();
    out.extend(
        view.points.iter().map(|p| {
            sweep(&inflate(&Obstacle { hull: VPolytope::new(vec![*p]), faces: None }, d), &Vec3::zeros(), tau)
        }),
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
/// (m). `ahead` is an optional second seed (where the leader is heading), pulled back into the
/// agent's domain; `formation` are optional further seeds (the current formation's slots), so
/// that the region holds the formation where it is. IRIS keeps the hull of its seeds inside the
/// region, which fails when that hull meets an obstacle, so the seed sets are tried in the
/// order {seed, formation, ahead}, {seed, ahead}, {seed, formation}, {seed}; the flag returned
/// says whether `ahead` was kept. Looking ahead comes before keeping the formation: a region
/// that holds the formation but not the way on would hide a corridor the formation cannot pass.
pub fn grow(
    spec: &RegionSpec,
    view: &SensorView,
    seed: &Vec3,
    ahead: Option<&Vec3>,
    formation: &[Vec3],
) -> Result<(LocalRegion, bool), IrisError> {
    let domain3 = spec.domain_3d(&view.origin);
    // An ahead seed beyond what this agent sees is pulled back along the segment to just inside
    // its domain (an agent at the back of a formation sees less far ahead).
    let clamped = ahead.and_then(|q| {
        let d = q - seed;
        let mut t = 1.0f64;
        for (a, b) in domain3.a.iter().zip(&domain3.b) {
            let ad = a.dot(&d);
            if ad > 0.0 {
                t = t.min((b - a.dot(seed)) / ad);
            }
        }
        (t > 0.0 && domain3.contains(seed, 0.0)).then(|| seed + d * (0.999 * t).min(1.0))
    });
    let formation: Vec<Vec3> =
        if formation.iter().all(|p| domain3.contains(p, 0.0)) { formation.to_vec() } else { Vec::new() };
    let ahead: Vec<Vec3> = clamped.filter(|q| domain3.contains(q, 0.0)).into_iter().collect();
    let mut sets: Vec<(Vec<Vec3>, bool)> = Vec::with_capacity(4);
    for (f, a) in [(true, true), (false, true), (true, false), (false, false)] {
        if (f && formation.is_empty()) || (a && ahead.is_empty()) {
            continue;
        }
        let mut v = vec![*seed];
        if f {
            v.extend_from_slice(&formation);
        }
        if a {
            v.extend_from_slice(&ahead);
        }
        if !sets.iter().any(|(w, _)| *w == v) {
            sets.push((v, a));
        }
    }
    let last = sets.len() - 1;
    match spec.space {
        RegionSpace::Space => {
            let obs = view_obstacles_3d(view, spec.inflate);
            for (k, (v, a)) in sets.iter().enumerate() {
                match iris(&domain3, &obs, v, &spec.iris) {
                    Ok(r) => return Ok((LocalRegion::D3(r), *a)),
                    Err(e) if k == last => return Err(e),
                    Err(_) => {}
                }
            }
            unreachable!("the last seed set returns")
        }
        RegionSpace::PositionTime { tau } => {
            let mut domain = HPolytope::<4>::new(Vec::new(), Vec::new());
            for (a, b) in domain3.a.iter().zip(&domain3.b) {
                domain.push(Vector4::new(a.x, a.y, a.z, 0.0), *b);
            }
            domain.push(Vector4::new(0.0, 0.0, 0.0, 1.0), tau);
            domain.push(Vector4::new(0.0, 0.0, 0.0, -1.0), 0.0);
            let obs = view_obstacles_4d(view, tau, spec.inflate);
            for (k, (v, a)) in sets.iter().enumerate() {
                // The formation's slots now (t = 0); the ahead point at the end of the horizon.
                let n = v.len();
                let v4: Vec<Vector4<f64>> = v
                    .iter()
                    .enumerate()
                    .map(|(i, p)| Vector4::new(p.x, p.y, p.z, if *a && i == n - 1 { tau } else { 0.0 }))
                    .collect();
                match iris(&domain, &obs, &v4, &spec.iris) {
                    Ok(r) => return Ok((LocalRegion::D4(r), *a)),
                    Err(e) if k == last => return Err(e),
                    Err(_) => {}
                }
            }
            unreachable!("the last seed set returns")
        }
    }
}
