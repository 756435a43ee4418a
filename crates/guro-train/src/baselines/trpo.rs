//! Trust Region Policy Optimization (Schulman et al. 2015), laid out like SB3-contrib's TRPO:
//!
//! ```text
//! for every iteration k:                                        Trpo::iteration
//!     roll out n_steps transitions over the worlds with a ~ N(μ_φ(s), σ_φ)    rollout
//!     Â_t by GAE(γ, λ) with V_ψ, bootstrapping truncated episodes   advantages
//!         (and falls from the value of staying fallen, env::fall_value)
//!     normalise Â
//!     L(φ) = mean[Â · π_φ(a|s) / π_φk(a|s)],  g = ∇L(φk)
//!     x = F⁻¹ g by conjugate gradient, F = ∇² KL at φk         conjugate_gradient
//!                                                           (F·v: fisher_vector_product)
//!     β = √(2 δ / xᵀF x)
//!     φ ← φk + 0.8^j β x for the first j < 10 with KL ≤ δ and L(φ) > L(φk),
//!         else φ ← φk                                           policy_update
//!     ψ ← Adam on (V_ψ(s) − R̂)², 10 epochs of minibatches       value_update
//! ```
//!
//! burn has no double backward, so F·v is computed in the Gauss–Newton form F v = Jᵀ M J v:
//! J v by a central difference of the policy's outputs (μ, log σ) along v, M the Gaussian's
//! Fisher in those outputs (1/σ² for μ, 2 for log σ), and Jᵀ(·) by one backward pass. At φk
//! the Hessian of the KL is exactly this matrix.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use guro_dt::ObsNormalizer;
use guro_sim::Task;
use rand::seq::SliceRandom;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use super::env::{VecEnv, VecEnvState, normalized, rng};
use super::flat::{Layout, dot};
use super::nets::{
    Activation, GaussianMlp, GaussianMlpConfig, Init, LogStd, Mlp, gaussian_kl, gaussian_log_prob, matrix, values,
    vector,
};
use super::policy::{PolicyMeta, evaluate_policy, save_policy};
use super::{BaselineRecord, RunSchedule};
use crate::algorithm::Progress;
use crate::config::ConfigError;
use crate::error::Result;
use crate::eval::EvalLog;
use crate::task::fit_normalizer;
use burn::module::Module;
use guro_log::bail;

/// TRPO's settings. The paper's values where it states them (δ 0.01, γ 0.99, 10 conjugate
/// gradient steps, line-search contraction 0.8), SB3-contrib's defaults elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrpoConfig {
    /// The schedule (`[run]`).
    pub run: RunSchedule,
    /// Transitions per rollout, over all worlds (a multiple of `run.worlds`).
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// The trust region δ: the largest mean KL(π_old ‖ π_new) of an accepted step.
    pub target_kl: f64,
    /// Conjugate-gradient iterations (paper: 10; SB3: 15).
    pub cg_steps: usize,
    /// Damping added to the Fisher matrix: (F + c I) x = g.
    pub cg_damping: f64,
    /// Line-search contraction of the step.
    pub line_search_shrink: f64,
    /// Line-search tries before the old policy is kept.
    pub line_search_steps: usize,
    /// Epochs of value-function training per rollout.
    pub value_epochs: usize,
    /// Adam learning rate of the value function.
    pub value_lr: f64,
    /// Minibatch size of the value function.
    pub value_batch: usize,
    /// Hidden layers of the policy and of the value function (tanh).
    pub hidden: Vec<usize>,
    /// Initial log σ of the state-independent policy standard deviation.
    pub log_std_init: f64,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        Self {
            // 490 × 2048 ≈ 10⁶ transitions, RL-Zoo's MuJoCo budget
            run: RunSchedule { iterations: 490, worlds: 8, ..RunSchedule::default() },
            n_steps: 2048,
            gamma: 0.99,
            gae_lambda: 0.95,
            target_kl: 0.01,
            cg_steps: 10,
            cg_damping: 0.1,
            line_search_shrink: 0.8,
            line_search_steps: 10,
            value_epochs: 10,
            value_lr: 1e-3,
            value_batch: 128,
            hidden: vec![64, 64],
            log_std_init: 0.0,
        }
    }
}

