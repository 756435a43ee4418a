//! `guro bench dt`: Decision Transformer training-iteration and inference latency.
//!
//! The default DT (K 20, d 128, 3 blocks, FF 512) with the AlienGo incline observation and
//! action sizes, batch 64, on synthetic trajectories; one training iteration is everything an
//! optimiser step costs in `guro train` with the default settings (reference policy and
//! sampled actions, forward, loss, backward, update, KL report; for Riemannian also the
//! sampled-action gradient and the KL line search), and the bare Adam step for comparison
//! with PyTorch figures.

use std::time::Instant;

use anyhow::Result;
use burn::module::Module;
use burn::tensor::Device;
use guro_dt::{Actor, DecisionTransformerConfig, ObsNormalizer, Trajectory, sample_windows};
use guro_optim::{Optimizer, OptimizerKind};
use guro_sim::Task;
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use serde_json::json;

use crate::cli::BenchDtArgs;
use crate::report::{self, median};
use guro_train::dt_objective::DtBatch;

/// What `guro bench dt --json` prints.
#[derive(Debug, Serialize)]
pub struct BenchDtReport {
    /// Trainable parameters.
    pub params: usize,
    /// Observation size (the incline task's).
    pub state_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Windows per batch.
    pub batch: usize,
    /// Context K.
    pub context: usize,
    /// Rayon threads available.
    pub threads: usize,
    /// Median ms per training iteration for each update rule.
    pub train_iter_ms: serde_json::Value,
    /// Median ms of the bare Adam step that PyTorch comparisons measure: forward, masked
    /// Gaussian NLL, backward, Adam update (no reference policy, entropy term or KL report).
    pub adam_core_ms: f64,
    /// Median ms of a forward pass over the batch (no gradients).
    pub forward_ms: f64,
    /// Median ms per action of the online actor (batch 1, full context).
    pub act_ms: f64,
    /// Timed iterations per figure.
    pub iterations: usize,
}

/// Runs `guro bench dt`.
///
/// # Errors
/// Task construction errors.
pub fn run(args: &BenchDtArgs) -> Result<()> {
    let task = guro_sim::make_task("incline", 0)?;
    let (sd, ad) = (task.obs_dim(), task.act_dim());
    let (batch, context, n) = (64usize, 20usize, args.iterations as usize);
    let cfg = DecisionTransformerConfig::new(sd, ad);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let trajs: Vec<Trajectory> = (0..32)
        .map(|_| Trajectory {
            states: (0..100 * sd).map(|_| rng.random_range(-1.0..1.0)).collect(),
            actions: (0..100 * ad).map(|_| rng.random_range(-1.0..1.0)).collect(),
            rewards: (0..100).map(|_| rng.random_range(-2.0..0.0)).collect(),
            start_timestep: 0,
        })
        .collect();
    let plain = Device::flex();
    plain.seed(args.seed);
    let device = plain.clone().autodiff();
    let mut train_ms = serde_json::Map::new();
    let mut params = 0;
    // the settings `guro train` runs with, and the Riemannian update with its line search
    // started at the trust-region boundary every time (`adaptive_start = false`)
    let defaults = guro_train::OptimConfig::default();
    let boundary = guro_train::OptimConfig {
        trust: guro_optim::TrustRegionConfig { adaptive_start: false, ..defaults.trust },
        ..defaults
    };
    for (key, kind, o) in [
        ("riemannian", OptimizerKind::Riemannian, &defaults),
        ("riemannian_boundary_start", OptimizerKind::Riemannian, &boundary),
        ("adam", OptimizerKind::Adam, &defaults),
        ("sgd", OptimizerKind::Sgd, &defaults),
    ] {
        let mut model = cfg.init(&device);
        params = model.num_params();
        let mut opt = Optimizer::new(kind, o.dual, o.metric, o.trust, o.lr);
        let mut times = Vec::new();
        for i in 0..=n {
            let w = sample_windows(&trajs, batch, context, 0.99, cfg.max_timestep, &mut rng, &device);
            let t0 = Instant::now();
            let b = DtBatch::new(&model, w, &mut rng);
            model = opt.step(model, &b).0;
            if i > 0 {
                times.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        train_ms.insert(key.to_string(), json!(median(&times)));
    }
    // the bare Adam step (the figure PyTorch users quote)
    let mut model = cfg.init(&device);
    let mut adam = burn::optim::AdamConfig::new().init();
    let mut core = Vec::new();
    for i in 0..=n {
        let w = sample_windows(&trajs, batch, context, 0.99, cfg.max_timestep, &mut rng, &device);
        let t0 = Instant::now();
        let mask = w.mask.clone().float();
        let nll = (model.forward(&w).log_prob(w.actions.clone()).neg() * mask.clone()).sum() / mask.sum();
        let grads = burn::optim::GradientsParams::from_grads(nll.backward(), &model);
        model = adam.step(1e-4, model, grads);
        if i > 0 {
            core.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    // inference on the plain device
    let model = cfg.init(&plain);
    let mut fwd = Vec::new();
    for i in 0..=n {
        let w = sample_windows(&trajs, batch, context, 0.99, cfg.max_timestep, &mut rng, &plain);
        let t0 = Instant::now();
        let p = model.forward(&w);
        let _ = p.mean.into_data();
        if i > 0 {
            fwd.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let mut actor = Actor::new(model, ObsNormalizer::identity(sd), &cfg, 0.0, &plain);
    let obs = vec![0.1; sd];
    let mut act = Vec::new();
    for i in 0..(context + 5 * n) {
        let t0 = Instant::now();
        let _ = actor.act(&obs, -1.0);
        if i >= context {
            act.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let report = BenchDtReport {
        params,
        state_dim: sd,
        act_dim: ad,
        batch,
        context,
        threads: rayon::current_num_threads(),
        train_iter_ms: serde_json::Value::Object(train_ms),
        adam_core_ms: median(&core),
        forward_ms: median(&fwd),
        act_ms: median(&act),
        iterations: n,
    };
    let human = format!(
        "bench dt | {} params | state {} act {} | batch {} context {}\ntrain iteration (median ms): {}\nbare Adam step (forward + NLL + backward + update) {:.1} ms\nforward {:.1} ms  act {:.2} ms",
        report.params,
        sd,
        ad,
        batch,
        context,
        report.train_iter_ms,
        report.adam_core_ms,
        report.forward_ms,
        report.act_ms
    );
    report::emit(&human, &report, args.json)
}
