//! The coupled bank in SIMD lane blocks against the frozen reference bank (one scalar
//! cell per grid cell), bit for bit, on every layout this machine runs.

use super::*;
use crate::estimation::coupled::kinematics::FlightStep;

fn layouts() -> Vec<crate::estimation::coupled::lanes::Layout> {
    use crate::estimation::coupled::lanes::{Isa, Layout};
    let mut isas = vec![Isa::Portable];
    #[cfg(target_arch = "x86_64")]
    isas.extend([Isa::Avx2, Isa::Avx512]);
    let mut out = Vec::new();
    for isa in isas.into_iter().filter(|i| i.available()) {
        for width in [2, 4, 8] {
            out.push(Layout { width, isa });
        }
    }
    assert!(out.contains(&Layout::detect()));
    out
}

/// The probe's bank: 13 x 17 cells and the nominal.
fn grid_config() -> CoupledConfig {
    use crate::estimation::bank::log_grid;
    let mut cfg = bank_config(
        GyroModel {
            tau: 3600.0,
            sigma: DEG_PER_HOUR,
        },
        log_grid(60.0, 36000.0, 13),
        log_grid(0.001 * DEG_PER_HOUR, 10.0 * DEG_PER_HOUR, 17),
    );
    cfg.grid.weight_floor = 1e-12;
    cfg
}

/// `|a - b| / max(|a|, |b|)`, 0 when both are 0.
fn rel(a: f64, b: f64) -> f64 {
    let m = a.abs().max(b.abs());
    if a == b { 0.0 } else { (a - b).abs() / m }
}

/// The first `seconds` of the strapdown simulator's reference flight as flight steps and
/// observations (the first step has `dt = 0`).
fn strapdown_steps(seconds: f64) -> Vec<(FlightStep, [f64; 2])> {
    CoupledFeed::reference_steps(seconds).unwrap()
}

/// The drift part computed sparsely is the dense `for_tau`'s, to the bit, for steps of
/// 0.01 s to 1 s, in a turn and in level flight with the body axes along ENU (exact
/// zeros in `C`).
#[test]
fn drift_part_is_for_tau_to_the_bit() {
    let m = model();
    let mut level = turning();
    level.attitude = Matrix3::identity();
    level.specific_force = Vector3::new(0.0, 0.0, 9.8);
    for fl in [turning(), level] {
        let a = a_matrix(&m, &fl);
        for dt in [0.01, 0.1, 0.37, 1.0] {
            let base = step_base(&a, &q_fixed(&m), dt);
            for tau in [60.0, 617.3, 3600.0, 36000.0] {
                let d = base.for_tau(tau);
                assert_eq!(base.drift_part(tau), DriftPart::of(&d), "dt {dt} tau {tau}");
                // What the drift part leaves out is the base's.
                for i in 0..N {
                    for j in (0..N).filter(|j| !(GYR..DT).contains(j)) {
                        assert_eq!(d.phi[(i, j)], base.phi()[(i, j)]);
                    }
                }
                assert_eq!(&d.qd_fixed, base.qd_fixed());
            }
        }
    }
}

