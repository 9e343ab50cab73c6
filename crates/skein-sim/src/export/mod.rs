//! `skein export crazyswarm2`: a run folder's flight as Crazyswarm2 trajectory files (issue 20).
//!
//! Per follower, the flight of `trajectory.csv` is fitted with 7th-order polynomial pieces
//! ([`fit`]) in the piecewise-polynomial CSV format that Crazyswarm2's `uploadTrajectory` and
//! `uav_trajectory.py` read (`Duration,x^0,…,x^7,y^0,…,y^7,z^0,…,z^7,yaw^0,…,yaw^7`, one row per
//! piece, local time, yaw 0). A Crazyflie holds about [`ExportSettings::max_pieces`] = 31 such
//! pieces, so each vehicle gets the fewest pieces (at most that many) with which the fitted
//! position stays within [`ExportSettings::max_error`] of every sample and ‖v‖, ‖a‖, ‖j‖ stay
//! within the scenario's limits on a dense grid; a flight that needs more is split, at the
//! same instants for the whole team (where the team flies slowest), into several uploads
//! (`cf<id>_part<k>.csv`, flown one after the other by `fly.py`). The fitted trajectories'
//! closest pair is checked against 2r too. A flight that cannot be fitted within the bounds is
//! refused, and nothing is written.

pub mod fit;

use std::fmt::Write;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use fit::{Polynomials, Sample};

use crate::output::TRAJECTORY_HEADER;
use crate::Scenario;

/// Export settings (defaults in one place; [`ExportSettings::validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportSettings {
    /// Largest position error against any sample, m.
    pub max_error: f64,
    /// Most pieces per upload (the Crazyflie's trajectory memory).
    pub max_pieces: usize,
    /// Rate of the dense limit and separation checks, Hz.
    pub check_rate: f64,
    /// Most uploads per vehicle.
    pub max_uploads: usize,
    /// The most the whole team's flight may be slowed down (all alike, so the paths and the
    /// relative positions stay those simulated) when the polynomials, which cannot follow a
    /// planner's jerk steps exactly, would otherwise exceed a limit.
    pub max_time_scale: f64,
}

impl Default for ExportSettings {
    fn default() -> Self {
        Self { max_error: 0.01, max_pieces: 31, check_rate: 1000.0, max_uploads: 16, max_time_scale: 1.25 }
    }
}

impl ExportSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ExportError> {
        let bad = |field: &str, why: String| Err(ExportError::Settings { field: field.into(), why });
        if !(self.max_error > 0.0 && self.max_error <= 1.0) {
            return bad("max_error", format!("must be in (0, 1] m, got {}", self.max_error));
        }
        if !(1..=1000).contains(&self.max_pieces) {
            return bad("max_pieces", format!("must be in 1..=1000, got {}", self.max_pieces));
        }
        if !(self.check_rate >= 10.0 && self.check_rate <= 1e5) {
            return bad("check_rate", format!("must be in [10, 1e5] Hz, got {}", self.check_rate));
        }
        if !(self.max_time_scale >= 1.0 && self.max_time_scale <= 4.0) {
            return bad("max_time_scale", format!("must be in [1, 4], got {}", self.max_time_scale));
        }
        if !(1..=64).contains(&self.max_uploads) {
            return bad("max_uploads", format!("must be in 1..=64, got {}", self.max_uploads));
        }
        Ok(())
    }
}

/// Why an export failed or was refused.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// File-system error.
    #[error("{path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The folder is not a complete run folder of this skein, or the run was not safe.
    #[error("{path}: {why}")]
    Refused {
        /// The run folder.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// A line of trajectory.csv could not be read.
    #[error("{path}:{line}: {why}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// A setting is out of range.
    #[error("export setting {field}: {why}")]
    Settings {
        /// The setting.
        field: String,
        /// Allowed range and value.
        why: String,
    },
    /// A vehicle's flight does not fit within the bounds.
    #[error("agent {agent}: {why}; nothing was written")]
    Unfittable {
        /// The follower.
        agent: u32,
        /// What failed, with the numbers.
        why: String,
    },
    /// The team's fitted flights fail a check together (separation, time scale).
    #[error("the team: {why}; nothing was written")]
    TeamUnfittable {
        /// What failed, with the numbers.
        why: String,
    },
}

