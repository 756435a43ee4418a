//! Experiments: methods × tasks × seeds, each run an ordinary run folder.
//!
//! A spec (TOML) lists the methods (a learner, GuRO's update rule, a config file and inline
//! overrides), the tasks, the seeds and a budget per task; every run goes into
//! `OUT/<task>/<method>/seed-<n>/`, which [`train`] creates and `guro stats` reads. Running a
//! spec again continues it: a finished run (one with `summary.json`) is skipped, a stopped one
//! resumed from its last checkpoint, a missing one started, and a run folder whose
//! configuration no longer matches the spec is refused rather than mixed in.
//!
//! ```toml
//! # experiments/example.toml — every relative path is relative to this file
//! out = "../runs/experiments/example"
//! tasks = ["flat", "incline"]
//! seeds = [0, 1, 2]
//!
//! [budget]                     # per task: equal environment steps for every method
//! env_steps = 6000
//! [budget.task.incline]        # a task's own budget replaces the default
//! env_steps = 12000
//!
//! [task_config]                # optional TOML overrides of a task
//! # incline = "../configs/tasks/incline.toml"
//!
//! [[method]]
//! name = "ours-riemannian"
//! algo = "guro"
//! optimizer = "riemannian"
//! config = "../configs/flat-walk.toml"
//!
//! [[method]]
//! name = "sac"
//! algo = "sac"
//! [method.set]                 # inline overrides of the learner's configuration
//! run.eval_every = 2
//!
//! [[method]]
//! name = "online-dt"
//! algo = "odt"
//! [method.dataset]             # per task: the teacher dataset it pretrains on (guro dataset)
//! flat = "../runs/datasets/flat-12.safetensors"
//! incline = "../runs/datasets/incline-12.safetensors"
//! ```
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use guro_train::experiment::Experiment;
//!
//! let exp = Experiment::load("experiments/small.toml".as_ref())?;
//! for run in exp.runs() {
//!     println!("{} -> {}", run.id, run.dir.display());
//!     exp.run(&run, &AtomicBool::new(false), &mut ())?;
//! }
//! # Ok::<(), guro_train::TrainError>(())
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use guro_log::{bail, write_atomic};
use guro_optim::OptimizerKind;
use serde::{Deserialize, Serialize};

use crate::error::{Context, Result};
use crate::run::{Algo, Budget, Monitor, SUMMARY_FILE, TrainOptions, TrainSummary, resolved_config, train};

/// The iteration count of a run that its budget ends (the largest `guro train --iterations`).
pub const UNDER_BUDGET_ITERATIONS: usize = 10_000_000;

/// The file an experiment writes into each of its run folders: which experiment and method
/// the run belongs to (what `guro stats` groups by).
pub const TAG_FILE: &str = "experiment.json";

/// `p` with `.` and `name/..` removed, without looking at the file system
/// (`experiments/../runs` → `runs`).
fn tidy(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    if out.as_os_str().is_empty() { PathBuf::from(".") } else { out }
}

/// An experiment spec as written in its TOML file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// Name (default: the file's stem).
    #[serde(default)]
    pub name: String,
    /// Output folder of the runs.
    pub out: PathBuf,
    /// Tasks (see `guro tasks`).
    pub tasks: Vec<String>,
    /// Seeds; each method runs once per task and seed.
    pub seeds: Vec<u64>,
    /// When a run ends (none: the methods' own iteration counts).
    #[serde(default)]
    pub budget: SpecBudget,
    /// TOML overrides of a task's configuration, by task.
    #[serde(default)]
    pub task_config: BTreeMap<String, PathBuf>,
    /// The methods (`[[method]]`).
    #[serde(rename = "method")]
    pub methods: Vec<MethodSpec>,
}

/// `[budget]`: the default budget and per-task ones.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpecBudget {
    /// Environment (control) steps per run; 0: no limit.
    pub env_steps: u64,
    /// Training wall time per run (s); 0: no limit.
    pub wall_s: f64,
    /// A task's own budget, replacing the default for it.
    pub task: BTreeMap<String, Budget>,
}

impl SpecBudget {
    /// The budget of `task`.
    #[must_use]
    pub fn of(&self, task: &str) -> Budget {
        self.task.get(task).copied().unwrap_or(Budget { env_steps: self.env_steps, wall_s: self.wall_s })
    }
}

