//! The GPT: token embeddings, pre-LN causal blocks, and the Gaussian action head.

use burn::module::Module;
use burn::nn::{
    Dropout, DropoutConfig, Embedding, EmbeddingConfig, Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig,
};
use burn::tensor::activation::relu;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Device, Int, Tensor};

use crate::{DecisionTransformerConfig, GaussianPolicy};

/// GPT-2 initialisation: N(0, 0.02) weights.
fn gpt2_linear(d_in: usize, d_out: usize, device: &Device) -> Linear {
    LinearConfig::new(d_in, d_out).with_initializer(Initializer::Normal { mean: 0.0, std: 0.02 }).init(device)
}

/// One pre-LN transformer block: x + Attn(LN(x)), then x + FF(LN(x)).
#[derive(Module, Debug)]
pub struct Block {
    ln_1: LayerNorm,
    qkv: Linear,
    proj: Linear,
    ln_2: LayerNorm,
    fc: Linear,
    fc_proj: Linear,
    dropout: Dropout,
    n_head: usize,
}

impl Block {
    fn new(c: &DecisionTransformerConfig, device: &Device) -> Self {
        let d = c.d_model;
        Self {
            ln_1: LayerNormConfig::new(d).init(device),
            qkv: gpt2_linear(d, 3 * d, device),
            proj: gpt2_linear(d, d, device),
            ln_2: LayerNormConfig::new(d).init(device),
            fc: gpt2_linear(d, c.d_ff, device),
            fc_proj: gpt2_linear(c.d_ff, d, device),
            dropout: DropoutConfig::new(c.dropout).init(),
            n_head: c.n_head,
        }
    }

    /// # Shapes
    /// - `x`: [batch, tokens, d_model]
    /// - `key_mask`: [batch, 1, tokens, tokens], `true` = may not attend
    fn forward(&self, x: Tensor<3>, key_mask: Tensor<4, Bool>) -> Tensor<3> {
        let [b, n, d] = x.dims();
        let h = self.n_head;
        let qkv = self.qkv.forward(self.ln_1.forward(x.clone())); // [b, n, 3d]
        let split = |i: usize| qkv.clone().narrow(2, i * d, d).reshape([b, n, h, d / h]).swap_dims(1, 2); // [b, h, n, d/h]
        let (q, k, v) = (split(0), split(1), split(2));
        let key_mask = key_mask.expand([b, h, n, n]);
        let opts = AttentionModuleOptions { is_causal: true, ..Default::default() };
        let ctx = attention(q, k, v, Some(key_mask), None, opts).swap_dims(1, 2).reshape([b, n, d]);
        self.residual_tail(x, ctx)
    }

    /// [`Block::forward`]'s output at token `query` alone, [batch, 1, d_model]: the keys and
    /// values of every token up to it, one query. `key_mask` is [`Block::forward`]'s.
    fn forward_at(&self, x: Tensor<3>, key_mask: Tensor<4, Bool>, query: usize) -> Tensor<3> {
        let [b, _, d] = x.dims();
        let h = self.n_head;
        let kv = self.qkv.forward(self.ln_1.forward(x.clone().narrow(1, 0, query + 1))); // [b, q+1, 3d]
        let head = |t: Tensor<3>, len: usize| t.reshape([b, len, h, d / h]).swap_dims(1, 2);
        let q = head(kv.clone().narrow(1, query, 1).narrow(2, 0, d), 1);
        let (k, v) = (head(kv.clone().narrow(2, d, d), query + 1), head(kv.narrow(2, 2 * d, d), query + 1));
        // the causal mask of this one row: keys after `query` are not in k and v at all
        let row = key_mask.narrow(2, query, 1).narrow(3, 0, query + 1).expand([b, h, 1, query + 1]);
        let ctx = attention(q, k, v, Some(row), None, AttentionModuleOptions::default()).swap_dims(1, 2);
        self.residual_tail(x.narrow(1, query, 1), ctx.reshape([b, 1, d]))
    }

    /// The block after attention: x + proj(ctx), then + FF(LN(·)).
    fn residual_tail(&self, x: Tensor<3>, ctx: Tensor<3>) -> Tensor<3> {
        let x = x + self.dropout.forward(self.proj.forward(ctx));
        let ff = self.fc_proj.forward(relu(self.fc.forward(self.ln_2.forward(x.clone()))));
        x + self.dropout.forward(ff)
    }
}

