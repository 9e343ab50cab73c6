//! `skein._native`: the extension module under the Python package `skein` (python/skein).
//!
//! The Python layer turns user input into float64 NumPy arrays and validates shapes with the
//! field named; this layer checks everything again (it is importable on its own), never panics
//! on any input, converts skein's typed errors into Python exceptions carrying the message the
//! CLI prints, and releases the GIL while skein computes ([`Python::detach`]).

mod arrays;
mod plan;
mod regions;
mod runs;

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    _native,
    ScenarioError,
    PyValueError,
    "A scenario (file or dict) that skein refuses; the message is the one `skein run` prints."
);
create_exception!(
    _native,
    RunFolderError,
    PyValueError,
    "A folder that is not a complete run folder written by skein."
);

/// A `ValueError` naming the argument (the message is "field: what is wrong").
pub(crate) fn bad(field: &str, why: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{field}: {why}"))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("RunFolderError", m.py().get_type::<RunFolderError>())?;
    m.add_function(wrap_pyfunction!(regions::iris, m)?)?;
    m.add_function(wrap_pyfunction!(regions::mvie, m)?)?;
    m.add_class::<plan::Plan>()?;
    m.add_function(wrap_pyfunction!(plan::plan_leader, m)?)?;
    m.add_function(wrap_pyfunction!(plan::plan_switch, m)?)?;
    m.add_function(wrap_pyfunction!(runs::run, m)?)?;
    m.add_function(wrap_pyfunction!(runs::load, m)?)?;
    m.add_function(wrap_pyfunction!(runs::scenario_json, m)?)?;
    Ok(())
}
