//! Algorithm 1 of the paper, top to bottom: GuRO, Guided Riemannian Optimisation for Decision
//! Transformer learning via MPC.
//!
//! ```text
//! for k = 1, 2, ...                                   Trainer::iteration
//!     {τ} ← Rollout and Run MPC                       line 5   rollout_mppi
//!     𝒟 ← 𝒟 ∪ {τ}                                     line 6   store
//!     {τ_b} ← sample m windows from 𝒟                 line 7   sample_windows
//!     H(π_θ(·|τ_b,0:t)), update α                     lines 8–9     ┐
//!     â ~ π_θ(·|τ), ĝ, Ĝ, Ḡ_k                          lines 10–13   │ Optimizer::step
//!     ∇L, grad L = Ḡ^† ⊙ ∇L                           lines 14–15   │ (guro-optim)
//!     KL backtracking line search                     lines 16–22   ┘
//! ```
//!
//! On a CPU the rollouts are the expensive part, so an iteration runs
//! `updates_per_iteration` optimiser updates (lines 7–22) on fresh batches; with 1 it is the
//! paper's loop exactly. Every random draw is seeded from (seed, iteration, index) so that a
//! run is reproducible and `--resume` continues it exactly: the rollout of episode e in
//! iteration k uses world and MPPI seed `k · episodes_per_iteration + e` mixed with the run
//! seed, and update u of iteration k draws its batch, its sampled actions â and its dropout
//! masks from `mix(seed, k, u)`.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::error::{Result, TrainError};
use crate::task::fit_normalizer;
use burn::module::Module;
use burn::tensor::Device;
use guro_dt::{
    Actor, DecisionTransformer, DecisionTransformerConfig, ObsNormalizer, Trajectory, returns_to_go, sample_windows,
};
use guro_mpc::Mppi;
use guro_optim::{Optimizer, StepReport};
pub use guro_sim::seed::mix;
use guro_sim::{BoxError, Controller, EpisodeMetrics, StepOutcome, Task, World, run_episode};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::ActionSpace;
use crate::buffer::{ReplayBuffer, TrajectoryKind};
use crate::config::{BufferConfig, TrainConfig};
use crate::dt_objective::DtBatch;
use crate::eval::{EVAL_SEED_BASE, EvalLog, EvalSummary, evaluate};

/// Wall-clock time spent in each part of training (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timers {
    /// Stepping the real simulation during rollouts.
    pub sim_s: f64,
    /// MPPI planning during rollouts.
    pub plan_s: f64,
    /// Optimiser updates (batching included).
    pub learn_s: f64,
    /// Evaluation episodes.
    pub eval_s: f64,
    /// Everything, including checkpoints and logs (kept by the run loop).
    pub wall_s: f64,
}

/// The counters that make a run resumable besides the model, optimiser and buffer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Iterations completed.
    pub iteration: usize,
    /// Control steps taken in the real simulation (the rollouts learnt from).
    pub env_steps: u64,
    /// Planning-model physics steps inside MPPI.
    pub planner_steps: u64,
    /// Every physics step spent: the worlds learnt from, the planner's model rollouts and the
    /// evaluation episodes.
    #[serde(default)]
    pub sim_steps_total: u64,
    /// Time split.
    pub timers: Timers,
    /// Best discounted return from the first step of any real MPPI episode so far (the
    /// evaluation target is derived from it).
    pub best_mppi_return: Option<f64>,
    /// Best evaluation mean reward per step so far; `checkpoints/best.ckpt` is the model that
    /// reached it (unless the run chooses the last, [`crate::checkpoint::Choice::Last`]). Per
    /// step, not per episode: an episode ends at a fall, so a policy that falls sooner collects
    /// a less negative return (BENCHMARKS.md, session 25).
    #[serde(default)]
    pub best_eval_reward: Option<f64>,
    /// Log-clock position for the next evaluation episode (ns).
    pub log_clock_ns: u64,
    /// Mean reward per step of the references on the evaluation episodes (measured at the
    /// first evaluation: they do not change during a run).
    #[serde(default)]
    pub references: Option<ReferenceRewards>,
}