/// One vehicle's export.
#[derive(Debug, Clone)]
pub struct VehicleExport {
    /// Follower id.
    pub agent: u32,
    /// One polynomial flight per upload, in order.
    pub uploads: Vec<Polynomials>,
    /// Largest position error against trajectory.csv, m.
    pub max_error: f64,
    /// Largest ‖v‖, ‖a‖, ‖j‖ of the fitted polynomials (dense grid), m/s, m/s², m/s³.
    pub peaks: [f64; 3],
}

/// The team's export.
#[derive(Debug, Clone)]
pub struct Export {
    /// The scenario of the run.
    pub scenario: Scenario,
    /// Per follower.
    pub vehicles: Vec<VehicleExport>,
    /// Instants between uploads, s (empty: one upload).
    pub splits: Vec<f64>,
    /// Closest pair of fitted trajectories on the dense grid, m.
    pub min_pair_distance: f64,
    /// The settings used.
    pub settings: ExportSettings,
    /// How much slower than simulated the exported flight is (1: as simulated).
    pub time_scale: f64,
}

/// Each follower's samples, by id.
pub type Team = Vec<(u32, Vec<Sample>)>;

/// Most rows of trajectory.csv read (a longer flight is far beyond a Crazyflie's memory).
const MAX_ROWS: usize = 5_000_000;

fn refuse(dir: &Path, why: impl Into<String>) -> ExportError {
    ExportError::Refused { path: dir.to_path_buf(), why: why.into() }
}

/// Reads the followers' samples of a run folder, after checking that skein (this version)
/// wrote the folder completely and that the run had no contact and no limit violation.
pub fn read_run(dir: &Path) -> Result<(Scenario, Team), ExportError> {
    let marker = crate::folder::Marker::read(dir)
        .ok_or_else(|| refuse(dir, "not a run folder written by skein (no readable .skein-folder marker)"))?;
    if marker.kind != "run" {
        return Err(refuse(dir, format!("a {} folder, not a run folder", marker.kind)));
    }
    if marker.version != env!("CARGO_PKG_VERSION") {
        return Err(refuse(
            dir,
            format!(
                "written by skein {} (this is {}): run it again with this version",
                marker.version,
                env!("CARGO_PKG_VERSION")
            ),
        ));
    }
    if !marker.files.iter().any(|f| f == "summary.json") {
        return Err(refuse(dir, "the run folder is incomplete (no summary.json in its marker)"));
    }
    let io = |path: PathBuf| move |source| ExportError::Io { path, source };
    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path).map_err(io(summary_path.clone()))?;
    let summary: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| refuse(dir, format!("summary.json: {e}")))?;
    for key in ["collisions", "obstacle_contacts", "limit_violations"] {
        match summary.get(key).and_then(|v| v.as_u64()) {
            Some(0) => {}
            Some(n) => {
                return Err(refuse(
                    dir,
                    format!("the run had {n} {} — an unsafe flight is not exported", key.replace('_', " ")),
                ))
            }
            None => return Err(refuse(dir, format!("summary.json has no {key}"))),
        }
    }
    let sc = Scenario::from_file(&dir.join("scenario.toml")).map_err(|e| refuse(dir, format!("scenario.toml: {e}")))?;
    let path = dir.join("trajectory.csv");
    let file = std::fs::File::open(&path).map_err(io(path.clone()))?;
    let mut by_agent: std::collections::BTreeMap<u32, Vec<Sample>> = std::collections::BTreeMap::new();
    let csv = |line: usize, why: String| ExportError::Csv { path: path.clone(), line, why };
    for (i, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(io(path.clone()))?;
        if i == 0 {
            if line != TRAJECTORY_HEADER {
                return Err(csv(1, format!("header must be {TRAJECTORY_HEADER}")));
            }
            continue;
        }
        if i > MAX_ROWS {
            return Err(csv(i + 1, format!("more than {MAX_ROWS} rows: split the run")));
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 15 {
            return Err(csv(i + 1, format!("{} fields, expected 15", f.len())));
        }
        let agent: u32 = f[1].parse().map_err(|_| csv(i + 1, format!("agent {:?} is not an id", f[1])))?;
        if agent == 0 || agent as usize > sc.n() {
            continue; // the virtual leader is not a vehicle
        }
        let mut x = [0.0f64; 13];
        for (k, j) in [0, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14].iter().enumerate() {
            x[k] = f[*j]
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| csv(i + 1, format!("field {} is not a finite number", j + 1)))?;
        }
        let s = Sample {
            t: x[0],
            p: [x[1], x[2], x[3]],
            v: [x[4], x[5], x[6]],
            a: [x[7], x[8], x[9]],
            j: [x[10], x[11], x[12]],
        };
        let rows = by_agent.entry(agent).or_default();
        if rows.last().is_some_and(|l| s.t <= l.t) {
            return Err(csv(i + 1, format!("time {} does not follow {}", s.t, rows.last().map_or(0.0, |l| l.t))));
        }
        rows.push(s);
    }
    if by_agent.is_empty() || by_agent.values().any(|r| r.len() < 2) {
        return Err(refuse(dir, "trajectory.csv holds no flight (fewer than two rows per follower)"));
    }
    Ok((sc, by_agent.into_iter().collect()))
}

