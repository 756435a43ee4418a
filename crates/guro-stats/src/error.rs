//! The error type of `guro-stats`.

use std::path::Path;

/// A run folder or summary file that cannot be read or compared, or a figure that cannot be
/// drawn; the message names the file or the runs.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    /// What is wrong, naming the input.
    #[error("{0}")]
    Message(String),
    /// Reading a file or folder.
    #[error("cannot read '{path}': {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing a report or figure.
    #[error(transparent)]
    Log(#[from] guro_log::ContextError),
}

impl StatsError {
    pub(crate) fn msg(s: impl Into<String>) -> Self {
        Self::Message(s.into())
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io { path: path.display().to_string(), source }
    }
}

/// `Result` with [`StatsError`].
pub type Result<T, E = StatsError> = std::result::Result<T, E>;
