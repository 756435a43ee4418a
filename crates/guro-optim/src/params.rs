//! Per-parameter tensors of a module, flattened and keyed by `ParamId`.

use std::collections::BTreeMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// One flat tensor per parameter.
pub type ParamTensors = BTreeMap<ParamId, Tensor<1>>;

struct Grads<'a> {
    grads: &'a GradientsParams,
    out: ParamTensors,
}

impl ModuleVisitor for Grads<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let n = g.shape().num_elements();
            self.out.insert(param.id, g.reshape([n]));
        }
    }
}

/// The gradient of every parameter of `module` found in `grads`, flattened.
#[must_use]
pub fn flat_grads<M: Module>(module: &M, grads: &GradientsParams) -> ParamTensors {
    let mut v = Grads { grads, out: BTreeMap::new() };
    module.visit(&mut v);
    v.out
}

struct Values {
    out: ParamTensors,
}

impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().detach();
        let n = t.shape().num_elements();
        self.out.insert(param.id, t.reshape([n]));
    }
}

/// The value of every float parameter of `module`, flattened and detached.
#[must_use]
pub fn flat_values<M: Module>(module: &M) -> ParamTensors {
    let mut v = Values { out: BTreeMap::new() };
    module.visit(&mut v);
    v.out
}

struct AddScaled<'a> {
    delta: &'a ParamTensors,
    scale: f64,
}

impl ModuleMapper for AddScaled<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let tensor = match self.delta.get(&id) {
            Some(d) => {
                let require_grad = tensor.is_require_grad();
                let dims = tensor.dims();
                let inner = tensor.inner();
                let updated = inner.clone() + d.clone().inner().reshape(dims).mul_scalar(self.scale);
                let t = Tensor::from_inner(updated);
                if require_grad { t.require_grad() } else { t }
            }
            None => tensor,
        };
        Param::from_mapped_value(id, tensor, mapper)
    }
}

/// θ + `scale` · δ for every parameter that has a δ; others unchanged.
#[must_use]
pub fn add_scaled<M: Module>(module: M, delta: &ParamTensors, scale: f64) -> M {
    module.map(&mut AddScaled { delta, scale })
}
