//! N worlds stepped together, in parallel with rayon, with batched outputs.
//!
//! Each world owns its `MjData` and random stream, so the results are bitwise identical
//! whatever the number of threads, and identical to [`Worlds::step_sequential`].

use std::sync::Arc;

use rayon::prelude::*;

use crate::task::{EpisodeMetrics, Task};
use crate::world::{StepOutcome, World, WorldSnapshot};
use crate::{Result, SimError};

/// A batch of worlds of one task.
///
/// # Example
/// ```
/// use guro_sim::{make_task, Worlds};
/// let task = make_task("flat", 0).unwrap();
/// let mut worlds = Worlds::new(task, 4, 42);
/// let actions = vec![0.0; 4 * worlds.act_dim()];
/// worlds.step(&actions).unwrap();
/// assert_eq!(worlds.rewards().len(), 4);
/// assert_eq!(worlds.observations().len(), 4 * worlds.obs_dim());
/// ```
pub struct Worlds {
    task: Arc<dyn Task>,
    worlds: Vec<World>,
    obs: Vec<f64>,
    rewards: Vec<f64>,
    dones: Vec<bool>,
    truncated: Vec<bool>,
    finished: Vec<(usize, EpisodeMetrics)>,
    outcomes: Vec<StepOutcome>,
    terminal_obs: Vec<f64>,
}

impl std::fmt::Debug for Worlds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Worlds").field("task", &self.task.name()).field("n", &self.worlds.len()).finish_non_exhaustive()
    }
}

impl Worlds {
    /// `n` worlds of `task`; world `i` draws its resets from stream `i` of `seed`.
    #[must_use]
    pub fn new(task: Arc<dyn Task>, n: usize, seed: u64) -> Self {
        let worlds = (0..n).map(|i| World::new(task.as_ref(), seed, i as u64)).collect();
        Self::of(task, worlds)
    }

    /// One world per entry of `seeds`, world `i` being `World::new(task, seeds[i], 0)`: the
    /// same world a single-world run (`run_episode`, `guro sim --seed`) with that seed starts
    /// from. This is the Gymnasium convention, where the vector environment's `reset(seed=s)`
    /// gives environment `i` the seed `s + i`.
    ///
    /// # Example
    /// ```
    /// use guro_sim::{make_task, World, Worlds};
    /// let task = make_task("flat", 0).unwrap();
    /// let worlds = Worlds::from_seeds(task.clone(), &[5, 6]);
    /// let single = World::new(task.as_ref(), 6, 0);
    /// assert_eq!(worlds.world(1).snapshot(), single.snapshot());
    /// ```
    #[must_use]
    pub fn from_seeds(task: Arc<dyn Task>, seeds: &[u64]) -> Self {
        let worlds = seeds.iter().map(|&s| World::new(task.as_ref(), s, 0)).collect();
        Self::of(task, worlds)
    }

    fn of(task: Arc<dyn Task>, worlds: Vec<World>) -> Self {
        let n = worlds.len();
        let obs_dim = task.obs_dim();
        let mut me = Self {
            obs: vec![0.0; n * obs_dim],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            truncated: vec![false; n],
            finished: Vec::new(),
            outcomes: vec![StepOutcome { reward: 0.0, done: false, truncated: false, finished: None }; n],
            terminal_obs: vec![0.0; n * obs_dim],
            task,
            worlds,
        };
        me.refresh_observations();
        me
    }

    fn refresh_observations(&mut self) {
        let obs_dim = self.task.obs_dim();
        let task = self.task.as_ref();
        for (w, o) in self.worlds.iter().zip(self.obs.chunks_mut(obs_dim)) {
            w.observe(task, o);
        }
    }

    /// The task.
    #[must_use]
    pub fn task(&self) -> &Arc<dyn Task> {
        &self.task
    }

    /// Number of worlds.
    #[must_use]
    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    /// Whether there are no worlds.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    /// Action dimension of the task.
    #[must_use]
    pub fn act_dim(&self) -> usize {
        self.task.act_dim()
    }

    /// Observation dimension of the task.
    #[must_use]
    pub fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    /// Current observations, `len() × obs_dim()` row-major.
    #[must_use]
    pub fn observations(&self) -> &[f64] {
        &self.obs
    }

    /// Rewards of the last step.
    #[must_use]
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Which worlds ended an episode in the last step (and were reset).
    #[must_use]
    pub fn dones(&self) -> &[bool] {
        &self.dones
    }

    /// Which of the `dones` were time-limit truncations.
    #[must_use]
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// The last observation of each episode that ended in the last step, `len() × obs_dim()`
    /// row-major: row `i` is meaningful where `dones()[i]` (elsewhere it equals the current
    /// observation). Learners bootstrap a truncated episode's value from it.
    #[must_use]
    pub fn terminal_observations(&self) -> &[f64] {
        &self.terminal_obs
    }

