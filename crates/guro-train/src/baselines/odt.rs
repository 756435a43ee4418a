//! The Online Decision Transformer (Zheng, Zhang and Grover 2022, "Online Decision
//! Transformer"), laid out like the reference implementation (facebookresearch/online-dt):
//!
//! ```text
//! pretraining, iterations 1 ..= pretrain_iterations:          Odt::iteration
//!     pretrain_updates updates on the teacher dataset          Odt::update
//! online, every later iteration:
//!     roll out the policy's samples, conditioned on the        Odt::rollout
//!       online target return; 𝒟 ← 𝒟 ∪ {τ} (FIFO over trajectories, seeded with the dataset's
//!       highest-return trajectories)                           TrajectoryReplay
//!     updates_per_iteration updates on 𝒟, returns-to-go        Odt::update
//!       recomputed from the real rewards (hindsight relabelling)
//! one update:
//!     windows of K steps, trajectories drawn ∝ length
//!     a = tanh(u), u ~ N(μ_θ, σ_θ²)                            guro_dt::SquashedGaussian
//!     L(θ) = −(E log π_θ(a|τ) + α H[π_θ]),  H ≈ −log π_θ(ã), ã ~ π_θ
//!     θ ← LAMB(clip_‖·‖₂≤0.25 ∇L), lr warmed up linearly        lamb_step
//!     log α ← Adam on α (H − H̄),  H̄ = −|A|                     temperature_update
//! ```
//!
//! The network is GuRO's Decision Transformer with the same sizes ("the same model architecture
//! as our method"), its head built squashed ([`guro_dt::DecisionTransformerConfig::squash`]).
//! Every random draw comes from a stream keyed by (seed, purpose, index), so a run is
//! reproducible and resumes exactly.
//!
//! Step accounting: the dataset's teacher steps count as this learner's environment steps,
//! booked at the first iteration (`env_steps`, `planner_steps` and `sim_steps_total` include the
//! dataset's; `charts/dataset_env_steps` says how many), so an Online-DT run at N env steps has
//! used the same simulation as a GuRO run at N. A `[run.budget]` never ends the pretraining
//! early: with a budget of the dataset's size, the run is its pretraining.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, LambConfig, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use guro_dt::{
    Actor, DecisionTransformer, DecisionTransformerConfig, ObsNormalizer, SquashedGaussian, Trajectory, returns_to_go,
    sample_windows,
};
use guro_sim::{BoxError, Controller, EpisodeMetrics, StepOutcome, Task, World, run_episode};
use serde::{Deserialize, Serialize};

use super::env::rng;
use super::nets::{Temperature, values};
use super::{BaselineRecord, RunSchedule};
use crate::algorithm::Progress;
use crate::buffer::{ReplayBuffer, TrajectoryKind};
use crate::config::{ConfigError, DtConfig};
use crate::dataset::{Dataset, DatasetEpisode};
use crate::error::Result;
use crate::eval::{EVAL_SEED_BASE, EvalLog};
use crate::task::fit_normalizer;
use guro_log::bail;
use guro_sim::seed::mix;

/// Online-DT's settings: the paper's where it states them (our DT's sizes, K 20, learning rate
/// 1e-4, weight decay 1e-3, γ 0.99, batch 256), the reference implementation's defaults
/// elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdtConfig {
    /// The schedule (`[run]`): iterations count the pretraining ones.
    pub run: RunSchedule,
    /// The teacher dataset to pretrain on (`guro dataset`; `guro train --dataset F` sets it;
    /// empty: none given).
    pub dataset: PathBuf,
    /// The network (`[dt]`, GuRO's sizes; its head is built squashed).
    pub dt: DtConfig,
    /// Windows per update.
    pub batch: usize,
    /// LAMB's learning rate after warm-up.
    pub lr: f64,
    /// LAMB's weight decay.
    pub weight_decay: f64,
    /// Discount γ of the returns-to-go the model is conditioned on.
    pub gamma: f64,
    /// Updates over which the learning rate rises linearly to `lr`.
    pub warmup_steps: usize,
    /// The gradient's global L2 norm is clipped to this.
    pub grad_clip: f64,
    /// α at the start.
    pub init_temperature: f64,
    /// Adam's learning rate on log α.
    pub temperature_lr: f64,
    /// Iterations of pretraining on the dataset (the reference's one iteration of 5 000
    /// updates, cut into checkpointable pieces).
    pub pretrain_iterations: usize,
    /// Updates per pretraining iteration.
    pub pretrain_updates: usize,
    /// Exploring rollouts per online iteration.
    pub rollouts_per_iteration: usize,
    /// Updates per online iteration.
    pub updates_per_iteration: usize,
    /// Trajectories the replay buffer holds.
    pub replay_trajectories: usize,
    /// Context the policy acts with (evaluation and exploring rollouts).
    pub eval_context: usize,
    /// The evaluation return target: this × the dataset's best discounted return.
    pub eval_target_scale: f64,
    /// The exploring rollouts' return target: this × the dataset's best discounted return.
    /// Our rewards are costs (negative), so 0.5 asks for half the teacher's best cost: the
    /// counterpart of the reference's online target at twice its evaluation target.
    pub online_target_scale: f64,
}

