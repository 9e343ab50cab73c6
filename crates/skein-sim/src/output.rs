//! The run folder: trajectory.csv, events.jsonl, summary.json, scenario.toml and the pictures.
//!
//! Everything is written into a temporary sibling folder which is renamed into place only when
//! every file is complete, so a failed run never leaves a half-written folder (an existing folder
//! of the same name is replaced only after the new one is complete).

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::plot::{self, PlotError};
use crate::scenario::Scenario;
use crate::sink::MemorySink;
use crate::world::RunSummary;

/// The header of trajectory.csv (columns may be appended later, never renamed).
pub const TRAJECTORY_HEADER: &str = "t,agent,mode,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz";

/// Writing the run folder failed.
#[derive(Debug, Error)]
pub enum OutputError {
    /// File-system error at `path`.
    #[error("{path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Drawing failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The output path has no file name (e.g. `/` or `..`).
    #[error("{0}: not a usable output folder name")]
    BadPath(PathBuf),
    /// The output path exists and is not a skein run folder, so it is not replaced.
    #[error("{0}: exists and is not a skein run folder (no summary.json and trajectory.csv); refusing to replace it")]
    NotARunFolder(PathBuf),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

fn push_f64(s: &mut String, x: f64) {
    let mut b = ryu::Buffer::new();
    // `+ 0.0` turns −0 into 0 so that the file never shows "-0.0".
    s.push_str(if x.is_finite() {
        b.format_finite(x + 0.0)
    } else if x.is_nan() {
        "NaN"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    });
}

/// trajectory.csv as text (deterministic: shortest round-trip float formatting).
pub fn trajectory_csv(rec: &MemorySink) -> String {
    let mut s = String::with_capacity(rec.samples.len() * 160);
    s.push_str(TRAJECTORY_HEADER);
    s.push('\n');
    for r in &rec.samples {
        push_f64(&mut s, r.t);
        let _ = write!(s, ",{},{}", r.agent, r.mode.map_or("leader", |m| m.as_str()));
        for v in [&r.state.p, &r.state.v, &r.state.a, &r.jerk] {
            for c in v.iter() {
                s.push(',');
                push_f64(&mut s, *c);
            }
        }
        s.push('\n');
    }
    s
}

/// events.jsonl as text: one JSON object per line with at least `t`, `agent` and `kind`.
pub fn events_jsonl(rec: &MemorySink) -> String {
    let mut s = String::new();
    for e in &rec.events {
        s.push_str(&serde_json::to_string(e).expect("events serialise: plain data, finite-or-null floats"));
        s.push('\n');
    }
    s
}

/// summary.json as text.
pub fn summary_json(summary: &RunSummary) -> String {
    let mut s = serde_json::to_string_pretty(summary).expect("summary serialises: plain data");
    s.push('\n');
    s
}

/// An existing path may be replaced only if it is an empty folder or an earlier run folder, so
/// that `--out ~` or `--out src` never deletes anything of the user's.
fn is_replaceable(out: &Path) -> bool {
    if !out.is_dir() {
        return false;
    }
    let empty = fs::read_dir(out).map(|mut d| d.next().is_none()).unwrap_or(false);
    empty
        || (out.join("summary.json").is_file() && out.join("trajectory.csv").is_file())
        || (out.join("report.json").is_file() && out.join("runs.csv").is_file())
}

/// Checks, before a run, that `out` can receive a run folder: it has a name and is either absent,
/// an empty folder, or an earlier run folder.
pub fn check_out_path(out: &Path) -> Result<(), OutputError> {
    if out.file_name().is_none() {
        return Err(OutputError::BadPath(out.to_path_buf()));
    }
    if out.exists() && !is_replaceable(out) {
        return Err(OutputError::NotARunFolder(out.to_path_buf()));
    }
    Ok(())
}

/// Writes the complete run folder at `out` (atomically replaced).
pub fn write_run_folder(
    out: &Path,
    scenario_text: &str,
    sc: &Scenario,
    rec: &MemorySink,
    summary: &RunSummary,
) -> Result<(), OutputError> {
    write_run_folder_with(out, scenario_text, sc, rec, summary, &[])
}

/// [`write_run_folder`] with further files (name, text), e.g. a networked run's network.json.
pub fn write_run_folder_with(
    out: &Path,
    scenario_text: &str,
    sc: &Scenario,
    rec: &MemorySink,
    summary: &RunSummary,
    extra: &[(String, String)],
) -> Result<(), OutputError> {
    replace_folder(out, |tmp| {
        for (name, text) in extra {
            let p = tmp.join(name);
            fs::write(&p, text).map_err(io(&p))?;
        }
        let w = |file: &str, text: &str| {
            let p = tmp.join(file);
            fs::write(&p, text).map_err(io(&p))
        };
        w("trajectory.csv", &trajectory_csv(rec))?;
        w("events.jsonl", &events_jsonl(rec))?;
        w("summary.json", &summary_json(summary))?;
        w("scenario.toml", scenario_text)?;
        plot::write_plots(tmp, sc, &rec.samples, &rec.events)?;
        Ok(())
    })
}

/// Writes a folder of text files at `out` (atomically replaced; `out` must be absent, empty, or
/// an earlier run or batch folder).
pub fn write_files(out: &Path, files: &[(String, String)]) -> Result<(), OutputError> {
    replace_folder(out, |tmp| {
        for (name, text) in files {
            let p = tmp.join(name);
            fs::write(&p, text).map_err(io(&p))?;
        }
        Ok(())
    })
}

fn replace_folder(out: &Path, fill: impl FnOnce(&Path) -> Result<(), OutputError>) -> Result<(), OutputError> {
    check_out_path(out)?;
    let name = out.file_name().ok_or_else(|| OutputError::BadPath(out.to_path_buf()))?.to_string_lossy().into_owned();
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).map_err(io(&parent))?;
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    fs::create_dir(&tmp).map_err(io(&tmp))?;
    let result = fill(&tmp);
    if let Err(e) = result {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    if out.exists() {
        let old = parent.join(format!(".{name}.old-{}", std::process::id()));
        fs::rename(out, &old).map_err(io(out))?;
        fs::rename(&tmp, out).map_err(io(out))?;
        let _ = fs::remove_dir_all(&old);
    } else {
        fs::rename(&tmp, out).map_err(io(out))?;
    }
    Ok(())
}