impl TrpoConfig {
    /// Checks every value, naming the first bad key.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use super::{count, positive, unit};
        use crate::config::named;
        use guro_sim::check;
        self.run.validate()?;
        count("n_steps", self.n_steps)?;
        if !self.n_steps.is_multiple_of(self.run.worlds) {
            return Err(ConfigError {
                key: "n_steps".into(),
                value: self.n_steps.to_string(),
                expected: "a multiple of run.worlds",
            });
        }
        unit("gamma", self.gamma)?;
        unit("gae_lambda", self.gae_lambda)?;
        positive("target_kl", self.target_kl)?;
        count("cg_steps", self.cg_steps)?;
        named("cg_damping", self.cg_damping, check::non_negative(self.cg_damping))?;
        named("line_search_shrink", self.line_search_shrink, check::open_unit(self.line_search_shrink))?;
        count("line_search_steps", self.line_search_steps)?;
        count("value_epochs", self.value_epochs)?;
        positive("value_lr", self.value_lr)?;
        count("value_batch", self.value_batch)?;
        if self.hidden.contains(&0) {
            return Err(ConfigError {
                key: "hidden".into(),
                value: format!("{:?}", self.hidden),
                expected: "layer widths ≥ 1",
            });
        }
        named("log_std_init", self.log_std_init, check::finite(self.log_std_init))
    }
}

/// TRPO's own columns of its [`TrpoRecord`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TrpoColumns {
    /// L(φ) − L(φk) of the step taken (0 when the old policy was kept).
    #[serde(rename = "losses/policy_improvement")]
    pub improvement: f64,
    /// Mean value loss of the last epoch.
    #[serde(rename = "losses/value_loss")]
    pub value_loss: f64,
    /// Mean KL(π_old ‖ π_new) of the step taken.
    #[serde(rename = "charts/kl")]
    pub kl: f64,
    /// Whether the line search found a step (1) or kept the old policy (0).
    #[serde(rename = "charts/accepted")]
    pub accepted: f64,
    /// Line-search contractions before the step was accepted (or all of them).
    #[serde(rename = "charts/backtracks")]
    pub backtracks: usize,
    /// Mean σ of the policy after the update.
    #[serde(rename = "charts/std")]
    pub std: f64,
    /// Explained variance of the returns by the value function before its update.
    #[serde(rename = "charts/explained_variance")]
    pub explained_variance: f64,
}

/// One row of `metrics.csv` for TRPO.
pub type TrpoRecord = BaselineRecord<TrpoColumns>;

/// Random-stream purposes.
const INIT: u64 = 10;
const ACT: u64 = 11;
const SHUFFLE: u64 = 12;

/// Finite-difference step (along a unit direction) of J v in [`fisher_vector_product`].
const JVP_STEP: f64 = 1e-3;

/// A TRPO run: Gaussian policy π_φ, value function V_ψ and its optimiser.
pub struct Trpo {
    /// The settings.
    pub config: TrpoConfig,
    task: Arc<dyn Task>,
    seed: u64,
    device: Device,
    policy: GaussianMlp,
    value: Mlp,
    value_optim: ModuleOptimizer,
    env: VecEnv,
    normalizer: Option<ObsNormalizer>,
    progress: Progress,
}

impl std::fmt::Debug for Trpo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trpo")
            .field("task", &self.task.name())
            .field("progress", &self.progress)
            .finish_non_exhaustive()
    }
}

/// A rollout: n_steps transitions, stored time-major (row t·N + i is world i at step t).
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    done: Vec<bool>,
    next_obs: Vec<f32>,
}

impl Trpo {
    /// A fresh run on `task` with seed `seed`.
    #[must_use]
    pub fn new(config: TrpoConfig, task: Arc<dyn Task>, seed: u64) -> Self {
        let device = Device::flex().autodiff();
        let (od, ad) = (task.obs_dim(), task.act_dim());
        let mut init = rng(seed, INIT, 0);
        let policy = policy_config(&config, od, ad).init(&mut init, &device);
        let value_init = Init::Orthogonal { output_gain: 1.0 };
        let value = Mlp::new(od, &config.hidden, 1, Activation::Tanh, value_init, &mut init, &device);
        let env = VecEnv::new(task.clone(), config.run.worlds, seed, config.run.action_space);
        Self {
            config,
            task,
            seed,
            device,
            policy,
            value,
            value_optim: AdamConfig::new().with_epsilon(1e-8).init(),
            env,
            normalizer: None,
            progress: Progress::default(),
        }
    }