impl Default for OdtConfig {
    fn default() -> Self {
        Self {
            // 10 pretraining + 1 500 online iterations, the reference's max_online_iters
            run: RunSchedule { iterations: 1510, ..RunSchedule::default() },
            dataset: PathBuf::new(),
            dt: DtConfig::default(),
            batch: 256,
            lr: 1e-4,
            weight_decay: 1e-3,
            gamma: 0.99,
            warmup_steps: 10_000,
            grad_clip: 0.25,
            init_temperature: 0.1,
            temperature_lr: 1e-4,
            pretrain_iterations: 10,
            pretrain_updates: 500,
            rollouts_per_iteration: 1,
            updates_per_iteration: 300,
            replay_trajectories: 1000,
            eval_context: 5,
            eval_target_scale: 1.0,
            online_target_scale: 0.5,
        }
    }
}

impl OdtConfig {
    /// Checks every value, naming the first bad key.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use super::{count, positive, unit};
        self.run.validate()?;
        self.dt.validate()?;
        count("batch", self.batch)?;
        positive("lr", self.lr)?;
        crate::config::named("weight_decay", self.weight_decay, guro_sim::check::non_negative(self.weight_decay))?;
        unit("gamma", self.gamma)?;
        count("warmup_steps", self.warmup_steps)?;
        positive("grad_clip", self.grad_clip)?;
        positive("init_temperature", self.init_temperature)?;
        positive("temperature_lr", self.temperature_lr)?;
        count("pretrain_iterations", self.pretrain_iterations)?;
        count("pretrain_updates", self.pretrain_updates)?;
        count("rollouts_per_iteration", self.rollouts_per_iteration)?;
        count("updates_per_iteration", self.updates_per_iteration)?;
        count("replay_trajectories", self.replay_trajectories)?;
        count("eval_context", self.eval_context)?;
        if self.eval_context > self.dt.context {
            return Err(ConfigError {
                key: "eval_context".into(),
                value: self.eval_context.to_string(),
                expected: "at most dt.context",
            });
        }
        positive("eval_target_scale", self.eval_target_scale)?;
        positive("online_target_scale", self.online_target_scale)
    }
}

/// The learning rate of update `u` (0-based): `lr` · min((u + 1) / warmup, 1), the
/// reference's `LambdaLR` warm-up.
///
/// # Example
/// ```
/// use guro_train::baselines::odt::warmup_lr;
/// assert_eq!(warmup_lr(1e-4, 10_000, 0), 1e-8);
/// assert_eq!(warmup_lr(1e-4, 10_000, 4_999), 5e-5);
/// assert_eq!(warmup_lr(1e-4, 10_000, 20_000), 1e-4);
/// ```
#[must_use]
pub fn warmup_lr(lr: f64, warmup: usize, u: u64) -> f64 {
    lr * ((u + 1) as f64 / warmup as f64).min(1.0)
}

/// Online-DT's replay buffer: a fixed number of whole trajectories, first the highest-return
/// ones of the dataset, then FIFO as rollouts arrive (the reference's `ReplayBuffer`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrajectoryReplay {
    capacity: usize,
    trajectories: Vec<Trajectory>,
    start: usize,
}

impl TrajectoryReplay {
    /// A buffer of `capacity` trajectories seeded with `offline`: all of them if they fit,
    /// else the `capacity` with the highest undiscounted return (lowest first).
    ///
    /// # Example
    /// ```
    /// use guro_train::baselines::odt::TrajectoryReplay;
    /// let t = |r: f32| guro_dt::Trajectory { states: vec![0.0], actions: vec![0.0], rewards: vec![r], start_timestep: 0 };
    /// let mut b = TrajectoryReplay::seeded(2, vec![t(-3.0), t(-1.0), t(-2.0)]);
    /// assert_eq!(b.returns(), vec![-2.0, -1.0]); // the best two
    /// b.add(t(-9.0)); // full: replaces the oldest slot
    /// assert_eq!(b.returns(), vec![-9.0, -1.0]);
    /// ```
    #[must_use]
    pub fn seeded(capacity: usize, mut offline: Vec<Trajectory>) -> Self {
        if offline.len() > capacity {
            let ret = |t: &Trajectory| t.rewards.iter().map(|&r| f64::from(r)).sum::<f64>();
            offline.sort_by(|a, b| ret(a).total_cmp(&ret(b)));
            offline.drain(..offline.len() - capacity);
        }
        Self { capacity, trajectories: offline, start: 0 }
    }

