//! The Decision Transformer as a [`PolicyObjective`]: what guro-optim needs from a DT batch.
//!
//! The reference policy π_θ and the trust-region KL are evaluated in inference mode (no
//! dropout): with dropout active, two forward passes of the *same* θ differ, the measured
//! KL(π_θ‖π_θ') would never fall below δ_KL however small the step, and every step would be
//! rejected. The sampled-action scores behind the metric (ĝ) are taken in inference mode too,
//! through [`DecisionTransformer::without_dropout`]: â is drawn from the dropout-free π_θ, and
//! only the scores of that same policy average to zero over â, so that Ĝ = mT·ĝ⊙ĝ estimates
//! its Fisher diagonal; through a dropout mask the scores carry a mean, which mT·ĝ⊙ĝ scales by
//! the number of tokens. The loss gradient ∇L is taken in training mode, dropout included.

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
        self.masked_mean(per_token_loss(p, h, &self.window.actions, alpha, target_entropy))
    }

    /// mean over the real tokens of `x` [B, K] on the plain (inference) device.
    fn plain_mean(&self, x: Tensor<2>) -> f64 {
        let mask = self.plain_window.mask.clone().float();
        ((x * mask).sum().into_scalar::<f32>() as f64) / self.tokens.max(1) as f64
    }

    /// Eq. (`nll_regularized`) for an inference-mode policy `p` of this batch's windows.
    fn plain_loss(&self, p: &GaussianPolicy, alpha: f64, target_entropy: f64) -> f64 {
        self.plain_mean(per_token_loss(p, p.entropy(), &self.plain_window.actions, alpha, target_entropy))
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
        self.masked_mean(model.without_dropout().forward(&self.window).log_prob(self.sampled.clone())).neg()
    }

    fn loss(&self, model: &DecisionTransformer, alpha: f64, target_entropy: f64) -> Tensor<1> {
        let p = model.forward(&self.window);
        let h = p.entropy();
        self.regularised_loss(&p, h, alpha, target_entropy)
    }

    fn kl_from_reference(&self, model: &DecisionTransformer) -> f64 {
        self.plain_mean(self.reference.kl(&model.valid().forward(&self.plain_window)))
    }

    fn kl_and_loss(&self, model: &DecisionTransformer, alpha: f64, target_entropy: f64) -> (f64, f64) {
        let p = model.valid().forward(&self.plain_window);
        (self.plain_mean(self.reference.kl(&p)), self.plain_loss(&p, alpha, target_entropy))
    }

    fn reference_loss(&self, _model: &DecisionTransformer, alpha: f64, target_entropy: f64) -> f64 {
        // the reference is the inference forward of the model this batch was made for
        self.plain_loss(&self.reference, alpha, target_entropy)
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

/// The summand of Eq. (`nll_regularized`) at every token, [B, K]: −log π(a_t | τ) + α (δ_H − H_t)
/// for the policy `p` with per-token entropies `h`.
fn per_token_loss(p: &GaussianPolicy, h: Tensor<2>, actions: &Tensor<3>, alpha: f64, target_entropy: f64) -> Tensor<2> {
    p.log_prob(actions.clone()).neg() + h.neg().add_scalar(target_entropy).mul_scalar(alpha)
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

#[cfg(test)]
mod tests {
    use burn::optim::GradientsParams;
    use burn::tensor::Device;
    use guro_dt::{DecisionTransformerConfig, Trajectory, windows_at};
    use guro_optim::params::flat_grads;
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn the_metric_scores_and_the_line_search_see_the_dropout_free_policy() {
        let device = Device::flex().autodiff();
        let model = DecisionTransformerConfig::new(3, 2).with_dropout(0.5).init(&device);
        let steps = (0..6).map(|t| t as f32 * 0.1);
        let traj = Trajectory {
            states: steps.clone().flat_map(|x| [x, -x, 0.5]).collect(),
            actions: steps.clone().flat_map(|x| [x, 0.2]).collect(),
            rewards: vec![1.0; 6],
            start_timestep: 0,
        };
        let window = windows_at(&[traj], &[(0, 5), (0, 3)], 6, 1.0, 1000, &device);
        let batch = DtBatch::new(&model, window, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
        // −mean log π(â) of the reference itself, the policy â was drawn from
        let mask = batch.plain_window.mask.clone().float();
        let lp = batch.reference.log_prob(batch.sampled.clone().to_device(&mask.device()));
        let reference = (lp * mask).sum().div_scalar(batch.tokens as f64).neg().into_scalar::<f32>();
        for _ in 0..2 {
            let nll = batch.sampled_nll(&model);
            assert_eq!(nll.clone().into_scalar::<f32>(), reference, "dropout reached the metric's scores");
            // the scores still reach every parameter of the model
            let g_hat = flat_grads(&model, &GradientsParams::from_grads(nll.backward(), &model));
            assert!(g_hat.values().any(|g| g.clone().abs().sum().into_scalar::<f32>() > 0.0));
        }
        // the line search's test sees the same policy: no KL from θ to itself, one loss for θ
        let (kl, loss) = batch.kl_and_loss(&model, 0.1, 0.2);
        assert!(kl.abs() < 1e-7, "KL(π_θ ‖ π_θ) = {kl}");
        assert_eq!(batch.kl_and_loss(&model, 0.1, 0.2).1, loss);
        assert_eq!(batch.reference_loss(&model, 0.1, 0.2), loss, "the bar is not the loss at θ");
    }
}
