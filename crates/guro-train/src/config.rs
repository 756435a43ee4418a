//! The configuration of `guro train`: serde structs whose defaults are the paper's values
//! (Section V, "Implementation Settings") where the paper gives one, and documented choices
//! where it does not. A TOML file overrides any field (see [`crate::overlay`](fn@crate::overlay)); the
//! resolved configuration is written to every run folder as `config.toml`.

use crate::ActionSpace;
use crate::checkpoint::Choice;
use guro_dt::DecisionTransformerConfig;
use guro_mpc::MppiConfig;
use guro_optim::{EntropyDual, MetricConfig, OptimizerKind, TrustRegionConfig};
use serde::{Deserialize, Serialize};

/// Everything `guro train` runs with, except the task, the seed and the output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Iterations k of Algorithm 1.
    pub iterations: usize,
    /// Stop earlier, once this many environment steps or this much wall time is spent
    /// (`[budget]`; 0 is no limit, the default).
    pub budget: crate::Budget,
    /// MPPI episodes rolled out per iteration (Algorithm 1, line 5).
    pub episodes_per_iteration: usize,
    /// Length of each rollout and evaluation episode (simulated s; episodes also end on a fall).
    pub episode_seconds: f64,
    /// Optimiser updates per iteration (Algorithm 1 shows one; more than one balances learning
    /// against the cost of MPPI rollouts on a CPU).
    pub updates_per_iteration: usize,
    /// Windows per batch m (paper: 64).
    pub batch: usize,
    /// Discount γ of the returns-to-go (paper: 0.99).
    pub gamma: f64,
    /// The update rule: `riemannian` (the paper), `adam` or `sgd` (ablations).
    pub optimizer: OptimizerKind,
    /// Evaluate the DT acting alone every this many iterations (and after the last).
    pub eval_every: usize,
    /// Held-out evaluation episodes per evaluation.
    pub eval_episodes: usize,
    /// The evaluation return-to-go target is this multiple of the best discounted return of
    /// the real MPPI episodes in the buffer (1 = "do as well as the planner did").
    pub eval_target_scale: f64,
    /// Which evaluated policy `checkpoints/best.ckpt` keeps: `best`, the evaluation with the
    /// best mean reward per step, or `last`, the latest (the policy of the last iteration).
    pub choose: Choice,
    /// Write a resumable checkpoint every this many iterations (and after the last one, and
    /// on Ctrl-C).
    pub checkpoint_every: usize,
    /// Checkpoint folders kept (the newest), besides `best.ckpt`.
    pub keep_checkpoints: usize,
    /// Evaluation episodes of each evaluation written to the run's MCAP log.
    pub log_eval_episodes: usize,
    /// What this implementation adds to the paper's Algorithm 1, each off by default.
    pub extensions: Extensions,
    /// The replay buffer.
    pub buffer: BufferConfig,
    /// The Decision Transformer (state and action sizes come from the task).
    pub dt: DtConfig,
    /// The optimiser.
    pub optim: OptimConfig,
    /// The behaviour policy.
    pub mppi: MppiConfig,
}

/// `configs/default.toml`, built in: the configuration `guro train` runs without `--config`
/// (see [`TrainConfig::recommended`]).
pub const RECOMMENDED_TOML: &str = include_str!("../../../configs/default.toml");

impl TrainConfig {
    /// The configuration this project recommends for `task`, and what `guro train --task TASK`
    /// runs without `--config`: [`RECOMMENDED_TOML`] (`configs/default.toml`) over the paper's
    /// values ([`TrainConfig::default`], written out in `configs/paper.toml`), its
    /// `[tasks.TASK]` table included. The README lists where it departs from the paper and why.
    ///
    /// # Errors
    /// Only if the built-in file does not parse, which a unit test rules out for every task.
    ///
    /// # Example
    /// ```
    /// use guro_train::{ActionSpace, TrainConfig};
    /// let stairs = TrainConfig::recommended("stairs").unwrap();
    /// assert_eq!(stairs.extensions.action_space, ActionSpace::Residual);
    /// assert!(stairs.buffer.store_predictions); // the paper's buffer
    /// let incline = TrainConfig::recommended("incline").unwrap();
    /// assert!(!incline.buffer.store_predictions); // only the executed episodes on the incline, flat and uneven
    /// assert_eq!(TrainConfig::default().extensions.action_space, ActionSpace::Full); // the paper's
    /// ```
    pub fn recommended(task: &str) -> Result<Self, guro_log::ContextError> {
        crate::overlay::overlay_for_task(&Self::default(), RECOMMENDED_TOML, "configs/default.toml (built in)", task)
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            iterations: 140,
            budget: crate::Budget::default(),
            episodes_per_iteration: 1,
            episode_seconds: 10.0,
            updates_per_iteration: 10,
            batch: 64,
            gamma: 0.99,
            optimizer: OptimizerKind::Riemannian,
            eval_every: 10,
            eval_episodes: 5,
            eval_target_scale: 1.0,
            choose: Choice::Best,
            checkpoint_every: 5,
            keep_checkpoints: 3,
            log_eval_episodes: 1,
            extensions: Extensions::default(),
            buffer: BufferConfig::default(),
            dt: DtConfig::default(),
            optim: OptimConfig::default(),
            mppi: MppiConfig::default(),
        }
    }
}

