//! Command-line interface of the `guro` binary (clap). The doc comments are the `--help`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::policy::PolicyKind;

/// GuRO-rs: MPC-guided Decision Transformers for the Unitree AlienGo in MuJoCo.
///
/// Every command takes --seed; with --json the last line of stdout is one JSON object.
#[derive(Debug, Parser)]
#[command(name = "guro", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the tasks with one-line descriptions.
    Tasks(TasksArgs),
    /// Run the plain simulation with a scripted policy and print the episode metrics.
    Sim(SimArgs),
    /// Run MPPI alone on the real simulation and print the episode metrics and timing.
    Mpc(MpcArgs),
    /// Record teacher (MPPI) episodes into a dataset file for offline learners (Online-DT's
    /// pretraining, or anyone's offline RL code).
    Dataset(DatasetArgs),
    /// Train a Decision Transformer with MPPI guidance (Algorithm 1 of the paper), or a
    /// baseline (SAC, TRPO) on the same task.
    Train(TrainArgs),
    /// Evaluate a trained policy (any algorithm's checkpoint) acting alone.
    Eval(EvalArgs),
    /// Run an experiment: methods × tasks × seeds, each an ordinary run folder; re-running
    /// continues it.
    #[command(subcommand)]
    Experiment(ExperimentCommand),
    /// Compare the runs of an experiment (or published summaries): Table I, Welch's t,
    /// Cohen's d, bootstrap intervals and learning-curve figures.
    Stats(StatsArgs),
    /// What an MCAP log holds (also one whose writer was killed: read up to its last complete
    /// chunk), and whether its control steps replay exactly.
    Inspect(InspectArgs),
    /// Throughput benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// `guro experiment ...`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Run every run of the spec that is not finished: finished runs are skipped, stopped
    /// ones resumed, so the same command continues after a crash.
    Run(ExperimentRunArgs),
    /// Print one self-contained command per run (for a Slurm job array, GNU parallel or any
    /// runner); each command, run anywhere, does what `run --only` does for its run.
    Plan(ExperimentPlanArgs),
}

