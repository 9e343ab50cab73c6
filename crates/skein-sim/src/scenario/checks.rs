//! Checks across tables that a run would otherwise discover the hard way: vehicles, targets and
//! the first formation's slots that start inside or within the vehicle radius of an obstacle,
//! coordinates beyond the stated range, names too long to print, and the numbers in messages
//! rounded to meaningful digits.

use skein_core::dynamics::Vec3;
use skein_core::formation::FormationTemplate;
use skein_core::geometry::minnorm::min_norm_point;

use super::validate::Ctx;
use super::{AgentSpec, Obstacle, Scenario, ScenarioError};

/// Bytes per trajectory.csv row (measured: 254 on the paper's run).
const BYTES_PER_ROW: f64 = 260.0;

/// Peak resident memory measured for forest16 scaled to N agents in clutter with the cycle
/// (N, MB; issue 21's table, 2-core machine): the basis of [`Scenario::memory_estimate`].
const MEASURED_RSS_MB: [(f64, f64); 6] =
    [(4.0, 14.0), (16.0, 52.0), (32.0, 116.0), (64.0, 414.0), (128.0, 1400.0), (256.0, 3200.0)];

/// Estimates above these are errors (the run could not finish on any workstation).
pub const MAX_OUTPUT_BYTES: f64 = 1e12;
/// See [`MAX_OUTPUT_BYTES`].
pub const MAX_MEMORY_BYTES: f64 = 256e9;

impl Scenario {
    /// Estimated size of trajectory.csv, bytes: (N + 1) rows per record instant.
    pub fn output_estimate(&self) -> f64 {
        (self.n() as f64 + 1.0) * (self.duration * self.record_rate + 1.0) * BYTES_PER_ROW
    }

    /// Estimated peak memory of a run, bytes. Output is streamed, so the duration does not
    /// enter. With regions or the cycle: interpolated (log-log) in the measured peak memory of
    /// cluttered runs, extrapolated as N² beyond 256 agents. Consensus only: every agent keeps
    /// the templates (N offsets each) and its neighbours' reports, 24 B per offset and ~50 kB
    /// per agent besides.
    pub fn memory_estimate(&self) -> f64 {
        let n = (self.n() as f64).max(1.0);
        if self.cycle.is_none() && self.regions.is_none() {
            let templates = self.formations.len() as f64;
            return 20e6 + n * n * templates * 24.0 + n * 50e3 + 40e6;
        }
        let pts = &MEASURED_RSS_MB;
        let mb = if n <= pts[0].0 {
            pts[0].1
        } else if let Some(w) = pts.windows(2).find(|w| n <= w[1].0) {
            let (a, b) = (w[0], w[1]);
            let f = (n.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
            (a.1.ln() + f * (b.1.ln() - a.1.ln())).exp()
        } else {
            let last = pts[pts.len() - 1];
            last.1 * (n / last.0).powi(2)
        };
        // The pictures' samples are capped (output::PLOT_SAMPLES, about 40 MB).
        mb * 1e6 + 40e6
    }
}

/// Bytes as "12 MB", "3.4 GB".
pub fn bytes(b: f64) -> String {
    if b < 1e6 {
        format!("{} kB", num(b / 1e3))
    } else if b < 1e9 {
        format!("{} MB", num(b / 1e6))
    } else {
        format!("{} GB", num(b / 1e9))
    }
}

/// Largest coordinate magnitude accepted anywhere in a scenario, m (and m/s, m/s² for the
/// initial velocities and accelerations): 1 000 km, far beyond any flight area, far below where
/// f64 positions lose the millimetres the metrics measure.
pub const COORD_MAX: f64 = 1e6;

/// Longest name (scenario, formation) accepted, characters.
pub const NAME_MAX: usize = 256;

/// `x` rounded to 4 significant digits, without float noise or trailing zeros
/// (0.15000000000000002 → "0.15", 1234.5678 → "1235", 1e-7 → "1e-7").
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..=9).contains(&mag) {
        let s = format!("{x:.3e}");
        // "1.500e-7" → "1.5e-7"
        return match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m)),
            None => s,
        };
    }
    let decimals = (3 - mag).max(0) as usize;
    trim(&format!("{x:.decimals$}"))
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// A point as `[x, y, z]` with [`num`].
pub fn point(p: &Vec3) -> String {
    format!("[{}, {}, {}]", num(p.x), num(p.y), num(p.z))
}

/// Distance from `p` to an obstacle at time 0 (0 inside), m, and for point clouds the index of
/// the nearest point.
fn distance(o: &Obstacle, p: &Vec3) -> f64 {
    match o {
        Obstacle::Box { min, max, .. } => {
            let d = Vec3::new(
                (min.x - p.x).max(0.0).max(p.x - max.x),
                (min.y - p.y).max(0.0).max(p.y - max.y),
                (min.z - p.z).max(0.0).max(p.z - max.z),
            );
            d.norm()
        }
        Obstacle::Polytope { vertices, .. } => {
            let rel: Vec<Vec3> = vertices.iter().map(|v| v - p).collect();
            min_norm_point(&rel).distance
        }
        Obstacle::Points { points } => points.iter().map(|q| (q - p).norm()).fold(f64::INFINITY, f64::min),
    }
}

