//! A run as data: its summary, its trajectory (column by column) and its events, either straight
//! from a run kept in memory or read back from a run folder. This is what the Python package
//! (`skein.run`, `skein.load`) hands to NumPy and pandas, so both paths must give the same
//! values: the folder's trajectory.csv is the memory's rows formatted with shortest round-trip
//! floats, and parsing it back is exact (tested).
//!
//! Reading a folder treats it as hostile input: the marker must say skein wrote a complete run,
//! every file is size-bounded before it is read, and every row is checked before it is kept.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::folder::Marker;
use crate::output::{events_jsonl, summary_json, TRAJECTORY_HEADER};
use crate::sink::MemorySink;
use crate::world::RunSummary;

/// The values of trajectory.csv's `mode` column, in the order of [`Trajectory::mode`]'s codes.
pub const MODES: &[&str] = crate::replay::MODES;

/// Most rows read from a trajectory.csv (a longer run is split or read with other tools).
pub const MAX_ROWS: usize = 20_000_000;

/// Largest summary.json or scenario.toml read, bytes.
pub const MAX_SMALL_FILE: u64 = 16 << 20;

/// Largest events.jsonl read, bytes.
pub const MAX_EVENTS_FILE: u64 = 1 << 30;

/// A run folder that cannot be read.
#[derive(Debug, Error)]
pub enum LoadError {
    /// File-system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// Where.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not a complete run folder written by skein.
    #[error("{}: {why}", path.display())]
    NotARun {
        /// The folder.
        path: PathBuf,
        /// Why not.
        why: String,
    },
    /// A malformed line of trajectory.csv (1-based line number).
    #[error("{}:{line}: {why}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// Line.
        line: usize,
        /// What is wrong.
        why: String,
    },
}

/// trajectory.csv as columns: row k is `(t[k], agent[k], MODES[mode[k]], x[0][k], …, x[11][k])`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Time, s.
    pub t: Vec<f64>,
    /// Agent id (0 = the virtual leader).
    pub agent: Vec<u32>,
    /// Index into [`MODES`].
    pub mode: Vec<u8>,
    /// px, py, pz (m), vx, vy, vz (m/s), ax, ay, az (m/s²), jx, jy, jz (m/s³), in this order.
    pub x: [Vec<f64>; 12],
}

/// The names of [`Trajectory::x`]'s columns, as in trajectory.csv's header.
pub const STATE_COLUMNS: [&str; 12] = ["px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz"];

impl Trajectory {
    /// Rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The columns of a run kept in memory.
    pub fn from_memory(rec: &MemorySink) -> Self {
        let mut out = Self::default();
        for r in &rec.samples {
            out.t.push(r.t);
            out.agent.push(r.agent);
            out.mode.push(crate::replay::mode_code(r));
            for (k, v) in [r.state.p, r.state.v, r.state.a, r.jerk].iter().flat_map(|v| v.iter().copied()).enumerate() {
                out.x[k].push(v);
            }
        }
        out
    }

