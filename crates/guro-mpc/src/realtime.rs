//! MJPC's asynchronous mode: a planner that keeps planning on its own thread, always from the
//! newest state handed to it, while the world steps at its own pace and reads its action from
//! the newest plan.
//!
//! Training uses the synchronous loop (plan, then step: the world waits for every plan, so a
//! run is exactly reproducible). On a robot the world does not wait: a plan made from the state
//! at time t₀ is still being used at t₀ + its planning time, so the action applied at time t is
//! step ⌊(t − t₀)/Δt⌋ of the newest plan (zero-order hold, as MPPI's own actions are applied),
//! and the next plan warm-starts from that plan shifted by the control steps that passed
//! ([`Planner::plan_after`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use guro_sim::{Data, Task, new_data, state};

use crate::{MpcError, Planner};

/// The newest plan of a [`RealtimePlanner`] and when it was made.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimedPlan {
    /// Simulation time of the state the plan was made from (s).
    pub time: f64,
    /// The planned actions, `horizon × act_dim` row-major, the first for `time`.
    pub actions: Vec<f64>,
    /// Wall-clock time the plan took (ms).
    pub plan_ms: f64,
    /// Physics steps the plan simulated.
    pub physics_steps: u64,
    /// Plans made so far, this one included.
    pub count: u64,
}

/// What the world hands the planner: the newest state.
#[derive(Default)]
struct Input {
    state: Vec<f64>,
    last_action: Vec<f64>,
    /// Incremented by every [`RealtimePlanner::observe`]; 0 = no state yet.
    version: u64,
}

/// What the planner hands back.
#[derive(Default)]
struct Output {
    plan: Option<TimedPlan>,
    error: Option<String>,
}

struct Shared {
    input: Mutex<Input>,
    new_state: Condvar,
    output: Mutex<Output>,
    new_plan: Condvar,
    stop: AtomicBool,
}

/// Locks a mutex whose holder may have panicked: the data behind it are plain values.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A [`Planner`] running on its own thread (MJPC's asynchronous mode).
///
/// # Example
/// ```
/// use guro_mpc::{Mppi, MppiConfig, RealtimePlanner};
/// use guro_sim::{Task, World};
/// use std::time::Duration;
///
/// let task = guro_sim::make_task("flat", 0)?;
/// let mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, horizon: 5, ..Default::default() })?;
/// let planner = RealtimePlanner::spawn(mppi, task.as_ref(), None)?;
/// let mut world = World::new(task.as_ref(), 0, 0);
/// planner.observe(world.data(), world.last_action());
/// assert!(planner.wait_for_plan(0, Duration::from_secs(30))?);
/// let mut action = vec![0.0; task.act_dim()];
/// let age = planner.action(world.data().time(), &mut action)?;
/// assert_eq!(age, Some(0.0)); // made from this very state
/// world.step_no_reset(task.as_ref(), &action);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct RealtimePlanner {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    ctrl_dt: f64,
    act_dim: usize,
}

impl std::fmt::Debug for RealtimePlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealtimePlanner").field("ctrl_dt", &self.ctrl_dt).field("act_dim", &self.act_dim).finish()
    }
}