/// The samples of `s` within [a, b] (s).
fn window(s: &[Sample], a: f64, b: f64) -> &[Sample] {
    let i = s.partition_point(|x| x.t < a - 1e-9);
    let j = s.partition_point(|x| x.t <= b + 1e-9);
    &s[i..j]
}

/// How much slower (≥ 1) the fitted flight must be flown for its peaks to meet the limits: ‖v‖
/// scales with 1/s, ‖a‖ with 1/s², ‖j‖ with 1/s³.
fn needed_scale(peaks: [f64; 3], limits: [f64; 3]) -> f64 {
    let r = |q: usize| peaks[q] / limits[q];
    1f64.max(r(0)).max(r(1).sqrt()).max(r(2).cbrt())
}

/// One upload's fit: the polynomials, their error (m), peaks and needed time scale.
type PartFit = (Polynomials, f64, [f64; 3], f64);

/// The fewest pieces (≤ max) fitting `part` within the error bound and the limits; if no piece
/// count holds the limits, the one that needs the least slowing down. Err: the best error seen.
fn fit_part(part: &[Sample], limits: [f64; 3], st: &ExportSettings) -> Result<PartFit, String> {
    let span = part.last().map_or(0.0, |l| l.t) - part.first().map_or(0.0, |f| f.t);
    let mut slowest: Option<PartFit> = None;
    let mut best = f64::INFINITY;
    let first = ((span / 4.0).ceil() as usize).clamp(1, st.max_pieces);
    for k in first..=st.max_pieces {
        let Some(p) = fit::fit(part, k) else { continue };
        let e = fit::max_error(&p, part);
        best = best.min(e);
        if e > st.max_error {
            continue;
        }
        let pk = fit::peaks(&p, st.check_rate);
        let scale = needed_scale(pk, limits);
        if scale <= 1.0 + 1e-9 {
            return Ok((p, e, pk, 1.0));
        }
        if slowest.as_ref().is_none_or(|s| scale < s.3) {
            slowest = Some((p, e, pk, scale));
        }
    }
    slowest.ok_or_else(|| {
        format!(
            "best fit with at most {} pieces is {:.4} m off the flight (bound {} m)",
            st.max_pieces, best, st.max_error
        )
    })
}

