//! The entropy constraint's dual variable α = e^β (paper Eq. `dual`).

use serde::{Deserialize, Serialize};

/// Dual ascent on the entropy constraint E[H(π)] ≥ δ_H, in log space (β = log α), with α
/// projected onto (0, α_max].
///
/// H is the differential entropy of the whole action distribution, as the paper defines it
/// (−∫_A π log π da): for a diagonal Gaussian over `act_dim` actions, the sum of the
/// per-dimension entropies, so δ_H bounds the total, not each dimension.
///
/// **Why α_max < 1.** For one dimension of a Gaussian with residual r = a − μ, the regularised
/// loss −log π(a) + α(δ_H − H) is (1 − α) log σ + r²/(2σ²) + const. It is least at
/// σ² = E\[r²\] / (1 − α) when α < 1 and has no minimum when α ≥ 1: σ then grows without bound,
/// however well μ fits. So the dual cannot be allowed to reach 1. Eq. (`dual`) is an integrator
/// whose rate grows with α: while the bound is out of reach, it drives α to 1 and beyond in
/// finite time (1/α falls linearly). [`EntropyDual::update`] therefore projects β back onto
/// β ≤ ln α_max after each step (projected dual ascent). With the default α_max = 0.5, the
/// entropy term can at most double the variance the likelihood alone would fit.
///
/// # Example
/// ```
/// let mut d = guro_optim::EntropyDual::new(0.2, 1e-2, 0.1f64.ln());
/// let before = d.alpha();
/// d.update(-1.0); // entropy below the bound: α rises
/// assert!(d.alpha() > before);
/// for _ in 0..10_000 {
///     d.update(-20.0); // a bound far out of reach: α stops at α_max
/// }
/// assert!((d.alpha() - d.max_alpha).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EntropyDual {
    /// β = log α.
    pub beta: f64,
    /// Dual learning rate η_β.
    pub lr: f64,
    /// Entropy lower bound δ_H on the total entropy (paper: 0.2).
    pub target_entropy: f64,
    /// The largest α the dual may take, in (0, 1) (not in the paper; see the type's docs).
    #[serde(default = "EntropyDual::default_max_alpha")]
    pub max_alpha: f64,
}

impl EntropyDual {
    /// The default α_max: the entropy term may at most double the fitted variance.
    pub const DEFAULT_MAX_ALPHA: f64 = 0.5;

    fn default_max_alpha() -> f64 {
        Self::DEFAULT_MAX_ALPHA
    }

    /// A dual with δ_H = `target_entropy`, η_β = `lr`, α₀ = e^`beta` and α_max =
    /// [`EntropyDual::DEFAULT_MAX_ALPHA`].
    #[must_use]
    pub fn new(target_entropy: f64, lr: f64, beta: f64) -> Self {
        Self { beta, lr, target_entropy, max_alpha: Self::DEFAULT_MAX_ALPHA }
    }

    /// The same dual with α_max = `max_alpha` (a value in (0, 1); callers validate it).
    ///
    /// # Example
    /// ```
    /// let d = guro_optim::EntropyDual::new(0.2, 1e-3, -3.0).with_max_alpha(0.9);
    /// assert_eq!(d.max_alpha, 0.9);
    /// ```
    #[must_use]
    pub fn with_max_alpha(self, max_alpha: f64) -> Self {
        Self { max_alpha, ..self }
    }

    /// α = e^β.
    #[must_use]
    pub fn alpha(&self) -> f64 {
        self.beta.exp()
    }

    /// Eq. (`dual`): β_k ← β_{k−1} − η_β ∇_β [e^β (mean H − δ_H)] = β_{k−1} − η_β e^{β_{k−1}} (mean H − δ_H),
    /// then β_k ← min(β_k, ln α_max). Returns the new α.
    pub fn update(&mut self, mean_entropy: f64) -> f64 {
        let stepped = self.beta - self.lr * self.beta.exp() * (mean_entropy - self.target_entropy);
        let cap = self.max_alpha.ln();
        // not `f64::min`, which would turn a NaN entropy into α_max and hide it
        self.beta = if stepped > cap { cap } else { stepped };
        self.alpha()
    }
}
