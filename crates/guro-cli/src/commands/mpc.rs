//! `guro mpc`: MPPI alone drives the robot on the real simulation.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Result;
use guro_mpc::{Mppi, MppiConfig, Plan, Planner, RealtimePlanner};
use guro_sim::{BoxError, Controller, EpisodeMetrics, LocomotionTask, Observer, Task, World, run_episode};
use serde::Serialize;
use serde_json::{Value, json};

use crate::cli::{MpcArgs, MppiFlags};
use crate::report::{self, median, percentile};
use guro_log::{EpisodeLog, Level, RunLog, RunMeta, ns};

/// What `guro mpc --json` prints.
#[derive(Debug, Serialize)]
pub struct MpcReport {
    /// Task.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Requested episode length (s).
    pub seconds: f64,
    /// Episode metrics.
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
    /// Mean forward velocity over the episode: progress / simulated time (m/s).
    pub mean_vx: f64,
    /// Median planning time per control step (ms); with `--realtime`, per plan.
    pub plan_ms_median: f64,
    /// 95th percentile planning time (ms).
    pub plan_ms_p95: f64,
    /// ctrl_dt / median planning time.
    pub realtime_factor: f64,
    /// Samples K.
    pub samples: usize,
    /// Horizon T.
    pub horizon: usize,
    /// Refinement iterations.
    pub iterations: usize,
    /// Threads.
    pub threads: usize,
    /// Control steps taken in the real simulation.
    pub env_steps: u64,
    /// Planning-model physics steps.
    pub planner_steps: u64,
    /// Every physics step spent: the real simulation's and the planner's.
    pub sim_steps_total: u64,
    /// Wall-clock time (s).
    pub wall_s: f64,
    /// The MCAP log, if written.
    pub log: Option<String>,
    /// With `--realtime`: the plans made and how old the applied ones were (absent without).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeStats>,
}

/// How `guro mpc --realtime` went: plans made beside the world stepping at wall-clock pace.
#[derive(Debug, Serialize)]
pub struct RealtimeStats {
    /// Plans made during the episode.
    pub plans: u64,
    /// Control steps per plan made (1 = a fresh plan every step).
    pub steps_per_plan: f64,
    /// Median age of the plan whose action was applied, t − t₀ (ms).
    pub plan_age_ms_median: f64,
    /// 95th percentile of that age (ms).
    pub plan_age_ms_p95: f64,
    /// Control steps at which the world was behind the wall clock (the simulation itself
    /// too slow to keep pace).
    pub late_steps: u64,
}

