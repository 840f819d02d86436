//! The command-line tool `ins-health`: its subcommands over the lower layers.
//!
//! - [`cli`]: argument parsing and dispatch (`main` only calls [`cli::run`]).
//! - [`simulate`]: a simulated flight written to a bag.
//! - [`replay`]: a bag through the pipeline into a results bag and a summary.
//! - [`evaluate`]: the paper's experiment, Monte Carlo over simulated flights.
//! - [`report`]: figures and an HTML page from a results bag.
//! - [`ledger`]: the unit ledger's commands and `replay --ledger`.
//! - [`results`]: `docs/results.md` from the JSON of `evaluate`.

pub mod cli;
pub mod evaluate;
pub mod ledger;
pub mod replay;
pub mod report;
pub mod results;
pub(crate) mod serve;
pub mod simulate;
