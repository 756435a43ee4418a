//! Algorithm 1's update: entropy dual, metric, Euclidean gradient, Riemannian direction and the
//! KL trust-region backtracking line search — one named function per equation.

use burn::module::{Module, ParamId};
use burn::optim::{AdamConfig, GradientsParams, SgdConfig};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::params::{ParamTensors, add_scaled, flat_grads};
use crate::{DiagonalMetric, EntropyDual, MetricConfig, MetricStats};

/// What the optimiser needs to know about a policy and a batch, and nothing else: a caller
/// (e.g. the Decision Transformer trainer) implements it for its model and mini-batch.
pub trait PolicyObjective<M: Module> {
    /// Mean entropy of π_θ over the batch's action tokens (no graph needed).
    fn mean_entropy(&self, model: &M) -> f64;
    /// mean −log π_θ(â | τ) at actions â sampled from the current policy once per iteration
    /// (inputs stay the dataset tokens), with its graph — the objective of ĝ (Eq. `gradient`).
    fn sampled_nll(&self, model: &M) -> Tensor<1>;
    /// L(θ) = mean[−log π_θ(a | τ) + α(δ_H − H(π_θ(·|τ)))] over the batch tokens, with its graph
    /// (Eq. `nll_regularized`).
    fn loss(&self, model: &M, alpha: f64, target_entropy: f64) -> Tensor<1>;
    /// mean KL(π_ref ‖ π_model) over the batch tokens, π_ref being the policy before this
    /// iteration (Eq. `mini_batch_kl`).
    fn kl_from_reference(&self, model: &M) -> f64;
    /// The line search's test of a step: mean KL(π_ref ‖ π_model) (Eq. `mini_batch_kl`) and
    /// the loss L(model) with the given α (Eq. `nll_regularized`), both as the policy acts
    /// (inference mode, no graph), so that the losses of θ and θ' are comparable. By default
    /// [`PolicyObjective::kl_from_reference`] and [`PolicyObjective::loss`]; implementations
    /// whose training forward differs from inference (dropout) override it, and may share one
    /// forward pass between the two.
    fn kl_and_loss(&self, model: &M, alpha: f64, target_entropy: f64) -> (f64, f64) {
        let loss = self.loss(model, alpha, target_entropy).into_scalar::<f32>() as f64;
        (self.kl_from_reference(model), loss)
    }
    /// L(θ) at the policy the batch was made for, the bar [`kl_line_search`] asks a step to
    /// get under, as [`PolicyObjective::kl_and_loss`] computes it. By default from a forward
    /// pass of `model`; an implementation that keeps the reference policy's output may return
    /// the same number without one.
    fn reference_loss(&self, model: &M, alpha: f64, target_entropy: f64) -> f64 {
        self.kl_and_loss(model, alpha, target_entropy).1
    }
    /// Number of unpadded action tokens mT.
    fn tokens(&self) -> usize;
    /// The mean entropy, then α = `alpha_of(entropy)` (the dual update), then the loss with that
    /// α — by default [`PolicyObjective::mean_entropy`] followed by [`PolicyObjective::loss`];
    /// implementations may share one forward pass between the two.
    fn entropy_and_loss(
        &self,
        model: &M,
        alpha_of: &mut dyn FnMut(f64) -> f64,
        target_entropy: f64,
    ) -> (f64, f64, Tensor<1>) {
        let entropy = self.mean_entropy(model);
        let alpha = alpha_of(entropy);
        (entropy, alpha, self.loss(model, alpha, target_entropy))
    }
}

/// Trust-region settings: the paper's values, plus the TRPO-style initial step (on by default;
/// `guro bench optim` compares the two). The paper's exact rule is
/// `TrustRegionConfig { trpo_initial_step: false, ..Default::default() }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrustRegionConfig {
    /// δ_KL (paper: 0.01).
    pub max_kl: f64,
    /// Contraction factor c (paper: 0.8).
    pub contraction: f64,
    /// η_θ, re-initialised every iteration (paper sweeps 1e-5–1e-3; default 1e-4).
    pub initial_step: f64,
    /// Most step sizes tried per iteration (default 20).
    pub max_backtracks: usize,
    /// Start the line search from the TRPO step √(2δ_KL / dᵀḠd) instead of η_θ (default on;
    /// off = the paper's rule; η_θ is still used when dᵀḠd is 0).
    pub trpo_initial_step: bool,
    /// With `trpo_initial_step`: start each line search one contraction above the fraction of
    /// the TRPO step accepted the time before, η₀ = √(2δ_KL / dᵀḠd) · min(1, ρ / c), instead of
    /// at the trust-region boundary every time (default on; see [`adaptive_start`]). The steps
    /// tried stay on the same grid of fractions c^k; while the largest admissible fraction
    /// changes slowly between updates the accepted steps are those of the boundary start, and
    /// where it grows the start catches up by one contraction per update.
    pub adaptive_start: bool,
}

