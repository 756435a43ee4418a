//! The entropy constraint's dual variable α = e^β (paper Eq. `dual`).

use serde::{Deserialize, Serialize};

/// Dual ascent on the entropy constraint E[H(π)] ≥ δ_H, in log space (β = log α).
///
/// # Example
/// ```
/// let mut d = guro_optim::EntropyDual::new(0.2, 1e-2, 0.0);
/// let before = d.alpha();
/// d.update(-1.0); // entropy below the bound: α rises
/// assert!(d.alpha() > before);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EntropyDual {
    /// β = log α.
    pub beta: f64,
    /// Dual learning rate η_β.
    pub lr: f64,
    /// Entropy lower bound δ_H (paper: 0.2).
    pub target_entropy: f64,
}

impl EntropyDual {
    /// A dual with δ_H = `target_entropy`, η_β = `lr` and α₀ = e^`beta`.
    #[must_use]
    pub fn new(target_entropy: f64, lr: f64, beta: f64) -> Self {
        Self { beta, lr, target_entropy }
    }

    /// α = e^β.
    #[must_use]
    pub fn alpha(&self) -> f64 {
        self.beta.exp()
    }

    /// Eq. (`dual`): β_k ← β_{k−1} − η_β ∇_β [e^β (mean H − δ_H)] = β_{k−1} − η_β e^{β_{k−1}} (mean H − δ_H).
    /// Returns the new α.
    pub fn update(&mut self, mean_entropy: f64) -> f64 {
        self.beta -= self.lr * self.beta.exp() * (mean_entropy - self.target_entropy);
        self.alpha()
    }
}
