//! One module per `guro` subcommand.

pub mod bench_dt;
pub mod bench_incline;
pub mod bench_mpc;
pub mod bench_optim;
pub mod bench_sim;
pub mod dataset;
pub mod eval;
pub mod experiment;
pub mod inspect;
pub mod mpc;
pub mod sim;
pub mod stats;
pub mod tasks;
pub mod train;