/// The references' mean rewards per step on a run's evaluation episodes
/// ([`crate::eval::References`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferenceRewards {
    /// The action space's zero output (the feedforward in the residual space, the standing
    /// pose in the full space).
    pub free: f64,
    /// The run's teacher (its MPPI configuration).
    pub teacher: f64,
}

impl Progress {
    /// Books an evaluation that took `seconds` of wall time: its physics steps (`substeps`
    /// per control step), its time and the best evaluation mean reward per step so far;
    /// returns its summary.
    ///
    /// # Example
    /// ```
    /// use guro_sim::EpisodeMetrics;
    /// let episode = |length: usize, reward: f64, fell: bool| EpisodeMetrics {
    ///     return_: reward * length as f64, mean_reward: reward, progress_m: 0.0, success: !fell, fell, length,
    /// };
    /// let mut progress = guro_train::Progress::default();
    /// progress.evaluated(&[episode(500, -0.5, false)], 10, 1.0); // climbs for 10 s: return -250
    /// progress.evaluated(&[episode(100, -1.5, true)], 10, 1.0); // falls after 2 s: return -150
    /// assert_eq!(progress.best_eval_reward, Some(-0.5)); // the climber stays the best
    /// assert_eq!(progress.sim_steps_total, 6_000);
    /// ```
    pub fn evaluated(&mut self, episodes: &[EpisodeMetrics], substeps: usize, seconds: f64) -> EvalSummary {
        self.timers.eval_s += seconds;
        self.sim_steps_total += episodes.iter().map(|m| (m.length * substeps) as u64).sum::<u64>();
        let s = EvalSummary::of(episodes);
        self.best_eval_reward = Some(self.best_eval_reward.map_or(s.mean_reward, |b| b.max(s.mean_reward)));
        s
    }
}

/// One row of `metrics.csv`: what iteration k did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct IterationRecord {
    /// Iteration (1-based).
    pub iteration: usize,
    /// Cumulative control steps taken in the real simulation (the rollouts learnt from).
    pub env_steps: u64,
    /// Cumulative planning-model physics steps.
    pub planner_steps: u64,
    /// Cumulative physics steps of every kind: the rollouts, the planner's model rollouts and
    /// the evaluation episodes.
    pub sim_steps_total: u64,
    /// Cumulative time split.
    #[serde(flatten)]
    pub timers: Timers,
    /// Mean training loss L over the iteration's updates (before each step).
    pub loss: f64,
    /// Mean NLL of the dataset actions (before each step).
    pub nll: f64,
    /// Mean policy entropy (last update).
    pub entropy: f64,
    /// α = e^β after the last dual update.
    pub alpha: f64,
    /// Mean batch KL(π_θ‖π_θ') of the steps taken.
    pub kl: f64,
    /// Line-search backtracks over the iteration.
    pub backtracks: usize,
    /// Fraction of updates whose step was accepted.
    pub accepted: f64,
    /// Step size of the last update.
    pub step_size: f64,
    /// Mean return of this iteration's MPPI episodes.
    pub mppi_return: f64,
    /// Mean reward per step of this iteration's MPPI episodes.
    pub mppi_mean_reward: f64,
    /// Success rate of this iteration's MPPI episodes.
    pub mppi_success: f64,
    /// Real episodes in the buffer.
    pub buffer_episodes: usize,
    /// Predicted trajectories in the buffer.
    pub buffer_predictions: usize,
    /// Steps in the buffer.
    pub buffer_steps: usize,
    /// The evaluation of this iteration, if one ran.
    pub eval: Option<EvalSummary>,
    /// The references on the evaluation episodes and the DT's learning fraction
    /// (`eval_free_mean_reward`, `eval_teacher_mean_reward`, `eval_learning_fraction`; empty
    /// where no evaluation ran, and the fraction where it is undefined).
    #[serde(flatten)]
    pub references: ReferenceColumns,
}

