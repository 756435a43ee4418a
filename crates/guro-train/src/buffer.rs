//! The replay buffer 𝒟 of Algorithm 1: real executed episodes and MPPI predicted trajectories,
//! bounded by a number of steps, oldest out first. It is saved next to every checkpoint as a
//! safetensors file (tensors `{i}.states` `[T, state_dim]`, `{i}.actions` `[T, act_dim]`,
//! `{i}.rewards` `[T]`; metadata `kinds` and `start_timesteps` as JSON lists), so `--resume`
//! continues with exactly the data the run had and Python can read it.

use std::collections::HashMap;
use std::path::Path;

use crate::error::{Context, Result};
use guro_dt::Trajectory;
use guro_log::bail;
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

/// Where a stored trajectory came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryKind {
    /// A real episode executed on the simulation with MPPI acting.
    Episode,
    /// MPPI's predicted locally optimal trajectory at one control step.
    Prediction,
}

/// How many of each kind the buffer holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BufferCounts {
    /// Real episodes.
    pub episodes: usize,
    /// Predicted trajectories.
    pub predictions: usize,
    /// Steps of real episodes.
    pub episode_steps: usize,
    /// Steps of predicted trajectories.
    pub prediction_steps: usize,
}

/// A FIFO buffer of trajectories bounded by the total number of steps.
#[derive(Debug, Clone, Default)]
pub struct ReplayBuffer {
    capacity_steps: usize,
    trajectories: Vec<Trajectory>,
    kinds: Vec<TrajectoryKind>,
    steps: usize,
}

impl ReplayBuffer {
    /// An empty buffer holding at most `capacity_steps` steps.
    #[must_use]
    pub fn new(capacity_steps: usize) -> Self {
        Self { capacity_steps, ..Self::default() }
    }

    /// Adds a trajectory (empty ones are ignored) and drops the oldest ones beyond capacity.
    ///
    /// # Example
    /// ```
    /// use guro_train::{ReplayBuffer, TrajectoryKind};
    /// let t = |n: usize| guro_dt::Trajectory { states: vec![0.0; n], actions: vec![0.0; n], rewards: vec![0.0; n], start_timestep: 0 };
    /// let mut b = ReplayBuffer::new(10);
    /// b.push(TrajectoryKind::Episode, t(6));
    /// b.push(TrajectoryKind::Prediction, t(6)); // 12 > 10: the episode goes
    /// assert_eq!(b.counts().episodes, 0);
    /// assert_eq!(b.counts().predictions, 1);
    /// ```
    pub fn push(&mut self, kind: TrajectoryKind, trajectory: Trajectory) {
        if trajectory.is_empty() {
            return;
        }
        self.steps += trajectory.len();
        self.trajectories.push(trajectory);
        self.kinds.push(kind);
        let mut drop = 0;
        let mut steps = self.steps;
        while steps > self.capacity_steps && drop + 1 < self.trajectories.len() {
            steps -= self.trajectories[drop].len();
            drop += 1;
        }
        if drop > 0 {
            self.trajectories.drain(..drop);
            self.kinds.drain(..drop);
            self.steps = steps;
        }
    }

    /// The stored trajectories, oldest first.
    #[must_use]
    pub fn trajectories(&self) -> &[Trajectory] {
        &self.trajectories
    }

    /// Kind of each stored trajectory.
    #[must_use]
    pub fn kinds(&self) -> &[TrajectoryKind] {
        &self.kinds
    }

    /// Total steps stored.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether nothing is stored.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    /// Counts of each kind.
    #[must_use]
    pub fn counts(&self) -> BufferCounts {
        let mut c = BufferCounts::default();
        for (t, k) in self.trajectories.iter().zip(&self.kinds) {
            match k {
                TrajectoryKind::Episode => {
                    c.episodes += 1;
                    c.episode_steps += t.len();
                }
                TrajectoryKind::Prediction => {
                    c.predictions += 1;
                    c.prediction_steps += t.len();
                }
            }
        }
        c
    }

