//! A training run on disk: the run folder, `metrics.csv`, the MCAP log, checkpoints and plots;
//! stopping on request (Ctrl-C in `guro train`) with a resumable checkpoint.
//!
//! ```text
//! runs/incline-riemannian-seed0-20261214-101500/
//! ├── config.toml        resolved TrainConfig (the run's own, used by --resume)
//! ├── task.toml          resolved task configuration
//! ├── run.json           algorithm, task, seed, version, the CPU's vector set
//! ├── metrics.csv        one row per iteration
//! ├── summary.json       what the run reports, once finished (absent while it runs or is stopped)
//! ├── train.mcap         /train/scalars, evaluation episodes (/sim/state, /tf, /episode), /log
//! ├── eval_return.png    evaluation return vs environment steps
//! ├── eval_reward.png    evaluation reward per step vs environment steps, beside the free
//! │                      gait's and the teacher's on the same episodes (GuRO)
//! ├── loss.png           training loss vs iteration
//! └── checkpoints/       iter-NNNNNN/ (resumable), LATEST, best.ckpt
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::error::{Context, Result};
use guro_log::bail;
use guro_sim::{LocomotionConfig, LocomotionTask, Task};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::algorithm::{Progress, Trainer};
use crate::checkpoint::{self, Choice};
use crate::config::TrainConfig;
use crate::eval::{EvalLog, EvalSummary};
use crate::learner::{Algorithm, Report};
use guro_log::{Level, RunLog, RunMeta, write_atomic};

/// What `guro train` was asked to do.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Task name (ignored with `resume`: the run's own task is used).
    pub task: String,
    /// Seed (ignored with `resume`).
    pub seed: u64,
    /// TOML overrides of [`TrainConfig`] (ignored with `resume`).
    pub config: Option<PathBuf>,
    /// TOML overrides of the task's configuration (ignored with `resume`).
    pub task_config: Option<PathBuf>,
    /// Run folder (default `runs/<task>-<optimizer>-seed<N>-<time>`).
    pub out: Option<PathBuf>,
    /// Continue this run folder from its last checkpoint.
    pub resume: Option<PathBuf>,
    /// Override the number of iterations (e.g. to extend a resumed run).
    pub iterations: Option<usize>,
    /// Override the budget (with `resume` too, e.g. to extend a run).
    pub budget: Option<Budget>,
    /// TOML text overriding the learner's configuration after `config` (ignored with
    /// `resume`), with the name its errors give it: `(source, text)`.
    pub overrides: Option<(String, String)>,
    /// Override GuRO's update rule (ignored with `resume`; only with [`Algo::Guro`]).
    pub optimizer: Option<guro_optim::OptimizerKind>,
    /// The learner (ignored with `resume`: the run's own is used).
    pub algo: Algo,
    /// The teacher dataset Online-DT pretrains on (its config's `dataset`; ignored with
    /// `resume`; only with [`Algo::Odt`]).
    pub dataset: Option<PathBuf>,
}

/// The learners `guro train` runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// GuRO: Algorithm 1 of the paper (MPPI-guided Decision Transformer).
    #[default]
    Guro,
    /// Soft Actor-Critic ([`crate::baselines::sac`]).
    Sac,
    /// Trust Region Policy Optimization ([`crate::baselines::trpo`]).
    Trpo,
    /// The Online Decision Transformer ([`crate::baselines::odt`]).
    Odt,
}

impl Algo {
    /// Every learner.
    pub const ALL: [Algo; 4] = [Algo::Guro, Algo::Sac, Algo::Trpo, Algo::Odt];

    /// Its name (`guro`, `sac`, `trpo`, `odt`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Algo::Guro => "guro",
            Algo::Sac => "sac",
            Algo::Trpo => "trpo",
            Algo::Odt => "odt",
        }
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the run folder needs of a learner's configuration: validation, the schedule, and the
/// episode length the task is built with.
pub trait LearnerConfig: Serialize + serde::de::DeserializeOwned + Default + Clone {
    /// Checks every value, naming the first bad key.
    ///
    /// # Errors
    /// The first invalid value.
    fn check(&self) -> Result<(), crate::ConfigError>;
    /// The number of iterations, to override.
    fn iterations_mut(&mut self) -> &mut usize;
    /// The budget that may end the run before its iterations, to override.
    fn budget_mut(&mut self) -> &mut Budget;
    /// The run loop's settings.
    fn settings(&self) -> RunSettings;
    /// Length of the training and evaluation episodes (simulated s).
    fn episode_seconds(&self) -> f64;
    /// What names the default run folder besides the task and seed (e.g. `riemannian`, `sac`).
    fn label(&self) -> String;
    /// The configuration a run on `task` gets without a config file: the defaults, unless the
    /// learner has a recommended one (GuRO: `configs/default.toml`, see [`TrainConfig::recommended`]).
    ///
    /// # Errors
    /// A shipped file that does not parse (a build error in practice: a test reads each).
    fn recommended(_task: &str) -> Result<Self, guro_log::ContextError> {
        Ok(Self::default())
    }
}