/// The reference columns of [`IterationRecord`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ReferenceColumns {
    /// Mean reward per step of the action space's zero output on the evaluation episodes.
    pub eval_free_mean_reward: Option<f64>,
    /// Mean reward per step of the teacher on the evaluation episodes.
    pub eval_teacher_mean_reward: Option<f64>,
    /// (R_DT − R_free) / (R_teacher − R_free).
    pub eval_learning_fraction: Option<f64>,
}

/// One MPPI episode on the real simulation: what goes into the buffer and the accounting.
struct Rollout {
    episode: Trajectory,
    predictions: Vec<Trajectory>,
    metrics: EpisodeMetrics,
    /// Control steps.
    env_steps: u64,
    planner_steps: u64,
    sim_s: f64,
    plan_s: f64,
}

/// The state of a GuRO run: the DT θ, the optimiser (dual α, metric Ḡ), the buffer 𝒟.
pub struct Trainer {
    /// The resolved configuration.
    pub config: TrainConfig,
    /// The task.
    pub task: Arc<dyn Task>,
    /// Run seed.
    pub seed: u64,
    /// The model's burn config.
    pub dt_config: DecisionTransformerConfig,
    /// Autodiff device.
    pub device: Device,
    /// θ.
    pub model: DecisionTransformer,
    /// The update rule with its state.
    pub optimizer: Optimizer,
    /// 𝒟.
    pub buffer: ReplayBuffer,
    /// Observation normalisation, fitted on the first iteration's data and then fixed.
    pub normalizer: Option<ObsNormalizer>,
    /// Counters.
    pub progress: Progress,
    /// θ at the last evaluations, each with its iteration, for the averaged policy
    /// ([`Trainer::policy`]); at most `extensions.weight_average` of them, none when it is 1.
    pub snapshots: VecDeque<(usize, DecisionTransformer)>,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("task", &self.task.name())
            .field("progress", &self.progress)
            .finish_non_exhaustive()
    }
}

impl Trainer {
    /// A fresh run (Algorithm 1, lines 1–2: θ_0, α_0, Ḡ_0 = 0, 𝒟 = ∅).
    #[must_use]
    pub fn new(config: TrainConfig, task: Arc<dyn Task>, seed: u64) -> Self {
        let dt_config = config.dt.model(task.obs_dim(), task.act_dim());
        let plain = Device::flex();
        plain.seed(mix(seed, u64::MAX, 0));
        let device = plain.autodiff();
        let model = dt_config.init(&device);
        let o = &config.optim;
        let optimizer = Optimizer::new(config.optimizer, o.dual, o.metric, o.trust, o.lr);
        let buffer = ReplayBuffer::new(config.buffer.capacity_steps);
        Self {
            config,
            task,
            seed,
            dt_config,
            device,
            model,
            optimizer,
            buffer,
            normalizer: None,
            progress: Progress::default(),
            snapshots: VecDeque::new(),
        }
    }