/// `[[method]]`: one learner with its configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodSpec {
    /// Name: the run folders' and the tables' (letters, digits, `-`, `_`, `.`).
    pub name: String,
    /// The learner.
    pub algo: Algo,
    /// GuRO's update rule (`algo = "guro"` only; default: the config's).
    #[serde(default)]
    pub optimizer: Option<OptimizerKind>,
    /// The learner's TOML configuration file (default: none, which for GuRO is the recommended
    /// `configs/default.toml`, for a baseline its defaults).
    #[serde(default)]
    pub config: Option<PathBuf>,
    /// Inline overrides, applied after `config`.
    #[serde(default)]
    pub set: Option<toml::Table>,
    /// Online-DT's teacher dataset per task (`algo = "odt"` only; `guro dataset` writes them).
    #[serde(default)]
    pub dataset: BTreeMap<String, PathBuf>,
}

/// `experiment.json` in a run folder of an experiment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExperimentTag {
    /// The experiment's name.
    pub experiment: String,
    /// The method's name.
    pub method: String,
}

/// One run of an experiment.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// `<task>/<method>/seed-<n>`, unique in the experiment (`guro experiment run --only`).
    pub id: String,
    /// Task.
    pub task: String,
    /// Method name.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Run folder.
    pub dir: PathBuf,
    /// What [`train`] is asked for a new run.
    pub options: TrainOptions,
}

/// Where a run of an experiment stands.
#[derive(Debug, Clone)]
pub enum RunState {
    /// No run folder with a checkpoint yet.
    New,
    /// Stopped (interrupted or killed) after `iteration` iterations; resumable.
    Stopped {
        /// Iterations its last checkpoint holds.
        iteration: usize,
    },
    /// Finished: its summary.
    Finished(Box<TrainSummary>),
}

/// What [`Experiment::run`] did.
#[derive(Debug, Clone)]
pub enum RunOutcome {
    /// Already finished; nothing was done.
    Skipped(Box<TrainSummary>),
    /// Trained (new or resumed) to the end.
    Finished(Box<TrainSummary>),
    /// Stopped by the stop flag; resumable.
    Interrupted(Box<TrainSummary>),
}

/// A loaded, checked experiment spec.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The spec, with its paths resolved against the spec file's folder.
    pub spec: ExperimentSpec,
    /// The spec file.
    pub path: PathBuf,
}

