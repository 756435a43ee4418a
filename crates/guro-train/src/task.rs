//! Building a task from its name, a TOML file of overrides and an optional robot file, and the
//! observation normalisation learners fit for it.

use std::path::Path;

use guro_dt::ObsNormalizer;
use guro_sim::scene::RobotSource;
use guro_sim::{LocomotionConfig, LocomotionTask, Task};

use crate::error::Result;

/// The task `name` (a preset of [`LocomotionConfig`]) with the fields of the TOML file
/// `task_config` overriding the preset's, the robot of `robot` (default the embedded AlienGo)
/// and episodes of `seconds`.
///
/// # Errors
/// Unknown task, unreadable or malformed TOML or robot file, each naming the input.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_train::build_task("stairs", 0, 2.0, None, None)?;
/// assert_eq!(task.max_steps(), 100);
/// assert!(guro_train::build_task("moon", 0, 2.0, None, None).is_err());
/// # Ok::<(), guro_train::TrainError>(())
/// ```
pub fn build_task(
    name: &str,
    seed: u64,
    seconds: f64,
    robot: Option<&Path>,
    task_config: Option<&Path>,
) -> Result<LocomotionTask> {
    let mut cfg = LocomotionConfig::preset(name, seed)?;
    if let Some(path) = task_config {
        cfg = crate::overlay::overlay_file(&cfg, path)?;
    }
    cfg.episode_seconds = seconds;
    Ok(LocomotionTask::new(cfg, &robot_source(robot))?)
}

/// `robot` if given, else the embedded AlienGo.
#[must_use]
pub fn robot_source(robot: Option<&Path>) -> RobotSource {
    robot.map_or(RobotSource::Embedded, |p| RobotSource::File(p.to_path_buf()))
}

/// The observation normalisation every learner fits on its first data: each dimension's mean
/// and std over `states` (rows of `task.obs_dim()` values), except the dimensions the task gives
/// a fixed scale ([`Task::fixed_obs_scales`], e.g. the height scan), which keep that scale.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_train::build_task("stairs", 0, 2.0, None, None)?;
/// let states = vec![0.5f32; 2 * task.obs_dim()];
/// let n = guro_train::fit_normalizer(&task, &states);
/// assert_eq!(n.std[0], 1e-6); // constant proprioceptive input: the floor
/// assert_eq!(n.std[guro_sim::PROPRIO_DIM], guro_sim::SCAN_SCALE as f32); // height scan: fixed
/// # Ok::<(), guro_train::TrainError>(())
/// ```
#[must_use]
pub fn fit_normalizer(task: &dyn Task, states: &[f32]) -> ObsNormalizer {
    task.fixed_obs_scales()
        .into_iter()
        .fold(ObsNormalizer::fit(states, task.obs_dim()), |n, (dims, scale)| n.with_fixed_scale(dims, scale as f32))
}