    /// One iteration k of Algorithm 1. Returns `None` (and changes nothing) when `stop` was
    /// raised during the rollouts.
    ///
    /// # Errors
    /// Planner or log errors.
    pub fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<IterationRecord>> {
        let t_iteration = Instant::now();
        let k = self.progress.iteration + 1;
        let cfg = self.config.clone();

        // Line 5: roll out episodes with MPPI as the behaviour policy.
        let mut rollouts = Vec::with_capacity(cfg.episodes_per_iteration);
        for e in 0..cfg.episodes_per_iteration {
            let episode_seed = mix(self.seed, (k * cfg.episodes_per_iteration + e) as u64, 1) % EVAL_SEED_BASE;
            match self.rollout_mppi(k, episode_seed, stop)? {
                Some(r) => rollouts.push(r),
                None => return Ok(None),
            }
        }

        // Line 6: 𝒟 ← 𝒟 ∪ {τ}.
        let mut mppi_episodes = Vec::with_capacity(rollouts.len());
        for r in rollouts {
            self.store(r, &mut mppi_episodes);
        }

        // Lines 7–22, `updates_per_iteration` times.
        let t_learn = Instant::now();
        let mut reports = Vec::with_capacity(cfg.updates_per_iteration);
        for u in 0..cfg.updates_per_iteration {
            let report = self.update(mix(self.seed, k as u64, u as u64 + 2));
            diverged(&report, &cfg).map_err(|what| TrainError::Diverged { iteration: k, update: u + 1, what })?;
            reports.push(report);
        }
        self.progress.timers.learn_s += t_learn.elapsed().as_secs_f64();

        // Evaluate the DT acting alone on held-out seeds.
        let last = cfg.budget.is_final(k, cfg.iterations, &self.progress, t_iteration.elapsed().as_secs_f64());
        let eval = if k.is_multiple_of(cfg.eval_every) || last {
            let t_eval = Instant::now();
            let episodes = self.evaluate_policy(&self.policy(k), log)?;
            self.snapshot(k);
            Some(self.progress.evaluated(&episodes, self.task.substeps(), t_eval.elapsed().as_secs_f64()))
        } else {
            None
        };
        if eval.is_some() && self.progress.references.is_none() {
            // the free gait and the teacher on the same held-out episodes, once per run
            let t_ref = Instant::now();
            let seeds = self.eval_seeds();
            let space = cfg.extensions.action_space;
            let runs = crate::eval::reference_runs(&self.task, &seeds, space, &cfg.mppi)?;
            let (free, teacher) = (EvalSummary::of(&runs.free), EvalSummary::of(&runs.teacher));
            self.progress.references = Some(ReferenceRewards { free: free.mean_reward, teacher: teacher.mean_reward });
            self.progress.sim_steps_total += runs.physics;
            self.progress.timers.eval_s += t_ref.elapsed().as_secs_f64();
        }
        self.progress.iteration = k;
        Ok(Some(self.record(&reports, &mppi_episodes, eval)))
    }