    /// One iteration: a rollout, the trust-region policy step, the value fit, and the
    /// evaluation when due.
    ///
    /// # Errors
    /// Simulation or log errors.
    pub fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<TrpoRecord>> {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let t_iteration = Instant::now();
        let k = self.progress.iteration + 1;
        let c = self.config.clone();
        let t_sim = Instant::now();
        let (rollout, episodes) = self.rollout(k)?;
        self.progress.timers.sim_s += t_sim.elapsed().as_secs_f64();

        let t_learn = Instant::now();
        let od = self.task.obs_dim();
        let normalizer =
            self.normalizer.get_or_insert_with(|| fit_normalizer(self.task.as_ref(), &rollout.obs)).clone();
        let obs = normalized(&normalizer, &rollout.obs);
        let (advantages, returns, explained_variance) = self.advantages(&rollout, &obs, &normalizer);
        let step = self.policy_update(&obs, &rollout.actions, &advantages);
        let value_loss = self.value_update(k, &obs, &returns);
        self.progress.timers.learn_s += t_learn.elapsed().as_secs_f64();

        let last = c.run.budget.is_final(k, c.run.iterations, &self.progress, t_iteration.elapsed().as_secs_f64());
        let eval = if k.is_multiple_of(c.run.eval_every) || last {
            let t_eval = Instant::now();
            let episodes = self.evaluate(log)?;
            Some(self.progress.evaluated(&episodes, self.task.substeps(), t_eval.elapsed().as_secs_f64()))
        } else {
            None
        };
        self.progress.iteration = k;
        let (_, log_std) = self.policy.valid().forward(matrix(obs[..od].to_vec(), 1, &self.device.clone().inner()));
        let std = values(log_std.exp().mean())[0];
        let columns = TrpoColumns {
            improvement: step.improvement,
            value_loss,
            kl: step.kl,
            accepted: if step.accepted { 1.0 } else { 0.0 },
            backtracks: step.backtracks,
            std: f64::from(std),
            explained_variance,
        };
        Ok(Some(TrpoRecord::new(&self.progress, columns, &episodes, eval)))
    }

    /// `n_steps` transitions over the worlds, acting with samples of the current policy.
    fn rollout(&mut self, k: usize) -> Result<(Rollout, Vec<guro_sim::EpisodeMetrics>)> {
        let (n, ad) = (self.config.run.worlds, self.task.act_dim());
        let steps = self.config.n_steps / n;
        let policy = self.policy.valid();
        let plain = self.device.clone().inner();
        let identity = ObsNormalizer::identity(self.task.obs_dim());
        let normalizer = self.normalizer.clone().unwrap_or(identity);
        let mut r = Rollout {
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: Vec::new(),
            done: Vec::new(),
            next_obs: Vec::new(),
        };
        let mut episodes = Vec::new();
        for t in 0..steps {
            let obs = self.env.observations();
            let (mean, log_std) = policy.forward(matrix(normalized(&normalizer, &obs), n, &plain));
            let mut noise = rng(self.seed, ACT, (k * steps + t) as u64);
            let eps: Vec<f32> = (0..n * ad).map(|_| StandardNormal.sample(&mut noise)).collect();
            let actions = values(mean + log_std.exp() * matrix(eps, n, &plain));
            let out = self.env.step(&actions)?;
            r.obs.extend(obs);
            r.actions.extend(actions);
            r.rewards.extend(out.learning_rewards(self.config.gamma, self.config.run.absorbing_falls));
            r.terminated.extend(out.terminated);
            r.done.extend(out.done);
            r.next_obs.extend(out.next_obs);
            episodes.extend(self.env.take_finished());
        }
        self.progress.env_steps += (steps * n) as u64;
        self.progress.sim_steps_total += (steps * n * self.task.substeps()) as u64;
        Ok((r, episodes))
    }

