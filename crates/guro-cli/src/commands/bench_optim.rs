//! `guro bench optim`: convergence of the update rules on a synthetic imitation problem.
//!
//! The expert acts a = tanh(W s) + N(0, 0.1²) on random states (W fixed by the seed), so the
//! best achievable NLL per token is known: 12 · (½ ln(2π·0.01) + ½) ≈ −16.6 for the 12-D
//! action. A small Decision Transformer (d 64, 2 blocks, K 10, no dropout, so the curves show the
//! update rule rather than dropout noise) learns it from windows of the synthetic trajectories
//! with each optimiser; every `eval_every` iterations the NLL of a fixed held-out batch is
//! measured. The report gives, per variant, the iterations and wall time to reach
//! `--target-nll`, and the NLL after the last iteration.

use std::time::Instant;

use anyhow::Result;
use burn::tensor::Device;
use guro_dt::{DecisionTransformerConfig, Trajectory, sample_windows};
use guro_optim::{MetricConfig, Optimizer, OptimizerKind, TrustRegionConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::cli::BenchOptimArgs;
use crate::report;
use guro_train::dt_objective::DtBatch;

const SD: usize = 48;
const AD: usize = 12;

/// One optimiser variant of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    /// Short name (e.g. `riemannian+bias`).
    pub name: String,
    /// Update rule.
    pub kind: OptimizerKind,
    /// Metric settings (Riemannian only).
    pub metric: MetricConfig,
    /// Trust-region settings (Riemannian only).
    pub trust: TrustRegionConfig,
    /// Learning rate (Adam / SGD only).
    pub lr: f64,
}

/// The outcome of one variant.
#[derive(Debug, Clone, Serialize)]
pub struct ConvergenceResult {
    /// The variant.
    pub name: String,
    /// Iterations until the held-out NLL first reached the target (None: never).
    pub iters_to_target: Option<usize>,
    /// Wall time until then (s).
    pub wall_s_to_target: Option<f64>,
    /// Held-out NLL after the last iteration.
    pub final_nll: f64,
    /// Held-out NLL before the first iteration.
    pub initial_nll: f64,
    /// Median ms per iteration.
    pub iter_ms: f64,
    /// Fraction of iterations whose step was accepted (Riemannian; 1 for Adam/SGD).
    pub accepted_fraction: f64,
    /// (iteration, held-out NLL) every `eval_every` iterations.
    pub curve: Vec<(usize, f64)>,
}

/// What `guro bench optim --json` prints.
#[derive(Debug, Serialize)]
pub struct BenchOptimReport {
    /// Target NLL per token.
    pub target_nll: f64,
    /// Iterations per variant.
    pub iterations: usize,
    /// Windows per batch.
    pub batch: usize,
    /// Seed.
    pub seed: u64,
    /// The variants' results.
    pub results: Vec<ConvergenceResult>,
}

/// The variants compared: the paper's rule, each pitfall option alone, Adam and SGD at two
/// learning rates each from the paper's sweep range.
#[must_use]
pub fn variants() -> Vec<Variant> {
    let m = MetricConfig::default();
    // the paper's rule: a fixed re-initialised η_θ
    let t = TrustRegionConfig { trpo_initial_step: false, ..TrustRegionConfig::default() };
    let r = |name: &str, metric: MetricConfig, trust: TrustRegionConfig| Variant {
        name: name.into(),
        kind: OptimizerKind::Riemannian,
        metric,
        trust,
        lr: 0.0,
    };
    let e = |name: &str, kind, lr| Variant { name: name.into(), kind, metric: m, trust: t, lr };
    vec![
        r("riemannian", m, t),
        r("riemannian+trpo", m, TrustRegionConfig { trpo_initial_step: true, ..t }),
        r("riemannian+trpo-boundary", m, TrustRegionConfig { trpo_initial_step: true, adaptive_start: false, ..t }),
        e("adam-1e-4", OptimizerKind::Adam, 1e-4),
        e("adam-1e-3", OptimizerKind::Adam, 1e-3),
        e("sgd-1e-3", OptimizerKind::Sgd, 1e-3),
        e("sgd-1e-2", OptimizerKind::Sgd, 1e-2),
    ]
}

