//! Typed errors of the simulation crate.

use std::path::PathBuf;

/// Everything that can go wrong while building or running worlds.
///
/// Each variant names the input at fault and what was expected, so a binary can print it as is.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The task name is not one of [`crate::TASK_NAMES`].
    #[error("unknown task '{name}' (expected one of: {})", crate::TASK_NAMES.join(", "))]
    UnknownTask {
        /// The name that was asked for.
        name: String,
    },
    /// A model file could not be read.
    #[error("cannot read model file '{}': {source}", path.display())]
    ReadAsset {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// MuJoCo rejected a model (malformed MJCF, bad attribute, ...).
    #[error("MuJoCo could not compile the model from '{file}': {message}")]
    Compile {
        /// The file (or the name of the in-memory scene) MuJoCo was compiling.
        file: String,
        /// MuJoCo's own message.
        message: String,
    },
    /// The model compiled but lacks something the task needs (a named body, joint, geom, ...).
    #[error(
        "the model '{file}' has no {kind} named '{name}' (the AlienGo model must follow assets/aliengo/aliengo.xml)"
    )]
    MissingElement {
        /// The model file.
        file: String,
        /// body, joint, geom, actuator, keyframe.
        kind: &'static str,
        /// The missing name.
        name: String,
    },
    /// A configuration value is out of range or not finite.
    #[error("invalid value for {key}: {message}")]
    InvalidConfig {
        /// The configuration key path, e.g. `terrain.riser`.
        key: String,
        /// What was expected.
        message: String,
    },
    /// Buffer sizes passed to a batched call do not match the number of worlds.
    #[error("{name} has length {got}, expected {expected}")]
    Shape {
        /// The argument.
        name: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A state vector does not fit the model.
    #[error("state vector has length {got}, the model's mjSTATE_INTEGRATION size is {expected}")]
    StateSize {
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
}

/// Result alias of this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
