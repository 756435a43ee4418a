//! `guro bench sim`: the worlds pipeline against a bare `step()` loop on the same model.
//!
//! Both run the same worlds (same initial states, the standing control) on the same thread
//! pool; the pipeline also applies actions, computes observations, rewards, terminations and
//! resets. Repetitions alternate pipeline and raw loop, and medians are reported.

use std::time::Instant;

use anyhow::Result;
use guro_sim::{Data, Task, Worlds, make_task};
use rayon::prelude::*;
use serde::Serialize;

use crate::cli::BenchSimArgs;
use crate::report::{self, median};

/// What `guro bench sim --json` prints.
#[derive(Debug, Serialize)]
pub struct BenchSimReport {
    /// Task.
    pub task: String,
    /// Worlds.
    pub worlds: u64,
    /// Threads.
    pub threads: usize,
    /// Median physics steps per second of the whole pipeline (worlds, observations, rewards).
    pub physics_steps_per_sec: f64,
    /// Median physics steps per second of a bare `step()` loop on the same model and threads.
    pub raw_physics_steps_per_sec: f64,
    /// physics_steps_per_sec / raw_physics_steps_per_sec.
    pub pipeline_efficiency: f64,
    /// physics_steps_per_sec / threads.
    pub physics_steps_per_sec_per_thread: f64,
    /// Control steps per second (all worlds).
    pub control_steps_per_sec: f64,
    /// Median pipeline physics steps per second on one thread, measured in the same run.
    pub physics_steps_per_sec_1thread: f64,
    /// physics_steps_per_sec / physics_steps_per_sec_1thread.
    pub thread_scaling: f64,
    /// Per-repetition pipeline figures.
    pub pipeline_samples: Vec<f64>,
    /// Per-repetition raw figures.
    pub raw_samples: Vec<f64>,
    /// MuJoCo version.
    pub mujoco_version: &'static str,
}

/// Runs `guro bench sim`.
///
/// # Errors
/// Unknown task, thread pool errors.
pub fn run(args: &BenchSimArgs) -> Result<()> {
    let report = measure(args)?;
    let human = format!(
        "bench sim | task {} | {} worlds | {} threads\npipeline {:>12.0} physics steps/s ({:.0} per thread)\nraw step {:>12.0} physics steps/s\nefficiency {:.3} | 1 thread {:.0} physics steps/s | scaling {:.2}x",
        report.task,
        report.worlds,
        report.threads,
        report.physics_steps_per_sec,
        report.physics_steps_per_sec_per_thread,
        report.raw_physics_steps_per_sec,
        report.pipeline_efficiency,
        report.physics_steps_per_sec_1thread,
        report.thread_scaling
    );
    report::emit(&human, &report, args.json)
}

/// Measures the figures of `guro bench sim`.
///
/// # Errors
/// Unknown task, thread pool errors.
pub fn measure(args: &BenchSimArgs) -> Result<BenchSimReport> {
    let task = make_task(&args.task, args.seed)?;
    let threads = args.threads.map_or_else(rayon::current_num_threads, |t| t as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let n = args.worlds as usize;
    let control_steps = (args.seconds / task.ctrl_dt()).round().max(1.0) as usize;
    let substeps = task.substeps();
    let physics = (control_steps * substeps * n) as f64;
    let stand = vec![0.0; n * task.act_dim()];

    let mut worlds = Worlds::new(task.clone(), n, args.seed);
    let initial = worlds.snapshot();
    // The raw loop's worlds: the same initial states and controls, nothing else.
    let mut raw: Vec<Data> = (0..n).map(|i| worlds.world(i).data().clone()).collect();

    let (mut pipe_s, mut raw_s, mut one_s) = (Vec::new(), Vec::new(), Vec::new());
    let pipeline = |pool: &rayon::ThreadPool, worlds: &mut Worlds| -> Result<f64> {
        worlds.restore(&initial)?;
        let t = Instant::now();
        pool.install(|| -> Result<()> {
            for _ in 0..control_steps {
                worlds.step(&stand)?;
            }
            Ok(())
        })?;
        Ok(physics / t.elapsed().as_secs_f64())
    };
    // one untimed warm-up of each, then the timed repetitions, interleaved
    for rep in 0..=args.repeats {
        let pipe = pipeline(&pool, &mut worlds)?;
        let one = if threads > 1 { pipeline(&pool1, &mut worlds)? } else { pipe };

        for (d, w) in raw.iter_mut().zip(initial.iter()) {
            guro_sim::state::restore(d, &w.state)?;
        }
        let t = Instant::now();
        pool.install(|| {
            raw.par_iter_mut().for_each(|d| {
                for _ in 0..control_steps * substeps {
                    d.step();
                }
            });
        });
        let raw_rate = physics / t.elapsed().as_secs_f64();
        if rep > 0 {
            pipe_s.push(pipe);
            raw_s.push(raw_rate);
            one_s.push(one);
        }
    }
    let p = median(&pipe_s);
    let r = median(&raw_s);
    let p1 = median(&one_s);
    Ok(BenchSimReport {
        task: task.name().into(),
        worlds: args.worlds,
        threads,
        physics_steps_per_sec: p,
        raw_physics_steps_per_sec: r,
        pipeline_efficiency: p / r,
        physics_steps_per_sec_per_thread: p / threads as f64,
        control_steps_per_sec: p / substeps as f64,
        physics_steps_per_sec_1thread: p1,
        thread_scaling: p / p1,
        pipeline_samples: pipe_s,
        raw_samples: raw_s,
        mujoco_version: guro_sim::mujoco_version(),
    })
}
