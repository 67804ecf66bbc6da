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
use pyo3::types::{PyBytes, PyDict};
use std::panic::{catch_unwind, AssertUnwindSafe};
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::Error;

/// A pair of `(K, N)` arrays.
type ArrayPair<'py> = (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
);

/// A path's `(x, y)` sample arrays.
type PathPoints<'py> = (
    Bound<'py, numpy::PyArray1<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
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
    usr_core::sim::metrics::METRIC_NAMES.to_vec()
}

/// `(name, width, unit)` of the channels `simulate` records.
#[pyfunction]
fn channels() -> Vec<(&'static str, &'static str, &'static str)> {
    usr_core::sim::record::channels()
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
                usr_core::sim::record::simulate(&cfg, duration, record_every, seed)
            })
        })?
        .map_err(to_py_err)?;
    let arrays = PyDict::new(py);
    let samples = traj.samples;
    for (ch, (_, kind, _)) in traj
        .channels
        .into_iter()
        .zip(usr_core::sim::record::channels())
    {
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

fn parse_gains(gains_json: &str) -> PyResult<usr_core::control::fixed_time::FtGains> {
    let de = &mut serde_json::Deserializer::from_str(gains_json);
    let g: usr_core::control::fixed_time::FtGains = serde_path_to_error_free(de)?;
    g.validate("gains").map_err(to_py_err)?;
    Ok(g)
}

fn serde_path_to_error_free<'de, T: serde::Deserialize<'de>>(
    de: &mut serde_json::Deserializer<serde_json::de::StrRead<'de>>,
) -> PyResult<T> {
    T::deserialize(de).map_err(|e| PyValueError::new_err(format!("gains: {e}")))
}

/// Lemma 4 (Eq. 15): measured settling time `T(z0)` for each `z0` (quadrature of `dz / z'`).
/// `gains_json` holds the `FtGains` keys (a, b, c, l_1, l_2, p, q, k, lam_in_rule, lam_in).
#[pyfunction]
fn lemma4_settling(gains_json: &str, z0s: Vec<f64>) -> PyResult<Vec<(f64, f64)>> {
    let g = parse_gains(gains_json)?;
    guarded("lemma4_settling", || {
        usr_core::control::fixed_time::lemma4_settling_report(&g, &z0s)
    })
}

/// Settling-time bounds for the gains: (16), the provable bound, and (7), (9) under the
/// parameter mapping of docs/model.md (Lemma 2: p1=l1, p2=l2, q1=q, q2=p; Lemma 3: p1=l1,
/// p2=l2, q1=pk, q2=qk).
#[pyfunction]
fn fixed_time_bounds(gains_json: &str) -> PyResult<Vec<(&'static str, f64)>> {
    use usr_core::control::fixed_time::{t_max_lemma2, t_max_lemma3};
    let g = parse_gains(gains_json)?;
    Ok(vec![
        ("eq16", g.t_max_16()),
        ("provable", g.t_max_provable()),
        ("eq7", t_max_lemma2(g.l_1, g.l_2, g.q, g.p, g.k)),
        ("eq9", t_max_lemma3(g.l_1, g.l_2, g.p * g.k, g.q * g.k)),
        ("lam_in", g.lam_in()),
    ])
}

/// Observer analysis (A.7)-(A.13) of the configuration's observer gains.
#[pyfunction]
fn observer_analysis<'py>(py: Python<'py>, config_json: &str) -> PyResult<Bound<'py, PyDict>> {
    let cfg = parse_config(config_json)?;
    let a = usr_core::control::observer::analyse(&cfg.observer).map_err(to_py_err)?;
    let d = PyDict::new(py);
    d.set_item("hurwitz_1", a.hurwitz_1)?;
    d.set_item("hurwitz_2", a.hurwitz_2)?;
    d.set_item("eig_h1_max_real", a.eig_h1_max_real)?;
    d.set_item("eig_h2_max_real", a.eig_h2_max_real)?;
    d.set_item("m1_eig", a.m1_eig)?;
    d.set_item("m2_eig", a.m2_eig)?;
    d.set_item("t_bound_21", a.t_bound_21)?;
    Ok(d)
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

    /// The complete state (every robot's configuration, parameters, dynamic state and random
    /// streams) as bytes; `BatchSimulator.from_state` continues bit-identically from it.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = guarded("BatchSimulator.get_state", || self.inner.save_state())?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Rebuild a simulator from `get_state()` bytes.
    #[staticmethod]
    #[pyo3(signature = (state, num_threads = None))]
    fn from_state(py: Python<'_>, state: &[u8], num_threads: Option<usize>) -> PyResult<Self> {
        let inner = py
            .detach(|| {
                guarded("BatchSimulator.from_state", || {
                    Batch::load_state(state, num_threads)
                })
            })?
            .map_err(to_py_err)?;
        let config_json = inner.config().to_json();
        Ok(Self { inner, config_json })
    }

    /// Number of robots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Joints per robot (N - 1; the largest over the robots if they differ).
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.max_joints()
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

    /// Start a new interval window for every robot (the episode window is kept).
    fn clear_interval_metrics(&mut self) {
        self.inner.clear_interval_metrics();
    }

    /// Give robot `index` a new scenario and reset it; streams continue unless `seed` is given
    /// (then they restart at `(seed, stream)`, `stream` defaulting to `index`).
    #[pyo3(signature = (index, config_json, seed = None, stream = None))]
    fn reconfigure(
        &mut self,
        py: Python<'_>,
        index: usize,
        config_json: &str,
        seed: Option<u64>,
        stream: Option<u64>,
    ) -> PyResult<()> {
        let cfg = parse_config(config_json)?;
        let inner = &mut self.inner;
        py.detach(|| {
            guarded("BatchSimulator.reconfigure", || {
                inner.reconfigure(index, cfg, seed, stream)
            })
        })?
        .map_err(to_py_err)
    }

    /// Per-robot metrics of the current window, a dict of arrays of length num_envs.
    #[pyo3(signature = (window = "episode"))]
    fn metrics<'py>(&self, py: Python<'py>, window: &str) -> PyResult<Bound<'py, PyDict>> {
        let interval = match window {
            "episode" => false,
            "interval" => true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "window must be 'episode' or 'interval', got '{other}'"
                )))
            }
        };
        let names = usr_core::sim::metrics::METRIC_NAMES;
        let k = self.inner.len();
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(k); names.len()];
        let mut events = Vec::with_capacity(k);
        let mut evals = Vec::with_capacity(k);
        let mut steps = Vec::with_capacity(k);
        let mut min_int = Vec::with_capacity(k);
        for r in self.inner.robots() {
            let m = if interval {
                r.interval_metrics()
            } else {
                r.metrics()
            };
            for (c, v) in cols.iter_mut().zip(m.values()) {
                c.push(v);
            }
            let (ev, evl, stp, mi) = r.window_counts(interval);
            events.push(ev);
            evals.push(evl);
            steps.push(stp);
            min_int.push(mi);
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
    #[pyo3(signature = (curvature_horizon = 3.0))]
    fn state<'py>(
        &mut self,
        py: Python<'py>,
        curvature_horizon: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        use usr_core::sim::observables;
        if !(curvature_horizon.is_finite() && curvature_horizon >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "curvature_horizon must be a finite number >= 0 (m), got {curvature_horizon}"
            )));
        }
        let k = self.inner.len();
        let n = self.inner.max_joints();
        let mut sc: Vec<Vec<f64>> = vec![Vec::with_capacity(k); observables::SCALARS.len()];
        let mut vc: Vec<Vec<f64>> = vec![Vec::with_capacity(k * n); observables::JOINTS.len()];
        let mut kappa_ahead = Vec::with_capacity(k);
        let mut diverged = Vec::with_capacity(k);
        let mut events = Vec::with_capacity(k);
        let mut n_joints = Vec::with_capacity(k);
        let mut failure = Vec::with_capacity(k);
        let mut failed_joint = Vec::with_capacity(k);
        for r in self.inner.robots_mut() {
            for (c, v) in sc.iter_mut().zip(observables::scalars(r)) {
                c.push(v);
            }
            for (c, v) in vc.iter_mut().zip(observables::joints(r)) {
                c.extend_from_slice(v);
                c.resize(c.len() + (n - v.len()), 0.0);
            }
            kappa_ahead.push(
                r.path()
                    .curvature_ahead(r.guidance_output().s, curvature_horizon),
            );
            diverged.push(r.diverged().is_some());
            events.push(r.events_total());
            n_joints.push(r.n_joints() as u64);
            let (kind, joint) = r.failure();
            failure.push(match kind {
                usr_core::world::faults::JointFailure::None => 0u8,
                usr_core::world::faults::JointFailure::Lock => 1,
                usr_core::world::faults::JointFailure::Limp => 2,
            });
            failed_joint.push(joint as u64);
        }
        let d = PyDict::new(py);
        for ((name, _), c) in observables::SCALARS.iter().zip(sc) {
            d.set_item(*name, c.into_pyarray(py))?;
        }
        for ((name, _), c) in observables::JOINTS.iter().zip(vc) {
            let a = Array2::from_shape_vec((k, n), c)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            d.set_item(*name, a.into_pyarray(py))?;
        }
        d.set_item("kappa_ahead", kappa_ahead.into_pyarray(py))?;
        d.set_item("diverged", diverged.into_pyarray(py))?;
        d.set_item("events", events.into_pyarray(py))?;
        d.set_item("n_joints", n_joints.into_pyarray(py))?;
        d.set_item("failure", failure.into_pyarray(py))?;
        d.set_item("failed_joint", failed_joint.into_pyarray(py))?;
        Ok(d)
    }

    /// Link centre positions `(x, y)`, each of shape (num_envs, N), m.
    fn link_positions<'py>(&mut self, py: Python<'py>) -> PyResult<ArrayPair<'py>> {
        let k = self.inner.len();
        let links = self.inner.max_joints() + 1;
        let mut xs = vec![0.0; k * links];
        let mut ys = vec![0.0; k * links];
        for (j, r) in self.inner.robots_mut().iter_mut().enumerate() {
            // robots with fewer links repeat their tail link's position in the padding
            let own = r.n_joints() + 1;
            let (rx, ry) = (
                &mut xs[j * links..(j + 1) * links],
                &mut ys[j * links..(j + 1) * links],
            );
            r.link_positions(&mut rx[..own], &mut ry[..own]);
            for q in own..links {
                rx[q] = rx[0];
                ry[q] = ry[0];
            }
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

    /// The sample points `(x, y)` (m) of robot `index`'s path.
    #[pyo3(signature = (index = 0))]
    fn path_points<'py>(&self, py: Python<'py>, index: usize) -> PyResult<PathPoints<'py>> {
        let r = self.inner.robots().get(index).ok_or_else(|| {
            PyValueError::new_err(format!(
                "index must be in [0, {}), got {index}",
                self.inner.len()
            ))
        })?;
        let (x, y) = r.path().samples();
        Ok((x.to_vec().into_pyarray(py), y.to_vec().into_pyarray(py)))
    }
}

