//! `iris` and `mvie`: skein's IRIS (skein_core::region::iris) and maximum-volume inscribed
//! ellipsoid (skein_core::region::mvie) in 3-D and 4-D.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skein_core::geometry::{Ellipsoid, HPolytope};
use skein_core::region::iris::{iris as grow, IrisOptions};
use skein_core::region::mvie::{mvie as inscribe, MvieSettings};
use skein_core::region::Obstacle;

use crate::arrays::{cols, matrix_out, point, polytope, polytope_out, rows};
use crate::bad;

fn finite_nonneg(field: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("must be finite and ≥ 0, got {v}")))
    }
}

fn ellipsoid_into<'py, const D: usize>(py: Python<'py>, d: &Bound<'py, PyDict>, e: &Ellipsoid<D>) -> PyResult<()> {
    d.set_item("C", matrix_out(py, &e.c)?)?;
    d.set_item("d", PyArray1::from_slice(py, e.d.as_slice()))?;
    d.set_item("volume", e.volume())?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn iris_d<'py, const D: usize>(
    py: Python<'py>,
    obstacles: &[PyReadonlyArray2<'py, f64>],
    boxes: &[bool],
    seeds: &PyReadonlyArray2<'py, f64>,
    domain_a: &PyReadonlyArray2<'py, f64>,
    domain_b: &PyReadonlyArray1<'py, f64>,
    options: IrisOptions,
    remove_redundant: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let seeds: Vec<_> = rows(seeds, "sample", D)?.iter().map(|r| point::<D>(r)).collect();
    if seeds.is_empty() {
        return Err(bad("sample", "is empty: give at least one seed point"));
    }
    let domain: HPolytope<D> = polytope(domain_a, domain_b, "domain.A", "domain.b")?;
    let mut obs = Vec::with_capacity(obstacles.len());
    for (k, o) in obstacles.iter().enumerate() {
        let field = format!("obstacles[{k}]");
        let v = rows(o, &field, D)?;
        if boxes.get(k).copied().unwrap_or(false) {
            // A box as (min, max) rows: both of its representations, exactly as scene files
            // and scenarios give boxes to IRIS.
            if v.len() != 2 {
                return Err(bad(&field, format!("a box is 2 rows (min, max), got {}", v.len())));
            }
            if let Some(i) = (0..D).find(|&i| v[1][i] <= v[0][i]) {
                return Err(bad(
                    &format!("{field}.max[{i}]"),
                    format!(
                        "must exceed min[{i}] = {} (a box needs positive extent on every axis), got {}",
                        v[0][i], v[1][i]
                    ),
                ));
            }
            obs.push(Obstacle::from_box(&point::<D>(&v[0]), &point::<D>(&v[1])));
            continue;
        }
        if v.is_empty() {
            return Err(bad(&field, "has no vertices"));
        }
        obs.push(Obstacle::from_vertices(v.iter().map(|r| point::<D>(r)).collect()));
    }
    // The computation holds no Python object: the GIL is released for it.
    let result = py.detach(|| {
        grow(&domain, &obs, &seeds, &options).map(|r| {
            let raw = r.polytope.faces();
            let polytope = if remove_redundant { r.polytope.without_redundant() } else { r.polytope };
            (polytope, r.ellipsoid, r.iterations, raw)
        })
    });
    let (p, e, iterations, raw) = result.map_err(|e| bad("iris", e))?;
    let out = PyDict::new(py);
    let (a, b) = polytope_out(py, &p)?;
    out.set_item("A", a)?;
    out.set_item("b", b)?;
    ellipsoid_into(py, &out, &e)?;
    out.set_item("iterations", iterations)?;
    out.set_item("faces_raw", raw)?;
    Ok(out)
}

/// IRIS around the seed points (rows of `sample`); an obstacle is the convex hull of its rows,
/// or, where `boxes[k]` is true, the box of rows (min, max). See python/skein/__init__.py for
/// the documented signature.
#[pyfunction]
#[pyo3(signature = (obstacles, sample, domain_a, domain_b, *, boxes=Vec::new(), iteration_limit=100, termination_threshold=2e-2,
                    relative_termination_threshold=1e-3, initial_radius=1e-2, remove_redundant=false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn iris<'py>(
    py: Python<'py>,
    obstacles: Vec<PyReadonlyArray2<'py, f64>>,
    sample: PyReadonlyArray2<'py, f64>,
    domain_a: PyReadonlyArray2<'py, f64>,
    domain_b: PyReadonlyArray1<'py, f64>,
    boxes: Vec<bool>,
    iteration_limit: i64,
    termination_threshold: f64,
    relative_termination_threshold: f64,
    initial_radius: f64,
    remove_redundant: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if !(1..=100_000).contains(&iteration_limit) {
        return Err(bad("iteration_limit", format!("must be in [1, 100000], got {iteration_limit}")));
    }
    if !(initial_radius.is_finite() && initial_radius > 0.0) {
        return Err(bad("initial_radius", format!("must be finite and > 0, got {initial_radius}")));
    }
    let options = IrisOptions {
        absolute_termination: finite_nonneg("termination_threshold", termination_threshold)?,
        relative_termination: finite_nonneg("relative_termination_threshold", relative_termination_threshold)?,
        max_iterations: iteration_limit as usize,
        initial_radius,
        ..IrisOptions::default()
    };
    if boxes.len() > obstacles.len() {
        return Err(bad("boxes", format!("has {} flags for {} obstacles", boxes.len(), obstacles.len())));
    }
    match cols(&sample) {
        3 => iris_d::<3>(py, &obstacles, &boxes, &sample, &domain_a, &domain_b, options, remove_redundant),
        4 => iris_d::<4>(py, &obstacles, &boxes, &sample, &domain_a, &domain_b, options, remove_redundant),
        d => Err(bad("sample", format!("points have {d} coordinates; skein grows regions in 3-D or 4-D (x, y, z, t)"))),
    }
}

fn mvie_d<'py, const D: usize>(
    py: Python<'py>,
    a: &PyReadonlyArray2<'py, f64>,
    b: &PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: HPolytope<D> = polytope(a, b, "A", "b")?;
    let sol = py.detach(|| inscribe(&p, None, &MvieSettings::default())).map_err(|e| bad("mvie", e))?;
    let out = PyDict::new(py);
    ellipsoid_into(py, &out, &sol.ellipsoid)?;
    out.set_item("newton_steps", sol.newton_steps)?;
    Ok(out)
}

/// The maximum-volume ellipsoid inscribed in {x : A x ≤ b}.
#[pyfunction]
#[pyo3(name = "mvie")]
pub(crate) fn mvie<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    match cols(&a) {
        3 => mvie_d::<3>(py, &a, &b),
        4 => mvie_d::<4>(py, &a, &b),
        d => Err(bad("A", format!("has {d} columns; the inscribed ellipsoid is computed in 3-D or 4-D"))),
    }
}