/// Options beyond the paper's Algorithm 1, in one place; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Extensions {
    /// What the DT outputs: `full` actions (default; the paper) or a `residual` over the task's
    /// feedforward stepping pattern, as MPPI plans (see [`ActionSpace`]).
    pub action_space: ActionSpace,
    /// DAgger-style rollouts (0 = Algorithm 1 as written): the probability that, at a control
    /// step of a rollout, the DT's own action is executed instead of MPPI's. MPPI still plans
    /// at every state, and the buffer always stores MPPI's actions and predictions as the
    /// labels, so the DT is taught on the states its own actions lead to.
    pub dagger: f64,
    /// First iteration whose rollouts use `dagger` (the DT needs some training first).
    pub dagger_start: usize,
    /// Stochastic weight averaging over evaluations (1 = off, the paper): the policy that is
    /// evaluated, saved (`average.ckpt`) and kept as `best.ckpt` is the parameter-wise mean of
    /// θ and the DT's weights at the last `weight_average − 1` evaluations before it
    /// ([`guro_optim::params::mean_weights`]). Training, and the DT acting in DAgger rollouts,
    /// use θ itself, so a run's updates are the same for any value.
    pub weight_average: usize,
}

impl Default for Extensions {
    fn default() -> Self {
        Self { action_space: ActionSpace::Full, dagger: 0.0, dagger_start: 5, weight_average: 1 }
    }
}

/// What goes into the replay buffer 𝒟 (Algorithm 1, line 6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BufferConfig {
    /// Capacity in steps (all trajectories together); the oldest trajectories go first (FIFO).
    pub capacity_steps: usize,
    /// Store the real executed episodes.
    pub store_episodes: bool,
    /// Store MPPI's predicted trajectories (the T planned actions, predicted observations and
    /// predicted rewards −ℓ).
    pub store_predictions: bool,
    /// Store the prediction of every n-th control step (1 = every one, as in the paper).
    pub prediction_every: usize,
}

impl Default for BufferConfig {
    fn default() -> Self {
        Self { capacity_steps: 200_000, store_episodes: true, store_predictions: true, prediction_every: 1 }
    }
}

/// The Decision Transformer's size (DESIGN §8 / the paper: 3 blocks, d 128, FF 512, K 20).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DtConfig {
    /// Context K.
    pub context: usize,
    /// Hidden size.
    pub d_model: usize,
    /// GPT blocks.
    pub n_layer: usize,
    /// Attention heads.
    pub n_head: usize,
    /// Feed-forward width.
    pub d_ff: usize,
    /// Dropout.
    pub dropout: f64,
    /// Timestep embedding size (≥ episode steps + MPPI horizon).
    pub max_timestep: usize,
    /// Returns-to-go are divided by this before embedding.
    pub return_scale: f64,
    /// Past actions are model inputs (Chen et al. 2021; default true); `false` conditions on
    /// returns-to-go and states only (see `DecisionTransformerConfig::condition_on_actions`).
    pub condition_on_actions: bool,
}

impl Default for DtConfig {
    fn default() -> Self {
        let d = DecisionTransformerConfig::new(1, 1);
        Self {
            context: d.context,
            d_model: d.d_model,
            n_layer: d.n_layer,
            n_head: d.n_head,
            d_ff: d.d_ff,
            dropout: d.dropout,
            max_timestep: d.max_timestep,
            return_scale: d.return_scale,
            condition_on_actions: d.condition_on_actions,
        }
    }
}

