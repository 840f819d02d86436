//! Tests of modules M5-M6: the grid, the peak, gating, shared and split banks equal to
//! separate ones, and a property test of the outputs.

mod grid {
    use super::super::*;
    use crate::estimation::model::GyroModel;
    use crate::estimation::units::DEG_PER_HOUR;

    pub(crate) fn paper_config(nominal: GyroModel) -> BankConfig {
        BankConfig {
            model: LoopModel::paper(),
            grid: GridConfig {
                nominal,
                taus: log_grid(60.0, 36000.0, 13),
                sigmas: log_grid(0.001 * DEG_PER_HOUR, 10.0 * DEG_PER_HOUR, 17),
                forgetting_time: 3600.0,
                interval_chi2: 5.99,
                weight_floor: 1e-12,
            },
            initial_velocity_sigma: 0.3,
            initial_tilt_sigma: 3e-4,
            gain_freeze_tolerance: 1e-9,
        }
    }

    #[test]
    fn log_grid_hits_its_ends_and_is_geometric() {
        let g = log_grid(60.0, 36000.0, 13);
        assert_eq!(g.len(), 13);
        assert_eq!(g[0], 60.0);
        assert_eq!(g[12], 36000.0);
        let r = g[1] / g[0];
        for w in g.windows(2) {
            assert!((w[1] / w[0] - r).abs() < 1e-12);
        }
    }

    #[test]
    fn parabola_finds_the_peak_of_a_quadratic_in_log() {
        let grid = log_grid(1.0, 1e4, 9);
        let peak: f64 = 37.0;
        let f = |k: usize| -(grid[k].ln() - peak.ln()).powi(2);
        let k = (0..9).max_by(|&a, &b| f(a).total_cmp(&f(b))).unwrap();
        let got = crate::estimation::surface::parabolic_peak(&grid, k, f);
        assert!((got / peak - 1.0).abs() < 1e-12, "{got}");
        assert_eq!(crate::estimation::surface::parabolic_peak(&grid, 0, f), 1.0);
    }

