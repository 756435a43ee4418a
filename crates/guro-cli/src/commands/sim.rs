//! `guro sim`: one episode of the plain simulation under a scripted policy.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use guro_sim::mujoco_rs::prelude::MjtDisableBit;
use guro_sim::{EpisodeMetrics, LocomotionTask, Task, run_episode};
use serde::Serialize;
use serde_json::json;

use crate::cli::SimArgs;
use crate::policy::{Policy, PolicyKind};
use crate::report;
use guro_log::{EpisodeLog, Level, RunLog, RunMeta};

/// What `guro sim --json` prints.
#[derive(Debug, Serialize)]
pub struct SimReport {
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Policy.
    pub policy: PolicyKind,
    /// Requested episode length (s).
    pub seconds: f64,
    /// Simulated time actually run (s).
    pub sim_seconds: f64,
    /// Episode metrics.
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
    /// Wall-clock time (s).
    pub wall_s: f64,
    /// The MCAP log, if one was written.
    pub log: Option<String>,
}

/// Runs `guro sim`.
///
/// # Errors
/// Bad task or robot, unwritable log path (checked before simulating), I/O errors.
pub fn run(args: &SimArgs) -> Result<()> {
    let ep = &args.episode;
    let mut task =
        guro_train::build_task(&ep.task, ep.seed, ep.seconds, ep.robot.as_deref(), ep.task_config.as_deref())?;
    if args.policy == PolicyKind::Zero {
        let model = task.model_mut().context("model is shared")?;
        model.opt_mut().disableflags |= MjtDisableBit::mjDSBL_ACTUATION as i32;
    }
    let task = Arc::new(task);
    let meta = RunMeta {
        command: "sim".into(),
        task: task.name().into(),
        seed: ep.seed,
        config: json!({ "task": task.config(), "policy": args.policy, "seconds": ep.seconds, "robot": guro_train::robot_source(ep.robot.as_deref()).label() }),
    };
    let mut log = match &args.log {
        Some(path) => Some(RunLog::create(path, task.as_ref(), &meta)?),
        None => None,
    };
    let start = Instant::now();
    let metrics = simulate(&task, ep.seed, args.policy, log.as_mut())?;
    let wall_s = start.elapsed().as_secs_f64();
    let log_path = match log {
        Some(l) => Some(l.finish()?.display().to_string()),
        None => None,
    };
    let sim_seconds = metrics.length as f64 * task.ctrl_dt();
    let human = format!(
        "{} | policy {} | {:.2} s simulated in {:.3} s\nreturn {:.3}  mean reward {:.4}  progress {:.3} m  success {}  fell {}  length {}{}",
        task.name(),
        args.policy.name(),
        sim_seconds,
        wall_s,
        metrics.return_,
        metrics.mean_reward,
        metrics.progress_m,
        metrics.success,
        metrics.fell,
        metrics.length,
        log_path.as_ref().map(|p| format!("\nlog: {p}")).unwrap_or_default()
    );
    let report = SimReport {
        task: task.name().into(),
        seed: ep.seed,
        policy: args.policy,
        seconds: ep.seconds,
        sim_seconds,
        metrics,
        wall_s,
        log: log_path,
    };
    report::emit(&human, &report, args.json)
}

/// One episode (until the time limit or a fall) of `policy`, logged to `log` if given.
///
/// # Errors
/// Log write errors; the crawl policy refusing a robot model without the AlienGo's bodies.
pub fn simulate(
    task: &Arc<LocomotionTask>,
    seed: u64,
    policy: PolicyKind,
    log: Option<&mut RunLog>,
) -> Result<EpisodeMetrics> {
    let mut policy = Policy::new(policy, seed, task)?;
    let run = match log {
        Some(l) => {
            l.log(0, Level::Info, &format!("guro sim: task {} seed {seed}", task.name()))?;
            let extra = json!({ "task": task.name(), "seed": seed, "policy": policy.kind().name() });
            let mut observer = EpisodeLog::new(l, 0, extra);
            run_episode(task.as_ref(), seed, &mut policy, &mut [&mut observer])
        }
        None => run_episode(task.as_ref(), seed, &mut policy, &mut []),
    };
    Ok(run?.metrics)
}