    /// Parses trajectory.csv from `reader` (`path` names it in errors). Every row must have 15
    /// fields, a known mode, an agent id and numbers (NaN and ±inf are kept: they are what the
    /// run recorded).
    pub fn parse(reader: impl Read, path: &Path) -> Result<Self, LoadError> {
        let csv = |line: usize, why: String| LoadError::Csv { path: path.to_path_buf(), line, why };
        let mut out = Self::default();
        let mut lines = BufReader::new(reader).lines();
        let header = lines
            .next()
            .transpose()
            .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?
            .unwrap_or_default();
        // Columns may be appended by later versions, never renamed.
        if !header.starts_with(TRAJECTORY_HEADER) {
            return Err(csv(1, format!("the header must begin with {TRAJECTORY_HEADER}")));
        }
        let extra = header[TRAJECTORY_HEADER.len()..].matches(',').count();
        for (i, line) in lines.enumerate() {
            let n = i + 2;
            let line = line.map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
            if out.len() >= MAX_ROWS {
                return Err(csv(n, format!("more than {MAX_ROWS} rows")));
            }
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 15 + extra {
                return Err(csv(n, format!("{} fields, expected {}", f.len(), 15 + extra)));
            }
            let num = |k: usize| -> Result<f64, LoadError> {
                f[k].parse::<f64>().map_err(|_| csv(n, format!("field {} ({:?}) is not a number", k + 1, f[k])))
            };
            let t = num(0)?;
            let agent = f[1].parse::<u32>().map_err(|_| csv(n, format!("agent {:?} is not an id", f[1])))?;
            let mode = MODES
                .iter()
                .position(|m| *m == f[2])
                .ok_or_else(|| csv(n, format!("mode {:?} is not one of {MODES:?}", f[2])))?;
            out.t.push(t);
            out.agent.push(agent);
            out.mode.push(mode as u8);
            for k in 0..12 {
                let v = num(3 + k)?;
                out.x[k].push(v);
            }
        }
        Ok(out)
    }
}

/// A run: what summary.json, trajectory.csv and events.jsonl hold.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// summary.json's text.
    pub summary_json: String,
    /// events.jsonl's text (one JSON object per line).
    pub events_jsonl: String,
    /// The trajectory.
    pub trajectory: Trajectory,
    /// The scenario's TOML text (scenario.toml).
    pub scenario_toml: String,
    /// The run folder it was read from or written to, if any.
    pub folder: Option<PathBuf>,
    /// skein's version that wrote it.
    pub version: String,
}

