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
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::Error;

mod live;
mod params;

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

/// The guarded value of a mutex (a panic inside a guarded call leaves it usable).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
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
    /// Shared with a `VecEnvCore` built over this simulator (its steps lock it).
    inner: Arc<Mutex<Batch>>,
    config_json: String,
}

impl PyBatchSimulator {
    fn b(&self) -> MutexGuard<'_, Batch> {
        lock(&self.inner)
    }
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
        Ok(Self {
            inner: Arc::new(Mutex::new(inner)),
            config_json,
        })
    }

    /// The complete state (every robot's configuration, parameters, dynamic state and random
    /// streams) as bytes; `BatchSimulator.from_state` continues bit-identically from it.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = guarded("BatchSimulator.get_state", || self.b().save_state())?;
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
        Ok(Self {
            inner: Arc::new(Mutex::new(inner)),
            config_json,
        })
    }

    /// Number of robots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.b().len()
    }

    /// Joints per robot (N - 1; the largest over the robots if they differ).
    #[getter]
    fn n_joints(&self) -> usize {
        self.b().max_joints()
    }

    /// Integration step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.b().config().dt
    }

    /// Worker threads.
    #[getter]
    fn num_threads(&self) -> usize {
        self.b().num_threads()
    }

    /// The validated configuration (all keys) as JSON.
    #[getter]
    fn config_json(&self) -> String {
        self.config_json.clone()
    }

    /// Advance every robot `n_steps` steps of dt, with the GIL released.
    fn step(&mut self, py: Python<'_>, n_steps: usize) -> PyResult<()> {
        let inner = self.inner.clone();
        py.detach(|| guarded("BatchSimulator.step", || lock(&inner).step(n_steps)))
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
        guarded("BatchSimulator.reset", || self.b().reset(m, seed))?.map_err(to_py_err)
    }

    /// Set `section.key` per robot (values of length num_envs or 1).
    fn set_params(&mut self, name: &str, values: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let v = values
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("values: {e}")))?;
        guarded("BatchSimulator.set_params", || self.b().set_param(name, v))?.map_err(to_py_err)
    }

    /// Current value of `section.key` per robot.
    fn get_params<'py>(
        &self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let v = self.b().get_param(name).map_err(to_py_err)?;
        Ok(v.into_pyarray(py))
    }

    /// Start a new metrics window for every robot.
    fn clear_metrics(&mut self) {
        self.b().clear_metrics();
    }

    /// Start a new interval window for every robot (the episode window is kept).
    fn clear_interval_metrics(&mut self) {
        self.b().clear_interval_metrics();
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
        let inner = self.inner.clone();
        py.detach(|| {
            guarded("BatchSimulator.reconfigure", || {
                lock(&inner).reconfigure(index, cfg, seed, stream)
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
        let k = self.b().len();
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(k); names.len()];
        let mut events = Vec::with_capacity(k);
        let mut evals = Vec::with_capacity(k);
        let mut steps = Vec::with_capacity(k);
        let mut min_int = Vec::with_capacity(k);
        for r in self.b().robots() {
            let m = if interval {
                r.interval_metrics()
            } else {
                r.metrics()
            };
            for (c, v) in cols.iter_mut().zip(m.values()) {
                c.push(v);
            }
            let w = r.window_counts(interval);
            events.push(w.events);
            evals.push(w.evaluations);
            steps.push(w.steps);
            min_int.push(w.min_interval_steps);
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
        let k = self.b().len();
        let n = self.b().max_joints();
        let mut sc: Vec<Vec<f64>> = vec![Vec::with_capacity(k); observables::SCALARS.len()];
        let mut vc: Vec<Vec<f64>> = vec![Vec::with_capacity(k * n); observables::JOINTS.len()];
        let mut kappa_ahead = Vec::with_capacity(k);
        let mut diverged = Vec::with_capacity(k);
        let mut events = Vec::with_capacity(k);
        let mut n_joints = Vec::with_capacity(k);
        let mut failure = Vec::with_capacity(k);
        let mut failed_joint = Vec::with_capacity(k);
        for r in self.b().robots_mut() {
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
        let k = self.b().len();
        let links = self.b().max_joints() + 1;
        let mut xs = vec![0.0; k * links];
        let mut ys = vec![0.0; k * links];
        for (j, r) in self.b().robots_mut().iter_mut().enumerate() {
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
        self.b().robots().iter().map(|r| r.diverged()).collect()
    }

    /// The sample points `(x, y)` (m) of robot `index`'s path.
    #[pyo3(signature = (index = 0))]
    fn path_points<'py>(&self, py: Python<'py>, index: usize) -> PyResult<PathPoints<'py>> {
        let g = self.b();
        let r = g.robots().get(index).ok_or_else(|| {
            PyValueError::new_err(format!("index must be in [0, {}), got {index}", g.len()))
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
    d.set_item(
        "compiled",
        dispatch::compiled()
            .into_iter()
            .map(SimdPath::name)
            .collect::<Vec<_>>(),
    )?;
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
    m.add_class::<PyVecEnvCore>()?;
    m.add_function(wrap_pyfunction!(default_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(channels, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(lemma4_settling, m)?)?;
    m.add_function(wrap_pyfunction!(fixed_time_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(observer_analysis, m)?)?;
    m.add_function(wrap_pyfunction!(params::param_specs, m)?)?;
    m.add_function(wrap_pyfunction!(simd_info, m)?)?;
    m.add_function(wrap_pyfunction!(set_simd_path, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

// ---------------------------------------------------------------- the environment step

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use usr_core::env::{
    actions::{ActionMap, ParamRange},
    episode::{Autoreset, Limits},
    reward::{CriteriaHead, RewardSpec},
    EnvSpec, StepOut, StepSummary, VecEnv, EPISODE_WIDTH, RESET_FIELDS, STEP_FIELDS, STEP_FLAGS,
};

/// Raw views of the numpy buffers a step writes (owned by `PyVecEnvCore::arrays`, which
/// outlives every use; written only while no Python code reads them: inside a call, or between
/// `send` and `recv`).
#[derive(Clone, Copy)]
struct Raw {
    obs: *mut f32,
    final_obs: *mut f32,
    reward: *mut f64,
    terminated: *mut bool,
    truncated: *mut bool,
    record: *mut f64,
    episode: *mut f64,
    reset: *mut bool,
    reset_info: *mut f64,
    params: *mut f64,
    actions: *mut f64,
    k: usize,
    d: usize,
    a: usize,
}

// SAFETY: the pointers address numpy buffers kept alive by the owning object; access is
// serialised by the `busy` protocol (one step at a time, Python does not read during it).
unsafe impl Send for Raw {}

impl Raw {
    /// # Safety
    /// The buffers are alive and no other reference to them is in use.
    unsafe fn out(&self) -> StepOut<'static> {
        use std::slice::from_raw_parts_mut as s;
        let (k, d) = (self.k, self.d);
        StepOut {
            obs: s(self.obs, k * d),
            final_obs: s(self.final_obs, k * d),
            reward: s(self.reward, k),
            terminated: s(self.terminated, k),
            truncated: s(self.truncated, k),
            record: s(self.record, k * STEP_FIELDS.len()),
            episode: s(self.episode, k * EPISODE_WIDTH),
            reset: s(self.reset, k),
            reset_info: s(self.reset_info, k * RESET_FIELDS.len()),
        }
    }

    /// # Safety
    /// As [`Raw::out`].
    unsafe fn actions(&self) -> &'static [f64] {
        std::slice::from_raw_parts(self.actions, self.k * self.a)
    }

    /// # Safety
    /// As [`Raw::out`].
    unsafe fn write_params(&self, env: &VecEnv) {
        let p = std::slice::from_raw_parts_mut(self.params, self.k * 8);
        for i in 0..self.k {
            p[i * 8..i * 8 + 8].copy_from_slice(&env.episode(i).params);
        }
    }
}

/// A step's actions, `(K, A)`: float64, or float32 (widened exactly), so that an agent's
/// float32 actions need no conversion in Python.
enum Actions<'py> {
    F64(PyReadonlyArray2<'py, f64>),
    F32(PyReadonlyArray2<'py, f32>),
}

impl<'py> Actions<'py> {
    /// The actions in `ob` (a type test per dtype: no Python exception is made for the one
    /// that does not match).
    fn of(ob: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = ob.cast::<PyArray2<f64>>() {
            return Ok(Actions::F64(a.try_readonly()?));
        }
        if let Ok(a) = ob.cast::<PyArray2<f32>>() {
            return Ok(Actions::F32(a.try_readonly()?));
        }
        let got = match ob.cast::<numpy::PyUntypedArray>() {
            Ok(a) => format!("a {}-D array of dtype {}", a.ndim(), a.dtype()),
            Err(_) => ob.get_type().name()?.to_string(),
        };
        Err(PyTypeError::new_err(format!(
            "actions must be a 2-D float64 or float32 numpy array, got {got}"
        )))
    }
}

/// The environment state and the batch it drives, one step at a time.
struct Core {
    env: VecEnv,
    batch: Arc<Mutex<Batch>>,
    raw: Raw,
    /// The envs a masked step advances.
    mask: Vec<bool>,
}

impl Core {
    fn step(&mut self, part: Part) -> usr_core::Result<StepSummary> {
        let mut batch = lock(&self.batch);
        // SAFETY: see `Raw`; the caller holds the busy flag.
        let (acts, mut out) = unsafe { (self.raw.actions(), self.raw.out()) };
        let r = match part {
            Part::Whole => self.env.step(&mut batch, acts, &mut out),
            Part::Masked => self.env.step_masked(&mut batch, acts, &self.mask, &mut out),
            Part::Begin => {
                let mut clipped = vec![false; self.env.len()];
                self.env.begin(&mut batch, acts, &mut clipped).map(|()| {
                    self.env.set_clipped(&clipped, out.record);
                    StepSummary::default()
                })
            }
            Part::Advance(n) => {
                batch.step(n);
                Ok(StepSummary::default())
            }
            Part::Finish => self.env.finish(&mut batch, &mut out),
        };
        // SAFETY: as above.
        unsafe { self.raw.write_params(&self.env) };
        r
    }
}

#[derive(Clone, Copy)]
enum Part {
    Whole,
    Masked,
    Begin,
    Advance(usize),
    Finish,
}

/// Jobs for the worker thread: the step part, where to reply, and the core it runs on.
type WorkerQueue = std::sync::mpsc::Sender<(Job, Arc<Mutex<Core>>)>;

type Job = (
    Part,
    std::sync::mpsc::Sender<std::thread::Result<usr_core::Result<StepSummary>>>,
);

/// The vector environment's step in Rust (see `usr_gym.envs.PathFollowingVectorEnv`, which
/// wraps it). Every buffer is a numpy array allocated once (`arrays`); each step overwrites them.
#[pyclass(module = "usr_gym._core", name = "VecEnvCore")]
struct PyVecEnvCore {
    core: Arc<Mutex<Core>>,
    arrays: Py<PyDict>,
    /// The worker thread's queue and the process it was started in (a forked child has no
    /// worker thread and starts its own).
    worker: Option<(u32, WorkerQueue)>,
    pending: Option<
        Mutex<std::sync::mpsc::Receiver<std::thread::Result<usr_core::Result<StepSummary>>>>,
    >,
    k: usize,
    a: usize,
    info_keys: live::InfoKeys,
}

fn summary_tuple(s: StepSummary) -> (bool, bool) {
    (s.any_done, s.any_reset)
}

fn parse_autoreset(s: &str) -> PyResult<Autoreset> {
    Ok(match s {
        "NextStep" => Autoreset::NextStep,
        "SameStep" => Autoreset::SameStep,
        "Disabled" => Autoreset::Disabled,
        other => {
            return Err(PyValueError::new_err(format!(
                "autoreset_mode must be 'NextStep', 'SameStep' or 'Disabled', got '{other}'"
            )))
        }
    })
}

#[pymethods]
impl PyVecEnvCore {
    /// `sim`: the simulator whose robots the env drives (shared). `columns`: the action's
    /// parameter indices (0..8); `ranges`: `(lo, hi, log)` of all eight parameters; `reward`:
    /// "weighted" or "criteria" (then `reference`: speed, rmse_e_s, the head metric, event_rate,
    /// torque_rms; `hinge`; `head_osc`: the head metric is head_osc_rms, else head_swing_rms);
    /// `max_episode_steps` 0 = none; `max_cross_track` may be inf.
    #[new]
    #[allow(clippy::too_many_arguments)] // the constructor's keywords, one per constant
    #[pyo3(signature = (sim, columns, ranges, reward, weights, reference, hinge, head_osc, n_inner_steps,
        max_episode_time, max_cross_track, max_episode_steps, curvature_horizon, n_max, autoreset))]
    fn new(
        py: Python<'_>,
        sim: &PyBatchSimulator,
        columns: Vec<usize>,
        ranges: Vec<(f64, f64, bool)>,
        reward: &str,
        weights: [f64; 5],
        reference: [f64; 5],
        hinge: bool,
        head_osc: bool,
        n_inner_steps: usize,
        max_episode_time: f64,
        max_cross_track: f64,
        max_episode_steps: u64,
        curvature_horizon: f64,
        n_max: usize,
        autoreset: &str,
    ) -> PyResult<Self> {
        let ranges: [ParamRange; 8] = ranges
            .iter()
            .map(|&(lo, hi, log)| ParamRange { lo, hi, log })
            .collect::<Vec<_>>()
            .try_into()
            .map_err(|_| PyValueError::new_err("ranges must have 8 entries (lo, hi, log)"))?;
        let actions = ActionMap::new(columns, ranges).map_err(to_py_err)?;
        let reward = match reward {
            "weighted" => RewardSpec::Weighted { weights },
            "criteria" => RewardSpec::Criteria {
                weights,
                reference,
                hinge,
                head: if head_osc {
                    CriteriaHead::Osc
                } else {
                    CriteriaHead::Swing
                },
            },
            other => {
                return Err(PyValueError::new_err(format!(
                    "reward must be 'weighted' or 'criteria', got '{other}'"
                )))
            }
        };
        let (k, base) = {
            let b = sim.b();
            (b.len(), b.config().clone())
        };
        let a = actions.dim();
        let spec = EnvSpec {
            actions,
            reward,
            n_inner_steps,
            limits: Limits {
                max_episode_time,
                max_cross_track,
                max_episode_steps: if max_episode_steps == 0 {
                    u64::MAX
                } else {
                    max_episode_steps
                },
            },
            curvature_horizon,
            n_max,
            autoreset: parse_autoreset(autoreset)?,
        };
        let env = VecEnv::new(spec, k, &base).map_err(to_py_err)?;
        let d = env.obs_dim();
        let arrays = PyDict::new(py);
        let f32_2 = |r, c| PyArray2::<f32>::zeros(py, [r, c], false);
        let f64_2 = |r, c| PyArray2::<f64>::zeros(py, [r, c], false);
        let b1 = |n| PyArray1::<bool>::zeros(py, [n], false);
        let obs = f32_2(k, d);
        let final_obs = f32_2(k, d);
        let reward_a = PyArray1::<f64>::zeros(py, [k], false);
        let (term, trunc, reset) = (b1(k), b1(k), b1(k));
        let record = f64_2(k, STEP_FIELDS.len());
        let episode = f64_2(k, EPISODE_WIDTH);
        let reset_info = f64_2(k, RESET_FIELDS.len());
        let params = f64_2(k, 8);
        let acts = f64_2(k, a);
        let raw = Raw {
            obs: obs.data(),
            final_obs: final_obs.data(),
            reward: reward_a.data(),
            terminated: term.data(),
            truncated: trunc.data(),
            record: record.data(),
            episode: episode.data(),
            reset: reset.data(),
            reset_info: reset_info.data(),
            params: params.data(),
            actions: acts.data(),
            k,
            d,
            a,
        };
        arrays.set_item("obs", obs)?;
        arrays.set_item("final_obs", final_obs)?;
        arrays.set_item("reward", reward_a)?;
        arrays.set_item("terminated", term)?;
        arrays.set_item("truncated", trunc)?;
        arrays.set_item("record", record)?;
        arrays.set_item("episode", episode)?;
        arrays.set_item("reset", reset)?;
        arrays.set_item("reset_info", reset_info)?;
        arrays.set_item("params", params)?;
        arrays.set_item("actions", acts)?;
        let core = Core {
            env,
            batch: sim.inner.clone(),
            raw,
            mask: vec![true; k],
        };
        Ok(Self {
            core: Arc::new(Mutex::new(core)),
            arrays: arrays.unbind(),
            worker: None,
            pending: None,
            k,
            a,
            info_keys: live::InfoKeys::new(py),
        })
    }

    /// The buffers (numpy arrays, overwritten by every step / reset): obs, final_obs, reward,
    /// terminated, truncated, record, episode, reset, reset_info, params, actions.
    #[getter]
    fn arrays(&self, py: Python<'_>) -> Py<PyDict> {
        self.arrays.clone_ref(py)
    }

    /// Names of the record's columns.
    #[staticmethod]
    fn step_fields() -> Vec<&'static str> {
        STEP_FIELDS.to_vec()
    }

    /// `(start, stop)`: the record's columns that hold flags (1.0 or 0.0), consecutive.
    #[staticmethod]
    fn step_flags() -> (usize, usize) {
        (STEP_FLAGS.start, STEP_FLAGS.end)
    }

    /// Queue env `index`'s next episode: its config (validated and its path built now) and the
    /// seed its streams restart from.
    fn queue(&mut self, index: usize, config_json: &str, seed: u64) -> PyResult<()> {
        self.idle()?;
        let cfg = parse_config(config_json)?;
        guarded("VecEnvCore.queue", || {
            lock(&self.core).env.queue(index, cfg, seed)
        })?
        .map_err(to_py_err)
    }

    /// Reset the envs in `mask` from their queues; writes every env's obs, reset_info, params.
    fn reset(&mut self, py: Python<'_>, mask: PyReadonlyArray1<'_, bool>) -> PyResult<()> {
        self.idle()?;
        let m = mask
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("mask: {e}")))?
            .to_vec();
        let core = self.core.clone();
        py.detach(|| {
            guarded("VecEnvCore.reset", || {
                let mut c = lock(&core);
                let c = &mut *c;
                let mut batch = lock(&c.batch);
                // SAFETY: see `Raw`; no step is outstanding (checked above).
                let out = unsafe { c.raw.out() };
                let r = c.env.reset(&mut batch, &m, out.obs, out.reset_info);
                unsafe { c.raw.write_params(&c.env) };
                r
            })
        })?
        .map_err(to_py_err)
    }

    /// One decision for every env (GIL released): actions `(K, A)` float64 or float32. Returns
    /// `(any_done, any_reset)`; the results are in `arrays`.
    fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<(bool, bool)> {
        self.run(py, Part::Whole, Some(actions))
    }

    /// The first part of a step (actions applied, interval started).
    fn step_begin(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        self.run(py, Part::Begin, Some(actions)).map(|_| ())
    }

    /// Advance every robot `n_steps` inside a step (between `step_begin` and `step_finish`).
    fn step_advance(&mut self, py: Python<'_>, n_steps: usize) -> PyResult<()> {
        self.run(py, Part::Advance(n_steps), None).map(|_| ())
    }

    /// The last part of a step (after the robots were advanced one decision interval).
    fn step_finish(&mut self, py: Python<'_>) -> PyResult<(bool, bool)> {
        self.run(py, Part::Finish, None)
    }

    /// The last step's result when every env was live (the step returned `(False, False)`
    /// and no autoreset is pending): `(obs, reward, terminated, truncated, info)`, fresh arrays;
    /// the info has each record field (`step_fields()`, float64, the flags bool) and its mask
    /// `_<field>` (all true).
    fn live_results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        self.idle()?;
        let c = lock(&self.core);
        // SAFETY: see `Raw`; no step is outstanding (checked above), and the slices are only read.
        let out = unsafe { c.raw.out() };
        live::results(py, &out, (self.k, c.raw.d), &self.info_keys)
    }

    /// Start a step on the worker thread and return at once; `recv` waits for it. One send may
    /// be outstanding; until `recv`, every other call raises and the buffers must not be read.
    /// With `mask`, only the envs where it is true step (the others keep their state).
    #[pyo3(signature = (actions, mask = None))]
    fn send(
        &mut self,
        actions: &Bound<'_, PyAny>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<()> {
        self.idle()?;
        self.stage(&Actions::of(actions)?)?;
        let part = match &mask {
            None => Part::Whole,
            Some(m) => {
                let m = m
                    .as_slice()
                    .map_err(|e| PyValueError::new_err(format!("mask: {e}")))?;
                if m.len() != self.k {
                    return Err(PyValueError::new_err(format!(
                        "mask must have length {} (num_envs), got {}",
                        self.k,
                        m.len()
                    )));
                }
                lock(&self.core).mask.copy_from_slice(m);
                Part::Masked
            }
        };
        let pid = std::process::id();
        if self.worker.as_ref().is_none_or(|(p, _)| *p != pid) {
            let (tx, rx) = std::sync::mpsc::channel::<(Job, Arc<Mutex<Core>>)>();
            std::thread::Builder::new()
                .name("usr-env-step".into())
                .spawn(move || {
                    for ((part, reply), core) in rx {
                        let r = catch_unwind(AssertUnwindSafe(|| lock(&core).step(part)));
                        let _ = reply.send(r);
                    }
                })
                .map_err(|e| PyRuntimeError::new_err(format!("worker thread: {e}")))?;
            self.worker = Some((pid, tx));
        }
        let (tx, rx) = std::sync::mpsc::channel();
        self.worker
            .as_ref()
            .expect("worker started")
            .1
            .send(((part, tx), self.core.clone()))
            .map_err(|_| PyRuntimeError::new_err("the env's worker thread has stopped"))?;
        self.pending = Some(Mutex::new(rx));
        Ok(())
    }

    /// Wait for the step started by `send` (GIL released); returns as `step`.
    fn recv(&mut self, py: Python<'_>) -> PyResult<(bool, bool)> {
        let rx = self
            .pending
            .take()
            .ok_or_else(|| PyRuntimeError::new_err("recv() without a pending send()"))?;
        let rx = rx.into_inner().unwrap_or_else(PoisonError::into_inner);
        let r = py.detach(move || rx.recv());
        match r {
            Ok(Ok(res)) => res.map(summary_tuple).map_err(to_py_err),
            Ok(Err(p)) => Err(PyRuntimeError::new_err(format!(
                "internal error in VecEnvCore.recv: {} (please report)",
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
                    .unwrap_or_else(|| "unknown panic".into())
            ))),
            Err(_) => Err(PyRuntimeError::new_err(
                "the env's worker thread has stopped",
            )),
        }
    }

    /// The env's episode states and queued scenarios as bytes (the simulator's state is saved
    /// by `BatchSimulator.get_state`).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        self.idle()?;
        let bytes = guarded("VecEnvCore.get_state", || lock(&self.core).env.save_state())?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Restore `get_state` bytes (ValueError if corrupt or of another number of envs).
    fn set_state(&mut self, state: &[u8]) -> PyResult<()> {
        self.idle()?;
        guarded("VecEnvCore.set_state", || {
            let mut c = lock(&self.core);
            let r = c.env.load_state(state);
            // SAFETY: see `Raw`; no step is outstanding.
            unsafe { c.raw.write_params(&c.env) };
            r
        })?
        .map_err(to_py_err)
    }

    /// Whether a `send` awaits its `recv`.
    #[getter]
    fn pending(&self) -> bool {
        self.pending.is_some()
    }
}

impl PyVecEnvCore {
    fn idle(&self) -> PyResult<()> {
        if self.pending.is_some() {
            return Err(PyRuntimeError::new_err(
                "a send() is outstanding: call recv() first",
            ));
        }
        Ok(())
    }

    fn stage(&self, actions: &Actions<'_>) -> PyResult<()> {
        let shape = match actions {
            Actions::F64(a) => a.shape(),
            Actions::F32(a) => a.shape(),
        };
        if shape != [self.k, self.a] {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({}, {}), got {:?}",
                self.k, self.a, shape
            )));
        }
        let c = lock(&self.core);
        // SAFETY: see `Raw`; no step is outstanding.
        let dst = unsafe { std::slice::from_raw_parts_mut(c.raw.actions, self.k * self.a) };
        // in row-major order: a slice only of a C-ordered array (`as_slice` also takes
        // Fortran-ordered ones, in their memory order), else element by element
        match actions {
            Actions::F64(a) => match a.as_slice() {
                Ok(s) if a.is_c_contiguous() => dst.copy_from_slice(s),
                _ => dst.iter_mut().zip(a.as_array()).for_each(|(d, v)| *d = *v),
            },
            // exact: every float32 is a float64
            Actions::F32(a) => match a.as_slice() {
                Ok(s) if a.is_c_contiguous() => {
                    dst.iter_mut().zip(s).for_each(|(d, v)| *d = f64::from(*v));
                }
                _ => dst
                    .iter_mut()
                    .zip(a.as_array())
                    .for_each(|(d, v)| *d = f64::from(*v)),
            },
        }
        Ok(())
    }

    fn run(
        &mut self,
        py: Python<'_>,
        part: Part,
        actions: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(bool, bool)> {
        self.idle()?;
        if let Some(a) = &actions {
            self.stage(&Actions::of(a)?)?;
        }
        let core = self.core.clone();
        py.detach(|| guarded("VecEnvCore.step", || lock(&core).step(part)))?
            .map(summary_tuple)
            .map_err(to_py_err)
    }
}
