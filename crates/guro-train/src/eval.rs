//! The Decision Transformer acting alone on held-out episodes (used by `guro train` and
//! `guro eval`): the same per-episode metrics as `guro sim` and `guro mpc`.

use crate::error::Result;
use burn::tensor::Device;
use guro_dt::{Actor, DecisionTransformer, DecisionTransformerConfig, ObsNormalizer};
use guro_sim::{BoxError, Controller, EpisodeMetrics, StepOutcome, Task, World, run_episode};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ActionSpace;
use guro_log::{EpisodeLog, Level, RunLog};

/// World seeds of the held-out evaluation episodes start here; training rollouts use seeds
/// below it, so evaluation never replays a start state the DT was trained on.
pub const EVAL_SEED_BASE: u64 = 1 << 40;

/// The world seeds of a run's `n` held-out evaluation episodes: the same for every learner,
/// so their evaluations are of the same episodes.
///
/// # Example
/// ```
/// assert_eq!(guro_train::eval::eval_seeds(2), vec![1 << 40, (1 << 40) + 1]);
/// ```
#[must_use]
pub fn eval_seeds(n: usize) -> Vec<u64> {
    (0..n as u64).map(|i| EVAL_SEED_BASE + i).collect()
}

/// The world seeds of `guro eval --seed seed --episodes n`: episode i starts from world seed
/// 2^40 + seed·10^6 + i, in the held-out range, so that evaluations with different seeds play
/// different episodes. `None` when they do not fit a u64.
///
/// # Example
/// ```
/// use guro_train::eval::held_out_seeds;
/// assert_eq!(held_out_seeds(3, 2), Some(vec![(1 << 40) + 3_000_000, (1 << 40) + 3_000_001]));
/// assert_eq!(held_out_seeds(u64::MAX, 1), None);
/// ```
#[must_use]
pub fn held_out_seeds(seed: u64, n: u64) -> Option<Vec<u64>> {
    (0..n).map(|i| seed.checked_mul(1_000_000).and_then(|s| s.checked_add(EVAL_SEED_BASE + i))).collect()
}

/// Aggregate metrics of a set of evaluation episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Mean undiscounted episode return.
    pub mean_return: f64,
    /// Mean reward per step over all episodes' steps.
    pub mean_reward: f64,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// Fraction of episodes that ended in a fall.
    pub fell_rate: f64,
    /// Mean forward progress (m).
    pub mean_progress_m: f64,
    /// Episodes.
    pub episodes: usize,
}

impl EvalSummary {
    /// Summarises `episodes`.
    ///
    /// # Example
    /// ```
    /// use guro_sim::EpisodeMetrics;
    /// let e = |r: f64, ok: bool| EpisodeMetrics { return_: r, mean_reward: r / 10.0, progress_m: 1.0, success: ok, fell: !ok, length: 10 };
    /// let s = guro_train::EvalSummary::of(&[e(-10.0, true), e(-30.0, false)]);
    /// assert_eq!(s.mean_return, -20.0);
    /// assert_eq!(s.mean_reward, -2.0);
    /// assert_eq!(s.success_rate, 0.5);
    /// ```
    #[must_use]
    pub fn of(episodes: &[EpisodeMetrics]) -> Self {
        let n = episodes.len().max(1) as f64;
        let steps: usize = episodes.iter().map(|m| m.length).sum();
        Self {
            mean_return: episodes.iter().map(|m| m.return_).sum::<f64>() / n,
            mean_reward: episodes.iter().map(|m| m.return_).sum::<f64>() / steps.max(1) as f64,
            success_rate: episodes.iter().filter(|m| m.success).count() as f64 / n,
            fell_rate: episodes.iter().filter(|m| m.fell).count() as f64 / n,
            mean_progress_m: episodes.iter().map(|m| m.progress_m).sum::<f64>() / n,
            episodes: episodes.len(),
        }
    }
}

