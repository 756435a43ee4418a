//! Building a task from its name, a TOML file of overrides and an optional robot file.

use std::path::Path;

use guro_sim::scene::RobotSource;
use guro_sim::{LocomotionConfig, LocomotionTask};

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
