//! The baselines' networks: a plain MLP, and the Gaussian MLP policy that SAC (tanh-squashed,
//! state-dependent σ) and TRPO (state-independent σ) both use.

use std::f64::consts::PI;

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, RngExt};
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

/// The hidden layers' non-linearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, x) (CleanRL's SAC).
    Relu,
    /// tanh x (Stable-Baselines3's on-policy MLPs).
    Tanh,
}

impl Activation {
    fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Self::Relu => relu(x),
            Self::Tanh => tanh(x),
        }
    }
}

/// How the layers are initialised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// PyTorch's `nn.Linear` default (Kaiming-uniform weights and biases), as CleanRL's SAC.
    Default,
    /// Orthogonal weights with gain √2 on the hidden layers and the given gain on the output
    /// layer, zero biases (Stable-Baselines3's `ortho_init`).
    Orthogonal {
        /// Gain of the output layer (SB3: 0.01 for the policy mean, 1 for the value).
        output_gain: f64,
    },
}

/// A multi-layer perceptron `d_in → hidden… → d_out`, the activation after every hidden layer.
/// Its weights are drawn from the generator passed in, not from the backend's global one, so
/// that learners built side by side (threads, tests) are each reproducible.
///
/// # Example
/// ```
/// use burn::tensor::{Device, Tensor};
/// use guro_train::baselines::nets::{Activation, Init, Mlp};
/// use rand::SeedableRng;
/// let device = Device::flex();
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let init = Init::Orthogonal { output_gain: 1.0 };
/// let mlp = Mlp::new(3, &[8, 8], 2, Activation::Tanh, init, &mut rng, &device);
/// let y = mlp.forward(Tensor::<2>::zeros([5, 3], &device));
/// assert_eq!(y.dims(), [5, 2]);
/// ```
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    #[module(skip)]
    activation: Activation,
}

impl Mlp {
    /// A freshly initialised MLP, its weights drawn from `rng`.
    #[must_use]
    pub fn new<R: Rng + ?Sized>(
        d_in: usize,
        hidden: &[usize],
        d_out: usize,
        activation: Activation,
        init: Init,
        rng: &mut R,
        device: &Device,
    ) -> Self {
        let dims: Vec<usize> = std::iter::once(d_in).chain(hidden.iter().copied()).chain([d_out]).collect();
        let n = dims.len() - 1;
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let (d_in, d_out) = (w[0], w[1]);
                let (weight, bias) = match init {
                    Init::Default => {
                        // PyTorch's nn.Linear: U(−1/√fan_in, 1/√fan_in) for weights and biases
                        let bound = 1.0 / (d_in as f64).sqrt();
                        let mut u = || rng.random_range(-bound..bound) as f32;
                        ((0..d_in * d_out).map(|_| u()).collect(), (0..d_out).map(|_| u()).collect())
                    }
                    Init::Orthogonal { output_gain } => {
                        let gain = if i + 1 == n { output_gain } else { std::f64::consts::SQRT_2 };
                        (orthogonal(d_in, d_out, gain, rng), vec![0.0; d_out])
                    }
                };
                let mut l = LinearConfig::new(d_in, d_out).init(device);
                l.weight = Param::from_tensor(matrix(weight, d_in, device));
                l.bias = Some(Param::from_tensor(vector(bias, device)));
                l
            })
            .collect();
        Self { layers, activation }
    }

    /// `x` [B, d_in] → [B, d_out].
    #[must_use]
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (i, l)| {
            let h = l.forward(h);
            if i < last { self.activation.apply(h) } else { h }
        })
    }
}