    #[test]
    fn bank_has_the_grid_plus_the_nominal_cell() {
        let bank = Bank::new(paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        }));
        assert_eq!(bank.len(), 13 * 17 + 1);
        let w = bank.weights(0);
        let sum: f64 = w.iter().map(|p| p.1).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert_eq!(bank.glr(0), 0.0);
    }

    /// A unit's prior sets the first mixture weights, fades as `exp(-t / T_f)`, and
    /// once forgotten the weights and the mixture are a plain bank's, to the bit.
    #[test]
    fn a_prior_sets_the_first_weights_and_is_then_forgotten() {
        let cfg = paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        });
        let mut plain = Bank::new(cfg.clone());
        let mut known = Bank::new(cfg);
        let peak = 8 * 17 + 12;
        let surface: Vec<f64> = (0..13 * 17)
            .map(|i| if i == peak { 3.0 } else { -197.0 })
            .collect();
        known.set_mixture_prior(0, &surface);
        let weight_at = |b: &Bank, cell: usize| {
            b.weights(0)
                .iter()
                .find(|p| p.0 == cell)
                .map_or(0.0, |p| p.1)
        };
        assert!(
            weight_at(&known, peak) > 0.999,
            "{}",
            weight_at(&known, peak)
        );
        assert!((weight_at(&plain, peak) - 1.0 / 222.0).abs() < 1e-12);
        assert_eq!(known.mixture_prior_weight(0), 1.0);
        // A prior of another length is ignored.
        let mut other = Bank::new(paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        }));
        other.set_mixture_prior(0, &surface[1..]);
        assert_eq!(other.mixture_prior_weight(0), 0.0);
        // One minute steps, the same observations into both.
        let dt_ns = 60_000_000_000;
        let mut steps = 0;
        while known.mixture_prior_weight(0) > 0.0 {
            let z = 0.01 * (steps as f64 * 0.7).sin();
            plain.step(dt_ns, &[z], 0.01, 6.0).unwrap();
            known.step(dt_ns, &[z], 0.01, 6.0).unwrap();
            steps += 1;
            if steps == 1 {
                let a = known.mixture_prior_weight(0);
                assert!((a - (-60.0_f64 / 3600.0).exp()).abs() < 1e-12, "{a}");
            }
            assert!(steps < 2000, "the prior is never forgotten");
        }
        // exp(-t / 3600 s) < 1e-12 after 27.6 forgetting times: 1658 minutes.
        assert!((1655..=1660).contains(&steps), "{steps}");
        assert_eq!(plain.weights(0), known.weights(0));
        assert_eq!(plain.mixture(0), known.mixture(0));
    }

    #[test]
    fn bad_observations_change_nothing() {
        let mut bank = Bank::new(paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        }));
        bank.step(100_000_000, &[0.01], 0.01, 6.0).unwrap();
        let before = bank.mixture(0);
        for (z, r) in [
            (f64::NAN, 0.01),
            (0.0, f64::INFINITY),
            (1e300, 0.01),
            (0.0, -1.0),
            (0.0, 0.0),
        ] {
            assert!(bank.step(100_000_000, &[z], r, 6.0).is_err());
        }
        assert_eq!(bank.mixture(0), before);
        assert_eq!(bank.steps(), 1);
    }

    #[test]
    fn an_outlier_is_gated_and_only_predicted() {
        let mut bank = Bank::new(paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        }));
        for _ in 0..100 {
            bank.step(100_000_000, &[0.0], 0.01, 6.0).unwrap();
        }
        let glr = bank.glr(0);
        let step = bank.step(100_000_000, &[100.0], 0.01, 6.0).unwrap();
        assert!(matches!(step, BankStep::Gated { selected } if selected[0].normalised() > 6.0));
        assert_eq!(bank.glr(0), glr);
        assert_eq!(bank.steps(), 100);
    }

    /// Forgetting runs on through a gated sample: gating one is the same as not
    /// having it (the forgetting likelihoods, hence the mixture weights, used to keep
    /// the gated step's decay, 1e-6 off in the mixture state).
    #[test]
    fn a_gated_sample_is_a_missing_sample() {
        let cfg = paper_config(GyroModel {
            tau: 3600.0,
            sigma: DEG_PER_HOUR,
        });
        let (mut gated, mut missing) = (Bank::new(cfg.clone()), Bank::new(cfg));
        let z = |k: i32| 0.05 * f64::from(k % 7 - 3);
        for k in 0..200 {
            gated.step(100_000_000, &[z(k)], 0.01, 6.0).unwrap();
            missing.step(100_000_000, &[z(k)], 0.01, 6.0).unwrap();
        }
        let step = gated.step(100_000_000, &[100.0], 0.01, 6.0).unwrap();
        assert!(matches!(step, BankStep::Gated { .. }));
        gated.step(100_000_000, &[0.1], 0.01, 6.0).unwrap();
        missing.step(200_000_000, &[0.1], 0.01, 6.0).unwrap();
        for (a, b) in gated.cells.lf(0).iter().zip(missing.cells.lf(0)) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a:?} {b:?}");
        }
        let ((xa, _), (xb, _)) = (gated.mixture(0), missing.mixture(0));
        assert!((xa - xb).norm() <= 1e-12 * xb.norm(), "{xa} {xb}");
    }
}

mod shared_tests {
    use super::super::*;
    use super::grid::paper_config;
    use crate::estimation::model::GyroModel;
    use crate::estimation::units::DEG_PER_HOUR;

