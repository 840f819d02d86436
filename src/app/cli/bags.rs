//! The subcommands over bags: `simulate` (a flight written to a bag), `replay` (one
//! bag, a fleet, or into a unit ledger) and `report` (figures from a results bag).

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{ReplayArgs, ReportArgs, ScenarioName, SimulateArgs};
use crate::app::replay::{self, ReplayError, ReplayOptions};
use crate::app::simulate::{self, SimulateOptions};
use crate::estimation::units::DEG_PER_HOUR;
use crate::params::Params;
use crate::sim::SimConfig;
use crate::sim::strapdown;

pub(super) fn simulate_cmd(a: &SimulateArgs) -> Result<(), ReplayError> {
    if !(a.hours > 0.0 && a.hours.is_finite()) {
        return Err(ReplayError::Usage(format!(
            "--hours must be a positive number, got {}",
            a.hours
        )));
    }
    let start_ns = match a.start_unix_s {
        None => None,
        // Whole ns, and the flight's end within i64 ns (year 2262).
        Some(s) if s.is_finite() && s >= 0.0 && s + a.hours * 3600.0 < 9.2e9 => {
            Some((s * 1e9).round() as i64)
        }
        Some(s) => {
            return Err(ReplayError::Usage(format!(
                "--start-unix-s must be a time from 0 s (1970) on with the flight ending before \
                 2262, got {s}"
            )));
        }
    };
    let params = a.out.params()?;
    if a.scenario == ScenarioName::Strapdown {
        let mut sim = strapdown::SimConfig::reference();
        sim.duration_s = a.hours * 3600.0;
        if let Some(t) = start_ns {
            sim.start_ns = t;
        }
        sim.seed = a.seed;
        sim.ins_rate_hz = a.ins_rate;
        sim.gnss_rate_hz = a.aid_rate;
        if let Some(v) = a.true_sigma_deg_h {
            sim.imu.gyro_gm_sigma_rad_s = [v * DEG_PER_HOUR; 3];
        }
        if let Some(v) = a.true_tau {
            sim.imu.gyro_gm_tau_s = [v; 3];
        }
        a.strapdown.apply(&mut sim);
        let s = simulate::simulate_strapdown(&simulate::StrapdownOptions {
            sim,
            params,
            output: a.out.bag_output(),
        })?;
        println!(
            "wrote {}: {} INS (velocity, IMU, position), {} aid, {} truth messages",
            s.mcap_path.display(),
            s.ins_messages,
            s.aid_messages,
            s.truth_messages
        );
        return Ok(());
    }
    // The paper's scenarios simulate the same truth; they differ in the nominal model,
    // which is the replay's params file.
    let mut sim = SimConfig::paper(a.hours * 3600.0, a.seed);
    if let Some(t) = start_ns {
        sim.start_ns = t;
    }
    sim.ins_rate = a.ins_rate;
    sim.aid_rate = a.aid_rate;
    if let Some(v) = a.true_sigma_deg_h {
        sim.gyro.sigma = v * DEG_PER_HOUR;
    }
    if let Some(v) = a.true_tau {
        sim.gyro.tau = v;
    }
    let s = simulate::simulate(&SimulateOptions {
        sim,
        params,
        output: a.out.bag_output(),
    })?;
    println!(
        "wrote {}: {} INS, {} aid, {} truth messages",
        s.mcap_path.display(),
        s.ins_messages,
        s.aid_messages,
        s.truth_messages
    );
    Ok(())
}

pub(super) fn replay_cmd(a: &ReplayArgs) -> Result<(), ReplayError> {
    let fleet =
        a.input.len() > 1 || a.jobs.is_some() || a.input.iter().any(|p| replay::is_fleet_dir(p));
    let params = a.out.params()?;
    let ledger = a.ledger.clone().or_else(|| {
        (!params.io.ledger_path.is_empty()).then(|| PathBuf::from(&params.io.ledger_path))
    });
    if let Some(ledger) = ledger {
        if fleet {
            return Err(ReplayError::Usage(
                "--ledger (ledger_path) takes one bag: use `ins-health ledger import BAGS...`"
                    .into(),
            ));
        }
        return replay_ledger_cmd(a, params, &ledger);
    }
    if fleet {
        return fleet_cmd(a);
    }
    let summary = replay::replay(
        &a.input[0],
        &ReplayOptions {
            params,
            output: a.out.bag_output(),
            progress: std::io::stderr().is_terminal(),
            with_nominal: a.with_nominal,
        },
    )?;
    if a.json {
        // The text summary lists these; with --json they also go to stderr.
        for n in summary.bag_notes.iter().chain(&summary.decode_errors) {
            eprintln!("warning: {n}");
        }
        let text = summary
            .to_json()
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{summary}");
    }
    Ok(())
}

