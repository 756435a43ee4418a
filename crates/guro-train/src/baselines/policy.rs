//! A baseline's policy on disk and acting alone: `policy.ckpt` (what `guro eval --checkpoint`
//! reads for SAC and TRPO runs) and its evaluation on held-out seeds.
//!
//! The file is `GURO-MLP 1\n`, the length of the metadata (u64, little endian), the metadata
//! as JSON ([`PolicyMeta`]: the network's shape, the observation normaliser, the action space,
//! the algorithm), then burn's record of the weights.

use std::io::Write;
use std::path::Path;

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use guro_dt::ObsNormalizer;
use guro_sim::{BoxError, Controller, EpisodeMetrics, Task, World};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::nets::{GaussianMlp, GaussianMlpConfig, matrix, values};
use crate::ActionSpace;
use crate::error::{Context, Result};
use crate::eval::{EvalLog, evaluate_controller};
use guro_log::{bail, write_atomic};

const MAGIC: &[u8] = b"GURO-MLP 1\n";

/// What a policy file says about its policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyMeta {
    /// The algorithm that trained it (`sac`, `trpo`).
    pub algo: String,
    /// The task it was trained on.
    pub task: String,
    /// The training iteration it was saved at.
    pub iteration: usize,
    /// The network's shape.
    pub config: GaussianMlpConfig,
    /// Observation normalisation (fitted on the run's first data, then fixed).
    pub normalizer: ObsNormalizer,
    /// How its output is executed.
    pub action_space: ActionSpace,
    /// The observation encoding it was trained on ([`guro_sim::Task::obs_encoding`]; `None`,
    /// and absent in files written before encodings were recorded: the original one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_encoding: Option<String>,
}

/// Whether the file at `path` is a baseline policy file (by its header).
#[must_use]
pub fn is_policy_file(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; MAGIC.len()];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && head == MAGIC
}

/// Writes `policy` with `meta` to `path` (atomically).
///
/// # Errors
/// I/O errors naming the file.
pub fn save_policy(path: &Path, policy: &GaussianMlp, meta: &PolicyMeta) -> Result<()> {
    let weights = policy
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| guro_log::ContextError::msg(format!("cannot serialise the policy: {e:?}")))?;
    let meta = serde_json::to_vec(meta)?;
    let mut bytes = Vec::with_capacity(MAGIC.len() + 8 + meta.len() + weights.len());
    bytes.write_all(MAGIC).and_then(|()| bytes.write_all(&(meta.len() as u64).to_le_bytes())).context("in memory")?;
    bytes.extend_from_slice(&meta);
    bytes.extend_from_slice(&weights);
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Reads a policy file written by [`save_policy`], building the network on `device`.
///
/// # Errors
/// An unreadable, foreign, truncated or inconsistent file, naming it.
pub fn load_policy(path: &Path, device: &Device) -> Result<(GaussianMlp, PolicyMeta)> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    let what = || format!("'{}' is not a valid GuRO-rs baseline policy", path.display());
    let Some(rest) = bytes.strip_prefix(MAGIC) else { bail!("{}: missing the GURO-MLP header", what()) };
    if rest.len() < 8 {
        bail!("{}: truncated header", what());
    }
    let n = u64::from_le_bytes(rest[..8].try_into().unwrap_or([0; 8])) as usize;
    let rest = &rest[8..];
    if rest.len() < n {
        bail!("{}: truncated metadata", what());
    }
    let meta: PolicyMeta = serde_json::from_slice(&rest[..n]).with_context(what)?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(rest[n..].to_vec()))
        .map_err(|e| guro_log::ContextError::msg(format!("{}: bad weights: {e:?}", what())))?;
    // the weights are replaced by the file's, so any generator will do
    let policy = meta.config.init(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0), device);
    let policy = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| policy.load_record(record)))
        .map_err(|_| guro_log::ContextError::msg(format!("{}: the weights do not fit its configuration", what())))?;
    Ok((policy, meta))
}

/// A policy acting alone: the deterministic action (tanh μ or clamped μ) for the normalised
/// observation, executed in its action space.
pub struct PolicyController<'a> {
    policy: &'a GaussianMlp,
    normalizer: &'a ObsNormalizer,
    space: ActionSpace,
    device: Device,
    obs: Vec<f64>,
}

impl<'a> PolicyController<'a> {
    /// `policy` (in inference mode, on `device`) with its normaliser and action space.
    #[must_use]
    pub fn new(policy: &'a GaussianMlp, normalizer: &'a ObsNormalizer, space: ActionSpace, device: &Device) -> Self {
        Self { policy, normalizer, space, device: device.clone(), obs: Vec::new() }
    }
}

impl Controller for PolicyController<'_> {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> std::result::Result<(), BoxError> {
        self.obs.resize(task.obs_dim(), 0.0);
        world.observe(task, &mut self.obs);
        let mut a = mlp_action(self.policy, self.normalizer, &self.device, &self.obs);
        self.space.execute(task, world.data().time(), &mut a);
        action.copy_from_slice(&a[..action.len()]);
        Ok(())
    }
}

/// The policy's deterministic output (tanh μ or clamped μ) for one raw observation, before its
/// action space is applied.
pub(crate) fn mlp_action(policy: &GaussianMlp, normalizer: &ObsNormalizer, device: &Device, obs: &[f64]) -> Vec<f64> {
    let mut o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    normalizer.apply(&mut o);
    values(policy.deterministic(matrix(o, 1, device))).iter().map(|&v| f64::from(v)).collect()
}

/// The policy acting alone on one episode per world seed (see [`evaluate_controller`]).
///
/// # Errors
/// Log write errors.
pub fn evaluate_policy(
    policy: &GaussianMlp,
    meta: &PolicyMeta,
    task: &dyn Task,
    seeds: &[u64],
    device: &Device,
    log: Option<EvalLog<'_>>,
) -> Result<Vec<EpisodeMetrics>> {
    let mut c = PolicyController::new(policy, &meta.normalizer, meta.action_space, device);
    let describe = json!({ "controller": meta.algo });
    evaluate_controller(task, seeds, &mut c, describe, &format!("{} policy", meta.algo), log, |_| {})
}
