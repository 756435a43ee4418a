//! A module's parameters (or gradients) as one flat vector, for the algorithms written in
//! vector form: TRPO's conjugate gradient and line search, and Polyak averaging of SAC's
//! target critics.

use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use guro_optim::params::{ParamTensors, flat_grads, flat_values};

use super::nets::values;

/// Where each parameter sits in a flat vector (parameters in `ParamId` order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    parts: Vec<(ParamId, usize)>,
}

impl Layout {
    /// The layout of `module`'s float parameters.
    #[must_use]
    pub fn of<M: Module>(module: &M) -> Self {
        Self { parts: flat_values(module).iter().map(|(id, t)| (*id, t.shape().num_elements())).collect() }
    }

    /// Total number of values.
    #[must_use]
    pub fn len(&self) -> usize {
        self.parts.iter().map(|(_, n)| n).sum()
    }

    /// Whether the module has no parameters.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Concatenates per-parameter tensors into one vector (zeros where one is missing).
    #[must_use]
    pub fn flatten(&self, tensors: &ParamTensors) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.len());
        for (id, n) in &self.parts {
            match tensors.get(id) {
                Some(t) => out.extend(values(t.clone())),
                None => out.extend(std::iter::repeat_n(0.0, *n)),
            }
        }
        out
    }

    /// Splits a flat vector back into per-parameter tensors on `device`.
    #[must_use]
    pub fn split(&self, flat: &[f32], device: &Device) -> ParamTensors {
        let mut out = ParamTensors::new();
        let mut at = 0;
        for (id, n) in &self.parts {
            out.insert(*id, Tensor::<1>::from_data(TensorData::new(flat[at..at + n].to_vec(), [*n]), device));
            at += n;
        }
        out
    }

    /// The parameters of `module` as one vector.
    #[must_use]
    pub fn params<M: Module>(&self, module: &M) -> Vec<f32> {
        self.flatten(&flat_values(module))
    }

    /// The gradient of `module`'s parameters in `grads` as one vector.
    #[must_use]
    pub fn grads<M: Module>(&self, module: &M, grads: &GradientsParams) -> Vec<f32> {
        self.flatten(&flat_grads(module, grads))
    }

    /// θ + `scale` · δ, on the module's own device (plain stays plain, trainable stays
    /// trainable).
    #[must_use]
    pub fn add<M: Module>(&self, module: M, delta: &[f32], scale: f64, device: &Device) -> M {
        let delta = self.split(delta, device);
        module.map(&mut Blend { other: &delta, keep: 1.0, take: scale })
    }
}

/// Polyak averaging θ' ← τ θ + (1 − τ) θ' of a target network `target` (a copy of `online`
/// with the same parameter ids) towards `online`; `target` stays on its device.
#[must_use]
pub fn polyak<M: Module>(target: M, online: &M, tau: f64) -> M {
    let on = flat_values(online);
    target.map(&mut Blend { other: &on, keep: 1.0 - tau, take: tau })
}

/// θ ← keep · θ + take · other (per parameter id; parameters without one are left alone).
struct Blend<'a> {
    other: &'a ParamTensors,
    keep: f64,
    take: f64,
}

impl ModuleMapper for Blend<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let tensor = match self.other.get(&id) {
            Some(o) => {
                let require_grad = tensor.is_require_grad();
                let trainable = tensor.device().is_autodiff();
                let dims = tensor.dims();
                let t = tensor.inner();
                let t = if self.keep == 1.0 { t } else { t.mul_scalar(self.keep) };
                let updated = t + o.clone().inner().reshape(dims).mul_scalar(self.take);
                let updated = if trainable { Tensor::from_inner(updated) } else { updated };
                if require_grad { updated.require_grad() } else { updated }
            }
            None => tensor,
        };
        Param::from_mapped_value(id, tensor, mapper)
    }
}

/// x · y.
#[must_use]
pub fn dot(x: &[f32], y: &[f32]) -> f64 {
    x.iter().zip(y).map(|(a, b)| f64::from(*a) * f64::from(*b)).sum()
}
