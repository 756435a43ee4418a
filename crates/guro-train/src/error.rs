//! The training library's error type.

pub use guro_log::{Context, ContextError};

/// An error of a training run, an evaluation or a run folder; every message names the file,
/// key or value it is about.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// What was being done, and its cause (unreadable, corrupt or foreign files, bad options).
    #[error(transparent)]
    Context(#[from] ContextError),
    /// A bad value in a training configuration.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// Writing the run's log, CSV or plots.
    #[error(transparent)]
    Log(#[from] guro_log::LogError),
    /// Building the task or its worlds.
    #[error(transparent)]
    Sim(#[from] guro_sim::SimError),
    /// An episode's controller or observer (e.g. writing the evaluation log).
    #[error(transparent)]
    Episode(#[from] guro_sim::EpisodeError),
    /// The planner.
    #[error(transparent)]
    Mpc(#[from] guro_mpc::MpcError),
    /// A Decision Transformer checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] guro_dt::checkpoint::CheckpointError),
    /// JSON encoding.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// An optimiser update produced a non-finite value, so the run would go on without learning.
    #[error("training diverged at iteration {iteration}, update {update}: {what}")]
    Diverged {
        /// The iteration k.
        iteration: usize,
        /// The update within it (from 1).
        update: usize,
        /// What became non-finite, and what to change.
        what: String,
    },
}

/// `Result` with [`TrainError`].
pub type Result<T, E = TrainError> = std::result::Result<T, E>;