    /// Two channels on shared tracks give bit-identical results to two banks of one
    /// channel each, and so does a bank split half-way.
    #[test]
    fn shared_split_and_single_banks_agree_bitwise() {
        let cfg = paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        });
        let mut shared = Bank::with_columns(cfg.clone(), 2);
        let mut singles = [Bank::new(cfg.clone()), Bank::new(cfg)];
        let mut split: Option<Vec<Bank>> = None;
        // No gating here: the point is equivalence, not outliers.
        const GATE: f64 = 1e9;
        let mut z = [0.0_f64; 2];
        for k in 0..3000 {
            let t = k as f64 * 0.1;
            z = [
                0.99 * z[0] + 0.02 * (t * 0.3).sin(),
                0.98 * z[1] + 0.03 * (t * 0.17).cos(),
            ];
            let dt = if k % 500 == 7 {
                200_000_000
            } else {
                100_000_000
            };
            for (c, b) in singles.iter_mut().enumerate() {
                b.step(dt, &z[c..], 0.01, GATE).unwrap();
            }
            if k == 1500 {
                split = Some(shared.split());
            }
            match &mut split {
                None => assert!(matches!(
                    shared.step(dt, &z, 0.01, GATE).unwrap(),
                    BankStep::Updated { .. }
                )),
                Some(bs) => {
                    for (c, b) in bs.iter_mut().enumerate() {
                        b.step(dt, &z[c..], 0.01, GATE).unwrap();
                    }
                }
            }
        }
        let bs = split.unwrap();
        for c in 0..2 {
            assert_eq!(bs[c].mixture(0), singles[c].mixture(0));
            assert_eq!(bs[c].glr(0), singles[c].glr(0));
            assert_eq!(bs[c].identify(0), singles[c].identify(0));
        }
    }

    #[test]
    fn disagreeing_gates_ask_for_a_split_and_change_nothing() {
        let cfg = paper_config(GyroModel {
            tau: 360.0,
            sigma: 0.01 * DEG_PER_HOUR,
        });
        let mut bank = Bank::with_columns(cfg, 2);
        for _ in 0..50 {
            bank.step(100_000_000, &[0.0, 0.0], 0.01, 6.0).unwrap();
        }
        let before = (bank.mixture(0), bank.mixture(1), bank.steps());
        assert_eq!(
            bank.step(100_000_000, &[0.0, 50.0], 0.01, 6.0).unwrap(),
            BankStep::NeedsSplit
        );
        assert_eq!((bank.mixture(0), bank.mixture(1), bank.steps()), before);
    }
}

mod properties {
    use super::super::*;
    use super::grid::paper_config;
    use crate::estimation::model::GyroModel;
    use crate::estimation::units::DEG_PER_HOUR;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        /// For any finite observations: the mixture weights sum to 1, the mixture
        /// covariance is symmetric positive definite, the identified interval holds the
        /// point estimate, and q lies in its interval.
        #[test]
        fn bank_outputs_are_coherent(
            zs in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 1..120),
            dt_ms in 20u32..5_000,
            gate in 1.0f64..100.0,
        ) {
            let mut bank = Bank::with_columns(
                paper_config(GyroModel { tau: 360.0, sigma: 0.01 * DEG_PER_HOUR }),
                2,
            );
            for (a, b) in zs {
                let step = bank.step(i64::from(dt_ms) * 1_000_000, &[a, b], 0.01, gate).unwrap();
                if step == BankStep::NeedsSplit {
                    let bs = bank.split();
                    prop_assert_eq!(bs.len(), 2);
                    bank = bs.into_iter().next().unwrap();
                }
            }
            for c in 0..bank.columns() {
                let sum: f64 = bank.weights(c).iter().map(|w| w.1).sum();
                prop_assert!((sum - 1.0).abs() < 1e-12);
                let (x, p) = bank.mixture(c);
                prop_assert!(x.iter().all(|v| v.is_finite()));
                prop_assert_eq!(p, p.transpose());
                prop_assert!(p.cholesky().is_some());
                let id = bank.identify(c);
                prop_assert!(id.tau_lo <= id.tau && id.tau <= id.tau_hi);
                prop_assert!(id.sigma_lo <= id.sigma && id.sigma <= id.sigma_hi);
                prop_assert!(id.q_lo <= id.q && id.q <= id.q_hi);
                prop_assert!(bank.glr(c) >= 0.0);
            }
        }
    }
}

mod soa {
    use super::super::reference::RefBank;
    use super::super::*;
    use super::grid::paper_config;
    use crate::estimation::model::GyroModel;
    use crate::estimation::units::DEG_PER_HOUR;

    /// Debug text of a value: `{:?}` of an f64 is its shortest round-trip form, so
    /// equal text means equal bits (and -0.0 differs from 0.0).
    fn bits<T: std::fmt::Debug>(v: &T) -> String {
        format!("{v:?}")
    }