impl DtConfig {
    /// The burn config for a task with these observation and action sizes.
    #[must_use]
    pub fn model(&self, state_dim: usize, act_dim: usize) -> DecisionTransformerConfig {
        DecisionTransformerConfig::new(state_dim, act_dim)
            .with_context(self.context)
            .with_d_model(self.d_model)
            .with_n_layer(self.n_layer)
            .with_n_head(self.n_head)
            .with_d_ff(self.d_ff)
            .with_dropout(self.dropout)
            .with_max_timestep(self.max_timestep)
            .with_return_scale(self.return_scale)
            .with_condition_on_actions(self.condition_on_actions)
    }

    /// Checks every value, naming the first bad key (`dt.…`).
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use guro_sim::check;
        let pos = |k: &str, v: f64| named(k, v, check::positive(v));
        let count = |k: &str, v: usize| named(k, v, check::count(v));
        let d = self;
        count("dt.context", d.context)?;
        count("dt.d_model", d.d_model)?;
        count("dt.n_layer", d.n_layer)?;
        count("dt.n_head", d.n_head)?;
        if !d.d_model.is_multiple_of(d.n_head) {
            return Err(ConfigError {
                key: "dt.n_head".into(),
                value: d.n_head.to_string(),
                expected: "a divisor of dt.d_model",
            });
        }
        count("dt.d_ff", d.d_ff)?;
        if !(d.dropout.is_finite() && (0.0..1.0).contains(&d.dropout)) {
            return Err(ConfigError {
                key: "dt.dropout".into(),
                value: d.dropout.to_string(),
                expected: "a number in [0, 1)",
            });
        }
        count("dt.max_timestep", d.max_timestep)?;
        pos("dt.return_scale", d.return_scale)?;
        Ok(())
    }
}

/// The optimiser, as guro-optim's own settings: the entropy dual (δ_H 0.2, η_β 1e-3, β₀ =
/// ln 0.1), the metric (λ 0.99, ε 1e-4), the trust region (δ_KL 0.01, c 0.8, η_θ 1e-4, the
/// TRPO-style initial step) and the learning rate of the Adam/SGD ablations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimConfig {
    /// The entropy dual's start: δ_H (`target_entropy`, on the total entropy), η_β (`lr`),
    /// β₀ = log α₀ (`beta`; default ln 0.1: α₀ = 0.1, Online-DT's initial temperature) and the
    /// bound α ≤ `max_alpha` (0.5; not in the paper: at α ≥ 1 the entropy term outweighs the
    /// NLL's pull on the log-stds and σ grows without bound, see [`EntropyDual`]).
    pub dual: EntropyDual,
    /// The diagonal metric (forgetting factor λ, paper sweep 0.9–0.999; ε).
    pub metric: MetricConfig,
    /// The KL trust region and its line search (η_θ is `initial_step`, paper sweep 1e-5–1e-3).
    pub trust: TrustRegionConfig,
    /// Learning rate of the Adam and SGD ablations (Online-DT: 1e-4).
    pub lr: f64,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            dual: EntropyDual::new(0.2, 1e-3, 0.1f64.ln()),
            metric: MetricConfig::default(),
            trust: TrustRegionConfig::default(),
            lr: 1e-4,
        }
    }
}

/// An out-of-range or non-finite configuration value, named by its key path.
#[derive(Debug, thiserror::Error)]
#[error("invalid configuration value '{key}' = {value}: expected {expected}")]
pub struct ConfigError {
    /// Key path, e.g. `optim.max_kl`.
    pub key: String,
    /// The value found.
    pub value: String,
    /// What was expected.
    pub expected: &'static str,
}

/// The result of a `guro_sim::check` on the value `v` of `key`, as a [`ConfigError`] naming
/// both (every configuration's validation goes through here).
pub(crate) fn named<V: ToString>(key: &str, v: V, r: Result<(), guro_sim::check::Expected>) -> Result<(), ConfigError> {
    r.map_err(|expected| ConfigError { key: key.into(), value: v.to_string(), expected })
}