impl Default for TrustRegionConfig {
    fn default() -> Self {
        Self {
            max_kl: 0.01,
            contraction: 0.8,
            initial_step: 1e-4,
            max_backtracks: 20,
            trpo_initial_step: true,
            adaptive_start: true,
        }
    }
}

/// What one optimiser iteration did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// A step was taken (always true for Adam and SGD).
    pub accepted: bool,
    /// Step sizes rejected before the accepted one (or all tried, if none was accepted).
    pub backtracks: usize,
    /// The final step size η.
    pub step_size: f64,
    /// mean KL(π_old ‖ π_new) of the taken step (0 if rejected).
    pub kl: f64,
    /// L(θ) before the step.
    pub loss_before: f64,
    /// α used in the loss.
    pub alpha: f64,
    /// Mean policy entropy before the step.
    pub entropy: f64,
    /// Diagonal metric summary (Riemannian only).
    pub metric: MetricStats,
}

/// Eq. (`riemannian_grad`) with the diagonal metric: d = −Ḡ^† ⊙ ∇L.
#[must_use]
pub fn riemannian_direction(metric: &DiagonalMetric, euclidean: &ParamTensors) -> ParamTensors {
    metric.precondition(euclidean).into_iter().map(|(id, t)| (id, t.neg())).collect()
}

/// dᵀ Ḡ d, for the TRPO-style initial step.
fn quadratic_form(metric: &DiagonalMetric, d: &ParamTensors) -> f64 {
    d.iter()
        .filter_map(|(id, t)| metric.get(id).map(|g| (g * t.clone().powi_scalar(2)).sum().into_scalar::<f32>() as f64))
        .sum()
}

/// The fraction ρ' of the TRPO step at which the next line search starts, given the fraction
/// `last_tried` of the last step size this one tried (the accepted one, or the smallest
/// rejected one): one contraction larger, at most the trust-region boundary,
/// ρ' = min(1, ρ / c). Starting there, a search that needs the same step as last time
/// rejects one try and accepts the next; one that could take a larger step moves up one
/// contraction per update.
///
/// # Example
/// ```
/// use guro_optim::adaptive_start;
/// assert!((adaptive_start(0.8 * 0.8, 0.8) - 0.8).abs() < 1e-12);
/// assert_eq!(adaptive_start(0.9, 0.8), 1.0);
/// ```
#[must_use]
pub fn adaptive_start(last_tried: f64, contraction: f64) -> f64 {
    if last_tried.is_finite() && last_tried > 0.0 { (last_tried / contraction).min(1.0) } else { 1.0 }
}

/// The loss a step must improve on: L(θ) as the policy acts, with the α of this iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossBefore {
    /// α = e^β of this iteration's dual update.
    pub alpha: f64,
    /// δ_H.
    pub target_entropy: f64,
    /// L(θ) in inference mode ([`PolicyObjective::reference_loss`]).
    pub loss: f64,
}

/// Eq. (`covariant`) inside the backtracking loop: θ' = θ + η d with η ← c·η until
/// mean KL(π_θ ‖ π_θ') ≤ δ_KL **and** L(θ') < L(θ) — the paper's line search, "to ensure
/// monotonic improvement of the objective while satisfying the trust region constraint" —
/// at most `max_backtracks` tries. Returns the new module (or the original one, unchanged, if
/// no step size was accepted), the accepted η, the KL and the number of rejected tries.
pub fn kl_line_search<M: Module, O: PolicyObjective<M>>(
    model: M,
    direction: &ParamTensors,
    initial_step: f64,
    config: &TrustRegionConfig,
    objective: &O,
    before: &LossBefore,
) -> (M, Option<(f64, f64)>, usize) {
    let mut eta = initial_step;
    for tried in 0..config.max_backtracks {
        let candidate = add_scaled(model.clone(), direction, eta);
        let (kl, loss) = objective.kl_and_loss(&candidate, before.alpha, before.target_entropy);
        if kl.is_finite() && kl <= config.max_kl && loss < before.loss {
            return (candidate, Some((eta, kl)), tried);
        }
        eta *= config.contraction;
    }
    (model, None, config.max_backtracks)
}

