//! Soft Actor-Critic with automatic temperature (Haarnoja et al. 2018, "Soft Actor-Critic
//! Algorithms and Applications"), laid out like CleanRL's `sac_continuous_action.py`:
//!
//! ```text
//! for every vector step (one transition per world):             Sac::iteration
//!     a ~ U(−1, 1) before learning_starts, else a = tanh(u), u ~ N(μ_φ(s), σ_φ(s))
//!     step the worlds; 𝒟 ← 𝒟 ∪ {(s, a, r, s', terminated)}       (s' = the last observation
//!                                                                 of an ended episode; a
//!                                                                 fall's r carries γ V_fall)
//!     after learning_starts, once per transition:               Sac::update
//!         y = r + γ (1 − d) (min_j Q_θ'j(s', a') − α log π(a'|s')),  a' ~ π(·|s')
//!         θ_j ← Adam on (Q_θj(s, a) − y)²                          critic_update
//!         every policy_frequency updates, policy_frequency times:
//!             φ ← Adam on α log π(ã|s) − min_j Q_θj(s, ã),  ã ~ π(·|s)   actor_update
//!             log α ← Adam on −α (log π(ã|s) + H̄),  H̄ = −|A|     temperature_update
//!         every target_frequency updates: θ'_j ← τ θ_j + (1 − τ) θ'_j
//! ```
//!
//! With several worlds, one vector step collects one transition per world and is followed by
//! as many updates, so the update-to-data ratio stays CleanRL's 1. Every random draw comes
//! from a stream keyed by (seed, purpose, step or update), so a run is reproducible, resumes
//! exactly and does not depend on the thread count.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::tanh;
use burn::tensor::{Device, Tensor};
use guro_dt::ObsNormalizer;
use guro_sim::Task;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use super::env::{VecEnv, VecEnvState, normalized, rng};
use super::nets::{
    Activation, GaussianMlp, GaussianMlpConfig, Init, LogStd, Mlp, Temperature, gaussian_log_prob, matrix, values,
    vector,
};
use super::policy::{PolicyMeta, evaluate_policy, save_policy};
use super::replay::Transitions;
use super::{BaselineRecord, RunSchedule};
use crate::algorithm::Progress;
use crate::config::ConfigError;
use crate::error::Result;
use crate::eval::EvalLog;
use crate::task::fit_normalizer;
use guro_log::bail;

/// SAC's settings. The paper's values where it states them (Adam 3e-4, γ 0.99, buffer 10⁶,
/// batch 256, τ 0.005, 2 × 256 hidden), CleanRL's defaults elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// The schedule (`[run]`).
    pub run: RunSchedule,
    /// Transitions collected per iteration, over all worlds (a multiple of `run.worlds`).
    pub steps_per_iteration: usize,
    /// Discount γ.
    pub gamma: f64,
    /// Polyak coefficient τ of the target critics.
    pub tau: f64,
    /// Minibatch size.
    pub batch: usize,
    /// Replay buffer capacity (transitions).
    pub buffer_size: usize,
    /// Transitions of uniformly random actions before learning starts.
    pub learning_starts: usize,
    /// Adam learning rate of the policy (paper: 3e-4).
    pub policy_lr: f64,
    /// Adam learning rate of the critics and of log α (paper: 3e-4; CleanRL: 1e-3).
    pub q_lr: f64,
    /// Actor (and temperature) updates happen every this many critic updates, this many at a
    /// time.
    pub policy_frequency: usize,
    /// The target critics move every this many critic updates.
    pub target_frequency: usize,
    /// Hidden layers of the actor and of each critic.
    pub hidden: Vec<usize>,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            // 10⁶ transitions, CleanRL's total_timesteps
            run: RunSchedule { iterations: 1000, ..RunSchedule::default() },
            steps_per_iteration: 1000,
            gamma: 0.99,
            tau: 0.005,
            batch: 256,
            buffer_size: 1_000_000,
            learning_starts: 5000,
            policy_lr: 3e-4,
            q_lr: 3e-4,
            policy_frequency: 2,
            target_frequency: 1,
            hidden: vec![256, 256],
        }
    }
}

