//! # guro-train — GuRO's training as a library
//!
//! The paper's Algorithm 1 ([`algorithm`]: MPPI rollouts into a replay buffer, Decision
//! Transformer updates with the Riemannian trust-region optimiser), with what a run needs
//! around it: the [`ReplayBuffer`], resumable [`checkpoint`]s, [`evaluate`] (the DT acting
//! alone on held-out seeds), the DT's [`ActionSpace`], the training configuration
//! ([`TrainConfig`], TOML overrides through [`overlay`](fn@overlay)) and the run folder ([`train`]).
//!
//! [`Algorithm`] is the seam every learner implements: GuRO's [`Trainer`] and the paper's
//! [`baselines`], SAC, TRPO and Online-DT (which pretrains on a teacher [`dataset`]). [`run_loop`] drives any of them through a run
//! folder (`metrics.csv`, the MCAP log, checkpoints, plots, resume); [`train`] picks one by
//! [`Algo`].
//!
//! # Example
//! A tiny run from Rust code (the `guro train` command does the same with a progress bar):
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use guro_train::{TrainOptions, train};
//!
//! let opts = TrainOptions {
//!     task: "flat".into(),
//!     config: Some("configs/smoke.toml".into()),
//!     out: Some("runs/example".into()),
//!     ..TrainOptions::default()
//! };
//! let summary = train(&opts, &AtomicBool::new(false), &mut ())?;
//! println!("{} iterations, final eval {:?}", summary.iterations, summary.final_eval);
//! # Ok::<(), guro_train::TrainError>(())
//! ```
#![warn(missing_docs)]

pub mod action_space;
pub mod algorithm;
pub mod baselines;
pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod dataset;
pub mod dt_objective;
mod error;
pub mod eval;
pub mod experiment;
mod learner;
pub mod overlay;
pub mod run;
mod task;
pub mod trained;

pub use action_space::ActionSpace;
pub use algorithm::{IterationRecord, Progress, ReferenceColumns, ReferenceRewards, Timers, Trainer, mix};
pub use buffer::{BufferCounts, ReplayBuffer, TrajectoryKind};
pub use config::{BufferConfig, ConfigError, DtConfig, Extensions, OptimConfig, TrainConfig};
pub use dataset::{Dataset, DatasetEpisode, DatasetMeta};
pub use error::{Result, TrainError};
pub use eval::{
    EVAL_SEED_BASE, EvalLog, EvalSummary, ReferenceRuns, References, evaluate, evaluate_controller, learning_fraction,
};
pub use learner::{Algorithm, Report};
pub use overlay::{overlay, overlay_file};
pub use run::{
    Algo, Budget, LearnerConfig, Monitor, RunFile, RunSettings, SUMMARY_FILE, TrainOptions, TrainSummary,
    resolved_config, run_loop, train,
};
pub use task::{build_task, fit_normalizer, robot_source};
pub use trained::{Acting, TrainedPolicy};
