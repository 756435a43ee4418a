//! `guro train`: Algorithm 1 end to end (see `guro_train::algorithm`), or a baseline
//! (`guro_train::baselines`) through the same run folder.

use anyhow::Result;

use crate::cli::TrainArgs;
use crate::progress::BarMonitor;
use crate::report;
use guro_train::{TrainOptions, train};

/// Runs `guro train`. The first Ctrl-C finishes the write in progress, saves a resumable
/// checkpoint and exits; a second one exits at once.
///
/// # Errors
/// Bad configuration or task, unwritable run folder (before any work), corrupt checkpoint.
pub fn run(args: &TrainArgs) -> Result<()> {
    crate::progress::init_logging();
    let stop = crate::progress::stop_on_ctrl_c(
        "Ctrl-C: finishing the current step and saving a checkpoint (Ctrl-C again to quit now)",
        "second Ctrl-C: exiting without saving",
    );
    let opts = TrainOptions {
        task: args.task.clone().unwrap_or_default(),
        seed: args.seed,
        config: args.config.clone(),
        task_config: args.task_config.clone(),
        out: args.out.clone(),
        resume: args.resume.clone(),
        iterations: args.iterations.map(|n| n as usize),
        budget: (args.env_steps.is_some() || args.wall_seconds.is_some()).then(|| guro_train::Budget {
            env_steps: args.env_steps.unwrap_or(0),
            wall_s: args.wall_seconds.unwrap_or(0.0),
        }),
        overrides: None,
        optimizer: args.optimizer,
        algo: args.algo.into(),
        dataset: args.dataset.clone(),
    };
    let mut bar = BarMonitor::new(!args.json || std::io::IsTerminal::is_terminal(&std::io::stderr()));
    let s = train(&opts, &stop, &mut bar)?;
    let human = format!(
        "train {} | {} iterations | {} env steps | {} physics steps in all ({} in the planner) | {:.1} s (sim {:.1}, plan {:.1}, learn {:.1}, eval {:.1}){}\nrun folder: {}\ncheckpoint: {}{}",
        s.algo,
        s.iterations,
        s.env_steps,
        s.sim_steps_total,
        s.planner_steps,
        s.wall_s,
        s.timers.sim_s,
        s.timers.plan_s,
        s.timers.learn_s,
        s.timers.eval_s,
        s.final_eval.map_or(String::new(), |e| format!(
            "\nfinal eval: return {:.2}, mean reward {:.4} (behaviour {:.4}), success {:.0}%, fell {:.0}%, progress {:.2} m",
            e.mean_return,
            e.mean_reward,
            s.behaviour_mean_reward.unwrap_or(f64::NAN),
            100.0 * e.success_rate,
            100.0 * e.fell_rate,
            e.mean_progress_m
        )),
        s.run_dir,
        s.checkpoint.as_deref().unwrap_or("-"),
        if s.interrupted {
            format!("\ninterrupted: continue with guro train --resume {}", s.run_dir)
        } else {
            String::new()
        }
    );
    report::emit(&human, &s, args.json)
}