/// Where evaluation episodes are logged: the log, how many episodes to log, and the log clock
/// (episodes are placed one after another on the log's timeline).
pub struct EvalLog<'a> {
    /// The log.
    pub log: &'a mut RunLog,
    /// Log at most this many of the episodes.
    pub episodes: usize,
    /// Log-clock position (ns) where the next episode starts; advanced by each logged episode.
    pub clock_ns: &'a mut u64,
    /// Extra fields for `/episode` (e.g. the training iteration).
    pub extra: serde_json::Value,
}

/// Runs `seeds.len()` episodes of `task` with the DT acting alone (the mean action, clamped),
/// conditioned on `target_return` (discounted with `gamma`), its output read in
/// `action_space`. `model` should be in inference mode (`Module::valid`).
///
/// # Errors
/// Log write errors.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    model: &DecisionTransformer,
    config: &DecisionTransformerConfig,
    normalizer: &ObsNormalizer,
    task: &dyn Task,
    seeds: &[u64],
    target_return: f64,
    gamma: f64,
    action_space: ActionSpace,
    device: &Device,
    log: Option<EvalLog<'_>>,
) -> Result<Vec<EpisodeMetrics>> {
    let mut dt = DtController {
        actor: Actor::new(model.clone(), normalizer.clone(), config, target_return as f32, device)
            .with_discount(gamma as f32),
        action_space,
        obs: vec![0.0; task.obs_dim()],
        reward: 0.0,
    };
    let describe = json!({ "controller": "dt", "target_return": target_return });
    let note = format!("target return {target_return:.3}");
    evaluate_controller(task, seeds, &mut dt, describe, &note, log, |dt| {
        dt.actor.reset(target_return as f32);
        dt.reward = 0.0;
    })
}

/// Runs one episode of `task` per world seed in `seeds` under `controller` (calling `reset` on
/// it before each), logging the first `log.episodes` of them with the `/episode` fields
/// `describe` (plus the world seed and the log's extra fields) and `note` in the `/log` line.
/// Every evaluation in guro-train — the DT's and the baselines' — runs through here, so they
/// report the same per-episode metrics on the same seeds.
///
/// # Errors
/// The controller's errors and log write errors.
pub fn evaluate_controller<C: Controller>(
    task: &dyn Task,
    seeds: &[u64],
    controller: &mut C,
    describe: serde_json::Value,
    note: &str,
    mut log: Option<EvalLog<'_>>,
    mut reset: impl FnMut(&mut C),
) -> Result<Vec<EpisodeMetrics>> {
    let mut out = Vec::with_capacity(seeds.len());
    for (i, &seed) in seeds.iter().enumerate() {
        reset(controller);
        let run = match log.as_mut().filter(|l| i < l.episodes) {
            Some(l) => {
                l.log.set_time_offset(*l.clock_ns);
                l.log.log(0, Level::Info, &format!("evaluation episode {i} (world seed {seed}), {note}"))?;
                let mut extra = describe.clone();
                if let serde_json::Value::Object(e) = &mut extra {
                    e.insert("world_seed".into(), json!(seed));
                    if let serde_json::Value::Object(x) = l.extra.clone() {
                        e.extend(x);
                    }
                }
                let mut observer = EpisodeLog::new(l.log, i as u64, extra);
                let run = run_episode(task, seed, controller, &mut [&mut observer])?;
                *l.clock_ns += observer.end_ns().unwrap_or(0) + 1_000_000_000;
                l.log.set_time_offset(0);
                run
            }
            None => run_episode(task, seed, controller, &mut [])?,
        };
        out.push(run.metrics);
    }
    Ok(out)
}

/// The DT acting alone: the mean action for the observation history, conditioned on the
/// return-to-go that the rewards so far leave, read in its action space.
struct DtController {
    actor: Actor,
    action_space: ActionSpace,
    obs: Vec<f64>,
    reward: f64,
}

impl Controller for DtController {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        world.observe(task, &mut self.obs);
        let mut a = self.actor.act(&self.obs, self.reward);
        self.action_space.execute(task, world.data().time(), &mut a);
        action.copy_from_slice(&a);
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.reward = outcome.reward;
    }
}