/// GuRO's optimiser: entropy dual + diagonal Riemannian metric + KL trust region.
#[derive(Debug, Clone)]
pub struct RiemannianTrustRegion {
    /// The entropy dual.
    pub dual: EntropyDual,
    /// Ḡ.
    pub metric: DiagonalMetric,
    /// Trust-region settings.
    pub config: TrustRegionConfig,
    /// Fraction of the TRPO step the next line search starts at ([`adaptive_start`]; 1 = the
    /// trust-region boundary).
    pub start_ratio: f64,
}

impl RiemannianTrustRegion {
    /// The optimiser of Algorithm 1 with the given dual, metric and trust-region settings.
    #[must_use]
    pub fn new(dual: EntropyDual, metric: MetricConfig, config: TrustRegionConfig) -> Self {
        Self { dual, metric: DiagonalMetric::new(metric), config, start_ratio: 1.0 }
    }

    /// One iteration of Algorithm 1, lines 8–22, on the batch behind `objective`.
    pub fn step<M: Module, O: PolicyObjective<M>>(&mut self, model: M, objective: &O) -> (M, StepReport) {
        // lines 8–9: entropies and the dual update (Eq. dual); the loss of line 14 is built from
        // the same forward pass
        let target = self.dual.target_entropy;
        let dual = &mut self.dual;
        let (entropy, alpha, loss) = objective.entropy_and_loss(&model, &mut |h| dual.update(h), target);
        // lines 10–13: sampled-action gradient ĝ (Eq. gradient), Ĝ and its EMA
        let g_hat = flat_grads(&model, &GradientsParams::from_grads(objective.sampled_nll(&model).backward(), &model));
        self.metric.update(&g_hat, objective.tokens());
        // line 14: Euclidean gradient of the entropy-regularised loss (Eq. euclidean_gradient)
        let loss_before = loss.clone().into_scalar::<f32>() as f64;
        let grad = flat_grads(&model, &GradientsParams::from_grads(loss.backward(), &model));
        // line 15: Riemannian direction d = −Ḡ^† ⊙ ∇L
        let d = riemannian_direction(&self.metric, &grad);
        // lines 16–22: trust-region backtracking, from η_θ or from the TRPO step √(2δ_KL / dᵀḠd)
        // (times the adaptive start's fraction)
        let q = quadratic_form(&self.metric, &d);
        let trpo = self.config.trpo_initial_step && q > 0.0;
        let adaptive = trpo && self.config.adaptive_start;
        let boundary = if trpo { (2.0 * self.config.max_kl / q).sqrt() } else { self.config.initial_step };
        let start = if adaptive { boundary * self.start_ratio } else { boundary };
        let before =
            LossBefore { alpha, target_entropy: target, loss: objective.reference_loss(&model, alpha, target) };
        let (model, found, backtracks) = kl_line_search(model, &d, start, &self.config, objective, &before);
        if adaptive {
            // the last step size tried: the accepted one, or the smallest rejected one
            let c = self.config.contraction;
            let last = found.map_or(start * c.powi(backtracks.saturating_sub(1) as i32), |(eta, _)| eta);
            self.start_ratio = adaptive_start(last / boundary, c);
        }
        let (accepted, (step_size, kl)) = (found.is_some(), found.unwrap_or((0.0, 0.0)));
        let report = StepReport {
            accepted,
            backtracks,
            step_size,
            kl,
            loss_before,
            alpha,
            entropy,
            metric: self.metric.stats(),
        };
        (model, report)
    }
}

/// The update rule of an ablation: GuRO's, or burn's own Adam / SGD on the same loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// Diagonal Riemannian metric + KL trust region (the paper).
    Riemannian,
    /// burn's Adam (ablation).
    Adam,
    /// burn's SGD (ablation).
    Sgd,
}

/// Everything an [`Optimizer`] carries between iterations, for checkpoints: the dual β, the
/// metric diagonals Ḡ and the line search's start (Riemannian) and burn's optimiser record
/// (Adam moments; SGD has none).
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizerState {
    /// β = log α.
    pub beta: f64,
    /// Ḡ per parameter (Riemannian only).
    pub metric: Vec<(ParamId, Vec<f32>)>,
    /// Metric updates so far (for the bias correction).
    pub metric_updates: u64,
    /// [`RiemannianTrustRegion::start_ratio`] (1 for Adam and SGD).
    pub start_ratio: f64,
    /// burn's `OptimizerRecord` as bytes (Adam / SGD only).
    pub burn_record: Vec<u8>,
}

impl Default for OptimizerState {
    fn default() -> Self {
        Self { beta: 0.0, metric: Vec::new(), metric_updates: 0, start_ratio: 1.0, burn_record: Vec::new() }
    }
}

