//! The optimiser on a tiny Gaussian policy: equation arithmetic, the KL bound, rejected steps,
//! the dual, and convergence of all three update rules on a synthetic imitation problem.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor, TensorData};
use guro_dt::GaussianPolicy;
use guro_optim::params::flat_values;
use guro_optim::{
    DiagonalMetric, EntropyDual, MetricConfig, Optimizer, OptimizerKind, PolicyObjective, TrustRegionConfig,
    ema_metric, instantaneous_metric,
};
use rand::{RngExt, SeedableRng};

#[derive(Module, Debug)]
struct TinyPolicy {
    mean: Linear,
    log_std: Param<Tensor<1>>,
}

const SD: usize = 4;
const AD: usize = 2;

impl TinyPolicy {
    fn new(device: &Device) -> Self {
        Self { mean: LinearConfig::new(SD, AD).init(device), log_std: Param::from_tensor(Tensor::zeros([AD], device)) }
    }

    /// [N, 1, A] Gaussians.
    fn policy(&self, states: Tensor<2>) -> GaussianPolicy {
        let n = states.dims()[0];
        let mean = self.mean.forward(states).reshape([n, 1, AD]);
        let log_std = self.log_std.val().reshape([1, 1, AD]).repeat_dim(0, n);
        GaussianPolicy { mean, log_std }
    }
}

/// A batch: states, expert actions, actions sampled from the current policy, and the
/// (detached) reference policy.
struct Batch {
    states: Tensor<2>,
    actions: Tensor<3>,
    sampled: Tensor<3>,
    reference: GaussianPolicy,
}

impl Batch {
    fn new(model: &TinyPolicy, states: Tensor<2>, actions: Tensor<3>, rng: &mut rand_chacha::ChaCha8Rng) -> Self {
        let p = model.policy(states.clone());
        let reference = GaussianPolicy { mean: p.mean.detach(), log_std: p.log_std.detach() };
        let sampled = reference.sample(rng).detach();
        Self { states, actions, sampled, reference }
    }
}

impl PolicyObjective<TinyPolicy> for Batch {
    fn mean_entropy(&self, m: &TinyPolicy) -> f64 {
        m.policy(self.states.clone()).entropy().mean().into_scalar::<f32>() as f64
    }
    fn sampled_nll(&self, m: &TinyPolicy) -> Tensor<1> {
        m.policy(self.states.clone()).log_prob(self.sampled.clone()).mean().neg()
    }
    fn loss(&self, m: &TinyPolicy, alpha: f64, target: f64) -> Tensor<1> {
        let p = m.policy(self.states.clone());
        (p.log_prob(self.actions.clone()).neg() + (p.entropy().neg().add_scalar(target)).mul_scalar(alpha)).mean()
    }
    fn kl_from_reference(&self, m: &TinyPolicy) -> f64 {
        self.reference.kl(&m.policy(self.states.clone())).mean().into_scalar::<f32>() as f64
    }
    fn tokens(&self) -> usize {
        self.states.dims()[0]
    }
}

/// Expert: a = tanh(W s) + N(0, 0.1²).
fn data(n: usize, seed: u64, device: &Device) -> (Tensor<2>, Tensor<3>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let w: Vec<f32> = (0..SD * AD).map(|_| rng.random_range(-1.0..1.0)).collect();
    let s: Vec<f32> = (0..n * SD).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut a = Vec::with_capacity(n * AD);
    for row in s.chunks(SD) {
        for j in 0..AD {
            let z: f32 = (0..SD).map(|i| row[i] * w[i * AD + j]).sum();
            let noise: f32 = (0..12).map(|_| rng.random_range(0.0f32..1.0)).sum::<f32>() - 6.0;
            a.push(z.tanh() + 0.1 * noise);
        }
    }
    (Tensor::from_data(TensorData::new(s, [n, SD]), device), Tensor::from_data(TensorData::new(a, [n, 1, AD]), device))
}

fn nll(m: &TinyPolicy, s: &Tensor<2>, a: &Tensor<3>) -> f64 {
    m.policy(s.clone()).log_prob(a.clone()).mean().neg().into_scalar::<f32>() as f64
}

