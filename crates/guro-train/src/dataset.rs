//! Teacher datasets: MPPI episodes on the real simulation, recorded once and read by any
//! offline learner (Online-DT's pretraining here, anyone's offline RL code elsewhere).
//!
//! # File layout (`guro dataset --out F.safetensors`)
//!
//! One safetensors file, N steps over E episodes laid end to end (D4RL's naming):
//!
//! | tensor | dtype | shape | what |
//! |---|---|---|---|
//! | `observations` | F32 | `[N, obs_dim]` | the task's observation s_t, raw (not normalised) |
//! | `actions` | F32 | `[N, act_dim]` | the action MPPI executed, in [−1, 1] (the full action space) |
//! | `rewards` | F32 | `[N]` | r_t, the task's reward for that step |
//! | `returns_to_go` | F32 | `[N]` | Σ_{j ≥ t} γ^{j−t} r_j within the episode (γ in the metadata) |
//! | `terminals` | U8 | `[N]` | 1 at the last step of an episode that ended in a fall |
//! | `timeouts` | U8 | `[N]` | 1 at the last step of an episode that reached its time limit |
//! | `times` | F64 | `[N]` | episode time of the step (s), which the task's feedforward depends on |
//! | `episode_lengths` | I64 | `[E]` | steps of each episode, in order |
//!
//! The metadata holds `format` = `guro-dataset-1` and `meta`, the JSON of [`DatasetMeta`]
//! (task and its configuration, the MPPI settings, seeds, γ, and the physics spent).
//!
//! ```python
//! from safetensors.numpy import load_file
//! d = load_file("flat-12.safetensors")
//! ends = d["episode_lengths"].cumsum()          # episode e is rows ends[e-1]:ends[e]
//! ```

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use guro_dt::{Trajectory, returns_to_go};
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{BoxError, Controller, EpisodeMetrics, StepOutcome, Task, World, run_episode};
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use crate::ActionSpace;
use crate::error::{Context, Result};
use crate::eval::EVAL_SEED_BASE;
use guro_log::{bail, write_atomic};
use guro_sim::seed::mix;

/// The `format` tag of a dataset file.
pub const FORMAT: &str = "guro-dataset-1";

/// What a dataset says about itself (the `meta` entry of the file's metadata).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Task name.
    pub task: String,
    /// Observation size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Control period (s).
    pub ctrl_dt: f64,
    /// The discount of `returns_to_go`.
    pub gamma: f64,
    /// The seed the episodes' world and MPPI seeds were drawn from.
    pub seed: u64,
    /// Control steps taken in the real simulation (N).
    pub env_steps: u64,
    /// Planning-model physics steps MPPI spent.
    pub planner_steps: u64,
    /// Every physics step spent: the real simulation's and the planner's.
    pub sim_steps_total: u64,
    /// The task's resolved configuration.
    pub task_config: serde_json::Value,
    /// The MPPI settings (their `seed` is replaced by each episode's).
    pub mppi: serde_json::Value,
    /// The guro-rs version that recorded it.
    pub version: String,
    /// The observation encoding ([`Task::obs_encoding`]; `None`, and absent in datasets
    /// recorded before encodings were recorded: the original one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_encoding: Option<String>,
}

/// One recorded episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DatasetEpisode {
    /// Observations, T × obs_dim row-major (raw).
    pub observations: Vec<f32>,
    /// Executed actions, T × act_dim row-major, in [−1, 1].
    pub actions: Vec<f32>,
    /// Rewards, T.
    pub rewards: Vec<f32>,
    /// Episode time of each step (s), T.
    pub times: Vec<f64>,
    /// The episode ended in a fall (else it reached its time limit).
    pub fell: bool,
}

impl DatasetEpisode {
    /// Steps T.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether it has no steps.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Undiscounted return Σ r_t.
    #[must_use]
    pub fn return_(&self) -> f64 {
        self.rewards.iter().map(|&r| f64::from(r)).sum()
    }

    /// The episode as a Decision Transformer trajectory, its actions turned into labels of
    /// `space` (a correction to the feedforward in the residual space) and its observations
    /// normalised by `normalize`.
    #[must_use]
    pub fn trajectory(&self, task: &dyn Task, space: ActionSpace, normalize: impl Fn(&mut [f32])) -> Trajectory {
        let ad = task.act_dim();
        let mut actions = self.actions.clone();
        if space != ActionSpace::Full {
            for (a, &t) in actions.chunks_mut(ad).zip(&self.times) {
                let mut v: Vec<f64> = a.iter().map(|&x| f64::from(x)).collect();
                space.label(task, t, &mut v);
                a.iter_mut().zip(&v).for_each(|(x, &y)| *x = y as f32);
            }
        }
        let mut states = self.observations.clone();
        normalize(&mut states);
        Trajectory { states, actions, rewards: self.rewards.clone(), start_timestep: 0 }
    }
}

