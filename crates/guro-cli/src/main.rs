//! The `guro` binary: parse → run → report. All work lives in the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    guro_cli::report::route_mujoco_messages();
    let cli = guro_cli::cli::Cli::parse();
    match guro_cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {}", guro_log::error_chain(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}
