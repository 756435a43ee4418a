//! One module per `guro` subcommand.

pub mod bench_mpc;
pub mod bench_sim;
pub mod mpc;
pub mod sim;
pub mod tasks;
