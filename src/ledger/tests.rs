use super::*;
use crate::estimation::params::EstimatorParams;

fn grid() -> GridDef {
    GridDef::from_params(&EstimatorParams::paper())
}

/// A quadratic surface in (ln tau, ln sigma) peaking at `(tau, sigma)` with
/// curvature `k` per ln-unit squared (a flight's worth of information).
fn surface(g: &GridDef, tau: f64, sigma: f64, k: f64) -> Vec<f64> {
    let (taus, sigmas) = (g.taus(), g.sigmas());
    taus.iter()
        .flat_map(|t| {
            sigmas.iter().map(move |s| {
                let (a, b) = ((t / tau).ln(), (s / sigma).ln());
                -0.5 * k * (a * a + b * b)
            })
        })
        .collect()
}

fn flight(id: &str, start_ns: i64, s: Vec<f64>) -> FlightRecord {
    let g = grid();
    let ident = g.identify(&s).unwrap_or_else(|| panic!("identify"));
    FlightRecord {
        hardware_id: "unit-1".into(),
        flight_id: id.into(),
        start_ns,
        end_ns: start_ns + 1,
        aid_hours: 6.0,
        grid: g,
        channels: CHANNELS
            .iter()
            .map(|c| ChannelRecord {
                channel: (*c).into(),
                surface: s.clone(),
                identification: ident,
                flags: serde_json::json!({"model_mismatch": false}),
                alarms: serde_json::json!({}),
            })
            .collect(),
        counters: serde_json::json!({"resets": 0}),
        software_version: "test".into(),
        params_digest: "d".into(),
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ins-health-ledger-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    dir.join("ledger.sqlite")
}

/// The test's ledgers: a SQLite file, and a PostgreSQL database when the tests have a
/// server (`INS_HEALTH_TEST_POSTGRES`; required under `CI`).
fn ledgers(name: &str) -> Vec<String> {
    postgres::test_ledgers(&tmp(name), &format!("insh_unit_{name}"))
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn flights_round_trip_and_a_flight_written_twice_is_stored_once() {
    for location in ledgers("roundtrip") {
        let g = grid();
        let mut l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        let a = flight("a", 10, surface(&g, 3600.0, 4.8e-6, 2.0));
        let b = flight("b", 20, surface(&g, 1800.0, 4.8e-6, 2.0));
        l.write_flight(&b).unwrap_or_else(|e| panic!("{e}"));
        l.write_flight(&a).unwrap_or_else(|e| panic!("{e}"));
        l.write_flight(&a).unwrap_or_else(|e| panic!("{e}"));
        let got = l.flights("unit-1").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(got.len(), 2, "{location}");
        assert_eq!(got[0], a, "{location}: in start order, field for field");
        assert_eq!(got[1].flight_id, "b");
        assert_eq!(l.units().unwrap_or_default(), vec!["unit-1".to_string()]);
        assert!(l.flights("other").unwrap_or_default().is_empty());
        assert_eq!(l.integrity_check().unwrap_or_default(), "ok", "{location}");
    }
}

#[test]
fn an_older_ledger_is_migrated_and_a_newer_one_refused() {
    for location in ledgers("versions") {
        {
            let l = Ledger::open_at_version(&location, 1).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(l.schema_version().unwrap_or(-1), 1, "{location}");
        }
        let mut l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            l.schema_version().unwrap_or(-1),
            SCHEMA_VERSION,
            "{location}"
        );
        let g = grid();
        let a = flight("a", 1, surface(&g, 3600.0, 4.8e-6, 1.0));
        l.write_flight(&a).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(l.flights("unit-1").unwrap_or_default(), vec![a.clone()]);
        l.force_schema_version(99).unwrap_or_else(|e| panic!("{e}"));
        drop(l);
        let err = Ledger::open(&location).map(|_| ()).unwrap_err();
        assert!(matches!(err, LedgerError::Newer { found: 99, .. }), "{err}");
        assert!(err.to_string().contains("newer"), "{err}");
        // Refused without a change: a second open finds version 99 again.
        let again = Ledger::open(&location).map(|_| ()).unwrap_err();
        assert!(
            matches!(again, LedgerError::Newer { found: 99, .. }),
            "{again}"
        );
    }
}

/// The node runs its pipeline inside a Tokio runtime; the PostgreSQL client (which
/// drives a runtime of its own) is on its own thread, so a ledger works there too.
#[test]
fn a_ledger_works_inside_an_async_runtime() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    for location in ledgers("async") {
        rt.block_on(async {
            let mut l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
            let a = flight("a", 1, surface(&grid(), 3600.0, 4.8e-6, 1.0));
            l.write_flight(&a).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                l.flights("unit-1").unwrap_or_default(),
                vec![a],
                "{location}"
            );
        });
    }
}