impl TrainConfig {
    /// Checks every value; the error names the key path.
    ///
    /// # Errors
    /// [`ConfigError`] for the first bad value.
    ///
    /// # Example
    /// ```
    /// let mut c = guro_train::TrainConfig::default();
    /// assert!(c.validate().is_ok());
    /// c.optim.trust.max_kl = f64::NAN;
    /// assert!(c.validate().unwrap_err().to_string().contains("optim.trust.max_kl"));
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        use guro_sim::check;
        let pos = |k: &str, v: f64| named(k, v, check::positive(v));
        let unit = |k: &str, v: f64| named(k, v, check::open_unit(v));
        let finite = |k: &str, v: f64| named(k, v, check::finite(v));
        let count = |k: &str, v: usize| named(k, v, check::count(v));
        count("iterations", self.iterations)?;
        self.budget.validate("budget")?;
        count("episodes_per_iteration", self.episodes_per_iteration)?;
        pos("episode_seconds", self.episode_seconds)?;
        count("updates_per_iteration", self.updates_per_iteration)?;
        count("batch", self.batch)?;
        pos("gamma", self.gamma)?;
        named("gamma", self.gamma, check::within(self.gamma, 0.0, 1.0, "a number in (0, 1]"))?;
        count("eval_every", self.eval_every)?;
        count("eval_episodes", self.eval_episodes)?;
        pos("eval_target_scale", self.eval_target_scale)?;
        count("checkpoint_every", self.checkpoint_every)?;
        count("keep_checkpoints", self.keep_checkpoints)?;
        let x = &self.extensions;
        named("extensions.dagger", x.dagger, check::within(x.dagger, 0.0, 1.0, "a probability in [0, 1]"))?;
        count("extensions.dagger_start", x.dagger_start)?;
        count("extensions.weight_average", x.weight_average)?;
        count("buffer.capacity_steps", self.buffer.capacity_steps)?;
        count("buffer.prediction_every", self.buffer.prediction_every)?;
        if !self.buffer.store_episodes && !self.buffer.store_predictions {
            return Err(ConfigError {
                key: "buffer.store_episodes".into(),
                value: "false".into(),
                expected: "store_episodes or store_predictions to be true",
            });
        }
        self.dt.validate()?;
        let o = &self.optim;
        finite("optim.dual.target_entropy", o.dual.target_entropy)?;
        pos("optim.dual.lr", o.dual.lr)?;
        finite("optim.dual.beta", o.dual.beta)?;
        unit("optim.dual.max_alpha", o.dual.max_alpha)?;
        let at_most_cap = "beta_0 <= ln(optim.dual.max_alpha): alpha_0 = e^beta_0 at most max_alpha";
        named(
            "optim.dual.beta",
            o.dual.beta,
            check::within(o.dual.beta, f64::NEG_INFINITY, o.dual.max_alpha.ln(), at_most_cap),
        )?;
        unit("optim.metric.forgetting", o.metric.forgetting)?;
        pos("optim.metric.epsilon", o.metric.epsilon)?;
        pos("optim.trust.max_kl", o.trust.max_kl)?;
        unit("optim.trust.contraction", o.trust.contraction)?;
        pos("optim.trust.initial_step", o.trust.initial_step)?;
        count("optim.trust.max_backtracks", o.trust.max_backtracks)?;
        pos("optim.lr", o.lr)?;
        self.mppi.validate().map_err(|e| match e {
            guro_mpc::MpcError::InvalidConfig { ref field, .. } => {
                ConfigError { key: format!("mppi.{field}"), value: e.to_string(), expected: "a valid MPPI setting" }
            }
            other => ConfigError { key: "mppi".into(), value: other.to_string(), expected: "valid MPPI settings" },
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../configs/paper.toml");
    const SMOKE: &str = include_str!("../../../configs/smoke.toml");

    #[test]
    fn shipped_paper_toml_is_exactly_the_defaults() {
        let c: TrainConfig = crate::overlay::overlay(&TrainConfig::default(), PAPER, "configs/paper.toml").unwrap();
        assert_eq!(c, TrainConfig::default());
    }

    #[test]
    fn the_recommended_config_is_valid_for_every_task_and_differs_only_where_it_says() {
        for task in guro_sim::TASK_NAMES {
            let c = TrainConfig::recommended(task).unwrap();
            c.validate().unwrap_or_else(|e| panic!("{task}: {e}"));
            assert_eq!((c.extensions.action_space, c.optim.trust.max_kl), (ActionSpace::Residual, 0.05), "{task}");
            let recipe = matches!(task, "incline" | "flat" | "uneven");
            assert_eq!(c.buffer.store_predictions, !recipe, "{task}");
            assert_eq!(c.extensions.dagger > 0.0, recipe, "{task}");
            assert_eq!(c.extensions.weight_average, if recipe { 5 } else { 1 }, "{task}");
            assert_eq!(c.optimizer == OptimizerKind::Adam, recipe, "{task}");
            assert_eq!(c.iterations, if task == "incline" { 24 } else { 12 }, "{task}");
            let last = task == "uneven";
            assert_eq!(c.choose, if last { Choice::Last } else { Choice::Best }, "{task}");
            let dagger = match task {
                "uneven" => 0.75,
                _ if recipe => 0.5,
                _ => 0.0,
            };
            assert_eq!(c.extensions.dagger, dagger, "{task}");
        }
    }

    #[test]
    fn smoke_toml_is_valid_and_small() {
        let c: TrainConfig = crate::overlay::overlay(&TrainConfig::default(), SMOKE, "configs/smoke.toml").unwrap();
        c.validate().unwrap();
        assert!(c.iterations >= 2 && c.episode_seconds <= 1.0);
    }

    #[test]
    fn every_shipped_config_is_valid() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let mut seen = 0;
        let entries = std::fs::read_dir(&dir)
            .unwrap()
            .chain(std::fs::read_dir(dir.join("experiments")).unwrap())
            .chain(std::fs::read_dir(dir.join("baselines")).unwrap());
        for entry in entries {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                // configs/{,smoke-}{sac,trpo,odt}.toml and configs/baselines/*: a baseline's (named
                // in the file name); the others GuRO's (configs/experiments/quick-trpo.toml is
                // GuRO's, with a TRPO-style line-search start)
                let name = path.file_stem().unwrap().to_string_lossy().to_string();
                let folder = path.parent().unwrap().file_name().unwrap().to_string_lossy().to_string();
                fn valid<C: crate::LearnerConfig>(path: &std::path::Path) {
                    for task in guro_sim::TASK_NAMES {
                        let c = crate::overlay::overlay_file_for_task(&C::default(), path, task)
                            .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                        c.check().unwrap_or_else(|e| panic!("{} ({task}): {e}", path.display()));
                    }
                }
                let learner = match folder.as_str() {
                    "configs" | "baselines" => ["sac", "trpo", "odt"].into_iter().find(|a| name.contains(a)),
                    _ => None,
                };
                match learner {
                    Some("sac") => valid::<crate::baselines::sac::SacConfig>(&path),
                    Some("trpo") => valid::<crate::baselines::trpo::TrpoConfig>(&path),
                    Some(_) => valid::<crate::baselines::odt::OdtConfig>(&path),
                    None => valid::<TrainConfig>(&path),
                }
                seen += 1;
            }
        }
        assert!(seen >= 14, "only {seen} configs in {}", dir.display());
    }

