//! The README stays true to the code: its parameter table is the code's, and the
//! shipped parameters file holds the defaults.

use std::path::Path;

use ins_health::params::{Params, parameter_markdown};

fn read(rel: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn readme_parameter_table_equals_the_code() {
    let readme = read("README.md");
    let (begin, end) = ("<!-- params:begin -->\n", "<!-- params:end -->");
    let start = readme
        .find(begin)
        .expect("README has the params:begin marker")
        + begin.len();
    let stop = readme[start..]
        .find(end)
        .expect("README has the params:end marker")
        + start;
    assert_eq!(
        &readme[start..stop],
        parameter_markdown(),
        "README parameter table is stale: replace it with `cargo run -- params --markdown`"
    );
}

#[test]
fn shipped_config_is_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/ins_health.yaml");
    let p = Params::from_yaml_file(&path, "ins_health").expect("config/ins_health.yaml loads");
    assert_eq!(p, Params::default());
}

#[test]
fn readme_shows_the_two_commands() {
    let readme = read("README.md");
    assert!(
        readme.contains("cargo run --release -- evaluate --scenario paper --hours 8 --runs 10")
    );
    assert!(readme.contains("bash .ci/run"));
}
