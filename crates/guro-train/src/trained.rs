//! A trained policy read from disk, whichever learner wrote it: GuRO's or Online-DT's Decision
//! Transformer (`model.ckpt`) or a SAC/TRPO MLP (`policy.ckpt`), told apart by the file's
//! header; or several of them acting together as an ensemble ([`TrainedPolicy::ensemble`]).
//! It evaluates on held-out seeds ([`TrainedPolicy::evaluate`], what `guro eval` runs) or acts
//! one step at a time ([`Acting`], what embedding code and the Python bindings use).
//!
//! # Example
//! ```no_run
//! use burn::tensor::Device;
//! use guro_sim::{Task, World};
//! use guro_train::TrainedPolicy;
//!
//! let device = Device::flex();
//! let policy = TrainedPolicy::load("runs/flat".as_ref(), &device)?; // the run's best.ckpt
//! let task = guro_sim::make_task("flat", 100)?;
//! policy.check_task(task.as_ref())?;
//! let mut acting = policy.acting(&device);
//! let mut world = World::new(task.as_ref(), 100, 0);
//! let (mut obs, mut reward) = (vec![0.0; task.obs_dim()], 0.0);
//! for _ in 0..50 {
//!     world.observe(task.as_ref(), &mut obs);
//!     let action = acting.act(task.as_ref(), world.data().time(), &obs, reward);
//!     reward = world.step_no_reset(task.as_ref(), &action).reward;
//! }
//! # Ok::<(), guro_train::TrainError>(())
//! ```

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use guro_dt::{Actor, CheckpointMeta, DecisionTransformer};
use guro_sim::{BoxError, Controller, EpisodeMetrics, StepOutcome, Task, World};

use crate::ActionSpace;
use crate::baselines::nets::GaussianMlp;
use crate::baselines::policy::{PolicyMeta, evaluate_policy, is_policy_file, load_policy, mlp_action};
use crate::error::{Context, Result};
use crate::eval::{EvalLog, evaluate, evaluate_controller};
use guro_log::bail;

/// `Ok` when observations of encoding `stored` (`None`: the original one) are `task`'s; else
/// the clause "observations …, but task … encodes them …" for the caller's sentence.
pub(crate) fn same_encoding(stored: Option<&str>, task: &dyn Task) -> std::result::Result<(), String> {
    let name = |e: Option<&str>| e.map_or_else(|| "the original encoding".to_string(), |e| format!("'{e}'"));
    if stored == task.obs_encoding() {
        return Ok(());
    }
    Err(format!(
        "observations of {}, but task '{}' encodes them as {} (a --task-config file's `scan_reference` chooses the height scan's: `trunk` is the original encoding, `ground` is 'scan-from-ground')",
        name(stored),
        task.name(),
        name(task.obs_encoding())
    ))
}

/// A policy checkpoint, loaded; or an ensemble of them.
pub struct TrainedPolicy {
    path: PathBuf,
    kind: Kind,
}

enum Kind {
    Dt {
        model: Box<DecisionTransformer>,
        meta: Box<CheckpointMeta>,
        target: f64,
        gamma: f64,
        space: ActionSpace,
        algo: String,
    },
    Mlp {
        net: Box<GaussianMlp>,
        meta: Box<PolicyMeta>,
    },
    /// Two or more policies acting together (see [`TrainedPolicy::ensemble`]).
    Ensemble(Vec<TrainedPolicy>),
}

impl std::fmt::Debug for TrainedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainedPolicy").field("path", &self.path).field("algo", &self.algo()).finish_non_exhaustive()
    }
}

impl TrainedPolicy {
    /// Reads the checkpoint at `path` — a `model.ckpt`, `average.ckpt` or `policy.ckpt`, a
    /// checkpoint folder holding one (`checkpoints/iter-N`; its `average.ckpt`, the run's
    /// policy, before `model.ckpt`), or a run folder (its `checkpoints/best.ckpt`) —
    /// building its network on `device`. A Decision Transformer is read with the context it
    /// acts with (Online-DT's evaluation context), its return-to-go target and discount.
    ///
    /// # Errors
    /// An unreadable, foreign, truncated or corrupt file, naming it.
    pub fn load(path: &Path, device: &Device) -> Result<Self> {
        let path = match path {
            d if d.is_dir() => ["policy.ckpt", "average.ckpt", "model.ckpt", "checkpoints/best.ckpt"]
                .iter()
                .map(|f| d.join(f))
                .find(|f| f.is_file())
                .with_context(|| {
                    format!(
                        "'{}' holds no policy.ckpt, average.ckpt, model.ckpt or checkpoints/best.ckpt (a checkpoint or a run folder was expected)",
                        d.display()
                    )
                })?,
            p => p.to_path_buf(),
        };
        let kind = if is_policy_file(&path) {
            let (net, meta) = load_policy(&path, device)?;
            Kind::Mlp { net: Box::new(net), meta: Box::new(meta) }
        } else {
            let (model, mut meta) = guro_dt::checkpoint::load(&path, device)?;
            if let Some(k) = meta.extra.get("eval_context").and_then(serde_json::Value::as_u64) {
                // Online-DT acts with a shorter context than it was trained with
                meta.config.context = k as usize;
            }
            let target = meta.extra.get("target_return").and_then(serde_json::Value::as_f64).unwrap_or(0.0);
            let gamma = meta.extra.get("gamma").and_then(serde_json::Value::as_f64).unwrap_or(0.99);
            let space = ActionSpace::of_checkpoint(&meta)
                .with_context(|| format!("'{}': bad action_space in the checkpoint metadata", path.display()))?;
            let algo = meta.extra.get("algo").and_then(serde_json::Value::as_str).unwrap_or("dt").to_string();
            Kind::Dt { model: Box::new(model), meta: Box::new(meta), target, gamma, space, algo }
        };
        Ok(Self { path, kind })
    }