/// Synthetic expert trajectories: random states, a = tanh(W s) + N(0, 0.1²), reward −|a|².
/// The expert W comes from `expert_seed`, the states and noise from `data_seed`, so training
/// and held-out sets share one expert.
#[must_use]
pub fn synthetic_trajectories(n: usize, len: usize, expert_seed: u64, data_seed: u64) -> Vec<Trajectory> {
    let mut rng = ChaCha8Rng::seed_from_u64(expert_seed);
    let w: Vec<f32> = (0..SD * AD).map(|_| rng.random_range(-0.3..0.3)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(data_seed);
    let normal = rand_distr::Normal::new(0.0f32, 0.1).expect("valid normal");
    (0..n)
        .map(|_| {
            let states: Vec<f32> = (0..len * SD).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut actions = Vec::with_capacity(len * AD);
            let mut rewards = Vec::with_capacity(len);
            for s in states.chunks(SD) {
                let mut r = 0.0;
                for j in 0..AD {
                    let z: f32 = (0..SD).map(|i| s[i] * w[i * AD + j]).sum();
                    let a = z.tanh() + rng.sample(normal);
                    r -= a * a;
                    actions.push(a);
                }
                rewards.push(r);
            }
            Trajectory { states, actions, rewards, start_timestep: 0 }
        })
        .collect()
}

/// Runs one variant for `iterations` iterations.
fn run_variant(v: &Variant, args: &BenchOptimArgs, cfg: &DecisionTransformerConfig) -> ConvergenceResult {
    let expert = guro_train::mix(args.seed, 0x5EED, 0);
    let (train, held) =
        (synthetic_trajectories(64, 50, expert, args.seed), synthetic_trajectories(16, 50, expert, args.seed + 1));
    let plain = Device::flex();
    plain.seed(args.seed);
    let device = plain.autodiff();
    let mut model = cfg.init(&device);
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let eval_window = sample_windows(&held, 256, cfg.context, 0.99, cfg.max_timestep, &mut rng, &device);
    let eval_batch = DtBatch::new(&model, eval_window.clone(), &mut rng);
    let initial_nll = eval_batch.nll(&model);
    let dual = guro_train::OptimConfig::default().dual;
    let mut opt = Optimizer::new(v.kind, dual, v.metric, v.trust, v.lr);
    let (mut curve, mut times, mut accepted) = (vec![(0, initial_nll)], Vec::new(), 0usize);
    let (mut hit, mut hit_s, mut wall) = (None, None, 0.0);
    let n = args.iterations as usize;
    for i in 1..=n {
        let w = sample_windows(&train, 64, cfg.context, 0.99, cfg.max_timestep, &mut rng, &device);
        let t0 = Instant::now();
        let b = DtBatch::new(&model, w, &mut rng);
        let (m, rep) = opt.step(model, &b);
        model = m;
        let dt = t0.elapsed().as_secs_f64();
        wall += dt;
        times.push(dt * 1e3);
        accepted += usize::from(rep.accepted);
        if i % args.eval_every as usize == 0 || i == n {
            let nll = DtBatch::new(&model, eval_window.clone(), &mut rng).nll(&model);
            curve.push((i, nll));
            if hit.is_none() && nll <= args.target_nll {
                hit = Some(i);
                hit_s = Some(wall);
            }
        }
    }
    ConvergenceResult {
        name: v.name.clone(),
        iters_to_target: hit,
        wall_s_to_target: hit_s,
        final_nll: curve.last().map_or(f64::NAN, |c| c.1),
        initial_nll,
        iter_ms: report::median(&times),
        accepted_fraction: accepted as f64 / n as f64,
        curve,
    }
}

/// Runs `guro bench optim`.
///
/// # Errors
/// Unknown `--only` variant names.
pub fn run(args: &BenchOptimArgs) -> Result<()> {
    let cfg = DecisionTransformerConfig::new(SD, AD)
        .with_context(10)
        .with_d_model(64)
        .with_n_layer(2)
        .with_n_head(2)
        .with_d_ff(256)
        .with_dropout(0.0);
    let all = variants();
    let chosen: Vec<&Variant> = match &args.only {
        Some(names) => names
            .iter()
            .map(|n| {
                all.iter().find(|v| &v.name == n).ok_or_else(|| {
                    let valid: Vec<&str> = all.iter().map(|v| v.name.as_str()).collect();
                    anyhow::anyhow!("unknown variant '{n}'; expected one of: {}", valid.join(", "))
                })
            })
            .collect::<Result<_>>()?,
        None => all.iter().collect(),
    };
    let mut results = Vec::new();
    for v in chosen {
        let r = run_variant(v, args, &cfg);
        eprintln!(
            "{:<22} iters→target {:>6}  wall→target {:>8}  final NLL {:>8.3}  ({:.1} ms/iter, {:.0}% accepted)",
            r.name,
            r.iters_to_target.map_or("never".into(), |i| i.to_string()),
            r.wall_s_to_target.map_or("-".into(), |s| format!("{s:.1} s")),
            r.final_nll,
            r.iter_ms,
            100.0 * r.accepted_fraction
        );
        results.push(r);
    }
    let report = BenchOptimReport {
        target_nll: args.target_nll,
        iterations: args.iterations as usize,
        batch: 64,
        seed: args.seed,
        results,
    };
    report::emit("", &report, args.json)
}