impl SacConfig {
    /// Checks every value, naming the first bad key.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use super::{count, positive, unit};
        self.run.validate()?;
        count("steps_per_iteration", self.steps_per_iteration)?;
        if !self.steps_per_iteration.is_multiple_of(self.run.worlds) {
            return Err(ConfigError {
                key: "steps_per_iteration".into(),
                value: self.steps_per_iteration.to_string(),
                expected: "a multiple of run.worlds",
            });
        }
        unit("gamma", self.gamma)?;
        unit("tau", self.tau)?;
        count("batch", self.batch)?;
        count("buffer_size", self.buffer_size)?;
        count("learning_starts", self.learning_starts)?;
        positive("policy_lr", self.policy_lr)?;
        positive("q_lr", self.q_lr)?;
        count("policy_frequency", self.policy_frequency)?;
        count("target_frequency", self.target_frequency)?;
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(ConfigError {
                key: "hidden".into(),
                value: format!("{:?}", self.hidden),
                expected: "one or more layer widths ≥ 1",
            });
        }
        Ok(())
    }
}

/// Twin critics Q_θ1, Q_θ2 of (s, a).
#[derive(Module, Debug)]
pub struct TwinQ {
    q1: Mlp,
    q2: Mlp,
}

impl TwinQ {
    fn new(obs_dim: usize, act_dim: usize, hidden: &[usize], rng: &mut ChaCha8Rng, device: &Device) -> Self {
        let mut q = || Mlp::new(obs_dim + act_dim, hidden, 1, Activation::Relu, Init::Default, rng, device);
        Self { q1: q(), q2: q() }
    }

    /// (Q₁(s, a), Q₂(s, a)), each [B].
    fn forward(&self, obs: Tensor<2>, actions: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
        let x = Tensor::cat(vec![obs, actions], 1);
        (self.q1.forward(x.clone()).squeeze_dim::<1>(1), self.q2.forward(x).squeeze_dim::<1>(1))
    }
}

/// SAC's own columns of its [`SacRecord`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SacColumns {
    /// Mean critic loss of the iteration's updates.
    #[serde(rename = "losses/qf_loss")]
    pub qf_loss: f64,
    /// Mean Q₁(s, a) of the sampled transitions.
    #[serde(rename = "losses/qf1_values")]
    pub qf1_values: f64,
    /// Mean actor loss.
    #[serde(rename = "losses/actor_loss")]
    pub actor_loss: f64,
    /// Mean temperature loss.
    #[serde(rename = "losses/alpha_loss")]
    pub alpha_loss: f64,
    /// α after the iteration.
    #[serde(rename = "charts/alpha")]
    pub alpha: f64,
    /// Mean −log π of the policy's samples (an entropy estimate).
    #[serde(rename = "charts/entropy")]
    pub entropy: f64,
    /// Critic updates so far.
    #[serde(rename = "charts/updates")]
    pub updates: u64,
    /// Transitions in the replay buffer.
    #[serde(rename = "charts/buffer")]
    pub buffer: usize,
}

/// One row of `metrics.csv` for SAC.
pub type SacRecord = BaselineRecord<SacColumns>;

/// Counters besides [`Progress`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Counters {
    /// Vector steps taken.
    vector_steps: u64,
    /// Critic updates made.
    updates: u64,
}

/// What an iteration's updates measured.
#[derive(Debug, Clone, Copy, Default)]
struct Losses {
    qf: f64,
    qf1: f64,
    actor: f64,
    alpha: f64,
    entropy: f64,
    critic_updates: usize,
    actor_updates: usize,
}

