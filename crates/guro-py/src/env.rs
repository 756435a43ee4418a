//! The tasks as environments: one world ([`Env`]) or a batch stepped in parallel ([`VecEnv`]).

use std::sync::{Arc, Mutex};

use guro_sim::{LocomotionTask, Task, World, Worlds};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::{Overrides, build_task, from_bytes, lock, to_bytes};

/// What `step` returns: observation, reward, terminated, truncated, the finished episode's
/// metrics (JSON) when it ended.
type StepResult<'py> = (Bound<'py, PyBytes>, f64, bool, bool, Option<String>);

/// One world of a task: `reset`, `step`, the simulation state. The Gymnasium class
/// `guro.GuroEnv` wraps it.
#[pyclass(module = "guro._guro", frozen)]
pub struct Env {
    task: Arc<LocomotionTask>,
    state: Mutex<EnvState>,
}

struct EnvState {
    world: World,
    /// The world is as built and not yet handed out by a `reset`.
    fresh: bool,
    /// The episode ended; `step` needs a `reset` first.
    ended: bool,
    obs: Vec<f64>,
}

#[pymethods]
impl Env {
    /// The task `task` (terrain from `seed`), its world reset from `seed`.
    #[new]
    #[pyo3(signature = (task, seed=0, seconds=10.0, task_config_file=None, task_config_json=None, robot=None))]
    fn new(
        task: &str,
        seed: u64,
        seconds: f64,
        task_config_file: Option<String>,
        task_config_json: Option<String>,
        robot: Option<&str>,
    ) -> PyResult<Self> {
        let task =
            build_task(task, seed, seconds, &Overrides { file: task_config_file, json: task_config_json }, robot)?;
        let world = World::new(task.as_ref(), seed, 0);
        let obs = vec![0.0; task.obs_dim()];
        Ok(Self { task, state: Mutex::new(EnvState { world, fresh: true, ended: false, obs }) })
    }

    /// Starts an episode: from `seed` (the same first state as `guro sim --seed`), or, without
    /// one, the next state of the world's own random stream (the constructor's seed at first).
    /// Returns the observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyBytes>> {
        let mut s = lock(&self.state)?;
        let task = self.task.as_ref();
        match seed {
            Some(seed) => s.world = World::new(task, seed, 0),
            None if s.fresh => {}
            None => s.world.reset(task),
        }
        s.fresh = false;
        s.ended = false;
        let EnvState { world, obs, .. } = &mut *s;
        world.observe(task, obs);
        Ok(to_bytes(py, obs))
    }

    /// One control step with `action` (bytes of `act_dim` f64, finite). The world is not reset
    /// when the episode ends: call `reset`.
    fn step<'py>(&self, py: Python<'py>, action: &[u8]) -> PyResult<StepResult<'py>> {
        let action = from_bytes("action", action, self.task.act_dim())?;
        let mut s = lock(&self.state)?;
        if s.ended {
            return Err(PyRuntimeError::new_err("the episode has ended; call reset() before step()"));
        }
        s.fresh = false;
        let task = self.task.as_ref();
        let world = &mut s.world;
        let outcome = py.detach(|| world.step_no_reset(task, &action));
        s.ended = outcome.done;
        let EnvState { world, obs, .. } = &mut *s;
        world.observe(task, obs);
        let metrics = outcome.finished.map(|m| serde_json::to_string(&m)).transpose().map_err(crate::bad_input)?;
        Ok((to_bytes(py, obs), outcome.reward, outcome.done && !outcome.truncated, outcome.truncated, metrics))
    }

    /// The full simulation state (`mjSTATE_INTEGRATION`: time, qpos, qvel, …), what
    /// `Mppi.plan` takes.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let s = lock(&self.state)?;
        Ok(to_bytes(py, &s.world.snapshot().state))
    }

    /// The action applied in the previous control step (zeros at the start of an episode).
    fn last_action<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(to_bytes(py, lock(&self.state)?.world.last_action()))
    }

    /// Simulated time since the episode started (s).
    fn time(&self) -> PyResult<f64> {
        Ok(lock(&self.state)?.world.data().time())
    }

    /// Control steps so far in the episode.
    fn episode_step(&self) -> PyResult<usize> {
        Ok(lock(&self.state)?.world.episode_step())
    }

    /// The task it runs.
    #[getter]
    fn task(&self) -> crate::task::TaskInfo {
        crate::task::TaskInfo::of(&self.task)
    }

    /// Metrics of the episode so far (JSON), as if it ended now without a fall.
    fn metrics(&self) -> PyResult<String> {
        let s = lock(&self.state)?;
        serde_json::to_string(&s.world.metrics(self.task.as_ref(), false)).map_err(crate::bad_input)
    }
}