    /// GAE(γ, λ) advantages and returns Â + V; a truncated episode bootstraps from V of its
    /// last observation, a terminated one from 0 (its reward carries the value after a fall,
    /// see [`super::env::fall_value`]). Also the explained variance of the returns.
    fn advantages(&self, r: &Rollout, obs: &[f32], normalizer: &ObsNormalizer) -> (Vec<f32>, Vec<f32>, f64) {
        let c = &self.config;
        let n = c.run.worlds;
        let rows = r.rewards.len();
        let plain = self.device.clone().inner();
        let value = self.value.valid();
        let v = |o: Vec<f32>| values(value.forward(matrix(o, rows, &plain)));
        let v_now = v(obs.to_vec());
        let v_next = v(normalized(normalizer, &r.next_obs));
        let (gamma, lambda) = (c.gamma as f32, c.gae_lambda as f32);
        let mut adv = vec![0f32; rows];
        let mut next_adv = vec![0f32; n];
        for row in (0..rows).rev() {
            let i = row % n;
            let bootstrap = if r.terminated[row] { 0.0 } else { v_next[row] };
            let delta = r.rewards[row] + gamma * bootstrap - v_now[row];
            let carry = if r.done[row] { 0.0 } else { next_adv[i] };
            adv[row] = delta + gamma * lambda * carry;
            next_adv[i] = adv[row];
        }
        let returns: Vec<f32> = adv.iter().zip(&v_now).map(|(a, v)| a + v).collect();
        let var = |x: &[f32]| {
            let m = x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len().max(1) as f64;
            x.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / x.len().max(1) as f64
        };
        let residual: Vec<f32> = returns.iter().zip(&v_now).map(|(r, v)| r - v).collect();
        let var_returns = var(&returns);
        let explained = if var_returns == 0.0 { f64::NAN } else { 1.0 - var(&residual) / var_returns };
        (adv, returns, explained)
    }

    /// The trust-region step on the surrogate L(φ) = mean[Â π_φ(a|s) / π_φk(a|s)].
    fn policy_update(&mut self, obs: &[f32], actions: &[f32], advantages: &[f32]) -> PolicyStep {
        let c = &self.config;
        let rows = advantages.len();
        let plain = self.device.clone().inner();
        let layout = Layout::of(&self.policy);
        // normalised advantages (SB3: std with Bessel's correction, + 1e-8)
        let m = advantages.iter().map(|&a| f64::from(a)).sum::<f64>() / rows as f64;
        let var = advantages.iter().map(|&a| (f64::from(a) - m).powi(2)).sum::<f64>() / (rows.max(2) - 1) as f64;
        let adv: Vec<f32> = advantages.iter().map(|&a| ((f64::from(a) - m) / (var.sqrt() + 1e-8)) as f32).collect();
        let adv = vector(adv, &plain);
        let obs_plain = matrix(obs.to_vec(), rows, &plain);
        let act = matrix(actions.to_vec(), rows, &plain);
        let old = self.policy.valid();
        let (old_mean, old_log_std) = old.forward(obs_plain.clone());
        let old_logp = gaussian_log_prob(act.clone(), old_mean.clone(), old_log_std.clone());
        let surrogate = |p: &GaussianMlp, o: Tensor<2>| {
            let (mean, log_std) = p.forward(o);
            let ratio = (gaussian_log_prob(act.clone(), mean, log_std) - old_logp.clone()).exp();
            (adv.clone() * ratio).mean()
        };

        // g = ∇L at φk
        let objective = surrogate(&self.policy, obs_plain.clone());
        let before = f64::from(values(objective.clone())[0]);
        let g = layout.grads(&self.policy, &GradientsParams::from_grads(objective.backward(), &self.policy));

        // x = (F + c I)⁻¹ g, and the largest step β x inside the trust region
        let fvp = |v: &[f32]| {
            let mut f = fisher_vector_product(&self.policy, &layout, &obs_plain, v, &self.device);
            f.iter_mut().zip(v).for_each(|(f, v)| *f += c.cg_damping as f32 * v);
            f
        };
        let x = conjugate_gradient(fvp, &g, c.cg_steps);
        let xfx = dot(&x, &fvp(&x));
        let beta = if xfx > 0.0 { (2.0 * c.target_kl / xfx).sqrt() } else { 0.0 };

        // Backtracking line search: accept the first step inside the region that improves L.
        let mut coeff = 1.0;
        for j in 0..c.line_search_steps {
            let candidate = layout.add(old.clone(), &x, coeff * beta, &plain);
            let after = f64::from(values(surrogate(&candidate, obs_plain.clone()))[0]);
            let (mean, log_std) = candidate.forward(obs_plain.clone());
            let kl = f64::from(values(gaussian_kl(old_mean.clone(), old_log_std.clone(), mean, log_std).mean())[0]);
            if kl <= c.target_kl && after > before {
                self.policy = layout.add(self.policy.clone(), &x, coeff * beta, &self.device);
                return PolicyStep { accepted: true, kl, improvement: after - before, backtracks: j };
            }
            coeff *= c.line_search_shrink;
        }
        PolicyStep { accepted: false, kl: 0.0, improvement: 0.0, backtracks: c.line_search_steps }
    }

