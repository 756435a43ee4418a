//! # guro-mpc — MPPI for guro-sim tasks
//!
//! Information-theoretic model predictive path integral control (Williams et al. 2017) on
//! the full MuJoCo model: the behaviour policy of GuRO. Every control step, [`Mppi::plan`]
//! returns the action to apply *and* the predicted locally optimal trajectory (actions,
//! states, observations, stage costs) that the Decision Transformer learns from.
//!
//! [`Planner`] is the interface (plan, last plan, reset); MPPI implements it and, as every
//! planner should, guro-sim's `Controller`, so `guro_sim::run_episode` drives it.
//! [`RealtimePlanner`] runs any planner on its own thread beside a world that does not wait
//! for it (MJPC's asynchronous mode, for real-time use; training plans synchronously).
//!
//! The planner sees only `&dyn Task` (MJPC's separation): costs are the task's stage cost ℓ
//! (the negative reward) plus its terminal cost. See [`mppi`] for the algorithm and
//! [`MppiConfig`] for the settings and defaults.
//!
//! [`crawl`] holds a hand-written contact-force crawl for the AlienGo. It is not a planner. It
//! is the controller that shows the μ 0.3 incline can be climbed in this model, slowly, where
//! sampling joint targets does not find a way up.
//!
//! # Example
//! ```
//! use guro_mpc::{Mppi, MppiConfig};
//! use guro_sim::{make_task, Task, World};
//!
//! let task = make_task("flat", 0)?;
//! let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 16, ..Default::default() })?;
//! let mut world = World::new(task.as_ref(), 0, 0);
//! for _ in 0..5 {
//!     let action = mppi.plan(world.data(), world.last_action())?.action.clone();
//!     world.step_no_reset(task.as_ref(), &action);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod config;
pub mod crawl;
pub mod mppi;
mod planner;
mod realtime;
pub mod spline;

pub use config::{Interpolation, MppiConfig};
pub use crawl::{CrawlConfig, ForceCrawl};
pub use mppi::{IterationStats, Mppi, Plan, PlanTimings};
pub use planner::Planner;
pub use realtime::{RealtimePlanner, TimedPlan};

/// Errors of the planner.
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    /// A configuration value is out of range or not finite.
    #[error("invalid MPPI setting {field}: expected {expected}")]
    InvalidConfig {
        /// The field.
        field: String,
        /// What was expected.
        expected: String,
    },
    /// The robot model does not fit a controller (a missing body, an actuator of another kind).
    #[error("robot model: {0}")]
    Robot(String),
    /// The real-time planner's thread could not start, or stopped on an error (its message).
    #[error("real-time planner: {0}")]
    Realtime(String),
    /// An input has the wrong length.
    #[error("{name} has length {got}, expected {expected}")]
    Shape {
        /// The argument.
        name: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
}