impl Experiment {
    /// Reads and checks the spec at `path`: the TOML, names, tasks, seeds, and every run's
    /// configuration (so a bad method fails before any run starts).
    ///
    /// # Errors
    /// Unreadable or malformed file, unknown keys, an unknown task, duplicate or unsafe
    /// names, duplicate seeds, a bad method configuration — each naming the spec file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the experiment '{}'", path.display()))?;
        let mut spec: ExperimentSpec =
            toml::from_str(&text).with_context(|| format!("'{}' is not a valid experiment spec", path.display()))?;
        let parent = path.parent().unwrap_or(Path::new(""));
        let base = |p: &Path| tidy(&parent.join(p));
        if spec.name.is_empty() {
            spec.name = path.file_stem().map_or_else(|| "experiment".into(), |s| s.to_string_lossy().into_owned());
        }
        spec.out = base(&spec.out);
        for m in &mut spec.methods {
            m.config = m.config.as_deref().map(base);
            for p in m.dataset.values_mut() {
                *p = base(p);
            }
        }
        for p in spec.task_config.values_mut() {
            *p = base(p);
        }
        let exp = Self { spec, path: path.to_path_buf() };
        exp.check().with_context(|| format!("in the experiment '{}'", path.display()))?;
        Ok(exp)
    }

    /// The checks of [`Experiment::load`].
    fn check(&self) -> Result<()> {
        let s = &self.spec;
        if s.tasks.is_empty() || s.seeds.is_empty() || s.methods.is_empty() {
            bail!("an experiment needs at least one task, one seed and one [[method]]");
        }
        let safe = |n: &str| !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        let mut names = BTreeSet::new();
        for m in &s.methods {
            if !safe(&m.name) || m.name.starts_with('.') {
                bail!("method name '{}' must be letters, digits, '-', '_' or '.' (it names folders)", m.name);
            }
            if !names.insert(m.name.as_str()) {
                bail!("method '{}' is listed twice", m.name);
            }
            if m.algo == Algo::Odt {
                if let Some(t) = s.tasks.iter().find(|t| !m.dataset.contains_key(*t)) {
                    bail!(
                        "method '{}' (algo odt) has no dataset for task '{t}': add [method.dataset] {t} = \"F.safetensors\" (record it with guro dataset --task {t} --out F.safetensors)",
                        m.name
                    );
                }
            } else if !m.dataset.is_empty() {
                bail!("method '{}' lists a dataset, which only algo odt reads", m.name);
            }
        }
        let tasks: BTreeSet<&str> = s.tasks.iter().map(String::as_str).collect();
        if tasks.len() != s.tasks.len() {
            bail!("a task is listed twice in tasks = {:?}", s.tasks);
        }
        if s.seeds.iter().collect::<BTreeSet<_>>().len() != s.seeds.len() {
            bail!("a seed is listed twice in seeds = {:?}", s.seeds);
        }
        for t in &s.tasks {
            guro_sim::LocomotionConfig::preset(t, 0)?;
        }
        for (what, keys) in
            [("task_config", s.task_config.keys().collect::<Vec<_>>()), ("budget.task", s.budget.task.keys().collect())]
        {
            if let Some(k) = keys.iter().find(|k| !tasks.contains(k.as_str())) {
                bail!("[{what}] names task '{k}', which is not in tasks = {:?}", s.tasks);
            }
        }
        for t in &s.tasks {
            s.budget.of(t).validate(&format!("budget.task.{t}"))?;
        }
        // every configuration resolves, and all methods evaluate alike (else `guro stats`
        // would refuse to compare them, after the runs)
        let mut first: Option<(String, [Option<toml::Value>; 2])> = None;
        for run in self.runs().iter().filter(|r| r.seed == s.seeds[0]) {
            let (config, _) = resolved_config(&run.options)
                .with_context(|| format!("method '{}' on task '{}'", run.method, run.task))?;
            let pick = |k: &str| config.get(k).or_else(|| config.get("run").and_then(|r| r.get(k))).cloned();
            let eval = [pick("episode_seconds"), pick("eval_episodes")];
            match &first {
                None => first = Some((run.method.clone(), eval)),
                Some((m, e)) if *e != eval => {
                    let show = |e: &[Option<toml::Value>; 2]| {
                        let v = |x: &Option<toml::Value>| x.as_ref().map_or("-".into(), toml::Value::to_string);
                        format!("episode_seconds {}, eval_episodes {}", v(&e[0]), v(&e[1]))
                    };
                    bail!(
                        "methods '{m}' and '{}' are evaluated differently ({} against {}); set the same values in [method.set] so that their runs can be compared",
                        run.method,
                        show(e),
                        show(&eval)
                    );
                }
                Some(_) => {}
            }
        }
        Ok(())
    }

    /// Every run, tasks outermost, then seeds, then methods (so the runs of one task and seed
    /// finish together).
    #[must_use]
    pub fn runs(&self) -> Vec<PlannedRun> {
        let s = &self.spec;
        let mut runs = Vec::new();
        for task in &s.tasks {
            let budget = s.budget.of(task);
            let limited = budget != Budget::default();
            for &seed in &s.seeds {
                for m in &s.methods {
                    let dir = s.out.join(task).join(&m.name).join(format!("seed-{seed}"));
                    let overrides = m.set.as_ref().map(|t| {
                        (
                            format!("[method.set] of '{}' in '{}'", m.name, self.path.display()),
                            toml::to_string(t).unwrap_or_default(),
                        )
                    });
                    let options = TrainOptions {
                        task: task.clone(),
                        seed,
                        config: m.config.clone(),
                        task_config: s.task_config.get(task).cloned(),
                        out: Some(dir.clone()),
                        resume: None,
                        iterations: limited.then_some(UNDER_BUDGET_ITERATIONS),
                        budget: limited.then_some(budget),
                        overrides,
                        optimizer: m.optimizer,
                        algo: m.algo,
                        dataset: m.dataset.get(task).cloned(),
                    };
                    runs.push(PlannedRun {
                        id: format!("{task}/{}/seed-{seed}", m.name),
                        task: task.clone(),
                        method: m.name.clone(),
                        seed,
                        dir,
                        options,
                    });
                }
            }
        }
        runs
    }

    /// The run with this id.
    ///
    /// # Errors
    /// No such run (the message lists a few that exist).
    pub fn find(&self, id: &str) -> Result<PlannedRun> {
        let runs = self.runs();
        if let Some(r) = runs.iter().find(|r| r.id == id) {
            return Ok(r.clone());
        }
        let some: Vec<&str> = runs.iter().take(3).map(|r| r.id.as_str()).collect();
        bail!(
            "the experiment '{}' has no run '{id}' (its {} runs are named <task>/<method>/seed-<n>, e.g. {})",
            self.path.display(),
            runs.len(),
            some.join(", ")
        )
    }

    /// Where `run` stands, from its folder.
    ///
    /// # Errors
    /// An unreadable or corrupt `summary.json`.
    pub fn state(run: &PlannedRun) -> Result<RunState> {
        let summary = run.dir.join(SUMMARY_FILE);
        if summary.is_file() {
            let bytes = std::fs::read(&summary).with_context(|| format!("cannot read '{}'", summary.display()))?;
            let s: TrainSummary = serde_json::from_slice(&bytes).with_context(|| {
                format!("'{}' is not a valid run summary (remove it to resume the run)", summary.display())
            })?;
            return Ok(RunState::Finished(Box::new(s)));
        }
        match crate::checkpoint::latest(&run.dir) {
            Ok(ckpt) if run.dir.join("config.toml").is_file() => {
                let iteration =
                    ckpt.file_name().and_then(|n| n.to_str()?.strip_prefix("iter-")?.parse().ok()).unwrap_or(0);
                Ok(RunState::Stopped { iteration })
            }
            _ => Ok(RunState::New),
        }
    }

    /// Brings `run` to its end: skips it when finished, resumes it when stopped, starts it
    /// otherwise. A run folder whose configuration differs from the spec's is refused.
    ///
    /// # Errors
    /// A run folder of another configuration (naming the first differing key), or those of
    /// [`train`].
    pub fn run(&self, run: &PlannedRun, stop: &AtomicBool, monitor: &mut dyn Monitor) -> Result<RunOutcome> {
        let state = Self::state(run)?;
        if !matches!(state, RunState::New) {
            self.check_folder(run)?;
        }
        let opts = match &state {
            RunState::Finished(s) => return Ok(RunOutcome::Skipped(s.clone())),
            RunState::Stopped { .. } => TrainOptions {
                resume: Some(run.dir.clone()),
                iterations: run.options.iterations,
                budget: run.options.budget,
                ..TrainOptions::default()
            },
            RunState::New => run.options.clone(),
        };
        std::fs::create_dir_all(&run.dir)
            .with_context(|| format!("cannot create the run folder '{}'", run.dir.display()))?;
        let tag = ExperimentTag { experiment: self.spec.name.clone(), method: run.method.clone() };
        write_atomic(&run.dir.join(TAG_FILE), &serde_json::to_vec_pretty(&tag)?)?;
        let summary = Box::new(train(&opts, stop, monitor)?);
        Ok(if summary.interrupted { RunOutcome::Interrupted(summary) } else { RunOutcome::Finished(summary) })
    }

    /// Refuses a run folder made with another configuration than the spec now gives it.
    ///
    /// # Errors
    /// The first differing key of `config.toml` or `task.toml`, or an unreadable file.
    pub fn check_folder(&self, run: &PlannedRun) -> Result<()> {
        let (config, task) = resolved_config(&run.options)?;
        for (file, want) in [("config.toml", config), ("task.toml", task)] {
            let p = run.dir.join(file);
            let text = std::fs::read_to_string(&p).with_context(|| format!("cannot read '{}'", p.display()))?;
            let have: toml::Value =
                toml::from_str(&text).with_context(|| format!("'{}' is not valid TOML", p.display()))?;
            if let Some(d) = crate::overlay::difference(&have, &want) {
                bail!(
                    "'{}' was made with another configuration than '{}' now gives run {} ({file}: {d}); remove the folder to rerun it, or give the experiment another `out`",
                    run.dir.display(),
                    self.path.display(),
                    run.id
                );
            }
        }
        Ok(())
    }
}