/// Random-stream purposes.
const INIT: u64 = 0;
const ACT: u64 = 1;
const BATCH: u64 = 2;
const NEXT_NOISE: u64 = 3;
const ACTOR_NOISE: u64 = 4;
const ALPHA_NOISE: u64 = 5;

/// A SAC run: actor π_φ, twin critics Q_θ and their targets Q_θ', temperature α, the buffer 𝒟.
pub struct Sac {
    /// The settings.
    pub config: SacConfig,
    task: Arc<dyn Task>,
    seed: u64,
    device: Device,
    actor: GaussianMlp,
    critic: TwinQ,
    target: TwinQ,
    temperature: Temperature,
    actor_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    alpha_optim: ModuleOptimizer,
    buffer: Transitions,
    env: VecEnv,
    normalizer: Option<ObsNormalizer>,
    counters: Counters,
    progress: Progress,
}

impl std::fmt::Debug for Sac {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sac").field("task", &self.task.name()).field("progress", &self.progress).finish_non_exhaustive()
    }
}

impl Sac {
    /// A fresh run on `task` with seed `seed`.
    #[must_use]
    pub fn new(config: SacConfig, task: Arc<dyn Task>, seed: u64) -> Self {
        let device = Device::flex().autodiff();
        let (od, ad) = (task.obs_dim(), task.act_dim());
        let mut init = rng(seed, INIT, 0);
        let actor = actor_config(&config, od, ad).init(&mut init, &device);
        let critic = TwinQ::new(od, ad, &config.hidden, &mut init, &device);
        let target = critic.valid();
        let temperature = Temperature::new(0.0, &device);
        let adam = || AdamConfig::new().with_epsilon(1e-8).init();
        let env = VecEnv::new(task.clone(), config.run.worlds, seed, config.run.action_space);
        Self {
            buffer: Transitions::new(od, ad, config.buffer_size),
            config,
            task,
            seed,
            device,
            actor,
            critic,
            target,
            temperature,
            actor_optim: adam(),
            critic_optim: adam(),
            alpha_optim: adam(),
            env,
            normalizer: None,
            counters: Counters::default(),
            progress: Progress::default(),
        }
    }

    /// α = e^{log α}.
    #[must_use]
    pub fn alpha(&self) -> f64 {
        self.temperature.alpha()
    }

