//! `usr_gym._core`: the Python binding of `usr_core`. Conversions, errors and GIL release only;
//! every piece of simulation logic lives in the core crate.
//!
//! - Configurations cross the boundary as JSON text (the Python side serialises dicts / TOML);
//!   the core's error type maps to `ValueError` (`Error::Config`, `Error::Invalid`) or
//!   `TypeError` (`Error::Type`), always naming the field.
//! - Stepping releases the GIL (`Python::detach`) and runs inside `catch_unwind`: a Rust panic
//!   becomes a `RuntimeError` naming the operation, never a `PanicException`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};
use usr_core::batch::Batch;
use usr_core::config::Config;
use usr_core::Error;

/// A pair of `(K, N)` arrays.
type ArrayPair<'py> = (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
);

fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Type { .. } => PyTypeError::new_err(e.to_string()),
        Error::Config { .. } | Error::Invalid(_) => PyValueError::new_err(e.to_string()),
    }
}

fn guarded<T>(what: &str, f: impl FnOnce() -> T) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
            .unwrap_or_else(|| "unknown panic".into());
        PyRuntimeError::new_err(format!("internal error in {what}: {msg} (please report)"))
    })
}

fn parse_config(config_json: &str) -> PyResult<Config> {
    guarded("config parsing", || Config::from_json(config_json))?.map_err(to_py_err)
}

/// The default configuration (every key) as JSON text.
#[pyfunction]
fn default_config_json() -> String {
    Config::default().to_json()
}

/// Parse and validate a configuration; returns it with every default filled in, as JSON.
#[pyfunction]
fn validate_config_json(config_json: &str) -> PyResult<String> {
    Ok(parse_config(config_json)?.to_json())
}

/// Names of the per-robot metrics, in order.
#[pyfunction]
fn metric_names() -> Vec<&'static str> {
    usr_core::metrics::METRIC_NAMES.to_vec()
}

/// `(name, width, unit)` of the channels `simulate` records.
#[pyfunction]
fn channels() -> Vec<(&'static str, &'static str, &'static str)> {
    usr_core::record::CHANNELS.to_vec()
}

/// Simulate one robot; returns `(arrays, info)`.
#[pyfunction]
#[pyo3(signature = (config_json, duration, record_every = 1, seed = 0))]
fn simulate<'py>(
    py: Python<'py>,
    config_json: &str,
    duration: f64,
    record_every: usize,
    seed: u64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let cfg = parse_config(config_json)?;
    let traj = py
        .detach(|| {
            guarded("simulate", || {
                usr_core::record::simulate(&cfg, duration, record_every, seed)
            })
        })?
        .map_err(to_py_err)?;
    let arrays = PyDict::new(py);
    let samples = traj.samples;
    for (ch, (_, kind, _)) in traj.channels.into_iter().zip(usr_core::record::CHANNELS) {
        if kind == "1" {
            arrays.set_item(ch.name, ch.data.into_pyarray(py))?;
        } else {
            let a = Array2::from_shape_vec((samples, ch.width), ch.data)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            arrays.set_item(ch.name, a.into_pyarray(py))?;
        }
    }
    let info = PyDict::new(py);
    let metrics = PyDict::new(py);
    for (k, v) in traj.metrics {
        metrics.set_item(k, v)?;
    }
    info.set_item("metrics", metrics)?;
    info.set_item("diverged", traj.diverged.is_some())?;
    info.set_item("diverged_reason", traj.diverged)?;
    info.set_item("events", traj.events)?;
    info.set_item("evaluations", traj.evaluations)?;
    info.set_item("steps", traj.steps)?;
    info.set_item(
        "min_interval_steps",
        if traj.min_interval_steps == u64::MAX {
            None
        } else {
            Some(traj.min_interval_steps)
        },
    )?;
    Ok((arrays, info))
}

/// K robots stepped together in Rust. See `usr_gym.BatchSimulator` for the documented wrapper.
#[pyclass(module = "usr_gym._core", name = "BatchSimulator")]
struct PyBatchSimulator {
    inner: Batch,
    config_json: String,
}

#[pymethods]
impl PyBatchSimulator {
    #[new]
    #[pyo3(signature = (config_json, num_envs, seed = 0, num_threads = None))]
    fn new(
        py: Python<'_>,
        config_json: &str,
        num_envs: usize,
        seed: u64,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        let cfg = parse_config(config_json)?;
        let config_json = cfg.to_json();
        let inner = py
            .detach(|| {
                guarded("BatchSimulator()", || {
                    Batch::new(cfg, num_envs, seed, num_threads)
                })
            })?
            .map_err(to_py_err)?;
        Ok(Self { inner, config_json })
    }

