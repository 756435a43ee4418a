//! Information-theoretic MPPI (Williams et al. 2017) over any [`Task`].
//!
//! Each control step, for iteration i = 0 … I−1:
//!
//! 1. sample K action sequences a_k = clip(p + ā + δ_k, −1, 1) over T control steps, where p is
//!    the task's feedforward ([`Task::prior_action`], zero unless the task defines one), ā the
//!    nominal correction and δ_k is
//!    a spline through `knots` Gaussian knots of std σ·annealⁱ and δ_0 = 0 (the nominal ā is
//!    always a sample);
//! 2. roll each out on the planning model from the current state, adding process noise
//!    w ~ N(0, σ_w²) to every qvel (and optionally qpos) dimension after each control step, and score
//!    S_k = Σ_t ℓ(s_{t+1}, a_t, a_{t−1}) + φ(s_T);
//! 3. weight w_k ∝ exp(−(S_k − min S)/λ) (λ scaled by the median − best cost spread when
//!    normalised) and set ā ← Σ_k w_k (a_k − p).
//!
//! The result is the new nominal, its first action, and its predicted trajectory (a
//! noise-free rollout of ā on the planning model). Between control steps the nominal is
//! shifted one step (warm start).
//!
//! Rollouts run in parallel with rayon, one reusable `MjData` per block of samples; each
//! sample's noise comes from its own random stream, derived from (seed, control step,
//! iteration, sample), so the plan does not depend on the number of threads.

use std::sync::Arc;
use std::time::Instant;

use guro_sim::mujoco_rs::prelude::*;
use guro_sim::seed::sample_stream;
use guro_sim::{Data, SimRng, Task, World, new_data, state};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use crate::spline::{interpolate, shift};
use crate::{MpcError, MppiConfig, Planner};

/// Statistics of one refinement iteration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct IterationStats {
    /// Lowest sample cost.
    pub best_cost: f64,
    /// Mean sample cost.
    pub mean_cost: f64,
    /// Cost of the nominal sample (before the update).
    pub nominal_cost: f64,
    /// Effective sample size 1 / Σ w².
    pub effective_samples: f64,
    /// Noise std used in this iteration.
    pub noise_std: f64,
}

/// Wall-clock time of each stage of one plan (ms), summed over iterations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PlanTimings {
    /// Drawing the noise knots and interpolating the K sequences.
    pub sample_ms: f64,
    /// The K sample rollouts (physics + stage costs).
    pub rollout_ms: f64,
    /// Importance weights and the nominal update.
    pub update_ms: f64,
    /// The noise-free rollout of the new nominal (the predicted trajectory).
    pub predict_ms: f64,
}

/// The output of one control step of planning.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Plan {
    /// The action to apply now (`act_dim`).
    pub action: Vec<f64>,
    /// The planned actions, `horizon × act_dim` row-major.
    pub actions: Vec<f64>,
    /// Predicted full states (`mjSTATE_INTEGRATION`), `(horizon + 1) × state_size`; row 0 is
    /// the current state.
    pub states: Vec<f64>,
    /// Predicted observations, `(horizon + 1) × obs_dim`.
    pub observations: Vec<f64>,
    /// Predicted stage costs ℓ along the plan, `horizon`.
    pub costs: Vec<f64>,
    /// Predicted base position (qpos[0..3], zero-padded) along the plan, `(horizon + 1) × 3`.
    pub base_path: Vec<f64>,
    /// Per-iteration statistics.
    pub iterations: Vec<IterationStats>,
    /// Physics steps simulated to make this plan (all rollouts).
    pub physics_steps: u64,
    /// Where the time went.
    pub timings: PlanTimings,
}

/// Scratch of one rollout worker.
struct Worker {
    data: Data,
    action: Vec<f64>,
    prev: Vec<f64>,
}

/// Where a recorded rollout writes its trajectory.
struct Record<'a> {
    costs: &'a mut [f64],
    states: &'a mut [f64],
    observations: &'a mut [f64],
    base_path: &'a mut [f64],
}

