//! What a task is, as every object built on one reports it.

use std::sync::Arc;

use guro_sim::{LocomotionTask, Task};
use pyo3::prelude::*;

/// A task's sizes, timing and configuration (the `task` attribute of `Env`, `VecEnv`, `Mppi`
/// and `Policy`).
#[pyclass(module = "guro._guro", frozen)]
pub struct TaskInfo {
    task: Arc<LocomotionTask>,
}

impl TaskInfo {
    /// The description of `task`.
    pub(crate) fn of(task: &Arc<LocomotionTask>) -> Self {
        Self { task: Arc::clone(task) }
    }
}

#[pymethods]
impl TaskInfo {
    /// The task's name (`flat`, `incline`, ...).
    #[getter]
    fn name(&self) -> &str {
        self.task.name()
    }

    /// What the task asks of the robot.
    #[getter]
    fn description(&self) -> &str {
        self.task.description()
    }

    /// Observation size.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    /// Action size.
    #[getter]
    fn act_dim(&self) -> usize {
        self.task.act_dim()
    }

    /// Size of the full simulation state (`mjSTATE_INTEGRATION`).
    #[getter]
    fn state_dim(&self) -> usize {
        guro_sim::state::state_size(self.task.model())
    }

    /// Control period (s).
    #[getter]
    fn ctrl_dt(&self) -> f64 {
        self.task.ctrl_dt()
    }

    /// Physics steps per control step.
    #[getter]
    fn substeps(&self) -> usize {
        self.task.substeps()
    }

    /// Control steps in a full episode.
    #[getter]
    fn max_steps(&self) -> usize {
        self.task.max_steps()
    }

    /// The resolved configuration (guro_sim::LocomotionConfig, JSON).
    #[getter]
    fn config(&self) -> PyResult<String> {
        serde_json::to_string(self.task.config()).map_err(crate::bad_input)
    }
}
