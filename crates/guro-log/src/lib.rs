//! # guro-log — run logs, files and plots for GuRO-rs
//!
//! - [`RunLog`]: a self-contained MCAP log that opens in Foxglove and replays exactly with
//!   MuJoCo (the compiled model is attached): `/sim/state`, `/tf`, `/scene`, `/episode`,
//!   `/log` and any extra JSON topic such as `/train/scalars`.
//! - [`EpisodeLog`]: a run log as an observer of [`guro_sim::run_episode`].
//! - [`LogFile`]: a run log read back, up to its last complete chunk when its writer was
//!   killed; [`RunLog::resume`] continues such a log.
//! - [`atomic`]: files written to a temporary sibling and renamed, so a crash never leaves a
//!   half-written file.
//! - [`plot`]: PNG line charts (learning curves); [`CsvTable`]: CSV columns from a record struct.
//! - [`Context`], [`ContextError`], [`bail!`]: errors that say what was being done.
//!
//! # Example
//! ```
//! use guro_log::{Level, RunLog, RunMeta};
//! use guro_sim::{Task, World};
//!
//! let task = guro_sim::make_task("flat", 0)?;
//! let dir = tempfile::tempdir()?;
//! let meta = RunMeta { command: "example".into(), task: "flat".into(), seed: 0, config: serde_json::json!({}) };
//! let mut log = RunLog::create(&dir.path().join("run.mcap"), task.as_ref(), &meta)?;
//! let mut world = World::new(task.as_ref(), 0, 0);
//! let (action, mut scratch) = (vec![0.0; task.act_dim()], Vec::new());
//! log.control_step(task.as_ref(), &mut world, &action, &mut scratch, 0)?;
//! log.log(0, Level::Info, "one step")?;
//! let path = log.finish()?;
//! assert!(std::fs::metadata(path)?.len() > 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod atomic;
mod error;
mod observer;
pub mod plot;
mod read;
mod scene;
pub mod schemas;
mod table;
mod writer;

pub use atomic::{commit_atomic, open_atomic, write_atomic};
pub use error::{Cause, Context, ContextError, LogError, Result, error_chain};
pub use observer::EpisodeLog;
pub use read::{LogFile, LogMessage};
pub use table::CsvTable;
pub use writer::{Level, Recovery, RunLog, RunMeta, ns};
