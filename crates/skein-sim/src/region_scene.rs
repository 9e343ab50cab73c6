//! Region scenes: the peer-comparison format `convex-region-boxes/v1` of
//! `../shared/peers/drake_iris` (copies in `scenarios/regions/`), and growing one IRIS region per
//! seed with the measurements the comparison needs.
//!
//! ```json
//! {"format": "convex-region-boxes/v1", "name": "box6_3d", "dim": 3,
//!  "domain": {"min": [..], "max": [..]}, "obstacles": [{"min": [..], "max": [..]}, ..],
//!  "seed_points": [[..], ..]}
//! ```
//!
//! In 4-D the fourth coordinate is time (s); obstacles are boxes in position-time.

use std::path::{Path, PathBuf};

use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use skein_core::geometry::{Ellipsoid, HPolytope};
use skein_core::region::iris::{iris, IrisError, IrisOptions, Region};
use skein_core::region::Obstacle;
use thiserror::Error;

use crate::scenario::ScenarioError;

/// The only format version understood.
pub const SCENE_FORMAT: &str = "convex-region-boxes/v1";

/// A problem with a scene file (the same file/field/value errors as scenario files) or with
/// growing its regions.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The file cannot be read, is not valid JSON for the schema, or holds a bad value.
    #[error(transparent)]
    Input(#[from] ScenarioError),
    /// IRIS refused a seed (outside the domain, inside an obstacle, …).
    #[error("{path}: seed_points[{seed}]: {source}")]
    Region {
        /// The file.
        path: PathBuf,
        /// Seed index.
        seed: usize,
        /// Why.
        source: IrisError,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    min: Vec<f64>,
    max: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    format: String,
    name: String,
    dim: usize,
    #[serde(default)]
    rng_seed: Option<u64>,
    domain: RawBox,
    #[serde(default)]
    notes: Option<String>,
    obstacles: Vec<RawBox>,
    seed_points: Vec<Vec<f64>>,
}

/// A validated scene in D dimensions.
#[derive(Debug, Clone)]
pub struct Scene<const D: usize> {
    /// Name.
    pub name: String,
    /// Domain box.
    pub domain: HPolytope<D>,
    /// Obstacles as boxes (vertices and faces).
    pub obstacles: Vec<Obstacle<D>>,
    /// Obstacles as boxes (face form), for the overlap measurement.
    pub obstacle_faces: Vec<HPolytope<D>>,
    /// Seeds.
    pub seeds: Vec<SVector<f64, D>>,
}

/// A scene of either dimension.
#[derive(Debug, Clone)]
pub enum AnyScene {
    /// 3-D.
    D3(Scene<3>),
    /// 4-D position-time.
    D4(Scene<4>),
}

impl AnyScene {
    /// Scene name.
    pub fn name(&self) -> &str {
        match self {
            AnyScene::D3(s) => &s.name,
            AnyScene::D4(s) => &s.name,
        }
    }
}

fn vec_of<const D: usize>(path: &Path, field: &str, v: &[f64]) -> Result<SVector<f64, D>, SceneError> {
    if v.len() != D {
        return Err(ScenarioError::Invalid {
            path: path.into(),
            field: field.into(),
            message: format!("has {} coordinates, dim is {D}", v.len()),
        }
        .into());
    }
    for (k, c) in v.iter().enumerate() {
        if !c.is_finite() {
            return Err(ScenarioError::Invalid {
                path: path.into(),
                field: format!("{field}[{k}]"),
                message: format!("must be finite, got {c}"),
            }
            .into());
        }
    }
    Ok(SVector::<f64, D>::from_column_slice(v))
}

fn box_of<const D: usize>(
    path: &Path,
    field: &str,
    b: &RawBox,
) -> Result<(SVector<f64, D>, SVector<f64, D>), SceneError> {
    let lo = vec_of::<D>(path, &format!("{field}.min"), &b.min)?;
    let hi = vec_of::<D>(path, &format!("{field}.max"), &b.max)?;
    for k in 0..D {
        if lo[k] >= hi[k] {
            return Err(ScenarioError::Invalid {
                path: path.into(),
                field: format!("{field}.max[{k}]"),
                message: format!(
                    "must exceed min[{k}] = {} (a box needs positive extent on every axis), got {}",
                    lo[k], hi[k]
                ),
            }
            .into());
        }
    }
    Ok((lo, hi))
}

fn build<const D: usize>(path: &Path, raw: &RawScene) -> Result<Scene<D>, SceneError> {
    let (dlo, dhi) = box_of::<D>(path, "domain", &raw.domain)?;
    let mut obstacles = Vec::new();
    let mut obstacle_faces = Vec::new();
    for (k, o) in raw.obstacles.iter().enumerate() {
        let (lo, hi) = box_of::<D>(path, &format!("obstacles[{k}]"), o)?;
        obstacles.push(Obstacle::from_box(&lo, &hi));
        obstacle_faces.push(HPolytope::from_box(&lo, &hi));
    }
    if raw.seed_points.is_empty() {
        return Err(ScenarioError::Invalid {
            path: path.into(),
            field: "seed_points".into(),
            message: "is empty".into(),
        }
        .into());
    }
    let seeds = raw
        .seed_points
        .iter()
        .enumerate()
        .map(|(k, s)| vec_of::<D>(path, &format!("seed_points[{k}]"), s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Scene { name: raw.name.clone(), domain: HPolytope::from_box(&dlo, &dhi), obstacles, obstacle_faces, seeds })
}

/// Parses a scene from JSON text; `path` is used in messages.
pub fn parse_scene(text: &str, path: &Path) -> Result<AnyScene, SceneError> {
    let raw: RawScene = serde_json::from_str(text).map_err(|e| {
        let what = e.to_string().split(" at line").next().unwrap_or_default().to_string();
        // A file that is not JSON at all (e.g. a scenario's TOML) gets told what is expected.
        let not_json = e.is_syntax() && !text.trim_start().starts_with('{');
        ScenarioError::Parse {
            path: path.into(),
            line: e.line(),
            column: e.column(),
            message: if not_json {
                format!("{what}: a region scene is a JSON object (format {SCENE_FORMAT:?}, see docs/regions.md); scenario TOML files go to `skein run` or `skein check`")
            } else {
                what
            },
        }
    })?;
    let _ = (&raw.rng_seed, &raw.notes);
    if raw.format != SCENE_FORMAT {
        return Err(ScenarioError::Invalid {
            path: path.into(),
            field: "format".into(),
            message: format!("expected {SCENE_FORMAT:?}, got {:?}", raw.format),
        }
        .into());
    }
    match raw.dim {
        3 => Ok(AnyScene::D3(build::<3>(path, &raw)?)),
        4 => Ok(AnyScene::D4(build::<4>(path, &raw)?)),
        d => Err(ScenarioError::Invalid {
            path: path.into(),
            field: "dim".into(),
            message: format!("must be 3 or 4, got {d}"),
        }
        .into()),
    }
}

/// Reads a scene file.
pub fn read_scene(path: &Path) -> Result<AnyScene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: path.into(), source })?;
    parse_scene(&text, path)
}

