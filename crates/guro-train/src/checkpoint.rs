//! Resumable training checkpoints: folders `checkpoints/iter-NNNNNN/` written by [`commit`]
//! with what the algorithm saves ([`crate::Algorithm::save`]). GuRO's ([`save_trainer`]) holds
//!
//! | file | content |
//! |---|---|
//! | `model.ckpt` | the DT weights θ, config and observation normaliser ([`guro_dt::checkpoint`]); `guro eval` reads it when there is no `average.ckpt` |
//! | `average.ckpt` | with `extensions.weight_average` > 1: the run's policy, θ averaged with the snapshots ([`Trainer::policy`]), in the same format; `guro eval` reads it first |
//! | `snapshot-NNNNNN.ckpt` | with `extensions.weight_average` > 1: θ at the evaluation of iteration NNNNNN, kept for the average |
//! | `optimizer.safetensors` | Ḡ per parameter (`metric.<param id>`), burn's Adam/SGD record (`burn_record`, u8), β and the metric update count in the metadata |
//! | `buffer.safetensors` | the replay buffer ([`crate::ReplayBuffer::save`]) |
//! | `trainer.json` | the counters ([`crate::Progress`]), the seed and the task |
//!
//! The folder is written as `iter-NNNNNN.tmp` and renamed when complete, then `checkpoints/LATEST`
//! (its name) is replaced atomically; a crash at any point leaves the previous checkpoint
//! intact and named by `LATEST`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, ContextError, Result};
use burn::module::ParamId;
use guro_dt::checkpoint::CheckpointMeta;
use guro_log::{bail, write_atomic};
use guro_optim::OptimizerState;
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use crate::algorithm::{Progress, Trainer};
use crate::buffer::ReplayBuffer;

/// `trainer.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainerFile {
    /// Task name.
    pub task: String,
    /// Run seed.
    pub seed: u64,
    /// Counters.
    pub progress: Progress,
}

/// Writes checkpoint `iteration` of a run under `dir/checkpoints/`: `save` fills the new
/// folder (see [`crate::Algorithm::save`]) and returns the policy's file in it; the folder is
/// moved into place and named by `LATEST` only when complete.
///
/// # Errors
/// I/O errors naming the file, or those of `save`.
pub fn commit(dir: &Path, iteration: usize, save: impl FnOnce(&Path) -> Result<PathBuf>) -> Result<PathBuf> {
    let root = dir.join("checkpoints");
    std::fs::create_dir_all(&root).with_context(|| format!("cannot create '{}'", root.display()))?;
    let name = format!("iter-{iteration:06}");
    let tmp = root.join(format!("{name}.tmp"));
    let done = root.join(&name);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("cannot remove '{}'", tmp.display()))?;
    }
    std::fs::create_dir_all(&tmp).with_context(|| format!("cannot create '{}'", tmp.display()))?;
    let policy = save(&tmp)?;
    let relative = policy.strip_prefix(&tmp).map(Path::to_path_buf).unwrap_or(policy);
    if done.exists() {
        std::fs::remove_dir_all(&done).with_context(|| format!("cannot remove '{}'", done.display()))?;
    }
    std::fs::rename(&tmp, &done).with_context(|| format!("cannot move '{}' into place", tmp.display()))?;
    write_atomic(&root.join("LATEST"), name.as_bytes())?;
    Ok(done.join(relative))
}

/// Writes GuRO's state into the checkpoint folder `dir`: the DT (`model.ckpt`), the
/// optimiser, the replay buffer, the counters and, when weights are averaged, the averaged
/// policy and its snapshots; returns the policy's file (`average.ckpt` or `model.ckpt`).
///
/// # Errors
/// I/O errors naming the file.
pub fn save_trainer(dir: &Path, trainer: &Trainer) -> Result<PathBuf> {
    let meta = CheckpointMeta {
        config: trainer.dt_config.clone(),
        normalizer: trainer
            .normalizer
            .clone()
            .unwrap_or_else(|| guro_dt::ObsNormalizer::identity(trainer.dt_config.state_dim)),
        extra: serde_json::json!({
            "task": trainer.task.name(),
            "iteration": trainer.progress.iteration,
            "seed": trainer.seed,
            "target_return": trainer.target_return(),
            "gamma": trainer.config.gamma,
            "action_space": trainer.config.extensions.action_space,
            "obs_encoding": trainer.task.obs_encoding(),
        }),
    };
    let model = dir.join("model.ckpt");
    guro_dt::checkpoint::save(&model, &trainer.model, &meta)?;
    let mut policy = model.clone();
    if trainer.config.extensions.weight_average > 1 {
        for (it, snapshot) in &trainer.snapshots {
            guro_dt::checkpoint::save(&dir.join(format!("{SNAPSHOT}{it:06}.ckpt")), snapshot, &meta)?;
        }
        policy = dir.join("average.ckpt");
        guro_dt::checkpoint::save(&policy, &trainer.policy(trainer.progress.iteration), &meta)?;
    }
    let state =
        trainer.optimizer.state().map_err(|e| ContextError::msg(format!("cannot serialise the optimiser: {e}")))?;
    save_optimizer(&dir.join("optimizer.safetensors"), &state)?;
    trainer.buffer.save(&dir.join("buffer.safetensors"))?;
    let file = TrainerFile { task: trainer.task.name().into(), seed: trainer.seed, progress: trainer.progress };
    let p = dir.join("trainer.json");
    std::fs::write(&p, serde_json::to_vec_pretty(&file)?).with_context(|| format!("cannot write '{}'", p.display()))?;
    Ok(policy)
}

