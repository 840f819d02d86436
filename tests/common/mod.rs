//! Helpers shared by the integration tests (each test binary compiles its own copy and
//! uses part of it, hence the `dead_code` allowance).
#![allow(dead_code)]

use std::path::PathBuf;

pub mod netns;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch directory `target/test-<binary>/<name>`.
///
/// # Panics
/// When the directory cannot be created (a test set-up failure).
pub fn scratch(name: &str) -> PathBuf {
    let d = root()
        .join("target")
        .join(format!("test-{}", env!("CARGO_CRATE_NAME")))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
    d
}

/// `INS_HEALTH_FULL=1`: the long tests run the figures of `docs/validation.md` (more
/// seeds, units and hours) instead of CI's shorter set.
pub fn full() -> bool {
    std::env::var_os("INS_HEALTH_FULL").is_some()
}

/// `full` seeds (or units) for the documented figures, `ci` in CI.
pub fn seeds(full: usize, ci: usize) -> usize {
    if self::full() { full } else { ci }
}

/// The median (the mean of the two middle values for an even count); NaN when empty.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The smallest `n` with `P(N <= n) >= 0.99` for a Poisson count of mean `mean`.
pub fn poisson_quantile_99(mean: f64) -> u64 {
    let (mut n, mut p, mut cdf) = (0u64, (-mean).exp(), 0.0);
    loop {
        cdf += p;
        if cdf >= 0.99 {
            return n;
        }
        n += 1;
        p *= mean / n as f64;
    }
}

/// The 99 % quantile of the number of successes in `n` trials of probability `p`.
pub fn binomial_quantile_99(n: u64, p: f64) -> u64 {
    use statrs::distribution::{Binomial, DiscreteCDF};
    Binomial::new(p, n)
        .unwrap_or_else(|e| panic!("binomial({n}, {p}): {e}"))
        .inverse_cdf(0.99)
}

/// The ledgers a ledger test runs on: a SQLite file in the scratch directory `name`,
/// and a fresh PostgreSQL database when the tests have a server
/// (`INS_HEALTH_TEST_POSTGRES`, an admin URL from `tests/postgres/start.sh`; required
/// under `CI`, so that the PostgreSQL half cannot be skipped there unseen).
///
/// # Panics
/// When the server cannot create the database, or under `CI` without one.
pub fn ledgers(name: &str) -> Vec<String> {
    let file = scratch(name).join("ledger.sqlite");
    ins_health::ledger::postgres::test_ledgers(
        &file,
        &format!("insh_{}_{name}", env!("CARGO_CRATE_NAME")),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}
