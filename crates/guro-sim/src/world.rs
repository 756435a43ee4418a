//! One world: an `MjData` over the task's shared model, plus the episode bookkeeping.

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::Result;
use crate::state;
use crate::task::{Data, EpisodeMetrics, SimRng, Task, new_data};

/// What one control step of one world produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// r_t = −ℓ.
    pub reward: f64,
    /// The episode ended (failure or time limit); the world has been reset.
    pub done: bool,
    /// The episode ended by the time limit, not by failure.
    pub truncated: bool,
    /// The metrics of the episode that just ended, when `done`.
    pub finished: Option<EpisodeMetrics>,
}

/// Everything needed to put a world back exactly as it was. It serialises (serde) losslessly,
/// the random generator as its seed, stream and word position, so a learner's checkpoint can
/// hold its worlds mid-episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldSnapshot {
    /// `mjSTATE_INTEGRATION` state.
    pub state: Vec<f64>,
    /// Action of the previous control step.
    pub last_action: Vec<f64>,
    /// The world's random generator.
    #[serde(with = "rng_state")]
    pub rng: SimRng,
    /// Control steps so far in the episode.
    pub step: usize,
    /// Return so far in the episode.
    pub ret: f64,
    /// Progress coordinate at the start of the episode.
    pub start_progress: f64,
    /// Episodes finished by this world.
    pub episodes: u64,
}

/// One simulated robot: its `MjData` and episode state.
pub struct World {
    data: Data,
    last_action: Vec<f64>,
    rng: SimRng,
    step: usize,
    ret: f64,
    start_progress: f64,
    episodes: u64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("step", &self.step).field("episodes", &self.episodes).finish_non_exhaustive()
    }
}

impl World {
    /// A world of `task`, reset from a random stream chosen by (`seed`, `stream`).
    ///
    /// Worlds with the same seed and stream are identical; different streams are independent.
    ///
    /// # Example
    /// ```
    /// use guro_sim::{make_task, World, Task};
    /// let task = make_task("flat", 0).unwrap();
    /// let mut w = World::new(task.as_ref(), 0, 0);
    /// let mut obs = vec![0.0; task.obs_dim()];
    /// let out = w.step(task.as_ref(), &[0.0; 12], &mut obs);
    /// assert!(out.reward.is_finite() && !out.done);
    /// ```
    #[must_use]
    pub fn new(task: &dyn Task, seed: u64, stream: u64) -> Self {
        let mut rng = SimRng::seed_from_u64(seed);
        rng.set_stream(stream);
        let mut w = Self {
            data: new_data(task.model()),
            last_action: vec![0.0; task.act_dim()],
            rng,
            step: 0,
            ret: 0.0,
            start_progress: 0.0,
            episodes: 0,
        };
        w.reset(task);
        w
    }

    /// Starts a new episode from the task's reset distribution.
    pub fn reset(&mut self, task: &dyn Task) {
        task.reset(&mut self.data, &mut self.rng);
        self.last_action.iter_mut().for_each(|a| *a = 0.0);
        self.step = 0;
        self.ret = 0.0;
        self.start_progress = task.progress(&self.data);
    }