fn replay_ledger_cmd(
    a: &ReplayArgs,
    params: Params,
    ledger: &std::path::Path,
) -> Result<(), ReplayError> {
    let opts = ReplayOptions {
        params,
        output: a.out.bag_output(),
        progress: std::io::stderr().is_terminal(),
        with_nominal: a.with_nominal,
    };
    let r = crate::app::ledger::replay_into_ledger(&a.input[0], &opts, ledger).map_err(
        |e| match e {
            crate::app::ledger::LedgerCmdError::Replay(e) => e,
            e => ReplayError::NothingToProcess {
                file: ledger.to_path_buf(),
                reason: e.to_string(),
            },
        },
    )?;
    let unit = |c: &Option<crate::ledger::Combined>| {
        c.as_ref().map(|c| {
            serde_json::json!({
                "tau_w": c.identification.tau, "tau_w_lo": c.identification.tau_lo,
                "tau_w_hi": c.identification.tau_hi, "sigma_w": c.identification.sigma,
                "sigma_w_lo": c.identification.sigma_lo, "sigma_w_hi": c.identification.sigma_hi,
                "q_w": c.identification.q, "q_w_lo": c.identification.q_lo,
                "q_w_hi": c.identification.q_hi, "hours": c.hours, "flights": c.flights,
            })
        })
    };
    let ledger_json = serde_json::json!({
        "path": ledger,
        "flight_id": r.written.as_ref().map(|f| f.flight_id.clone()),
        "prior_flights": r.prior.iter().map(|p| p.as_ref().map_or(0, |p| p.flights)).max(),
        "combined": {"east": unit(&r.combined[0]), "north": unit(&r.combined[1])},
    });
    if a.json {
        for n in r.summary.bag_notes.iter().chain(&r.summary.decode_errors) {
            eprintln!("warning: {n}");
        }
        let text = r
            .summary
            .to_json()
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        let mut v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        v["ledger"] = ledger_json;
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        print!("{}", r.summary);
        println!("ledger {}:", ledger.display());
        match &r.written {
            Some(f) => println!(
                "  flight {} of {} written ({:.2} h)",
                f.flight_id, f.hardware_id, f.aid_hours
            ),
            None => println!("  nothing written (no aid update)"),
        }
        for (k, name) in crate::ledger::CHANNELS.iter().enumerate() {
            if let Some(c) = &r.combined[k] {
                let id = &c.identification;
                println!(
                    "  unit {name}: {} flight(s), {:.2} h: tau_w {:.0} s [{:.0}, {:.0}], sigma_w {:.3} deg/h [{:.3}, {:.3}]",
                    c.flights,
                    c.hours,
                    id.tau,
                    id.tau_lo,
                    id.tau_hi,
                    id.sigma / DEG_PER_HOUR,
                    id.sigma_lo / DEG_PER_HOUR,
                    id.sigma_hi / DEG_PER_HOUR
                );
            }
        }
    }
    Ok(())
}

/// Several bags: replayed on `--jobs` workers; exit code 1 when any bag failed.
fn fleet_cmd(a: &ReplayArgs) -> Result<(), ReplayError> {
    let bags = replay::expand_inputs(&a.input)?;
    let jobs = match a.jobs {
        Some(0) => return Err(ReplayError::Usage("--jobs must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let opts = ReplayOptions {
        params: a.out.params()?,
        output: a.out.bag_output(),
        progress: false,
        with_nominal: a.with_nominal,
    };
    let summary = replay::replay_fleet(&bags, &opts, jobs)?;
    if a.json {
        let text = serde_json::to_string_pretty(&replay::fleet_json(&summary))
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{summary}");
    }
    match summary.failed() {
        0 => Ok(()),
        n => Err(ReplayError::NothingToProcess {
            file: a.out.output.clone(),
            reason: format!(
                "{n} of {} bag(s) failed (see the summary)",
                summary.items.len()
            ),
        }),
    }
}

pub(super) fn report_cmd(a: &ReportArgs) -> ExitCode {
    let dir = a.output_dir.clone().unwrap_or_else(|| {
        let mut s = a.results.as_os_str().to_owned();
        s.push("_report");
        PathBuf::from(s)
    });
    match crate::app::report::report(&a.results, &dir) {
        Ok(s) => {
            println!(
                "wrote {} and {} figures from {} states ({} nominal, {} truth) in {:.2} s",
                s.index.display(),
                s.figures.len(),
                s.states,
                s.nominal,
                s.truth,
                s.elapsed_s
            );
            if s.skipped > 0 {
                eprintln!("warning: {} undecodable message(s) skipped", s.skipped);
            }
            if s.error_model == "coupled" {
                // The coupled report says what the bag lacks, the nominal filter included.
                println!("error model: coupled");
                for l in &s.lacks {
                    eprintln!("note: {l}");
                }
            } else if s.nominal == 0 {
                eprintln!(
                    "note: no /ins_health/nominal in the bag; replay with --with-nominal to \
                     draw the plain nominal filter"
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