fn read_bounded(path: &Path, max: u64) -> Result<String, LoadError> {
    let io = |source| LoadError::Io { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len > max {
        return Err(LoadError::NotARun {
            path: path.to_path_buf(),
            why: format!("{len} bytes, more than the {max} read"),
        });
    }
    let mut s = String::new();
    file.take(max).read_to_string(&mut s).map_err(io)?;
    Ok(s)
}

impl RunRecord {
    /// A run kept in memory (the files' texts are formatted exactly as the run folder's).
    pub fn from_memory(rec: &MemorySink, summary: &RunSummary, scenario_toml: &str) -> Self {
        Self {
            summary_json: summary_json(summary),
            events_jsonl: events_jsonl(rec),
            trajectory: Trajectory::from_memory(rec),
            scenario_toml: scenario_toml.to_string(),
            folder: None,
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// Reads a run folder written by skein (any version whose trajectory.csv begins with this
    /// version's columns). A folder without skein's marker, of another kind, or not complete
    /// is refused with the reason.
    pub fn load(dir: &Path) -> Result<Self, LoadError> {
        let not = |why: String| LoadError::NotARun { path: dir.to_path_buf(), why };
        if !dir.is_dir() {
            return Err(not("not a folder".into()));
        }
        let marker = Marker::read(dir)
            .ok_or_else(|| not("not a run folder written by skein (no readable .skein-folder marker)".into()))?;
        if marker.kind != "run" {
            return Err(not(format!("a {} folder, not a run folder", marker.kind)));
        }
        for f in ["summary.json", "trajectory.csv", "events.jsonl", "scenario.toml"] {
            if !marker.files.iter().any(|m| m == f) {
                return Err(not(format!("the run folder is incomplete (no {f} in its marker)")));
            }
        }
        let summary_json = read_bounded(&dir.join("summary.json"), MAX_SMALL_FILE)?;
        if let Err(e) = serde_json::from_str::<serde_json::Value>(&summary_json) {
            return Err(not(format!("summary.json: {e}")));
        }
        let scenario_toml = read_bounded(&dir.join("scenario.toml"), MAX_SMALL_FILE)?;
        let events_jsonl = read_bounded(&dir.join("events.jsonl"), MAX_EVENTS_FILE)?;
        let path = dir.join("trajectory.csv");
        let file = std::fs::File::open(&path).map_err(|source| LoadError::Io { path: path.clone(), source })?;
        let trajectory = Trajectory::parse(file, &path)?;
        Ok(Self {
            summary_json,
            events_jsonl,
            trajectory,
            scenario_toml,
            folder: Some(dir.to_path_buf()),
            version: marker.version,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::trajectory_csv;

    fn paper_like() -> (crate::Scenario, MemorySink, RunSummary) {
        let text = include_str!("../../../scenarios/free-space.toml");
        let mut sc = crate::Scenario::from_toml_str(text, Path::new("free-space.toml")).unwrap();
        sc.duration = sc.duration.min(3.0);
        let mut rec = MemorySink::default();
        let summary = crate::run(&sc, &mut rec, |_, _| {});
        (sc, rec, summary)
    }

    #[test]
    fn parsing_the_csv_gives_the_memory_columns_exactly() {
        let (_, rec, _) = paper_like();
        let mem = Trajectory::from_memory(&rec);
        let text = trajectory_csv(&rec);
        let parsed = Trajectory::parse(text.as_bytes(), Path::new("trajectory.csv")).unwrap();
        assert!(mem.len() > 100);
        assert_eq!(parsed, mem, "shortest round-trip floats parse back to the same bits");
        assert!(mem.mode.iter().any(|&m| MODES[m as usize] == "leader"));
    }

    #[test]
    fn a_folder_reads_back_as_the_run_in_memory() {
        let (sc, rec, summary) = paper_like();
        let dir = std::env::temp_dir().join(format!("skein-run-record-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        crate::output::write_run_folder(&dir, "name = \"x\"\n", &sc, &rec, &summary).unwrap();
        let loaded = RunRecord::load(&dir).unwrap();
        let mem = RunRecord::from_memory(&rec, &summary, "name = \"x\"\n");
        assert_eq!(loaded.trajectory, mem.trajectory);
        assert_eq!(loaded.summary_json, mem.summary_json);
        assert_eq!(loaded.events_jsonl, mem.events_jsonl);
        assert_eq!(loaded.scenario_toml, mem.scenario_toml);
        assert_eq!(loaded.folder.as_deref(), Some(dir.as_path()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_rows_are_named_by_line() {
        let p = Path::new("t.csv");
        let bad = |body: &str| {
            Trajectory::parse(format!("{TRAJECTORY_HEADER}\n{body}\n").as_bytes(), p).unwrap_err().to_string()
        };
        assert!(
            bad("0,1,consensus,1,2,3").contains("t.csv:2: 6 fields, expected 15"),
            "{}",
            bad("0,1,consensus,1,2,3")
        );
        assert!(bad("0,1,flying,0,0,0,0,0,0,0,0,0,0,0,0").contains("mode \"flying\""));
        assert!(bad("0,-1,consensus,0,0,0,0,0,0,0,0,0,0,0,0").contains("agent \"-1\""));
        assert!(bad("0,1,consensus,0,x,0,0,0,0,0,0,0,0,0,0").contains("field 5"));
        let e = Trajectory::parse("t,agent\n".as_bytes(), p).unwrap_err().to_string();
        assert!(e.contains("t.csv:1: the header must begin with"), "{e}");
        // Appended columns of a later version are skipped, not refused.
        let later = format!("{TRAJECTORY_HEADER},extra\n0,1,consensus,0,0,0,0,0,0,0,0,0,0,0,0,9\n");
        assert_eq!(Trajectory::parse(later.as_bytes(), p).unwrap().len(), 1);
    }

    #[test]
    fn folders_not_written_by_skein_are_refused() {
        let dir = std::env::temp_dir().join(format!("skein-run-record-not-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("trajectory.csv"), format!("{TRAJECTORY_HEADER}\n")).unwrap();
        let e = RunRecord::load(&dir).unwrap_err().to_string();
        assert!(e.contains("not a run folder written by skein"), "{e}");
        let e = RunRecord::load(&dir.join("missing")).unwrap_err().to_string();
        assert!(e.contains("not a folder"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
