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

/// The parameter-wise mean of `current` and `earlier` — modules of the same structure and
/// parameter ids, such as copies of one model taken during training — as a module shaped like
/// `current`: θ̄ = θ + Σ_j (θ_j − θ) / (1 + m) over the m earlier copies, added oldest first.
/// This is stochastic weight averaging (Izmailov et al. 2018) over snapshots of a run.
/// Parameters an earlier copy lacks keep `current`'s value in its term.
///
/// # Example
/// ```
/// use burn::module::Module;
/// use burn::nn::LinearConfig;
/// use burn::tensor::Device;
/// use guro_optim::params::{add_scaled, flat_values, mean_weights};
///
/// let device = Device::flex();
/// let a = LinearConfig::new(2, 1).init(&device);
/// let step: guro_optim::params::ParamTensors =
///     flat_values(&a).into_iter().map(|(id, t)| (id, t.ones_like())).collect();
/// let b = add_scaled(a.clone(), &step, 2.0); // every weight of a, plus 2
/// let mean = mean_weights(b.clone(), &[&a]);
/// let (va, vm) = (flat_values(&a), flat_values(&mean));
/// for (id, t) in &va {
///     let diff = (vm[id].clone() - t.clone()).into_data().try_to_vec::<f32>().unwrap();
///     assert!(diff.iter().all(|d| (d - 1.0).abs() < 1e-6));
/// }
/// ```
#[must_use]
pub fn mean_weights<M: Module>(current: M, earlier: &[&M]) -> M {
    if earlier.is_empty() {
        return current;
    }
    let base = flat_values(&current);
    let scale = 1.0 / (1 + earlier.len()) as f64;
    earlier.iter().fold(current, |mean, m| {
        let delta: ParamTensors =
            flat_values(*m).into_iter().filter_map(|(id, t)| base.get(&id).map(|b| (id, t - b.clone()))).collect();
        add_scaled(mean, &delta, scale)
    })
}
