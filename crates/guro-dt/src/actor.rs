//! Online inference: a rolling context of the last K steps.

use std::collections::VecDeque;

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};

use crate::{DecisionTransformer, ObsNormalizer, Window};

/// Acts with a Decision Transformer step by step: give it the observation and the reward of
/// the last step, get the action: the mean clamped to [−1, 1], or tanh of the mean for a
/// squashed head (`DecisionTransformerConfig::squash`).
///
/// The return-to-go starts at `target_return` and decreases by each reward received, as in
/// Chen et al. 2021; with a discount γ < 1 ([`Actor::with_discount`]) it follows the discounted
/// definition R̂_{t+1} = (R̂_t − r_t) / γ that the training windows use.
#[derive(Debug)]
pub struct Actor {
    model: DecisionTransformer,
    normalizer: ObsNormalizer,
    context: usize,
    state_dim: usize,
    act_dim: usize,
    max_timestep: usize,
    squash: bool,
    rtg: f32,
    discount: f32,
    t: usize,
    steps: VecDeque<(Vec<f32>, Vec<f32>, f32, usize)>,
    sampling: Option<ChaCha8Rng>,
    device: Device,
}

impl Actor {
    /// An actor for `model` (put in inference mode) starting an episode.
    #[must_use]
    pub fn new(
        model: DecisionTransformer,
        normalizer: ObsNormalizer,
        config: &crate::DecisionTransformerConfig,
        target_return: f32,
        device: &Device,
    ) -> Self {
        Self {
            model,
            normalizer,
            context: config.context,
            state_dim: config.state_dim,
            act_dim: config.act_dim,
            max_timestep: config.max_timestep,
            squash: config.squash,
            rtg: target_return,
            discount: 1.0,
            t: 0,
            steps: VecDeque::with_capacity(config.context),
            sampling: None,
            device: device.clone(),
        }
    }

    /// Uses the discounted return-to-go update with discount `gamma` (in (0, 1]).
    ///
    /// # Example
    /// ```
    /// use burn::tensor::Device;
    /// let cfg = guro_dt::DecisionTransformerConfig::new(3, 2).with_d_model(8).with_n_head(1).with_d_ff(8).with_n_layer(1);
    /// let device = Device::flex();
    /// let norm = guro_dt::ObsNormalizer::identity(3);
    /// let mut actor = guro_dt::Actor::new(cfg.init(&device), norm, &cfg, -10.0, &device).with_discount(0.99);
    /// let a = actor.act(&[0.0, 0.1, 0.2], 0.0);
    /// assert_eq!(a.len(), 2);
    /// assert!(a.iter().all(|x| x.abs() <= 1.0));
    /// ```
    #[must_use]
    pub fn with_discount(mut self, gamma: f32) -> Self {
        self.discount = gamma;
        self
    }

    /// Acts with a sample of the policy instead of its mean (Online-DT's exploring rollouts):
    /// μ + σ ε (clamped), or tanh(μ + σ ε) for a squashed head, with ε ~ N(0, I) drawn from a
    /// generator seeded with `seed`.
    ///
    /// # Example
    /// ```
    /// use burn::tensor::Device;
    /// let cfg = guro_dt::DecisionTransformerConfig::new(3, 2).with_d_model(8).with_n_head(1).with_d_ff(8).with_n_layer(1).with_squash(true);
    /// let device = Device::flex();
    /// let norm = guro_dt::ObsNormalizer::identity(3);
    /// let model = cfg.init(&device);
    /// let mut a = guro_dt::Actor::new(model.clone(), norm.clone(), &cfg, -10.0, &device).sampling(7);
    /// let mut b = guro_dt::Actor::new(model, norm, &cfg, -10.0, &device).sampling(7);
    /// let x = a.act(&[0.0, 0.1, 0.2], 0.0);
    /// assert_eq!(x, b.act(&[0.0, 0.1, 0.2], 0.0)); // the same seed, the same sample
    /// assert!(x.iter().all(|v| v.abs() < 1.0));
    /// ```
    #[must_use]
    pub fn sampling(mut self, seed: u64) -> Self {
        self.sampling = Some(ChaCha8Rng::seed_from_u64(seed));
        self
    }