    /// Several policies acting together: at every control step each member acts on the same
    /// observation and reward, keeping its own context, normaliser and return-to-go, and the
    /// mean of the members' executed actions is executed. Members are typically the same
    /// recipe's runs on different seeds (BENCHMARKS.md, sessions 49 and 51: on `uneven`, six
    /// seeds' DTs acting together walk 46–51 of 60 held-out episodes, one alone 28 on average).
    /// One member is that policy itself, unchanged.
    ///
    /// # Example
    /// ```no_run
    /// use burn::tensor::Device;
    /// use guro_train::TrainedPolicy;
    ///
    /// let device = Device::flex();
    /// let members = ["runs/uneven-s0", "runs/uneven-s1", "runs/uneven-s2"]
    ///     .iter()
    ///     .map(|run| TrainedPolicy::load(run.as_ref(), &device))
    ///     .collect::<Result<Vec<_>, _>>()?;
    /// let policy = TrainedPolicy::ensemble(members)?;
    /// assert_eq!(policy.members().len(), 3);
    /// assert_eq!(policy.algo(), "ensemble");
    /// # Ok::<(), guro_train::TrainError>(())
    /// ```
    ///
    /// # Errors
    /// No member, or members that differ in observation or action size, observation encoding
    /// or action space (naming the first member and the one that differs).
    pub fn ensemble(members: Vec<TrainedPolicy>) -> Result<Self> {
        let mut members = members.into_iter().flat_map(TrainedPolicy::into_members).collect::<Vec<_>>();
        let Some(first) = members.first() else { bail!("an ensemble needs at least one policy, got none") };
        for other in &members[1..] {
            let differs = if other.sizes() != first.sizes() {
                let ((o, a), (o1, a1)) = (first.sizes(), other.sizes());
                Some(format!("observations of {o} and actions of {a}, against {o1} and {a1}"))
            } else if other.obs_encoding() != first.obs_encoding() {
                Some(format!("observation encodings {:?} and {:?}", first.obs_encoding(), other.obs_encoding()))
            } else if other.action_space() != first.action_space() {
                Some(format!("{:?} and {:?} action spaces", first.action_space(), other.action_space()))
            } else {
                None
            };
            if let Some(d) = differs {
                bail!("'{}' and '{}' cannot act as one ensemble: {d}", first.path.display(), other.path.display());
            }
        }
        if members.len() == 1 {
            return Ok(members.remove(0));
        }
        Ok(Self { path: first.path.clone(), kind: Kind::Ensemble(members) })
    }

    fn into_members(self) -> Vec<TrainedPolicy> {
        match self.kind {
            Kind::Ensemble(members) => members,
            _ => vec![self],
        }
    }

    /// An ensemble's members, in the order given; a single policy is its own one member.
    #[must_use]
    pub fn members(&self) -> &[TrainedPolicy] {
        match &self.kind {
            Kind::Ensemble(members) => members,
            _ => std::slice::from_ref(self),
        }
    }

    /// The file it was read from (an ensemble's: its first member's).
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Which learner wrote it: `dt` (GuRO), `odt`, `sac` or `trpo`; `ensemble` for several
    /// acting together.
    #[must_use]
    pub fn algo(&self) -> &str {
        match &self.kind {
            Kind::Dt { algo, .. } => algo,
            Kind::Mlp { meta, .. } => &meta.algo,
            Kind::Ensemble(_) => "ensemble",
        }
    }

    /// How its output is executed.
    #[must_use]
    pub fn action_space(&self) -> ActionSpace {
        match &self.kind {
            Kind::Dt { space, .. } => *space,
            Kind::Mlp { meta, .. } => meta.action_space,
            Kind::Ensemble(members) => members[0].action_space(),
        }
    }