    /// (world index, metrics) of the episodes that ended in the last step.
    #[must_use]
    pub fn finished_episodes(&self) -> &[(usize, EpisodeMetrics)] {
        &self.finished
    }

    /// World `i`.
    #[must_use]
    pub fn world(&self, i: usize) -> &World {
        &self.worlds[i]
    }

    /// World `i`, mutably.
    pub fn world_mut(&mut self, i: usize) -> &mut World {
        &mut self.worlds[i]
    }

    fn check(&self, actions: &[f64]) -> Result<()> {
        let expected = self.worlds.len() * self.act_dim();
        if actions.len() != expected {
            return Err(SimError::Shape { name: "actions", expected, got: actions.len() });
        }
        Ok(())
    }

    /// Steps every world by one control step, in parallel on the current rayon pool.
    ///
    /// `actions` is `len() × act_dim()` row-major. Worlds whose episode ended are reset.
    ///
    /// # Errors
    /// [`SimError::Shape`] when `actions` has the wrong length.
    pub fn step(&mut self, actions: &[f64]) -> Result<()> {
        self.check(actions)?;
        let task = self.task.as_ref();
        let (act_dim, obs_dim) = (task.act_dim(), task.obs_dim());
        // One contiguous block of worlds per thread: a single task per thread per control
        // step keeps the scheduling overhead off the physics (the result does not depend on
        // the split: each world only touches its own state).
        let per = self.worlds.len().div_ceil(rayon::current_num_threads()).max(1);
        self.worlds
            .par_chunks_mut(per)
            .zip(actions.par_chunks(per * act_dim))
            .zip(self.obs.par_chunks_mut(per * obs_dim))
            .zip(self.terminal_obs.par_chunks_mut(per * obs_dim))
            .zip(self.outcomes.par_chunks_mut(per))
            .for_each(|((((ws, a), o), t), outs)| {
                for ((((w, a), o), t), out) in
                    ws.iter_mut().zip(a.chunks(act_dim)).zip(o.chunks_mut(obs_dim)).zip(t.chunks_mut(obs_dim)).zip(outs)
                {
                    *out = step_one(task, w, a, o, t);
                }
            });
        self.collect();
        Ok(())
    }

    /// Same as [`Worlds::step`] on the calling thread only (the reference for determinism).
    ///
    /// # Errors
    /// [`SimError::Shape`] when `actions` has the wrong length.
    pub fn step_sequential(&mut self, actions: &[f64]) -> Result<()> {
        self.check(actions)?;
        let task = self.task.as_ref();
        let (act_dim, obs_dim) = (task.act_dim(), task.obs_dim());
        for ((((w, a), o), t), out) in self
            .worlds
            .iter_mut()
            .zip(actions.chunks(act_dim))
            .zip(self.obs.chunks_mut(obs_dim))
            .zip(self.terminal_obs.chunks_mut(obs_dim))
            .zip(self.outcomes.iter_mut())
        {
            *out = step_one(task, w, a, o, t);
        }
        self.collect();
        Ok(())
    }

    fn collect(&mut self) {
        self.finished.clear();
        for (i, o) in self.outcomes.iter().enumerate() {
            self.rewards[i] = o.reward;
            self.dones[i] = o.done;
            self.truncated[i] = o.truncated;
            if let Some(m) = o.finished {
                self.finished.push((i, m));
            }
        }
    }

    /// Resets every world (each continues its own random stream).
    pub fn reset(&mut self) {
        let task = self.task.as_ref();
        self.worlds.iter_mut().for_each(|w| w.reset(task));
        self.refresh_observations();
    }

    /// Snapshots of every world.
    #[must_use]
    pub fn snapshot(&self) -> Vec<WorldSnapshot> {
        self.worlds.iter().map(World::snapshot).collect()
    }

    /// Restores every world from `snaps` (as returned by [`Worlds::snapshot`]).
    ///
    /// # Errors
    /// [`SimError::Shape`] if the number of snapshots differs from the number of worlds,
    /// [`SimError::StateSize`] if a state does not fit the model.
    pub fn restore(&mut self, snaps: &[WorldSnapshot]) -> Result<()> {
        if snaps.len() != self.worlds.len() {
            return Err(SimError::Shape { name: "snapshots", expected: self.worlds.len(), got: snaps.len() });
        }
        for (w, s) in self.worlds.iter_mut().zip(snaps) {
            w.restore(s)?;
        }
        self.refresh_observations();
        Ok(())
    }
}

/// [`World::step`], keeping the last observation of an episode that ends before the reset.
fn step_one(task: &dyn Task, w: &mut World, action: &[f64], obs: &mut [f64], terminal: &mut [f64]) -> StepOutcome {
    let outcome = w.step_no_reset(task, action);
    w.observe(task, terminal);
    if outcome.done {
        w.reset(task);
        w.observe(task, obs);
    } else {
        obs.copy_from_slice(terminal);
    }
    outcome
}