/// Resolves the MPPI configuration: defaults, then `--mpc-config`, then flags.
///
/// # Errors
/// Unreadable or malformed TOML (naming the file and key), invalid values.
pub fn mppi_config(flags: &MppiFlags, seed: u64) -> Result<MppiConfig> {
    let mut cfg = match &flags.mpc_config {
        Some(path) => guro_train::overlay_file(&MppiConfig::default(), path)?,
        None => MppiConfig::default(),
    };
    cfg.seed = seed;
    let set = |dst: &mut usize, v: Option<usize>| {
        if let Some(v) = v {
            *dst = v;
        }
    };
    set(&mut cfg.samples, flags.samples);
    set(&mut cfg.horizon, flags.horizon);
    set(&mut cfg.iterations, flags.iterations);
    set(&mut cfg.knots, flags.knots);
    if let Some(v) = flags.noise {
        cfg.noise_std = v;
    }
    if let Some(v) = flags.temperature {
        cfg.temperature = v;
    }
    if let Some(v) = flags.process_noise {
        cfg.process_noise = v;
    }
    if let Some(v) = flags.planner_dt {
        cfg.planner_dt = Some(v);
    }
    if let Some(v) = flags.planner_impratio {
        cfg.planner_impratio = Some(v);
    }
    if let Some(v) = flags.residual_cost {
        cfg.residual_cost = v;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Runs `guro mpc`.
///
/// # Errors
/// Bad task or settings, unwritable log path (checked before running), I/O errors.
pub fn run(args: &MpcArgs) -> Result<()> {
    let threads = args.threads.map_or_else(rayon::current_num_threads, |t| t as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let ep = &args.episode;
    let cfg = mppi_config(&args.mppi, ep.seed)?;
    let task = Arc::new(guro_train::build_task(
        &ep.task,
        ep.seed,
        ep.seconds,
        ep.robot.as_deref(),
        ep.task_config.as_deref(),
    )?);
    let meta = RunMeta {
        command: "mpc".into(),
        task: task.name().into(),
        seed: ep.seed,
        config: json!({
            "task": task.config(),
            "mppi": cfg,
            "seconds": ep.seconds,
            "threads": threads,
            "robot": guro_train::robot_source(ep.robot.as_deref()).label(),
        }),
    };
    let mut log = match &args.log {
        Some(path) => Some(RunLog::create(path, task.as_ref(), &meta)?),
        None => None,
    };
    let start = Instant::now();
    let (metrics, plan_ms, planner_steps, realtime) = if args.realtime {
        let (metrics, plan_ms, planner_steps, stats) = drive_realtime(&task, cfg.clone(), ep.seed, threads)?;
        (metrics, plan_ms, planner_steps, Some(stats))
    } else {
        let (metrics, plan_ms, planner_steps) = pool.install(|| drive(&task, cfg.clone(), ep.seed, log.as_mut()))?;
        (metrics, plan_ms, planner_steps, None)
    };
    let wall_s = start.elapsed().as_secs_f64();
    let log_path = match log {
        Some(l) => Some(l.finish()?.display().to_string()),
        None => None,
    };
    let sim_s = metrics.length as f64 * task.ctrl_dt();
    let med = median(&plan_ms);
    let report = MpcReport {
        task: task.name().into(),
        seed: ep.seed,
        seconds: ep.seconds,
        metrics,
        mean_vx: if sim_s > 0.0 { metrics.progress_m / sim_s } else { 0.0 },
        plan_ms_median: med,
        plan_ms_p95: percentile(&plan_ms, 95),
        realtime_factor: task.ctrl_dt() * 1e3 / med,
        samples: cfg.samples,
        horizon: cfg.horizon,
        iterations: cfg.iterations,
        threads,
        env_steps: metrics.length as u64,
        planner_steps,
        sim_steps_total: (metrics.length * task.substeps()) as u64 + planner_steps,
        wall_s,
        log: log_path,
        realtime,
    };
    let human = format!(
        "mpc | {} seed {} | K {} T {} I {} | {} threads\nprogress {:.2} m  mean vx {:.3} m/s  success {}  fell {}  mean reward {:.4}  length {}\nplan {:.2} ms median, {:.2} ms p95  realtime factor {:.2}{}{}",
        report.task,
        report.seed,
        report.samples,
        report.horizon,
        report.iterations,
        threads,
        metrics.progress_m,
        report.mean_vx,
        metrics.success,
        metrics.fell,
        metrics.mean_reward,
        metrics.length,
        report.plan_ms_median,
        report.plan_ms_p95,
        report.realtime_factor,
        report.realtime.as_ref().map_or_else(String::new, |r| format!(
            "\nrealtime: {} plans ({:.2} control steps per plan), applied plan age {:.1} ms median, {:.1} ms p95, {} late steps",
            r.plans, r.steps_per_plan, r.plan_age_ms_median, r.plan_age_ms_p95, r.late_steps
        )),
        report.log.as_ref().map(|p| format!("\nlog: {p}")).unwrap_or_default()
    );
    report::emit(&human, &report, args.json)
}

/// One episode of MPPI on the real simulation. Returns the metrics, the planning time of every
/// control step (ms) and the planning-model physics steps.
///
/// # Errors
/// Planner or log errors.
pub fn drive(
    task: &Arc<LocomotionTask>,
    cfg: MppiConfig,
    seed: u64,
    log: Option<&mut RunLog>,
) -> Result<(EpisodeMetrics, Vec<f64>, u64)> {
    let mut mppi = Mppi::new(task.clone(), cfg)?;
    let mut count = PlannerSteps(0);
    let run = match log {
        Some(l) => {
            l.add_topic("/mpc/plan", "guro.MpcPlan", &guro_log::schemas::object("guro.MpcPlan"))?;
            l.log(0, Level::Info, &format!("guro mpc: task {} seed {seed}", task.name()))?;
            let extra = json!({ "task": task.name(), "seed": seed, "controller": "mppi" });
            let mut observer = PlanLog(EpisodeLog::new(l, 0, extra));
            run_episode(task.as_ref(), seed, &mut mppi, &mut [&mut count, &mut observer])
        }
        None => run_episode(task.as_ref(), seed, &mut mppi, &mut [&mut count]),
    }?;
    let plan_ms = run.act_s.iter().map(|s| s * 1e3).collect();
    Ok((run.metrics, plan_ms, count.0))
}

/// One episode with MPPI on its own thread ([`RealtimePlanner`]) and the world stepped at
/// wall-clock pace. Returns the metrics, the time of every plan made (ms), the planning-model
/// physics steps and the real-time statistics.
///
/// # Errors
/// Planner errors, or no first plan within a minute.
pub fn drive_realtime(
    task: &Arc<LocomotionTask>,
    cfg: MppiConfig,
    seed: u64,
    threads: usize,
) -> Result<(EpisodeMetrics, Vec<f64>, u64, RealtimeStats)> {
    let planner = RealtimePlanner::spawn(Mppi::new(task.clone(), cfg)?, task.as_ref(), Some(threads))?;
    let mut paced =
        Paced { planner, clock: None, ages_ms: Vec::new(), plan_ms: Vec::new(), seen: 0, physics: 0, late: 0 };
    let run = run_episode(task.as_ref(), seed, &mut paced, &mut [])?;
    let steps = run.metrics.length as f64;
    let stats = RealtimeStats {
        plans: paced.seen,
        steps_per_plan: if paced.seen == 0 { 0.0 } else { steps / paced.seen as f64 },
        plan_age_ms_median: median(&paced.ages_ms),
        plan_age_ms_p95: percentile(&paced.ages_ms, 95),
        late_steps: paced.late,
    };
    Ok((run.metrics, paced.plan_ms, paced.physics, stats))
}

/// The world's side of `--realtime`: wait until the wall clock reaches the simulation time,
/// hand the planner the state, apply the newest plan's action for now.
struct Paced {
    planner: RealtimePlanner,
    /// Wall-clock instant and simulation time of the first control step.
    clock: Option<(Instant, f64)>,
    ages_ms: Vec<f64>,
    /// Time of each plan seen (ms).
    plan_ms: Vec<f64>,
    /// Plans made so far.
    seen: u64,
    physics: u64,
    late: u64,
}

impl Controller for Paced {
    fn act(&mut self, _task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        let t = world.data().time();
        if let Some((wall0, t0)) = self.clock {
            let due = wall0 + Duration::from_secs_f64((t - t0).max(0.0));
            match due.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => self.late += 1,
            }
        }
        self.planner.observe(world.data(), world.last_action());
        if self.clock.is_none() {
            // the clock starts with the first plan: a robot would stand until it has one
            if !self.planner.wait_for_plan(0, Duration::from_secs(60))? {
                return Err("the real-time planner made no plan within 60 s".into());
            }
            self.clock = Some((Instant::now(), t));
        }
        let age = self.planner.action(t, action)?.ok_or("the real-time planner has no plan")?;
        self.ages_ms.push(age * 1e3);
        if let Some(p) = self.planner.latest()
            && p.count > self.seen
        {
            // plans made since the last look; only the newest one's time and physics are
            // known, and they stand for the others
            self.plan_ms.push(p.plan_ms);
            self.physics += p.physics_steps * (p.count - self.seen);
            self.seen = p.count;
        }
        Ok(())
    }
}

/// Counts the planning model's physics steps.
struct PlannerSteps(u64);

impl Observer<Mppi> for PlannerSteps {
    fn before_step(&mut self, _: &dyn Task, _: &mut World, mppi: &Mppi, _: &[f64]) -> Result<(), BoxError> {
        self.0 += mppi.last_plan().physics_steps;
        Ok(())
    }
}

/// The episode log plus every plan: `/mpc/plan` and the planned base path in `/scene`.
struct PlanLog<'a>(EpisodeLog<'a>);

impl Observer<Mppi> for PlanLog<'_> {
    fn before_step(&mut self, task: &dyn Task, world: &mut World, mppi: &Mppi, action: &[f64]) -> Result<(), BoxError> {
        log_plan(self.0.log(), ns(world.data().time()), mppi.last_plan(), world.episode_step())?;
        self.0.before_step(task, world, mppi, action)
    }

    fn episode_end(&mut self, task: &dyn Task, world: &World, metrics: &EpisodeMetrics) -> Result<(), BoxError> {
        Observer::<Mppi>::episode_end(&mut self.0, task, world, metrics)
    }
}

