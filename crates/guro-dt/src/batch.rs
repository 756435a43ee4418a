//! Trajectories, returns-to-go and batches of left-padded windows.

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use rand::{Rng, RngExt};

use crate::Window;

/// One stored trajectory: T steps of (observation, action, reward).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Observations, T × state_dim row-major.
    pub states: Vec<f32>,
    /// Actions, T × act_dim row-major.
    pub actions: Vec<f32>,
    /// Rewards r_t, T.
    pub rewards: Vec<f32>,
    /// Episode timestep of the first step (MPC predictions start mid-episode).
    pub start_timestep: usize,
}

impl Trajectory {
    /// Number of steps T.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the trajectory has no steps.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// Discounted returns-to-go R̂_i = Σ_{j ≥ i} γ^{j−i} r_j (the paper's definition, γ = 0.99).
///
/// # Example
/// ```
/// let r = guro_dt::returns_to_go(&[1.0, 1.0, 1.0], 0.5);
/// assert_eq!(r, vec![1.75, 1.5, 1.0]);
/// ```
#[must_use]
pub fn returns_to_go(rewards: &[f32], gamma: f32) -> Vec<f32> {
    let mut out = vec![0.0; rewards.len()];
    let mut acc = 0.0;
    for i in (0..rewards.len()).rev() {
        acc = rewards[i] + gamma * acc;
        out[i] = acc;
    }
    out
}

/// Picks a trajectory with probability proportional to its length (as Online-DT does).
///
/// # Panics
/// If `trajectories` is empty or all are empty.
pub fn sample_trajectory_index<R: Rng + ?Sized>(trajectories: &[Trajectory], rng: &mut R) -> usize {
    let total: usize = trajectories.iter().map(Trajectory::len).sum();
    assert!(total > 0, "no steps to sample from");
    let mut u = rng.random_range(0..total);
    for (i, t) in trajectories.iter().enumerate() {
        if u < t.len() {
            return i;
        }
        u -= t.len();
    }
    unreachable!()
}

/// Builds a batch of `batch` windows of length ≤ `context`: each from a trajectory sampled ∝
/// length, ending at a uniformly chosen step, left-padded with zeros and mask `false`.
/// Timesteps are clamped to `max_timestep − 1`.
///
/// # Shapes
/// see [`Window`]
pub fn sample_windows<R: Rng + ?Sized>(
    trajectories: &[Trajectory],
    batch: usize,
    context: usize,
    gamma: f32,
    max_timestep: usize,
    rng: &mut R,
    device: &Device,
) -> Window {
    let picks: Vec<(usize, usize)> = (0..batch)
        .map(|_| {
            let i = sample_trajectory_index(trajectories, rng);
            let end = rng.random_range(0..trajectories[i].len());
            (i, end)
        })
        .collect();
    windows_at(trajectories, &picks, context, gamma, max_timestep, device)
}

/// The windows ending at the given (trajectory, last step) pairs (inclusive).
///
/// # Panics
/// If a pick names a step outside its trajectory.
///
/// # Shapes
/// see [`Window`]
pub fn windows_at(
    trajectories: &[Trajectory],
    picks: &[(usize, usize)],
    context: usize,
    gamma: f32,
    max_timestep: usize,
    device: &Device,
) -> Window {
    let first = &trajectories[picks[0].0];
    let sd = first.states.len() / first.len();
    let ad = first.actions.len() / first.len();
    let b = picks.len();
    let (mut s, mut a, mut r) = (vec![0f32; b * context * sd], vec![0f32; b * context * ad], vec![0f32; b * context]);
    let (mut ts, mut m) = (vec![0i64; b * context], vec![false; b * context]);
    for (row, &(i, end)) in picks.iter().enumerate() {
        let traj = &trajectories[i];
        assert!(end < traj.len(), "window end {end} is outside trajectory {i} of {} steps", traj.len());
        let rtg = returns_to_go(&traj.rewards, gamma);
        let start = (end + 1).saturating_sub(context);
        let n = end + 1 - start;
        let pad = context - n;
        for j in 0..n {
            let (src, dst) = (start + j, row * context + pad + j);
            s[dst * sd..(dst + 1) * sd].copy_from_slice(&traj.states[src * sd..(src + 1) * sd]);
            a[dst * ad..(dst + 1) * ad].copy_from_slice(&traj.actions[src * ad..(src + 1) * ad]);
            r[dst] = rtg[src];
            ts[dst] = (traj.start_timestep + src).min(max_timestep - 1) as i64;
            m[dst] = true;
        }
    }
    Window {
        states: Tensor::from_data(TensorData::new(s, [b, context, sd]), device),
        actions: Tensor::from_data(TensorData::new(a, [b, context, ad]), device),
        returns_to_go: Tensor::from_data(TensorData::new(r, [b, context, 1]), device),
        timesteps: Tensor::<2, Int>::from_data(TensorData::new(ts, [b, context]), device),
        mask: Tensor::<2, Bool>::from_data(TensorData::new(m, [b, context]), device),
    }
}
