//! # guro-sim — MuJoCo worlds for GuRO
//!
//! The Unitree AlienGo in MuJoCo 3.17, the paper's locomotion tasks, and batches of worlds
//! stepped in parallel. Everything a controller needs and nothing about controllers:
//!
//! - [`robot`]: the AlienGo MJCF (embedded), joint order, standing pose; [`leg`]: the legs'
//!   sagittal kinematics.
//! - [`terrain`]: flat ground, seeded heightfield, stairs, incline — as MJCF and as an exact
//!   height function.
//! - [`Task`]: the interface every task implements (scene, reset, action → control, observation,
//!   stage cost ℓ with reward −ℓ, termination, progress, success). [`LocomotionTask`] plays the
//!   five built-in tasks ([`TASK_NAMES`]) from data ([`LocomotionConfig`]).
//! - [`World`] / [`Worlds`]: one `MjData` per world over a shared `Arc<MjModel>`; batched,
//!   parallel, auto-resetting, bitwise deterministic whatever the thread count.
//! - [`run_episode`]: the one episode loop — a [`Controller`] acts, [`Observer`]s (logs,
//!   recorders) watch.
//! - [`state`]: `mjSTATE_INTEGRATION` snapshots for planners and logs.
//!
//! Timing: control at 50 Hz (`ctrl_dt` 0.02 s) over 5 physics steps of 4 ms; actions in
//! [−1, 1]¹² are joint-target offsets, q* = q_home + 0.5·a, tracked by position servos.
//!
//! # Example
//! ```
//! use guro_sim::{make_task, Task, Worlds};
//!
//! let task = make_task("incline", 0)?;          // 15° slope, friction 0.5
//! let mut worlds = Worlds::new(task.clone(), 2, 7);
//! let stand = vec![0.0; 2 * task.act_dim()];    // action 0 holds the standing pose
//! for _ in 0..50 {
//!     worlds.step(&stand)?;                      // 1 s of simulated time
//! }
//! assert!(worlds.rewards().iter().all(|r| r.is_finite()));
//! # Ok::<(), guro_sim::SimError>(())
//! ```
#![warn(missing_docs)]

pub mod check;
mod episode;
mod error;
pub mod leg;
pub mod locomotion;
pub mod robot;
pub mod scene;
pub mod seed;
pub mod state;
mod task;
pub mod terrain;
mod world;
mod worlds;

pub use episode::{BoxError, Controller, EpisodeError, EpisodeRun, Observer, run_episode};
pub use error::{Result, SimError};
pub use locomotion::{
    Command, CostTerms, CostWeights, FeedforwardConfig, FeedforwardPattern, GaitConfig, LocomotionConfig,
    LocomotionTask, PROPRIO_DIM, ResetConfig, SCAN_POINTS, SCAN_SCALE, ScanReference, TASK_NAMES, TerminationConfig,
    make_task,
};
pub use task::{Data, EpisodeMetrics, SimRng, Task, new_data};
pub use world::{StepOutcome, World, WorldSnapshot};
pub use worlds::Worlds;

/// The MuJoCo version the bindings are linked against (e.g. `3.17.0`).
///
/// # Example
/// ```
/// assert_eq!(guro_sim::mujoco_version(), "3.17.0");
/// ```
#[must_use]
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}

/// Re-export of the MuJoCo bindings, so users need not depend on them separately.
pub use mujoco_rs;
