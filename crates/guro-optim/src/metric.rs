//! The diagonal Riemannian metric: a Gauss–Newton (sampled-action) estimate with an EMA.

use std::collections::BTreeMap;

use burn::module::ParamId;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::params::ParamTensors;

/// Settings of the metric (paper defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricConfig {
    /// Forgetting factor λ of the EMA (paper sweeps 0.9–0.999; default 0.99).
    pub forgetting: f64,
    /// ε added to ĝ⊙ĝ (paper: 1e-4).
    pub epsilon: f64,
}

impl Default for MetricConfig {
    fn default() -> Self {
        Self { forgetting: 0.99, epsilon: 1e-4 }
    }
}

/// Ḡ, one diagonal per parameter.
#[derive(Debug, Clone)]
pub struct DiagonalMetric {
    /// Settings.
    pub config: MetricConfig,
    ema: ParamTensors,
    updates: u64,
}

/// Summary numbers of the metric (for reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricStats {
    /// Smallest diagonal entry of Ḡ.
    pub min: f64,
    /// Largest diagonal entry of Ḡ.
    pub max: f64,
    /// Mean diagonal entry of Ḡ.
    pub mean: f64,
}

/// Eq. (`instantaneous_riemannian`): Ĝ = mT · diag(ĝ ĝᵀ + ε I) = mT · (ĝ ⊙ ĝ + ε), with mT the
/// number of unpadded action tokens.
#[must_use]
pub fn instantaneous_metric(g_hat: Tensor<1>, tokens: usize, epsilon: f64) -> Tensor<1> {
    g_hat.powi_scalar(2).add_scalar(epsilon).mul_scalar(tokens as f64)
}

/// Eq. (`ema_riemannian`): Ḡ_k = λ Ḡ_{k−1} + (1 − λ) Ĝ.
#[must_use]
pub fn ema_metric(previous: Tensor<1>, instantaneous: Tensor<1>, forgetting: f64) -> Tensor<1> {
    previous.mul_scalar(forgetting) + instantaneous.mul_scalar(1.0 - forgetting)
}

impl DiagonalMetric {
    /// An empty metric (Ḡ_0 = 0).
    #[must_use]
    pub fn new(config: MetricConfig) -> Self {
        Self { config, ema: BTreeMap::new(), updates: 0 }
    }

    /// Folds the sampled-action gradient ĝ (per parameter, flattened) into the EMA.
    pub fn update(&mut self, g_hat: &ParamTensors, tokens: usize) {
        for (id, g) in g_hat {
            let inst = instantaneous_metric(g.clone().detach(), tokens, self.config.epsilon);
            let prev = self.ema.remove(id).unwrap_or_else(|| inst.zeros_like());
            self.ema.insert(*id, ema_metric(prev, inst, self.config.forgetting));
        }
        self.updates += 1;
    }

    /// Ḡ of one parameter.
    #[must_use]
    pub fn get(&self, id: &ParamId) -> Option<Tensor<1>> {
        self.ema.get(id).cloned()
    }

    /// Ḡ^† ⊙ v: the elementwise pseudo-inverse applied to `v` (zero where Ḡ is zero).
    #[must_use]
    pub fn precondition(&self, v: &ParamTensors) -> ParamTensors {
        v.iter()
            .filter_map(|(id, t)| {
                let g = self.get(id)?;
                let zero = g.clone().equal_elem(0.0);
                let inv = g.mask_fill(zero.clone(), 1.0).recip().mask_fill(zero, 0.0);
                Some((*id, inv * t.clone()))
            })
            .collect()
    }

    /// Number of updates so far.
    #[must_use]
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The flattened diagonals, e.g. to save them (ParamId, values).
    #[must_use]
    pub fn state(&self) -> Vec<(ParamId, Vec<f32>)> {
        self.ema.iter().map(|(id, t)| (*id, t.to_data().try_to_vec::<f32>().unwrap_or_default())).collect()
    }

    /// Puts back a state taken with [`DiagonalMetric::state`] after `updates` updates (for
    /// resuming a run); the tensors are created on `device`.
    pub fn restore(&mut self, state: Vec<(ParamId, Vec<f32>)>, updates: u64, device: &burn::tensor::Device) {
        self.ema = state
            .into_iter()
            .map(|(id, v)| {
                let n = v.len();
                (id, Tensor::from_data(burn::tensor::TensorData::new(v, [n]), device))
            })
            .collect();
        self.updates = updates;
    }

    /// Min / max / mean over all diagonal entries.
    #[must_use]
    pub fn stats(&self) -> MetricStats {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for (id, _) in self.state() {
            if let Some(g) = self.get(&id) {
                for v in g.to_data().try_to_vec::<f32>().unwrap_or_default() {
                    let v = f64::from(v);
                    min = min.min(v);
                    max = max.max(v);
                    sum += v;
                    n += 1;
                }
            }
        }
        if n == 0 { MetricStats::default() } else { MetricStats { min, max, mean: sum / n as f64 } }
    }
}
