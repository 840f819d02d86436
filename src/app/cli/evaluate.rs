//! `evaluate`: the paper's experiment (or the strapdown scenario), Monte Carlo over
//! simulated flights.

use std::process::ExitCode;

use super::UsageError;
use super::args::{EvaluateArgs, ScenarioName};
use crate::app::evaluate::{self, Scenario};
use crate::estimation::units::DEG_PER_HOUR;
use crate::params::Params;

pub(super) fn evaluate_cmd(a: EvaluateArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    if !(a.hours > 0.0 && a.hours.is_finite()) {
        return Err(UsageError(format!(
            "--hours must be a positive number, got {}",
            a.hours
        ))
        .into());
    }
    if a.runs == 0 {
        return Err(UsageError("--runs must be at least 1".into()).into());
    }
    let base = match &a.params_file {
        Some(f) => Some(Params::from_yaml_file(f, "ins_health")?.estimator),
        None => None,
    };
    if a.scenario == ScenarioName::Strapdown {
        return evaluate_strapdown(&a, base);
    }
    let make = |seed: u64| {
        let mut s = match a.scenario {
            ScenarioName::Paper | ScenarioName::Strapdown => Scenario::paper(a.hours, seed),
            ScenarioName::Matched => Scenario::matched(a.hours, seed),
        };
        if let Some(b) = &base {
            // The paper's simulator gives velocities only: its scenarios are of the
            // paper's model whatever the file's default says.
            s.params = crate::params::EstimatorParams {
                error_model: s.params.error_model,
                tau_w_nominal: s.params.tau_w_nominal,
                sigma_w_nominal: s.params.sigma_w_nominal,
                ..b.clone()
            };
        }
        if let Some(v) = a.true_sigma_deg_h {
            s.sim.gyro.sigma = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.true_tau {
            s.sim.gyro.tau = v;
        }
        if let Some(v) = a.nominal_sigma_deg_h {
            s.params.sigma_w_nominal = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.nominal_tau {
            s.params.tau_w_nominal = v;
        }
        s
    };
    let probe = make(a.seed);
    probe.params.validate()?;
    let runs = evaluate::monte_carlo(make, a.seed, a.runs);
    let summary = evaluate::summarise(&runs);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{summary}");
    }
    Ok(ExitCode::SUCCESS)
}

fn evaluate_strapdown(
    a: &EvaluateArgs,
    base: Option<crate::params::EstimatorParams>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::app::evaluate::strapdown::{self as sd, StrapdownScenario};
    use crate::estimation::model::GyroModel;
    let make = |seed: u64| {
        let mut s = StrapdownScenario::reference(a.hours, seed);
        if let Some(b) = &base {
            s.params = b.clone();
        }
        let mut g = s.truth();
        if let Some(v) = a.true_sigma_deg_h {
            g.sigma = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.true_tau {
            g.tau = v;
        }
        s.set_truth(GyroModel { ..g });
        if let Some(v) = a.nominal_sigma_deg_h {
            s.params.sigma_w_nominal = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.nominal_tau {
            s.params.tau_w_nominal = v;
        }
        a.strapdown.apply(&mut s.sim);
        s.inputs.imu = a.imu;
        s
    };
    let probe = make(a.seed);
    probe.params.validate()?;
    probe.sim.validate()?;
    let runs = sd::monte_carlo(make, a.seed, a.runs);
    let summary = sd::summarise(&runs);
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "summary": summary, "runs": runs }))?
        );
    } else {
        println!("{summary}");
    }
    Ok(ExitCode::SUCCESS)
}