impl RealtimePlanner {
    /// Starts `planner` on a new thread for `task`. It waits for the first
    /// [`RealtimePlanner::observe`], then plans again and again, each time from the newest
    /// state observed (a state is planned from once). `threads` sizes the rayon pool it plans
    /// on (default: rayon's global pool).
    ///
    /// # Errors
    /// [`MpcError::Realtime`] when the thread or its pool cannot be started.
    pub fn spawn<P: Planner + Send + 'static>(
        planner: P,
        task: &dyn Task,
        threads: Option<usize>,
    ) -> Result<Self, MpcError> {
        let shared = Arc::new(Shared {
            input: Mutex::new(Input::default()),
            new_state: Condvar::new(),
            output: Mutex::new(Output::default()),
            new_plan: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let pool = match threads {
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| MpcError::Realtime(format!("cannot start a pool of {n} threads: {e}")))?,
            ),
            None => None,
        };
        let data = new_data(task.model());
        let ctrl_dt = task.ctrl_dt();
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("guro-realtime-planner".into())
            .spawn(move || {
                let run = move || plan_forever(planner, data, ctrl_dt, &worker);
                match pool {
                    Some(p) => p.install(run),
                    None => run(),
                }
            })
            .map_err(|e| MpcError::Realtime(format!("cannot start the planner thread: {e}")))?;
        Ok(Self { shared, thread: Some(thread), ctrl_dt, act_dim: task.act_dim() })
    }

    /// Hands the planner the world's current state; `last_action` is the action applied in
    /// the previous control step. Returns at once: the planner picks the newest state up when
    /// its current plan is done.
    pub fn observe(&self, data: &Data, last_action: &[f64]) {
        let mut input = lock(&self.shared.input);
        state::capture(data, &mut input.state);
        input.last_action.clear();
        input.last_action.extend_from_slice(last_action);
        input.version += 1;
        self.shared.new_state.notify_one();
    }

    /// Writes into `out` the action the newest plan has for simulation time `time` (its step
    /// ⌊(time − t₀)/Δt⌋, the last one past its horizon) and returns the plan's age
    /// time − t₀ in seconds, or `None` (leaving `out` alone) while there is no plan yet.
    ///
    /// # Errors
    /// [`MpcError::Realtime`] with the planner's error once it has stopped on one;
    /// [`MpcError::Shape`] when `out` is not `act_dim` long.
    pub fn action(&self, time: f64, out: &mut [f64]) -> Result<Option<f64>, MpcError> {
        if out.len() != self.act_dim {
            return Err(MpcError::Shape { name: "out", expected: self.act_dim, got: out.len() });
        }
        let output = lock(&self.shared.output);
        if let Some(e) = &output.error {
            return Err(MpcError::Realtime(e.clone()));
        }
        let Some(plan) = &output.plan else { return Ok(None) };
        let steps = plan.actions.len() / self.act_dim;
        let age = time - plan.time;
        let k = ((age / self.ctrl_dt + 1e-6).floor().max(0.0) as usize).min(steps.saturating_sub(1));
        out.copy_from_slice(&plan.actions[k * self.act_dim..(k + 1) * self.act_dim]);
        Ok(Some(age))
    }

    /// The newest plan, if any.
    #[must_use]
    pub fn latest(&self) -> Option<TimedPlan> {
        lock(&self.shared.output).plan.clone()
    }

    /// Waits up to `timeout` until more than `count` plans have been made; returns whether
    /// they have.
    ///
    /// # Errors
    /// [`MpcError::Realtime`] with the planner's error once it has stopped on one.
    pub fn wait_for_plan(&self, count: u64, timeout: Duration) -> Result<bool, MpcError> {
        let deadline = Instant::now() + timeout;
        let mut output = lock(&self.shared.output);
        loop {
            if let Some(e) = &output.error {
                return Err(MpcError::Realtime(e.clone()));
            }
            if output.plan.as_ref().is_some_and(|p| p.count > count) {
                return Ok(true);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            output = self.shared.new_plan.wait_timeout(output, left).unwrap_or_else(PoisonError::into_inner).0;
        }
    }
}

impl Drop for RealtimePlanner {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        {
            let _input = lock(&self.shared.input);
            self.shared.new_state.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The planner thread: wait for a state newer than the last one planned from, plan, publish.
fn plan_forever<P: Planner>(mut planner: P, mut data: Data, ctrl_dt: f64, shared: &Shared) {
    let (mut state, mut last_action) = (Vec::new(), Vec::new());
    let (mut planned_version, mut last_time, mut count) = (0u64, None::<f64>, 0u64);
    loop {
        {
            let mut input = lock(&shared.input);
            while input.version == planned_version && !shared.stop.load(Ordering::Relaxed) {
                input = shared.new_state.wait(input).unwrap_or_else(PoisonError::into_inner);
            }
            if shared.stop.load(Ordering::Relaxed) {
                return;
            }
            planned_version = input.version;
            state.clone_from(&input.state);
            last_action.clone_from(&input.last_action);
        }
        let start = Instant::now();
        let result = state::restore(&mut data, &state).map_err(|e| e.to_string()).and_then(|()| {
            let time = data.time();
            let steps = last_time.map_or(1, |t| ((time - t) / ctrl_dt).round().max(0.0) as usize);
            last_time = Some(time);
            planner
                .plan_after(&data, &last_action, steps)
                .map(|p| (p.actions.clone(), p.physics_steps))
                .map_err(|e| e.to_string())
        });
        let mut output = lock(&shared.output);
        match result {
            Ok((actions, physics_steps)) => {
                count += 1;
                let plan_ms = start.elapsed().as_secs_f64() * 1e3;
                output.plan = Some(TimedPlan { time: data.time(), actions, plan_ms, physics_steps, count });
            }
            Err(e) => output.error = Some(e),
        }
        shared.new_plan.notify_all();
        if output.error.is_some() {
            return;
        }
    }
}
