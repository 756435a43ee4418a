//! The baselines the paper compares GuRO against (its Table I), on the same tasks, the same
//! backend and the same run loop ([`crate::run_loop`]):
//!
//! - [`sac`]: Soft Actor-Critic with automatic temperature (Haarnoja et al. 2018);
//! - [`trpo`]: Trust Region Policy Optimization (Schulman et al. 2015);
//! - [`odt`]: the Online Decision Transformer (Zheng, Zhang and Grover 2022), pretrained on a
//!   teacher dataset ([`crate::dataset`]) and fine-tuned online.
//!
//! Each is one file, readable top to bottom next to its paper, implementing
//! [`crate::Algorithm`]. Around them: their networks ([`nets`]), the parallel worlds as they
//! see them ([`env`](mod@env)), the off-policy [`replay`] buffer, flat parameter vectors ([`flat`]) and
//! the acting policy on disk ([`policy`], what `guro eval` reads).
//!
//! Everything else is GuRO's: the task's observation, reward, termination and action space
//! ([`crate::ActionSpace`]); the observation normalisation, fitted on the run's first data and
//! then fixed; evaluation of the policy acting alone on the same held-out seeds; the run folder.

pub mod env;
pub mod flat;
pub mod nets;
pub mod odt;
pub mod policy;
pub mod replay;
pub mod sac;
pub mod trpo;

use std::path::Path;

use burn::module::Module;
use burn::optim::{ModuleOptimizer, OptimizerRecord};
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::ActionSpace;
use crate::algorithm::{Progress, Timers};
use crate::config::{ConfigError, named};
use crate::error::{Context, Result};
use crate::eval::EvalSummary;
use crate::run::RunSettings;
use guro_log::write_atomic;
use guro_sim::EpisodeMetrics;

/// The schedule of a baseline's run (`[run]` in its TOML): length, parallel worlds,
/// evaluation, checkpoints, and the action space its policy acts in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSchedule {
    /// Iterations (each collects the algorithm's `steps_per_iteration` transitions).
    pub iterations: usize,
    /// Stop earlier, once this many environment steps or this much wall time is spent
    /// (`[run.budget]`; 0 is no limit, the default).
    pub budget: crate::Budget,
    /// Length of training and evaluation episodes (simulated s; episodes also end on a fall).
    pub episode_seconds: f64,
    /// Worlds stepped in parallel.
    pub worlds: usize,
    /// Evaluate the policy acting alone every this many iterations (and after the last).
    pub eval_every: usize,
    /// Held-out evaluation episodes per evaluation (the same seeds as GuRO's).
    pub eval_episodes: usize,
    /// Write a resumable checkpoint every this many iterations.
    pub checkpoint_every: usize,
    /// Checkpoint folders kept (the newest), besides `best.ckpt`.
    pub keep_checkpoints: usize,
    /// Evaluation episodes of each evaluation written to the run's MCAP log.
    pub log_eval_episodes: usize,
    /// What the policy's output means: the action itself (`full`, default) or a correction
    /// to the task's feedforward (`residual`), as for GuRO's DT.
    pub action_space: ActionSpace,
    /// A fall is absorbing (default): the value after it is the fall step's reward paid for
    /// the rest of the episode ([`env::fall_value`]). `false`: the reference implementations'
    /// value 0, under which these negative rewards teach a learner to fall early.
    pub absorbing_falls: bool,
}

impl Default for RunSchedule {
    fn default() -> Self {
        Self {
            iterations: 100,
            budget: crate::Budget::default(),
            episode_seconds: 10.0,
            worlds: 1,
            eval_every: 10,
            eval_episodes: 5,
            checkpoint_every: 10,
            keep_checkpoints: 3,
            log_eval_episodes: 1,
            action_space: ActionSpace::Full,
            absorbing_falls: true,
        }
    }
}

impl RunSchedule {
    /// Checks every value, naming the first bad key (`run.…`).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        count("run.iterations", self.iterations)?;
        self.budget.validate("run.budget")?;
        positive("run.episode_seconds", self.episode_seconds)?;
        count("run.worlds", self.worlds)?;
        count("run.eval_every", self.eval_every)?;
        count("run.eval_episodes", self.eval_episodes)?;
        count("run.checkpoint_every", self.checkpoint_every)?;
        count("run.keep_checkpoints", self.keep_checkpoints)
    }

    /// The run loop's settings.
    #[must_use]
    pub fn settings(&self) -> RunSettings {
        RunSettings {
            iterations: self.iterations,
            budget: self.budget,
            checkpoint_every: self.checkpoint_every,
            keep_checkpoints: self.keep_checkpoints,
            log_eval_episodes: self.log_eval_episodes,
            choose: crate::checkpoint::Choice::Best,
        }
    }
}

/// A positive, finite value, or an error naming `key`.
pub(crate) fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    named(key, v, guro_sim::check::positive(v))
}

/// A count ≥ 1, or an error naming `key`.
pub(crate) fn count(key: &str, v: usize) -> Result<(), ConfigError> {
    named(key, v, guro_sim::check::count(v))
}

/// A value in (0, 1], or an error naming `key`.
pub(crate) fn unit(key: &str, v: f64) -> Result<(), ConfigError> {
    named(
        key,
        v,
        guro_sim::check::within(v, 0.0, 1.0, "a number in (0, 1]").and_then(|()| guro_sim::check::positive(v)),
    )
}