/// `/mpc/plan` and the planned base path as a line in `/scene`.
fn log_plan(l: &mut RunLog, t_ns: u64, plan: &Plan, step: usize) -> Result<()> {
    l.write(
        "/mpc/plan",
        t_ns,
        &json!({
            "step": step,
            "action": plan.action,
            "actions": plan.actions,
            "costs": plan.costs,
            "base_path": plan.base_path,
            "iterations": plan.iterations,
            "physics_steps": plan.physics_steps,
        }),
    )?;
    let points: Vec<Value> = plan.base_path.chunks(3).map(|p| json!({ "x": p[0], "y": p[1], "z": p[2] })).collect();
    let t = json!({ "sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000 });
    l.scene_update(
        t_ns,
        &json!({
            "deletions": [],
            "entities": [{
                "timestamp": t, "frame_id": "world", "id": "mpc/base_path",
                "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": false, "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
                "lines": [{
                    "type": 0, "pose": { "position": { "x": 0, "y": 0, "z": 0 }, "orientation": { "x": 0, "y": 0, "z": 0, "w": 1 } },
                    "thickness": 0.01, "scale_invariant": false, "points": points,
                    "color": { "r": 0.1, "g": 0.8, "b": 0.3, "a": 1.0 }, "colors": [], "indices": [],
                }],
            }],
        }),
    )?;
    Ok(())
}