    /// Writes the buffer to `path` (temporary file, then rename).
    ///
    /// # Errors
    /// I/O errors naming the path.
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let mut data: Vec<(String, Vec<u8>, Vec<usize>)> = Vec::with_capacity(3 * self.trajectories.len());
        for (i, t) in self.trajectories.iter().enumerate() {
            let n = t.len();
            data.push((format!("{i}.states"), bytes(&t.states), vec![n, t.states.len() / n]));
            data.push((format!("{i}.actions"), bytes(&t.actions), vec![n, t.actions.len() / n]));
            data.push((format!("{i}.rewards"), bytes(&t.rewards), vec![n]));
        }
        let views = data
            .iter()
            .map(|(name, b, shape)| Ok((name.clone(), TensorView::new(Dtype::F32, shape.clone(), b)?)))
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .context("cannot lay out the replay buffer")?;
        let starts: Vec<usize> = self.trajectories.iter().map(|t| t.start_timestep).collect();
        let meta = HashMap::from([
            ("format".to_string(), "guro-replay-buffer-1".to_string()),
            ("capacity_steps".to_string(), self.capacity_steps.to_string()),
            ("kinds".to_string(), serde_json::to_string(&self.kinds)?),
            ("start_timesteps".to_string(), serde_json::to_string(&starts)?),
        ]);
        let tmp = path.with_extension("tmp");
        safetensors::serialize_to_file(views, Some(meta), &tmp)
            .with_context(|| format!("cannot write the replay buffer '{}'", path.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("cannot write the replay buffer '{}'", path.display()))?;
        Ok(())
    }

    /// Reads a buffer written by [`ReplayBuffer::save`].
    ///
    /// # Errors
    /// Unreadable, truncated or foreign files, naming the path.
    pub fn load(path: &Path) -> Result<Self> {
        let bad = || format!("'{}' is not a valid GuRO replay buffer", path.display());
        let raw = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&raw).with_context(bad)?;
        let meta = header.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some("guro-replay-buffer-1") {
            bail!("{}: missing the guro-replay-buffer-1 format tag", bad());
        }
        let get = |k: &str| meta.get(k).with_context(|| format!("{}: no '{k}' metadata", bad()));
        let capacity_steps: usize = get("capacity_steps")?.parse().with_context(bad)?;
        let kinds: Vec<TrajectoryKind> = serde_json::from_str(get("kinds")?).with_context(bad)?;
        let starts: Vec<usize> = serde_json::from_str(get("start_timesteps")?).with_context(bad)?;
        if kinds.len() != starts.len() {
            bail!("{}: {} kinds but {} start timesteps", bad(), kinds.len(), starts.len());
        }
        let st = safetensors::SafeTensors::deserialize(&raw).with_context(bad)?;
        let floats = |name: String| -> Result<Vec<f32>> {
            let t = st.tensor(&name).with_context(|| format!("{}: no tensor '{name}'", bad()))?;
            if t.dtype() != Dtype::F32 {
                bail!("{}: tensor '{name}' is not f32", bad());
            }
            Ok(t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        };
        let mut b = Self::new(capacity_steps);
        for (i, (kind, start)) in kinds.into_iter().zip(starts).enumerate() {
            let t = Trajectory {
                states: floats(format!("{i}.states"))?,
                actions: floats(format!("{i}.actions"))?,
                rewards: floats(format!("{i}.rewards"))?,
                start_timestep: start,
            };
            b.steps += t.len();
            b.trajectories.push(t);
            b.kinds.push(kind);
        }
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(n: usize, v: f32) -> Trajectory {
        Trajectory { states: vec![v; 3 * n], actions: vec![-v; 2 * n], rewards: vec![v; n], start_timestep: 7 }
    }

    #[test]
    fn fifo_keeps_the_newest_within_capacity() {
        let mut b = ReplayBuffer::new(10);
        for i in 0..5 {
            b.push(TrajectoryKind::Prediction, traj(3, i as f32));
        }
        assert_eq!(b.steps(), 9);
        assert_eq!(b.trajectories()[0].rewards[0], 2.0);
        // a trajectory longer than the capacity is still kept alone
        b.push(TrajectoryKind::Episode, traj(20, 9.0));
        assert_eq!(b.trajectories().len(), 1);
        assert_eq!(b.counts(), BufferCounts { episodes: 1, predictions: 0, episode_steps: 20, prediction_steps: 0 });
    }

    #[test]
    fn save_load_round_trip_is_exact_and_corruption_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let mut b = ReplayBuffer::new(100);
        b.push(TrajectoryKind::Episode, traj(4, 0.1));
        b.push(TrajectoryKind::Prediction, traj(2, -3.5));
        let p = dir.path().join("buffer.safetensors");
        b.save(&p).unwrap();
        let c = ReplayBuffer::load(&p).unwrap();
        assert_eq!(c.trajectories(), b.trajectories());
        assert_eq!(c.kinds(), b.kinds());
        assert_eq!(c.steps(), 6);
        std::fs::write(&p, b"junk").unwrap();
        let e = format!("{:#}", ReplayBuffer::load(&p).unwrap_err());
        assert!(e.contains("buffer.safetensors"), "{e}");
    }
}