    #[test]
    fn shipped_baseline_tomls_are_exactly_their_defaults() {
        use crate::baselines::{sac::SacConfig, trpo::TrpoConfig};
        let sac = include_str!("../../../configs/sac.toml");
        let c: SacConfig = crate::overlay::overlay(&SacConfig::default(), sac, "configs/sac.toml").unwrap();
        assert_eq!(c, SacConfig::default());
        let trpo = include_str!("../../../configs/trpo.toml");
        let c: TrpoConfig = crate::overlay::overlay(&TrpoConfig::default(), trpo, "configs/trpo.toml").unwrap();
        assert_eq!(c, TrpoConfig::default());
    }

    #[test]
    fn defaults_are_the_papers_values() {
        let c = TrainConfig::default();
        assert_eq!((c.batch, c.gamma, c.mppi.horizon), (64, 0.99, 25));
        let o = c.optim;
        assert_eq!(
            (o.dual.target_entropy, o.trust.max_kl, o.trust.contraction, o.metric.epsilon),
            (0.2, 0.01, 0.8, 1e-4)
        );
        assert!((1e-5..=1e-3).contains(&o.trust.initial_step) && (0.9..=0.999).contains(&o.metric.forgetting));
        assert_eq!(c.mppi.process_noise, 0.01);
        c.validate().unwrap();
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut c = TrainConfig::default();
        c.dt.n_head = 3;
        assert!(c.validate().unwrap_err().to_string().contains("dt.n_head"));
        let c = TrainConfig { gamma: 1.5, ..TrainConfig::default() };
        assert!(c.validate().unwrap_err().to_string().contains("gamma"));
        let mut c = TrainConfig::default();
        c.mppi.noise_std = -1.0;
        assert!(c.validate().unwrap_err().to_string().contains("mppi.noise_std"));
    }
}
