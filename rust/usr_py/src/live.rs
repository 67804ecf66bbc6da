//! The step result of a vector-env step in which every env is live (none ended, none was
//! reset): Gymnasium's `(obs, reward, terminated, truncated, info)` as fresh numpy arrays, built
//! from the step's buffers in one call. The info holds each record field (`STEP_FIELDS`, float64;
//! the flag fields as bool) followed by its all-true mask `_<field>`, one array each.

use numpy::ndarray::ArrayView1;
use numpy::{Element, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use usr_core::env::{StepOut, STEP_FIELDS, STEP_FLAGS};

/// Where a record field's info entry comes from: a row of the float64 table, or (a flag) of
/// the bool table.
#[derive(Clone, Copy)]
enum Source {
    Value(usize),
    Flag(usize),
}

/// The info's layout, made once: the record columns of the two tables' rows, and per record
/// field (in `STEP_FIELDS` order) its interned key, its mask's key `_<field>` and its row.
pub(crate) struct InfoKeys {
    value_cols: Vec<usize>,
    flag_cols: Vec<usize>,
    keys: Vec<(Py<PyString>, Py<PyString>, Source)>,
}

impl InfoKeys {
    pub(crate) fn new(py: Python<'_>) -> Self {
        let (value_cols, flag_cols): (Vec<usize>, Vec<usize>) =
            (0..STEP_FIELDS.len()).partition(|j| !STEP_FLAGS.contains(j));
        // each field's row in its table, in the order of `value_cols` / `flag_cols`
        let (mut next_value, mut next_flag) = (0, 0);
        let keys = STEP_FIELDS
            .iter()
            .enumerate()
            .map(|(j, f)| {
                let source = if STEP_FLAGS.contains(&j) {
                    next_flag += 1;
                    Source::Flag(next_flag - 1)
                } else {
                    next_value += 1;
                    Source::Value(next_value - 1)
                };
                (
                    PyString::intern(py, f).unbind(),
                    PyString::intern(py, &format!("_{f}")).unbind(),
                    source,
                )
            })
            .collect();
        Self {
            value_cols,
            flag_cols,
            keys,
        }
    }
}

/// A new `(rows, n)` array with element `(r, i)` set to `f(r, i)`.
fn table<'py, T: Element>(
    py: Python<'py>,
    rows: usize,
    n: usize,
    f: impl Fn(usize, usize) -> T,
) -> Bound<'py, PyArray2<T>> {
    // SAFETY: a new C-ordered array of `rows * n` elements (no other reference to it); each
    // element is written once, through the raw pointer, before the array is returned.
    unsafe {
        let a = PyArray2::<T>::new(py, [rows, n], false);
        let p = a.data();
        for r in 0..rows {
            for i in 0..n {
                p.add(r * n + i).write(f(r, i));
            }
        }
        a
    }
}

/// Row `r` of `t` as a 1-D array that views it (`t` is its base, kept alive by it).
fn row<'py, T: Element>(t: &Bound<'py, PyArray2<T>>, r: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = t.shape()[1];
    // SAFETY: `t` is a new C-ordered array that nothing writes to while the slice is used.
    let s = unsafe { t.as_slice()? };
    let v = ArrayView1::from(&s[r * n..(r + 1) * n]);
    // SAFETY: `v` lies inside `t`, which the new array holds as its base.
    Ok(unsafe { PyArray1::borrow_from_array(&v, t.clone().into_any()) }.into_any())
}

/// The result tuple of a live step from the step's buffers `b` (`k` envs, observations of
/// `d` elements; only read). `obs`, `reward`, `terminated` and `truncated` are new
/// arrays; the info's values are the rows of two new arrays (float64, and bool for the flags
/// and the masks), each key its own row.
pub(crate) fn results<'py>(
    py: Python<'py>,
    b: &StepOut<'_>,
    (k, d): (usize, usize),
    keys: &InfoKeys,
) -> PyResult<Bound<'py, PyTuple>> {
    let nf = STEP_FIELDS.len();
    if b.obs.len() != k * d || b.record.len() != k * nf {
        return Err(pyo3::exceptions::PyRuntimeError::new_err(
            "internal error in VecEnvCore.live_results: buffer sizes (please report)",
        ));
    }
    // SAFETY: a new C-ordered (k, d) array (no other reference to it), every element copied
    // in before it is returned.
    let obs = unsafe {
        let a = PyArray2::<f32>::new(py, [k, d], false);
        std::ptr::copy_nonoverlapping(b.obs.as_ptr(), a.data(), k * d);
        a
    };
    let (value_cols, flag_cols) = (&keys.value_cols, &keys.flag_cols);
    let values = table(py, value_cols.len(), k, |r, i| {
        b.record[i * nf + value_cols[r]]
    });
    // the flags' rows, then the masks' (all true)
    let nflags = flag_cols.len();
    let bools = table(py, nflags + nf, k, |r, i| {
        r >= nflags || b.record[i * nf + flag_cols[r]] != 0.0
    });
    let info = PyDict::new(py);
    for (j, (key, mask, source)) in keys.keys.iter().enumerate() {
        let value = match *source {
            Source::Value(r) => row(&values, r)?,
            Source::Flag(r) => row(&bools, r)?,
        };
        info.set_item(key.bind(py), value)?;
        info.set_item(mask.bind(py), row(&bools, nflags + j)?)?;
    }
    PyTuple::new(
        py,
        [
            obs.into_any(),
            PyArray1::from_slice(py, b.reward).into_any(),
            PyArray1::from_slice(py, b.terminated).into_any(),
            PyArray1::from_slice(py, b.truncated).into_any(),
            info.into_any(),
        ],
    )
}