    /// One iteration: `steps_per_iteration` transitions, each followed (after
    /// `learning_starts`) by one update; then the evaluation when due.
    ///
    /// # Errors
    /// Simulation or log errors.
    pub fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<SacRecord>> {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let t_iteration = Instant::now();
        let k = self.progress.iteration + 1;
        let c = self.config.clone();
        let (n, ad, od) = (c.run.worlds, self.task.act_dim(), self.task.obs_dim());
        let mut losses = Losses::default();
        let mut episodes = Vec::new();
        for _ in 0..c.steps_per_iteration / n {
            // Collect: random actions until learning starts, then samples of π.
            let t_sim = Instant::now();
            let obs = self.env.observations();
            let step = self.counters.vector_steps;
            let actions: Vec<f32> = if self.buffer.len() < c.learning_starts {
                let mut r = rng(self.seed, ACT, step);
                (0..n * ad).map(|_| r.random_range(-1.0f32..1.0)).collect()
            } else {
                let norm = self.normalizer.as_ref().map_or_else(|| obs.clone(), |z| normalized(z, &obs));
                let (mean, log_std) = self.actor.valid().forward(matrix(norm, n, &self.device.clone().inner()));
                let (a, _) = squashed_sample(mean, log_std, &mut rng(self.seed, ACT, step));
                values(a)
            };
            let out = self.env.step(&actions)?;
            let reward = out.learning_rewards(c.gamma, c.run.absorbing_falls);
            for i in 0..n {
                let row = |v: &[f32], d: usize| v[i * d..(i + 1) * d].to_vec();
                self.buffer.push(
                    &row(&obs, od),
                    &row(&actions, ad),
                    reward[i],
                    &row(&out.next_obs, od),
                    out.terminated[i],
                );
            }
            self.counters.vector_steps += 1;
            self.progress.env_steps += n as u64;
            self.progress.sim_steps_total += (n * self.task.substeps()) as u64;
            episodes.extend(self.env.take_finished());
            self.progress.timers.sim_s += t_sim.elapsed().as_secs_f64();

            // Learn: one update per transition collected.
            if self.buffer.len() >= c.learning_starts {
                let t_learn = Instant::now();
                let normalizer = self
                    .normalizer
                    .get_or_insert_with(|| fit_normalizer(self.task.as_ref(), self.buffer.observations()))
                    .clone();
                for _ in 0..n {
                    self.update(&normalizer, &mut losses);
                }
                self.progress.timers.learn_s += t_learn.elapsed().as_secs_f64();
            }
        }

        let last = c.run.budget.is_final(k, c.run.iterations, &self.progress, t_iteration.elapsed().as_secs_f64());
        let eval = if k.is_multiple_of(c.run.eval_every) || last {
            let t_eval = Instant::now();
            let episodes = self.evaluate(log)?;
            Some(self.progress.evaluated(&episodes, self.task.substeps(), t_eval.elapsed().as_secs_f64()))
        } else {
            None
        };
        self.progress.iteration = k;
        let per = |v: f64, m: usize| if m == 0 { f64::NAN } else { v / m as f64 };
        let columns = SacColumns {
            qf_loss: per(losses.qf, losses.critic_updates),
            qf1_values: per(losses.qf1, losses.critic_updates),
            actor_loss: per(losses.actor, losses.actor_updates),
            alpha_loss: per(losses.alpha, losses.actor_updates),
            alpha: self.alpha(),
            entropy: per(losses.entropy, losses.actor_updates),
            updates: self.counters.updates,
            buffer: self.buffer.len(),
        };
        Ok(Some(SacRecord::new(&self.progress, columns, &episodes, eval)))
    }

