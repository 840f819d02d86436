use std::process::ExitCode;

use clap::Parser;

use ins_health::app::cli;

fn main() -> ExitCode {
    cli::run(cli::Cli::parse())
}
