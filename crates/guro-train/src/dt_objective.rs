//! The Decision Transformer as a [`PolicyObjective`]: what guro-optim needs from a DT batch.
//!
//! The reference policy π_θ and the trust-region KL are evaluated in inference mode (no
//! dropout): with dropout active, two forward passes of the *same* θ differ, the measured
//! KL(π_θ‖π_θ') would never fall below δ_KL however small the step, and every step would be
//! rejected. The gradients (ĝ and ∇L) are taken in training mode, dropout included.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use guro_dt::{DecisionTransformer, GaussianPolicy, Window};
use guro_optim::PolicyObjective;
use rand::Rng;

/// One training batch for the optimiser: the windows, the reference policy π_θ (before the
/// step, detached), actions â sampled from it once, and the mask of real action tokens.
#[derive(Debug, Clone)]
pub struct DtBatch {
    window: Window,
    plain_window: Window,
    reference: GaussianPolicy,
    sampled: Tensor<3>,
    mask: Tensor<2>,
    tokens: usize,
}

impl DtBatch {
    /// Prepares a batch for `model` (its current policy becomes the reference).
    pub fn new<R: Rng + ?Sized>(model: &DecisionTransformer, window: Window, rng: &mut R) -> Self {
        let device = window.states.device();
        let plain_window = window_to(&window, &device.clone().inner());
        let reference = model.valid().forward(&plain_window);
        let sampled = reference.sample(rng).to_device(&device).detach();
        let mask = window.mask.clone().float();
        let tokens = mask.clone().sum().into_scalar::<f32>().round() as usize;
        Self { window, plain_window, reference, sampled, mask, tokens }
    }

    /// mean over the real tokens of `x` [B, K].
    fn masked_mean(&self, x: Tensor<2>) -> Tensor<1> {
        (x * self.mask.clone()).sum().div_scalar(self.tokens.max(1) as f64)
    }

    /// Eq. (`nll_regularized`), the regularised loss of Algorithm 1, line 14:
    /// L(θ) = mean over the real tokens of −log π_θ(a_t | τ) + α (δ_H − H(π_θ(·|τ_t))), for the
    /// policy `p` of this batch's windows with per-token entropies `h` [B, K].
    fn regularised_loss(&self, p: &GaussianPolicy, h: Tensor<2>, alpha: f64, target_entropy: f64) -> Tensor<1> {
        let per_token =
            p.log_prob(self.window.actions.clone()).neg() + h.neg().add_scalar(target_entropy).mul_scalar(alpha);
        self.masked_mean(per_token)
    }

    /// Mean NLL of the dataset actions (no graph needed by callers that only report it).
    #[must_use]
    pub fn nll(&self, model: &DecisionTransformer) -> f64 {
        let lp = model.forward(&self.window).log_prob(self.window.actions.clone());
        self.masked_mean(lp).neg().into_scalar::<f32>() as f64
    }
}

impl PolicyObjective<DecisionTransformer> for DtBatch {
    fn mean_entropy(&self, model: &DecisionTransformer) -> f64 {
        self.masked_mean(model.forward(&self.window).entropy()).into_scalar::<f32>() as f64
    }

    fn sampled_nll(&self, model: &DecisionTransformer) -> Tensor<1> {
        self.masked_mean(model.forward(&self.window).log_prob(self.sampled.clone())).neg()
    }

    fn loss(&self, model: &DecisionTransformer, alpha: f64, target_entropy: f64) -> Tensor<1> {
        let p = model.forward(&self.window);
        let h = p.entropy();
        self.regularised_loss(&p, h, alpha, target_entropy)
    }

    fn kl_from_reference(&self, model: &DecisionTransformer) -> f64 {
        let kl = self.reference.kl(&model.valid().forward(&self.plain_window));
        let mask = self.plain_window.mask.clone().float();
        ((kl * mask).sum().into_scalar::<f32>() as f64) / self.tokens.max(1) as f64
    }

    fn tokens(&self) -> usize {
        self.tokens
    }

    fn entropy_and_loss(
        &self,
        model: &DecisionTransformer,
        alpha_of: &mut dyn FnMut(f64) -> f64,
        target_entropy: f64,
    ) -> (f64, f64, Tensor<1>) {
        let p = model.forward(&self.window);
        let h = p.entropy();
        let entropy = self.masked_mean(h.clone()).into_scalar::<f32>() as f64;
        let alpha = alpha_of(entropy);
        (entropy, alpha, self.regularised_loss(&p, h, alpha, target_entropy))
    }
}

/// A copy of `w` on `device`.
fn window_to(w: &Window, device: &Device) -> Window {
    Window {
        states: w.states.clone().to_device(device),
        actions: w.actions.clone().to_device(device),
        returns_to_go: w.returns_to_go.clone().to_device(device),
        timesteps: w.timesteps.clone().to_device(device),
        mask: w.mask.clone().to_device(device),
    }
}