/// The Decision Transformer: tokens (R̂_t, s_t, a_t) for the last K steps, each a linear
/// embedding plus a learned timestep embedding, LayerNorm, pre-LN causal GPT blocks, a final
/// LayerNorm, and a Gaussian action head read from each **state** token.
#[derive(Module, Debug)]
pub struct DecisionTransformer {
    embed_timestep: Embedding,
    embed_return: Linear,
    embed_state: Linear,
    embed_action: Linear,
    embed_ln: LayerNorm,
    embed_dropout: Dropout,
    blocks: Vec<Block>,
    ln_f: LayerNorm,
    head_mean: Linear,
    head_log_std: Linear,
    return_scale: f64,
    log_std_min: f64,
    log_std_max: f64,
    condition_on_actions: bool,
}

/// One batch of (left-padded) trajectory windows.
///
/// # Shapes
/// `states` [B, K, state_dim], `actions` [B, K, act_dim], `returns_to_go` [B, K, 1] (unscaled),
/// `timesteps` [B, K], `mask` [B, K] (`true` for real steps).
#[derive(Debug, Clone)]
pub struct Window {
    /// Observations.
    pub states: Tensor<3>,
    /// Actions taken (inputs; also the NLL targets).
    pub actions: Tensor<3>,
    /// Returns-to-go R̂_t.
    pub returns_to_go: Tensor<3>,
    /// Episode timesteps.
    pub timesteps: Tensor<2, Int>,
    /// Real (not padding) steps.
    pub mask: Tensor<2, Bool>,
}

impl DecisionTransformerConfig {
    /// Builds the model on `device` with GPT-2-style initialisation.
    #[must_use]
    pub fn init(&self, device: &Device) -> DecisionTransformer {
        let d = self.d_model;
        DecisionTransformer {
            embed_timestep: EmbeddingConfig::new(self.max_timestep, d)
                .with_initializer(Initializer::Normal { mean: 0.0, std: 0.02 })
                .init(device),
            embed_return: gpt2_linear(1, d, device),
            embed_state: gpt2_linear(self.state_dim, d, device),
            embed_action: gpt2_linear(self.act_dim, d, device),
            embed_ln: LayerNormConfig::new(d).init(device),
            embed_dropout: DropoutConfig::new(self.dropout).init(),
            blocks: (0..self.n_layer).map(|_| Block::new(self, device)).collect(),
            ln_f: LayerNormConfig::new(d).init(device),
            head_mean: gpt2_linear(d, self.act_dim, device),
            head_log_std: gpt2_linear(d, self.act_dim, device),
            return_scale: self.return_scale,
            log_std_min: self.log_std_min,
            log_std_max: self.log_std_max,
            condition_on_actions: self.condition_on_actions,
        }
    }
}

impl DecisionTransformer {
    /// The same network (the same parameters, so gradients reach them) with every dropout layer
    /// off: its [`forward`](Self::forward) is π_θ as the actor and the reference policy see it
    /// (inference mode) and stays differentiable on an autodiff device. The Riemannian metric
    /// takes its sampled-action scores through it, so that they are the scores of the policy
    /// the actions were drawn from.
    ///
    /// # Example
    /// ```
    /// use burn::tensor::Device;
    /// use guro_dt::{DecisionTransformerConfig, Trajectory, windows_at};
    /// let device = Device::flex().autodiff();
    /// let model = DecisionTransformerConfig::new(3, 2).with_dropout(0.5).init(&device);
    /// let steps = Trajectory { states: vec![0.5; 12], actions: vec![0.1; 8], rewards: vec![1.0; 4], start_timestep: 0 };
    /// let w = windows_at(&[steps], &[(0, 3)], 4, 1.0, 1000, &device);
    /// let same = |a: burn::tensor::Tensor<3>, b: burn::tensor::Tensor<3>| a.equal(b).all().into_scalar::<bool>();
    /// assert!(!same(model.forward(&w).mean, model.forward(&w).mean)); // two random masks
    /// let plain = model.without_dropout();
    /// assert!(same(plain.forward(&w).mean, plain.forward(&w).mean));
    /// ```
    #[must_use]
    pub fn without_dropout(&self) -> Self {
        let mut plain = self.clone();
        plain.embed_dropout.prob = 0.0;
        for block in &mut plain.blocks {
            block.dropout.prob = 0.0;
        }
        plain
    }

