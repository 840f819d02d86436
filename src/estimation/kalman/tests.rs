//! Tests of modules M1-M4: a hand-computed step, typed errors, frozen gains equal to
//! the full recursion, and a property test of the covariance.

mod steps {
    use super::super::*;

    fn key(dt_ns: i64, r: f64) -> StepKey {
        StepKey {
            dt_ns,
            r_bits: r.to_bits(),
        }
    }

    /// phi couples dV to delta with 0.5; Q = 0; P0 = I; r = 1: every number below is
    /// worked by hand.
    #[test]
    fn hand_computed_step() {
        let mut phi = Matrix4::identity();
        phi[(0, 1)] = 0.5;
        let d = Discrete {
            phi,
            qd_accel: Matrix4::zeros(),
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(
            Vector4::new(1.0, 2.0, 0.0, 0.0),
            Matrix4::identity(),
            1.0,
            0.0,
        );
        c.predict(&d, key(1, 1.0), 1.0);
        assert_eq!(*c.x(), Vector4::new(2.0, 2.0, 0.0, 0.0));
        assert_eq!(c.p()[(0, 0)], 1.25);
        assert_eq!(c.p()[(0, 1)], 0.5);
        let (inn, ll) = c.update(3.5).unwrap();
        assert_eq!(inn.nu, 1.5);
        assert_eq!(inn.s, 2.25);
        // K = [5/9, 2/9, 0, 0]
        let x = c.x();
        assert!((x[0] - (2.0 + 1.5 * 5.0 / 9.0)).abs() < 1e-15);
        assert!((x[1] - (2.0 + 1.5 * 2.0 / 9.0)).abs() < 1e-15);
        let p = c.p();
        assert!((p[(0, 0)] - 5.0 / 9.0).abs() < 1e-15);
        assert!((p[(0, 1)] - 2.0 / 9.0).abs() < 1e-15);
        assert!((p[(1, 1)] - 8.0 / 9.0).abs() < 1e-15);
        assert_eq!(p[(2, 2)], 1.0);
        assert_eq!(*p, p.transpose());
        let want = -0.5 * ((2.0 * std::f64::consts::PI * 2.25).ln() + 1.0);
        assert!((ll - want).abs() < 1e-14);
        assert!((inn.log_likelihood() - want).abs() < 1e-14);
    }

    #[test]
    fn non_finite_observation_is_an_error_and_leaves_the_prior() {
        let d = Discrete {
            phi: Matrix4::identity(),
            qd_accel: Matrix4::identity() * 0.1,
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(Vector4::zeros(), Matrix4::identity(), 1.0, 0.0);
        for z in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            c.predict(&d, key(1, 1.0), 1.0);
            let prior = (*c.x(), *c.p());
            assert!(matches!(
                c.update(z),
                Err(KalmanError::BadObservation { .. })
            ));
            assert_eq!((*c.x(), *c.p()), prior);
        }
        let mut c = Cell::new(Vector4::zeros(), Matrix4::identity(), 1.0, 0.0);
        c.predict(&d, key(1, f64::NAN), f64::NAN);
        assert!(matches!(
            c.update(0.0),
            Err(KalmanError::BadVariance { .. })
        ));
        assert!(c.p().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn not_positive_innovation_variance_is_an_error() {
        let d = Discrete {
            phi: Matrix4::identity(),
            qd_accel: Matrix4::zeros(),
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(Vector4::zeros(), Matrix4::zeros(), 1.0, 0.0);
        c.predict(&d, key(1, 0.0), 0.0);
        assert!(matches!(
            c.update(1.0),
            Err(KalmanError::NotPositiveDefinite { .. })
        ));
        assert_eq!(*c.x(), Vector4::zeros());
    }

    /// A frozen cell gives the same estimates as one that keeps propagating P.
    #[test]
    fn frozen_gain_equals_full_recursion() {
        let m = crate::estimation::model::LoopModel::paper();
        let d = m.discretize(360.0, 1.0);
        let p0 = Matrix4::from_diagonal(&Vector4::new(0.09, 0.09, 0.01, 1.0));
        let mut full = Cell::new(Vector4::zeros(), p0, 1.0, 0.0);
        let mut fast = Cell::new(Vector4::zeros(), p0, 1.0, 1e-9);
        let r = 0.01;
        let mut z = 0.0_f64;
        let mut froze_at: Vec<(usize, bool)> = Vec::new();
        for i in 0..60_000 {
            z = 0.999 * z + 0.01 * ((i as f64) * 0.37).sin();
            // A different step now and then thaws the cell.
            let (dt_ns, dd) = if i == 25_000 {
                (2, m.discretize(360.0, 2.0))
            } else {
                (1, d)
            };
            full.predict(&dd, key(dt_ns, r), r);
            fast.predict(&dd, key(dt_ns, r), r);
            if i == 20_000 {
                full.skip_update();
                fast.skip_update();
                continue;
            }
            let a = full.update(z).unwrap();
            let b = fast.update(z).unwrap();
            assert!((a.1 - b.1).abs() < 1e-6, "step {i}: {} vs {}", a.1, b.1);
            if fast.is_frozen() && froze_at.last().is_none_or(|&(_, f)| !f) {
                froze_at.push((i, true));
            } else if !fast.is_frozen() && froze_at.last().is_some_and(|&(_, f)| f) {
                froze_at.push((i, false));
            }
        }
        // Froze, thawed at the skipped update, froze, thawed at the new dt, froze.
        let kinds: Vec<bool> = froze_at.iter().map(|&(_, f)| f).collect();
        assert_eq!(kinds, [true, false, true, false, true], "{froze_at:?}");
        assert!(!full.is_frozen());
        assert!(fast.is_frozen());
        let dx = (full.x() - fast.x()).abs().max();
        assert!(dx < 1e-6, "dx {dx}");
        let dp = (full.p() - fast.p()).abs().max() / full.p().abs().max();
        assert!(dp < 1e-4, "dp {dp}");
    }
}

mod properties {
    use super::super::*;
    use crate::estimation::model::LoopModel;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// For any finite observations, steps and noise levels (and missing samples),
        /// the covariance stays finite, exactly symmetric and positive definite.
        #[test]
        fn covariance_stays_symmetric_positive_definite(
            tau in 10.0f64..100_000.0,
            sigma in 1e-4f64..100.0,
            steps in proptest::collection::vec(
                (1u32..50_000, -1e3f64..1e3, 1e-6f64..10.0, any::<bool>()),
                1..200,
            ),
        ) {
            let m = LoopModel::paper();
            let p0 = initial_covariance(&m, 0.3, 3e-4, sigma * crate::estimation::units::DEG_PER_HOUR);
            let mut cell = Cell::new(Vector4::zeros(), p0, sigma, 1e-9);
            for (dt_ms, z, r, skip) in steps {
                let dt_ns = i64::from(dt_ms) * 1_000_000;
                let d = m.discretize(tau, f64::from(dt_ms) * 1e-3);
                cell.predict(&d, StepKey { dt_ns, r_bits: r.to_bits() }, r);
                if skip {
                    cell.skip_update();
                } else {
                    let (inn, ll) = cell.update(z).unwrap();
                    prop_assert!(inn.s >= r && ll.is_finite());
                }
                let p = cell.p();
                prop_assert!(p.iter().all(|v| v.is_finite()));
                prop_assert_eq!(*p, p.transpose());
                let chol = p.cholesky();
                prop_assert!(chol.is_some(), "not positive definite: {}", p);
                prop_assert!(cell.x().iter().all(|v| v.is_finite()));
            }
        }
    }
}