/// A `rows × cols` matrix (row-major) with orthonormal rows or columns, times `gain`: the Q of
/// the QR decomposition of a standard Gaussian matrix, its columns' signs fixed by R's
/// diagonal (as `torch.nn.init.orthogonal_`).
fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f64, rng: &mut R) -> Vec<f32> {
    let (tall, short) = (rows.max(cols), rows.min(cols));
    let g = nalgebra::DMatrix::<f64>::from_fn(tall, short, |_, _| StandardNormal.sample(rng));
    let qr = g.qr();
    let (mut q, r) = (qr.q(), qr.r());
    for j in 0..short {
        if r[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let q = if rows >= cols { q } else { q.transpose() };
    (0..rows).flat_map(|i| (0..cols).map(move |j| (i, j))).map(|(i, j)| (gain * q[(i, j)]) as f32).collect()
}

/// Where the policy's log σ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum LogStd {
    /// A second head of the trunk, squashed into [min, max] as
    /// `min + ½ (max − min)(tanh h + 1)` (CleanRL's SAC: [−5, 2]).
    Head {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// One free parameter per action dimension, independent of the state (SB3's TRPO).
    Free {
        /// Its initial value.
        init: f64,
    },
}

/// The shape of a [`GaussianMlp`]: everything needed to rebuild it from a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianMlpConfig {
    /// Observation size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Hidden non-linearity.
    pub activation: Activation,
    /// Initialisation.
    pub init: Init,
    /// Source of log σ.
    pub log_std: LogStd,
    /// Whether the action is tanh(u) of the Gaussian sample u (SAC) or u itself (TRPO).
    pub squash: bool,
}

impl GaussianMlpConfig {
    /// A freshly initialised policy on `device`, its weights drawn from `rng`.
    #[must_use]
    pub fn init<R: Rng + ?Sized>(&self, rng: &mut R, device: &Device) -> GaussianMlp {
        // trunk obs → hidden… (the activation after every layer), then linear heads
        let trunk_init = match self.init {
            Init::Default => Init::Default,
            Init::Orthogonal { .. } => Init::Orthogonal { output_gain: std::f64::consts::SQRT_2 },
        };
        let trunk = self
            .hidden
            .split_last()
            .map(|(&last, inner)| Mlp::new(self.obs_dim, inner, last, self.activation, trunk_init, rng, device));
        let features = self.hidden.last().copied().unwrap_or(self.obs_dim);
        let mean = Mlp::new(features, &[], self.act_dim, self.activation, self.init, rng, device);
        let (log_std_head, log_std) = match self.log_std {
            LogStd::Head { .. } => {
                (Some(Mlp::new(features, &[], self.act_dim, self.activation, self.init, rng, device)), None)
            }
            LogStd::Free { init } => (None, Some(Param::from_tensor(Tensor::full([self.act_dim], init, device)))),
        };
        GaussianMlp { trunk, mean, log_std_head, log_std, config: self.clone() }
    }
}

/// A diagonal Gaussian policy over actions, N(μ(s), diag σ(s)²), from an MLP.
#[derive(Module, Debug)]
pub struct GaussianMlp {
    trunk: Option<Mlp>,
    mean: Mlp,
    log_std_head: Option<Mlp>,
    log_std: Option<Param<Tensor<1>>>,
    #[module(skip)]
    config: GaussianMlpConfig,
}

impl GaussianMlp {
    /// Its shape.
    #[must_use]
    pub fn config(&self) -> &GaussianMlpConfig {
        &self.config
    }

    /// (μ, log σ) for observations `obs` [B, obs_dim], each [B, act_dim].
    #[must_use]
    pub fn forward(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let [b, _] = obs.dims();
        let h = match &self.trunk {
            Some(t) => self.config.activation.apply(t.forward(obs)),
            None => obs,
        };
        let mean = self.mean.forward(h.clone());
        let log_std = match (self.config.log_std, &self.log_std_head, &self.log_std) {
            (LogStd::Head { min, max }, Some(head), _) => {
                (tanh(head.forward(h)) + 1.0).mul_scalar(0.5 * (max - min)).add_scalar(min)
            }
            (_, _, Some(p)) => p.val().unsqueeze::<2>().expand([b, self.config.act_dim]),
            _ => unreachable!("a GaussianMlp has a log-std head or a log-std parameter"),
        };
        (mean, log_std)
    }

    /// The action the policy commits to when it acts alone: tanh μ (squashed) or μ clamped to
    /// [−1, 1].
    #[must_use]
    pub fn deterministic(&self, obs: Tensor<2>) -> Tensor<2> {
        let (mean, _) = self.forward(obs);
        if self.config.squash { tanh(mean) } else { mean.clamp(-1.0, 1.0) }
    }
}

/// A learnt temperature α = e^{log α} (SAC's and Online-DT's entropy weight), one parameter.
///
/// # Example
/// ```
/// let t = guro_train::baselines::nets::Temperature::new(0.1f64.ln(), &burn::tensor::Device::flex());
/// assert!((t.alpha() - 0.1).abs() < 1e-6);
/// ```
#[derive(Module, Debug)]
pub struct Temperature {
    log_alpha: Param<Tensor<1>>,
}

impl Temperature {
    /// A temperature starting at log α = `log_alpha`, on `device`.
    #[must_use]
    pub fn new(log_alpha: f64, device: &Device) -> Self {
        Self { log_alpha: Param::from_tensor(Tensor::from_data(TensorData::new(vec![log_alpha as f32], [1]), device)) }
    }

    /// α as a tensor of shape `[1]`, differentiable in log α.
    #[must_use]
    pub fn value(&self) -> Tensor<1> {
        self.log_alpha.val().exp()
    }

    /// α.
    #[must_use]
    pub fn alpha(&self) -> f64 {
        f64::from(values(self.log_alpha.val())[0]).exp()
    }
}

/// Σ_i log N(x_i; μ_i, σ_i²) over the last dimension: `[B, A] → [B]`.
#[must_use]
pub fn gaussian_log_prob(x: Tensor<2>, mean: Tensor<2>, log_std: Tensor<2>) -> Tensor<1> {
    let var = log_std.clone().mul_scalar(2.0).exp();
    let per_dim = (x - mean).powi_scalar(2).div(var.mul_scalar(2.0)).neg() - log_std - 0.5 * (2.0 * PI).ln();
    per_dim.sum_dim(1).squeeze_dim::<1>(1)
}

/// KL(N(μ₁, σ₁²) ‖ N(μ₂, σ₂²)) summed over the last dimension: `[B, A] → [B]`.
#[must_use]
pub fn gaussian_kl(mean1: Tensor<2>, log_std1: Tensor<2>, mean2: Tensor<2>, log_std2: Tensor<2>) -> Tensor<1> {
    let var1 = log_std1.clone().mul_scalar(2.0).exp();
    let var2 = log_std2.clone().mul_scalar(2.0).exp();
    let dm2 = (mean1 - mean2).powi_scalar(2);
    let per_dim = log_std2 - log_std1 + (var1 + dm2).div(var2.mul_scalar(2.0)) - 0.5;
    per_dim.sum_dim(1).squeeze_dim::<1>(1)
}

/// A [B, n] tensor from row-major `values`.
#[must_use]
pub fn matrix(values: Vec<f32>, rows: usize, device: &Device) -> Tensor<2> {
    let cols = values.len().checked_div(rows).unwrap_or(0);
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

/// A `[n]` tensor from `values`.
#[must_use]
pub fn vector(values: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = values.len();
    Tensor::from_data(TensorData::new(values, [n]), device)
}

/// The values of a tensor.
#[must_use]
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(log_std: LogStd, squash: bool) -> GaussianMlp {
        let c = GaussianMlpConfig {
            obs_dim: 3,
            act_dim: 2,
            hidden: vec![16, 16],
            activation: Activation::Tanh,
            init: Init::Orthogonal { output_gain: 0.01 },
            log_std,
            squash,
        };
        c.init(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0), &Device::flex())
    }

    #[test]
    fn the_log_std_head_stays_in_its_bounds() {
        let p = policy(LogStd::Head { min: -5.0, max: 2.0 }, true);
        let obs = matrix((0..30).map(|i| (i as f32 - 15.0) * 10.0).collect(), 10, &Device::flex());
        let (_, ls) = p.forward(obs.clone());
        assert!(values(ls).iter().all(|v| (-5.0..=2.0).contains(v)));
        assert!(values(p.deterministic(obs)).iter().all(|v| v.abs() <= 1.0));
    }

    #[test]
    fn a_free_log_std_is_the_same_for_every_state_and_starts_at_its_init() {
        let p = policy(LogStd::Free { init: -0.5 }, false);
        let (_, ls) = p.forward(matrix(vec![0.3; 12], 4, &Device::flex()));
        assert!(values(ls).iter().all(|&v| v == -0.5));
    }

    #[test]
    fn log_prob_and_kl_match_the_closed_forms() {
        let d = Device::flex();
        let (x, m, ls) = (matrix(vec![0.5, -1.0], 1, &d), matrix(vec![0.0, 0.0], 1, &d), matrix(vec![0.0, 1.0], 1, &d));
        let lp = values(gaussian_log_prob(x, m.clone(), ls.clone()))[0] as f64;
        let expected = -0.125 - (0.5 / (2f64).exp()) - 1.0 - (2.0 * PI).ln();
        assert!((lp - expected).abs() < 1e-5, "{lp} vs {expected}");
        let kl = values(gaussian_kl(m.clone(), ls.clone(), m.clone(), ls.clone()))[0];
        assert!(kl.abs() < 1e-6);
        let kl = values(gaussian_kl(m.clone(), ls.clone(), matrix(vec![1.0, 0.0], 1, &d), ls))[0];
        assert!((kl - 0.5).abs() < 1e-6);
    }
}