    /// Adds a trajectory: appended while there is room, else in place of the oldest slot.
    pub fn add(&mut self, t: Trajectory) {
        if self.trajectories.len() < self.capacity {
            self.trajectories.push(t);
        } else {
            self.trajectories[self.start] = t;
            self.start = (self.start + 1) % self.capacity;
        }
    }

    /// The trajectories held.
    #[must_use]
    pub fn trajectories(&self) -> &[Trajectory] {
        &self.trajectories
    }

    /// Each trajectory's undiscounted return, in storage order.
    #[must_use]
    pub fn returns(&self) -> Vec<f64> {
        self.trajectories.iter().map(|t| t.rewards.iter().map(|&r| f64::from(r)).sum()).collect()
    }

    /// Writes the trajectories to `path` (the [`ReplayBuffer`] file layout).
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut b = ReplayBuffer::new(usize::MAX);
        for t in &self.trajectories {
            b.push(TrajectoryKind::Episode, t.clone());
        }
        b.save(path)
    }

    /// Reads trajectories written by [`TrajectoryReplay::save`], with the FIFO position.
    ///
    /// # Errors
    /// A missing or corrupt file, or more trajectories than `capacity`, naming it.
    pub fn load(path: &Path, capacity: usize, start: usize) -> Result<Self> {
        let trajectories = ReplayBuffer::load(path)?.trajectories().to_vec();
        if trajectories.len() > capacity || (start > 0 && start >= capacity) {
            bail!("'{}' holds {} trajectories for a buffer of {capacity}", path.display(), trajectories.len());
        }
        Ok(Self { capacity, trajectories, start })
    }
}

/// Online-DT's own columns of its [`OdtRecord`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct OdtColumns {
    /// `pretrain` or `online`.
    #[serde(rename = "charts/phase")]
    pub phase: &'static str,
    /// Mean loss −(log-likelihood + α H) of the iteration's updates.
    #[serde(rename = "losses/loss")]
    pub loss: f64,
    /// Mean negative log-likelihood of the data's actions.
    #[serde(rename = "losses/nll")]
    pub nll: f64,
    /// Mean entropy estimate.
    #[serde(rename = "charts/entropy")]
    pub entropy: f64,
    /// α after the iteration.
    #[serde(rename = "charts/temperature")]
    pub temperature: f64,
    /// Learning rate of the last update.
    #[serde(rename = "charts/lr")]
    pub lr: f64,
    /// Mean global gradient norm before clipping.
    #[serde(rename = "charts/grad_norm")]
    pub grad_norm: f64,
    /// Updates so far.
    #[serde(rename = "charts/updates")]
    pub updates: u64,
    /// Trajectories in the replay buffer.
    #[serde(rename = "charts/buffer_trajectories")]
    pub buffer: usize,
    /// The dataset's teacher steps, counted in `env_steps`.
    #[serde(rename = "charts/dataset_env_steps")]
    pub dataset_env_steps: u64,
}

/// One row of `metrics.csv` for Online-DT.
pub type OdtRecord = BaselineRecord<OdtColumns>;

/// Counters besides [`Progress`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Counters {
    updates: u64,
    rollouts: u64,
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default)]
struct UpdateReport {
    loss: f64,
    nll: f64,
    entropy: f64,
    grad_norm: f64,
    lr: f64,
}

/// Random-stream purposes.
const INIT: u64 = 0;
const BATCH: u64 = 1;
const ENTROPY: u64 = 2;
const DROPOUT: u64 = 3;
const ROLLOUT: u64 = 4;
const ROLLOUT_NOISE: u64 = 5;

/// An Online-DT run: the DT θ, the temperature α, LAMB and Adam, the replay buffer.
pub struct Odt {
    /// The settings.
    pub config: OdtConfig,
    task: Arc<dyn Task>,
    seed: u64,
    dt_config: DecisionTransformerConfig,
    device: Device,
    model: DecisionTransformer,
    temperature: Temperature,
    optim: ModuleOptimizer,
    temperature_optim: ModuleOptimizer,
    /// The dataset's episodes as trajectories (normalised, in the action space), once loaded.
    offline: Option<Vec<Trajectory>>,
    /// What the dataset was: checked again on resume.
    dataset_meta: Option<DatasetIdentity>,
    buffer: TrajectoryReplay,
    normalizer: Option<ObsNormalizer>,
    /// The best discounted return from the first step of a dataset episode (the return
    /// targets are scales of it).
    best_return: f64,
    counters: Counters,
    progress: Progress,
}

/// Enough of a dataset to know it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DatasetIdentity {
    task: String,
    seed: u64,
    episodes: usize,
    env_steps: u64,
    planner_steps: u64,
    sim_steps_total: u64,
}

