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
use guro_train::{EVAL_SEED_BASE, EvalLog, EvalSummary, References, TrainedPolicy};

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
    let task =
        Arc::new(guro_train::build_task(&args.task, args.seed, args.seconds, None, args.task_config.as_deref())?);
    let device = Device::flex();
    let seeds: Vec<u64> = (0..args.episodes).map(|i| EVAL_SEED_BASE + args.seed * 1_000_000 + i).collect();
    let trained = TrainedPolicy::load(&args.checkpoint, &device)?.with_target_return(args.target_return);
    trained.check_task(task.as_ref())?;
    let (path, target, space) = (trained.path().to_path_buf(), trained.target_return(), trained.action_space());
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
    let episodes = trained
        .evaluate(
            task.as_ref(),
            &seeds,
            &device,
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
        policy: trained.algo().to_string(),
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
