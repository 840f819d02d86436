//! Writes `docs/results.md` from the JSON in `docs/results/` (what `evaluate --json`
//! wrote); with `--commands`, lists the evaluations, one `FILE ARGS...` per line
//! (`docs/results/generate.sh` runs them, then this).
//!
//! Usage: `cargo run --release --example results -- [--commands | DIR=docs/results]`

use std::process::ExitCode;

use ins_health::app::results::{SOURCES, render};

fn main() -> ExitCode {
    let arg = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/results".into());
    if arg == "--commands" {
        for s in SOURCES {
            println!("{} {}", s.file, s.args);
        }
        return ExitCode::SUCCESS;
    }
    match render(std::path::Path::new(&arg)) {
        Ok(page) => {
            print!("{page}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