    /// The return-to-go a Decision Transformer is conditioned on (`None` for an MLP, and for
    /// an ensemble, whose members each have their own: see [`TrainedPolicy::members`]).
    #[must_use]
    pub fn target_return(&self) -> Option<f64> {
        match &self.kind {
            Kind::Dt { target, .. } => Some(*target),
            Kind::Mlp { .. } | Kind::Ensemble(_) => None,
        }
    }

    /// Conditions a Decision Transformer (every one of an ensemble) on `target` instead of its
    /// stored target (an MLP ignores it).
    #[must_use]
    pub fn with_target_return(mut self, target: Option<f64>) -> Self {
        match (&mut self.kind, target) {
            (Kind::Dt { target: t, .. }, Some(v)) => *t = v,
            (Kind::Ensemble(members), Some(_)) => {
                *members = std::mem::take(members).into_iter().map(|m| m.with_target_return(target)).collect();
            }
            _ => {}
        }
        self
    }

    /// (observation size, action size) it was trained for.
    #[must_use]
    pub fn sizes(&self) -> (usize, usize) {
        match &self.kind {
            Kind::Dt { meta, .. } => (meta.config.state_dim, meta.config.act_dim),
            Kind::Mlp { meta, .. } => (meta.config.obs_dim, meta.config.act_dim),
            Kind::Ensemble(members) => members[0].sizes(),
        }
    }

    /// A policy whose observation and action sizes, or observation encoding
    /// ([`Task::obs_encoding`]), are not `task`'s is an error naming both.
    ///
    /// # Errors
    /// The sizes or the encodings differ.
    pub fn check_task(&self, task: &dyn Task) -> Result<()> {
        if let Kind::Ensemble(members) = &self.kind {
            return members.iter().try_for_each(|m| m.check_task(task));
        }
        let (obs, act) = self.sizes();
        if obs != task.obs_dim() || act != task.act_dim() {
            bail!(
                "'{}' was trained for observations of {obs} and actions of {act}, but task '{}' has {} and {}",
                self.path.display(),
                task.name(),
                task.obs_dim(),
                task.act_dim()
            );
        }
        if let Err(e) = same_encoding(self.obs_encoding(), task) {
            bail!("'{}' was trained on {e}", self.path.display());
        }
        Ok(())
    }

    /// The observation encoding it was trained on ([`Task::obs_encoding`]; `None` for the
    /// original one, and for checkpoints written before encodings were recorded).
    #[must_use]
    pub fn obs_encoding(&self) -> Option<&str> {
        match &self.kind {
            Kind::Dt { meta, .. } => meta.extra.get("obs_encoding").and_then(serde_json::Value::as_str),
            Kind::Mlp { meta, .. } => meta.obs_encoding.as_deref(),
            Kind::Ensemble(members) => members[0].obs_encoding(),
        }
    }

    /// One episode of `task` per world seed in `seeds` with the policy acting alone (see
    /// [`evaluate`] and [`evaluate_policy`]; an ensemble acts as [`Acting::act`] does).
    ///
    /// # Errors
    /// Log write errors.
    pub fn evaluate(
        &self,
        task: &dyn Task,
        seeds: &[u64],
        device: &Device,
        log: Option<EvalLog<'_>>,
    ) -> Result<Vec<EpisodeMetrics>> {
        match &self.kind {
            Kind::Dt { model, meta, target, gamma, space, .. } => {
                evaluate(model, &meta.config, &meta.normalizer, task, seeds, *target, *gamma, *space, device, log)
            }
            Kind::Mlp { net, meta } => evaluate_policy(net, meta, task, seeds, device, log),
            Kind::Ensemble(members) => {
                let paths: Vec<String> = members.iter().map(|m| m.path.display().to_string()).collect();
                let describe = serde_json::json!({ "controller": "ensemble", "members": paths });
                let note = format!("an ensemble of {} policies", members.len());
                let mut steps = Steps { acting: self.acting(device), obs: vec![0.0; task.obs_dim()], reward: 0.0 };
                evaluate_controller(task, seeds, &mut steps, describe, &note, log, |s| {
                    s.acting.reset();
                    s.reward = 0.0;
                })
            }
        }
    }

    /// The policy acting one control step at a time, from the start of an episode.
    #[must_use]
    pub fn acting(&self, device: &Device) -> Acting {
        let mind = match &self.kind {
            Kind::Dt { model, meta, target, gamma, .. } => Mind::Dt {
                actor: Box::new(
                    Actor::new(model.as_ref().clone(), meta.normalizer.clone(), &meta.config, *target as f32, device)
                        .with_discount(*gamma as f32),
                ),
                target: *target,
            },
            Kind::Mlp { net, meta } => Mind::Mlp { net: net.clone(), normalizer: meta.normalizer.clone() },
            Kind::Ensemble(members) => Mind::Ensemble(members.iter().map(|m| m.acting(device)).collect()),
        };
        Acting { mind, space: self.action_space(), device: device.clone() }
    }
}