    /// One critic update, and the actor and temperature updates when due.
    fn update(&mut self, normalizer: &ObsNormalizer, losses: &mut Losses) {
        let c = &self.config;
        let u = self.counters.updates;
        let plain = self.device.clone().inner();
        let b = self.buffer.sample(c.batch, &mut rng(self.seed, BATCH, u));
        let obs = matrix(normalized(normalizer, &b.obs), c.batch, &self.device);
        let actions = matrix(b.actions, c.batch, &self.device);
        let next_obs = matrix(normalized(normalizer, &b.next_obs), c.batch, &plain);
        let reward = vector(b.rewards, &plain);
        let not_done = vector(b.terminated, &plain).neg().add_scalar(1.0);
        let alpha = self.alpha();

        // Critic: y = r + γ (1 − d) (min Q'(s', a') − α log π(a'|s')).
        let (next_mean, next_log_std) = self.actor.valid().forward(next_obs.clone());
        let (next_a, next_logp) = squashed_sample(next_mean, next_log_std, &mut rng(self.seed, NEXT_NOISE, u));
        let (t1, t2) = self.target.forward(next_obs, next_a);
        let soft = t1.min_pair(t2) - next_logp.mul_scalar(alpha);
        let y = reward + not_done * soft.mul_scalar(c.gamma);
        let (q1, q2) = self.critic.forward(obs.clone(), actions);
        losses.qf1 += f64::from(values(q1.clone().mean())[0]);
        let qf_loss = (q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean();
        losses.qf += f64::from(values(qf_loss.clone())[0]);
        losses.critic_updates += 1;
        let grads = GradientsParams::from_grads(qf_loss.backward(), &self.critic);
        self.critic = self.critic_optim.step(c.q_lr, self.critic.clone(), grads);

        // Actor and temperature, policy_frequency times every policy_frequency updates.
        if u.is_multiple_of(c.policy_frequency as u64) {
            for j in 0..c.policy_frequency as u64 {
                let key = u * c.policy_frequency as u64 + j;
                let critic = self.critic.valid();
                let (mean, log_std) = self.actor.forward(obs.clone());
                let (pi, logp) = squashed_sample(mean, log_std, &mut rng(self.seed, ACTOR_NOISE, key));
                let (q1, q2) = critic.forward(obs.clone(), pi);
                let actor_loss = (logp.mul_scalar(alpha) - q1.min_pair(q2)).mean();
                losses.actor += f64::from(values(actor_loss.clone())[0]);
                let grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
                self.actor = self.actor_optim.step(c.policy_lr, self.actor.clone(), grads);

                // log α ← minimise −α (log π(ã|s) + H̄), with ã from the updated actor.
                let (mean, log_std) = self.actor.valid().forward(obs.clone().inner());
                let (_, logp) = squashed_sample(mean, log_std, &mut rng(self.seed, ALPHA_NOISE, key));
                let target_entropy = -(self.task.act_dim() as f64);
                losses.entropy -= f64::from(values(logp.clone().mean())[0]);
                let alpha_t = self.temperature.value();
                let alpha_loss = (alpha_t.neg() * logp.add_scalar(target_entropy)).mean();
                losses.alpha += f64::from(values(alpha_loss.clone())[0]);
                let grads = GradientsParams::from_grads(alpha_loss.backward(), &self.temperature);
                self.temperature = self.alpha_optim.step(c.q_lr, self.temperature.clone(), grads);
                losses.actor_updates += 1;
            }
        }

        // Targets: θ' ← τ θ + (1 − τ) θ'.
        if u.is_multiple_of(c.target_frequency as u64) {
            self.target = super::flat::polyak(self.target.clone(), &self.critic.valid(), c.tau);
        }
        self.counters.updates += 1;
    }

    /// The policy acting alone (tanh μ) on the run's held-out evaluation seeds.
    ///
    /// # Errors
    /// Log errors.
    pub fn evaluate(&self, log: Option<EvalLog<'_>>) -> Result<Vec<guro_sim::EpisodeMetrics>> {
        let seeds = crate::eval::eval_seeds(self.config.run.eval_episodes);
        let plain = self.device.clone().inner();
        evaluate_policy(&self.actor.valid(), &self.policy_meta(), self.task.as_ref(), &seeds, &plain, log)
    }

    fn policy_meta(&self) -> PolicyMeta {
        PolicyMeta {
            algo: "sac".into(),
            task: self.task.name().into(),
            iteration: self.progress.iteration,
            config: self.actor.config().clone(),
            normalizer: self.normalizer.clone().unwrap_or_else(|| ObsNormalizer::identity(self.task.obs_dim())),
            action_space: self.config.run.action_space,
            obs_encoding: self.task.obs_encoding().map(String::from),
        }
    }
}

/// The actor's shape: ReLU MLP, log σ head squashed into [−5, 2], tanh-squashed actions.
fn actor_config(c: &SacConfig, obs_dim: usize, act_dim: usize) -> GaussianMlpConfig {
    GaussianMlpConfig {
        obs_dim,
        act_dim,
        hidden: c.hidden.clone(),
        activation: Activation::Relu,
        init: Init::Default,
        log_std: LogStd::Head { min: -5.0, max: 2.0 },
        squash: true,
    }
}

/// a = tanh(u), u = μ + σ ε with ε ~ N(0, I) from `rng`, and
/// log π(a) = log N(u; μ, σ²) − Σ log(1 − a² + 10⁻⁶) (the change of variables through tanh).
fn squashed_sample<R: rand::Rng + ?Sized>(mean: Tensor<2>, log_std: Tensor<2>, rng: &mut R) -> (Tensor<2>, Tensor<1>) {
    let [b, a] = mean.dims();
    let eps: Vec<f32> = (0..b * a).map(|_| StandardNormal.sample(rng)).collect();
    let eps = matrix(eps, b, &mean.device());
    let u = mean.clone() + log_std.clone().exp() * eps;
    let action = tanh(u.clone());
    let correction = (action.clone().powi_scalar(2).neg().add_scalar(1.0 + 1e-6)).log().sum_dim(1).squeeze_dim::<1>(1);
    let logp = gaussian_log_prob(u, mean, log_std) - correction;
    (action, logp)
}

/// The files of a SAC checkpoint folder.
const POLICY: &str = "policy.ckpt";

/// SAC's state besides the networks, optimisers and buffer (`sac.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SacFile {
    task: String,
    seed: u64,
    progress: Progress,
    counters: Counters,
    normalizer: Option<ObsNormalizer>,
    env: VecEnvState,
}

