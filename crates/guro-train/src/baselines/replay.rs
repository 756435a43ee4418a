//! The off-policy replay buffer of transitions (s, a, r, s', terminated): a ring of fixed
//! capacity, the oldest overwritten first, saved to safetensors for exact resume.

use std::collections::HashMap;
use std::path::Path;

use rand::{Rng, RngExt};
use safetensors::tensor::{Dtype, TensorView};

use crate::error::{Context, Result};
use guro_log::bail;

/// A ring buffer of transitions, stored row-major as f32.
#[derive(Debug, Clone, PartialEq)]
pub struct Transitions {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
}

/// A sampled minibatch, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Minibatch {
    /// s `[B, obs_dim]`.
    pub obs: Vec<f32>,
    /// a `[B, act_dim]`.
    pub actions: Vec<f32>,
    /// r `[B]`.
    pub rewards: Vec<f32>,
    /// s' `[B, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// 1 where s' is a failure state, else 0 `[B]`.
    pub terminated: Vec<f32>,
}

impl Transitions {
    /// An empty buffer for up to `capacity` transitions (memory grows as it fills).
    #[must_use]
    pub fn new(obs_dim: usize, act_dim: usize, capacity: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            capacity,
            len: 0,
            next: 0,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
        }
    }

    /// Transitions held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The observations held, row-major (in storage order).
    #[must_use]
    pub fn observations(&self) -> &[f32] {
        &self.obs[..self.len * self.obs_dim]
    }

    /// Adds one transition, overwriting the oldest when full.
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], terminated: bool) {
        let (od, ad, i) = (self.obs_dim, self.act_dim, self.next);
        let t = if terminated { 1.0 } else { 0.0 };
        if self.len < self.capacity && i == self.len {
            self.obs.extend_from_slice(obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.terminated.push(t);
            self.len += 1;
        } else {
            self.obs[i * od..(i + 1) * od].copy_from_slice(obs);
            self.actions[i * ad..(i + 1) * ad].copy_from_slice(action);
            self.rewards[i] = reward;
            self.next_obs[i * od..(i + 1) * od].copy_from_slice(next_obs);
            self.terminated[i] = t;
        }
        self.next = (i + 1) % self.capacity;
    }

    /// `batch` transitions drawn uniformly with replacement.
    ///
    /// # Panics
    /// On an empty buffer.
    pub fn sample<R: Rng + ?Sized>(&self, batch: usize, rng: &mut R) -> Minibatch {
        assert!(self.len > 0, "sampling an empty replay buffer");
        let (od, ad) = (self.obs_dim, self.act_dim);
        let mut m = Minibatch {
            obs: Vec::with_capacity(batch * od),
            actions: Vec::with_capacity(batch * ad),
            rewards: Vec::with_capacity(batch),
            next_obs: Vec::with_capacity(batch * od),
            terminated: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            let i = rng.random_range(0..self.len);
            m.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            m.actions.extend_from_slice(&self.actions[i * ad..(i + 1) * ad]);
            m.rewards.push(self.rewards[i]);
            m.next_obs.extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            m.terminated.push(self.terminated[i]);
        }
        m
    }

    /// Writes the buffer to `path` (safetensors).
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let (od, ad, n) = (self.obs_dim, self.act_dim, self.len);
        let parts = [
            ("obs", bytes(&self.obs), vec![n, od]),
            ("actions", bytes(&self.actions), vec![n, ad]),
            ("rewards", bytes(&self.rewards), vec![n]),
            ("next_obs", bytes(&self.next_obs), vec![n, od]),
            ("terminated", bytes(&self.terminated), vec![n]),
        ];
        let views = parts
            .iter()
            .map(|(name, b, shape)| Ok((name.to_string(), TensorView::new(Dtype::F32, shape.clone(), b)?)))
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .context("cannot lay out the replay buffer")?;
        let meta = HashMap::from([
            ("format".to_string(), "guro-transitions-1".to_string()),
            ("capacity".to_string(), self.capacity.to_string()),
            ("next".to_string(), self.next.to_string()),
        ]);
        safetensors::serialize_to_file(views, Some(meta), path)
            .with_context(|| format!("cannot write '{}'", path.display()))?;
        Ok(())
    }

    /// Reads a buffer written by [`Transitions::save`].
    ///
    /// # Errors
    /// A missing or corrupt file, naming it.
    pub fn load(path: &Path) -> Result<Self> {
        let bad = || format!("'{}' is not a valid GuRO-rs replay buffer", path.display());
        let raw = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
        let st = safetensors::SafeTensors::deserialize(&raw).with_context(bad)?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&raw).with_context(bad)?;
        let meta = header.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some("guro-transitions-1") {
            bail!("{}: missing the format tag", bad());
        }
        let num = |k: &str| -> Result<usize> { Ok(meta.get(k).with_context(bad)?.parse().with_context(bad)?) };
        let (capacity, next) = (num("capacity")?, num("next")?);
        let get = |name: &str| -> Result<(Vec<f32>, Vec<usize>)> {
            let t = st.tensor(name).with_context(bad)?;
            if t.dtype() != Dtype::F32 {
                bail!("{}: '{name}' is not f32", bad());
            }
            let v = t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            Ok((v, t.shape().to_vec()))
        };
        let (obs, s) = get("obs")?;
        let (actions, sa) = get("actions")?;
        let (rewards, _) = get("rewards")?;
        let (next_obs, _) = get("next_obs")?;
        let (terminated, _) = get("terminated")?;
        let (len, obs_dim, act_dim) = (s[0], s.get(1).copied().unwrap_or(0), sa.get(1).copied().unwrap_or(0));
        if rewards.len() != len || terminated.len() != len || next_obs.len() != obs.len() || len > capacity {
            bail!("{}: inconsistent sizes", bad());
        }
        Ok(Self { obs_dim, act_dim, capacity, len, next, obs, actions, rewards, next_obs, terminated })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_full_ring_overwrites_the_oldest_and_round_trips_through_a_file() {
        let mut b = Transitions::new(2, 1, 3);
        for i in 0..5 {
            let v = i as f32;
            b.push(&[v, v], &[v], v, &[v + 1.0, v + 1.0], i == 4);
        }
        assert_eq!(b.len(), 3);
        // slots hold transitions 3, 4, 2
        assert_eq!(b.observations(), &[3.0, 3.0, 4.0, 4.0, 2.0, 2.0]);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.safetensors");
        b.save(&p).unwrap();
        let c = Transitions::load(&p).unwrap();
        assert_eq!(b, c);
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let m = c.sample(8, &mut r);
        assert_eq!((m.obs.len(), m.actions.len(), m.terminated.len()), (16, 8, 8));
        std::fs::write(&p, b"junk").unwrap();
        assert!(Transitions::load(&p).unwrap_err().to_string().contains("b.safetensors"));
    }
}