impl LearnerConfig for TrainConfig {
    fn check(&self) -> Result<(), crate::ConfigError> {
        self.validate()
    }
    fn iterations_mut(&mut self) -> &mut usize {
        &mut self.iterations
    }
    fn budget_mut(&mut self) -> &mut Budget {
        &mut self.budget
    }
    fn settings(&self) -> RunSettings {
        RunSettings {
            iterations: self.iterations,
            budget: self.budget,
            checkpoint_every: self.checkpoint_every,
            keep_checkpoints: self.keep_checkpoints,
            log_eval_episodes: self.log_eval_episodes,
            choose: self.choose,
        }
    }
    fn episode_seconds(&self) -> f64 {
        self.episode_seconds
    }
    fn label(&self) -> String {
        serde_json::to_value(self.optimizer).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
    }
    fn recommended(task: &str) -> Result<Self, guro_log::ContextError> {
        TrainConfig::recommended(task)
    }
}

/// A baseline's configuration: its `[run]` schedule and its own validation.
macro_rules! baseline_config {
    ($config:ty, $label:literal) => {
        impl LearnerConfig for $config {
            fn check(&self) -> Result<(), crate::ConfigError> {
                self.validate()
            }
            fn iterations_mut(&mut self) -> &mut usize {
                &mut self.run.iterations
            }
            fn budget_mut(&mut self) -> &mut Budget {
                &mut self.run.budget
            }
            fn settings(&self) -> RunSettings {
                self.run.settings()
            }
            fn episode_seconds(&self) -> f64 {
                self.run.episode_seconds
            }
            fn label(&self) -> String {
                $label.into()
            }
        }
    };
}

baseline_config!(crate::baselines::sac::SacConfig, "sac");
baseline_config!(crate::baselines::trpo::TrpoConfig, "trpo");
baseline_config!(crate::baselines::odt::OdtConfig, "odt");

/// What a caller sees of a run while it goes: e.g. the progress bar of `guro train`. Every
/// method does nothing by default; `()` is the monitor that watches nothing.
pub trait Monitor {
    /// The run starts (or resumes) with `done` of `total` iterations completed.
    fn start(&mut self, _total: usize, _done: usize) {}
    /// Iteration `progress.iteration` finished with training loss `loss`; `last_eval` is the
    /// latest evaluation so far.
    fn iteration(&mut self, _progress: &Progress, _loss: f64, _last_eval: Option<&EvalSummary>) {}
    /// The run stopped (finished or interrupted); called before the summary is returned.
    fn finish(&mut self) {}
}

impl Monitor for () {}

/// `run.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunFile {
    /// The learner (runs written before baselines existed are GuRO's).
    #[serde(default)]
    pub algo: Algo,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// guro-rs version that created the run.
    pub version: String,
    /// The widest vector instructions of the CPU the run started on ([`cpu_vector_isa`]);
    /// `None` in runs written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
}

/// The widest vector instruction set this CPU offers of those burn's CPU kernels dispatch on at
/// run time: `avx512f`, `avx2+fma`, `sse4.1` (x86-64), `neon` (aarch64) or `scalar`.
///
/// The same seed replays bit for bit on one instruction set, whatever the thread count, but
/// the kernels of two sets round differently, and a training run amplifies the last-digit
/// differences into another run. So `run.json` records it, and a run resumed on another set
/// says so.
///
/// # Example
/// ```
/// let isa = guro_train::run::cpu_vector_isa();
/// assert!(["avx512f", "avx2+fma", "sse4.1", "neon", "scalar"].contains(&isa));
/// ```
#[must_use]
pub fn cpu_vector_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            return "avx2+fma";
        }
        if std::arch::is_x86_feature_detected!("sse4.1") {
            return "sse4.1";
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        if std::arch::is_aarch64_feature_detected!("neon") {
            return "neon";
        }
    }
    "scalar"
}

