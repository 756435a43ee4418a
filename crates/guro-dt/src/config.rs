//! The Decision Transformer's configuration (DESIGN §8), with the paper's defaults.

use burn::config::Config;

/// Size and behaviour of a [`crate::DecisionTransformer`].
///
/// # Example
/// ```
/// let c = guro_dt::DecisionTransformerConfig::new(48, 12);
/// assert_eq!((c.context, c.d_model, c.n_layer, c.d_ff), (20, 128, 3, 512));
/// ```
#[derive(Config, Debug, PartialEq)]
pub struct DecisionTransformerConfig {
    /// Observation size.
    pub state_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Context length K in steps (3K tokens).
    #[config(default = 20)]
    pub context: usize,
    /// Embedding width.
    #[config(default = 128)]
    pub d_model: usize,
    /// Number of GPT blocks.
    #[config(default = 3)]
    pub n_layer: usize,
    /// Attention heads per block (Chen et al. 2021 use one).
    #[config(default = 1)]
    pub n_head: usize,
    /// Feed-forward width.
    #[config(default = 512)]
    pub d_ff: usize,
    /// Dropout probability (embeddings, attention output, feed-forward).
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Largest timestep + 1 that the timestep embedding covers.
    #[config(default = 1000)]
    pub max_timestep: usize,
    /// Returns-to-go are divided by this before embedding.
    #[config(default = 100.0)]
    pub return_scale: f64,
    /// Lower bound of the log standard deviation.
    #[config(default = -5.0)]
    pub log_std_min: f64,
    /// Upper bound of the log standard deviation.
    #[config(default = 2.0)]
    pub log_std_max: f64,
    /// Feed the past actions in as tokens (Chen et al. 2021; default true). With `false` the
    /// action tokens keep their place and timestep but carry no action (the embedding of a
    /// zero action), so the policy conditions on returns-to-go and states only — the remedy
    /// for the "copycat" failure of imitation from histories (Wen et al. 2020), where a
    /// policy learns a_t ≈ a_{t−1} from a teacher whose consecutive actions are correlated
    /// and then drifts once its own actions fill the context.
    #[config(default = true)]
    pub condition_on_actions: bool,
    /// The head's Gaussian is over the pre-squash u and actions are a = tanh(u)
    /// ([`crate::SquashedGaussian`]; Online-DT's stochastic policy). Default false: the
    /// Gaussian is over the action itself, whose mean is clamped to [−1, 1] when acting
    /// (GuRO's, DESIGN §8).
    #[config(default = false)]
    pub squash: bool,
}