/// A fleet's server restarted, or the session cut (here `pg_terminate_backend` from
/// another session): the next call reconnects and the ledger goes on.
#[test]
fn a_cut_connection_is_reconnected() {
    for location in ledgers("reconnect")
        .into_iter()
        .filter(|l| is_postgres_url(l))
    {
        let g = grid();
        let mut l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        let a = flight("a", 1, surface(&g, 3600.0, 4.8e-6, 1.0));
        l.write_flight(&a).unwrap_or_else(|e| panic!("{e}"));
        let url = location.clone();
        let cut = std::thread::spawn(move || -> Result<i64, ::postgres::Error> {
            let mut c = ::postgres::Client::connect(&url, ::postgres::NoTls)?;
            c.query_one(
                "SELECT count(*) FROM (SELECT pg_terminate_backend(pid) FROM pg_stat_activity
                 WHERE datname = current_database() AND pid <> pg_backend_pid()) t",
                &[],
            )?
            .try_get(0)
        })
        .join()
        .unwrap_or_else(|_| panic!("the cutting session panicked"))
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cut, 1, "the ledger's session was cut");
        let b = flight("b", 2, surface(&g, 1800.0, 4.8e-6, 1.0));
        l.write_flight(&b)
            .unwrap_or_else(|e| panic!("after the cut: {e}"));
        assert_eq!(l.flights("unit-1").unwrap_or_default(), vec![a, b]);
    }
}

#[test]
fn a_corrupt_file_is_a_clear_error() {
    let path = tmp("corrupt");
    std::fs::write(&path, vec![0x5a_u8; 8192]).unwrap_or_else(|e| panic!("{e}"));
    let err = Ledger::open(&path).map(|_| ()).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("ledger.sqlite") && text.contains("not a database"),
        "{text}"
    );
}

#[test]
fn a_server_that_is_not_there_or_a_bad_url_is_a_clear_error() {
    // Port 1 on loopback: refused at once (nothing listens there).
    let err = Ledger::open("postgresql://ins:secret@127.0.0.1:1/fleet")
        .map(|_| ())
        .unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, LedgerError::Postgres { .. }), "{text}");
    assert!(text.contains("127.0.0.1:1"), "{text}");
    assert!(
        !text.contains("secret"),
        "the password is not shown: {text}"
    );
    let err = Ledger::open("postgresql://ins@127.0.0.1:1/fleet?sslmode=require")
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains("TLS"), "{err}");
    let err = Ledger::open("postgresql://ins@127.0.0.1:notaport/fleet")
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains("bad URL"), "{err}");
    assert_eq!(
        postgres::redact("postgresql://u:p@h:5432/db?x=1"),
        "postgresql://u:***@h:5432/db?x=1"
    );
    assert_eq!(postgres::redact("postgres://u@h/db"), "postgres://u@h/db");
}