/// The nearest obstacle closer than `radius` to `p` (index, distance), if any.
fn too_close(obstacles: &[Obstacle], p: &Vec3, radius: f64) -> Option<(usize, f64)> {
    obstacles
        .iter()
        .enumerate()
        .map(|(k, o)| (k, distance(o, p)))
        .filter(|(_, d)| *d < radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// "inside obstacles[k]" or "0.05 m from obstacles[k], closer than vehicle.radius = 0.15 m".
fn near(d: f64, k: usize, radius: f64) -> String {
    if d <= 0.0 {
        format!("inside obstacles[{k}]")
    } else {
        format!("{} m from obstacles[{k}], closer than vehicle.radius = {} m", num(d), num(radius))
    }
}

/// What must be clear of the obstacles at the start.
pub(super) struct StartClear<'a> {
    pub obstacles: &'a [Obstacle],
    pub agents: &'a [AgentSpec],
    pub targets: &'a [Vec3],
    pub formation: &'a FormationTemplate,
    pub formation_index: usize,
    pub leader_start: Vec3,
    pub radius: f64,
}

impl Ctx<'_> {
    /// Agents, targets and the first formation's slots around the leader's start must be at
    /// least the vehicle radius from every obstacle (at t = 0 for moving ones).
    pub(super) fn start_clear(&self, s: &StartClear<'_>) -> Result<(), ScenarioError> {
        if s.obstacles.is_empty() {
            return Ok(());
        }
        for (k, a) in s.agents.iter().enumerate() {
            if let Some((o, d)) = too_close(s.obstacles, &a.initial.p, s.radius) {
                return Err(self.err(
                    format!("agents[{k}].position"),
                    format!("agent {} starts at {}, {}", a.id.0, point(&a.initial.p), near(d, o, s.radius)),
                ));
            }
        }
        for (k, t) in s.targets.iter().enumerate() {
            if let Some((o, d)) = too_close(s.obstacles, t, s.radius) {
                return Err(self.err(
                    format!("targets.points[{k}]"),
                    format!("target {} at {} lies {}", k + 1, point(t), near(d, o, s.radius)),
                ));
            }
        }
        for (i, off) in s.formation.offsets.iter().enumerate() {
            let slot = s.leader_start + off;
            if let Some((o, d)) = too_close(s.obstacles, &slot, s.radius) {
                return Err(self.err(
                    format!("formations[{}].offsets[{i}]", s.formation_index),
                    format!(
                        "agent {}'s slot in the starting formation {:?} around the leader's start is at {}, {}",
                        i + 1,
                        s.formation.name,
                        point(&slot),
                        near(d, o, s.radius)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The run's size: errors when the output or memory estimate is beyond any workstation.
    pub(super) fn size(&self, sc: &Scenario) -> Result<(), ScenarioError> {
        let out = sc.output_estimate();
        if out > MAX_OUTPUT_BYTES {
            return Err(self.err(
                "simulation.duration",
                format!(
                    "{} s with {} agents at record_rate {} Hz writes about {} of trajectory.csv (at most {}); shorten the run or lower simulation.record_rate",
                    num(sc.duration),
                    sc.n(),
                    num(sc.record_rate),
                    bytes(out),
                    bytes(MAX_OUTPUT_BYTES)
                ),
            ));
        }
        let mem = sc.memory_estimate();
        if mem > MAX_MEMORY_BYTES {
            return Err(self.err(
                "agents",
                format!("{} agents need about {} of memory (at most {})", sc.n(), bytes(mem), bytes(MAX_MEMORY_BYTES)),
            ));
        }
        Ok(())
    }

    /// A name: not empty, at most [`NAME_MAX`] characters, no control characters.
    pub(super) fn name(&self, field: &str, name: &str) -> Result<(), ScenarioError> {
        if name.trim().is_empty() {
            return Err(self.err(field, "must not be empty"));
        }
        let chars = name.chars().count();
        if chars > NAME_MAX {
            return Err(self.err(field, format!("is {chars} characters long; at most {NAME_MAX}")));
        }
        if name.chars().any(char::is_control) {
            return Err(self.err(field, "must not contain control characters (newlines, tabs, …)"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_rounded_to_meaningful_digits() {
        assert_eq!(num(0.15000000000000002), "0.15");
        assert_eq!(num(0.49999999999999944), "0.5");
        assert_eq!(num(1234.5678), "1235");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(3.0), "3");
        assert_eq!(num(1e-7), "1e-7");
        assert_eq!(num(1.5e12), "1.5e12");
        assert_eq!(num(f64::INFINITY), "inf");
        assert_eq!(point(&Vec3::new(0.1 + 0.2, 1.0, -2.0)), "[0.3, 1, -2]");
    }

    #[test]
    fn sizes_are_printed_in_units() {
        assert_eq!(bytes(2_024_791.0), "2.025 MB");
        assert_eq!(bytes(3.75e9), "3.75 GB");
        assert_eq!(bytes(512.0), "0.512 kB");
    }

    #[test]
    fn distances_to_each_kind_of_obstacle() {
        let b = Obstacle::Box { min: Vec3::zeros(), max: Vec3::new(1.0, 1.0, 1.0), velocity: Vec3::zeros() };
        assert_eq!(distance(&b, &Vec3::new(0.5, 0.5, 0.5)), 0.0);
        assert!((distance(&b, &Vec3::new(2.0, 0.5, 0.5)) - 1.0).abs() < 1e-12);
        let p = Obstacle::Polytope {
            vertices: vec![Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()],
            velocity: Vec3::zeros(),
        };
        assert!(distance(&p, &Vec3::new(0.1, 0.1, 0.1)) < 1e-9);
        assert!((distance(&p, &Vec3::new(-1.0, 0.0, 0.0)) - 1.0).abs() < 1e-9);
        let c = Obstacle::Points { points: vec![Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0)] };
        assert!((distance(&c, &Vec3::zeros()) - 0.5).abs() < 1e-12);
    }
}
