//! NumPy arrays in and out, checked: shape, finiteness, the field named in every error.

use nalgebra::SVector;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use skein_core::geometry::HPolytope;

use crate::bad;

/// Rows of a (n, cols) array as owned vectors, after checking the column count and that every
/// entry is finite.
pub(crate) fn rows(a: &PyReadonlyArray2<'_, f64>, field: &str, cols: usize) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    let (n, c) = v.dim();
    if c != cols {
        return Err(bad(field, format!("has shape ({n}, {c}), expected ({n}, {cols})")));
    }
    let mut out = Vec::with_capacity(n);
    for (i, row) in v.outer_iter().enumerate() {
        let r: Vec<f64> = row.iter().copied().collect();
        if let Some(k) = r.iter().position(|x| !x.is_finite()) {
            return Err(bad(&format!("{field}[{i}][{k}]"), format!("must be finite, got {}", r[k])));
        }
        out.push(r);
    }
    Ok(out)
}

/// A 1-D array of length `len` (any length when `None`), finite.
pub(crate) fn vector(a: &PyReadonlyArray1<'_, f64>, field: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some(n) = len {
        if v.len() != n {
            return Err(bad(field, format!("has {} entries, expected {n}", v.len())));
        }
    }
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(bad(&format!("{field}[{k}]"), format!("must be finite, got {}", v[k])));
    }
    Ok(v)
}

/// The columns of a 2-D array (its second dimension), for picking the dimension D.
pub(crate) fn cols(a: &PyReadonlyArray2<'_, f64>) -> usize {
    a.as_array().dim().1
}

/// A point of D coordinates from a row already checked to have D entries.
pub(crate) fn point<const D: usize>(r: &[f64]) -> SVector<f64, D> {
    SVector::<f64, D>::from_iterator(r.iter().copied())
}

/// The polytope {x : A x ≤ b} from checked arrays (`field` names A; b is `field_b`).
pub(crate) fn polytope<const D: usize>(
    a: &PyReadonlyArray2<'_, f64>,
    b: &PyReadonlyArray1<'_, f64>,
    field: &str,
    field_b: &str,
) -> PyResult<HPolytope<D>> {
    let a = rows(a, field, D)?;
    let b = vector(b, field_b, Some(a.len()))?;
    if a.is_empty() {
        return Err(bad(field, "has no faces"));
    }
    if let Some(k) = a.iter().position(|r| r.iter().all(|x| *x == 0.0)) {
        return Err(bad(&format!("{field}[{k}]"), "is a zero normal"));
    }
    Ok(HPolytope::new(a.iter().map(|r| point::<D>(r)).collect(), b))
}

/// (A, b) as NumPy arrays.
pub(crate) type Faces<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// (A, b) of a polytope as NumPy arrays ((m, D) and (m,)).
pub(crate) fn polytope_out<'py, const D: usize>(py: Python<'py>, p: &HPolytope<D>) -> PyResult<Faces<'py>> {
    let a: Vec<Vec<f64>> = p.a.iter().map(|r| r.iter().copied().collect()).collect();
    let a = if a.is_empty() {
        PyArray2::zeros(py, [0, D], false)
    } else {
        PyArray2::from_vec2(py, &a).map_err(|e| bad("A", e))?
    };
    Ok((a, PyArray1::from_slice(py, &p.b)))
}

/// A D×D matrix as a NumPy array.
pub(crate) fn matrix_out<'py, const D: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, D, D>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..D).map(|i| (0..D).map(|j| m[(i, j)]).collect()).collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| bad("C", e))
}
