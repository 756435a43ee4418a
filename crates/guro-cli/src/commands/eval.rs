//! `guro eval`: a trained policy acting alone — GuRO's Decision Transformer (`model.ckpt`) or a
//! baseline's MLP (`policy.ckpt`), recognised by the file's header.

use std::sync::Arc;

use anyhow::{Context, Result};
use burn::tensor::Device;
use guro_sim::{EpisodeMetrics, Task};
use serde::Serialize;
use serde_json::json;

use crate::cli::EvalArgs;
use crate::report;
use guro_log::{RunLog, RunMeta};
use guro_train::baselines::policy::{evaluate_policy, is_policy_file, load_policy};
use guro_train::{ActionSpace, EVAL_SEED_BASE, EvalLog, EvalSummary, References, evaluate};

/// What `guro eval --json` prints.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    /// Task.
    pub task: String,
    /// The model file.
    pub checkpoint: String,
    /// What the checkpoint holds: `dt` (GuRO), `sac` or `trpo`.
    pub policy: String,
    /// Seed.
    pub seed: u64,
    /// Return-to-go target used (Decision Transformers only).
    pub target_return: Option<f64>,
    /// Per-episode metrics.
    pub per_episode: Vec<EpisodeMetrics>,
    /// Aggregates.
    #[serde(flatten)]
    pub summary: EvalSummary,
    /// The references on the same episodes — the action space's zero output and the teacher
    /// (MPPI defaults) — and the policy's learning fraction; absent with `--no-references`.
    pub references: Option<References>,
    /// The MCAP log, if written.
    pub log: Option<String>,
}

/// Runs `guro eval`.
///
/// # Errors
/// Unknown task, unreadable or corrupt checkpoint (naming the file), a checkpoint whose sizes
/// do not fit the task, unwritable log path (checked before running).
pub fn run(args: &EvalArgs) -> Result<()> {
    let path = match &args.checkpoint {
        d if d.is_dir() && d.join("policy.ckpt").is_file() => d.join("policy.ckpt"),
        d if d.is_dir() => d.join("model.ckpt"),
        p => p.clone(),
    };
    let task =
        Arc::new(guro_train::build_task(&args.task, args.seed, args.seconds, None, args.task_config.as_deref())?);
    let device = Device::flex();
    let seeds: Vec<u64> = (0..args.episodes).map(|i| EVAL_SEED_BASE + args.seed * 1_000_000 + i).collect();
    let (policy, target, space, evaluation): (String, Option<f64>, ActionSpace, Box<Evaluation<'_>>) =
        if is_policy_file(&path) {
            let (net, meta) = load_policy(&path, &device)?;
            check_sizes(&path, (meta.config.obs_dim, meta.config.act_dim), task.as_ref())?;
            let (algo, space) = (meta.algo.clone(), meta.action_space);
            let run = move |task: &dyn Task, seeds: &[u64], log: Option<EvalLog<'_>>| {
                evaluate_policy(&net, &meta, task, seeds, &device, log)
            };
            (algo, None, space, Box::new(run))
        } else {
            let (model, mut meta) = guro_dt::checkpoint::load(&path, &device)?;
            if let Some(k) = meta.extra.get("eval_context").and_then(serde_json::Value::as_u64) {
                // Online-DT acts with a shorter context than it was trained with
                meta.config.context = k as usize;
            }
            check_sizes(&path, (meta.config.state_dim, meta.config.act_dim), task.as_ref())?;
            let target = args
                .target_return
                .or_else(|| meta.extra.get("target_return").and_then(serde_json::Value::as_f64))
                .unwrap_or(0.0);
            let gamma = meta.extra.get("gamma").and_then(serde_json::Value::as_f64).unwrap_or(0.99);
            let action_space = ActionSpace::of_checkpoint(&meta)
                .with_context(|| format!("'{}': bad action_space in the checkpoint metadata", path.display()))?;
            let name = meta.extra.get("algo").and_then(serde_json::Value::as_str).unwrap_or("dt").to_string();
            let run = move |task: &dyn Task, seeds: &[u64], log: Option<EvalLog<'_>>| {
                evaluate(&model, &meta.config, &meta.normalizer, task, seeds, target, gamma, action_space, &device, log)
            };
            (name, Some(target), action_space, Box::new(run))
        };
    let mut log = match &args.log {
        Some(p) => Some(RunLog::create(
            p,
            task.as_ref(),
            &RunMeta {
                command: "eval".into(),
                task: task.name().into(),
                seed: args.seed,
                config: json!({ "checkpoint": path.display().to_string(), "task": task.config(), "target_return": target }),
            },
        )?),
        None => None,
    };
    let mut clock = 0;
    let episodes = evaluation(
        task.as_ref(),
        &seeds,
        log.as_mut().map(|l| EvalLog { log: l, episodes: usize::MAX, clock_ns: &mut clock, extra: json!({}) }),
    )
    .with_context(|| format!("evaluating '{}'", path.display()))?;
    let log_path = match log {
        Some(l) => Some(l.finish()?.display().to_string()),
        None => None,
    };
    let summary = EvalSummary::of(&episodes);
    let references = if args.no_references {
        None
    } else {
        let shared: Arc<dyn Task> = task.clone();
        Some(
            References::measure(&shared, &seeds, space, &guro_mpc::MppiConfig::default(), &summary)
                .context("running the reference policies (--no-references skips them)")?,
        )
    };
    let report = EvalReport {
        task: task.name().into(),
        checkpoint: path.display().to_string(),
        policy,
        seed: args.seed,
        target_return: target,
        per_episode: episodes,
        summary,
        references,
        log: log_path,
    };
    let human = format!(
        "eval | {} | {} ({}) | {} episodes\nmean return {:.2}  mean reward {:.4}  success {:.0}%  fell {:.0}%  progress {:.2} m{}{}",
        report.task,
        report.checkpoint,
        report.policy,
        summary.episodes,
        summary.mean_return,
        summary.mean_reward,
        100.0 * summary.success_rate,
        100.0 * summary.fell_rate,
        summary.mean_progress_m,
        report.references.map_or(String::new(), |r| format!(
            "\nreferences on the same episodes: free ({space:?} space, zero output) {:.4}, teacher (MPPI) {:.4}; learning fraction {}",
            r.free.mean_reward,
            r.teacher.mean_reward,
            r.learning_fraction.map_or("undefined (the teacher does no better than the free gait)".into(), |f| format!("{f:.2}"))
        )),
        report.log.as_ref().map(|p| format!("\nlog: {p}")).unwrap_or_default()
    );
    report::emit(&human, &report, args.json)
}

/// An evaluation of a loaded policy: the task, the world seeds, the log.
type Evaluation<'a> =
    dyn FnOnce(&dyn Task, &[u64], Option<EvalLog<'_>>) -> guro_train::Result<Vec<EpisodeMetrics>> + 'a;

/// A checkpoint whose observation and action sizes are not the task's is an error naming both.
fn check_sizes(path: &std::path::Path, (obs, act): (usize, usize), task: &dyn Task) -> Result<()> {
    if obs != task.obs_dim() || act != task.act_dim() {
        anyhow::bail!(
            "'{}' was trained for observations of {obs} and actions of {act}, but task '{}' has {} and {}",
            path.display(),
            task.name(),
            task.obs_dim(),
            task.act_dim()
        );
    }
    Ok(())
}