    /// Starts a new episode with the given target return.
    pub fn reset(&mut self, target_return: f32) {
        self.rtg = target_return;
        self.t = 0;
        self.steps.clear();
    }

    /// Replaces the action of the last step in the context by the one that was really
    /// executed (when another controller overrode the DT's action, e.g. in DAgger rollouts).
    ///
    /// # Example
    /// ```
    /// use burn::tensor::Device;
    /// let cfg = guro_dt::DecisionTransformerConfig::new(3, 2).with_d_model(8).with_n_head(1).with_d_ff(8).with_n_layer(1);
    /// let device = Device::flex();
    /// let norm = guro_dt::ObsNormalizer::identity(3);
    /// let mut actor = guro_dt::Actor::new(cfg.init(&device), norm, &cfg, -10.0, &device);
    /// actor.act(&[0.0, 0.1, 0.2], 0.0);
    /// actor.record_action(&[0.5, -0.5]);
    /// ```
    pub fn record_action(&mut self, executed: &[f64]) {
        if let Some(last) = self.steps.back_mut() {
            for (a, e) in last.1.iter_mut().zip(executed) {
                *a = *e as f32;
            }
        }
    }

    /// The action for `observation`; `reward` is the reward received for the previous action
    /// (ignored on the first step).
    ///
    /// # Panics
    /// If `observation` does not have `state_dim` values.
    pub fn act(&mut self, observation: &[f64], reward: f64) -> Vec<f64> {
        assert_eq!(observation.len(), self.state_dim, "observation size");
        if self.t > 0 {
            self.rtg = (self.rtg - reward as f32) / self.discount;
        }
        let mut s: Vec<f32> = observation.iter().map(|&v| v as f32).collect();
        self.normalizer.apply(&mut s);
        if self.steps.len() == self.context {
            self.steps.pop_front();
        }
        self.steps.push_back((s, vec![0.0; self.act_dim], self.rtg, self.t.min(self.max_timestep - 1)));
        let (k, sd, ad) = (self.context, self.state_dim, self.act_dim);
        let pad = k - self.steps.len();
        let (mut st, mut ac, mut r) = (vec![0f32; k * sd], vec![0f32; k * ad], vec![0f32; k]);
        let (mut ts, mut m) = (vec![0i64; k], vec![false; k]);
        for (j, (s, a, g, t)) in self.steps.iter().enumerate() {
            let p = pad + j;
            st[p * sd..(p + 1) * sd].copy_from_slice(s);
            ac[p * ad..(p + 1) * ad].copy_from_slice(a);
            r[p] = *g;
            ts[p] = *t as i64;
            m[p] = true;
        }
        let w = Window {
            states: Tensor::from_data(TensorData::new(st, [1, k, sd]), &self.device),
            actions: Tensor::from_data(TensorData::new(ac, [1, k, ad]), &self.device),
            returns_to_go: Tensor::from_data(TensorData::new(r, [1, k, 1]), &self.device),
            timesteps: Tensor::<2, Int>::from_data(TensorData::new(ts, [1, k]), &self.device),
            mask: Tensor::<2, Bool>::from_data(TensorData::new(m, [1, k]), &self.device),
        };
        let policy = self.model.forward_last(&w);
        let read = |t: Tensor<3>| t.into_data().try_to_vec::<f32>().unwrap_or_else(|_| vec![0.0; ad]);
        let mut action = read(policy.mean);
        if let Some(rng) = self.sampling.as_mut() {
            for (a, s) in action.iter_mut().zip(read(policy.log_std)) {
                let eps: f32 = StandardNormal.sample(rng);
                *a += s.exp() * eps;
            }
        }
        let action: Vec<f32> =
            action.iter().map(|&a| if self.squash { a.tanh() } else { a.clamp(-1.0, 1.0) }).collect();
        if let Some(last) = self.steps.back_mut() {
            last.1.copy_from_slice(&action);
        }
        self.t += 1;
        action.iter().map(|&a| f64::from(a)).collect()
    }
}
