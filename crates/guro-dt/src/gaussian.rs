//! The diagonal Gaussian policy π(a | τ) = N(μ, diag σ²), in closed form.

use std::f64::consts::PI;

use burn::tensor::activation::softplus;
use burn::tensor::{Tensor, TensorData};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

/// A batch of diagonal Gaussians over `act_dim` actions.
///
/// # Shapes
/// `mean`, `log_std`: [B, K, act_dim]; every method reduces over the action dimension and
/// returns [B, K].
#[derive(Debug, Clone)]
pub struct GaussianPolicy {
    /// μ.
    pub mean: Tensor<3>,
    /// log σ.
    pub log_std: Tensor<3>,
}

impl GaussianPolicy {
    /// log π(a) = Σ_i [−(a_i − μ_i)² / (2σ_i²) − log σ_i − ½ log 2π].
    ///
    /// # Shapes
    /// `actions` [B, K, act_dim] → [B, K]
    #[must_use]
    pub fn log_prob(&self, actions: Tensor<3>) -> Tensor<2> {
        let var = self.log_std.clone().mul_scalar(2.0).exp();
        let sq = (actions - self.mean.clone()).powi_scalar(2).div(var.mul_scalar(2.0));
        let per_dim = sq.neg() - self.log_std.clone() - 0.5 * (2.0 * PI).ln();
        per_dim.sum_dim(2).squeeze_dim::<2>(2)
    }

    /// H(π) = Σ_i [½ + ½ log 2π + log σ_i].
    ///
    /// # Shapes
    /// → [B, K]
    #[must_use]
    pub fn entropy(&self) -> Tensor<2> {
        (self.log_std.clone() + 0.5 + 0.5 * (2.0 * PI).ln()).sum_dim(2).squeeze_dim::<2>(2)
    }

    /// KL(self ‖ other) = Σ_i [log σ₂/σ₁ + (σ₁² + (μ₁ − μ₂)²) / (2σ₂²) − ½].
    ///
    /// # Shapes
    /// → [B, K]
    #[must_use]
    pub fn kl(&self, other: &GaussianPolicy) -> Tensor<2> {
        let var1 = self.log_std.clone().mul_scalar(2.0).exp();
        let var2 = other.log_std.clone().mul_scalar(2.0).exp();
        let dm2 = (self.mean.clone() - other.mean.clone()).powi_scalar(2);
        let per_dim = other.log_std.clone() - self.log_std.clone() + (var1 + dm2).div(var2.mul_scalar(2.0)) - 0.5;
        per_dim.sum_dim(2).squeeze_dim::<2>(2)
    }

    /// a = μ + σ ⊙ ε, ε ~ N(0, I) drawn from `rng` (reproducible, unlike the backend's RNG).
    /// The sample is not clamped; executed actions are clamped to [−1, 1] by the caller.
    ///
    /// # Shapes
    /// → [B, K, act_dim]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Tensor<3> {
        let dims = self.mean.dims();
        let n = dims.iter().product::<usize>();
        let eps: Vec<f32> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
        let eps = Tensor::<3>::from_data(TensorData::new(eps, dims), &self.mean.device());
        self.mean.clone() + self.log_std.clone().exp() * eps
    }

    /// The most likely action, μ.
    #[must_use]
    pub fn mode(&self) -> Tensor<3> {
        self.mean.clone()
    }
}

/// Actions are kept this far inside (−1, 1) before `atanh`, as Online-DT's data loader does.
pub const SQUASH_EDGE: f64 = 1e-6;

/// The tanh-squashed Gaussian a = tanh(u), u ~ N(μ, diag σ²) over the pre-squash [`GaussianPolicy`]
/// (Haarnoja et al. 2018, appendix C; Online-DT's `SquashedNormal`): the policy of a head built
/// with `DecisionTransformerConfig::squash`.
///
/// # Shapes
/// as [`GaussianPolicy`]: [B, K, act_dim] in, [B, K] for log-probabilities.
#[derive(Debug, Clone)]
pub struct SquashedGaussian(pub GaussianPolicy);

impl SquashedGaussian {
    /// log |d tanh(u)/du| = log(1 − tanh² u) = 2 (log 2 − u − softplus(−2u)), summed over the
    /// action dimension (the numerically stable form).
    fn log_det_jacobian(u: Tensor<3>) -> Tensor<2> {
        let sp = softplus(u.clone().mul_scalar(-2.0), 1.0);
        (u.neg() - sp + std::f64::consts::LN_2).mul_scalar(2.0).sum_dim(2).squeeze_dim::<2>(2)
    }

    /// log π(a) = log N(atanh a; μ, σ²) − log(1 − a²), with a clamped to
    /// ±(1 − [`SQUASH_EDGE`]).
    ///
    /// # Shapes
    /// `actions` [B, K, act_dim] → [B, K]
    #[must_use]
    pub fn log_prob(&self, actions: Tensor<3>) -> Tensor<2> {
        let a = actions.clamp(-1.0 + SQUASH_EDGE, 1.0 - SQUASH_EDGE);
        let u = (a.clone().log1p() - a.neg().log1p()).mul_scalar(0.5); // atanh
        self.0.log_prob(u.clone()) - Self::log_det_jacobian(u)
    }

    /// A reparameterised sample a = tanh(μ + σ ⊙ ε), ε ~ N(0, I) from `rng`, and its log π(a)
    /// (both differentiable in μ and σ).
    ///
    /// # Shapes
    /// → ([B, K, act_dim], [B, K])
    pub fn sample_with_log_prob<R: Rng + ?Sized>(&self, rng: &mut R) -> (Tensor<3>, Tensor<2>) {
        let u = self.0.sample(rng);
        let logp = self.0.log_prob(u.clone()) - Self::log_det_jacobian(u.clone());
        (u.tanh(), logp)
    }

    /// The entropy estimated from one sample, −log π(a), a ~ π (Online-DT's estimate; there is
    /// no closed form after the squash).
    ///
    /// # Shapes
    /// → [B, K]
    pub fn entropy_estimate<R: Rng + ?Sized>(&self, rng: &mut R) -> Tensor<2> {
        self.sample_with_log_prob(rng).1.neg()
    }

    /// The deterministic action, tanh(μ).
    #[must_use]
    pub fn mode(&self) -> Tensor<3> {
        self.0.mean.clone().tanh()
    }
}