/// Split instants for `uploads` parts: near each equal division, where the fastest vehicle is
/// slowest.
fn splits(team: &Team, uploads: usize) -> Vec<f64> {
    let Some((_, first)) = team.first() else { return Vec::new() };
    let (t0, t1) = (first[0].t, first[first.len() - 1].t);
    let part = (t1 - t0) / uploads as f64;
    (1..uploads)
        .map(|j| {
            let target = t0 + j as f64 * part;
            window(first, target - part / 4.0, target + part / 4.0)
                .iter()
                .map(|s| {
                    let fastest = team
                        .iter()
                        .filter_map(|(_, rows)| window(rows, s.t, s.t).first())
                        .map(|r| r.v.iter().map(|v| v * v).sum::<f64>())
                        .fold(0.0, f64::max);
                    (fastest, s.t)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or(target, |(_, t)| t)
        })
        .collect()
}

/// Fits every follower of the run folder `dir` (see the module doc).
pub fn export(dir: &Path, st: &ExportSettings) -> Result<Export, ExportError> {
    st.validate()?;
    let (sc, team) = read_run(dir)?;
    let limits = [sc.limits.v_max, sc.limits.a_max, sc.limits.j_max];
    let mut last_err = None;
    for uploads in 1..=st.max_uploads {
        let cuts = splits(&team, uploads);
        let mut vehicles = Vec::new();
        let mut scale = 1.0f64;
        let mut failed = None;
        'team: for (agent, rows) in &team {
            let (t0, t1) = (rows[0].t, rows[rows.len() - 1].t);
            let bounds: Vec<f64> = std::iter::once(t0).chain(cuts.iter().copied()).chain([t1]).collect();
            let mut v = VehicleExport { agent: *agent, uploads: Vec::new(), max_error: 0.0, peaks: [0.0; 3] };
            for w in bounds.windows(2) {
                match fit_part(window(rows, w[0], w[1]), limits, st) {
                    Ok((p, e, pk, s)) => {
                        v.uploads.push(p);
                        v.max_error = v.max_error.max(e);
                        (0..3).for_each(|q| v.peaks[q] = v.peaks[q].max(pk[q]));
                        scale = scale.max(s);
                    }
                    Err(why) => {
                        failed = Some((*agent, why));
                        break 'team;
                    }
                }
            }
            vehicles.push(v);
        }
        if let Some(f) = failed {
            last_err = Some(f);
            continue;
        }
        let time_scale = time_scale(&sc, scale, st)?;
        let t0 = team.iter().map(|(_, r)| r[0].t).fold(f64::INFINITY, f64::min);
        if time_scale > 1.0 {
            // The whole team slowed alike: the same paths, the same relative positions at every
            // instant; every vehicle's peaks within the limits.
            for v in &mut vehicles {
                v.uploads = v.uploads.iter().map(|p| p.slowed(time_scale, t0)).collect();
                v.peaks = [v.peaks[0] / time_scale, v.peaks[1] / time_scale.powi(2), v.peaks[2] / time_scale.powi(3)];
            }
        }
        let splits = cuts.iter().map(|c| t0 + (c - t0) * time_scale).collect();
        let min_pair_distance = min_pair(&vehicles, st.check_rate);
        let two_r = 2.0 * sc.vehicle_radius;
        if min_pair_distance < two_r {
            return Err(ExportError::TeamUnfittable {
                why: format!("the fitted trajectories come {min_pair_distance:.3} m close (2r = {two_r} m)"),
            });
        }
        return Ok(Export { scenario: sc, vehicles, splits, min_pair_distance, settings: *st, time_scale });
    }
    match last_err {
        Some((agent, why)) => {
            Err(ExportError::Unfittable { agent, why: format!("{why}, even in {} uploads", st.max_uploads) })
        }
        None => Err(ExportError::TeamUnfittable { why: "no follower to export".into() }),
    }
}

/// The team's time scale: `needed` (≥ 1), at most [`ExportSettings::max_time_scale`], and only
/// where nothing in the scenario moves on its own clock (moving obstacles).
fn time_scale(sc: &Scenario, needed: f64, st: &ExportSettings) -> Result<f64, ExportError> {
    if needed <= 1.0 + 1e-9 {
        return Ok(1.0);
    }
    // A little beyond what was needed, so that the scaled peaks are strictly within.
    let s = needed * (1.0 + 1e-6);
    let moving = sc.obstacles.iter().any(|o| o.velocity() != skein_core::Vec3::zeros());
    let why = if moving {
        Some("the scenario has moving obstacles, so the flight cannot be slowed down".to_string())
    } else if s > st.max_time_scale {
        Some(format!("that is more than max_time_scale = {}", st.max_time_scale))
    } else {
        None
    };
    match why {
        None => Ok(s),
        Some(why) => Err(ExportError::TeamUnfittable {
            why: format!("the fitted polynomials hold the limits only if flown {s:.3} times slower, and {why}"),
        }),
    }
}

fn position(v: &VehicleExport, t: f64) -> [f64; 3] {
    let k = v.uploads.iter().position(|p| t <= p.end()).unwrap_or(v.uploads.len() - 1);
    v.uploads[k].at(t, 0)
}

/// The closest pair of fitted trajectories on a grid of `rate` Hz, m.
fn min_pair(vehicles: &[VehicleExport], rate: f64) -> f64 {
    let (Some(a), Some(b)) = (
        vehicles.iter().filter_map(|v| v.uploads.first()).map(|p| p.start).reduce(f64::min),
        vehicles.iter().filter_map(|v| v.uploads.last()).map(|p| p.end()).reduce(f64::max),
    ) else {
        return f64::INFINITY;
    };
    let steps = ((b - a) * rate).ceil().max(1.0) as usize;
    let mut best = f64::INFINITY;
    let mut pos = vec![[0.0; 3]; vehicles.len()];
    for i in 0..=steps {
        let t = a + (b - a) * i as f64 / steps as f64;
        for (k, v) in vehicles.iter().enumerate() {
            pos[k] = position(v, t);
        }
        for x in 0..pos.len() {
            for y in x + 1..pos.len() {
                let d = (0..3).map(|q| (pos[x][q] - pos[y][q]).powi(2)).sum::<f64>().sqrt();
                best = best.min(d);
            }
        }
    }
    best
}

fn push_num(s: &mut String, x: f64) {
    // Shortest text that reads back to the same f64.
    s.push_str(ryu::Buffer::new().format(if x == 0.0 { 0.0 } else { x }));
}

/// The piecewise-polynomial CSV of one upload (Crazyswarm2's `uav_trajectory.py` format).
pub fn trajectory_csv(p: &Polynomials) -> String {
    let mut s = String::from("Duration");
    for axis in ["x", "y", "z", "yaw"] {
        for m in 0..8 {
            let _ = write!(s, ",{axis}^{m}");
        }
    }
    s.push('\n');
    for piece in &p.pieces {
        push_num(&mut s, piece.duration);
        for axis in 0..4 {
            for m in 0..8 {
                s.push(',');
                push_num(&mut s, if axis < 3 { piece.coeffs[axis][m] } else { 0.0 });
            }
        }
        s.push('\n');
    }
    s
}

/// The files of an export folder: (name, text).
pub fn files(e: &Export) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let parts = e.splits.len() + 1;
    let name = |agent: u32, k: usize| {
        if parts == 1 {
            format!("cf{agent}.csv")
        } else {
            format!("cf{agent}_part{}.csv", k + 1)
        }
    };
    for v in &e.vehicles {
        for (k, p) in v.uploads.iter().enumerate() {
            out.push((name(v.agent, k), trajectory_csv(p)));
        }
    }
    // crazyflies.yaml: every vehicle on the ground below its trajectory's start.
    let mut yaml = String::from(
        "# skein export crazyswarm2: merge into Crazyswarm2's crazyflies.yaml and set each uri to your\n\
         # vehicle's. initial_position is on the ground below the start of the vehicle's trajectory (m).\nrobots:\n",
    );
    for v in &e.vehicles {
        let p = v.uploads[0].at(v.uploads[0].start, 0);
        let _ = write!(
            yaml,
            "  cf{id}:\n    enabled: true\n    uri: radio://0/80/2M/E7E7E7E7{id:02X}\n    initial_position: [{:.4}, {:.4}, 0.0]\n    type: cf21\n",
            p[0],
            p[1],
            id = v.agent
        );
    }
    out.push(("crazyflies.yaml".into(), yaml));
    out.push(("fly.py".into(), fly_py(e)));
    out.push(("export.json".into(), report_json(e)));
    out.push(("README.md".into(), readme(e)));
    out
}

