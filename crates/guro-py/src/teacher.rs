//! The MPPI teacher, planning from any state of a task's world.

use std::sync::{Arc, Mutex};

use guro_mpc::{MppiConfig, Planner as _};
use guro_sim::{Data, LocomotionTask, Task, new_data};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::{Overrides, bad_input, build_task, from_bytes, lock, to_bytes};

/// What `plan` returns: the action to apply now, the planned actions (`horizon × act_dim`),
/// the predicted states (`(horizon + 1) × state_dim`), observations (`(horizon + 1) ×
/// obs_dim`), stage costs (`horizon`), base positions (`(horizon + 1) × 3`), and the physics
/// steps the plan took.
type PlanResult<'py> = (
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    u64,
);

/// MPPI (guro-mpc) on a task: `plan(state, last_action)` once per control step, warm-starting
/// from its previous plan, as `guro mpc` drives it.
#[pyclass(module = "guro._guro", frozen)]
pub struct Mppi {
    task: Arc<LocomotionTask>,
    state: Mutex<Planning>,
}

struct Planning {
    planner: guro_mpc::Mppi,
    /// Where a state handed in from Python is put for the planner to read.
    scratch: Data,
}

#[pymethods]
impl Mppi {
    /// MPPI with its default settings (GuRO's teacher) overridden by `settings_json` (a JSON
    /// object of `MppiConfig` fields) or `config_file` (TOML), its random stream from `seed`
    /// (`guro mpc --seed`), on the task as `Env` builds it.
    #[new]
    #[pyo3(signature = (task, seed=0, seconds=10.0, task_config_file=None, task_config_json=None, robot=None, config_file=None, settings_json=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        task: &str,
        seed: u64,
        seconds: f64,
        task_config_file: Option<String>,
        task_config_json: Option<String>,
        robot: Option<&str>,
        config_file: Option<String>,
        settings_json: Option<String>,
    ) -> PyResult<Self> {
        let task =
            build_task(task, seed, seconds, &Overrides { file: task_config_file, json: task_config_json }, robot)?;
        let mut config =
            Overrides { file: config_file, json: settings_json }.apply(&MppiConfig::default(), "MPPI settings")?;
        config.seed = seed;
        // validates the settings, and resolves the ones that depend on others (the knots)
        let planner = guro_mpc::Mppi::new(task.clone(), config).map_err(bad_input)?;
        let scratch = new_data(task.model());
        Ok(Self { task, state: Mutex::new(Planning { planner, scratch }) })
    }

    /// Plans from `state` (an `Env.state()`), `last_action` being the action applied in the
    /// previous control step (zeros if omitted), with the GIL released.
    #[pyo3(signature = (state, last_action=None))]
    fn plan<'py>(&self, py: Python<'py>, state: &[u8], last_action: Option<&[u8]>) -> PyResult<PlanResult<'py>> {
        let size = guro_sim::state::state_size(self.task.model());
        let state = from_bytes("state", state, size)?;
        let act_dim = self.task.act_dim();
        let last = match last_action {
            Some(b) => from_bytes("last_action", b, act_dim)?,
            None => vec![0.0; act_dim],
        };
        let mut s = lock(&self.state)?;
        let Planning { planner, scratch } = &mut *s;
        guro_sim::state::restore(scratch, &state).map_err(bad_input)?;
        py.detach(|| planner.plan(scratch, &last).map(|_| ())).map_err(bad_input)?;
        let plan = planner.last_plan();
        Ok((
            to_bytes(py, &plan.action),
            to_bytes(py, &plan.actions),
            to_bytes(py, &plan.states),
            to_bytes(py, &plan.observations),
            to_bytes(py, &plan.costs),
            to_bytes(py, &plan.base_path),
            plan.physics_steps,
        ))
    }

    /// Forgets the warm start (before a new episode).
    fn reset(&self) -> PyResult<()> {
        lock(&self.state)?.planner.reset();
        Ok(())
    }

    /// The task it runs.
    #[getter]
    fn task(&self) -> crate::task::TaskInfo {
        crate::task::TaskInfo::of(&self.task)
    }

    /// The settings the planner runs with (JSON).
    #[getter]
    fn config(&self) -> PyResult<String> {
        serde_json::to_string(lock(&self.state)?.planner.config()).map_err(bad_input)
    }

    /// Planning horizon T (control steps).
    #[getter]
    fn horizon(&self) -> PyResult<usize> {
        Ok(lock(&self.state)?.planner.config().horizon)
    }
}