impl std::fmt::Debug for Odt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Odt").field("task", &self.task.name()).field("progress", &self.progress).finish_non_exhaustive()
    }
}

fn lamb(c: &OdtConfig) -> ModuleOptimizer {
    LambConfig::new().with_epsilon(1e-8).with_weight_decay(c.weight_decay as f32).init()
}

fn adam() -> ModuleOptimizer {
    AdamConfig::new().with_beta_1(0.9).with_beta_2(0.999).init()
}

impl Odt {
    /// A fresh run on `task` with seed `seed` (the dataset is read at the first iteration).
    #[must_use]
    pub fn new(config: OdtConfig, task: Arc<dyn Task>, seed: u64) -> Self {
        let dt_config = config.dt.model(task.obs_dim(), task.act_dim()).with_squash(true);
        let plain = Device::flex();
        plain.seed(mix(seed, INIT, 0));
        let device = plain.autodiff();
        let model = dt_config.init(&device);
        let temperature = Temperature::new(config.init_temperature.ln(), &device);
        Self {
            optim: lamb(&config),
            temperature_optim: adam(),
            buffer: TrajectoryReplay { capacity: config.replay_trajectories, ..TrajectoryReplay::default() },
            config,
            task,
            seed,
            dt_config,
            device,
            model,
            temperature,
            offline: None,
            dataset_meta: None,
            normalizer: None,
            best_return: 0.0,
            counters: Counters::default(),
            progress: Progress::default(),
        }
    }

    /// Whether the pretraining is over once iteration `k` has run.
    fn pretrained(&self, k: usize) -> bool {
        k >= self.config.pretrain_iterations
    }

    /// α.
    #[must_use]
    pub fn temperature(&self) -> f64 {
        self.temperature.alpha()
    }

    /// The dataset's trajectories, reading the file on first use: checks it against the task
    /// (and, after a resume, against the dataset the run began with), fits the observation
    /// normaliser and the return targets on a fresh run, and seeds the replay buffer.
    fn read_dataset(&mut self) -> Result<()> {
        if self.offline.is_none() {
            let path = self.config.dataset.clone();
            if path.as_os_str().is_empty() {
                bail!(
                    "--algo odt pretrains on a teacher dataset: give one with --dataset F (record it with guro dataset --task {} --out F)",
                    self.task.name()
                );
            }
            let data = Dataset::load(&path)?;
            data.check_task(self.task.as_ref(), &path)?;
            let m = &data.meta;
            let identity = DatasetIdentity {
                task: m.task.clone(),
                seed: m.seed,
                episodes: data.episodes.len(),
                env_steps: m.env_steps,
                planner_steps: m.planner_steps,
                sim_steps_total: m.sim_steps_total,
            };
            match &self.dataset_meta {
                Some(known) if *known != identity => bail!(
                    "the dataset '{}' is not the one this run began with ({} episodes, {} steps, seed {}; now {} episodes, {} steps, seed {})",
                    path.display(),
                    known.episodes,
                    known.env_steps,
                    known.seed,
                    identity.episodes,
                    identity.env_steps,
                    identity.seed
                ),
                _ => {}
            }
            let normalizer = self
                .normalizer
                .get_or_insert_with(|| {
                    let all: Vec<f32> = data.episodes.iter().flat_map(|e| e.observations.iter().copied()).collect();
                    fit_normalizer(self.task.as_ref(), &all)
                })
                .clone();
            let space = self.config.run.action_space;
            let trajectories: Vec<Trajectory> = data
                .episodes
                .iter()
                .filter(|e| !e.is_empty())
                .map(|e| e.trajectory(self.task.as_ref(), space, |s| normalizer.apply(s)))
                .collect();
            if self.dataset_meta.is_none() {
                // a fresh run: the return targets and the buffer from the dataset
                let gamma = self.config.gamma as f32;
                self.best_return = trajectories
                    .iter()
                    .map(|t| f64::from(returns_to_go(&t.rewards, gamma)[0]))
                    .fold(f64::NEG_INFINITY, f64::max);
                self.buffer = TrajectoryReplay::seeded(self.config.replay_trajectories, trajectories.clone());
                self.dataset_meta = Some(identity);
            }
            self.offline = Some(trajectories);
        }
        Ok(())
    }