/// The extension module.
/// The SIMD dispatch paths: the active one, what this CPU runs, what every build contains.
#[pyfunction]
fn simd_info(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    use usr_core::plant::dispatch::{self, SimdPath};
    let d = PyDict::new(py);
    let p = dispatch::active();
    d.set_item("path", p.name())?;
    d.set_item("lanes", p.lanes())?;
    d.set_item("fma", p.fma())?;
    d.set_item(
        "available",
        dispatch::runnable()
            .into_iter()
            .map(SimdPath::name)
            .collect::<Vec<_>>(),
    )?;
    d.set_item("compiled", SimdPath::ALL.map(SimdPath::name).to_vec())?;
    d.set_item("fastest", SimdPath::fastest().name())?;
    d.set_item("env", std::env::var(dispatch::ENV_VAR).ok())?;
    d.set_item("env_error", dispatch::env_request().as_ref().err().cloned())?;
    Ok(d)
}

/// Pin the SIMD path for the whole process (`None` or `"auto"`: back to `USR_GYM_SIMD`, else
/// the fastest the CPU runs).
#[pyfunction]
#[pyo3(signature = (name=None))]
fn set_simd_path(name: Option<&str>) -> PyResult<()> {
    use usr_core::plant::dispatch::{self, SimdPath};
    let path = match name {
        None => None,
        Some(n) if n.trim().eq_ignore_ascii_case("auto") => None,
        Some(n) => Some(SimdPath::parse(n).map_err(to_py_err)?),
    };
    dispatch::set_path(path).map_err(to_py_err)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBatchSimulator>()?;
    m.add_function(wrap_pyfunction!(default_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(channels, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(lemma4_settling, m)?)?;
    m.add_function(wrap_pyfunction!(fixed_time_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(observer_analysis, m)?)?;
    m.add_function(wrap_pyfunction!(simd_info, m)?)?;
    m.add_function(wrap_pyfunction!(set_simd_path, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
