//! `guro dataset`: records teacher (MPPI) episodes into a dataset file for offline learners
//! (Online-DT's pretraining: `guro train --algo odt --dataset F`).

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use guro_sim::Task;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::cli::DatasetArgs;
use crate::report;

/// What `guro dataset --json` prints.
#[derive(Debug, Serialize)]
pub struct DatasetReport {
    /// The file written.
    pub out: String,
    /// Task.
    pub task: String,
    /// Episodes recorded.
    pub episodes: usize,
    /// Control steps (rows).
    pub env_steps: u64,
    /// Every physics step spent (real simulation and planner).
    pub sim_steps_total: u64,
    /// Mean undiscounted episode return.
    pub mean_return: f64,
    /// Mean reward per step.
    pub mean_reward: f64,
    /// Episodes that ended in a fall.
    pub fell: usize,
    /// Wall-clock time (s).
    pub wall_s: f64,
}

/// Runs `guro dataset`.
///
/// # Errors
/// Bad task or settings, an output path that cannot be written (checked before recording),
/// planner errors.
pub fn run(args: &DatasetArgs) -> Result<()> {
    let ep = &args.episode;
    let cfg = crate::commands::mpc::mppi_config(&args.mppi, ep.seed)?;
    if !(args.gamma > 0.0 && args.gamma <= 1.0) {
        anyhow::bail!("--gamma {} is not a discount: expected a number in (0, 1]", args.gamma);
    }
    let task = Arc::new(guro_train::build_task(
        &ep.task,
        ep.seed,
        ep.seconds,
        ep.robot.as_deref(),
        ep.task_config.as_deref(),
    )?);
    // fail on an unwritable destination now, not after an hour of planning
    let (probe, _) = guro_log::atomic::open_atomic(&args.out)?;
    std::fs::remove_file(&probe).with_context(|| format!("cannot write next to '{}'", args.out.display()))?;
    let threads = args.threads.map_or_else(rayon::current_num_threads, |t| t as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let episodes = args.episodes as usize;
    let bar = if args.json && !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(episodes as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} episodes  {msg}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let dyn_task: Arc<dyn Task> = task.clone();
    let config = serde_json::to_value(task.config())?;
    let dataset = pool.install(|| {
        guro_train::dataset::record(&dyn_task, &cfg, episodes, ep.seed, args.gamma, config, |e, m| {
            bar.inc(1);
            bar.set_message(format!(
                "episode {} return {:.2} ({:.3}/step){}",
                e + 1,
                m.return_,
                m.mean_reward,
                if m.fell { " fell" } else { "" }
            ));
        })
    })?;
    bar.finish_and_clear();
    dataset.save(&args.out)?;
    let n = dataset.episodes.len().max(1) as f64;
    let total: f64 = dataset.episodes.iter().map(guro_train::DatasetEpisode::return_).sum();
    let report = DatasetReport {
        out: args.out.display().to_string(),
        task: task.name().into(),
        episodes: dataset.episodes.len(),
        env_steps: dataset.meta.env_steps,
        sim_steps_total: dataset.meta.sim_steps_total,
        mean_return: total / n,
        mean_reward: total / dataset.meta.env_steps.max(1) as f64,
        fell: dataset.episodes.iter().filter(|e| e.fell).count(),
        wall_s: start.elapsed().as_secs_f64(),
    };
    let human = format!(
        "dataset | {} | {} episodes, {} steps ({} fell) | mean return {:.2}, mean reward {:.4} | {} physics steps | {:.1} s\nwritten: {}",
        report.task,
        report.episodes,
        report.env_steps,
        report.fell,
        report.mean_return,
        report.mean_reward,
        report.sim_steps_total,
        report.wall_s,
        report.out
    );
    report::emit(&human, &report, args.json)
}
