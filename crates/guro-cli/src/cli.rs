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
    /// Throughput benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// `guro tasks`.
#[derive(Debug, Args)]
pub struct TasksArgs {
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Task to run (see `guro tasks`).
    #[arg(long)]
    pub task: String,
    /// Episode length in simulated seconds (the episode also ends when the robot falls).
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Seed of the reset distribution, the terrain and the random policy.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Scripted policy.
    #[arg(long, value_enum, default_value_t = PolicyKind::Stand)]
    pub policy: PolicyKind,
    /// Write an MCAP log (opens in Foxglove; replays exactly with MuJoCo 3.17).
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// Use this robot MJCF instead of the embedded AlienGo (same element names).
    #[arg(long, value_name = "FILE.xml")]
    pub robot: Option<PathBuf>,
    /// Print a JSON object as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `guro bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Worlds pipeline throughput against a bare mujoco-rs step() loop on the same model.
    Sim(BenchSimArgs),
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
