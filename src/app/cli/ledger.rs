//! `ledger`: a unit's flights (`show`, `plot`), every flight (`export`), bags replayed
//! into it (`import`).

use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{ExportFormat, LedgerArgs, LedgerCommand};
use crate::app::replay::ReplayError;
use crate::params::Params;

fn params_or_default(f: Option<&PathBuf>) -> Result<Params, ReplayError> {
    match f {
        Some(f) => Ok(Params::from_yaml_file(f, "ins_health")?),
        None => Ok(Params::default()),
    }
}

/// The unit's history in the ledger, combined and tested with the parameters of
/// `params_file` (or the defaults), and those parameters.
fn history(
    ledger: &std::path::Path,
    hardware_id: &str,
    params_file: Option<&PathBuf>,
) -> Result<(Params, crate::app::ledger::UnitHistory), crate::app::ledger::LedgerCmdError> {
    let p = params_or_default(params_file)?;
    let h = crate::app::ledger::UnitHistory::load(
        ledger,
        hardware_id,
        p.io.ledger_half_life,
        p.estimator.false_alarms_per_hour,
    )?;
    Ok((p, h))
}

pub(super) fn ledger_cmd(a: LedgerArgs) -> ExitCode {
    use crate::app::ledger::{self as lg, LedgerCmdError};
    let run = || -> Result<(), LedgerCmdError> {
        match a.command {
            LedgerCommand::Show {
                hardware_id,
                ledger,
                json,
                params_file,
            } => {
                let (_, h) = history(&ledger, &hardware_id, params_file.as_ref())?;
                if json {
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&h.to_json()).unwrap_or_default()
                    );
                } else {
                    print!("{}", h.to_table());
                }
            }
            LedgerCommand::Plot {
                hardware_id,
                ledger,
                output,
                params_file,
            } => {
                let (p, h) = history(&ledger, &hardware_id, params_file.as_ref())?;
                let s = lg::plot(&h, p.io.ledger_half_life, &output)?;
                println!(
                    "unit {hardware_id}: {} flight(s); wrote {} and {} figures",
                    s.flights,
                    s.index.display(),
                    s.figures.len()
                );
            }
            LedgerCommand::Export {
                ledger,
                format,
                params_file,
            } => {
                let p = params_or_default(params_file.as_ref())?;
                match format {
                    ExportFormat::Csv => print!("{}", lg::export_csv(&ledger)?),
                    ExportFormat::Json => println!(
                        "{}",
                        serde_json::to_string_pretty(&lg::export_json(
                            &ledger,
                            p.io.ledger_half_life,
                            p.estimator.false_alarms_per_hour
                        )?)
                        .unwrap_or_default()
                    ),
                }
            }
            LedgerCommand::Copy {
                hardware_ids,
                from,
                to,
            } => {
                let c = lg::copy(&from, &to, &hardware_ids)?;
                for (unit, n) in &c.units {
                    println!("unit {unit}: {n} flight(s) copied and read back");
                }
                println!("{} unit(s) from {} to {}", c.units.len(), c.from, c.to);
            }
            LedgerCommand::Import {
                bags,
                ledger,
                params_file,
            } => {
                let p = params_or_default(params_file.as_ref())?;
                for line in lg::import(&bags, &p, &ledger)? {
                    println!("{line}");
                }
            }
        }
        Ok(())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