#[test]
fn the_combination_is_the_sum_and_another_grid_is_skipped() {
    let g = grid();
    // Two flights peaking apart: the sum peaks between them, and is sharper.
    let a = flight("a", 1, surface(&g, 2000.0, 4.8e-6, 1.0));
    let b = flight("b", 2, surface(&g, 6000.0, 4.8e-6, 1.0));
    let mut c = flight("c", 3, surface(&g, 600.0, 4.8e-6, 1.0));
    c.grid.tau_max *= 2.0;
    let one = combine(std::slice::from_ref(&a), "east", &g, 0.0).unwrap_or_else(|| panic!());
    let both = combine(&[a.clone(), b.clone(), c], "east", &g, 0.0).unwrap_or_else(|| panic!());
    assert_eq!(both.flights, 2);
    assert_eq!(both.hours, 12.0);
    assert_eq!(both.skipped.len(), 1);
    assert_eq!(both.skipped[0].flight_id, "c");
    let mid = (2000.0_f64 * 6000.0).sqrt();
    assert!(
        (both.identification.tau / mid).ln().abs() < 0.2,
        "{:?}",
        both.identification
    );
    let width = |i: &Identification| (i.sigma_hi / i.sigma_lo).ln();
    assert!(width(&both.identification) < width(&one.identification));
    // With a short half-life the later flight dominates.
    let recent = combine(&[a, b], "east", &g, 0.5).unwrap_or_else(|| panic!());
    assert!(
        recent.identification.tau > 4000.0,
        "{:?}",
        recent.identification
    );
    assert!(combine(&[], "east", &g, 0.0).is_none());
}

/// On a parabolic surface the interval is the exact profile crossing, between cells:
/// `+-sqrt(chi2 / k)` in ln, so it narrows as `1/sqrt(k)` (k: the hours of evidence)
/// below a cell's width, where the cells' padded box would stop.
#[test]
fn the_combined_interval_is_continuous_and_narrows_as_one_over_root_hours() {
    let g = grid();
    let (tau, sigma) = (3000.0, 5.3e-6);
    let mut widths = vec![];
    for k in [4.0, 16.0, 64.0, 256.0] {
        let id = g
            .identify(&surface(&g, tau, sigma, k))
            .unwrap_or_else(|| panic!("identify"));
        let half = (g.interval_chi2 / k).sqrt();
        for (lo, hi, truth, name) in [
            (id.tau_lo, id.tau_hi, tau, "tau"),
            (id.sigma_lo, id.sigma_hi, sigma, "sigma"),
        ] {
            let (l, h) = ((lo / truth).ln(), (hi / truth).ln());
            assert!(
                (l + half).abs() < 0.02 * half && (h - half).abs() < 0.02 * half,
                "k {k}: {name} interval ln [{l:.4}, {h:.4}] against +-{half:.4}"
            );
        }
        widths.push((id.tau_hi / id.tau_lo).ln());
    }
    for w in widths.windows(2) {
        assert!((w[1] / w[0] - 0.5).abs() < 0.02, "{widths:?}");
    }
}

#[test]
fn the_trend_test_flags_the_flight_that_changed() {
    let g = grid();
    // Information of a 6 h flight: sharp enough that a factor 2 in sigma is seen.
    let k = 60.0;
    let mut flights: Vec<FlightRecord> = (0..4)
        .map(|i| flight(&format!("f{i}"), i, surface(&g, 3600.0, 4.8e-6, k)))
        .collect();
    let stable = trend(&flights, "east", 1e-3);
    assert_eq!(stable.changed_at, None, "{stable:?}");
    assert_eq!(stable.tests.len(), 3);
    flights.push(flight("f4", 4, surface(&g, 3600.0, 9.6e-6, k)));
    flights.push(flight("f5", 5, surface(&g, 3600.0, 9.6e-6, k)));
    let changed = trend(&flights, "east", 1e-3);
    assert_eq!(changed.changed_at.as_deref(), Some("f4"), "{changed:?}");
    assert!(changed.tests[3].statistic > changed.tests[3].threshold);
    // The threshold: chi-square(2) at 0.006.
    assert!((trend_threshold(1e-3, 6.0) - 10.23).abs() < 0.01);
}