#[test]
fn metric_and_ema_arithmetic_match_hand_computation() {
    let device = Device::flex();
    let g = Tensor::<1>::from_floats([0.5, -2.0, 0.0], &device);
    // Ĝ = mT (ĝ² + ε) with mT = 10, ε = 0.01
    let inst = instantaneous_metric(g.clone(), 10, 0.01).into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(inst, vec![10.0 * (0.25 + 0.01), 10.0 * (4.0 + 0.01), 10.0 * 0.01]);
    let prev = Tensor::<1>::from_floats([1.0, 1.0, 1.0], &device);
    let ema =
        ema_metric(prev, Tensor::from_floats([2.6, 40.1, 0.1], &device), 0.9).into_data().try_to_vec::<f32>().unwrap();
    let expected = [0.9 + 0.1 * 2.6, 0.9 + 0.1 * 40.1, 0.9 + 0.1 * 0.1];
    for (x, e) in ema.iter().zip(expected) {
        assert!((f64::from(*x) - e).abs() < 1e-6);
    }
    // through DiagonalMetric on a module's parameters: Ḡ_1 = (1−λ) Ĝ_1 from Ḡ_0 = 0
    let model = TinyPolicy::new(&device);
    let ids = flat_values(&model);
    let g_hat: guro_optim::params::ParamTensors =
        ids.iter().map(|(id, t)| (*id, t.ones_like().mul_scalar(0.5))).collect();
    let mut metric = DiagonalMetric::new(MetricConfig { forgetting: 0.9, epsilon: 1e-4 });
    metric.update(&g_hat, 8);
    let id = ids.keys().next().unwrap();
    let v = metric.get(id).unwrap().into_data().try_to_vec::<f32>().unwrap();
    let one = 0.1 * 8.0 * (0.25 + 1e-4);
    assert!(v.iter().all(|&x| (f64::from(x) - one).abs() < 1e-6), "{v:?}");
    metric.update(&g_hat, 8);
    let v = metric.get(id).unwrap().into_data().try_to_vec::<f32>().unwrap();
    assert!(v.iter().all(|&x| (f64::from(x) - (0.9 * one + one)).abs() < 1e-6));
}

#[test]
fn the_dual_raises_alpha_below_the_entropy_bound_and_lowers_it_above() {
    let mut d = EntropyDual::new(0.2, 0.1, -2.0);
    let a0 = d.alpha();
    assert!(d.update(-0.5) > a0);
    let a1 = d.alpha();
    assert!(d.update(1.5) < a1);
    // exact arithmetic of the update
    let mut d = EntropyDual::new(0.2, 0.1, -1.0);
    d.update(0.7);
    assert!((d.beta - (-1.0 - 0.1 * (-1.0f64).exp() * 0.5)).abs() < 1e-15);
}

#[test]
fn the_dual_is_projected_onto_alpha_max_and_leaves_it_once_the_bound_is_met() {
    // far below the bound: Eq. (dual) alone passes α = 1 within a few hundred updates ...
    let mut free = EntropyDual::new(0.2, 1e-3, 0.1f64.ln()).with_max_alpha(f64::INFINITY);
    let mut held = EntropyDual::new(0.2, 1e-3, 0.1f64.ln());
    let mut crossed = None;
    for k in 0..2_000 {
        free.update(-18.0);
        held.update(-18.0);
        assert!(held.alpha() <= held.max_alpha * (1.0 + 1e-12), "update {k}: α = {}", held.alpha());
        if crossed.is_none() && free.alpha() > 1.0 {
            crossed = Some(k);
        }
    }
    assert!(crossed.is_some(), "the unprojected dual stayed below 1: α = {}", free.alpha());
    // ... the projected one sits at α_max, and comes down as soon as the entropy is above δ_H
    assert!((held.alpha() - EntropyDual::DEFAULT_MAX_ALPHA).abs() < 1e-12);
    assert!(held.update(1.0) < EntropyDual::DEFAULT_MAX_ALPHA);
}

