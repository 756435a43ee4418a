//! The diagonal Gaussian policy π(a | τ) = N(μ, diag σ²), in closed form.

use std::f64::consts::PI;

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