    /// One iteration: pretraining updates on the dataset, or (after `pretrain_iterations`)
    /// exploring rollouts into the buffer and updates on it; then the evaluation when due.
    ///
    /// # Errors
    /// A missing or bad dataset, simulation or log errors.
    pub fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<OdtRecord>> {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let t_iteration = Instant::now();
        let k = self.progress.iteration + 1;
        let c = self.config.clone();
        let pretraining = k <= c.pretrain_iterations;
        if pretraining || self.dataset_meta.is_none() {
            self.read_dataset()?;
        }
        let Some(dataset) = self.dataset_meta.clone() else { bail!("the dataset was not read") };
        if k == 1 {
            // the teacher's steps that made the dataset are this learner's environment steps
            self.progress.env_steps += dataset.env_steps;
            self.progress.planner_steps += dataset.planner_steps;
            self.progress.sim_steps_total += dataset.sim_steps_total;
        }
        let mut episodes = Vec::new();
        if !pretraining {
            let t_sim = Instant::now();
            for _ in 0..c.rollouts_per_iteration {
                let (trajectory, metrics) = self.rollout()?;
                self.progress.env_steps += metrics.length as u64;
                self.progress.sim_steps_total += (metrics.length * self.task.substeps()) as u64;
                self.buffer.add(trajectory);
                episodes.push(metrics);
            }
            self.progress.timers.sim_s += t_sim.elapsed().as_secs_f64();
        }

        let t_learn = Instant::now();
        let n = if pretraining { c.pretrain_updates } else { c.updates_per_iteration };
        // the updates borrow the learner mutably, so their data is lent out for the iteration
        let data = if pretraining {
            self.offline.take().unwrap_or_default()
        } else {
            std::mem::take(&mut self.buffer.trajectories)
        };
        let reports: Vec<UpdateReport> = (0..n).map(|_| self.update(&data)).collect();
        if pretraining {
            self.offline = Some(data);
        } else {
            self.buffer.trajectories = data;
        }
        self.progress.timers.learn_s += t_learn.elapsed().as_secs_f64();

        // a budget never cuts pretraining short: the dataset's steps were spent before it began
        let running_s = t_iteration.elapsed().as_secs_f64();
        let last = k >= c.run.iterations || (self.pretrained(k) && c.run.budget.is_spent(&self.progress, running_s));
        let eval = if k.is_multiple_of(c.run.eval_every) || last {
            let t_eval = Instant::now();
            let episodes = self.evaluate(log)?;
            Some(self.progress.evaluated(&episodes, self.task.substeps(), t_eval.elapsed().as_secs_f64()))
        } else {
            None
        };
        self.progress.iteration = k;
        let m = reports.len().max(1) as f64;
        let mean = |f: fn(&UpdateReport) -> f64| reports.iter().map(f).sum::<f64>() / m;
        let columns = OdtColumns {
            phase: if pretraining { "pretrain" } else { "online" },
            loss: mean(|r| r.loss),
            nll: mean(|r| r.nll),
            entropy: mean(|r| r.entropy),
            temperature: self.temperature(),
            lr: reports.last().map_or(0.0, |r| r.lr),
            grad_norm: mean(|r| r.grad_norm),
            updates: self.counters.updates,
            buffer: self.buffer.trajectories.len(),
            dataset_env_steps: dataset.env_steps,
        };
        Ok(Some(OdtRecord::new(&self.progress, columns, &episodes, eval)))
    }

    /// One update on windows of `data`: the policy by LAMB on the entropy-regularised NLL,
    /// then the temperature by Adam.
    fn update(&mut self, data: &[Trajectory]) -> UpdateReport {
        let c = &self.config;
        let u = self.counters.updates;
        self.device.seed(mix(self.seed, DROPOUT, u));
        let w = sample_windows(
            data,
            c.batch,
            self.dt_config.context,
            c.gamma as f32,
            self.dt_config.max_timestep,
            &mut rng(self.seed, BATCH, u),
            &self.device,
        );
        let mask = w.mask.clone().float();
        let steps = f64::from(values(mask.clone().sum())[0]).max(1.0);
        let policy = SquashedGaussian(self.model.forward(&w));
        let log_likelihood = (policy.log_prob(w.actions.clone()) * mask.clone()).sum().div_scalar(steps);
        let entropy = (policy.entropy_estimate(&mut rng(self.seed, ENTROPY, u)) * mask).sum().div_scalar(steps);
        let alpha = self.temperature();
        let loss = (log_likelihood.clone() + entropy.clone().mul_scalar(alpha)).neg();
        let (loss_v, nll, entropy_v) =
            (f64::from(values(loss.clone())[0]), -f64::from(values(log_likelihood)[0]), f64::from(values(entropy)[0]));
        let mut grads = GradientsParams::from_grads(loss.backward(), &self.model);
        let grad_norm = clip_grad_norm(&self.model, &mut grads, c.grad_clip);
        let lr = warmup_lr(c.lr, c.warmup_steps, u);
        self.model = self.optim.step(lr, self.model.clone(), grads);

        // log α ← Adam on α (H − H̄), H̄ = −|A| (the entropy is a constant here)
        let target_entropy = -(self.task.act_dim() as f64);
        let temperature_loss = self.temperature.value().mul_scalar(entropy_v - target_entropy).sum();
        let grads = GradientsParams::from_grads(temperature_loss.backward(), &self.temperature);
        self.temperature = self.temperature_optim.step(c.temperature_lr, self.temperature.clone(), grads);
        self.counters.updates += 1;
        UpdateReport { loss: loss_v, nll, entropy: entropy_v, grad_norm, lr }
    }

