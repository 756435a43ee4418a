//! The task interface: what a world needs to know about a task, and nothing about planners.
//!
//! A task is data plus a cost (as in MJPC): a compiled model, a reset distribution, the map
//! from actions to controls, an observation, the stage cost ℓ (the reward is −ℓ), a
//! termination test, a progress measure and a success rule. Worlds and planners only see
//! `&dyn Task`, so a new task — or a tiny test task — plugs in without touching either.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use serde::Serialize;

/// The `MjData` type used throughout GuRO-rs: one per world (or per planner thread), all
/// sharing one model.
pub type Data = MjData<Arc<MjModel>>;

/// The random generator used for resets and exploration: ChaCha8, seedable and portable.
pub type SimRng = rand_chacha::ChaCha8Rng;

/// Creates a fresh [`Data`] for `model`.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// let data = guro_sim::new_data(task.model());
/// assert_eq!(data.qpos().len(), 19);
/// ```
#[must_use]
pub fn new_data(model: &Arc<MjModel>) -> Data {
    MjData::new(Arc::clone(model))
}

/// A task: scene, command, observation, stage cost, termination, reset and success.
///
/// All methods take the simulation state explicitly; implementations hold only immutable
/// data, so one task serves any number of worlds and planner threads at once.
pub trait Task: Send + Sync {
    /// Short name, e.g. `incline`.
    fn name(&self) -> &str;

    /// One-line description.
    fn description(&self) -> &str;

    /// The compiled scene (robot + terrain).
    fn model(&self) -> &Arc<MjModel>;

    /// The top-level MJCF of the scene (logged with every run).
    fn scene_xml(&self) -> &str;

    /// The MJCF files the scene includes, as (file name, contents).
    fn included_files(&self) -> Vec<(String, String)> {
        Vec::new()
    }

    /// Action dimension.
    fn act_dim(&self) -> usize;

    /// Observation dimension.
    fn obs_dim(&self) -> usize;

    /// The name of this task's observation encoding where it differs from the one its size has
    /// always had (default `None`: that one). Checkpoints and datasets record it, and a policy
    /// is refused by a task of another encoding even where the sizes agree.
    fn obs_encoding(&self) -> Option<&'static str> {
        None
    }

    /// Observation ranges that learners normalise by a fixed scale (in the observation's units)
    /// instead of by their spread in the data; default none.
    ///
    /// For inputs like a height scan, the spread in a few teacher episodes is only the trunk's
    /// bob, repeated at every point of the scan, so dividing by it turns the scan into many
    /// amplified copies of one number.
    fn fixed_obs_scales(&self) -> Vec<(std::ops::Range<usize>, f64)> {
        Vec::new()
    }

    /// Physics steps per control step (`ctrl_dt = substeps · model.opt.timestep`).
    fn substeps(&self) -> usize;

    /// Episode length in control steps (after which an episode is truncated).
    fn max_steps(&self) -> usize;

    /// Control period (s).
    fn ctrl_dt(&self) -> f64 {
        self.model().opt().timestep * self.substeps() as f64
    }

    /// Samples an initial state into `data` (from the reset distribution, using `rng`).
    fn reset(&self, data: &mut Data, rng: &mut SimRng);

    /// Writes the controls for `action` (each entry in [−1, 1]; larger values are clipped)
    /// into `data.ctrl`.
    fn apply_action(&self, data: &mut Data, action: &[f64]);

    /// Writes the observation of `data` into `out` (`obs_dim` values); `last_action` is the
    /// action applied in the step that led to `data`.
    fn observe(&self, data: &Data, last_action: &[f64], out: &mut [f64]);

    /// Stage cost ℓ(s_{t+1}, a_t, a_{t−1}) of the state reached after applying `action` (the
    /// previous action was `last_action`). The reward is −ℓ.
    fn stage_cost(&self, data: &Data, action: &[f64], last_action: &[f64]) -> f64;

    /// A feedforward action for time `time` (s) that planners may add their corrections to
    /// (e.g. a stepping pattern); default all zeros. Writes `act_dim` values into `out`.
    fn prior_action(&self, _time: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|a| *a = 0.0);
    }

    /// Terminal cost of a planning horizon ending in `data` (default: no terminal cost).
    fn terminal_cost(&self, _data: &Data) -> f64 {
        0.0
    }

    /// Whether `data` is a failure state that ends the episode.
    fn terminated(&self, data: &Data) -> bool;

    /// Position along the task direction (m); progress is its change over an episode.
    fn progress(&self, data: &Data) -> f64;

    /// Whether an episode that made `progress_m` and did (not) fall is a success.
    fn success(&self, progress_m: f64, fell: bool) -> bool;
}

/// The per-episode metrics, the same for every controller (plain simulation, MPPI, learners).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Σ r_t over the episode.
    #[serde(rename = "return")]
    pub return_: f64,
    /// return / length.
    pub mean_reward: f64,
    /// Displacement along the task direction (m).
    pub progress_m: f64,
    /// The task's success rule held at the end of the episode.
    pub success: bool,
    /// The episode ended in a failure state.
    pub fell: bool,
    /// Number of control steps.
    pub length: usize,
}
