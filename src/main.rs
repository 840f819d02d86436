use std::process::ExitCode;

#[cfg(feature = "cli")]
fn main() -> ExitCode {
    use clap::Parser;
    ins_health::app::cli::run(ins_health::app::cli::Cli::parse())
}

/// Built without the CLI (`--no-default-features`: the library alone).
#[cfg(not(feature = "cli"))]
fn main() -> ExitCode {
    eprintln!("ins-health was built without the `cli` feature (build with `jazzy` or `humble`)");
    ExitCode::from(2)
}