/// What `VecEnv.step` returns: observations (after auto-reset), rewards, terminated (u8),
/// truncated (u8), the last observation of each world (its final one where an episode ended),
/// and (world, metrics JSON) of each finished episode.
type VecStepResult<'py> = (
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Vec<(usize, String)>,
);

/// N worlds of one task stepped together on all cores (guro-sim's `Worlds`), each resetting
/// itself when its episode ends. The Gymnasium class `guro.GuroVectorEnv` wraps it.
#[pyclass(module = "guro._guro", frozen)]
pub struct VecEnv {
    task: Arc<LocomotionTask>,
    worlds: Mutex<Worlds>,
}

#[pymethods]
impl VecEnv {
    /// One world per seed: world `i` starts as `Env(task, seeds[i])` does.
    #[new]
    #[pyo3(signature = (task, seeds, seconds=10.0, task_seed=0, task_config_file=None, task_config_json=None, robot=None))]
    fn new(
        task: &str,
        seeds: Vec<u64>,
        seconds: f64,
        task_seed: u64,
        task_config_file: Option<String>,
        task_config_json: Option<String>,
        robot: Option<&str>,
    ) -> PyResult<Self> {
        if seeds.is_empty() {
            return Err(PyValueError::new_err("a vector environment needs at least one world (seeds is empty)"));
        }
        let task =
            build_task(task, task_seed, seconds, &Overrides { file: task_config_file, json: task_config_json }, robot)?;
        let worlds = Worlds::from_seeds(task.clone(), &seeds);
        Ok(Self { task, worlds: Mutex::new(worlds) })
    }

    /// The task it runs.
    #[getter]
    fn task(&self) -> crate::task::TaskInfo {
        crate::task::TaskInfo::of(&self.task)
    }

    /// Number of worlds.
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(lock(&self.worlds)?.len())
    }

    /// Starts an episode in every world: from `seeds` (one per world), or, without them, the
    /// next state of each world's own stream. Returns the observations (`num_envs × obs_dim`).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(&self, py: Python<'py>, seeds: Option<Vec<u64>>) -> PyResult<Bound<'py, PyBytes>> {
        let mut w = lock(&self.worlds)?;
        match seeds {
            Some(seeds) if seeds.len() != w.len() => {
                return Err(PyValueError::new_err(format!("{} seeds for {} worlds", seeds.len(), w.len())));
            }
            Some(seeds) => *w = Worlds::from_seeds(self.task.clone(), &seeds),
            None => w.reset(),
        }
        Ok(to_bytes(py, w.observations()))
    }

    /// One control step of every world with `actions` (`num_envs × act_dim` f64, finite), in
    /// parallel with the GIL released.
    fn step<'py>(&self, py: Python<'py>, actions: &[u8]) -> PyResult<VecStepResult<'py>> {
        let mut w = lock(&self.worlds)?;
        let actions = from_bytes("actions", actions, w.len() * self.task.act_dim())?;
        let worlds: &mut Worlds = &mut w;
        py.detach(|| worlds.step(&actions)).map_err(crate::bad_input)?;
        let flag = |v: &[bool]| PyBytes::new(py, &v.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>());
        let terminated: Vec<bool> = w.dones().iter().zip(w.truncated()).map(|(&d, &t)| d && !t).collect();
        let finished = w
            .finished_episodes()
            .iter()
            .map(|(i, m)| serde_json::to_string(m).map(|m| (*i, m)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(crate::bad_input)?;
        Ok((
            to_bytes(py, w.observations()),
            to_bytes(py, w.rewards()),
            flag(&terminated),
            flag(w.truncated()),
            to_bytes(py, w.terminal_observations()),
            finished,
        ))
    }
}
