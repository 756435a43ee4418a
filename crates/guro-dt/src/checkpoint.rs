//! Checkpoints (weights + config + observation normalisation, one file, written atomically)
//! and a safetensors export for PyTorch.
//!
//! File layout: the magic line `GURO-DT 1\n`, a little-endian `u64` length, that many bytes of
//! JSON metadata ([`CheckpointMeta`]), then burn's serialised module record.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{ModuleRecord, ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};

use crate::{DecisionTransformer, DecisionTransformerConfig};

const MAGIC: &[u8] = b"GURO-DT 1\n";

/// Errors reading or writing checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("cannot access checkpoint '{}': {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a GuRO-DT checkpoint, or it is truncated or damaged.
    #[error("'{}' is not a valid GuRO-DT checkpoint: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Per-dimension observation normalisation: (s − mean) / std.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    /// Mean of each observation dimension.
    pub mean: Vec<f32>,
    /// The divisor of each observation dimension: its standard deviation (≥ 1e-6), or a
    /// fixed scale ([`ObsNormalizer::with_fixed_scale`]).
    pub std: Vec<f32>,
}

impl ObsNormalizer {
    /// The identity normalisation for `dim` observations.
    #[must_use]
    pub fn identity(dim: usize) -> Self {
        Self { mean: vec![0.0; dim], std: vec![1.0; dim] }
    }

    /// Statistics of `states` (rows of `dim` values).
    ///
    /// # Example
    /// ```
    /// let n = guro_dt::ObsNormalizer::fit(&[0.0, 10.0, 2.0, 10.0], 2);
    /// assert_eq!(n.mean, vec![1.0, 10.0]);
    /// assert_eq!(n.std[1], 1e-6); // constant dimension: floor
    /// ```
    #[must_use]
    pub fn fit(states: &[f32], dim: usize) -> Self {
        let n = (states.len() / dim).max(1) as f64;
        let mut mean = vec![0f64; dim];
        for row in states.chunks(dim) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += f64::from(*v) / n;
            }
        }
        let mut var = vec![0f64; dim];
        for row in states.chunks(dim) {
            for ((s, v), m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (f64::from(*v) - m).powi(2) / n;
            }
        }
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            std: var.iter().map(|&v| (v.sqrt() as f32).max(1e-6)).collect(),
        }
    }

    /// Replaces the std of the dimensions in `dims` by the fixed `scale` (their means stay
    /// fitted), for inputs whose spread in the data is no measure of their range (see
    /// `guro_sim::Task::fixed_obs_scales`).
    ///
    /// # Panics
    /// If `dims` reaches past the observation or `scale` is not a positive finite number (the
    /// scales are a task's constants, not user input).
    ///
    /// # Example
    /// ```
    /// let n = guro_dt::ObsNormalizer::fit(&[0.0, 0.40, 0.0, 0.42], 2).with_fixed_scale(1..2, 0.2);
    /// assert_eq!(n.std, vec![1e-6, 0.2]);
    /// assert!((n.mean[1] - 0.41).abs() < 1e-6);
    /// ```
    #[must_use]
    pub fn with_fixed_scale(mut self, dims: std::ops::Range<usize>, scale: f32) -> Self {
        assert!(scale.is_finite() && scale > 0.0, "observation scale {scale} is not a positive finite number");
        self.std[dims].iter_mut().for_each(|s| *s = scale);
        self
    }

    /// Normalises `s` in place.
    pub fn apply(&self, s: &mut [f32]) {
        for (i, v) in s.iter_mut().enumerate() {
            let d = i % self.mean.len();
            *v = (*v - self.mean[d]) / self.std[d];
        }
    }
}

/// Everything in a checkpoint besides the weights.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// The model configuration.
    pub config: DecisionTransformerConfig,
    /// Observation normalisation.
    pub normalizer: ObsNormalizer,
    /// Free-form extra state of the caller (optimiser, iteration, ...), as JSON.
    #[serde(default)]
    pub extra: serde_json::Value,
}