/// The name prefix of the weight-averaging snapshots in a checkpoint folder.
const SNAPSHOT: &str = "snapshot-";

/// Which evaluated policy a run keeps as `checkpoints/best.ckpt`, the file `guro eval` reads
/// from a run folder.
///
/// # Example
/// ```
/// use guro_train::checkpoint::Choice;
/// assert_eq!(Choice::default(), Choice::Best);
/// assert!(Choice::Best.keeps(-0.5, Some(-0.5))); // the evaluation that set the best so far
/// assert!(!Choice::Best.keeps(-0.9, Some(-0.5)));
/// assert!(Choice::Last.keeps(-0.9, Some(-0.5))); // every evaluation replaces the one before
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Choice {
    /// The evaluation with the best mean reward per step (the last of equals).
    #[default]
    Best,
    /// The latest evaluation, so the run's policy is that of its last iteration.
    Last,
}

impl Choice {
    /// Whether an evaluation scoring `mean_reward` per step replaces `best.ckpt`, given the
    /// best score of the run's evaluations so far, this one included.
    #[must_use]
    pub fn keeps(self, mean_reward: f64, best_so_far: Option<f64>) -> bool {
        match self {
            Self::Best => best_so_far == Some(mean_reward),
            Self::Last => true,
        }
    }
}

/// Copies `model` to `checkpoints/best.ckpt` (atomically).
///
/// # Errors
/// I/O errors naming the file.
pub fn save_best(dir: &Path, model: &Path) -> Result<PathBuf> {
    let best = dir.join("checkpoints").join("best.ckpt");
    let tmp = best.with_extension("ckpt.tmp");
    std::fs::copy(model, &tmp).with_context(|| format!("cannot write '{}'", tmp.display()))?;
    std::fs::rename(&tmp, &best).with_context(|| format!("cannot write '{}'", best.display()))?;
    Ok(best)
}

/// Deletes all but the newest `keep` checkpoint folders.
///
/// # Errors
/// I/O errors.
pub fn prune(dir: &Path, keep: usize) -> Result<()> {
    let mut all = list(dir)?;
    all.sort();
    let n = all.len().saturating_sub(keep.max(1));
    for p in &all[..n] {
        std::fs::remove_dir_all(p).with_context(|| format!("cannot remove '{}'", p.display()))?;
    }
    Ok(())
}

fn list(dir: &Path) -> Result<Vec<PathBuf>> {
    let root = dir.join("checkpoints");
    if !root.is_dir() {
        return Ok(Vec::new());
    }
    let folders = entries(&root)?
        .into_iter()
        .filter(|(name, p)| p.is_dir() && name.starts_with("iter-") && !name.ends_with(".tmp"));
    Ok(folders.map(|(_, p)| p).collect())
}

/// Every entry of folder `dir`, with its file name.
fn entries(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot list '{}'", dir.display()))? {
        let p = e.with_context(|| format!("cannot list '{}'", dir.display()))?.path();
        let name = p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        out.push((name, p));
    }
    Ok(out)
}

/// The newest complete checkpoint folder of a run.
///
/// # Errors
/// No checkpoint in `dir`.
pub fn latest(dir: &Path) -> Result<PathBuf> {
    let root = dir.join("checkpoints");
    let named = std::fs::read_to_string(root.join("LATEST")).ok().map(|n| root.join(n.trim()));
    match named {
        Some(p) if p.join("trainer.json").is_file() => Ok(p),
        _ => {
            let mut all = list(dir)?;
            all.sort();
            Ok(all.pop().with_context(|| {
                format!("'{}' holds no checkpoint to resume from (expected checkpoints/iter-*/)", dir.display())
            })?)
        }
    }
}

/// Loads GuRO's checkpoint folder `ckpt` into `trainer` (built from the run's saved config).
///
/// # Errors
/// Missing or corrupt files, naming them; a checkpoint of another task.
pub fn load_trainer(ckpt: &Path, trainer: &mut Trainer) -> Result<()> {
    let p = ckpt.join("trainer.json");
    let file: TrainerFile =
        serde_json::from_slice(&std::fs::read(&p).with_context(|| format!("cannot read '{}'", p.display()))?)
            .with_context(|| format!("'{}' is not a valid trainer state", p.display()))?;
    if file.task != trainer.task.name() {
        bail!("'{}' belongs to task '{}', not '{}'", p.display(), file.task, trainer.task.name());
    }
    let (model, meta) = load_model(&ckpt.join("model.ckpt"), trainer)?;
    let state = load_optimizer(&ckpt.join("optimizer.safetensors"))?;
    let optimizer = std::mem::replace(
        &mut trainer.optimizer,
        guro_optim::Optimizer::new(
            trainer.config.optimizer,
            trainer.config.optim.dual,
            trainer.config.optim.metric,
            trainer.config.optim.trust,
            trainer.config.optim.lr,
        ),
    );
    trainer.optimizer = optimizer
        .load_state(state, &trainer.device)
        .map_err(|e| ContextError::msg(format!("'{}': {e}", ckpt.join("optimizer.safetensors").display())))?;
    trainer.model = model;
    // checkpoints are written after the first iteration, when the normaliser has been fitted
    trainer.normalizer = Some(meta.normalizer);
    trainer.buffer = ReplayBuffer::load(&ckpt.join("buffer.safetensors"))?;
    trainer.progress = file.progress;
    trainer.seed = file.seed;
    trainer.snapshots = load_snapshots(ckpt, trainer)?;
    Ok(())
}