/// What a finished (or interrupted) run reports; `guro train --json` prints it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainSummary {
    /// The run folder.
    pub run_dir: String,
    /// The final checkpoint's model file (`guro eval --checkpoint`).
    pub checkpoint: Option<String>,
    /// `checkpoints/best.ckpt`, the policy of the evaluation the run keeps ([`Choice`]).
    pub best_checkpoint: Option<String>,
    /// The learner.
    pub algo: Algo,
    /// Iterations completed.
    pub iterations: usize,
    /// Control steps taken in the simulation learnt from.
    pub env_steps: u64,
    /// Planning-model physics steps (GuRO's MPPI; 0 for the baselines).
    pub planner_steps: u64,
    /// Every physics step spent: the worlds learnt from, the planner's model rollouts and the
    /// evaluation episodes.
    pub sim_steps_total: u64,
    /// Total training wall time (s), resumed sessions included.
    pub wall_s: f64,
    /// Time split (s).
    pub timers: crate::Timers,
    /// The last evaluation.
    pub final_eval: Option<EvalSummary>,
    /// Mean reward per step of the behaviour episodes of the last iteration (GuRO: MPPI's;
    /// the baselines: their own exploring policy's).
    pub behaviour_mean_reward: Option<f64>,
    /// Whether Ctrl-C stopped the run early.
    pub interrupted: bool,
}

