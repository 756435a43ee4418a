//! A trained checkpoint acting one step at a time.

use std::sync::{Arc, Mutex};

use burn::tensor::Device;
use guro_sim::{LocomotionTask, Task};
use guro_train::{Acting, TrainedPolicy};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::{Overrides, bad_input, build_task, from_bytes, lock, to_bytes};

/// A checkpoint written by `guro train` (GuRO's or Online-DT's Decision Transformer, a SAC or
/// TRPO MLP) acting on a task: the deterministic action `guro eval` executes.
#[pyclass(module = "guro._guro", frozen)]
pub struct Policy {
    task: Arc<LocomotionTask>,
    // burn's tensors are 64-byte aligned and Python allocates objects 16-byte aligned, so the
    // networks live behind a pointer rather than inside the Python object.
    trained: Box<TrainedPolicy>,
    acting: Box<Mutex<Acting>>,
}

#[pymethods]
impl Policy {
    /// Reads `paths` (checkpoints or run folders; several act together as an ensemble) for the
    /// task as `Env` builds it; a Decision Transformer is conditioned on `target_return` if
    /// given, else on its stored target.
    #[new]
    #[pyo3(signature = (paths, task, seed=0, seconds=10.0, task_config_file=None, task_config_json=None, target_return=None))]
    fn new(
        paths: Vec<String>,
        task: &str,
        seed: u64,
        seconds: f64,
        task_config_file: Option<String>,
        task_config_json: Option<String>,
        target_return: Option<f64>,
    ) -> PyResult<Self> {
        let task =
            build_task(task, seed, seconds, &Overrides { file: task_config_file, json: task_config_json }, None)?;
        let device = Device::flex();
        let members = paths
            .iter()
            .map(|p| TrainedPolicy::load(std::path::Path::new(p), &device))
            .collect::<Result<Vec<_>, _>>()
            .map_err(bad_input)?;
        let trained = TrainedPolicy::ensemble(members).map_err(bad_input)?.with_target_return(target_return);
        trained.check_task(task.as_ref()).map_err(bad_input)?;
        let acting = Box::new(Mutex::new(trained.acting(&device)));
        Ok(Self { task, trained: Box::new(trained), acting })
    }

    /// Starts a new episode (a Decision Transformer forgets its context).
    fn reset(&self) -> PyResult<()> {
        lock(&self.acting)?.reset();
        Ok(())
    }

    /// The action for `observation` at episode time `time` (s); `reward` is the reward of the
    /// previous step (0 at the first).
    fn act<'py>(&self, py: Python<'py>, observation: &[u8], reward: f64, time: f64) -> PyResult<Bound<'py, PyBytes>> {
        let obs = from_bytes("observation", observation, self.task.obs_dim())?;
        for (name, v) in [("reward", reward), ("time", time)] {
            if !v.is_finite() {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "{name} is {v}; expected a finite number"
                )));
            }
        }
        let mut acting = lock(&self.acting)?;
        let acting: &mut Acting = &mut acting;
        let task = self.task.as_ref();
        let action = py.detach(|| acting.act(task, time, &obs, reward));
        Ok(to_bytes(py, &action))
    }

    /// The task it runs.
    #[getter]
    fn task(&self) -> crate::task::TaskInfo {
        crate::task::TaskInfo::of(&self.task)
    }

    /// Which learner wrote it: `dt`, `odt`, `sac` or `trpo`; `ensemble` for several.
    #[getter]
    fn algo(&self) -> &str {
        self.trained.algo()
    }

    /// `full` or `residual`.
    #[getter]
    fn action_space(&self) -> &'static str {
        match self.trained.action_space() {
            guro_train::ActionSpace::Full => "full",
            guro_train::ActionSpace::Residual => "residual",
        }
    }

    /// The return-to-go a Decision Transformer is conditioned on (`None` for an MLP or an
    /// ensemble).
    #[getter]
    fn target_return(&self) -> Option<f64> {
        self.trained.target_return()
    }

    /// The file read (an ensemble's first member's).
    #[getter]
    fn path(&self) -> String {
        self.trained.path().display().to_string()
    }

    /// The files read, one per member.
    #[getter]
    fn paths(&self) -> Vec<String> {
        self.trained.members().iter().map(|m| m.path().display().to_string()).collect()
    }
}