/// The blocked bank against the scalar cells it replaced ([`crate::estimation::coupled::reference`]), in
/// every layout this machine runs, side by side over 4500 steps of the strapdown
/// simulator (a first step of `dt = 0`, turns, gated channels) and synthetic steps in a
/// turn (aid gaps of 3.7 s, 60 s and 1 h, both channels gated, one channel gated, a
/// repeated sample of `dt = 0`): every cell's state, covariance and likelihoods, the
/// selected cell and the returned innovations equal the old ones within 1e-12
/// relative (in fact to the bit), and the mixture to the bit; the GLRs, the
/// identification and the edge test equal those of the old likelihoods.
#[test]
fn blocked_bank_equals_the_scalar_cells() {
    use crate::estimation::coupled::reference::ReferenceBank;
    let cfg = grid_config();
    let mut steps: Vec<(FlightStep, [f64; 2], f64)> = strapdown_steps(450.0)
        .into_iter()
        .map(|(fs, z)| (fs, z, 2.5))
        .collect();
    assert_eq!(steps[0].0.dt, 0.0);
    let turn = |dt: f64| FlightStep {
        dt,
        flight: turning(),
        acceleration: [0.8, -1.9],
        from_imu: false,
        // A unit 3 degrees off in azimuth: the large-angle terms and their drive on.
        attitude_error_ref: nalgebra::Vector3::new(0.004, -0.003, 0.05),
        // ... and 60 m/s and 10 mrad off in velocity and latitude.
        velocity_error_ref: nalgebra::Vector3::new(60.0, -25.0, 0.0),
        latitude_error_ref: 0.01,
    };
    for (k, dt) in [0.1, 3.7, 0.1, 0.0, 60.0, 0.1, 0.25, 3600.0, 0.1, 0.1]
        .into_iter()
        .enumerate()
    {
        let gate = match k {
            2 => -1.0,
            _ => 1e9,
        };
        steps.push((turn(dt), [0.05 * k as f64, -0.3], gate));
    }
    // One channel far out: gated on its own.
    steps.push((turn(0.1), [40.0, 0.01], 6.0));
    steps.push((turn(0.1), [0.01, 0.02], 6.0));
    let mut old = ReferenceBank::new(cfg.clone());
    let mut new: Vec<CoupledBank> = layouts()
        .into_iter()
        .map(|l| CoupledBank::with_layout(cfg.clone(), l))
        .collect();
    let n = old.cells.len();
    let (mut worst, mut mixtures) = (0.0_f64, 0);
    let mut gated = 0;
    for (t, (fs, z, gate)) in steps.iter().enumerate() {
        let want = old.step(fs, *z, [0.01; 2], *gate).unwrap();
        gated += want.iter().filter(|c| !c.1).count();
        for bank in &mut new {
            let got = bank.step(fs, *z, [0.01; 2], *gate).unwrap();
            for c in 0..2 {
                assert_eq!(got[c].1, want[c].1, "step {t}: gate");
                worst = worst
                    .max(rel(got[c].0.nu, want[c].0.nu))
                    .max(rel(got[c].0.s, want[c].0.s));
            }
            assert_eq!(bank.selected(0), old.best_f, "step {t}: selected cell");
            for k in 0..n {
                let (x, p, lc, lf) = bank.cell(k);
                let cell = &old.cells[k];
                let mut e = rel(lc, old.lc[k]).max(rel(lf, old.lf[k]));
                for i in 0..N {
                    e = e.max(rel(x[i], cell.x[i]));
                    for j in 0..N {
                        e = e.max(rel(p[(i, j)], cell.p[(i, j)]));
                    }
                }
                assert_eq!(p, p.transpose());
                assert!(e <= 1e-12, "step {t} cell {k}: {e:e}");
                worst = worst.max(e);
            }
            if t % 50 == 0 || t + 20 > steps.len() {
                let (a, b) = (bank.mixture(0), old.mixture());
                let bits = |m: &crate::estimation::coupled::bank::Mixture| -> Vec<u64> {
                    m.x.iter().chain(m.p.iter()).map(|v| v.to_bits()).collect()
                };
                assert_eq!(bits(&a), bits(&b), "step {t}: mixture");
                mixtures += 1;
                assert_eq!(bank.weights(0), old.weights());
                // What the health monitors read of the likelihoods: the GLRs, M6 and
                // the edge test, from the old cells' `L_c`, `L_f`.
                let grid = crate::estimation::surface::Grid {
                    taus: &cfg.grid.taus,
                    sigmas: &cfg.grid.sigmas,
                    nominal: cfg.grid.nominal,
                    interval_chi2: cfg.grid.interval_chi2,
                };
                let ns = cfg.grid.sigmas.len();
                let id = grid.identify(|i, j| old.lc[i * ns + j]);
                let lc_max = old.lc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(bank.glr(0), 2.0 * (lc_max - old.lc[n - 1]));
                assert_eq!(
                    bank.glr_windowed(0),
                    2.0 * (old.lf[old.best_f] - old.lf[n - 1])
                );
                assert_eq!(bank.identify(0), id);
                assert_eq!(
                    bank.edge_test(0, &id),
                    grid.edge_test(|i, j| old.lf[i * ns + j], &id)
                );
            }
            if t % 100 == 99 {
                bank.renormalise();
            }
        }
        if t % 100 == 99 {
            old.renormalise();
        }
    }
    assert!(gated >= 4, "only {gated} gated channels");
    println!(
        "{} layouts, {} steps, {gated} gated channels: worst relative difference {worst:e}, {mixtures} mixtures equal to the bit",
        new.len(),
        steps.len()
    );
}

/// A lane whose covariance has lost definiteness (`S <= 0`) skips the update and is
/// left as it was, the other lanes of its block update as the scalar cell does.
#[test]
fn a_failed_lane_is_left_unchanged() {
    use crate::estimation::coupled::filter::{Block, Row};
    use crate::estimation::coupled::reference::CoupledCell;
    let cfg = grid_config();
    let p0 = crate::estimation::coupled::bank::initial_covariance(&cfg, DEG_PER_HOUR);
    let cells: Vec<CoupledCell> = (0..4)
        .map(|l| {
            let mut p = p0 * (1.0 + l as f64);
            if l == 2 {
                p[(VE, VE)] = -1.0;
            }
            let x = State::from_fn(|i, _| 0.01 * (i + l) as f64);
            CoupledCell::new(x, p, 1.0)
        })
        .collect();
    let mut block = Block::<4>::new(|l| (cells[l].x, cells[l].p, 1.0));
    let row = Row {
        i: VE,
        hi: 1.0,
        j: DT,
        hj: 0.3,
    };
    let (_, _, ok) = block.update(&row, 0.2, 0.01);
    assert_eq!(ok, [true, true, false, true]);
    for (l, cell) in cells.iter().enumerate() {
        let mut cell = cell.clone();
        let r = cell.update(&row, 0.2, 0.01);
        assert_eq!(r.is_ok(), ok[l]);
        assert_eq!(block.lane(l), (cell.x, cell.p), "lane {l}");
    }
}