    /// `value_epochs` epochs of Adam on (V_ψ(s) − R̂)² in shuffled minibatches; the mean loss
    /// of the last epoch.
    fn value_update(&mut self, k: usize, obs: &[f32], returns: &[f32]) -> f64 {
        let c = self.config.clone();
        let (rows, od) = (returns.len(), self.task.obs_dim());
        let mut last = 0.0;
        for epoch in 0..c.value_epochs {
            let mut order: Vec<usize> = (0..rows).collect();
            order.shuffle(&mut rng(self.seed, SHUFFLE, (k * c.value_epochs + epoch) as u64));
            let (mut sum, mut batches) = (0.0, 0);
            for chunk in order.chunks(c.value_batch) {
                let o: Vec<f32> = chunk.iter().flat_map(|&i| obs[i * od..(i + 1) * od].iter().copied()).collect();
                let r: Vec<f32> = chunk.iter().map(|&i| returns[i]).collect();
                let pred = self.value.forward(matrix(o, chunk.len(), &self.device)).squeeze_dim::<1>(1);
                let loss = (pred - vector(r, &self.device)).powi_scalar(2).mean();
                sum += f64::from(values(loss.clone())[0]);
                batches += 1;
                let grads = GradientsParams::from_grads(loss.backward(), &self.value);
                self.value = self.value_optim.step(c.value_lr, self.value.clone(), grads);
            }
            last = sum / f64::from(batches.max(1));
        }
        last
    }

    /// The policy acting alone (μ, clamped) on the run's held-out evaluation seeds.
    ///
    /// # Errors
    /// Log errors.
    pub fn evaluate(&self, log: Option<EvalLog<'_>>) -> Result<Vec<guro_sim::EpisodeMetrics>> {
        let seeds = crate::eval::eval_seeds(self.config.run.eval_episodes);
        let plain = self.device.clone().inner();
        evaluate_policy(&self.policy.valid(), &self.policy_meta(), self.task.as_ref(), &seeds, &plain, log)
    }

    fn policy_meta(&self) -> PolicyMeta {
        PolicyMeta {
            algo: "trpo".into(),
            task: self.task.name().into(),
            iteration: self.progress.iteration,
            config: self.policy.config().clone(),
            normalizer: self.normalizer.clone().unwrap_or_else(|| ObsNormalizer::identity(self.task.obs_dim())),
            action_space: self.config.run.action_space,
            obs_encoding: self.task.obs_encoding().map(String::from),
        }
    }
}

/// What the line search did.
#[derive(Debug, Clone, Copy)]
struct PolicyStep {
    accepted: bool,
    kl: f64,
    improvement: f64,
    backtracks: usize,
}

/// The policy's shape: tanh MLP, orthogonal initialisation (gain 0.01 on the mean), free
/// state-independent log σ, unsquashed actions.
fn policy_config(c: &TrpoConfig, obs_dim: usize, act_dim: usize) -> GaussianMlpConfig {
    GaussianMlpConfig {
        obs_dim,
        act_dim,
        hidden: c.hidden.clone(),
        activation: Activation::Tanh,
        init: Init::Orthogonal { output_gain: 0.01 },
        log_std: LogStd::Free { init: c.log_std_init },
        squash: false,
    }
}

