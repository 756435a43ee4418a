//! One module per `guro` subcommand.

pub mod bench_sim;
pub mod sim;
pub mod tasks;
