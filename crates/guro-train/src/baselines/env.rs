//! The task's parallel worlds as a model-free learner sees them: observations, actions in the
//! learner's action space, rewards, terminations (a fall) apart from truncations (the time
//! limit), the last observation of every ended episode, and the step accounting.

use std::sync::Arc;

use guro_dt::ObsNormalizer;
use guro_sim::{EpisodeMetrics, Task, WorldSnapshot, Worlds};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::ActionSpace;
use crate::error::Result;
use crate::eval::EVAL_SEED_BASE;
use guro_sim::seed::mix;

/// What one step of every world produced (rows in world order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnvStep {
    /// r_t.
    pub reward: Vec<f32>,
    /// The episode ended in a failure state (no bootstrap from s_{t+1}).
    pub terminated: Vec<bool>,
    /// The episode ended, by failure or by the time limit (the world was reset).
    pub done: Vec<bool>,
    /// s_{t+1} (raw): the last observation of the episode where it ended, else the next one.
    pub next_obs: Vec<f32>,
}

/// N worlds of one task stepped in parallel (rayon; bitwise the same for any thread count).
pub struct VecEnv {
    worlds: Worlds,
    space: ActionSpace,
    finished: Vec<EpisodeMetrics>,
}

/// A [`VecEnv`] frozen for a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VecEnvState {
    /// Every world.
    pub worlds: Vec<WorldSnapshot>,
    /// Episodes that ended but were not yet reported.
    pub finished: Vec<EpisodeMetrics>,
}

impl VecEnv {
    /// `n` worlds of `task` for run seed `seed`: world i resets from stream i of a seed below
    /// [`EVAL_SEED_BASE`], so training never starts from an evaluation episode's state.
    #[must_use]
    pub fn new(task: Arc<dyn Task>, n: usize, seed: u64, space: ActionSpace) -> Self {
        let worlds = Worlds::new(task, n, mix(seed, u64::MAX - 1, 0) % EVAL_SEED_BASE);
        Self { worlds, space, finished: Vec::new() }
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

    /// The task.
    #[must_use]
    pub fn task(&self) -> &Arc<dyn Task> {
        self.worlds.task()
    }

    /// The current observations (raw), `len() × obs_dim` row-major.
    #[must_use]
    pub fn observations(&self) -> Vec<f32> {
        self.worlds.observations().iter().map(|&v| v as f32).collect()
    }

    /// Steps every world with the learner's outputs (`len() × act_dim`, each in [−1, 1]),
    /// executed in the action space at each world's time.
    ///
    /// # Errors
    /// Outputs of the wrong length.
    pub fn step(&mut self, outputs: &[f32]) -> Result<EnvStep> {
        let task = self.worlds.task().clone();
        let ad = task.act_dim();
        let mut actions: Vec<f64> = outputs.iter().map(|&v| f64::from(v)).collect();
        for (i, a) in actions.chunks_mut(ad).enumerate() {
            self.space.execute(task.as_ref(), self.worlds.world(i).data().time(), a);
        }
        self.worlds.step(&actions)?;
        let w = &self.worlds;
        let od = task.obs_dim();
        let mut next_obs: Vec<f32> = w.observations().iter().map(|&v| v as f32).collect();
        for (i, &d) in w.dones().iter().enumerate() {
            if d {
                let t = &w.terminal_observations()[i * od..(i + 1) * od];
                next_obs[i * od..(i + 1) * od].iter_mut().zip(t).for_each(|(o, &v)| *o = v as f32);
            }
        }
        self.finished.extend(w.finished_episodes().iter().map(|(_, m)| *m));
        Ok(EnvStep {
            reward: w.rewards().iter().map(|&r| r as f32).collect(),
            terminated: w.dones().iter().zip(w.truncated()).map(|(&d, &t)| d && !t).collect(),
            done: w.dones().to_vec(),
            next_obs,
        })
    }

    /// The episodes that ended since the last call.
    pub fn take_finished(&mut self) -> Vec<EpisodeMetrics> {
        std::mem::take(&mut self.finished)
    }

    /// Everything needed to continue exactly.
    #[must_use]
    pub fn state(&self) -> VecEnvState {
        VecEnvState { worlds: self.worlds.snapshot(), finished: self.finished.clone() }
    }

    /// Puts the worlds back to `state`.
    ///
    /// # Errors
    /// A state of another task or number of worlds.
    pub fn restore(&mut self, state: &VecEnvState) -> Result<()> {
        self.worlds.restore(&state.worlds)?;
        self.finished.clone_from(&state.finished);
        Ok(())
    }
}

/// A generator for draw `index` of purpose `stream` in a run of seed `seed`: every random
/// draw of a baseline comes from one of these, so a run is reproducible, resumable exactly and
/// independent of the thread count.
#[must_use]
pub fn rng(seed: u64, stream: u64, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(seed, stream, index))
}

/// Normalised copies of row-major observations.
#[must_use]
pub fn normalized(normalizer: &ObsNormalizer, obs: &[f32]) -> Vec<f32> {
    let mut o = obs.to_vec();
    let d = normalizer.mean.len();
    for row in o.chunks_mut(d) {
        normalizer.apply(row);
    }
    o
}