    /// The evaluation return target: `eval_target_scale` × the dataset's best return.
    fn eval_target(&self) -> f64 {
        self.best_return * self.config.eval_target_scale
    }

    /// The observation normalisation (the identity before the dataset is read).
    fn normalizer(&self) -> ObsNormalizer {
        self.normalizer.clone().unwrap_or_else(|| ObsNormalizer::identity(self.task.obs_dim()))
    }

    /// The network's configuration as it acts: with the context `eval_context`.
    fn acting_config(&self) -> DecisionTransformerConfig {
        let mut cfg = self.dt_config.clone();
        cfg.context = self.config.eval_context;
        cfg
    }

    /// The policy acting with context `eval_context`: its mean (`sample` None) or its samples
    /// from a generator seeded with `sample`.
    fn actor(&self, target: f64, sample: Option<u64>) -> Actor {
        let cfg = self.acting_config();
        let actor =
            Actor::new(self.model.valid(), self.normalizer(), &cfg, target as f32, &self.device.clone().inner())
                .with_discount(self.config.gamma as f32);
        match sample {
            Some(seed) => actor.sampling(seed),
            None => actor,
        }
    }

    /// One exploring episode: the policy's samples, conditioned on the online target. Returns
    /// it as a trajectory for the buffer (observations normalised, actions in the action space,
    /// the real rewards) and its metrics.
    fn rollout(&mut self) -> Result<(Trajectory, EpisodeMetrics)> {
        let r = self.counters.rollouts;
        let world_seed = mix(self.seed, ROLLOUT, r) % EVAL_SEED_BASE;
        let mut explorer = Explorer {
            actor: self
                .actor(self.best_return * self.config.online_target_scale, Some(mix(self.seed, ROLLOUT_NOISE, r))),
            space: self.config.run.action_space,
            obs: vec![0.0; self.task.obs_dim()],
            reward: 0.0,
            episode: DatasetEpisode::default(),
        };
        let run = run_episode(self.task.as_ref(), world_seed, &mut explorer, &mut [])?;
        self.counters.rollouts += 1;
        let normalizer = self.normalizer();
        let trajectory = explorer.episode.trajectory(self.task.as_ref(), self.config.run.action_space, |s| {
            normalizer.apply(s);
        });
        Ok((trajectory, run.metrics))
    }

    /// The policy acting alone (tanh μ, context `eval_context`, the evaluation target) on the
    /// run's held-out evaluation seeds.
    ///
    /// # Errors
    /// Log errors.
    pub fn evaluate(&self, log: Option<EvalLog<'_>>) -> Result<Vec<EpisodeMetrics>> {
        let seeds = crate::eval::eval_seeds(self.config.run.eval_episodes);
        crate::eval::evaluate(
            &self.model.valid(),
            &self.acting_config(),
            &self.normalizer(),
            self.task.as_ref(),
            &seeds,
            self.eval_target(),
            self.config.gamma,
            self.config.run.action_space,
            &self.device.clone().inner(),
            log,
        )
    }

    fn checkpoint_meta(&self) -> guro_dt::CheckpointMeta {
        guro_dt::CheckpointMeta {
            config: self.dt_config.clone(),
            normalizer: self.normalizer(),
            extra: serde_json::json!({
                "algo": "odt",
                "task": self.task.name(),
                "iteration": self.progress.iteration,
                "seed": self.seed,
                "target_return": self.eval_target(),
                "gamma": self.config.gamma,
                "action_space": self.config.run.action_space,
                "eval_context": self.config.eval_context,
                "obs_encoding": self.task.obs_encoding(),
            }),
        }
    }
}

/// Scales every gradient of `module` in `grads` so that their global L2 norm is at most `max`
/// (PyTorch's `clip_grad_norm_`, the reference's clipping); returns the norm before clipping.
fn clip_grad_norm<M: Module>(module: &M, grads: &mut GradientsParams, max: f64) -> f64 {
    let squares: f64 = guro_optim::params::flat_grads(module, grads)
        .values()
        .map(|g| f64::from(values(g.clone().powi_scalar(2).sum())[0]))
        .sum();
    let norm = squares.sqrt();
    let factor = max / (norm + 1e-6);
    if factor < 1.0 {
        module.visit(&mut ScaleGrads { grads, factor });
    }
    norm
}

struct ScaleGrads<'a> {
    grads: &'a mut GradientsParams,
    factor: f64,
}