/// [`Acting`] as a controller of whole episodes.
struct Steps {
    acting: Acting,
    obs: Vec<f64>,
    reward: f64,
}

impl Controller for Steps {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> std::result::Result<(), BoxError> {
        world.observe(task, &mut self.obs);
        action.copy_from_slice(&self.acting.act(task, world.data().time(), &self.obs, self.reward));
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.reward = outcome.reward;
    }
}

/// A [`TrainedPolicy`] acting step by step: a Decision Transformer keeps its context (the last
/// K observations, actions and returns-to-go) between calls; an MLP is memoryless; an
/// ensemble's members each keep their own.
pub struct Acting {
    mind: Mind,
    space: ActionSpace,
    device: Device,
}

enum Mind {
    Dt { actor: Box<Actor>, target: f64 },
    Mlp { net: Box<GaussianMlp>, normalizer: guro_dt::ObsNormalizer },
    Ensemble(Vec<Acting>),
}

impl std::fmt::Debug for Acting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Acting").field("space", &self.space).finish_non_exhaustive()
    }
}

impl Acting {
    /// Starts a new episode (a Decision Transformer forgets its context and is conditioned on
    /// its target again).
    pub fn reset(&mut self) {
        match &mut self.mind {
            Mind::Dt { actor, target } => actor.reset(*target as f32),
            Mind::Ensemble(members) => members.iter_mut().for_each(Acting::reset),
            Mind::Mlp { .. } => {}
        }
    }

    /// The action to execute for `observation` at episode time `time` (s), `reward` being the
    /// reward of the previous step (0 at the first): the deterministic output, read in the
    /// policy's action space — what [`TrainedPolicy::evaluate`] executes. An ensemble's is
    /// the mean of its members' executed actions.
    ///
    /// # Panics
    /// If `observation` does not have the policy's observation size (check it first with
    /// [`TrainedPolicy::sizes`]).
    pub fn act(&mut self, task: &dyn Task, time: f64, observation: &[f64], reward: f64) -> Vec<f64> {
        let mut a = match &mut self.mind {
            Mind::Dt { actor, .. } => actor.act(observation, reward),
            Mind::Mlp { net, normalizer } => mlp_action(net, normalizer, &self.device, observation),
            Mind::Ensemble(members) => return mean_action(members, task, time, observation, reward),
        };
        self.space.execute(task, time, &mut a);
        a
    }
}

/// The mean of `members`' executed actions: each acts on the same observation and reward.
fn mean_action(members: &mut [Acting], task: &dyn Task, time: f64, observation: &[f64], reward: f64) -> Vec<f64> {
    let n = members.len() as f64;
    let mut mean = vec![0.0; task.act_dim()];
    for member in members {
        for (out, a) in mean.iter_mut().zip(member.act(task, time, observation, reward)) {
            *out += a / n;
        }
    }
    mean
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_that_is_neither_checkpoint_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("junk.ckpt");
        std::fs::write(&path, b"not a checkpoint").unwrap();
        let err = TrainedPolicy::load(&path, &Device::flex()).unwrap_err().to_string();
        assert!(err.contains("junk.ckpt"), "{err}");
    }

    #[test]
    fn an_ensemble_of_no_policy_is_refused() {
        let err = TrainedPolicy::ensemble(Vec::new()).unwrap_err().to_string();
        assert!(err.contains("at least one policy"), "{err}");
    }

    #[test]
    fn a_folder_without_a_checkpoint_says_what_it_looked_for() {
        let dir = tempfile::tempdir().unwrap();
        let err = TrainedPolicy::load(dir.path(), &Device::flex()).unwrap_err().to_string();
        assert!(err.contains("checkpoints/best.ckpt") && err.contains(&dir.path().display().to_string()), "{err}");
    }

    #[test]
    fn observations_of_another_encoding_are_refused_naming_both() {
        let (uneven, flat) = (guro_sim::make_task("uneven", 0).unwrap(), guro_sim::make_task("flat", 0).unwrap());
        assert_eq!(same_encoding(Some("scan-from-ground"), uneven.as_ref()), Ok(()));
        assert_eq!(same_encoding(None, flat.as_ref()), Ok(()));
        let err = same_encoding(None, uneven.as_ref()).unwrap_err();
        assert!(err.contains("the original encoding") && err.contains("'scan-from-ground'"), "{err}");
        let err = same_encoding(Some("scan-from-ground"), flat.as_ref()).unwrap_err();
        assert!(err.contains("observations of 'scan-from-ground'") && err.contains("task 'flat'"), "{err}");
    }
}