    /// The action distribution for every step of every window.
    ///
    /// # Shapes
    /// - input: see [`Window`]
    /// - output: mean and log-std [B, K, act_dim]
    pub fn forward(&self, w: &Window) -> GaussianPolicy {
        let [b, k, _] = w.states.dims();
        let d = self.ln_f.gamma.dims()[0];
        let (mut x, key_mask) = self.embed(w);
        for block in &self.blocks {
            x = block.forward(x, key_mask.clone());
        }
        self.head(self.ln_f.forward(x).reshape([b, k, 3, d]).narrow(2, 1, 1).reshape([b, k, d])) // state tokens
    }

    /// The action distribution of the **last** step of every window alone, [B, 1, act_dim]:
    /// [`forward`](Self::forward)'s last step, up to float rounding, for what an actor reads.
    /// The last block's outputs at the other tokens are read by nothing, so it runs its
    /// attention for one query and its feed-forward for one token.
    ///
    /// # Example
    /// ```
    /// use burn::tensor::Device;
    /// use guro_dt::{DecisionTransformerConfig, Trajectory, windows_at};
    /// let device = Device::flex();
    /// let model = DecisionTransformerConfig::new(3, 2).init(&device);
    /// let steps = Trajectory { states: vec![0.5; 12], actions: vec![0.1; 8], rewards: vec![1.0; 4], start_timestep: 0 };
    /// let w = windows_at(&[steps], &[(0, 3)], 4, 1.0, 1000, &device);
    /// let all = model.forward(&w).mean.narrow(1, 3, 1);
    /// let last = model.forward_last(&w).mean;
    /// assert!(all.sub(last).abs().max().into_scalar::<f32>() < 1e-5);
    /// ```
    pub fn forward_last(&self, w: &Window) -> GaussianPolicy {
        let query = 3 * (w.states.dims()[1] - 1) + 1; // the last state token
        let (mut x, key_mask) = self.embed(w);
        let Some((last, others)) = self.blocks.split_last() else {
            return self.head(self.ln_f.forward(x.narrow(1, query, 1)));
        };
        for block in others {
            x = block.forward(x, key_mask.clone());
        }
        self.head(self.ln_f.forward(last.forward_at(x, key_mask, query)))
    }

    /// The token sequence (R̂_t, s_t, a_t) × K after embedding, [B, 3K, d], and the key mask
    /// of the blocks, [B, 1, 3K, 3K].
    fn embed(&self, w: &Window) -> (Tensor<3>, Tensor<4, Bool>) {
        let [b, k, _] = w.states.dims();
        let d = self.ln_f.gamma.dims()[0];
        let time = self.embed_timestep.forward(w.timesteps.clone()); // [B, K, d]
        let r = self.embed_return.forward(w.returns_to_go.clone().div_scalar(self.return_scale)) + time.clone();
        let s = self.embed_state.forward(w.states.clone()) + time.clone();
        let actions = if self.condition_on_actions { w.actions.clone() } else { w.actions.zeros_like() };
        let a = self.embed_action.forward(actions) + time;
        // interleave (R̂_t, s_t, a_t): [B, K, 3, d] → [B, 3K, d]
        let tokens = Tensor::stack::<4>(vec![r, s, a], 2).reshape([b, 3 * k, d]);
        // keys of padded steps are masked; every token may still attend to itself, so padded
        // rows stay finite (they are never read)
        let token_valid = w.mask.clone().unsqueeze_dim::<3>(2).repeat_dim(2, 3).reshape([b, 3 * k]); // [B, 3K]
        let key_masked = token_valid.bool_not().unsqueeze_dim::<3>(1).repeat_dim(1, 3 * k); // [B, 3K, 3K]
        let off_diagonal = Tensor::<2, Bool>::diag_mask([3 * k, 3 * k], 0, &w.states.device()).unsqueeze_dim::<3>(0);
        let key_mask = key_masked.bool_and(off_diagonal.expand([b, 3 * k, 3 * k])).unsqueeze_dim::<4>(1); // [B, 1, 3K, 3K]
        (self.embed_dropout.forward(self.embed_ln.forward(tokens)), key_mask)
    }

    /// The Gaussian head on the final state-token features `x` [B, n, d].
    fn head(&self, x: Tensor<3>) -> GaussianPolicy {
        let mean = self.head_mean.forward(x.clone());
        let log_std = self.head_log_std.forward(x).clamp(self.log_std_min, self.log_std_max);
        GaussianPolicy { mean, log_std }
    }
}
