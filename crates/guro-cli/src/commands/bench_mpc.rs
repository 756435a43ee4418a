//! `guro bench mpc`: plan latency and the throughput of the sample rollouts.
//!
//! The planner drives the robot for `--steps` control steps; every plan is timed. The
//! rollout throughput (planning-model physics steps per second of planning) is set against a
//! bare `step()` loop on the planning model, on the same threads, in the same run.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use guro_mpc::Mppi;
use guro_sim::{Data, Task, World, new_data};
use rayon::prelude::*;
use serde::Serialize;

use crate::cli::BenchMpcArgs;
use crate::commands::mpc::mppi_config;
use crate::report::{self, median, percentile};

/// What `guro bench mpc --json` prints.
#[derive(Debug, Serialize)]
pub struct BenchMpcReport {
    /// Task.
    pub task: String,
    /// Threads.
    pub threads: usize,
    /// Samples K.
    pub samples: usize,
    /// Horizon T.
    pub horizon: usize,
    /// Iterations.
    pub iterations: usize,
    /// Planner physics steps per control step.
    pub planner_substeps: usize,
    /// Median plan time (ms).
    pub plan_ms_median: f64,
    /// 95th percentile plan time (ms).
    pub plan_ms_p95: f64,
    /// ctrl_dt / median plan time.
    pub realtime_factor: f64,
    /// Planning-model physics steps per second of rollout time (sample rollouts + prediction).
    pub rollout_steps_per_sec: f64,
    /// Bare `step()` on the planning model replaying the last plan's sample sequences, same
    /// threads, same run.
    pub raw_steps_per_sec: f64,
    /// rollout / raw.
    pub rollout_efficiency: f64,
    /// Median time per plan in each stage (ms): sampling, rollouts, update, prediction.
    pub profile_ms: guro_mpc::PlanTimings,
}

/// Runs `guro bench mpc`.
///
/// # Errors
/// Bad task or settings.
pub fn run(args: &BenchMpcArgs) -> Result<()> {
    let threads = args.threads.map_or_else(rayon::current_num_threads, |t| t as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let cfg = mppi_config(&args.mppi, args.seed)?;
    let task = Arc::new(guro_train::build_task(
        &args.task,
        args.seed,
        1e5,
        args.robot.as_deref(),
        args.task_config.as_deref(),
    )?);
    let report = pool.install(|| -> Result<BenchMpcReport> {
        let mut mppi = Mppi::new(task.clone(), cfg.clone())?;
        let mut world = World::new(task.as_ref(), args.seed, 0);
        let (mut ms, mut steps, mut secs) = (Vec::new(), 0u64, 0.0);
        let mut stages: [Vec<f64>; 4] = Default::default();
        for i in 0..=args.steps {
            let t0 = Instant::now();
            let plan = mppi.plan(world.data(), world.last_action())?;
            let dt = t0.elapsed().as_secs_f64();
            if i > 0 {
                ms.push(dt * 1e3);
                // the rollouts' own throughput: physics steps per second of rollout time
                steps += plan.physics_steps;
                secs += (plan.timings.rollout_ms + plan.timings.predict_ms) / 1e3;
                let t = plan.timings;
                for (v, x) in stages.iter_mut().zip([t.sample_ms, t.rollout_ms, t.update_ms, t.predict_ms]) {
                    v.push(x);
                }
            }
            let a = plan.action.clone();
            if world.step_no_reset(task.as_ref(), &a).done {
                world.reset(task.as_ref());
                mppi.reset();
            }
        }
        // Bare MuJoCo on the same motion: replay the last plan's sample sequences on the
        // planning model from the same start state (set state, set controls, step(); no noise,
        // no costs), the same total work per thread. Stepping a robot that merely stands would
        // flatter the baseline: resting contacts converge in one solver iteration, walking
        // ones do not.
        let mut datas: Vec<Data> = (0..threads).map(|_| new_data(mppi.model())).collect();
        let mut s = Vec::new();
        guro_sim::state::capture(world.data(), &mut s);
        mppi.plan(world.data(), world.last_action())?;
        let (sequences, act_dim, substeps) = (mppi.sample_actions(), task.act_dim(), mppi.substeps());
        let (horizon, samples) = (cfg.horizon, cfg.samples);
        let rollouts = (steps as usize / threads / (horizon * substeps)).max(1);
        let t0 = Instant::now();
        datas.par_iter_mut().enumerate().try_for_each(|(i, d)| -> Result<(), guro_sim::SimError> {
            for r in 0..rollouts {
                guro_sim::state::restore(d, &s)?;
                let k = (i * rollouts + r) % samples;
                for a in sequences[k * horizon * act_dim..(k + 1) * horizon * act_dim].chunks(act_dim) {
                    task.apply_action(d, a);
                    for _ in 0..substeps {
                        d.step();
                    }
                }
            }
            Ok(())
        })?;
        let raw = (rollouts * horizon * substeps * threads) as f64 / t0.elapsed().as_secs_f64();
        let rollout = steps as f64 / secs;
        let med = median(&ms);
        Ok(BenchMpcReport {
            task: task.name().into(),
            threads,
            samples: cfg.samples,
            horizon: cfg.horizon,
            iterations: cfg.iterations,
            planner_substeps: mppi.substeps(),
            plan_ms_median: med,
            plan_ms_p95: percentile(&ms, 95),
            realtime_factor: task.ctrl_dt() * 1e3 / med,
            rollout_steps_per_sec: rollout,
            raw_steps_per_sec: raw,
            rollout_efficiency: rollout / raw,
            profile_ms: guro_mpc::PlanTimings {
                sample_ms: median(&stages[0]),
                rollout_ms: median(&stages[1]),
                update_ms: median(&stages[2]),
                predict_ms: median(&stages[3]),
            },
        })
    })?;
    let human = format!(
        "bench mpc | {} | K {} T {} I {} | {} threads\nplan {:.2} ms median, {:.2} ms p95, realtime factor {:.2}\nrollouts {:.0} steps/s vs raw step() {:.0} steps/s ({:.3})\nprofile (median ms): sample {:.3}  rollouts {:.2}  update {:.3}  predict {:.2}",
        report.task,
        report.samples,
        report.horizon,
        report.iterations,
        report.threads,
        report.plan_ms_median,
        report.plan_ms_p95,
        report.realtime_factor,
        report.rollout_steps_per_sec,
        report.raw_steps_per_sec,
        report.rollout_efficiency,
        report.profile_ms.sample_ms,
        report.profile_ms.rollout_ms,
        report.profile_ms.update_ms,
        report.profile_ms.predict_ms
    );
    report::emit(&human, &report, args.json)
}