/// The live unit (the other flights' history with the flight in progress) is what the
/// ledger gives once the flight is written: the combination of all of them, aged by
/// the half-life, and the trend test of the last flight; with no other flight, the
/// flight alone and no trend.
#[test]
fn the_live_unit_equals_the_ledger_with_the_flight_written() {
    let g = grid();
    let k = 60.0;
    let mut flights: Vec<FlightRecord> = (0..4)
        .map(|i| flight(&format!("f{i}"), i, surface(&g, 3600.0, 4.8e-6, k)))
        .collect();
    let now = flight("f4", 4, surface(&g, 1800.0, 9.6e-6, k));
    for half_life in [0.0, 10.0] {
        let h = History::of(&flights, "east", &g, half_life);
        let live = h
            .with_flight(&now.channels[0].surface, now.aid_hours, 1e-3)
            .unwrap_or_else(|| panic!("no unit"));
        let mut all = flights.clone();
        all.push(now.clone());
        let c = combine(&all, "east", &g, half_life).unwrap_or_else(|| panic!("combine"));
        let t = trend(&all, "east", 1e-3);
        let last = t.tests.last().unwrap_or_else(|| panic!("no test"));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300);
        let (a, b) = (live.identification, c.identification);
        for (x, y, name) in [
            (a.tau, b.tau, "tau"),
            (a.tau_lo, b.tau_lo, "tau_lo"),
            (a.sigma_hi, b.sigma_hi, "sigma_hi"),
            (a.q, b.q, "q"),
            (live.trend_statistic, last.statistic, "trend"),
            (live.trend_threshold, last.threshold, "threshold"),
            (live.hours, c.hours, "hours"),
        ] {
            assert!(
                close(x, y),
                "half-life {half_life}: {name} {x} live, {y} ledger"
            );
        }
        assert_eq!(live.flights, 4);
        assert!(live.drift_model_changed(), "{live:?}");
    }
    // No other flight: the flight alone.
    let none = History::of(&[], "east", &g, 0.0);
    assert!(none.combined().is_none());
    let alone = none
        .with_flight(&now.channels[0].surface, 6.0, 1e-3)
        .unwrap_or_else(|| panic!("no unit"));
    assert_eq!(
        alone.identification,
        g.identify(&now.channels[0].surface)
            .unwrap_or_else(|| panic!("identify"))
    );
    assert_eq!((alone.flights, alone.trend_statistic), (0, 0.0));
    assert!(!alone.drift_model_changed());
    // Not on the grid, or no evidence: nothing.
    assert_eq!(none.with_flight(&[0.0; 3], 1.0, 1e-3), None);
    flights.truncate(1);
    let h = History::of(&flights, "east", &g, 0.0);
    assert_eq!(h.with_flight(&vec![f64::NAN; g.cells()], 1.0, 1e-3), None);
}

/// `load_prior` puts the unit into the estimator's mixture as well as its
/// identification, for both error models (the coupled model's one bank takes it too).
#[test]
fn a_loaded_prior_starts_the_mixture() {
    for params in [EstimatorParams::paper(), EstimatorParams::default()] {
        let g = GridDef::from_params(&params);
        let s = surface(
            &g,
            3600.0,
            1.0 * crate::estimation::units::DEG_PER_HOUR,
            40.0,
        );
        let flights = vec![flight("f1", 1, s)];
        let mut est = Estimator::new(&params);
        assert_eq!(est.mixture_prior_weight(0), 0.0);
        let loaded = load_prior(&flights, &mut est, None, 0.0);
        assert!(
            loaded.iter().all(|h| h.combined().is_some()),
            "{:?}",
            params.error_model
        );
        for k in 0..2 {
            assert_eq!(est.mixture_prior_weight(k), 1.0, "{:?}", params.error_model);
        }
        // The flight replayed again is not its own prior.
        let mut again = Estimator::new(&params);
        let _ = load_prior(&flights, &mut again, Some("f1"), 0.0);
        assert_eq!(again.mixture_prior_weight(0), 0.0);
    }
}