    /// Number of robots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Joints per robot (N - 1).
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.config().robot.n_joints()
    }

    /// Integration step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.config().dt
    }

    /// Worker threads.
    #[getter]
    fn num_threads(&self) -> usize {
        self.inner.num_threads()
    }

    /// The validated configuration (all keys) as JSON.
    #[getter]
    fn config_json(&self) -> String {
        self.config_json.clone()
    }

    /// Advance every robot `n_steps` steps of dt, with the GIL released.
    fn step(&mut self, py: Python<'_>, n_steps: usize) -> PyResult<()> {
        let inner = &mut self.inner;
        py.detach(|| guarded("BatchSimulator.step", || inner.step(n_steps)))
    }

    /// Reset robots where `mask` is true (all if None); `seed` restarts their noise streams.
    #[pyo3(signature = (mask = None, seed = None))]
    fn reset(
        &mut self,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        let m = match &mask {
            Some(a) => Some(
                a.as_slice()
                    .map_err(|e| PyValueError::new_err(format!("mask: {e}")))?,
            ),
            None => None,
        };
        guarded("BatchSimulator.reset", || self.inner.reset(m, seed))?.map_err(to_py_err)
    }

    /// Set `section.key` per robot (values of length num_envs or 1).
    fn set_params(&mut self, name: &str, values: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let v = values
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("values: {e}")))?;
        guarded("BatchSimulator.set_params", || {
            self.inner.set_param(name, v)
        })?
        .map_err(to_py_err)
    }

    /// Current value of `section.key` per robot.
    fn get_params<'py>(
        &self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let v = self.inner.get_param(name).map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
    }

    /// Start a new metrics window for every robot.
    fn clear_metrics(&mut self) {
        self.inner.clear_metrics();
    }

    /// Per-robot metrics of the current window, a dict of arrays of length num_envs.
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let names = usr_core::metrics::METRIC_NAMES;
        let k = self.inner.len();
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(k); names.len()];
        let mut events = Vec::with_capacity(k);
        let mut evals = Vec::with_capacity(k);
        let mut steps = Vec::with_capacity(k);
        let mut min_int = Vec::with_capacity(k);
        for r in self.inner.robots() {
            for (c, v) in cols.iter_mut().zip(r.metrics().values()) {
                c.push(v);
            }
            let st = r.trigger_stats();
            events.push(st.events);
            evals.push(r.evaluations());
            steps.push(st.steps);
            min_int.push(if st.min_interval_steps == u64::MAX {
                0
            } else {
                st.min_interval_steps
            });
        }
        let d = PyDict::new(py);
        for (name, c) in names.iter().zip(cols) {
            d.set_item(*name, c.into_pyarray(py))?;
        }
        d.set_item("events", events.into_pyarray(py))?;
        d.set_item("evaluations", evals.into_pyarray(py))?;
        d.set_item("steps", steps.into_pyarray(py))?;
        d.set_item("min_interval_steps", min_int.into_pyarray(py))?;
        Ok(d)
    }

    /// Current state of every robot, a dict of arrays (first axis: robot).
    fn state<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let k = self.inner.len();
        let n = self.n_joints();
        let scal = [
            "t",
            "theta",
            "px",
            "py",
            "v_theta",
            "v_t",
            "v_n",
            "e_s",
            "e_theta",
            "theta_ref",
            "phi_0",
            "s",
            "gamma",
            "kappa",
            "delta",
            "head_rel",
            "psi",
        ];
        let vecs = [
            "phi", "v_phi", "phi_d", "u", "d", "zhat_1", "zhat_2", "zhat_3",
        ];
        let mut sc: Vec<Vec<f64>> = vec![Vec::with_capacity(k); scal.len()];
        let mut vc: Vec<Vec<f64>> = vec![Vec::with_capacity(k * n); vecs.len()];
        let mut diverged = Vec::with_capacity(k);
        let mut events = Vec::with_capacity(k);
        for r in self.inner.robots_mut() {
            let i = r.index();
            let head_rel = r.head_relative();
            let x = r.state();
            let g = r.guidance_output();
            let vals = [
                r.time(),
                x[i.theta()],
                x[i.px()],
                x[i.py()],
                x[i.v_theta()],
                x[i.v_t()],
                x[i.v_n()],
                g.e_s,
                g.e_theta,
                g.theta_ref,
                g.phi_0,
                g.s,
                g.gamma,
                g.kappa,
                g.delta,
                head_rel,
                r.gait_phase(),
            ];
            for (c, v) in sc.iter_mut().zip(vals) {
                c.push(v);
            }
            let (z1, z2, z3) = r.estimates();
            let parts: [&[f64]; 8] = [
                &x[i.phi()],
                &x[i.v_phi()],
                r.reference().0,
                r.torques(),
                r.disturbance(),
                z1,
                z2,
                z3,
            ];
            for (c, v) in vc.iter_mut().zip(parts) {
                c.extend_from_slice(v);
            }
            diverged.push(r.diverged().is_some());
            events.push(r.trigger_stats().events);
        }
        let d = PyDict::new(py);
        for (name, c) in scal.iter().zip(sc) {
            d.set_item(*name, c.into_pyarray(py))?;
        }
        for (name, c) in vecs.iter().zip(vc) {
            let a = Array2::from_shape_vec((k, n), c)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            d.set_item(*name, a.into_pyarray(py))?;
        }
        d.set_item("diverged", diverged.into_pyarray(py))?;
        d.set_item("events", events.into_pyarray(py))?;
        Ok(d)
    }

    /// Link centre positions `(x, y)`, each of shape (num_envs, N), m.
    fn link_positions<'py>(&mut self, py: Python<'py>) -> PyResult<ArrayPair<'py>> {
        let k = self.inner.len();
        let links = self.n_joints() + 1;
        let mut xs = vec![0.0; k * links];
        let mut ys = vec![0.0; k * links];
        for (j, r) in self.inner.robots_mut().iter_mut().enumerate() {
            r.link_positions(
                &mut xs[j * links..(j + 1) * links],
                &mut ys[j * links..(j + 1) * links],
            );
        }
        let xa = Array2::from_shape_vec((k, links), xs)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let ya = Array2::from_shape_vec((k, links), ys)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((xa.into_pyarray(py), ya.into_pyarray(py)))
    }

    /// Diverged reason per robot (None where fine).
    fn diverged_reasons(&self) -> Vec<Option<&'static str>> {
        self.inner.robots().iter().map(|r| r.diverged()).collect()
    }

    /// The path's sample points `(x, y)`, m.
    fn path_points<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray1<f64>>,
    ) {
        let (x, y) = self.inner.robots()[0].path().samples();
        (x.to_vec().into_pyarray(py), y.to_vec().into_pyarray(py))
    }
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBatchSimulator>()?;
    m.add_function(wrap_pyfunction!(default_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(channels, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