fn starts(e: &Export) -> String {
    let mut s = String::from("{");
    for (k, v) in e.vehicles.iter().enumerate() {
        let p = v.uploads[0].at(v.uploads[0].start, 0);
        let _ = write!(s, "{}{}: ({:.4}, {:.4}, {:.4})", if k > 0 { ", " } else { "" }, v.agent, p[0], p[1], p[2]);
    }
    s.push('}');
    s
}

fn fly_py(e: &Export) -> String {
    let parts = e.splits.len() + 1;
    let durations: Vec<String> = (0..parts)
        .map(|k| {
            format!("{:.3}", e.vehicles.iter().map(|v| v.uploads[k].end() - v.uploads[k].start).fold(0.0, f64::max))
        })
        .collect();
    format!(
        r#"#!/usr/bin/env python3
"""Flies the skein run "{name}" with Crazyswarm2 (written by `skein export crazyswarm2`).

Take off to each trajectory's start, fly every vehicle's trajectory at once (absolute
positions, not relative), land. Run it in the Crazyswarm2 workspace with this folder's
crazyflies.yaml merged into yours: `python3 fly.py` (add `--sim` to try it in simulation).
"""
from pathlib import Path

from crazyflie_py import Crazyswarm
from crazyflie_py.uav_trajectory import Trajectory

HERE = Path(__file__).resolve().parent
START = {starts}  # cf id -> trajectory start (m)
PARTS = {parts}
DURATIONS = [{durations}]  # s, per upload


def main():
    swarm = Crazyswarm()
    time_helper = swarm.timeHelper
    cfs = {{int(cf.prefix.strip("/cf")): cf for cf in swarm.allcfs.crazyflies}}
    z0 = max(p[2] for p in START.values())
    swarm.allcfs.takeoff(targetHeight=z0, duration=3.0)
    time_helper.sleep(3.5)
    for i, cf in cfs.items():
        cf.goTo(START[i], 0.0, 3.0)
    time_helper.sleep(3.5)
    for part in range(PARTS):
        for i, cf in cfs.items():
            name = f"cf{{i}}.csv" if PARTS == 1 else f"cf{{i}}_part{{part + 1}}.csv"
            traj = Trajectory()
            traj.loadcsv(str(HERE / name))
            cf.uploadTrajectory(0, 0, traj)
        swarm.allcfs.startTrajectory(0, timescale=1.0, relative=False)
        time_helper.sleep(DURATIONS[part] + 0.5)
    swarm.allcfs.land(targetHeight=0.03, duration=3.0)
    time_helper.sleep(3.5)


if __name__ == "__main__":
    main()
"#,
        name = e.scenario.name.replace(['"', '\\', '\n'], "_"),
        starts = starts(e),
        durations = durations.join(", "),
    )
}