#[test]
fn every_accepted_step_keeps_the_batch_kl_within_the_bound() {
    // the paper's rule, and the TRPO-style initial step √(2δ_KL / dᵀḠd)
    for (trpo, min_accepted) in [(false, 1), (true, 20)] {
        let device = Device::flex().autodiff();
        let (s, a) = data(256, 1, &device);
        let mut model = TinyPolicy::new(&device);
        let trust = TrustRegionConfig { initial_step: 1.0, trpo_initial_step: trpo, ..Default::default() };
        let mut opt = Optimizer::new(
            OptimizerKind::Riemannian,
            EntropyDual::new(0.2, 1e-3, 0.1f64.ln()),
            MetricConfig::default(),
            trust,
            0.0,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut accepted = 0;
        for _ in 0..25 {
            let batch = Batch::new(&model, s.clone(), a.clone(), &mut rng);
            let before = model.clone();
            let (m, r) = opt.step(model, &batch);
            model = m;
            if r.accepted {
                accepted += 1;
                assert!(r.kl <= 0.01 + 1e-9, "accepted step with KL {}", r.kl);
                // and the KL really is that of the new model against the old one
                assert!((batch.kl_from_reference(&model) - r.kl).abs() < 1e-9);
                // the step lowered the loss it was taken on (the paper's monotonic improvement)
                let loss = |m: &TinyPolicy| batch.kl_and_loss(m, r.alpha, 0.2).1;
                assert!(loss(&model) < loss(&before), "accepted step raised L: {} -> {}", loss(&before), loss(&model));
            }
        }
        // with Ḡ_0 = 0 and η_θ re-initialised, early iterations can exhaust the backtracks
        assert!(accepted >= min_accepted, "trpo {trpo}: only {accepted} of 25 steps accepted");
    }
}

#[test]
fn a_rejected_step_leaves_every_parameter_bitwise_unchanged() {
    let device = Device::flex().autodiff();
    let (s, a) = data(64, 3, &device);
    let model = TinyPolicy::new(&device);
    let before: Vec<Vec<f32>> =
        flat_values(&model).values().map(|t| t.to_data().try_to_vec::<f32>().unwrap()).collect();
    // a huge first step, no room to shrink: every try exceeds δ_KL
    let trust = TrustRegionConfig {
        initial_step: 1e6,
        contraction: 0.99,
        max_backtracks: 3,
        max_kl: 1e-12,
        trpo_initial_step: false,
        ..Default::default()
    };
    let mut opt = Optimizer::new(
        OptimizerKind::Riemannian,
        EntropyDual::new(0.2, 1e-3, 0.1f64.ln()),
        MetricConfig::default(),
        trust,
        0.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let batch = Batch::new(&model, s, a, &mut rng);
    let (model, report) = opt.step(model, &batch);
    assert!(!report.accepted);
    assert_eq!(report.backtracks, 3);
    let after: Vec<Vec<f32>> = flat_values(&model).values().map(|t| t.to_data().try_to_vec::<f32>().unwrap()).collect();
    assert_eq!(before, after);
}

/// Iterations until the NLL on the data falls below `target` (or `max`), for one update rule.
fn iterations_to(kind: OptimizerKind, target: f64, max: usize) -> (usize, f64, f64) {
    let device = Device::flex().autodiff();
    let (s, a) = data(256, 5, &device);
    let mut model = TinyPolicy::new(&device);
    let start = nll(&model, &s, &a);
    let trust = TrustRegionConfig { initial_step: 1.0, trpo_initial_step: false, ..Default::default() };
    let lr = if kind == OptimizerKind::Adam { 1e-2 } else { 5e-2 };
    let mut opt = Optimizer::new(kind, EntropyDual::new(-5.0, 1e-3, -5.0), MetricConfig::default(), trust, lr);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    for k in 1..=max {
        let batch = Batch::new(&model, s.clone(), a.clone(), &mut rng);
        model = opt.step(model, &batch).0;
        let v = nll(&model, &s, &a);
        if v < target {
            return (k, start, v);
        }
    }
    (max, start, nll(&model, &s, &a))
}

#[test]
fn all_three_update_rules_reduce_the_nll_on_synthetic_imitation() {
    for kind in [OptimizerKind::Riemannian, OptimizerKind::Adam, OptimizerKind::Sgd] {
        let (k, start, end) = iterations_to(kind, 1.0, 300);
        println!("{kind:?}: NLL {start:.3} → {end:.3} in {k} iterations (target 1.0)");
        assert!(end < start - 0.3, "{kind:?} did not reduce the NLL: {start} → {end}");
    }
}

/// `steps` Riemannian updates with the TRPO initial step; with `restart_at = Some(k)` the
/// optimiser is rebuilt from its [`Optimizer::state`] after `k` of them, as `--resume` does.
/// Returns the total backtracks, the step sizes and the final parameters.
fn trpo_run(
    mut model: TinyPolicy,
    adaptive: bool,
    steps: usize,
    restart_at: Option<usize>,
) -> (usize, Vec<f64>, Vec<Vec<f32>>) {
    let device = Device::flex().autodiff();
    let (s, a) = data(256, 7, &device);
    let trust = TrustRegionConfig { trpo_initial_step: true, adaptive_start: adaptive, ..Default::default() };
    let build = || {
        Optimizer::new(
            OptimizerKind::Riemannian,
            EntropyDual::new(0.2, 1e-3, 0.1f64.ln()),
            MetricConfig::default(),
            trust,
            0.0,
        )
    };
    let mut opt = build();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let (mut backtracks, mut sizes) = (0, Vec::new());
    for k in 0..steps {
        if restart_at == Some(k) {
            let state = opt.state().unwrap();
            opt = build().load_state(state, &device).unwrap();
        }
        let batch = Batch::new(&model, s.clone(), a.clone(), &mut rng);
        let (m, r) = opt.step(model, &batch);
        model = m;
        assert!(r.accepted && r.kl <= 0.01 + 1e-9, "step {k}: {r:?}");
        backtracks += r.backtracks;
        sizes.push(r.step_size);
    }
    (backtracks, sizes, flat_values(&model).values().map(|t| t.to_data().try_to_vec::<f32>().unwrap()).collect())
}

#[test]
fn the_adaptive_start_backtracks_less_and_resumes_exactly_from_its_state() {
    let init = TinyPolicy::new(&Device::flex().autodiff());
    let (boundary, boundary_sizes, _) = trpo_run(init.clone(), false, 20, None);
    let (adaptive, adaptive_sizes, params) = trpo_run(init.clone(), true, 20, None);
    println!("backtracks over 20 updates: boundary start {boundary}, adaptive start {adaptive}");
    println!("step sizes: boundary {boundary_sizes:?}\nadaptive {adaptive_sizes:?}");
    assert!(adaptive < boundary, "adaptive start {adaptive} backtracks, boundary start {boundary}");
    // the state carries the start: a rebuilt optimiser continues bit for bit
    let (resumed, resumed_sizes, resumed_params) = trpo_run(init, true, 20, Some(9));
    assert_eq!((resumed, resumed_sizes), (adaptive, adaptive_sizes));
    assert_eq!(resumed_params, params);
}