impl crate::Algorithm for Sac {
    type Record = SacRecord;

    fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<SacRecord>> {
        Sac::iteration(self, stop, log)
    }

    fn progress(&self) -> &Progress {
        &self.progress
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    fn save(&self, dir: &Path) -> Result<PathBuf> {
        let policy = dir.join(POLICY);
        save_policy(&policy, &self.actor, &self.policy_meta())?;
        super::save_module(&dir.join("critic.mpk"), &self.critic)?;
        super::save_module(&dir.join("target.mpk"), &self.target)?;
        super::save_module(&dir.join("temperature.mpk"), &self.temperature)?;
        super::save_optimizer(&dir.join("actor_optim.mpk"), &self.actor_optim)?;
        super::save_optimizer(&dir.join("critic_optim.mpk"), &self.critic_optim)?;
        super::save_optimizer(&dir.join("alpha_optim.mpk"), &self.alpha_optim)?;
        self.buffer.save(&dir.join("buffer.safetensors"))?;
        let file = SacFile {
            task: self.task.name().into(),
            seed: self.seed,
            progress: self.progress,
            counters: self.counters,
            normalizer: self.normalizer.clone(),
            env: self.env.state(),
        };
        // written last: its presence marks a complete checkpoint (see checkpoint::latest)
        super::save_json(&dir.join("trainer.json"), &file)?;
        Ok(policy)
    }

    fn restore(&mut self, dir: &Path) -> Result<()> {
        let file: SacFile = super::load_json(&dir.join("trainer.json"))?;
        if file.task != self.task.name() {
            bail!("'{}' belongs to task '{}', not '{}'", dir.display(), file.task, self.task.name());
        }
        let (actor, meta) = super::policy::load_policy(&dir.join(POLICY), &self.device)?;
        if meta.config != *self.actor.config() {
            bail!("'{}' was trained with another network configuration", dir.join(POLICY).display());
        }
        self.actor = actor;
        self.critic = super::load_module(&dir.join("critic.mpk"), self.critic.clone())?;
        self.target = super::load_module(&dir.join("target.mpk"), self.target.clone())?;
        self.temperature = super::load_module(&dir.join("temperature.mpk"), self.temperature.clone())?;
        let adam = || AdamConfig::new().with_epsilon(1e-8).init();
        self.actor_optim = super::load_optimizer(&dir.join("actor_optim.mpk"), adam())?;
        self.critic_optim = super::load_optimizer(&dir.join("critic_optim.mpk"), adam())?;
        self.alpha_optim = super::load_optimizer(&dir.join("alpha_optim.mpk"), adam())?;
        self.buffer = Transitions::load(&dir.join("buffer.safetensors"))?;
        self.env.restore(&file.env)?;
        self.normalizer = file.normalizer;
        self.counters = file.counters;
        self.progress = file.progress;
        self.seed = file.seed;
        Ok(())
    }
}

impl super::AlgorithmColumns for SacColumns {
    const LOSS_COLUMN: &'static str = "losses/qf_loss";

    fn loss(&self) -> f64 {
        self.qf_loss
    }
}
