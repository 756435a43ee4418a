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
    /// Control steps the episode had left before its time limit when it ended in a failure
    /// state (0 elsewhere): how long a fallen robot would have gone on paying (see
    /// [`fall_value`]).
    pub remaining: Vec<usize>,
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
        let mut remaining = vec![0; w.len()];
        for (i, m) in w.finished_episodes() {
            if m.fell {
                remaining[*i] = task.max_steps().saturating_sub(m.length);
            }
        }
        Ok(EnvStep {
            reward: w.rewards().iter().map(|&r| r as f32).collect(),
            terminated: w.dones().iter().zip(w.truncated()).map(|(&d, &t)| d && !t).collect(),
            remaining,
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

/// The value of the state a fall leads to, when a fall is *absorbing*: the robot stays down and
/// pays the reward of the step that fell (`reward`, the task's fall cost included) in each of
/// the `remaining` steps its episode had left, discounted by `gamma`:
/// V = r (1 + γ + … + γ^{remaining − 1}).
///
/// This is the task's own cost read to the end of the episode — a failure state costs at least
/// `cost.fall` in every step it lasts, as in the planner's rollouts — where the real episode
/// stops at the fall only to save time. With the reference implementations' V = 0 instead, a
/// learner that maximises the return of these negative rewards learns to fall as early as it
/// can (BENCHMARKS.md, "Baselines").
///
/// # Example
/// ```
/// use guro_train::baselines::env::fall_value;
/// assert_eq!(fall_value(-2.0, 0, 0.5), 0.0);
/// assert_eq!(fall_value(-2.0, 3, 0.5), -2.0 * (1.0 + 0.5 + 0.25));
/// ```
#[must_use]
pub fn fall_value(reward: f32, remaining: usize, gamma: f64) -> f32 {
    if remaining == 0 {
        return 0.0;
    }
    let sum = if gamma == 1.0 { remaining as f64 } else { (1.0 - gamma.powi(remaining as i32)) / (1.0 - gamma) };
    (f64::from(reward) * sum) as f32
}

impl EnvStep {
    /// The rewards a learner learns from: the task's, where a fall ended an episode plus γ
    /// times the value of the absorbing state after it ([`fall_value`]) when `absorbing`. A
    /// learner then bootstraps a terminated transition from 0 as usual, and its target is
    /// r + γ V_fall.
    #[must_use]
    pub fn learning_rewards(&self, gamma: f64, absorbing: bool) -> Vec<f32> {
        self.reward
            .iter()
            .zip(&self.remaining)
            .map(|(&r, &rem)| if absorbing { r + (gamma * f64::from(fall_value(r, rem, gamma))) as f32 } else { r })
            .collect()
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
    normalizer.apply(&mut o);
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_fall_carries_the_value_of_staying_down_and_only_when_falls_are_absorbing() {
        let step = EnvStep {
            reward: vec![-1.0, -60.0, -2.0],
            terminated: vec![false, true, false],
            remaining: vec![0, 10, 0],
            done: vec![false, true, true],
            next_obs: vec![0.0; 3],
        };
        let r = step.learning_rewards(0.9, true);
        assert_eq!(r[0], -1.0);
        assert_eq!(r[2], -2.0, "a truncation is bootstrapped from V(s'), not charged");
        let expected = -60.0 + 0.9 * -60.0 * (1.0 - 0.9f64.powi(10)) / 0.1;
        assert!((f64::from(r[1]) - expected).abs() < 1e-3, "{} vs {expected}", r[1]);
        assert_eq!(step.learning_rewards(0.9, false), step.reward);
    }
}
