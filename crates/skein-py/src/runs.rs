//! `run` (a scenario, in memory or into a run folder, as `skein run` does) and `load` (a run
//! folder read back), both through skein_sim::run_record so that the two give the same values.

use std::path::{Path, PathBuf};
use std::time::Instant;

use numpy::PyArray1;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skein_sim::folder::OwnedFolder;
use skein_sim::output::{check_out_path, OutputError, RunWriter};
use skein_sim::run_record::{LoadError, RunRecord, MODES, STATE_COLUMNS};
use skein_sim::{MemorySink, Scenario};

use crate::{RunFolderError, ScenarioError};

fn output_error(e: OutputError) -> PyErr {
    match e {
        OutputError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => RunFolderError::new_err(e.to_string()),
    }
}

fn load_error(e: LoadError) -> PyErr {
    match e {
        LoadError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => RunFolderError::new_err(e.to_string()),
    }
}

/// A scenario's TOML text from JSON text (a Python dict dumped by the wrapper).
fn toml_of_json(json: &str, name: &Path) -> PyResult<String> {
    let value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| ScenarioError::new_err(format!("{}: {e}", name.display())))?;
    if !value.is_object() {
        return Err(ScenarioError::new_err(format!("{}: a scenario is a table (a dict), got {value}", name.display())));
    }
    toml::to_string(&value)
        .map_err(|e| ScenarioError::new_err(format!("{}: not expressible as TOML: {e}", name.display())))
}

fn record_out<'py>(py: Python<'py>, rec: RunRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("summary_json", rec.summary_json)?;
    d.set_item("events_jsonl", rec.events_jsonl)?;
    d.set_item("scenario_toml", rec.scenario_toml)?;
    d.set_item("folder", rec.folder)?;
    d.set_item("version", rec.version)?;
    d.set_item("modes", MODES.to_vec())?;
    let tr = rec.trajectory;
    let cols = PyDict::new(py);
    cols.set_item("t", PyArray1::from_vec(py, tr.t))?;
    cols.set_item("agent", PyArray1::from_vec(py, tr.agent))?;
    cols.set_item("mode", PyArray1::from_vec(py, tr.mode))?;
    for (name, c) in STATE_COLUMNS.iter().zip(tr.x) {
        let a = PyArray1::from_vec(py, c);
        cols.set_item(*name, a)?;
    }
    d.set_item("trajectory", cols)?;
    Ok(d)
}

/// Runs a scenario given as TOML text (`json=True`: JSON text of a table) named `name` in
/// messages; into the run folder `out` (as `skein run --out`) or in memory.
#[pyfunction]
#[pyo3(signature = (text, name, *, json=false, out=None, reproducible=false))]
pub(crate) fn run<'py>(
    py: Python<'py>,
    text: &str,
    name: PathBuf,
    json: bool,
    out: Option<PathBuf>,
    reproducible: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let text = if json { toml_of_json(text, &name)? } else { text.to_string() };
    let sc = Scenario::from_toml_str(&text, &name).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    let finish = |mut summary: skein_sim::RunSummary, wall: f64| {
        summary.wall_time = if reproducible { None } else { Some(wall) };
        if reproducible {
            summary.cycle_compute_ms = None;
            summary.cycle_compute_mean_ms = None;
        }
        summary
    };
    let rec = match out {
        None => py.detach(|| {
            let mut sink = MemorySink::default();
            let start = Instant::now();
            let summary = skein_sim::run(&sc, &mut sink, |_, _| {});
            let summary = finish(summary, start.elapsed().as_secs_f64());
            RunRecord::from_memory(&sink, &summary, &text)
        }),
        Some(out) => {
            let dir = py.detach(|| -> Result<PathBuf, OutputError> {
                check_out_path(&out)?;
                let folder = OwnedFolder::create(&out, "run")?;
                let mut sink = RunWriter::new(&folder)?;
                let start = Instant::now();
                let summary = skein_sim::run(&sc, &mut sink, |_, _| {});
                let summary = finish(summary, start.elapsed().as_secs_f64());
                sink.finish(&folder, &text, &sc, &summary, &[])?;
                let dir = folder.out().to_path_buf();
                folder.commit()?;
                Ok(dir)
            });
            let dir = dir.map_err(output_error)?;
            py.detach(|| RunRecord::load(&dir)).map_err(load_error)?
        }
    };
    record_out(py, rec)
}

/// Reads a run folder written by skein.
#[pyfunction]
pub(crate) fn load(py: Python<'_>, dir: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let rec = py.detach(|| RunRecord::load(&dir)).map_err(load_error)?;
    record_out(py, rec)
}

/// A scenario file as JSON text (for the wrapper's `read_scenario`, which gives a dict).
#[pyfunction]
pub(crate) fn scenario_json(path: PathBuf) -> PyResult<String> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyOSError::new_err(format!("{}: cannot read: {e}", path.display())))?;
    // Validated first, so that the dict is one `run` accepts.
    Scenario::from_toml_str(&text, &path).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    let value: toml::Value =
        toml::from_str(&text).map_err(|e| ScenarioError::new_err(format!("{}: {e}", path.display())))?;
    serde_json::to_string(&value).map_err(|e| ScenarioError::new_err(format!("{}: {e}", path.display())))
}
