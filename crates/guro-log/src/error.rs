//! Errors: [`LogError`] for this crate, and [`ContextError`] with the [`Context`] trait, which
//! say what was being done when something failed (`cannot write 'run.mcap': …`). The training
//! library uses them too, so every message names the file or value it is about.

use std::error::Error;

/// A boxed error cause.
pub type Cause = Box<dyn Error + Send + Sync + 'static>;

/// What was being done, and (when there is one) the error that stopped it.
///
/// # Example
/// ```
/// use guro_log::Context;
/// let e = std::fs::read("/no/such/file").context("cannot read '/no/such/file'").unwrap_err();
/// assert_eq!(e.to_string(), "cannot read '/no/such/file'");
/// assert!(std::error::Error::source(&e).is_some());
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct ContextError {
    message: String,
    #[source]
    source: Option<Cause>,
}

impl ContextError {
    /// An error with a message and no cause.
    #[must_use]
    pub fn msg(message: impl Into<String>) -> Self {
        Self { message: message.into(), source: None }
    }

    /// An error with a message and its cause.
    #[must_use]
    pub fn new(message: impl Into<String>, source: impl Into<Cause>) -> Self {
        Self { message: message.into(), source: Some(source.into()) }
    }
}

/// Adds a message to a failed `Result` or a `None` (as `anyhow::Context` does, but typed).
pub trait Context<T> {
    /// Replaces the failure with [`ContextError`] `message`, keeping the cause.
    ///
    /// # Errors
    /// When `self` is an error or `None`.
    fn context(self, message: impl Into<String>) -> Result<T, ContextError>;

    /// [`Context::context`] with the message built only on failure.
    ///
    /// # Errors
    /// When `self` is an error or `None`.
    fn with_context<M: Into<String>>(self, message: impl FnOnce() -> M) -> Result<T, ContextError>;
}

impl<T, E: Error + Send + Sync + 'static> Context<T> for Result<T, E> {
    fn context(self, message: impl Into<String>) -> Result<T, ContextError> {
        self.map_err(|e| ContextError::new(message, e))
    }

    fn with_context<M: Into<String>>(self, message: impl FnOnce() -> M) -> Result<T, ContextError> {
        self.map_err(|e| ContextError::new(message(), e))
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, message: impl Into<String>) -> Result<T, ContextError> {
        self.ok_or_else(|| ContextError::msg(message))
    }

    fn with_context<M: Into<String>>(self, message: impl FnOnce() -> M) -> Result<T, ContextError> {
        self.ok_or_else(|| ContextError::msg(message()))
    }
}

/// Returns early with a [`ContextError`] built from a format string, converted into the
/// function's error type.
///
/// # Example
/// ```
/// fn check(n: i32) -> Result<(), guro_log::ContextError> {
///     if n < 0 {
///         guro_log::bail!("expected a non-negative number, got {n}");
///     }
///     Ok(())
/// }
/// assert_eq!(check(-1).unwrap_err().to_string(), "expected a non-negative number, got -1");
/// ```
#[macro_export]
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::ContextError::msg(format!($($arg)*)).into())
    };
}

/// An error writing a log, a plot or a file.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// What was being done, and its cause.
    #[error(transparent)]
    Context(#[from] ContextError),
    /// An MCAP encoding error.
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    /// A JSON encoding error.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// `Result` with [`LogError`].
pub type Result<T, E = LogError> = std::result::Result<T, E>;

/// The message of `error` and its causes, joined by ": ", leaving out a cause whose text the
/// message already contains (library errors often quote their source).
///
/// # Example
/// ```
/// use guro_log::{ContextError, error_chain};
/// let e = ContextError::new("cannot write run.csv", std::io::Error::other("disk full"));
/// assert_eq!(error_chain(&e), "cannot write run.csv: disk full");
/// let e = ContextError::new("cannot write run.csv: disk full", std::io::Error::other("disk full"));
/// assert_eq!(error_chain(&e), "cannot write run.csv: disk full");
/// ```
#[must_use]
pub fn error_chain(error: &(dyn Error + 'static)) -> String {
    let mut out = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}
