//! Helpers shared by the integration tests (each test binary compiles its own copy and
//! uses part of it, hence the `dead_code` allowance).
#![allow(dead_code)]

use std::path::PathBuf;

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