impl ModuleVisitor for ScaleGrads<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// The policy exploring: its sampled action executed in its action space, every step recorded.
struct Explorer {
    actor: Actor,
    space: crate::ActionSpace,
    obs: Vec<f64>,
    reward: f64,
    episode: DatasetEpisode,
}

impl Controller for Explorer {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> std::result::Result<(), BoxError> {
        world.observe(task, &mut self.obs);
        let time = world.data().time();
        let mut a = self.actor.act(&self.obs, self.reward);
        self.space.execute(task, time, &mut a);
        action.copy_from_slice(&a);
        self.episode.observations.extend(self.obs.iter().map(|&v| v as f32));
        self.episode.actions.extend(a.iter().map(|&v| v as f32));
        self.episode.times.push(time);
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.reward = outcome.reward;
        self.episode.rewards.push(outcome.reward as f32);
    }
}

/// The files of an Online-DT checkpoint folder.
const MODEL: &str = "model.ckpt";

/// Online-DT's state besides the networks, optimisers and buffer (`trainer.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct OdtFile {
    task: String,
    seed: u64,
    progress: Progress,
    counters: Counters,
    normalizer: Option<ObsNormalizer>,
    best_return: f64,
    dataset: Option<DatasetIdentity>,
    buffer_start: usize,
}

impl crate::Algorithm for Odt {
    type Record = OdtRecord;

    fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<OdtRecord>> {
        Odt::iteration(self, stop, log)
    }

    fn progress(&self) -> &Progress {
        &self.progress
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    fn save(&self, dir: &Path) -> Result<PathBuf> {
        let model = dir.join(MODEL);
        guro_dt::checkpoint::save(&model, &self.model, &self.checkpoint_meta())?;
        super::save_module(&dir.join("temperature.mpk"), &self.temperature)?;
        super::save_optimizer(&dir.join("optim.mpk"), &self.optim)?;
        super::save_optimizer(&dir.join("temperature_optim.mpk"), &self.temperature_optim)?;
        self.buffer.save(&dir.join("buffer.safetensors"))?;
        let file = OdtFile {
            task: self.task.name().into(),
            seed: self.seed,
            progress: self.progress,
            counters: self.counters,
            normalizer: self.normalizer.clone(),
            best_return: self.best_return,
            dataset: self.dataset_meta.clone(),
            buffer_start: self.buffer.start,
        };
        // written last: its presence marks a complete checkpoint (see checkpoint::latest)
        super::save_json(&dir.join("trainer.json"), &file)?;
        Ok(model)
    }

    fn budget_may_end(&self) -> bool {
        self.pretrained(self.progress.iteration)
    }

    fn restore(&mut self, dir: &Path) -> Result<()> {
        let file: OdtFile = super::load_json(&dir.join("trainer.json"))?;
        if file.task != self.task.name() {
            bail!("'{}' belongs to task '{}', not '{}'", dir.display(), file.task, self.task.name());
        }
        let (model, meta) = guro_dt::checkpoint::load(&dir.join(MODEL), &self.device)?;
        if meta.config != self.dt_config {
            bail!("'{}' was trained with another network configuration", dir.join(MODEL).display());
        }
        self.model = model;
        self.temperature = super::load_module(&dir.join("temperature.mpk"), self.temperature.clone())?;
        self.optim = super::load_optimizer(&dir.join("optim.mpk"), lamb(&self.config))?;
        self.temperature_optim = super::load_optimizer(&dir.join("temperature_optim.mpk"), adam())?;
        self.buffer = TrajectoryReplay::load(
            &dir.join("buffer.safetensors"),
            self.config.replay_trajectories,
            file.buffer_start,
        )?;
        self.normalizer = file.normalizer;
        self.best_return = file.best_return;
        self.dataset_meta = file.dataset;
        self.offline = None; // read again (and checked) when a pretraining iteration needs it
        self.counters = file.counters;
        self.progress = file.progress;
        self.seed = file.seed;
        Ok(())
    }
}

impl super::AlgorithmColumns for OdtColumns {
    const LOSS_COLUMN: &'static str = "losses/loss";

