//! Trains a tiny GuRO run from Rust code — Algorithm 1 without the `guro` binary — and then
//! lets the Decision Transformer act alone.
//!
//! ```text
//! cargo run --release -p guro-train --example tiny_run
//! ```
//!
//! The sizes are the smoke test's (a DT of 16 units, 8 MPPI samples, 0.2 s episodes): it shows
//! the API in seconds and learns nothing useful. Scale `TrainConfig` up for a real run, or use
//! [`guro_train::train`] to get a run folder with checkpoints, logs and plots.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use guro_train::{TrainConfig, Trainer, build_task};

fn main() -> Result<(), guro_train::TrainError> {
    // The task: the `flat` preset with 0.2 s episodes.
    let mut config = TrainConfig {
        iterations: 2,
        episode_seconds: 0.2,
        updates_per_iteration: 2,
        batch: 8,
        ..TrainConfig::default()
    };
    config.eval_every = 2;
    config.eval_episodes = 1;
    config.dt.context = 5;
    config.dt.d_model = 16;
    config.dt.n_layer = 1;
    config.dt.n_head = 1;
    config.dt.d_ff = 32;
    config.mppi.samples = 8;
    config.mppi.horizon = 5;
    config.mppi.knots = 3;
    config.validate()?;
    let task = Arc::new(build_task("flat", 0, config.episode_seconds, None, None)?);

    // Algorithm 1: each iteration rolls out MPPI, stores its trajectories and updates the DT.
    let mut trainer = Trainer::new(config, task, 0);
    let stop = AtomicBool::new(false);
    while trainer.progress.iteration < trainer.config.iterations {
        let Some(record) = trainer.iteration(&stop, None)? else { break };
        println!(
            "iteration {}: loss {:.3}, MPPI mean reward {:.3}, buffer {} steps{}",
            record.iteration,
            record.loss,
            record.mppi_mean_reward,
            record.buffer_steps,
            record.eval.map_or(String::new(), |e| format!(", DT alone: mean reward {:.3}", e.mean_reward)),
        );
    }

    // The DT acting alone on a held-out episode.
    let episodes = trainer.evaluate(None)?;
    println!("evaluation: {:?}", episodes[0]);
    Ok(())
}

#[test]
fn the_tiny_run_trains_and_evaluates() {
    main().unwrap();
}
