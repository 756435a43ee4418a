//! `guro train`: GuRO end to end (Algorithm 1 in [`algorithm`]), and the pieces around it.

pub mod action_space;
pub mod algorithm;
pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod eval;
pub mod plots;
pub mod progress;
pub mod run;

pub use action_space::ActionSpace;
pub use algorithm::{IterationRecord, Progress, Timers, Trainer, mix};
pub use buffer::{BufferCounts, ReplayBuffer, TrajectoryKind};
pub use config::{BufferConfig, ConfigError, DtConfig, OptimConfig, TrainConfig};
pub use eval::{EVAL_SEED_BASE, EvalLog, EvalSummary, evaluate};
pub use run::{TrainOptions, TrainSummary, train};