    fn loss(&self) -> f64 {
        self.loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(rewards: &[f32]) -> Trajectory {
        let n = rewards.len();
        Trajectory { states: vec![0.5; 2 * n], actions: vec![0.1; n], rewards: rewards.to_vec(), start_timestep: 0 }
    }

    #[test]
    fn the_buffer_keeps_the_best_offline_trajectories_then_replaces_the_oldest() {
        // room for all: kept as given
        let b = TrajectoryReplay::seeded(5, vec![traj(&[-3.0]), traj(&[-1.0])]);
        assert_eq!(b.returns(), vec![-3.0, -1.0]);
        // too many: the best three, lowest first
        let mut b = TrajectoryReplay::seeded(3, [-5.0, -1.0, -4.0, -2.0, -3.0].iter().map(|&r| traj(&[r])).collect());
        assert_eq!(b.returns(), vec![-3.0, -2.0, -1.0]);
        // full: each new trajectory takes the oldest slot in turn, however good the old one was
        for r in [-10.0, -11.0, -12.0, -13.0] {
            b.add(traj(&[r]));
        }
        assert_eq!(b.returns(), vec![-13.0, -11.0, -12.0]);
        // a buffer with room appends
        let mut b = TrajectoryReplay::seeded(3, vec![traj(&[-1.0])]);
        b.add(traj(&[-2.0]));
        assert_eq!(b.returns(), vec![-1.0, -2.0]);
        // and it round-trips through a file with its FIFO position
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.safetensors");
        let mut full = TrajectoryReplay::seeded(2, vec![traj(&[-1.0]), traj(&[-2.0, -3.0])]);
        full.add(traj(&[-4.0]));
        full.save(&p).unwrap();
        assert_eq!(TrajectoryReplay::load(&p, 2, full.start).unwrap(), full);
        assert!(TrajectoryReplay::load(&p, 1, 0).is_err(), "more trajectories than the buffer holds");
    }

    #[test]
    fn hindsight_relabelling_conditions_on_the_returns_the_trajectory_really_got() {
        // an exploring rollout asked for −1 and got rewards −1, −2, −3: its windows carry the
        // discounted returns of those rewards, not the target it was conditioned on
        let t = traj(&[-1.0, -2.0, -3.0]);
        let device = Device::flex();
        let w = guro_dt::windows_at(std::slice::from_ref(&t), &[(0, 2)], 4, 0.5, 100, &device);
        let rtg = values(w.returns_to_go);
        assert_eq!(rtg, vec![0.0, -2.75, -3.5, -3.0]); // left-padded, then R̂_0, R̂_1, R̂_2
    }

    #[test]
    fn gradients_are_clipped_to_a_global_norm() {
        let device = Device::flex().autodiff();
        let t = Temperature::new(0.0, &device); // α = 1
        let loss = t.value().mul_scalar(30.0).sum(); // ∂/∂ log α = 30 α = 30
        let mut grads = GradientsParams::from_grads(loss.backward(), &t);
        let before = clip_grad_norm(&t, &mut grads, 0.25);
        assert!((before - 30.0).abs() < 1e-4, "{before}");
        let after = guro_optim::params::flat_grads(&t, &grads);
        let g = values(after.values().next().unwrap().clone())[0];
        assert!((f64::from(g) - 0.25).abs() < 1e-4, "{g}");
        // a small gradient is left alone
        let loss = t.value().mul_scalar(0.1).sum();
        let mut grads = GradientsParams::from_grads(loss.backward(), &t);
        clip_grad_norm(&t, &mut grads, 0.25);
        let g = values(guro_optim::params::flat_grads(&t, &grads).values().next().unwrap().clone())[0];
        assert!((f64::from(g) - 0.1).abs() < 1e-6, "{g}");
    }

    #[test]
    fn the_shipped_config_is_exactly_the_defaults_and_bad_values_name_their_key() {
        let shipped: OdtConfig = toml::from_str(include_str!("../../../../configs/odt.toml")).unwrap();
        assert_eq!(shipped, OdtConfig::default());
        OdtConfig::default().validate().unwrap();
        let err = |c: OdtConfig| c.validate().unwrap_err().to_string();
        assert!(err(OdtConfig { eval_context: 30, ..OdtConfig::default() }).contains("eval_context"));
        assert!(err(OdtConfig { weight_decay: f64::NAN, ..OdtConfig::default() }).contains("weight_decay"));
        let mut c = OdtConfig::default();
        c.dt.n_head = 3;
        assert!(err(c).contains("dt.n_head"));
    }

    #[test]
    fn the_squashed_log_likelihood_matches_the_change_of_variables() {
        // one dimension: a = tanh(u), u ~ N(0.3, 0.5²); at a = 0.6
        let device = Device::flex();
        let t = |v: f32| Tensor::<3>::from_data(burn::tensor::TensorData::new(vec![v], [1, 1, 1]), &device);
        let p = SquashedGaussian(guro_dt::GaussianPolicy { mean: t(0.3), log_std: t(0.5f32.ln()) });
        let a = 0.6f64;
        let u = a.atanh();
        let expected = -((u - 0.3).powi(2)) / (2.0 * 0.25)
            - 0.5f64.ln()
            - 0.5 * (2.0 * std::f64::consts::PI).ln()
            - (1.0 - a * a).ln();
        let got = f64::from(values(p.log_prob(t(0.6)))[0]);
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
        // the sample's log-probability is the log-probability of the sample
        let (x, logp) = p.sample_with_log_prob(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1));
        let again = f64::from(values(p.log_prob(x))[0]);
        assert!((again - f64::from(values(logp)[0])).abs() < 1e-4);
    }
}