    /// Line 5 for one episode: MPPI drives the real simulation; every control step's predicted
    /// trajectory is kept (every `prediction_every`-th), with the executed episode.
    ///
    /// With `dagger` > 0 (from iteration `dagger_start`, not in the paper) the DT's own action
    /// is executed instead at that fraction of the steps; the stored actions are MPPI's either way.
    fn rollout_mppi(&self, k: usize, episode_seed: u64, stop: &AtomicBool) -> Result<Option<Rollout>> {
        let task = &self.task;
        let mut mppi_cfg = self.config.mppi.clone();
        mppi_cfg.seed = episode_seed;
        let actor = match &self.normalizer {
            Some(n) if self.config.extensions.dagger > 0.0 && k >= self.config.extensions.dagger_start => Some(
                Actor::new(
                    self.model.valid(),
                    n.clone(),
                    &self.dt_config,
                    self.target_return() as f32,
                    &self.device.clone().inner(),
                )
                .with_discount(self.config.gamma as f32),
            ),
            _ => None,
        };
        let mut behaviour = Behaviour {
            mppi: Mppi::new(task.clone(), mppi_cfg)?,
            actor,
            coin: ChaCha8Rng::seed_from_u64(mix(episode_seed, k as u64, 3)),
            dagger: self.config.extensions.dagger,
            space: self.config.extensions.action_space,
            buffer: self.config.buffer,
            stop,
            obs: vec![0.0; task.obs_dim()],
            reward: 0.0,
            episode: Trajectory { states: Vec::new(), actions: Vec::new(), rewards: Vec::new(), start_timestep: 0 },
            predictions: Vec::new(),
            planner_steps: 0,
        };
        let run = match run_episode(task.as_ref(), episode_seed, &mut behaviour, &mut []) {
            Ok(run) => run,
            Err(_) if stop.load(Ordering::Relaxed) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let metrics = run.metrics;
        Ok(Some(Rollout {
            episode: behaviour.episode,
            predictions: behaviour.predictions,
            metrics,
            env_steps: metrics.length as u64,
            planner_steps: behaviour.planner_steps,
            sim_s: run.step_s,
            plan_s: run.act_s.iter().sum(),
        }))
    }

    /// Line 6: normalises the observations (fitting the normaliser on the first data seen) and
    /// adds the episode and its predictions to 𝒟.
    fn store(&mut self, r: Rollout, mppi_episodes: &mut Vec<EpisodeMetrics>) {
        let normalizer = self.normalizer.get_or_insert_with(|| {
            let mut all = r.episode.states.clone();
            for p in &r.predictions {
                all.extend_from_slice(&p.states);
            }
            fit_normalizer(self.task.as_ref(), &all)
        });
        let rtg0 = f64::from(returns_to_go(&r.episode.rewards, self.config.gamma as f32)[0]);
        self.progress.best_mppi_return = Some(self.progress.best_mppi_return.map_or(rtg0, |b| b.max(rtg0)));
        self.progress.env_steps += r.env_steps;
        self.progress.planner_steps += r.planner_steps;
        self.progress.sim_steps_total += r.env_steps * self.task.substeps() as u64 + r.planner_steps;
        self.progress.timers.sim_s += r.sim_s;
        self.progress.timers.plan_s += r.plan_s;
        mppi_episodes.push(r.metrics);
        let mut episode = r.episode;
        normalizer.apply(&mut episode.states);
        if self.config.buffer.store_episodes {
            self.buffer.push(TrajectoryKind::Episode, episode);
        }
        for mut p in r.predictions {
            normalizer.apply(&mut p.states);
            self.buffer.push(TrajectoryKind::Prediction, p);
        }
    }

    /// Lines 7–22: one optimiser update on a batch of m windows of K steps drawn from 𝒟.
    fn update(&mut self, seed: u64) -> StepReport {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.device.seed(seed); // dropout masks
        let c = &self.config;
        let w = sample_windows(
            self.buffer.trajectories(),
            c.batch,
            self.dt_config.context,
            c.gamma as f32,
            self.dt_config.max_timestep,
            &mut rng,
            &self.device,
        );
        let batch = DtBatch::new(&self.model, w, &mut rng);
        let model = self.model.clone();
        let (model, report) = self.optimizer.step(model, &batch);
        self.model = model;
        report
    }

    /// The evaluation return-to-go target: `eval_target_scale` × the best discounted MPPI
    /// return seen.
    #[must_use]
    pub fn target_return(&self) -> f64 {
        self.progress.best_mppi_return.unwrap_or(0.0) * self.config.eval_target_scale
    }

    /// The world seeds of the evaluation episodes.
    fn eval_seeds(&self) -> Vec<u64> {
        crate::eval::eval_seeds(self.config.eval_episodes)
    }

    /// The policy of iteration `k` (`k` = [`Progress::iteration`] once it has run): θ averaged
    /// with the snapshots of the last `extensions.weight_average − 1` evaluations before `k`
    /// (stochastic weight averaging); θ itself when `weight_average` is 1. This is the DT that
    /// is evaluated and saved as the run's policy; training updates θ.
    #[must_use]
    pub fn policy(&self, k: usize) -> DecisionTransformer {
        let n = self.config.extensions.weight_average;
        let earlier: Vec<&DecisionTransformer> =
            self.snapshots.iter().filter(|(it, _)| *it < k).map(|(_, m)| m).collect();
        let earlier = &earlier[earlier.len().saturating_sub(n.saturating_sub(1))..];
        guro_optim::params::mean_weights(self.model.clone(), earlier)
    }

    /// Keeps θ as the snapshot of evaluation `k`, dropping those no longer averaged.
    fn snapshot(&mut self, k: usize) {
        let n = self.config.extensions.weight_average;
        if n > 1 {
            self.snapshots.push_back((k, self.model.clone()));
            while self.snapshots.len() > n {
                self.snapshots.pop_front();
            }
        }
    }

    /// The run's policy ([`Trainer::policy`] of the last iteration run) acting alone on
    /// `eval_episodes` held-out seeds.
    ///
    /// # Errors
    /// Log errors.
    pub fn evaluate(&self, log: Option<EvalLog<'_>>) -> Result<Vec<EpisodeMetrics>> {
        self.evaluate_policy(&self.policy(self.progress.iteration), log)
    }

    fn evaluate_policy(&self, policy: &DecisionTransformer, log: Option<EvalLog<'_>>) -> Result<Vec<EpisodeMetrics>> {
        let seeds = self.eval_seeds();
        let normalizer = self.normalizer.clone().unwrap_or_else(|| ObsNormalizer::identity(self.task.obs_dim()));
        let plain = self.device.clone().inner();
        evaluate(
            &policy.valid(),
            &self.dt_config,
            &normalizer,
            self.task.as_ref(),
            &seeds,
            self.target_return(),
            self.config.gamma,
            self.config.extensions.action_space,
            &plain,
            log,
        )
    }

    fn record(&self, reports: &[StepReport], mppi: &[EpisodeMetrics], eval: Option<EvalSummary>) -> IterationRecord {
        let n = reports.len().max(1) as f64;
        let target = self.config.optim.dual.target_entropy;
        let last = reports.last().copied().unwrap_or_default();
        let taken: Vec<&StepReport> = reports.iter().filter(|r| r.accepted).collect();
        let counts = self.buffer.counts();
        let mppi_steps: usize = mppi.iter().map(|m| m.length).sum();
        IterationRecord {
            iteration: self.progress.iteration,
            env_steps: self.progress.env_steps,
            planner_steps: self.progress.planner_steps,
            sim_steps_total: self.progress.sim_steps_total,
            timers: self.progress.timers,
            loss: reports.iter().map(|r| r.loss_before).sum::<f64>() / n,
            nll: reports.iter().map(|r| r.loss_before - r.alpha * (target - r.entropy)).sum::<f64>() / n,
            entropy: last.entropy,
            alpha: last.alpha,
            kl: if taken.is_empty() { 0.0 } else { taken.iter().map(|r| r.kl).sum::<f64>() / taken.len() as f64 },
            backtracks: reports.iter().map(|r| r.backtracks).sum(),
            accepted: taken.len() as f64 / n,
            step_size: last.step_size,
            mppi_return: mppi.iter().map(|m| m.return_).sum::<f64>() / mppi.len().max(1) as f64,
            mppi_mean_reward: mppi.iter().map(|m| m.return_).sum::<f64>() / mppi_steps.max(1) as f64,
            mppi_success: mppi.iter().filter(|m| m.success).count() as f64 / mppi.len().max(1) as f64,
            buffer_episodes: counts.episodes,
            buffer_predictions: counts.predictions,
            buffer_steps: counts.episode_steps + counts.prediction_steps,
            eval,
            references: match (eval, self.progress.references) {
                (Some(e), Some(r)) => ReferenceColumns {
                    eval_free_mean_reward: Some(r.free),
                    eval_teacher_mean_reward: Some(r.teacher),
                    eval_learning_fraction: crate::eval::learning_fraction(e.mean_reward, r.free, r.teacher),
                },
                _ => ReferenceColumns::default(),
            },
        }
    }
}

/// The behaviour policy of line 5: MPPI plans at every state, and its action (or, with DAgger,
/// sometimes the DT's) is executed. Records the episode (observations, MPPI's actions as the
/// DT's labels, rewards) and the predicted trajectories that go into 𝒟.
struct Behaviour<'a> {
    mppi: Mppi,
    actor: Option<Actor>,
    coin: ChaCha8Rng,
    dagger: f64,
    space: ActionSpace,
    buffer: BufferConfig,
    stop: &'a AtomicBool,
    obs: Vec<f64>,
    reward: f64,
    episode: Trajectory,
    predictions: Vec<Trajectory>,
    planner_steps: u64,
}