/// Any of the three update rules, with the entropy dual and the same loss for all.
pub enum Optimizer {
    /// GuRO.
    Riemannian(RiemannianTrustRegion),
    /// Adam with learning rate `lr`.
    Adam {
        /// The entropy dual.
        dual: EntropyDual,
        /// burn's optimiser.
        optim: burn::optim::ModuleOptimizer,
        /// Learning rate.
        lr: f64,
    },
    /// SGD with learning rate `lr`.
    Sgd {
        /// The entropy dual.
        dual: EntropyDual,
        /// burn's optimiser.
        optim: burn::optim::ModuleOptimizer,
        /// Learning rate.
        lr: f64,
    },
}

impl std::fmt::Debug for Optimizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Optimizer::Riemannian(_) => "Optimizer::Riemannian",
            Optimizer::Adam { .. } => "Optimizer::Adam",
            Optimizer::Sgd { .. } => "Optimizer::Sgd",
        })
    }
}

impl Optimizer {
    /// Builds `kind` with the given dual; `lr` is the Adam/SGD learning rate (unused by GuRO).
    #[must_use]
    pub fn new(
        kind: OptimizerKind,
        dual: EntropyDual,
        metric: MetricConfig,
        trust: TrustRegionConfig,
        lr: f64,
    ) -> Self {
        match kind {
            OptimizerKind::Riemannian => Optimizer::Riemannian(RiemannianTrustRegion::new(dual, metric, trust)),
            OptimizerKind::Adam => Optimizer::Adam { dual, optim: AdamConfig::new().init(), lr },
            OptimizerKind::Sgd => Optimizer::Sgd { dual, optim: SgdConfig::new().init(), lr },
        }
    }

    /// The state to save in a checkpoint.
    ///
    /// # Errors
    /// burn cannot serialise its optimiser record.
    pub fn state(&self) -> Result<OptimizerState, String> {
        Ok(match self {
            Optimizer::Riemannian(r) => OptimizerState {
                beta: r.dual.beta,
                metric: r.metric.state(),
                metric_updates: r.metric.updates(),
                start_ratio: r.start_ratio,
                burn_record: Vec::new(),
            },
            Optimizer::Adam { dual, optim, .. } | Optimizer::Sgd { dual, optim, .. } => OptimizerState {
                beta: dual.beta,
                burn_record: optim.to_record().into_bytes().map_err(|e| format!("{e:?}"))?.to_vec(),
                ..OptimizerState::default()
            },
        })
    }

    /// Restores a state taken with [`Optimizer::state`] (same kind, same model parameters).
    ///
    /// # Errors
    /// The burn record bytes cannot be read.
    pub fn load_state(self, state: OptimizerState, device: &burn::tensor::Device) -> Result<Self, String> {
        Ok(match self {
            Optimizer::Riemannian(mut r) => {
                r.dual.beta = state.beta;
                r.metric.restore(state.metric, state.metric_updates, device);
                r.start_ratio = state.start_ratio;
                Optimizer::Riemannian(r)
            }
            Optimizer::Adam { mut dual, optim, lr } => {
                dual.beta = state.beta;
                Optimizer::Adam { dual, optim: Self::load_record(optim, state.burn_record)?, lr }
            }
            Optimizer::Sgd { mut dual, optim, lr } => {
                dual.beta = state.beta;
                Optimizer::Sgd { dual, optim: Self::load_record(optim, state.burn_record)?, lr }
            }
        })
    }

    fn load_record(
        optim: burn::optim::ModuleOptimizer,
        bytes: Vec<u8>,
    ) -> Result<burn::optim::ModuleOptimizer, String> {
        if bytes.is_empty() {
            return Ok(optim);
        }
        let record = burn::optim::OptimizerRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
            .map_err(|e| format!("{e:?}"))?;
        Ok(optim.load_record(record))
    }

    /// One iteration on the batch behind `objective`.
    pub fn step<M: Module, O: PolicyObjective<M>>(&mut self, model: M, objective: &O) -> (M, StepReport) {
        match self {
            Optimizer::Riemannian(r) => r.step(model, objective),
            Optimizer::Adam { dual, optim, lr } | Optimizer::Sgd { dual, optim, lr } => {
                let target = dual.target_entropy;
                let (entropy, alpha, loss) = objective.entropy_and_loss(&model, &mut |h| dual.update(h), target);
                let loss_before = loss.clone().into_scalar::<f32>() as f64;
                let grads = GradientsParams::from_grads(loss.backward(), &model);
                let model = optim.step(*lr, model, grads);
                let kl = objective.kl_from_reference(&model);
                let report = StepReport {
                    accepted: true,
                    backtracks: 0,
                    step_size: *lr,
                    kl,
                    loss_before,
                    alpha,
                    entropy,
                    metric: MetricStats::default(),
                };
                (model, report)
            }
        }
    }
}
