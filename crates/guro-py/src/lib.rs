//! # guro-py — GuRO-rs from Python
//!
//! The extension module `guro._guro` behind the Python package `guro` (`python/guro`): the
//! tasks as environments ([`env::Env`], [`env::VecEnv`], stepped with the GIL released), the
//! MPPI teacher ([`teacher::Mppi`]) and trained checkpoints as policies ([`policy::Policy`]).
//! The Gymnasium classes are written in Python on top of these.
//!
//! Arrays cross the boundary as `bytes` of little-endian `f64` (what `numpy.frombuffer`
//! reads without a copy per element), so the module needs no NumPy headers and one abi3 wheel
//! serves every CPython from 3.9. Every error becomes a Python exception carrying the Rust
//! message: `ValueError` for bad arguments (unknown task, wrong shape, NaN, malformed
//! settings, a file that is not a checkpoint), `RuntimeError` for misuse of a live object.

pub mod env;
pub mod policy;
pub mod task;
pub mod teacher;

use std::sync::{Mutex, MutexGuard};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// The Python module `guro._guro`.
#[pymodule]
fn _guro(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MUJOCO_VERSION", guro_sim::mujoco_version())?;
    m.add("TASK_NAMES", guro_sim::TASK_NAMES.to_vec())?;
    m.add_class::<task::TaskInfo>()?;
    m.add_class::<env::Env>()?;
    m.add_class::<env::VecEnv>()?;
    m.add_class::<teacher::Mppi>()?;
    m.add_class::<policy::Policy>()?;
    Ok(())
}

/// A bad argument: `ValueError` with the Rust message.
fn bad_input(err: impl std::error::Error + 'static) -> PyErr {
    PyValueError::new_err(guro_log::error_chain(&err))
}

/// Locks an object's state (a panic elsewhere poisons it: then it is unusable, never wrong).
fn lock<T>(m: &Mutex<T>) -> PyResult<MutexGuard<'_, T>> {
    m.lock().map_err(|_| PyRuntimeError::new_err("this object is unusable after an earlier internal error"))
}

/// `values` as little-endian f64 bytes.
fn to_bytes<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    PyBytes::new(py, &bytes)
}

/// Little-endian f64 bytes as values: exactly `expected` of them, all finite.
fn from_bytes(name: &str, bytes: &[u8], expected: usize) -> PyResult<Vec<f64>> {
    if bytes.len() != expected * 8 {
        return Err(PyValueError::new_err(format!(
            "{name} must hold {expected} numbers, got {}",
            bytes.len() as f64 / 8.0
        )));
    }
    let values: Vec<f64> = bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}[{i}] is {}; expected a finite number", values[i])));
    }
    Ok(values)
}

/// Overrides of a configuration: a TOML file, or a JSON object (a Python dict) with the same
/// shape; unknown keys and wrong types are errors naming the key.
#[derive(Debug, Clone, Default)]
struct Overrides {
    file: Option<String>,
    json: Option<String>,
}

impl Overrides {
    /// `defaults` with the overrides laid over them.
    fn apply<T: Clone + serde::Serialize + serde::de::DeserializeOwned>(
        &self,
        defaults: &T,
        what: &str,
    ) -> PyResult<T> {
        let mut out = match &self.file {
            Some(path) => guro_train::overlay_file(defaults, std::path::Path::new(path)).map_err(bad_input)?,
            None => defaults.clone(),
        };
        if let Some(json) = &self.json {
            let value: serde_json::Value = serde_json::from_str(json).map_err(bad_input)?;
            let text = toml::Value::try_from(value).and_then(|v| toml::to_string(&v)).map_err(|e| {
                PyValueError::new_err(format!(
                    "{what}: cannot be written as TOML ({e}); use numbers, strings, booleans, lists and dicts, not None"
                ))
            })?;
            out = guro_train::overlay(&out, &text, what).map_err(bad_input)?;
        }
        Ok(out)
    }
}

/// The task `name` as `guro sim`/`guro train` build it: its preset for `seed` (the terrain),
/// `config` over it, `seconds` per episode, `robot` (an MJCF file) instead of the embedded
/// AlienGo.
fn build_task(
    name: &str,
    seed: u64,
    seconds: f64,
    config: &Overrides,
    robot: Option<&str>,
) -> PyResult<std::sync::Arc<guro_sim::LocomotionTask>> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(PyValueError::new_err(format!("seconds must be a finite number > 0, got {seconds}")));
    }
    let mut cfg = config.apply(&guro_sim::LocomotionConfig::preset(name, seed).map_err(bad_input)?, "task_config")?;
    cfg.episode_seconds = seconds;
    let robot = guro_train::robot_source(robot.map(std::path::Path::new));
    Ok(std::sync::Arc::new(guro_sim::LocomotionTask::new(cfg, &robot).map_err(bad_input)?))
}