/// F v, the Fisher matrix of `policy` (trainable) on observations `obs` times the flat
/// parameter direction `v`, in the Gauss–Newton form F v = Jᵀ M J v, where J is the Jacobian
/// of the outputs (μ, log σ) with respect to the parameters and M = diag(1/σ², 2) the Fisher of
/// a Gaussian in those outputs, averaged over the batch. F is the Hessian of the mean
/// KL(π_φk ‖ π_φ) at φ = φk. J v is a central difference along v; Jᵀ(·) one backward pass.
#[must_use]
pub fn fisher_vector_product(
    policy: &GaussianMlp,
    layout: &Layout,
    obs: &Tensor<2>,
    v: &[f32],
    device: &Device,
) -> Vec<f32> {
    let norm = dot(v, v).sqrt();
    if norm == 0.0 {
        return vec![0.0; v.len()];
    }
    let plain = device.clone().inner();
    let obs = obs.clone().inner();
    let [rows, _] = obs.dims();
    let reference = policy.valid();
    let outputs = |p: &GaussianMlp, o: Tensor<2>| {
        let (mean, log_std) = p.forward(o);
        Tensor::cat(vec![mean, log_std], 1)
    };
    let h = JVP_STEP / norm;
    let plus = outputs(&layout.add(reference.clone(), v, h, &plain), obs.clone());
    let minus = outputs(&layout.add(reference.clone(), v, -h, &plain), obs.clone());
    let jv = (plus - minus).div_scalar(2.0 * h);
    let (_, log_std) = reference.forward(obs.clone());
    let m = Tensor::cat(vec![log_std.clone().mul_scalar(-2.0).exp(), log_std.ones_like().mul_scalar(2.0)], 1);
    let weight = (m * jv).div_scalar(rows as f64).detach();
    let s = (outputs(policy, obs) * weight).sum();
    layout.grads(policy, &GradientsParams::from_grads(s.backward(), policy))
}

/// Solves A x = b for a symmetric positive-definite A given as `a(v) = A v`, by `steps`
/// conjugate-gradient iterations from x = 0 (stopping early once ‖r‖² < 10⁻¹⁰).
///
/// # Example
/// ```
/// use guro_train::baselines::trpo::conjugate_gradient;
/// let a = |v: &[f32]| vec![4.0 * v[0] + v[1], v[0] + 3.0 * v[1]];
/// let x = conjugate_gradient(a, &[1.0, 2.0], 10);
/// assert!((x[0] - 1.0 / 11.0).abs() < 1e-5 && (x[1] - 7.0 / 11.0).abs() < 1e-5);
/// ```
pub fn conjugate_gradient(mut a: impl FnMut(&[f32]) -> Vec<f32>, b: &[f32], steps: usize) -> Vec<f32> {
    let mut x = vec![0f32; b.len()];
    let mut r = b.to_vec();
    let mut p = b.to_vec();
    let mut rr = dot(&r, &r);
    for _ in 0..steps {
        if rr < 1e-10 {
            break;
        }
        let ap = a(&p);
        let pap = dot(&p, &ap);
        if pap <= 0.0 {
            break;
        }
        let alpha = rr / pap;
        x.iter_mut().zip(&p).for_each(|(x, p)| *x += (alpha * f64::from(*p)) as f32);
        r.iter_mut().zip(&ap).for_each(|(r, ap)| *r -= (alpha * f64::from(*ap)) as f32);
        let next = dot(&r, &r);
        let beta = next / rr;
        p.iter_mut().zip(&r).for_each(|(p, r)| *p = *r + (beta * f64::from(*p)) as f32);
        rr = next;
    }
    x
}

/// TRPO's state besides the networks and the optimiser (`trainer.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrpoFile {
    task: String,
    seed: u64,
    progress: Progress,
    normalizer: Option<ObsNormalizer>,
    env: VecEnvState,
}

const POLICY: &str = "policy.ckpt";

impl crate::Algorithm for Trpo {
    type Record = TrpoRecord;

    fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<TrpoRecord>> {
        Trpo::iteration(self, stop, log)
    }

    fn progress(&self) -> &Progress {
        &self.progress
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    fn save(&self, dir: &Path) -> Result<PathBuf> {
        let policy = dir.join(POLICY);
        save_policy(&policy, &self.policy, &self.policy_meta())?;
        super::save_module(&dir.join("value.mpk"), &self.value)?;
        super::save_optimizer(&dir.join("value_optim.mpk"), &self.value_optim)?;
        let file = TrpoFile {
            task: self.task.name().into(),
            seed: self.seed,
            progress: self.progress,
            normalizer: self.normalizer.clone(),
            env: self.env.state(),
        };
        super::save_json(&dir.join("trainer.json"), &file)?;
        Ok(policy)
    }

    fn restore(&mut self, dir: &Path) -> Result<()> {
        let file: TrpoFile = super::load_json(&dir.join("trainer.json"))?;
        if file.task != self.task.name() {
            bail!("'{}' belongs to task '{}', not '{}'", dir.display(), file.task, self.task.name());
        }
        let (policy, meta) = super::policy::load_policy(&dir.join(POLICY), &self.device)?;
        if meta.config != *self.policy.config() {
            bail!("'{}' was trained with another network configuration", dir.join(POLICY).display());
        }
        self.policy = policy;
        self.value = super::load_module(&dir.join("value.mpk"), self.value.clone())?;
        self.value_optim =
            super::load_optimizer(&dir.join("value_optim.mpk"), AdamConfig::new().with_epsilon(1e-8).init())?;
        self.env.restore(&file.env)?;
        self.normalizer = file.normalizer;
        self.progress = file.progress;
        self.seed = file.seed;
        Ok(())
    }
}

impl super::AlgorithmColumns for TrpoColumns {
    const LOSS_COLUMN: &'static str = "losses/value_loss";

