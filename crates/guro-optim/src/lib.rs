//! # guro-optim — GuRO's optimiser, generic over burn modules
//!
//! The paper's Section IV-C, one function per equation:
//!
//! | equation | here |
//! |---|---|
//! | dual update of β = log α (then projected onto α ≤ α_max, not in the paper) | [`EntropyDual::update`] |
//! | ĝ, sampled-action gradient | [`PolicyObjective::sampled_nll`] + [`RiemannianTrustRegion::step`] |
//! | Ĝ = mT (ĝ⊙ĝ + ε) | [`instantaneous_metric`] |
//! | Ḡ_k = λ Ḡ_{k−1} + (1 − λ) Ĝ | [`ema_metric`] |
//! | grad L = Ḡ^† ⊙ ∇L | [`riemannian_direction`] |
//! | θ ← θ − η Ḡ^† ⊙ ∇L, backtracking until KL ≤ δ_KL and L falls | [`kl_line_search`] |
//!
//! Not in the paper, both on by default in [`TrustRegionConfig`]: the line search starts from
//! the TRPO step √(2δ_KL / dᵀḠd) instead of a fixed η_θ, and one contraction above the
//! fraction of it accepted the update before ([`adaptive_start`]).
//!
//! The optimiser knows nothing about transformers: a caller implements [`PolicyObjective`]
//! for its model and batch. [`Optimizer`] puts the ablations (burn's Adam and SGD) behind the
//! same interface, with the same entropy dual and loss.
#![warn(missing_docs)]

mod dual;
mod metric;
pub mod params;
mod trust_region;

pub use dual::EntropyDual;
pub use metric::{DiagonalMetric, MetricConfig, MetricStats, ema_metric, instantaneous_metric};
pub use trust_region::{
    LossBefore, Optimizer, OptimizerKind, OptimizerState, PolicyObjective, RiemannianTrustRegion, StepReport,
    TrustRegionConfig, adaptive_start, kl_line_search, riemannian_direction,
};