/// `guro experiment run`.
#[derive(Debug, Args)]
pub struct ExperimentRunArgs {
    /// The experiment spec (see experiments/small.toml).
    #[arg(value_name = "SPEC.toml")]
    pub spec: PathBuf,
    /// Runs at a time, each a child process (its output goes to console.log in its run folder).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Only this run (`<task>/<method>/seed-<n>`, as `plan` prints), in this process;
    /// repeatable.
    #[arg(long, value_name = "ID")]
    pub only: Vec<String>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro experiment plan`.
#[derive(Debug, Args)]
pub struct ExperimentPlanArgs {
    /// The experiment spec.
    #[arg(value_name = "SPEC.toml")]
    pub spec: PathBuf,
    /// Only the runs that are not finished yet.
    #[arg(long)]
    pub pending: bool,
    /// The program the commands start with.
    #[arg(long, default_value = "guro")]
    pub exe: String,
    /// Print a JSON object as the last line of stdout (the runs, their state and command).
    #[arg(long)]
    pub json: bool,
}

/// `guro stats`.
#[derive(Debug, Args)]
pub struct StatsArgs {
    /// Folder holding run folders at any depth (an experiment's `out`), or several.
    #[arg(value_name = "DIR", required_unless_present = "summary")]
    pub dirs: Vec<PathBuf>,
    /// Compare published summary rows instead: a CSV with columns method,task,mean,sd,n.
    #[arg(long, value_name = "F.csv", conflicts_with = "dirs")]
    pub summary: Option<PathBuf>,
    /// The method compared against every other [default: `ours-riemannian` if present, else
    /// the first method].
    #[arg(long, value_name = "METHOD")]
    pub baseline: Option<String>,
    /// The metrics.csv column compared: each run's last value of it.
    #[arg(long, value_name = "M", default_value = "eval_mean_reward")]
    pub metric: String,
    /// Write the report here: table.md, table.csv, stats.json, tests.csv and the figures.
    #[arg(long, value_name = "REPORT_DIR")]
    pub out: Option<PathBuf>,
    /// Bootstrap resamples of the 95 % interval of the mean difference.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(100..=10_000_000))]
    pub resamples: u64,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The log (`train.mcap`, or the `--log` file of `guro sim`, `mpc` or `eval`).
    #[arg(value_name = "F.mcap")]
    pub log: PathBuf,
    /// Also replay every logged control step through MuJoCo from the attached model and
    /// check each state bit for bit.
    #[arg(long)]
    pub replay: bool,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Task to train on (see `guro tasks`); not needed with --resume.
    #[arg(long, required_unless_present = "resume")]
    pub task: Option<String>,
    /// The learner: GuRO (the paper's method) or a baseline.
    #[arg(long, value_enum, default_value_t = AlgoArg::Guro)]
    pub algo: AlgoArg,
    /// GuRO's update rule (overrides the config's `optimizer`; --algo guro only).
    #[arg(long, value_enum)]
    pub optimizer: Option<guro_optim::OptimizerKind>,
    /// The teacher dataset Online-DT pretrains on (written by guro dataset; --algo odt only).
    #[arg(long, value_name = "F.safetensors")]
    pub dataset: Option<PathBuf>,
    /// TOML file overriding any field of the learner's configuration: of the paper's values for
    /// GuRO (configs/paper.toml; without --config GuRO runs the recommended configs/default.toml),
    /// of configs/sac.toml, configs/trpo.toml, configs/odt.toml for the baselines. A
    /// `[tasks.NAME]` table overrides fields for task NAME only.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// TOML file overriding any field of the task's configuration.
    #[arg(long, value_name = "FILE.toml")]
    pub task_config: Option<PathBuf>,
    /// Run folder (default: `runs/<task>-<optimizer>-seed<N>-<unix time>`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue the run in DIR from its last checkpoint (its own learner, config, task and seed).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["task", "config", "task_config", "out", "optimizer"])]
    pub resume: Option<PathBuf>,
    /// Number of iterations (overrides the config; with --resume, extends the run).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub iterations: Option<u64>,
    /// Stop once this many environment (control) steps are collected, at the end of the
    /// iteration that reaches it (overrides the config's budget; with --resume, extends it).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub env_steps: Option<u64>,
    /// Stop once training has taken this many seconds of wall time, resumed sessions
    /// included (overrides the config's budget; with --resume, extends it).
    #[arg(long, value_name = "S", value_parser = parse_seconds)]
    pub wall_seconds: Option<f64>,
    /// Seed of everything random in the run, the terrain included: every episode of a run
    /// plays on the one `uneven` heightfield this seed draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// The learners of `guro train --algo`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AlgoArg {
    /// GuRO: MPPI-guided Decision Transformer (Algorithm 1 of the paper).
    Guro,
    /// Soft Actor-Critic with automatic temperature (baseline).
    Sac,
    /// Trust Region Policy Optimization (baseline).
    Trpo,
    /// Online Decision Transformer: pretrained on a teacher dataset (--dataset), then
    /// fine-tuned online (baseline).
    Odt,
}

impl From<AlgoArg> for guro_train::Algo {
    fn from(a: AlgoArg) -> Self {
        match a {
            AlgoArg::Guro => guro_train::Algo::Guro,
            AlgoArg::Sac => guro_train::Algo::Sac,
            AlgoArg::Trpo => guro_train::Algo::Trpo,
            AlgoArg::Odt => guro_train::Algo::Odt,
        }
    }
}

/// `guro eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A policy checkpoint (`model.ckpt` or `average.ckpt` of GuRO, `policy.ckpt` of SAC/TRPO,
    /// `best.ckpt`), a checkpoint folder, or a run folder (its `checkpoints/best.ckpt`).
    /// Repeated, the policies act together as an ensemble: each acts on the same observations
    /// and the mean of their actions is executed (e.g. one run per seed).
    #[arg(long, value_name = "PATH", required = true)]
    pub checkpoint: Vec<PathBuf>,
    /// Task to evaluate on (see `guro tasks`).
    #[arg(long)]
    pub task: String,
    /// Episodes.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub episodes: u64,
    /// Episode length in simulated seconds.
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Seed: episode i starts from world seed 2^40 + seed·10^6 + i (the held-out range). It
    /// also draws the terrain, so on `uneven` a seed no run trained with is also ground no run
    /// trained on (unless --task-config sets `terrain.seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Grounds to spread the episodes over: episode i plays on the terrain drawn by seed + (i
    /// mod N), from the same start state as with one ground, and the references play the same
    /// episodes. Only a seeded ground (`uneven`'s heightfield) differs between seeds, so N > 1
    /// is refused on the other tasks.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub terrains: u64,
    /// Return-to-go target of a Decision Transformer [default: the one stored in the
    /// checkpoint by training].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub target_return: Option<f64>,
    /// TOML file overriding any field of the task's configuration.
    #[arg(long, value_name = "FILE.toml")]
    pub task_config: Option<PathBuf>,
    /// Write an MCAP log of all episodes.
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// Skip the reference policies (the action space's zero output and the MPPI teacher,
    /// run on the same episodes for the learning fraction); MPPI takes about 2.5× real time.
    #[arg(long)]
    pub no_references: bool,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro tasks`.
#[derive(Debug, Args)]
pub struct TasksArgs {
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// The episode to run: task, length, seed, task overrides (shared by `sim` and `mpc`).
#[derive(Debug, Args, Clone)]
pub struct EpisodeArgs {
    /// Task to run (see `guro tasks`).
    #[arg(long)]
    pub task: String,
    /// Episode length in simulated seconds (the episode also ends when the robot falls).
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Seed of the reset distribution, the terrain and the controller's randomness.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML file overriding any field of the task's configuration (terrain, command, cost
    /// weights, ...; see guro_sim::LocomotionConfig).
    #[arg(long, value_name = "FILE.toml")]
    pub task_config: Option<PathBuf>,
    /// Use this robot MJCF instead of the embedded AlienGo (same element names), e.g. a copy
    /// of assets/aliengo/aliengo.xml with other servo gains.
    #[arg(long, value_name = "FILE.xml")]
    pub robot: Option<PathBuf>,
}

/// `guro sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// The episode.
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// Scripted policy.
    #[arg(long, value_enum, default_value_t = PolicyKind::Stand)]
    pub policy: PolicyKind,
    /// Write an MCAP log (opens in Foxglove; replays exactly with MuJoCo 3.17).
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Worlds pipeline throughput against a bare mujoco-rs step() loop on the same model.
    Sim(BenchSimArgs),
    /// MPPI plan latency and sample-rollout throughput.
    Mpc(Box<BenchMpcArgs>),
    /// The teacher on the incline over a grid of slopes and frictions: where climbing stops.
    InclineMap(BenchInclineArgs),
    /// Decision Transformer training-iteration and inference latency.
    Dt(BenchDtArgs),
    /// Convergence of the update rules (Riemannian and its options, Adam, SGD) on a synthetic
    /// imitation problem.
    Optim(BenchOptimArgs),
}

/// `guro bench incline-map`.
#[derive(Debug, Args)]
pub struct BenchInclineArgs {
    /// Slopes (degrees, comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 5.0, 10.0, 15.0, 20.0], allow_hyphen_values = true)]
    pub slopes: Vec<f64>,
    /// Frictions of floor and feet (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [0.3, 0.35, 0.4, 0.5, 0.7, 1.0])]
    pub frictions: Vec<f64>,
    /// Seeds: one episode per seed in every cell (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [0, 1, 2])]
    pub seeds: Vec<u64>,
    /// Episode length in simulated seconds.
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Draw the success rates as a heat map into this PNG.
    #[arg(long, value_name = "FILE.png")]
    pub png: Option<PathBuf>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench optim`.
#[derive(Debug, Args)]
pub struct BenchOptimArgs {
    /// Iterations per variant.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub iterations: u64,
    /// Held-out NLL per token to reach (the noise floor is about −16.6).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_finite)]
    pub target_nll: f64,
    /// Measure the held-out NLL every this many iterations.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub eval_every: u64,
    /// Run only these variants (comma-separated names, e.g. riemannian,adam-1e-4).
    #[arg(long, value_delimiter = ',')]
    pub only: Option<Vec<String>>,
    /// Seed of the synthetic problem, the initial weights and the batches.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench dt`.
#[derive(Debug, Args)]
pub struct BenchDtArgs {
    /// Timed iterations per figure (after one warm-up).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=10000))]
    pub iterations: u64,
    /// Seed of the synthetic data and the initial weights.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// MPPI settings on the command line; unset flags keep the defaults of `guro_mpc::MppiConfig`
/// (or of `--config`).
#[derive(Debug, Args, Clone, Default)]
pub struct MppiFlags {
    /// TOML file with MPPI settings (any field of guro_mpc::MppiConfig).
    #[arg(long, value_name = "FILE.toml")]
    pub mpc_config: Option<PathBuf>,
    /// Sampled sequences per control step (K).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Horizon in control steps (T).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Refinement iterations per control step.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Spline knots over the horizon.
    #[arg(long)]
    pub knots: Option<usize>,
    /// Exploration noise std (action units).
    #[arg(long, allow_hyphen_values = true)]
    pub noise: Option<f64>,
    /// Temperature λ.
    #[arg(long, allow_hyphen_values = true)]
    pub temperature: Option<f64>,
    /// Process noise std of the planning model (0 = off).
    #[arg(long, allow_hyphen_values = true)]
    pub process_noise: Option<f64>,
    /// Planner physics timestep (s).
    #[arg(long, allow_hyphen_values = true)]
    pub planner_dt: Option<f64>,
    /// Friction impedance ratio of the planning model (default 1; the simulation's is 100).
    #[arg(long, allow_hyphen_values = true)]
    pub planner_impratio: Option<f64>,
    /// Weight of the cost on the planned correction to the feedforward (0 = off).
    #[arg(long, allow_hyphen_values = true)]
    pub residual_cost: Option<f64>,
}

/// `guro dataset`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// The task, episode length and seed (each episode's world and MPPI seed is drawn from
    /// it, below the evaluation seeds).
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// Episodes to record.
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub episodes: u64,
    /// The dataset file to write (safetensors; layout in guro_train::dataset).
    #[arg(long, value_name = "F.safetensors")]
    pub out: PathBuf,
    /// Discount of the returns_to_go column.
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f64,
    /// Planner settings (the defaults are GuRO's teacher).
    #[command(flatten)]
    pub mppi: MppiFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub threads: Option<u64>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro mpc`.
#[derive(Debug, Args)]
pub struct MpcArgs {
    /// The episode.
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// Planner settings.
    #[command(flatten)]
    pub mppi: MppiFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub threads: Option<u64>,
    /// Write an MCAP log (with /mpc/plan and the planned base path in /scene).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "realtime")]
    pub log: Option<PathBuf>,
    /// Plan on a thread of its own while the world steps at wall-clock pace (MJPC's
    /// asynchronous mode): each control step applies the newest plan's action for that time,
    /// however old the plan is. Without it the world waits for every plan, as in training.
    #[arg(long)]
    pub realtime: bool,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench mpc`.
#[derive(Debug, Args)]
pub struct BenchMpcArgs {
    /// Task to benchmark.
    #[arg(long, default_value = "flat")]
    pub task: String,
    /// Control steps to time (the robot is driven by the planner meanwhile).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML file overriding any field of the task's configuration (terrain, command, cost
    /// weights, ...; see guro_sim::LocomotionConfig).
    #[arg(long, value_name = "FILE.toml")]
    pub task_config: Option<PathBuf>,
    /// Use this robot MJCF instead of the embedded AlienGo (same element names).
    #[arg(long, value_name = "FILE.xml")]
    pub robot: Option<PathBuf>,
    /// Planner settings.
    #[command(flatten)]
    pub mppi: MppiFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub threads: Option<u64>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench sim`.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// Task to benchmark.
    #[arg(long, default_value = "flat")]
    pub task: String,
    /// Number of parallel worlds.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub worlds: u64,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub threads: Option<u64>,
    /// Simulated seconds per world in each timed repetition.
    #[arg(long, default_value_t = 2.0, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Timed repetitions (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub repeats: u64,
    /// Seed of the reset distribution and terrain.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// Parses a duration in seconds: finite and > 0.
///
/// # Errors
/// A message clap shows next to the flag.
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if !v.is_finite() || v <= 0.0 {
        return Err(format!("expected a finite number of seconds > 0, got '{s}'"));
    }
    if v > 1e6 {
        return Err(format!("expected at most 1e6 seconds, got '{s}'"));
    }
    Ok(v)
}

/// Parses a finite number.
///
/// # Errors
/// A message clap shows next to the flag.
pub fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() { Ok(v) } else { Err(format!("expected a finite number, got '{s}'")) }
}