/// The rollout was stopped (Ctrl-C).
#[derive(Debug, thiserror::Error)]
#[error("stopped")]
struct Stopped;

impl Controller for Behaviour<'_> {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        if self.stop.load(Ordering::Relaxed) {
            return Err(Box::new(Stopped));
        }
        let (od, ad) = (task.obs_dim(), task.act_dim());
        let plan = self.mppi.plan(world.data(), world.last_action())?;
        self.planner_steps += plan.physics_steps;
        let step = world.episode_step();
        let (space, time) = (self.space, world.data().time());
        if self.buffer.store_predictions && step.is_multiple_of(self.buffer.prediction_every) {
            let horizon = plan.costs.len();
            let mut actions = plan.actions[..horizon * ad].to_vec();
            for (j, a) in actions.chunks_mut(ad).enumerate() {
                space.label(task, time + j as f64 * task.ctrl_dt(), a);
            }
            self.predictions.push(Trajectory {
                states: plan.observations[..horizon * od].iter().map(|&v| v as f32).collect(),
                actions: actions.iter().map(|&v| v as f32).collect(),
                rewards: plan.costs.iter().map(|&c| -c as f32).collect(),
                start_timestep: step,
            });
        }
        let mut label = plan.action.clone();
        space.label(task, time, &mut label);
        action.copy_from_slice(&plan.action);
        world.observe(task, &mut self.obs);
        if let Some(actor) = self.actor.as_mut() {
            let mut own = actor.act(&self.obs, self.reward);
            if self.coin.random::<f64>() < self.dagger {
                space.execute(task, time, &mut own);
                action.copy_from_slice(&own);
            } else {
                actor.record_action(&label);
            }
        }
        self.episode.states.extend(self.obs.iter().map(|&v| v as f32));
        self.episode.actions.extend(label.iter().map(|&v| v as f32));
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.reward = outcome.reward;
        self.episode.rewards.push(outcome.reward as f32);
    }
}

