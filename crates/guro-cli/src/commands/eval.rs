//! `guro eval`: a trained Decision Transformer acting alone.

use anyhow::{Context, Result};
use burn::tensor::Device;
use guro_sim::{EpisodeMetrics, Task};
use serde::Serialize;
use serde_json::json;

use crate::cli::EvalArgs;
use crate::report;
use guro_log::{RunLog, RunMeta};
use guro_train::{ActionSpace, EVAL_SEED_BASE, EvalLog, EvalSummary, evaluate};

/// What `guro eval --json` prints.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    /// Task.
    pub task: String,
    /// The model file.
    pub checkpoint: String,
    /// Seed.
    pub seed: u64,
    /// Return-to-go target used.
    pub target_return: f64,
    /// Per-episode metrics.
    pub per_episode: Vec<EpisodeMetrics>,
    /// Aggregates.
    #[serde(flatten)]
    pub summary: EvalSummary,
    /// The MCAP log, if written.
    pub log: Option<String>,
}

/// Runs `guro eval`.
///
/// # Errors
/// Unknown task, unreadable or corrupt checkpoint (naming the file), a checkpoint whose sizes
/// do not fit the task, unwritable log path (checked before running).
pub fn run(args: &EvalArgs) -> Result<()> {
    let path = if args.checkpoint.is_dir() { args.checkpoint.join("model.ckpt") } else { args.checkpoint.clone() };
    let task = guro_train::build_task(&args.task, args.seed, args.seconds, None, args.task_config.as_deref())?;
    let device = Device::flex();
    let (model, meta) = guro_dt::checkpoint::load(&path, &device)?;
    if meta.config.state_dim != task.obs_dim() || meta.config.act_dim != task.act_dim() {
        anyhow::bail!(
            "'{}' was trained for observations of {} and actions of {}, but task '{}' has {} and {}",
            path.display(),
            meta.config.state_dim,
            meta.config.act_dim,
            task.name(),
            task.obs_dim(),
            task.act_dim()
        );
    }
    let target = args
        .target_return
        .or_else(|| meta.extra.get("target_return").and_then(serde_json::Value::as_f64))
        .unwrap_or(0.0);
    let gamma = meta.extra.get("gamma").and_then(serde_json::Value::as_f64).unwrap_or(0.99);
    let action_space = ActionSpace::of_checkpoint(&meta)
        .with_context(|| format!("'{}': bad action_space in the checkpoint metadata", path.display()))?;
    let mut log = match &args.log {
        Some(p) => Some(RunLog::create(
            p,
            &task,
            &RunMeta {
                command: "eval".into(),
                task: task.name().into(),
                seed: args.seed,
                config: json!({ "checkpoint": path.display().to_string(), "task": task.config(), "target_return": target }),
            },
        )?),
        None => None,
    };
    let seeds: Vec<u64> = (0..args.episodes).map(|i| EVAL_SEED_BASE + args.seed * 1_000_000 + i).collect();
    let mut clock = 0;
    let episodes = evaluate(
        &model,
        &meta.config,
        &meta.normalizer,
        &task,
        &seeds,
        target,
        gamma,
        action_space,
        &device,
        log.as_mut().map(|l| EvalLog { log: l, episodes: usize::MAX, clock_ns: &mut clock, extra: json!({}) }),
    )
    .with_context(|| format!("evaluating '{}'", path.display()))?;
    let log_path = match log {
        Some(l) => Some(l.finish()?.display().to_string()),
        None => None,
    };
    let summary = EvalSummary::of(&episodes);
    let report = EvalReport {
        task: task.name().into(),
        checkpoint: path.display().to_string(),
        seed: args.seed,
        target_return: target,
        per_episode: episodes,
        summary,
        log: log_path,
    };
    let human = format!(
        "eval | {} | {} | {} episodes\nmean return {:.2}  mean reward {:.4}  success {:.0}%  fell {:.0}%  progress {:.2} m{}",
        report.task,
        report.checkpoint,
        summary.episodes,
        summary.mean_return,
        summary.mean_reward,
        100.0 * summary.success_rate,
        100.0 * summary.fell_rate,
        summary.mean_progress_m,
        report.log.as_ref().map(|p| format!("\nlog: {p}")).unwrap_or_default()
    );
    report::emit(&human, &report, args.json)
}