/// Creates (or, for a resume, reads) the run folder and everything needed before any work:
/// the folder, the training and task configurations and `run.json` (`resumed`: the run file of
/// the folder `opts.resume`, already read).
fn prepare<C: LearnerConfig>(
    opts: &TrainOptions,
    algo: Algo,
    resumed: Option<RunFile>,
    tweak: impl FnOnce(&mut C),
) -> Result<(PathBuf, C, RunFile, LocomotionConfig)> {
    if let (Some(dir), Some(run)) = (&opts.resume, resumed) {
        let cfg_path = dir.join("config.toml");
        let mut cfg: C =
            crate::overlay::overlay_file(&C::default(), &cfg_path).map_err(|e| written_by(dir, &run, e))?;
        if let Some(n) = opts.iterations {
            *cfg.iterations_mut() = n;
        }
        if let Some(b) = opts.budget {
            *cfg.budget_mut() = b;
        }
        cfg.check().with_context(|| format!("in '{}'", cfg_path.display()))?;
        let ours = env!("CARGO_PKG_VERSION");
        if run.version != ours {
            // the counters' meaning changes between versions (0.3.0: env_steps are control
            // steps, no longer physics steps), so a run is continued by the version that began it
            bail!(
                "cannot resume '{}': it was written by guro-rs {}, and guro-rs {ours} continues only its own runs (start a new run, or resume with guro-rs {})",
                dir.display(),
                run.version,
                run.version
            );
        }
        // the task must load too before anything is rewritten. The run's task.toml holds every
        // field of its day; one added since takes its default, the behaviour from before it
        // existed (an `uneven` run begun with the scan measured from the trunk keeps it)
        let task_cfg = crate::overlay::overlay_file(&LocomotionConfig::default(), &dir.join("task.toml"))
            .map_err(|e| written_by(dir, &run, e))?;
        write_atomic(&cfg_path, toml::to_string(&cfg).context("cannot serialise the config")?.as_bytes())?;
        return Ok((dir.clone(), cfg, run, task_cfg));
    }
    let (cfg, task_cfg) = resolve::<C>(opts, algo, tweak)?;
    let dir = opts.out.clone().unwrap_or_else(|| {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        PathBuf::from("runs").join(format!("{}-{}-seed{}-{now}", opts.task, cfg.label(), opts.seed))
    });
    if dir.join("checkpoints").exists() {
        bail!(
            "'{}' already holds a run; use --resume {} to continue it, or choose another --out",
            dir.display(),
            dir.display()
        );
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create the run folder '{}'", dir.display()))?;
    write_atomic(&dir.join("config.toml"), toml::to_string(&cfg).context("cannot serialise the config")?.as_bytes())?;
    write_atomic(
        &dir.join("task.toml"),
        toml::to_string(&task_cfg).context("cannot serialise the task config")?.as_bytes(),
    )?;
    let run = RunFile {
        algo,
        task: opts.task.clone(),
        seed: opts.seed,
        version: env!("CARGO_PKG_VERSION").into(),
        cpu: Some(cpu_vector_isa().into()),
    };
    write_atomic(&dir.join("run.json"), &serde_json::to_vec_pretty(&run)?)?;
    Ok((dir, cfg, run, task_cfg))
}

/// The learner's and the task's configuration a new run of `opts` gets: the defaults, the
/// config file, the overrides, the iteration and budget overrides, then `tweak`; validated.
fn resolve<C: LearnerConfig>(
    opts: &TrainOptions,
    algo: Algo,
    tweak: impl FnOnce(&mut C),
) -> Result<(C, LocomotionConfig)> {
    let mut cfg = match &opts.config {
        Some(p) => crate::overlay::overlay_file_for_task(&C::default(), p, &opts.task)?,
        None => C::recommended(&opts.task)?,
    };
    if let Some((source, text)) = &opts.overrides {
        cfg = crate::overlay::overlay(&cfg, text, source)?;
    }
    if let Some(n) = opts.iterations {
        *cfg.iterations_mut() = n;
    }
    if let Some(b) = opts.budget {
        *cfg.budget_mut() = b;
    }
    tweak(&mut cfg);
    let source =
        opts.config.as_ref().map_or_else(|| "the recommended defaults".to_string(), |p| format!("'{}'", p.display()));
    cfg.check().with_context(|| format!("in {source} (the configuration of --algo {algo})"))?;
    // The task must exist before a folder is made for it.
    let mut task_cfg = LocomotionConfig::preset(&opts.task, opts.seed)?;
    if let Some(p) = &opts.task_config {
        task_cfg = crate::overlay::overlay_file(&task_cfg, p)?;
    }
    Ok((cfg, task_cfg))
}

/// The configuration files a new run of `opts` would write, without writing anything:
/// `config.toml` (the learner's) and `task.toml`, as TOML values. `guro experiment` compares
/// them with those of a run folder before it resumes it.
///
/// # Errors
/// As [`train`] for a bad configuration or task.
pub fn resolved_config(opts: &TrainOptions) -> Result<(toml::Value, toml::Value)> {
    fn values<C: LearnerConfig>(c: &C, t: &LocomotionConfig) -> Result<(toml::Value, toml::Value)> {
        Ok((
            toml::Value::try_from(c).context("cannot serialise the config")?,
            toml::Value::try_from(t).context("cannot serialise the task config")?,
        ))
    }
    check_optimizer(opts, opts.algo)?;
    match opts.algo {
        Algo::Guro => {
            let (c, t) = resolve::<TrainConfig>(opts, opts.algo, |c| guro_tweak(opts, c))?;
            values(&c, &t)
        }
        Algo::Sac => {
            let (c, t) = resolve::<crate::baselines::sac::SacConfig>(opts, opts.algo, |_| {})?;
            values(&c, &t)
        }
        Algo::Trpo => {
            let (c, t) = resolve::<crate::baselines::trpo::TrpoConfig>(opts, opts.algo, |_| {})?;
            values(&c, &t)
        }
        Algo::Odt => {
            let (c, t) = resolve::<crate::baselines::odt::OdtConfig>(opts, opts.algo, |c| odt_tweak(opts, c))?;
            values(&c, &t)
        }
    }
}

/// `--optimizer` is GuRO's alone, `--dataset` Online-DT's.
fn check_optimizer(opts: &TrainOptions, algo: Algo) -> Result<()> {
    if algo != Algo::Guro && opts.optimizer.is_some() && opts.resume.is_none() {
        bail!("--optimizer chooses GuRO's update rule; --algo {algo} has its own (see its configuration)");
    }
    if algo != Algo::Odt && opts.dataset.is_some() && opts.resume.is_none() {
        bail!("--dataset is the teacher dataset Online-DT pretrains on; --algo {algo} collects its own data");
    }
    Ok(())
}

/// Online-DT's `--dataset` override, made absolute so that the run resumes from anywhere.
fn odt_tweak(opts: &TrainOptions, c: &mut crate::baselines::odt::OdtConfig) {
    if let Some(d) = &opts.dataset {
        c.dataset = std::path::absolute(d).unwrap_or_else(|_| d.clone());
    }
}

/// GuRO's `--optimizer` override.
fn guro_tweak(opts: &TrainOptions, c: &mut TrainConfig) {
    if let Some(k) = opts.optimizer {
        c.optimizer = k;
    }
}

/// `run.json` of the run folder `dir` (to resume it).
fn read_run_file(dir: &Path) -> Result<RunFile> {
    if !dir.join("config.toml").is_file() {
        bail!("cannot resume '{}': it has no config.toml (is it a guro train run folder?)", dir.display());
    }
    let rp = dir.join("run.json");
    let bytes = std::fs::read(&rp).with_context(|| format!("cannot read '{}'", rp.display()))?;
    let run: RunFile =
        serde_json::from_slice(&bytes).with_context(|| format!("'{}' is not a valid run file", rp.display()))?;
    let here = cpu_vector_isa();
    if let Some(cpu) = run.cpu.as_deref().filter(|&c| c != here) {
        tracing::warn!(
            "'{}' started on a CPU with {cpu} and resumes on one with {here}: burn's kernels round \
             differently there, so from here on it is not the run an uninterrupted one would have been",
            dir.display()
        );
    }
    Ok(run)
}

/// A run folder that this version cannot read: says which version wrote it when that differs.
fn written_by(dir: &Path, run: &RunFile, e: guro_log::ContextError) -> crate::TrainError {
    let ours = env!("CARGO_PKG_VERSION");
    if run.version == ours {
        e.into()
    } else {
        guro_log::ContextError::new(
            format!(
                "cannot resume '{}': it was written by guro-rs {}, and guro-rs {ours} reads run folders of its own version",
                dir.display(),
                run.version
            ),
            e,
        )
        .into()
    }
}

/// Runs (or resumes) a training run of `opts.algo` (a resumed run keeps its own). Raising
/// `stop` (e.g. on Ctrl-C) ends it after the step in progress with a checkpoint; `monitor` is
/// told of every iteration.
///
/// # Errors
/// Bad configuration, unwritable run folder (before any work), corrupt checkpoint, I/O.
pub fn train(opts: &TrainOptions, stop: &AtomicBool, monitor: &mut dyn Monitor) -> Result<TrainSummary> {
    let resumed = opts.resume.as_deref().map(read_run_file).transpose()?;
    let algo = resumed.as_ref().map_or(opts.algo, |r| r.algo);
    check_optimizer(opts, algo)?;
    match algo {
        Algo::Guro => {
            start(opts, algo, resumed, Trainer::new, |c: &mut TrainConfig| guro_tweak(opts, c), stop, monitor)
        }
        Algo::Sac => start(opts, algo, resumed, crate::baselines::sac::Sac::new, |_| {}, stop, monitor),
        Algo::Trpo => start(opts, algo, resumed, crate::baselines::trpo::Trpo::new, |_| {}, stop, monitor),
        Algo::Odt => start(
            opts,
            algo,
            resumed,
            crate::baselines::odt::Odt::new,
            |c: &mut crate::baselines::odt::OdtConfig| odt_tweak(opts, c),
            stop,
            monitor,
        ),
    }
}

/// Prepares the run folder for a learner with configuration `C`, builds it with `make` and
/// drives it through [`run_loop`].
fn start<C: LearnerConfig, A: Algorithm>(
    opts: &TrainOptions,
    algo: Algo,
    resumed: Option<RunFile>,
    make: impl FnOnce(C, Arc<dyn Task>, u64) -> A,
    tweak: impl FnOnce(&mut C),
    stop: &AtomicBool,
    monitor: &mut dyn Monitor,
) -> Result<TrainSummary> {
    let (dir, cfg, run, mut task_cfg) = prepare::<C>(opts, algo, resumed, tweak)?;
    task_cfg.episode_seconds = cfg.episode_seconds();
    let locomotion = Arc::new(LocomotionTask::new(task_cfg, &crate::robot_source(None))?);
    let meta = RunMeta {
        command: "train".into(),
        task: locomotion.name().into(),
        seed: run.seed,
        config: json!({ "algo": algo, "train": cfg, "task": locomotion.config() }),
    };
    let task: Arc<dyn Task> = locomotion;
    let settings = cfg.settings();
    let banner = format!("guro train: {algo} ({}) on task {}, seed {}", cfg.label(), task.name(), run.seed);
    let mut learner = make(cfg, task.clone(), run.seed);
    let resume = opts.resume.is_some();
    // a run is finished while its summary is there: gone the moment it continues
    let summary_path = dir.join(SUMMARY_FILE);
    match std::fs::remove_file(&summary_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(guro_log::ContextError::new(format!("cannot remove '{}'", summary_path.display()), e).into());
        }
        _ => {}
    }
    let mut summary = run_loop(&mut learner, &dir, &settings, resume, task.as_ref(), &meta, &banner, stop, monitor)?;
    summary.algo = algo;
    if !summary.interrupted {
        write_atomic(&summary_path, &serde_json::to_vec_pretty(&summary)?)?;
    }
    Ok(summary)
}