    /// A deterministic observation sequence with what a flight throws at the bank:
    /// a slowly varying error, outliers beyond the gate on one or both channels, steps
    /// of another length, another noise variance.
    fn observation(k: u64, state: &mut [f64; 2]) -> (i64, [f64; 2], f64) {
        let t = k as f64 * 0.1;
        state[0] = 0.995 * state[0] + 0.02 * (t * 0.3).sin() + 1e-3 * ((k * 7919) % 101) as f64;
        state[1] = 0.99 * state[1] + 0.03 * (t * 0.17).cos() - 1e-3 * ((k * 104_729) % 97) as f64;
        let mut z = *state;
        if k % 997 == 500 {
            z = [z[0] + 40.0, z[1] + 40.0];
        }
        let dt = match k % 1500 {
            700 => 250_000_000,
            701..=740 => 50_000_000,
            _ => 100_000_000,
        };
        let r = if (3000..3400).contains(&k) {
            0.04
        } else {
            0.01
        };
        (dt, z, r)
    }

    fn assert_same(a: &Bank, b: &RefBank, k: u64) {
        assert_eq!(a.columns(), b.columns(), "step {k}");
        assert_eq!(a.steps(), b.steps(), "step {k}");
        for c in 0..a.columns() {
            assert_eq!(
                bits(&a.mixture(c)),
                bits(&b.mixture(c)),
                "mixture {c}, step {k}"
            );
            assert_eq!(bits(&a.glr(c)), bits(&b.glr(c)), "glr {c}, step {k}");
            assert_eq!(
                bits(&a.glr_windowed(c)),
                bits(&b.glr_windowed(c)),
                "windowed glr {c}, step {k}"
            );
            if k.is_multiple_of(50) {
                assert_eq!(
                    bits(&a.weights(c)),
                    bits(&b.weights(c)),
                    "weights, step {k}"
                );
                let id = a.identify(c);
                assert_eq!(bits(&id), bits(&b.identify(c)), "identify, step {k}");
                assert_eq!(
                    bits(&a.edge_test(c, &id)),
                    bits(&b.edge_test(c, &id)),
                    "edge test, step {k}"
                );
            }
        }
    }

    /// The bank laid out as arrays equals, bit for bit, the bank as it was (a copy of
    /// the old code in `reference.rs`): shared two-column banks, a split half-way (a
    /// gate that only one channel fails), single banks, gated samples, steps and
    /// noise variances that change, renormalisation, and three freeze tolerances.
    #[test]
    fn soa_equals_reference() {
        let variants = cells::Simd::available();
        for (tolerance, simd) in [1e-8, 0.0, 1e-6]
            .into_iter()
            .flat_map(|t| variants.iter().map(move |&v| (t, v)))
        {
            let mut cfg = paper_config(GyroModel {
                tau: 360.0,
                sigma: 0.01 * DEG_PER_HOUR,
            });
            cfg.gain_freeze_tolerance = tolerance;
            let mut first = Bank::with_columns(cfg.clone(), 2);
            first.set_simd(simd);
            let mut new = vec![first];
            let mut old = vec![RefBank::with_columns(cfg.clone(), 2)];
            let mut state = [0.0; 2];
            for k in 0..6000u64 {
                let (dt, mut z, r) = observation(k, &mut state);
                if k == 4500 {
                    z[1] += 60.0; // only north is an outlier: the bank must split
                }
                if new.len() == 1 {
                    let (a, b) = (new[0].step(dt, &z, r, 6.0), old[0].step(dt, &z, r, 6.0));
                    assert_eq!(bits(&a), bits(&b), "step {k}");
                    if a == Ok(BankStep::NeedsSplit) {
                        new = new[0].split();
                        old = old[0].split();
                    }
                }
                if new.len() == 2 {
                    for c in 0..2 {
                        let a = new[c].step(dt, &z[c..], r, 6.0);
                        let b = old[c].step(dt, &z[c..], r, 6.0);
                        assert_eq!(bits(&a), bits(&b), "column {c} step {k}");
                    }
                }
                if k % 100 == 99 {
                    new.iter_mut().for_each(Bank::renormalise);
                    old.iter_mut().for_each(RefBank::renormalise);
                }
                for (a, b) in new.iter().zip(&old) {
                    assert_same(a, b, k);
                }
            }
            assert_eq!(new.len(), 2, "the split happened");
            assert!(new.iter().all(|b| b.cells.simd == simd));
        }
    }
}
