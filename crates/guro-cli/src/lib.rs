//! # guro-cli — the `guro` command
//!
//! A thin binary over the library crates: it parses arguments ([`cli`]), runs one command
//! ([`commands`]) with the libraries (training in `guro-train`, MCAP logs in `guro-log`),
//! shows progress ([`progress`]) and prints a human summary and, with `--json`, one JSON object
//! as the last line of stdout ([`report`]).
//!
//! ```text
//! guro tasks
//! guro sim --task incline --seconds 10 --seed 0 --policy stand --log run.mcap --json
//! guro mpc --task flat --seconds 10 --seed 0 --log mpc.mcap --json
//! guro dataset --task flat --episodes 12 --out flat-12.safetensors
//! guro train --task incline --config configs/smoke.toml --out runs/smoke --json
//! guro eval --checkpoint runs/smoke/checkpoints/best.ckpt --task incline --episodes 5 --json
//! guro experiment run experiments/small.toml --jobs 2
//! guro stats runs/experiments/small --out runs/experiments/small/report
//! guro bench sim --task flat --worlds 8 --json
//! guro bench mpc --task flat --json
//! guro bench dt --json
//! guro bench optim --json
//! ```
#![warn(missing_docs)]

pub mod cli;
pub mod commands;
pub mod policy;
pub mod progress;
pub mod report;

use cli::{BenchCommand, Cli, Command, ExperimentCommand};

/// Runs a parsed command line.
///
/// # Errors
/// Whatever the command reports; `main` prints it once as `Error: ...`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Tasks(a) => commands::tasks::run(&a),
        Command::Sim(a) => commands::sim::run(&a),
        Command::Mpc(a) => commands::mpc::run(&a),
        Command::Dataset(a) => commands::dataset::run(&a),
        Command::Train(a) => commands::train::run(&a),
        Command::Eval(a) => commands::eval::run(&a),
        Command::Experiment(ExperimentCommand::Run(a)) => commands::experiment::run(&a),
        Command::Experiment(ExperimentCommand::Plan(a)) => commands::experiment::plan(&a),
        Command::Stats(a) => commands::stats::run(&a),
        Command::Inspect(a) => commands::inspect::run(&a),
        Command::Bench(BenchCommand::Sim(a)) => commands::bench_sim::run(&a),
        Command::Bench(BenchCommand::Mpc(a)) => commands::bench_mpc::run(&a),
        Command::Bench(BenchCommand::InclineMap(a)) => commands::bench_incline::run(&a),
        Command::Bench(BenchCommand::Dt(a)) => commands::bench_dt::run(&a),
        Command::Bench(BenchCommand::Optim(a)) => commands::bench_optim::run(&a),
    }
}