/// What may end a run before its iteration count: a number of environment (control) steps
/// or of seconds of training wall time, whichever comes first (0: no limit). The iteration
/// that reaches it is the run's last: it evaluates and checkpoints as the last one does, and
/// a run never stops inside an iteration, so it ends at or a little past its budget
/// (the run's `env_steps` say exactly where). Equal `env_steps` budgets are how an experiment
/// compares learners whose iterations differ in size (`guro experiment`).
///
/// ```
/// use guro_train::{Budget, Progress};
/// let budget = Budget { env_steps: 1000, ..Budget::default() };
/// let mut p = Progress::default();
/// p.env_steps = 999;
/// assert!(!budget.is_spent(&p, 0.0));
/// p.env_steps = 1000;
/// assert!(budget.is_spent(&p, 0.0));
/// assert!(!Budget::default().is_spent(&p, 1e9)); // no limit
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Budget {
    /// Environment (control) steps, the `env_steps` of [`Progress`]; 0: no limit.
    pub env_steps: u64,
    /// Training wall time in seconds, resumed sessions included (not reproducible from a
    /// seed, unlike `env_steps`); 0: no limit.
    pub wall_s: f64,
}

impl Budget {
    /// Whether the run has spent its budget after `progress`, with `running_s` seconds of the
    /// current iteration not yet in `progress`'s wall time.
    #[must_use]
    pub fn is_spent(&self, progress: &Progress, running_s: f64) -> bool {
        (self.env_steps > 0 && progress.env_steps >= self.env_steps)
            || (self.wall_s > 0.0 && progress.timers.wall_s + running_s >= self.wall_s)
    }