/// What is reported for one seed's region (the `skein region --json` schema).
#[derive(Debug, Clone, Serialize)]
pub struct RegionReport {
    /// Seed index in the scene.
    pub seed_index: usize,
    /// The seed.
    pub seed: Vec<f64>,
    /// Face normals (rows), after redundancy removal, unit length.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Offsets.
    pub b: Vec<f64>,
    /// Ellipsoid shape matrix L (rows), E = {L u + d : ‖u‖ ≤ 1}.
    pub ellipsoid_l: Vec<Vec<f64>>,
    /// Ellipsoid centre d.
    pub ellipsoid_d: Vec<f64>,
    /// Ellipsoid volume (m³, or m³·s in 4-D).
    pub ellipsoid_volume: f64,
    /// Faces after redundancy removal.
    pub faces: usize,
    /// Faces before redundancy removal.
    pub faces_raw: usize,
    /// Whether the seed satisfies every face.
    pub seed_inside: bool,
    /// max(Ax − b) at the seed (≤ 0 inside).
    pub seed_violation: f64,
    /// Largest overlap with any obstacle: the radius of the largest ball inside region ∩
    /// obstacle (0 when they only touch or are apart), by exact LP.
    pub max_overlap: f64,
    /// IRIS iterations.
    pub iterations: usize,
    /// Median CPU time of one region (s·10⁻³), filled by the caller.
    pub cpu_ms: f64,
}

impl<const D: usize> Scene<D> {
    /// Grows the region of seed `k` (the seed is the only required point).
    pub fn grow(&self, k: usize, options: &IrisOptions) -> Result<Region<D>, IrisError> {
        iris(&self.domain, &self.obstacles, &self.seeds[k..=k], options)
    }

    /// The report of a grown region (exact overlap by LP, redundancy removal).
    pub fn report(&self, k: usize, region: &Region<D>) -> RegionReport {
        let reduced = region.polytope.without_redundant();
        let overlap = self
            .obstacle_faces
            .iter()
            .map(|o| region.polytope.intersect(o).chebyshev_center().map_or(0.0, |(_, r)| r.max(0.0)))
            .fold(0.0, f64::max);
        let e: &Ellipsoid<D> = &region.ellipsoid;
        let seed = &self.seeds[k];
        RegionReport {
            seed_index: k,
            seed: seed.iter().copied().collect(),
            a: reduced.a.iter().map(|a| a.iter().copied().collect()).collect(),
            b: reduced.b.clone(),
            ellipsoid_l: (0..D).map(|i| (0..D).map(|j| e.c[(i, j)]).collect()).collect(),
            ellipsoid_d: e.d.iter().copied().collect(),
            ellipsoid_volume: e.volume(),
            faces: reduced.faces(),
            faces_raw: region.polytope.faces(),
            seed_inside: region.polytope.contains(seed, 0.0),
            seed_violation: region.polytope.violation(seed),
            max_overlap: overlap,
            iterations: region.iterations,
            cpu_ms: 0.0,
        }
    }
}