/// The MPPI planner. It holds only its configuration, the planning model and scratch sized at
/// construction.
pub struct Mppi {
    config: MppiConfig,
    task: Arc<dyn Task>,
    model: Arc<MjModel>,
    substeps: usize,
    act_dim: usize,
    obs_dim: usize,
    nstate: usize,
    workers: Vec<Worker>,
    nominal: Vec<f64>,
    prior: Vec<f64>,
    samples: Vec<f64>,
    knots: Vec<f64>,
    costs: Vec<f64>,
    weights: Vec<f64>,
    sorted: Vec<f64>,
    root: Vec<f64>,
    plan: Plan,
    step: u64,
    warm: bool,
}

impl std::fmt::Debug for Mppi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mppi").field("task", &self.task.name()).field("config", &self.config).finish_non_exhaustive()
    }
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

impl Mppi {
    /// A planner for `task`.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] for bad settings (including a planner timestep that does not
    /// divide the control period).
    ///
    /// # Example
    /// ```
    /// use guro_mpc::{Mppi, MppiConfig};
    /// let task = guro_sim::make_task("flat", 0).unwrap();
    /// let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, horizon: 5, ..Default::default() }).unwrap();
    /// let world = guro_sim::World::new(task.as_ref(), 0, 0);
    /// let plan = mppi.plan(world.data(), world.last_action()).unwrap();
    /// assert_eq!(plan.action.len(), 12);
    /// assert_eq!(plan.costs.len(), 5);
    /// ```
    pub fn new(task: Arc<dyn Task>, mut config: MppiConfig) -> Result<Self, MpcError> {
        config.validate()?;
        config.knots = config.knots.min(config.horizon);
        let base = task.model();
        let ctrl_dt = task.ctrl_dt();
        let (planner_dt, substeps) = match config.planner_dt {
            Some(dt) => {
                let ratio = ctrl_dt / dt;
                let n = ratio.round();
                if n < 1.0 || (ratio - n).abs() > 1e-9 * ratio {
                    return Err(MpcError::InvalidConfig {
                        field: "planner_dt".into(),
                        expected: format!("a timestep that divides the control period {ctrl_dt} s"),
                    });
                }
                (Some(dt), n as usize)
            }
            None => (None, task.substeps()),
        };
        // the planning model: the task's, with each setting the config overrides
        let mut m = MjModel::clone(base);
        let opt = m.opt_mut();
        if let Some(dt) = planner_dt {
            opt.timestep = dt;
        }
        if let Some(it) = config.planner_solver_iterations {
            opt.iterations = it as i32;
        }
        if let Some(r) = config.planner_impratio {
            opt.impratio = r;
        }
        let model = Arc::new(m);
        let (act_dim, obs_dim) = (task.act_dim(), task.obs_dim());
        let nstate = state::state_size(&model);
        let (k, t) = (config.samples, config.horizon);
        Ok(Self {
            substeps,
            act_dim,
            obs_dim,
            nstate,
            workers: Vec::new(),
            nominal: vec![0.0; t * act_dim],
            prior: vec![0.0; t * act_dim],
            samples: vec![0.0; k * t * act_dim],
            knots: vec![0.0; k * config.knots * act_dim],
            costs: vec![0.0; k],
            weights: vec![0.0; k],
            sorted: Vec::with_capacity(k),
            root: vec![0.0; nstate],
            plan: Plan {
                action: vec![0.0; act_dim],
                actions: vec![0.0; t * act_dim],
                states: vec![0.0; (t + 1) * nstate],
                observations: vec![0.0; (t + 1) * obs_dim],
                costs: vec![0.0; t],
                base_path: vec![0.0; (t + 1) * 3],
                iterations: Vec::with_capacity(config.iterations),
                physics_steps: 0,
                timings: PlanTimings::default(),
            },
            step: 0,
            warm: false,
            model,
            task,
            config,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &MppiConfig {
        &self.config
    }

    /// The planning model (the task's model with the planner timestep and solver settings).
    #[must_use]
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    /// Planning-model physics steps per control step.
    #[must_use]
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The current nominal plan, `horizon × act_dim`.
    #[must_use]
    pub fn nominal(&self) -> &[f64] {
        &self.nominal
    }

    /// The importance weights of the last iteration (non-negative, summing to 1), one per
    /// sample; sample 0 is the nominal.
    #[must_use]
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The action sequences the last iteration rolled out, `samples × horizon × act_dim`
    /// (prior + residual; sample 0 is the nominal), e.g. to replay them elsewhere.
    #[must_use]
    pub fn sample_actions(&self) -> Vec<f64> {
        let n = self.prior.len();
        self.samples.chunks(n).flat_map(|seq| seq.iter().zip(&self.prior).map(|(r, p)| r + p)).collect()
    }

    /// The total costs S_k of the last iteration's samples.
    #[must_use]
    pub fn sample_costs(&self) -> &[f64] {
        &self.costs
    }

    /// Forgets the nominal plan (all zeros) and restarts the random streams' step counter.
    pub fn reset(&mut self) {
        self.nominal.iter_mut().for_each(|a| *a = 0.0);
        self.warm = false;
        self.step = 0;
    }

    fn ensure_workers(&mut self, n: usize) {
        while self.workers.len() < n {
            self.workers.push(Worker {
                data: new_data(&self.model),
                action: vec![0.0; self.act_dim],
                prev: vec![0.0; self.act_dim],
            });
        }
    }

    /// Plans from the state in `data` (the real simulation, or any `MjData` of the task's
    /// model); `last_action` is the action applied in the previous control step. Call once per
    /// executed control step: the previous plan is shifted one step as the warm start.
    ///
    /// # Errors
    /// [`MpcError::Shape`] when `last_action` has the wrong length.
    pub fn plan(&mut self, data: &Data, last_action: &[f64]) -> Result<&Plan, MpcError> {
        self.plan_after(data, last_action, 1)
    }

    /// [`Mppi::plan`] when `steps` control steps have passed since the last plan: the warm
    /// start is shifted by `steps` (0: planned again from the same time) instead of one, so
    /// that it stays aligned with the clock when planning runs beside a world that does not
    /// wait for it ([`RealtimePlanner`](crate::RealtimePlanner)). `plan_after(data, a, 1)` is
    /// `plan(data, a)`.
    ///
    /// # Errors
    /// As [`Mppi::plan`].
    pub fn plan_after(&mut self, data: &Data, last_action: &[f64], steps: usize) -> Result<&Plan, MpcError> {
        if last_action.len() != self.act_dim {
            return Err(MpcError::Shape { name: "last_action", expected: self.act_dim, got: last_action.len() });
        }
        data.read_state_into(state::STATE_SPEC, &mut self.root);
        if self.warm {
            for _ in 0..steps.min(self.config.horizon) {
                shift(&mut self.nominal, self.act_dim);
            }
        }
        // The task's feedforward for each step of the horizon; the plan is prior + residual.
        let (a, dt, t0) = (self.act_dim, self.task.ctrl_dt(), data.time());
        for (j, p) in self.prior.chunks_mut(a).enumerate() {
            self.task.prior_action(t0 + j as f64 * dt, p);
        }
        self.plan.iterations.clear();
        self.plan.physics_steps = 0;
        self.plan.timings = PlanTimings::default();
        let per = self.config.samples.div_ceil(rayon::current_num_threads()).max(1);
        self.ensure_workers(self.config.samples.div_ceil(per));
        for it in 0..self.config.iterations {
            let stats = self.iterate(it, per, last_action);
            self.plan.iterations.push(stats);
        }
        let t0 = Instant::now();
        self.predict(last_action);
        self.plan.timings.predict_ms = ms(t0);
        self.step += 1;
        self.warm = true;
        Ok(&self.plan)
    }

    /// One MPPI iteration: sample, roll out, weight, update the nominal.
    fn iterate(&mut self, it: usize, per: usize, last_action: &[f64]) -> IterationStats {
        let (k, t, a, nk) = (self.config.samples, self.config.horizon, self.act_dim, self.config.knots);
        let sigma = self.config.noise_std * self.config.anneal.powi(it as i32);
        let cfg = &self.config;
        let (step, seed) = (self.step, cfg.seed);
        let (nominal, prior) = (&self.nominal, &self.prior);
        let t0 = Instant::now();
        // 1. samples: residuals r_k = ā + δ_k, clipped so that prior + r_k ∈ [−1, 1]
        self.samples.par_chunks_mut(t * a).zip(self.knots.par_chunks_mut(nk * a)).enumerate().for_each(
            |(s, (seq, knots))| {
                if s == 0 {
                    seq.copy_from_slice(nominal);
                    return;
                }
                let mut rng = sample_stream(seed, step, it, s, 1);
                knots.iter_mut().for_each(|x| {
                    *x = sigma * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng)
                });
                interpolate(knots, a, cfg.interpolation, seq);
                for ((x, n), p) in seq.iter_mut().zip(nominal).zip(prior) {
                    *x = (*x + n + p).clamp(-1.0, 1.0) - p;
                }
            },
        );
        self.plan.timings.sample_ms += ms(t0);
        let t0 = Instant::now();
        // 2. rollouts, one worker per block of samples
        let (task, root, substeps, noise) = (self.task.as_ref(), &self.root, self.substeps, cfg.process_noise);
        self.workers
            .par_iter_mut()
            .zip(self.costs.par_chunks_mut(per))
            .zip(self.samples.par_chunks(per * t * a))
            .enumerate()
            .for_each(|(block, ((w, costs), seqs))| {
                for (j, (c, seq)) in costs.iter_mut().zip(seqs.chunks(t * a)).enumerate() {
                    let s = block * per + j;
                    let mut rng = (noise > 0.0).then(|| sample_stream(seed, step, it, s, 2));
                    *c = rollout(task, w, root, seq, prior, last_action, substeps, noise, rng.as_mut(), None);
                }
            });
        self.plan.physics_steps += (k * t * self.substeps) as u64;
        if cfg.residual_cost > 0.0 {
            for (c, seq) in self.costs.iter_mut().zip(self.samples.chunks(t * a)) {
                *c += cfg.residual_cost * seq.iter().map(|r| r * r).sum::<f64>() / a as f64;
            }
        }
        self.plan.timings.rollout_ms += ms(t0);
        let t0 = Instant::now();
        // 3. importance weights and the update
        let min = self.costs.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = self.costs.iter().sum::<f64>() / k as f64;
        let lambda = if cfg.normalize_temperature {
            // Scale by the spread of the better half (median − best): robust to the few
            // catastrophic samples (falls) that would otherwise flatten the weights.
            self.sorted.clear();
            self.sorted.extend(self.costs.iter().copied().filter(|c| c.is_finite()));
            self.sorted.sort_by(f64::total_cmp);
            let spread = self.sorted.get(self.sorted.len() / 2).map_or(0.0, |m| m - min);
            if spread > 1e-12 { cfg.temperature * spread } else { cfg.temperature }
        } else {
            cfg.temperature
        };
        for (w, c) in self.weights.iter_mut().zip(&self.costs) {
            // non-finite costs (a diverged rollout) get zero weight
            *w = if c.is_finite() { (-(c - min) / lambda).exp() } else { 0.0 };
        }
        let total: f64 = self.weights.iter().sum();
        if total > 0.0 && total.is_finite() {
            self.weights.iter_mut().for_each(|w| *w /= total);
        } else {
            self.weights.iter_mut().for_each(|w| *w = 0.0);
            self.weights[0] = 1.0;
        }
        self.nominal.iter_mut().for_each(|x| *x = 0.0);
        for (w, seq) in self.weights.iter().zip(self.samples.chunks(t * a)) {
            if *w > 0.0 {
                for (x, s) in self.nominal.iter_mut().zip(seq) {
                    *x += w * s;
                }
            }
        }
        self.plan.timings.update_ms += ms(t0);
        IterationStats {
            best_cost: min,
            mean_cost: mean,
            nominal_cost: self.costs[0],
            effective_samples: 1.0 / self.weights.iter().map(|w| w * w).sum::<f64>(),
            noise_std: sigma,
        }
    }

    /// Rolls the nominal out without process noise and records the predicted trajectory.
    fn predict(&mut self, last_action: &[f64]) {
        let t = self.config.horizon;
        let p = &mut self.plan;
        for ((x, r), q) in p.actions.iter_mut().zip(&self.nominal).zip(&self.prior) {
            *x = r + q;
        }
        p.action.copy_from_slice(&p.actions[..self.act_dim]);
        let rec = Record {
            costs: &mut p.costs,
            states: &mut p.states,
            observations: &mut p.observations,
            base_path: &mut p.base_path,
        };
        rollout(
            self.task.as_ref(),
            &mut self.workers[0],
            &self.root,
            &self.nominal,
            &self.prior,
            last_action,
            self.substeps,
            0.0,
            None,
            Some(rec),
        );
        p.physics_steps += (t * self.substeps) as u64;
        debug_assert_eq!(p.states.len(), (t + 1) * self.nstate);
        debug_assert_eq!(p.observations.len(), (t + 1) * self.obs_dim);
    }
}

/// The first three qpos values (the floating base position), zero-padded for smaller models.
fn base_point(data: &Data, out: &mut [f64]) {
    let q = data.qpos();
    for (i, o) in out.iter_mut().enumerate() {
        *o = q.get(i).copied().unwrap_or(0.0);
    }
}

/// Rolls `seq` (`horizon × act_dim`) out from `root` and returns its total cost; a failure
/// state ends the rollout early, charging its stage cost for every remaining step.
#[allow(clippy::too_many_arguments)]
fn rollout(
    task: &dyn Task,
    w: &mut Worker,
    root: &[f64],
    seq: &[f64],
    prior: &[f64],
    last_action: &[f64],
    substeps: usize,
    noise: f64,
    mut rng: Option<&mut SimRng>,
    mut rec: Option<Record<'_>>,
) -> f64 {
    let a = w.action.len();
    let horizon = seq.len() / a;
    // The root state always fits: it was read from a model of the same structure.
    let _ = w.data.set_state(root, state::STATE_SPEC);
    w.prev.copy_from_slice(last_action);
    if let Some(r) = rec.as_mut() {
        let n = root.len();
        r.states[..n].copy_from_slice(root);
        w.data.forward();
        let o = r.observations.len() / (horizon + 1);
        task.observe(&w.data, &w.prev, &mut r.observations[..o]);
        base_point(&w.data, &mut r.base_path[..3]);
    }
    let mut total = 0.0;
    let unstable = state::instabilities(&w.data);
    for t in 0..horizon {
        for ((x, r), p) in w.action.iter_mut().zip(&seq[t * a..(t + 1) * a]).zip(&prior[t * a..(t + 1) * a]) {
            *x = r + p;
        }
        task.apply_action(&mut w.data, &w.action);
        for _ in 0..substeps {
            w.data.step();
        }
        if rec.is_none() && state::instabilities(&w.data) != unstable {
            // MuJoCo reset a diverged rollout: its cost is meaningless, give it no weight.
            return f64::INFINITY;
        }
        if let Some(rng) = rng.as_deref_mut() {
            let qvel = w.data.qvel_mut();
            for v in qvel.iter_mut() {
                let n: f64 = StandardNormal.sample(rng);
                *v += noise * n;
            }
        }
        let cost = task.stage_cost(&w.data, &w.action, &w.prev);
        w.prev.copy_from_slice(&w.action);
        total += cost;
        if let Some(r) = rec.as_mut() {
            r.costs[t] = cost;
            let n = root.len();
            w.data.read_state_into(state::STATE_SPEC, &mut r.states[(t + 1) * n..(t + 2) * n]);
            let o = r.observations.len() / (horizon + 1);
            task.observe(&w.data, &w.prev, &mut r.observations[(t + 1) * o..(t + 2) * o]);
            base_point(&w.data, &mut r.base_path[(t + 1) * 3..(t + 2) * 3]);
        } else if task.terminated(&w.data) {
            return total + cost * (horizon - 1 - t) as f64;
        }
    }
    total + task.terminal_cost(&w.data)
}

impl Planner for Mppi {
    fn plan(&mut self, data: &Data, last_action: &[f64]) -> Result<&Plan, MpcError> {
        Mppi::plan(self, data, last_action)
    }

    fn plan_after(&mut self, data: &Data, last_action: &[f64], steps: usize) -> Result<&Plan, MpcError> {
        Mppi::plan_after(self, data, last_action, steps)
    }

    fn last_plan(&self) -> &Plan {
        &self.plan
    }

    fn reset(&mut self) {
        Mppi::reset(self);
    }
}

/// MPPI drives an episode: every control step it plans from the world's state and applies the
/// plan's first action ([`Planner::last_plan`] holds the rest).
impl guro_sim::Controller for Mppi {
    fn act(&mut self, _task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), guro_sim::BoxError> {
        let plan = self.plan(world.data(), world.last_action())?;
        action.copy_from_slice(&plan.action);
        Ok(())
    }
}