    /// Whether iteration `k` (just collected, `progress` counting it) is the run's last: it
    /// reaches `iterations`, or the budget.
    #[must_use]
    pub fn is_final(&self, k: usize, iterations: usize, progress: &Progress, running_s: f64) -> bool {
        k >= iterations || self.is_spent(progress, running_s)
    }

    /// Checks the values, naming the first bad key under `prefix` (`budget`, `run.budget`).
    ///
    /// # Errors
    /// A negative or non-finite `wall_s`.
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        crate::config::named(&format!("{prefix}.wall_s"), self.wall_s, guro_sim::check::non_negative(self.wall_s))
    }
}

/// The schedule of a run: how long, how often to checkpoint, how much to log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    /// Iterations to reach.
    pub iterations: usize,
    /// What may end the run before `iterations`.
    pub budget: Budget,
    /// Checkpoint every this many iterations (and after the last, on an improved evaluation
    /// and on a stop).
    pub checkpoint_every: usize,
    /// Checkpoint folders kept (the newest), besides `best.ckpt`.
    pub keep_checkpoints: usize,
    /// Evaluation episodes of each evaluation written to the log.
    pub log_eval_episodes: usize,
    /// Which evaluation `checkpoints/best.ckpt` keeps.
    pub choose: Choice,
}

