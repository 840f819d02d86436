//! Exports what the estimator's bank is fed on the simulated flight of
//! `estimator_only` (same seed, rates and paper nominal model), for the Python
//! references (`tests/python/numba_bank.py`, `tests/python/filterpy_bank.py`):
//!
//! - `PREFIX.json`: the bank (grids, nominal model, scaling, gate, forgetting time,
//!   weight floor), each cell's initial covariance and drift sigma (internal units),
//!   for each step length met the discretisation of every tau row (Phi and the two
//!   parts of Qd, internal units) and the forgetting factor, and the estimator's
//!   final mixture states (SI) for a cross-check;
//! - `PREFIX.f64`: one row per aid update, little-endian f64: step index (into the
//!   JSON's `steps`), z east, z north (m/s), r east, r north ((m/s)^2).
//!
//! `cargo run --release --example bank_inputs -- HOURS PREFIX`

use std::collections::BTreeMap;
use std::io::Write;

use ins_health::bank::BankConfig;
use ins_health::estimator::{Estimator, Event, Input};
use ins_health::kalman::initial_covariance;
use ins_health::model::{DW, Scaling};
use ins_health::params::Params;
use ins_health::sim::{SimConfig, Simulator};
use ins_health::units::ns_to_s;

fn flat(m: &nalgebra::Matrix4<f64>) -> Vec<f64> {
    (0..16).map(|i| m[(i / 4, i % 4)]).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, hours, prefix] = args.as_slice() else {
        return Err("usage: bank_inputs HOURS PREFIX".into());
    };
    let hours: f64 = hours.parse()?;
    let mut p = Params::paper();
    p.estimator.tau_w_nominal = 360.0;
    p.estimator.sigma_w_nominal = 0.01 * ins_health::units::DEG_PER_HOUR;
    let cfg = BankConfig::from_params(&p.estimator);
    let inputs: Vec<Input> = Simulator::new(SimConfig::paper(hours * 3600.0, 1))
        .map(|e| e.input())
        .collect();
    let mut est = Estimator::new(&p.estimator);
    let mut rows: Vec<f64> = Vec::new();
    let mut steps: BTreeMap<i64, usize> = BTreeMap::new();
    let mut last: Option<i64> = None;
    let mut final_states = Vec::new();
    for i in &inputs {
        for e in est.push(*i) {
            if let Event::Update(u) = e {
                let dt = last.map_or(0, |l| u.stamp_ns - l);
                last = Some(u.stamp_ns);
                let n = steps.len();
                let k = *steps.entry(dt).or_insert(n);
                rows.push(k as f64);
                rows.extend(u.channels.iter().map(|c| c.observation));
                rows.extend(u.channels.iter().map(|c| c.observation_variance));
                final_states = u.channels.iter().map(|c| c.state.to_vec()).collect();
            }
        }
    }
    let cells: Vec<(usize, f64)> = (0..cfg.grid.taus.len())
        .flat_map(|i| cfg.grid.sigmas.iter().map(move |&s| (i, s)))
        .chain(std::iter::once((
            cfg.grid.taus.len(),
            cfg.grid.nominal.sigma,
        )))
        .collect();
    let row_taus: Vec<f64> = cfg
        .grid
        .taus
        .iter()
        .copied()
        .chain(std::iter::once(cfg.grid.nominal.tau))
        .collect();
    let mut by_index: Vec<(i64, usize)> = steps.into_iter().collect();
    by_index.sort_by_key(|s| s.1);
    let steps_json: Vec<serde_json::Value> = by_index
        .iter()
        .map(|&(dt_ns, _)| {
            let dt = ns_to_s(dt_ns);
            let rows: Vec<serde_json::Value> = row_taus
                .iter()
                .map(|&tau| {
                    let d = cfg.model.discretize(tau, dt);
                    serde_json::json!({
                        "phi": flat(&d.phi),
                        "qd_accel": flat(&d.qd_accel),
                        "qd_gyro_unit": flat(&d.qd_gyro_unit),
                    })
                })
                .collect();
            serde_json::json!({
                "dt_ns": dt_ns,
                "lambda": (-dt / cfg.grid.forgetting_time).exp(),
                "rows": rows,
            })
        })
        .collect();
    let json = serde_json::json!({
        "hours": hours,
        "updates": rows.len() / 5,
        "taus": cfg.grid.taus,
        "sigmas": cfg.grid.sigmas,
        "nominal": {"tau": cfg.grid.nominal.tau, "sigma": cfg.grid.nominal.sigma},
        "scaling": Scaling::D,
        "gate": p.estimator.innovation_gate,
        "weight_floor": cfg.grid.weight_floor,
        "cells": cells.iter().map(|&(row, sigma)| serde_json::json!({
            "row": row,
            "sigma_scaled": sigma * Scaling::D[DW],
            "p0": flat(&initial_covariance(
                &cfg.model,
                cfg.initial_velocity_sigma,
                cfg.initial_tilt_sigma,
                sigma,
            )),
        })).collect::<Vec<_>>(),
        "steps": steps_json,
        "final_states_si": final_states,
    });
    std::fs::write(format!("{prefix}.json"), serde_json::to_string(&json)?)?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(format!("{prefix}.f64"))?);
    for v in &rows {
        f.write_all(&v.to_le_bytes())?;
    }
    f.flush()?;
    println!(
        "{} aid updates, {} step length(s), {} cells -> {prefix}.json, {prefix}.f64",
        rows.len() / 5,
        by_index.len(),
        cells.len()
    );
    Ok(())
}