/// The learning fraction of a policy, (R − R_free) / (R_teacher − R_free): how much of the gap
/// between what its action space gives for free and what its teacher does the policy closes,
/// each R the mean reward per step of the same evaluation episodes. 1 is the teacher's
/// level, 0 the free gait's; it can be negative, or above 1. `None` when the teacher is no
/// better or worse than the free gait (the gap is zero), where the fraction is undefined.
///
/// # Example
/// ```
/// use guro_train::eval::learning_fraction;
/// // free gait −4 per step, teacher −2: a policy at −3 closes half the gap
/// assert_eq!(learning_fraction(-3.0, -4.0, -2.0), Some(0.5));
/// assert_eq!(learning_fraction(-5.0, -4.0, -2.0), Some(-0.5)); // worse than free
/// assert_eq!(learning_fraction(-1.0, -4.0, -2.0), Some(1.5)); // better than its teacher
/// assert_eq!(learning_fraction(-3.0, -2.5, -2.5), None); // no gap: undefined
/// ```
#[must_use]
pub fn learning_fraction(policy: f64, free: f64, teacher: f64) -> Option<f64> {
    let gap = teacher - free;
    let scale = 1.0 + free.abs().max(teacher.abs());
    (gap.is_finite() && gap.abs() > 1e-9 * scale).then(|| (policy - free) / gap)
}

/// The references a learnt policy is read against, on its own evaluation episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct References {
    /// The action space's zero output: the task's feedforward in the residual space, the
    /// standing pose in the full space.
    pub free: EvalSummary,
    /// The teacher, MPPI, driving the same episodes.
    pub teacher: EvalSummary,
    /// [`learning_fraction`] of the evaluated policy's mean reward per step (`None`:
    /// undefined).
    pub learning_fraction: Option<f64>,
}

impl References {
    /// `policy` read against the references' summaries on its own episodes (see
    /// [`reference_runs`]).
    #[must_use]
    pub fn read(policy: &EvalSummary, free: EvalSummary, teacher: EvalSummary) -> Self {
        let learning_fraction = learning_fraction(policy.mean_reward, free.mean_reward, teacher.mean_reward);
        Self { free, teacher, learning_fraction }
    }
}

/// What [`reference_runs`] measured: one episode per seed of each reference, in the seeds' order.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRuns {
    /// The action space's zero output.
    pub free: Vec<EpisodeMetrics>,
    /// MPPI.
    pub teacher: Vec<EpisodeMetrics>,
    /// Every physics step both took, the planner's model rollouts included.
    pub physics: u64,
}

/// The free gait and the teacher, each driving one episode per seed in `seeds`.
///
/// # Errors
/// Planner errors.
pub fn reference_runs(
    task: &std::sync::Arc<dyn Task>,
    seeds: &[u64],
    space: ActionSpace,
    mppi: &guro_mpc::MppiConfig,
) -> Result<ReferenceRuns> {
    let mut free = Vec::with_capacity(seeds.len());
    let mut teacher = Vec::with_capacity(seeds.len());
    let mut physics = 0;
    for &seed in seeds {
        free.push(run_episode(task.as_ref(), seed, &mut Free(space), &mut [])?.metrics);
        let mut planner = guro_mpc::Mppi::new(task.clone(), guro_mpc::MppiConfig { seed, ..mppi.clone() })?;
        let mut counted = Counted { planner: &mut planner, physics: 0 };
        teacher.push(run_episode(task.as_ref(), seed, &mut counted, &mut [])?.metrics);
        physics += counted.physics;
    }
    let steps: usize = free.iter().chain(&teacher).map(|m| m.length).sum();
    physics += (steps * task.substeps()) as u64;
    Ok(ReferenceRuns { free, teacher, physics })
}

/// MPPI, counting the physics steps of its plans.
struct Counted<'a> {
    planner: &'a mut guro_mpc::Mppi,
    physics: u64,
}

impl Controller for Counted<'_> {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        use guro_mpc::Planner as _;
        self.planner.act(task, world, action)?;
        self.physics += self.planner.last_plan().physics_steps;
        Ok(())
    }
}

/// The action space's zero output, executed.
struct Free(ActionSpace);

impl Controller for Free {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        action.fill(0.0);
        self.0.execute(task, world.data().time(), action);
        Ok(())
    }
}