/// Writes `model` and `meta` to `path` through a temporary sibling file and a rename, so a crash
/// never leaves a half-written checkpoint.
///
/// # Errors
/// [`CheckpointError::Io`] naming the path.
pub fn save(path: &Path, model: &DecisionTransformer, meta: &CheckpointMeta) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io { path: path.to_path_buf(), source };
    let weights = model.clone().into_record().into_bytes().map_err(|e| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        reason: format!("cannot serialise: {e:?}"),
    })?;
    let meta = serde_json::to_vec(meta).map_err(|e| io(std::io::Error::other(e)))?;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(MAGIC).map_err(io)?;
    f.write_all(&(meta.len() as u64).to_le_bytes()).map_err(io)?;
    f.write_all(&meta).map_err(io)?;
    f.write_all(&weights).map_err(io)?;
    f.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a checkpoint written by [`save`] and builds the model on `device`.
///
/// # Errors
/// [`CheckpointError::Io`] when unreadable, [`CheckpointError::Corrupt`] naming the file when it
/// is not a checkpoint, truncated, or its weights do not fit its config.
pub fn load(path: &Path, device: &Device) -> Result<(DecisionTransformer, CheckpointMeta), CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.to_path_buf(), source })?;
    let corrupt = |reason: String| CheckpointError::Corrupt { path: path.to_path_buf(), reason };
    let rest = bytes.strip_prefix(MAGIC).ok_or_else(|| corrupt("missing the GURO-DT header".into()))?;
    if rest.len() < 8 {
        return Err(corrupt("truncated header".into()));
    }
    let n = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes")) as usize;
    let rest = &rest[8..];
    if rest.len() < n {
        return Err(corrupt("truncated metadata".into()));
    }
    let mut meta: serde_json::Value =
        serde_json::from_slice(&rest[..n]).map_err(|e| corrupt(format!("bad metadata: {e}")))?;
    // checkpoints written before `condition_on_actions` existed fed the actions in
    if let Some(config) = meta.get_mut("config").and_then(serde_json::Value::as_object_mut) {
        config.entry("condition_on_actions").or_insert(serde_json::Value::Bool(true));
        // and those written before `squash` existed had the plain Gaussian head
        config.entry("squash").or_insert(serde_json::Value::Bool(false));
    }
    let meta: CheckpointMeta = serde_json::from_value(meta).map_err(|e| corrupt(format!("bad metadata: {e}")))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(rest[n..].to_vec()))
        .map_err(|e| corrupt(format!("bad weights: {e:?}")))?;
    let model = meta.config.init(device);
    let model = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| model.load_record(record)))
        .map_err(|_| corrupt("the weights do not match the model configuration".into()))?;
    Ok((model, meta))
}

/// Exports the weights as safetensors for use from PyTorch.
///
/// Tensor names are the module paths: `embed_timestep.weight` [max_timestep, d],
/// `embed_return.{weight,bias}`, `embed_state.*`, `embed_action.*`, `embed_ln.{gamma,beta}`,
/// `blocks.{i}.{ln_1,ln_2}.{gamma,beta}`, `blocks.{i}.qkv.*` (columns: q, k, v),
/// `blocks.{i}.proj.*`, `blocks.{i}.fc.*`, `blocks.{i}.fc_proj.*`, `ln_f.*`, `head_mean.*`,
/// `head_log_std.*`. Linear weights are stored [d_in, d_out] — transpose them for
/// `torch.nn.Linear`, whose weights are [d_out, d_in].
///
/// # Errors
/// [`CheckpointError::Io`] naming the path.
pub fn export_safetensors(path: &Path, model: &DecisionTransformer) -> Result<(), CheckpointError> {
    let mut store = SafetensorsStore::from_file(path).metadata("format", "guro-dt");
    model
        .save_into(&mut store)
        .map_err(|e| CheckpointError::Io { path: path.to_path_buf(), source: std::io::Error::other(format!("{e:?}")) })
}