/// Writes a module's weights (burn's record) to `path`, atomically.
fn save_module<M: Module>(path: &Path, module: &M) -> Result<()> {
    let bytes = module
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| guro_log::ContextError::msg(format!("cannot serialise '{}': {e:?}", path.display())))?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Loads weights written by [`save_module`] into `module` (same shape).
fn load_module<M: Module>(path: &Path, module: M) -> Result<M> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| guro_log::ContextError::msg(format!("'{}' holds no valid weights: {e:?}", path.display())))?;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| module.load_record(record))).map_err(|_| {
        guro_log::ContextError::msg(format!("the weights in '{}' do not fit the run's configuration", path.display()))
            .into()
    })
}

/// Writes an optimiser's state to `path`, atomically.
fn save_optimizer(path: &Path, optim: &ModuleOptimizer) -> Result<()> {
    let bytes = optim
        .to_record()
        .into_bytes()
        .map_err(|e| guro_log::ContextError::msg(format!("cannot serialise '{}': {e:?}", path.display())))?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Loads an optimiser state written by [`save_optimizer`] into `optim`.
fn load_optimizer(path: &Path, optim: ModuleOptimizer) -> Result<ModuleOptimizer> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    let record = OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes)).map_err(|e| {
        guro_log::ContextError::msg(format!("'{}' is not a valid optimiser state: {e:?}", path.display()))
    })?;
    Ok(optim.load_record(record))
}

/// Writes `value` as pretty JSON to `path`, atomically.
fn save_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, &serde_json::to_vec_pretty(value)?)?;
    Ok(())
}

/// Reads JSON written by [`save_json`].
fn load_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    Ok(serde_json::from_slice(&bytes).with_context(|| format!("'{}' is not a valid learner state", path.display()))?)
}

/// One row of a baseline's `metrics.csv` and `/train/scalars`: the columns every baseline
/// shares, the algorithm's own (`A`: its `losses/…` and `charts/…`), the behaviour episodes
/// and the evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BaselineRecord<A> {
    /// Iteration (1-based).
    pub iteration: usize,
    /// Control steps taken in the worlds learnt from.
    pub env_steps: u64,
    /// Every physics step spent (training worlds and evaluation).
    pub sim_steps_total: u64,
    /// Cumulative time split (`sim_s`: collecting, the policy's forward passes included).
    #[serde(flatten)]
    pub timers: Timers,
    /// The algorithm's own columns.
    #[serde(flatten)]
    pub algorithm: A,
    /// The behaviour episodes that ended this iteration.
    #[serde(flatten)]
    pub episodes: EpisodeStats,
    /// The evaluation of this iteration, if one ran.
    pub eval: Option<EvalSummary>,
}

/// A baseline's own columns of its [`BaselineRecord`].
pub trait AlgorithmColumns: Serialize + Default {
    /// The column drawn in `loss.png`.
    const LOSS_COLUMN: &'static str;
    /// Its value, for progress displays.
    fn loss(&self) -> f64;
}

impl<A: AlgorithmColumns> BaselineRecord<A> {
    /// The record of the iteration `progress` has just completed.
    fn new(progress: &Progress, algorithm: A, episodes: &[EpisodeMetrics], eval: Option<EvalSummary>) -> Self {
        Self {
            iteration: progress.iteration,
            env_steps: progress.env_steps,
            sim_steps_total: progress.sim_steps_total,
            timers: progress.timers,
            algorithm,
            episodes: EpisodeStats::of(episodes),
            eval,
        }
    }
}

impl<A: AlgorithmColumns> crate::Report for BaselineRecord<A> {
    const LOSS_COLUMN: &'static str = A::LOSS_COLUMN;
    const BEHAVIOUR_COLUMN: &'static str = "charts/episode_return";
    const BEHAVIOUR_LABEL: &'static str = "behaviour episodes (exploring)";

    fn template() -> Self {
        Self { eval: Some(EvalSummary::default()), ..Self::default() }
    }

    fn evaluation(&self) -> Option<EvalSummary> {
        self.eval
    }

    fn loss(&self) -> f64 {
        self.algorithm.loss()
    }

    fn behaviour_mean_reward(&self) -> f64 {
        self.episodes.mean_reward
    }

    fn set_timers(&mut self, timers: Timers) {
        self.timers = timers;
    }
}

/// What the behaviour episodes that ended during an iteration did (`charts/…` columns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EpisodeStats {
    /// Episodes that ended.
    #[serde(rename = "charts/episodes")]
    pub episodes: usize,
    /// Their mean undiscounted return (NaN without episodes).
    #[serde(rename = "charts/episode_return")]
    pub mean_return: f64,
    /// Their mean reward per step (NaN without episodes).
    #[serde(rename = "charts/episode_mean_reward")]
    pub mean_reward: f64,
    /// Their mean length (control steps).
    #[serde(rename = "charts/episode_length")]
    pub mean_length: f64,
    /// The fraction that fell.
    #[serde(rename = "charts/episode_fell")]
    pub fell: f64,
}

impl EpisodeStats {
    /// The statistics of `episodes`.
    #[must_use]
    pub fn of(episodes: &[EpisodeMetrics]) -> Self {
        if episodes.is_empty() {
            return Self { mean_return: f64::NAN, mean_reward: f64::NAN, mean_length: f64::NAN, ..Self::default() };
        }
        let s = EvalSummary::of(episodes);
        let steps: usize = episodes.iter().map(|m| m.length).sum();
        Self {
            episodes: s.episodes,
            mean_return: s.mean_return,
            mean_reward: s.mean_reward,
            mean_length: steps as f64 / episodes.len() as f64,
            fell: s.fell_rate,
        }
    }
}