    fn loss(&self) -> f64 {
        self.value_loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny policy on 6 random observations.
    fn tiny() -> (GaussianMlp, Tensor<2>, Device) {
        let device = Device::flex().autodiff();
        let mut config = policy_config(&TrpoConfig { hidden: vec![5], ..TrpoConfig::default() }, 3, 2);
        config.init = Init::Orthogonal { output_gain: 1.0 };
        let policy = config.init(&mut rng(3, INIT, 0), &device);
        let obs: Vec<f32> = (0..18).map(|i| ((i * 7 % 11) as f32 - 5.0) / 4.0).collect();
        (policy, matrix(obs, 6, &device), device)
    }

    /// ∇_φ mean KL(π_ref ‖ π_φ) as a flat vector.
    fn kl_grad(policy: &GaussianMlp, reference: &GaussianMlp, layout: &Layout, obs: &Tensor<2>) -> Vec<f32> {
        let (m0, s0) = reference.forward(obs.clone().inner());
        let (m, s) = policy.forward(obs.clone());
        let kl = gaussian_kl(m0, s0, m, s).mean();
        layout.grads(policy, &GradientsParams::from_grads(kl.backward(), policy))
    }

    #[test]
    fn the_fisher_vector_product_matches_a_finite_difference_hessian_of_the_kl() {
        let (policy, obs, device) = tiny();
        let layout = Layout::of(&policy);
        let reference = policy.valid();
        let v: Vec<f32> = (0..layout.len()).map(|i| ((i * 13 % 17) as f32 - 8.0) / 8.0).collect();
        let fv = fisher_vector_product(&policy, &layout, &obs, &v, &device);
        // H v ≈ (∇KL(φ + h v) − ∇KL(φ − h v)) / 2h, the reference fixed at φ
        let h = 1e-2 / dot(&v, &v).sqrt();
        let plus = kl_grad(&layout.add(policy.clone(), &v, h, &device), &reference, &layout, &obs);
        let minus = kl_grad(&layout.add(policy.clone(), &v, -h, &device), &reference, &layout, &obs);
        let hv: Vec<f32> = plus.iter().zip(&minus).map(|(p, m)| (p - m) / (2.0 * h as f32)).collect();
        let diff: Vec<f32> = fv.iter().zip(&hv).map(|(a, b)| a - b).collect();
        let rel = dot(&diff, &diff).sqrt() / dot(&hv, &hv).sqrt();
        assert!(rel < 0.02, "‖Fv − Hv‖ / ‖Hv‖ = {rel}");
        // and F is positive semi-definite along v
        assert!(dot(&v, &fv) > 0.0);
    }

    #[test]
    fn conjugate_gradient_inverts_the_damped_fisher() {
        let (policy, obs, device) = tiny();
        let layout = Layout::of(&policy);
        let b: Vec<f32> = (0..layout.len()).map(|i| ((i * 5 % 7) as f32 - 3.0) / 3.0).collect();
        let a = |v: &[f32]| {
            let mut f = fisher_vector_product(&policy, &layout, &obs, v, &device);
            f.iter_mut().zip(v).for_each(|(f, v)| *f += 0.1 * v);
            f
        };
        let x = conjugate_gradient(a, &b, 200);
        let ax = a(&x);
        let r: Vec<f32> = ax.iter().zip(&b).map(|(a, b)| a - b).collect();
        assert!(dot(&r, &r).sqrt() / dot(&b, &b).sqrt() < 1e-2);
    }
}