/// The weight-averaging snapshots of checkpoint folder `ckpt`, oldest first.
fn load_snapshots(
    ckpt: &Path,
    trainer: &Trainer,
) -> Result<std::collections::VecDeque<(usize, guro_dt::DecisionTransformer)>> {
    let mut found = Vec::new();
    for (name, p) in entries(ckpt)? {
        if let Some(it) = name.strip_prefix(SNAPSHOT).and_then(|n| n.strip_suffix(".ckpt")) {
            let it: usize =
                it.parse().with_context(|| format!("'{}': expected {SNAPSHOT}<iteration>.ckpt", p.display()))?;
            found.push((it, p));
        }
    }
    found.sort();
    let mut snapshots = std::collections::VecDeque::with_capacity(found.len());
    for (it, p) in found {
        snapshots.push_back((it, load_model(&p, trainer)?.0));
    }
    Ok(snapshots)
}

/// The DT checkpoint at `path`, on `trainer`'s device, refused unless it has `trainer`'s model
/// configuration.
fn load_model(
    path: &Path,
    trainer: &Trainer,
) -> Result<(guro_dt::DecisionTransformer, guro_dt::checkpoint::CheckpointMeta)> {
    let (model, meta) = guro_dt::checkpoint::load(path, &trainer.device)?;
    if meta.config != trainer.dt_config {
        bail!("'{}' was trained with another model configuration", path.display());
    }
    Ok((model, meta))
}

fn save_optimizer(path: &Path, s: &OptimizerState) -> Result<()> {
    let bytes: Vec<(String, Vec<u8>, Vec<usize>, Dtype)> = s
        .metric
        .iter()
        .map(|(id, v)| {
            (
                format!("metric.{}", id.val()),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                vec![v.len()],
                Dtype::F32,
            )
        })
        .chain(
            (!s.burn_record.is_empty())
                .then(|| ("burn_record".to_string(), s.burn_record.clone(), vec![s.burn_record.len()], Dtype::U8)),
        )
        .collect();
    let views = bytes
        .iter()
        .map(|(n, b, shape, dt)| Ok((n.clone(), TensorView::new(*dt, shape.clone(), b)?)))
        .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
        .context("cannot lay out the optimiser state")?;
    let meta = HashMap::from([
        ("format".to_string(), "guro-optimizer-1".to_string()),
        ("beta".to_string(), format!("{:?}", s.beta)),
        ("metric_updates".to_string(), s.metric_updates.to_string()),
        ("start_ratio".to_string(), format!("{:?}", s.start_ratio)),
    ]);
    safetensors::serialize_to_file(views, Some(meta), path)
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok(())
}

fn load_optimizer(path: &Path) -> Result<OptimizerState> {
    let bad = || format!("'{}' is not a valid GuRO optimiser state", path.display());
    let raw = std::fs::read(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    let st = safetensors::SafeTensors::deserialize(&raw).with_context(bad)?;
    let (_, header) = safetensors::SafeTensors::read_metadata(&raw).with_context(bad)?;
    let meta = header.metadata().clone().unwrap_or_default();
    if meta.get("format").map(String::as_str) != Some("guro-optimizer-1") {
        bail!("{}: missing the format tag", bad());
    }
    let beta: f64 = meta.get("beta").with_context(bad)?.parse().with_context(bad)?;
    let metric_updates: u64 = meta.get("metric_updates").with_context(bad)?.parse().with_context(bad)?;
    // written since the adaptive line-search start; older checkpoints start at the boundary
    let start_ratio: f64 = meta.get("start_ratio").map_or(Ok(1.0), |v| v.parse()).with_context(bad)?;
    let mut state = OptimizerState { beta, metric_updates, start_ratio, ..OptimizerState::default() };
    let mut names: Vec<String> = st.names().into_iter().map(str::to_string).collect();
    names.sort();
    for name in names {
        let t = st.tensor(&name).with_context(bad)?;
        if name == "burn_record" {
            state.burn_record = t.data().to_vec();
        } else if let Some(id) = name.strip_prefix("metric.") {
            let id: u64 = id.parse().with_context(bad)?;
            let v = t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            state.metric.push((ParamId::from(id), v));
        }
    }
    Ok(state)
}