impl crate::Algorithm for Trainer {
    type Record = IterationRecord;

    fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<IterationRecord>> {
        Trainer::iteration(self, stop, log)
    }

    fn progress(&self) -> &Progress {
        &self.progress
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    fn save(&self, dir: &std::path::Path) -> Result<std::path::PathBuf> {
        crate::checkpoint::save_trainer(dir, self)
    }

    fn restore(&mut self, dir: &std::path::Path) -> Result<()> {
        crate::checkpoint::load_trainer(dir, self)
    }
}

impl crate::Report for IterationRecord {
    const LOSS_COLUMN: &'static str = "loss";
    const BEHAVIOUR_COLUMN: &'static str = "mppi_return";
    const BEHAVIOUR_LABEL: &'static str = "MPPI behaviour episodes";

    fn template() -> Self {
        let some = Some(0.0);
        let references = ReferenceColumns {
            eval_free_mean_reward: some,
            eval_teacher_mean_reward: some,
            eval_learning_fraction: some,
        };
        Self { eval: Some(EvalSummary::default()), references, ..Self::default() }
    }

    fn evaluation(&self) -> Option<EvalSummary> {
        self.eval
    }

    fn loss(&self) -> f64 {
        self.loss
    }

    fn behaviour_mean_reward(&self) -> f64 {
        self.mppi_mean_reward
    }

    fn set_timers(&mut self, timers: Timers) {
        self.timers = timers;
    }
}

/// Why an update's report shows a run that can no longer learn (a non-finite α or loss: every
/// later direction would be non-finite and every step rejected), or `Ok` when it can.
fn diverged(report: &StepReport, config: &TrainConfig) -> std::result::Result<(), String> {
    if !report.alpha.is_finite() {
        return Err(format!(
            "the entropy dual's α = e^β is {} (the policy's entropy {:.3} against δ_H {}): the policy's \
             log-stds are no longer finite",
            report.alpha, report.entropy, config.optim.dual.target_entropy
        ));
    }
    if !report.loss_before.is_finite() {
        return Err(format!("the loss L(θ) is {} (α = {})", report.loss_before, report.alpha));
    }
    Ok(())
}