    /// The simulation state.
    #[must_use]
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Mutable simulation state (for planners that set states directly).
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }

    /// Action applied in the previous control step.
    #[must_use]
    pub fn last_action(&self) -> &[f64] {
        &self.last_action
    }

    /// Control steps so far in the current episode.
    #[must_use]
    pub fn episode_step(&self) -> usize {
        self.step
    }

    /// Episodes finished so far.
    #[must_use]
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Return accumulated in the current episode.
    #[must_use]
    pub fn episode_return(&self) -> f64 {
        self.ret
    }

    /// Progress (m) made in the current episode.
    #[must_use]
    pub fn episode_progress(&self, task: &dyn Task) -> f64 {
        task.progress(&self.data) - self.start_progress
    }

    /// Writes the current observation into `out`.
    pub fn observe(&self, task: &dyn Task, out: &mut [f64]) {
        task.observe(&self.data, &self.last_action, out);
    }

    /// Applies `action` for one control step (`substeps` physics steps), scores it, resets the
    /// world if the episode ended, and writes the next observation into `obs`.
    pub fn step(&mut self, task: &dyn Task, action: &[f64], obs: &mut [f64]) -> StepOutcome {
        let (outcome, _) = self.advance(task, action);
        let outcome = self.finish(task, outcome);
        self.observe(task, obs);
        outcome
    }

    /// Like [`World::step`] but without the automatic reset: returns the outcome with
    /// `finished` filled when the episode ended; the world stays in its final state.
    pub fn step_no_reset(&mut self, task: &dyn Task, action: &[f64]) -> StepOutcome {
        let (mut outcome, fell) = self.advance(task, action);
        if outcome.done {
            self.episodes += 1;
            outcome.finished = Some(self.metrics(task, fell));
        }
        outcome
    }

    fn advance(&mut self, task: &dyn Task, action: &[f64]) -> (StepOutcome, bool) {
        task.apply_action(&mut self.data, action);
        let unstable_before = state::instabilities(&self.data);
        for _ in 0..task.substeps() {
            self.data.step();
        }
        let cost = task.stage_cost(&self.data, action, &self.last_action);
        // A simulation that blew up (and was reset by MuJoCo) ends the episode as a failure.
        let fell = task.terminated(&self.data) || state::instabilities(&self.data) != unstable_before;
        let n = self.last_action.len();
        self.last_action.copy_from_slice(&action[..n]);
        self.step += 1;
        let reward = -cost;
        self.ret += reward;
        let truncated = !fell && self.step >= task.max_steps();
        (StepOutcome { reward, done: fell || truncated, truncated, finished: None }, fell)
    }

    fn finish(&mut self, task: &dyn Task, mut outcome: StepOutcome) -> StepOutcome {
        if outcome.done {
            self.episodes += 1;
            outcome.finished = Some(self.metrics(task, !outcome.truncated));
            self.reset(task);
        }
        outcome
    }

    /// Metrics of the episode so far, as if it ended now (`fell` as given).
    #[must_use]
    pub fn metrics(&self, task: &dyn Task, fell: bool) -> EpisodeMetrics {
        let progress_m = self.episode_progress(task);
        EpisodeMetrics {
            return_: self.ret,
            mean_reward: if self.step > 0 { self.ret / self.step as f64 } else { 0.0 },
            progress_m,
            success: task.success(progress_m, fell),
            fell,
            length: self.step,
        }
    }

    /// Captures the world exactly.
    #[must_use]
    pub fn snapshot(&self) -> WorldSnapshot {
        let mut s = Vec::new();
        state::capture(&self.data, &mut s);
        WorldSnapshot {
            state: s,
            last_action: self.last_action.clone(),
            rng: self.rng.clone(),
            step: self.step,
            ret: self.ret,
            start_progress: self.start_progress,
            episodes: self.episodes,
        }
    }

    /// Puts the world back to `snap`. The derived quantities (positions, contacts) are
    /// recomputed with `mj_forward`, which leaves the integration state untouched.
    ///
    /// # Errors
    /// [`crate::SimError::StateSize`] when the snapshot belongs to another model.
    pub fn restore(&mut self, snap: &WorldSnapshot) -> Result<()> {
        state::restore(&mut self.data, &snap.state)?;
        self.data.forward();
        self.last_action.clone_from(&snap.last_action);
        self.rng = snap.rng.clone();
        self.step = snap.step;
        self.ret = snap.ret;
        self.start_progress = snap.start_progress;
        self.episodes = snap.episodes;
        Ok(())
    }
}

/// [`SimRng`] as (seed, stream, word position): the generator's whole state.
mod rng_state {
    use rand::SeedableRng;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::task::SimRng;

    #[derive(Serialize, Deserialize)]
    struct State {
        seed: [u8; 32],
        stream: u64,
        /// As a string: JSON numbers cannot hold every u128.
        word_pos: String,
    }

    pub fn serialize<S: Serializer>(rng: &SimRng, s: S) -> Result<S::Ok, S::Error> {
        State { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<SimRng, D::Error> {
        let st = State::deserialize(d)?;
        let pos: u128 = st.word_pos.parse().map_err(serde::de::Error::custom)?;
        let mut rng = SimRng::from_seed(st.seed);
        rng.set_stream(st.stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}