/// Drives `algorithm` on `task` in the run folder `dir` until `settings.iterations`, `stop` or
/// an error: each iteration's record goes to `metrics.csv` and to `/train/scalars` in
/// `train.mcap` (created with `meta`; the earlier log's messages carried over on a resume), checkpoints
/// are committed on schedule, and the plots are drawn at the end. With `resume` the algorithm
/// is first restored from the run's latest checkpoint. Every learner runs through this loop.
///
/// # Errors
/// Those of the algorithm, the log, the checkpoints and the CSV.
#[allow(clippy::too_many_arguments)]
pub fn run_loop<A: Algorithm>(
    algorithm: &mut A,
    dir: &Path,
    settings: &RunSettings,
    resume: bool,
    task: &dyn Task,
    meta: &RunMeta,
    banner: &str,
    stop: &AtomicBool,
    monitor: &mut dyn Monitor,
) -> Result<TrainSummary> {
    let table = guro_log::CsvTable::new(&A::Record::template())?;
    let mut rows: Vec<String> = Vec::new();
    let csv_path = dir.join("metrics.csv");
    if resume {
        let stale = guro_log::atomic::remove_stale(dir);
        if stale > 0 {
            tracing::info!("removed {stale} temporary file(s) that a killed run left in {}", dir.display());
        }
        match checkpoint::latest(dir) {
            Ok(ckpt) => {
                algorithm.restore(&ckpt)?;
                tracing::info!(
                    "resuming {} from {} (iteration {})",
                    dir.display(),
                    ckpt.display(),
                    algorithm.progress().iteration
                );
            }
            // stopped before the first iteration finished: nothing to load, start over
            Err(_) => tracing::info!("{} has no checkpoint yet; starting it from iteration 0", dir.display()),
        }
        if let Ok(text) = std::fs::read_to_string(&csv_path) {
            let done = algorithm.progress().iteration;
            rows = text
                .lines()
                .skip(1)
                .filter(|l| l.split(',').next().and_then(|i| i.parse::<usize>().ok()).is_some_and(|i| i <= done))
                .map(str::to_string)
                .collect();
        }
    }
    let log_path = dir.join("train.mcap");
    let mut log = if resume {
        // the log keeps what was recorded before the checkpoint, once; what came after it is
        // run again
        let (log, recovery) = RunLog::resume(&log_path, task, meta, algorithm.progress().log_clock_ns)?;
        if let Some(damage) = &recovery.damage {
            tracing::warn!("{}: {damage}", log_path.display());
        }
        tracing::info!(
            "{}: kept {} messages from before the checkpoint, left out {} from after it",
            log_path.display(),
            recovery.kept,
            recovery.dropped
        );
        log
    } else {
        RunLog::create(&log_path, task, meta)?
    };
    log.log(algorithm.progress().log_clock_ns, Level::Info, banner)?;

    monitor.start(settings.iterations, algorithm.progress().iteration);

    let save = |algorithm: &A| checkpoint::commit(dir, algorithm.progress().iteration, |tmp| algorithm.save(tmp));
    let mut last_ckpt: Option<PathBuf> = None;
    let mut best: Option<PathBuf> =
        dir.join("checkpoints/best.ckpt").is_file().then(|| dir.join("checkpoints/best.ckpt"));
    let mut last_behaviour: Option<f64> = None;
    let mut last_eval: Option<EvalSummary> = None;
    let mut interrupted = false;
    // The run ends after the iteration the algorithm ran as its last (`Budget::is_final`):
    // the one reaching `iterations`, or the budget with its evaluation. A wall-time budget
    // spent only during an iteration's evaluation or checkpoint ends the run one iteration
    // later, when the algorithm sees it spent and evaluates.
    let done = |a: &A, evaluated: bool| {
        a.progress().iteration >= settings.iterations
            || (evaluated && a.budget_may_end() && settings.budget.is_spent(a.progress(), 0.0))
    };
    let mut finished = done(algorithm, true);
    while !finished {
        let mut clock = algorithm.progress().log_clock_ns;
        let k = algorithm.progress().iteration + 1;
        let eval_log = EvalLog {
            log: &mut log,
            episodes: settings.log_eval_episodes,
            clock_ns: &mut clock,
            extra: json!({ "iteration": k }),
        };
        let t0 = Instant::now();
        let Some(mut record) = algorithm.iteration(stop, Some(eval_log))? else {
            interrupted = true;
            break;
        };
        let in_iteration = t0.elapsed().as_secs_f64();
        algorithm.progress_mut().timers.wall_s += in_iteration;
        record.set_timers(algorithm.progress().timers);
        log.write("/train/scalars", clock, &serde_json::to_value(&record)?)?;
        log.flush()?; // the iteration's log survives a kill from here on
        algorithm.progress_mut().log_clock_ns = clock + 1_000_000;
        rows.push(table.row(&record)?);
        write_atomic(&csv_path, format!("{}\n{}\n", table.header(), rows.join("\n")).as_bytes())?;
        let eval = record.evaluation();
        finished = done(algorithm, eval.is_some());
        let chosen = eval.is_some_and(|e| settings.choose.keeps(e.mean_reward, algorithm.progress().best_eval_reward));
        if k.is_multiple_of(settings.checkpoint_every) || finished || chosen {
            let p = save(algorithm)?;
            checkpoint::prune(dir, settings.keep_checkpoints)?;
            if chosen {
                best = Some(checkpoint::save_best(dir, &p)?);
            }
            last_ckpt = Some(p);
        }
        if let Some(e) = eval {
            last_eval = Some(e);
            tracing::info!(
                "iteration {k}: eval return {:.2}, mean reward {:.4}, success {:.0}% (behaviour mean reward {:.4})",
                e.mean_return,
                e.mean_reward,
                100.0 * e.success_rate,
                record.behaviour_mean_reward()
            );
        }
        monitor.iteration(algorithm.progress(), record.loss(), last_eval.as_ref());
        last_behaviour = Some(record.behaviour_mean_reward());
        algorithm.progress_mut().timers.wall_s += t0.elapsed().as_secs_f64() - in_iteration;
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
    }
    let progress = *algorithm.progress();
    if last_ckpt.is_none() || interrupted {
        if progress.iteration > 0 {
            last_ckpt = Some(save(algorithm)?);
            checkpoint::prune(dir, settings.keep_checkpoints)?;
        } else {
            last_ckpt = None;
        }
    }
    monitor.finish();
    if interrupted && progress.iteration == 0 {
        log.log(0, Level::Warning, "interrupted before the first iteration finished")?;
        tracing::warn!("interrupted before the first iteration finished; nothing was trained");
    } else if interrupted {
        log.log(progress.log_clock_ns, Level::Warning, "interrupted; resume with --resume")?;
        tracing::warn!(
            "interrupted after iteration {}; continue with: guro train --resume {}",
            progress.iteration,
            dir.display()
        );
    }
    log.finish()?;
    if rows.is_empty() {
        // nothing to plot yet
    } else if let Err(e) = draw_plots::<A::Record>(dir, &csv_path) {
        tracing::warn!("no plots: {}", guro_log::error_chain(&e));
    }
    Ok(TrainSummary {
        run_dir: dir.display().to_string(),
        checkpoint: last_ckpt.map(|p| p.display().to_string()),
        best_checkpoint: best.map(|p| p.display().to_string()),
        algo: Algo::default(),
        iterations: progress.iteration,
        env_steps: progress.env_steps,
        planner_steps: progress.planner_steps,
        sim_steps_total: progress.sim_steps_total,
        wall_s: progress.timers.wall_s,
        timers: progress.timers,
        final_eval: last_eval,
        behaviour_mean_reward: last_behaviour,
        interrupted,
    })
}