fn report_json(e: &Export) -> String {
    let l = &e.scenario.limits;
    let vehicles: Vec<serde_json::Value> = e
        .vehicles
        .iter()
        .map(|v| {
            serde_json::json!({
                "agent": v.agent,
                "pieces": v.uploads.iter().map(|p| p.pieces.len()).collect::<Vec<_>>(),
                "max_position_error_m": v.max_error,
                "max_speed": v.peaks[0], "max_accel": v.peaks[1], "max_jerk": v.peaks[2],
            })
        })
        .collect();
    let j = serde_json::json!({
        "scenario": e.scenario.name,
        "format": "crazyswarm2 piecewise polynomial csv (7th order, local time, yaw 0)",
        "max_error_bound_m": e.settings.max_error,
        "max_pieces_per_upload": e.settings.max_pieces,
        "check_rate_hz": e.settings.check_rate,
        "limits": {"v_max": l.v_max, "a_max": l.a_max, "j_max": l.j_max},
        "uploads": e.splits.len() + 1,
        "time_scale": e.time_scale,
        "split_times_s": e.splits,
        "split_max_speed_mps": e.splits.iter().map(|&t| e.vehicles.iter().map(|v| {
            let k = v.uploads.iter().position(|p| t <= p.end()).unwrap_or(0);
            let s = v.uploads[k].at(t, 1);
            (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
        }).fold(0.0, f64::max)).collect::<Vec<f64>>(),
        "min_pair_distance_m": e.min_pair_distance,
        "two_r_m": 2.0 * e.scenario.vehicle_radius,
        "vehicles": vehicles,
    });
    serde_json::to_string_pretty(&j).unwrap_or_default() + "\n"
}

fn readme(e: &Export) -> String {
    let worst = e.vehicles.iter().map(|v| v.max_error).fold(0.0, f64::max);
    let pieces: Vec<usize> = e.vehicles.iter().flat_map(|v| v.uploads.iter().map(|p| p.pieces.len())).collect();
    format!(
        "# {name} for Crazyswarm2\n\n\
         Written by `skein export crazyswarm2`: one piecewise-polynomial trajectory per vehicle\n\
         (`cf<id>.csv`{parts}; 7th order, {min}–{max} pieces per upload, at most {cap}), fitted to\n\
         the simulated flight within {worst:.4} m (bound {bound} m), every limit held by the\n\
         polynomials on a {rate} Hz grid, closest pair {pair:.3} m (2r = {two_r} m). `export.json`\n\
         has the numbers per vehicle.\n\n\
         1. Merge `crazyflies.yaml` into your Crazyswarm2 configuration (set each `uri`); place every\n\
            vehicle at its `initial_position`.\n\
         2. `python3 fly.py` (or `--sim` first): take-off, fly to each trajectory's start,\n\
            `startTrajectory` for all at once (absolute positions), land.\n\n\
         The simulation assumed perfect tracking: add the tracking error of your vehicles to the\n\
         scenario's margins before flying (skein's docs/hardware.md).\n",
        name = e.scenario.name,
        parts = if e.splits.is_empty() {
            String::new()
        } else {
            format!(", in {} uploads `cf<id>_part<k>.csv` flown one after the other", e.splits.len() + 1)
        },
        min = pieces.iter().min().unwrap_or(&0),
        max = pieces.iter().max().unwrap_or(&0),
        cap = e.settings.max_pieces,
        bound = e.settings.max_error,
        rate = e.settings.check_rate,
        pair = e.min_pair_distance,
        two_r = 2.0 * e.scenario.vehicle_radius,
    )
}