/// Teacher episodes with their description.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// What was recorded, and how.
    pub meta: DatasetMeta,
    /// The episodes, in recording order.
    pub episodes: Vec<DatasetEpisode>,
}

/// The world (and MPPI) seed of episode `e` of a dataset recorded with `seed`: below
/// [`EVAL_SEED_BASE`], so no dataset episode starts where an evaluation episode does.
///
/// # Example
/// ```
/// let s = guro_train::dataset::episode_seed(0, 3);
/// assert!(s < guro_train::EVAL_SEED_BASE);
/// assert_ne!(s, guro_train::dataset::episode_seed(1, 3));
/// ```
#[must_use]
pub fn episode_seed(seed: u64, e: usize) -> u64 {
    mix(seed, e as u64, 7) % EVAL_SEED_BASE
}

/// Records `episodes` MPPI episodes of `task` with the settings `mppi`; `on_episode` is told
/// of each as it ends (for a progress bar).
///
/// # Errors
/// Planner errors.
pub fn record(
    task: &Arc<dyn Task>,
    mppi: &MppiConfig,
    episodes: usize,
    seed: u64,
    gamma: f64,
    task_config: serde_json::Value,
    mut on_episode: impl FnMut(usize, &EpisodeMetrics),
) -> Result<Dataset> {
    let mut out = Vec::with_capacity(episodes);
    let (mut env_steps, mut planner_steps) = (0u64, 0u64);
    for e in 0..episodes {
        let s = episode_seed(seed, e);
        let mut cfg = mppi.clone();
        cfg.seed = s;
        let mut rec = Recorder {
            mppi: Mppi::new(task.clone(), cfg)?,
            obs: vec![0.0; task.obs_dim()],
            episode: DatasetEpisode::default(),
            planner_steps: 0,
        };
        let run = run_episode(task.as_ref(), s, &mut rec, &mut [])?;
        rec.episode.fell = run.metrics.fell;
        env_steps += run.metrics.length as u64;
        planner_steps += rec.planner_steps;
        on_episode(e, &run.metrics);
        out.push(rec.episode);
    }
    let meta = DatasetMeta {
        task: task.name().into(),
        obs_dim: task.obs_dim(),
        act_dim: task.act_dim(),
        ctrl_dt: task.ctrl_dt(),
        gamma,
        seed,
        env_steps,
        planner_steps,
        sim_steps_total: env_steps * task.substeps() as u64 + planner_steps,
        task_config,
        mppi: serde_json::to_value(mppi)?,
        version: env!("CARGO_PKG_VERSION").into(),
        obs_encoding: task.obs_encoding().map(String::from),
    };
    Ok(Dataset { meta, episodes: out })
}

/// MPPI acting, with every step written down.
struct Recorder {
    mppi: Mppi,
    obs: Vec<f64>,
    episode: DatasetEpisode,
    planner_steps: u64,
}

impl Controller for Recorder {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        let plan = self.mppi.plan(world.data(), world.last_action())?;
        self.planner_steps += plan.physics_steps;
        action.copy_from_slice(&plan.action);
        world.observe(task, &mut self.obs);
        self.episode.observations.extend(self.obs.iter().map(|&v| v as f32));
        self.episode.actions.extend(plan.action.iter().map(|&v| v as f32));
        self.episode.times.push(world.data().time());
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.episode.rewards.push(outcome.reward as f32);
    }
}