/// The file a finished run folder holds: its [`TrainSummary`], written by [`train`] when the
/// run reaches its iterations or budget and removed when it continues.
pub const SUMMARY_FILE: &str = "summary.json";

/// `eval_return.png` and `loss.png` from `metrics.csv`.
fn draw_plots<R: Report>(dir: &Path, csv: &Path) -> Result<()> {
    let text = std::fs::read_to_string(csv).with_context(|| format!("cannot read '{}'", csv.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(it), Some(env), Some(loss), Some(ret), Some(mppi)) =
        (col("iteration"), col("env_steps"), col(R::LOSS_COLUMN), col("eval_mean_return"), col(R::BEHAVIOUR_COLUMN))
    else {
        bail!("'{}' lacks the expected columns", csv.display());
    };
    let (mut loss_pts, mut ret_pts, mut mppi_pts) = (Vec::new(), Vec::new(), Vec::new());
    // mean reward per step of the policy and, where the record has them, of its references
    let per_step = ["eval_mean_reward", "eval_free_mean_reward", "eval_teacher_mean_reward"].map(col);
    let mut per_step_pts: [Vec<(f64, f64)>; 3] = Default::default();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
        for (c, pts) in per_step.iter().zip(per_step_pts.iter_mut()) {
            if let (Some(e), Some(v)) = (num(env), c.and_then(num)) {
                pts.push((e, v));
            }
        }
        if let (Some(i), Some(v)) = (num(it), num(loss)) {
            loss_pts.push((i, v));
        }
        if let (Some(e), Some(v)) = (num(env), num(ret)) {
            ret_pts.push((e, v));
        }
        if let (Some(e), Some(v)) = (num(env), num(mppi)) {
            mppi_pts.push((e, v));
        }
    }
    guro_log::plot::line_chart(&dir.join("loss.png"), "Training loss", "iteration", R::LOSS_COLUMN, &[("", loss_pts)])?;
    if !ret_pts.is_empty() {
        guro_log::plot::line_chart(
            &dir.join("eval_return.png"),
            "Episode return vs environment steps",
            "environment (control) steps",
            "episode return",
            &[("policy alone (held-out seeds)", ret_pts), (R::BEHAVIOUR_LABEL, mppi_pts)],
        )?;
    }
    if per_step_pts[1].is_empty() {
        return Ok(());
    }
    let [policy, free, teacher] = per_step_pts;
    guro_log::plot::line_chart(
        &dir.join("eval_reward.png"),
        "Mean reward per step on the held-out episodes",
        "environment (control) steps",
        "mean reward per step",
        &[("policy alone", policy), ("free (zero output)", free), ("teacher (MPPI)", teacher)],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config_of(task: &str, config: Option<PathBuf>) -> Result<TrainConfig> {
        let opts = TrainOptions { task: task.into(), config, ..TrainOptions::default() };
        Ok(resolved_config(&opts)?.0.try_into().context("not a TrainConfig")?)
    }

    #[test]
    fn without_a_file_guro_runs_the_recommended_config_and_a_file_overrides_the_papers() {
        for task in ["flat", "incline"] {
            assert_eq!(config_of(task, None).unwrap(), TrainConfig::recommended(task).unwrap(), "{task}");
        }
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("mine.toml");
        std::fs::write(&file, "iterations = 7\n[tasks.stairs]\niterations = 9\n").unwrap();
        let flat = config_of("flat", Some(file.clone())).unwrap();
        assert_eq!((flat.iterations, flat.extensions.action_space), (7, crate::ActionSpace::Full));
        assert_eq!(config_of("stairs", Some(file.clone())).unwrap().iterations, 9);
        std::fs::write(&file, "[tasks.stiars]\niterations = 9\n").unwrap();
        let e = guro_log::error_chain(&config_of("flat", Some(file.clone())).unwrap_err());
        assert!(e.contains("tasks.stiars") && e.contains("mine.toml") && e.contains("incline-steep"), "{e}");
        std::fs::write(&file, "[tasks.flat]\nbuffer.capacity = 9\n").unwrap();
        let e = guro_log::error_chain(&config_of("stairs", Some(file)).unwrap_err());
        assert!(e.contains("tasks.flat.buffer.capacity"), "a typo for another task is an error too: {e}");
    }
}