impl Dataset {
    /// Steps N over all episodes.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(DatasetEpisode::len).sum()
    }

    /// Writes the dataset to `path` (safetensors, the layout of the module docs), atomically.
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let (od, ad, n) = (self.meta.obs_dim, self.meta.act_dim, self.steps());
        let mut obs = Vec::with_capacity(n * od);
        let mut act = Vec::with_capacity(n * ad);
        let (mut rew, mut rtg, mut times) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut terminals, mut timeouts) = (vec![0u8; n], vec![0u8; n]);
        let mut lengths = Vec::with_capacity(self.episodes.len());
        let mut end = 0;
        for e in &self.episodes {
            obs.extend_from_slice(&e.observations);
            act.extend_from_slice(&e.actions);
            rew.extend_from_slice(&e.rewards);
            rtg.extend(returns_to_go(&e.rewards, self.meta.gamma as f32));
            times.extend_from_slice(&e.times);
            end += e.len();
            if let Some(last) = end.checked_sub(1) {
                let flags = if e.fell { &mut terminals } else { &mut timeouts };
                flags[last] = 1;
            }
            lengths.push(e.len() as i64);
        }
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let parts: Vec<(&str, Dtype, Vec<u8>, Vec<usize>)> = vec![
            ("observations", Dtype::F32, f32s(&obs), vec![n, od]),
            ("actions", Dtype::F32, f32s(&act), vec![n, ad]),
            ("rewards", Dtype::F32, f32s(&rew), vec![n]),
            ("returns_to_go", Dtype::F32, f32s(&rtg), vec![n]),
            ("terminals", Dtype::U8, terminals, vec![n]),
            ("timeouts", Dtype::U8, timeouts, vec![n]),
            ("times", Dtype::F64, times.iter().flat_map(|x| x.to_le_bytes()).collect(), vec![n]),
            (
                "episode_lengths",
                Dtype::I64,
                lengths.iter().flat_map(|x| x.to_le_bytes()).collect(),
                vec![lengths.len()],
            ),
        ];
        let views = parts
            .iter()
            .map(|(name, dtype, b, shape)| Ok(((*name).to_string(), TensorView::new(*dtype, shape.clone(), b)?)))
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .context("cannot lay out the dataset")?;
        let meta = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("meta".to_string(), serde_json::to_string(&self.meta)?),
        ]);
        let bytes = safetensors::serialize(views, Some(meta)).context("cannot serialise the dataset")?;
        write_atomic(path, &bytes)?;
        Ok(())
    }

    /// Reads a dataset written by [`Dataset::save`], checking every shape against the
    /// metadata.
    ///
    /// # Errors
    /// A missing, truncated or foreign file, or inconsistent shapes, naming the file.
    pub fn load(path: &Path) -> Result<Self> {
        let bad = || format!("'{}' is not a valid GuRO-rs dataset", path.display());
        let raw = std::fs::read(path).with_context(|| format!("cannot read the dataset '{}'", path.display()))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&raw).with_context(bad)?;
        let tags = header.metadata().clone().unwrap_or_default();
        if tags.get("format").map(String::as_str) != Some(FORMAT) {
            bail!("{}: missing the {FORMAT} format tag (write one with guro dataset)", bad());
        }
        let meta: DatasetMeta =
            serde_json::from_str(tags.get("meta").with_context(|| format!("{}: no 'meta' entry", bad()))?)
                .with_context(bad)?;
        let st = safetensors::SafeTensors::deserialize(&raw).with_context(bad)?;
        let tensor = |name: &str, dtype: Dtype, shape: &[usize]| -> Result<Vec<u8>> {
            let t = st.tensor(name).with_context(|| format!("{}: no tensor '{name}'", bad()))?;
            if t.dtype() != dtype || t.shape() != shape {
                bail!("{}: tensor '{name}' is {:?} {:?}, expected {dtype:?} {shape:?}", bad(), t.dtype(), t.shape());
            }
            Ok(t.data().to_vec())
        };
        let lengths_t =
            st.tensor("episode_lengths").with_context(|| format!("{}: no tensor 'episode_lengths'", bad()))?;
        let n_episodes = lengths_t.shape().first().copied().unwrap_or(0);
        let lengths: Vec<usize> = tensor("episode_lengths", Dtype::I64, &[n_episodes])?
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])).max(0) as usize)
            .collect();
        let n: usize = lengths.iter().sum();
        if n as u64 != meta.env_steps {
            bail!("{}: its episodes hold {n} steps, its metadata says {}", bad(), meta.env_steps);
        }
        let (od, ad) = (meta.obs_dim, meta.act_dim);
        let f32s = |b: Vec<u8>| -> Vec<f32> {
            b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap_or([0; 4]))).collect()
        };
        let obs = f32s(tensor("observations", Dtype::F32, &[n, od])?);
        let act = f32s(tensor("actions", Dtype::F32, &[n, ad])?);
        let rew = f32s(tensor("rewards", Dtype::F32, &[n])?);
        let terminals = tensor("terminals", Dtype::U8, &[n])?;
        let times: Vec<f64> = tensor("times", Dtype::F64, &[n])?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        let mut episodes = Vec::with_capacity(lengths.len());
        let mut at = 0;
        for len in lengths {
            let r = at..at + len;
            episodes.push(DatasetEpisode {
                observations: obs[r.start * od..r.end * od].to_vec(),
                actions: act[r.start * ad..r.end * ad].to_vec(),
                rewards: rew[r.clone()].to_vec(),
                times: times[r.clone()].to_vec(),
                fell: len > 0 && terminals[r.end - 1] == 1,
            });
            at = r.end;
        }
        Ok(Self { meta, episodes })
    }

    /// Checks that the dataset was recorded on a task of `task`'s name, shapes and observation
    /// encoding.
    ///
    /// # Errors
    /// Another task, other observation or action sizes or another encoding, naming `source`.
    pub fn check_task(&self, task: &dyn Task, source: &Path) -> Result<()> {
        let m = &self.meta;
        if m.task != task.name() || m.obs_dim != task.obs_dim() || m.act_dim != task.act_dim() {
            bail!(
                "the dataset '{}' was recorded on task '{}' (observation {}, action {}), not on '{}' (observation {}, action {})",
                source.display(),
                m.task,
                m.obs_dim,
                m.act_dim,
                task.name(),
                task.obs_dim(),
                task.act_dim()
            );
        }
        if let Err(e) = crate::trained::same_encoding(m.obs_encoding.as_deref(), task) {
            bail!("the dataset '{}' was recorded with {e}", source.display());
        }
        if self.episodes.iter().all(DatasetEpisode::is_empty) {
            bail!("the dataset '{}' holds no steps", source.display());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made two-episode dataset (3 + 2 steps, observation 2, action 1).
    pub(crate) fn tiny() -> Dataset {
        let ep = |n: usize, v: f32, fell: bool| DatasetEpisode {
            observations: (0..2 * n).map(|i| v + i as f32).collect(),
            actions: vec![v / 10.0; n],
            rewards: vec![-v; n],
            times: (0..n).map(|i| i as f64 * 0.02).collect(),
            fell,
        };
        Dataset {
            meta: DatasetMeta {
                task: "flat".into(),
                obs_dim: 2,
                act_dim: 1,
                ctrl_dt: 0.02,
                gamma: 0.5,
                seed: 0,
                env_steps: 5,
                planner_steps: 100,
                sim_steps_total: 125,
                task_config: serde_json::Value::Null,
                mppi: serde_json::Value::Null,
                version: "test".into(),
                obs_encoding: None,
            },
            episodes: vec![ep(3, 1.0, false), ep(2, 2.0, true)],
        }
    }

    #[test]
    fn a_dataset_round_trips_and_lays_out_its_columns_as_documented() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.safetensors");
        let d = tiny();
        d.save(&p).unwrap();
        assert_eq!(Dataset::load(&p).unwrap(), d);
        let raw = std::fs::read(&p).unwrap();
        let st = safetensors::SafeTensors::deserialize(&raw).unwrap();
        let u8s = |n: &str| st.tensor(n).unwrap().data().to_vec();
        assert_eq!(u8s("terminals"), vec![0, 0, 0, 0, 1]);
        assert_eq!(u8s("timeouts"), vec![0, 0, 1, 0, 0]);
        let rtg: Vec<f32> = u8s("returns_to_go").chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(rtg, vec![-1.75, -1.5, -1.0, -3.0, -2.0]);
    }

    #[test]
    fn bad_dataset_files_are_named_with_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.safetensors");
        let msg = |p: &Path| format!("{:#}", Dataset::load(p).unwrap_err());
        assert!(msg(&p).contains("cannot read the dataset"), "{}", msg(&p));
        tiny().save(&p).unwrap();
        let raw = std::fs::read(&p).unwrap();
        std::fs::write(&p, &raw[..raw.len() - 7]).unwrap();
        assert!(msg(&p).contains("is not a valid GuRO-rs dataset"), "{}", msg(&p));
        // another program's safetensors file
        let q = dir.path().join("other.safetensors");
        let view = TensorView::new(Dtype::F32, vec![1], &[0u8; 4]).unwrap();
        std::fs::write(&q, safetensors::serialize([("x", view)], None).unwrap()).unwrap();
        assert!(msg(&q).contains("format tag"), "{}", msg(&q));
        // wrong shapes: the metadata says 3 observations per step, the tensor holds 2
        tiny().save(&p).unwrap();
        let raw = std::fs::read(&p).unwrap();
        let st = safetensors::SafeTensors::deserialize(&raw).unwrap();
        let mut meta = tiny().meta;
        meta.obs_dim = 3;
        let tags = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("meta".to_string(), serde_json::to_string(&meta).unwrap()),
        ]);
        std::fs::write(&p, safetensors::serialize(st.tensors(), Some(tags)).unwrap()).unwrap();
        assert!(msg(&p).contains("tensor 'observations' is F32 [5, 2], expected F32 [5, 3]"), "{}", msg(&p));
    }
}
