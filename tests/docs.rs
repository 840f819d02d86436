//! The documents stay true to the code: the parameter table is the code's, the
//! shipped parameters file holds the defaults, the results page is what its JSON says,
//! and `.ci/run` runs the README's main command as written.

use std::path::Path;

use ins_health::params::{Params, parameter_markdown};

fn read(rel: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `docs/results.md` is the rendering of `docs/results/*.json`, and the generator
/// script runs the evaluations the page names.
#[test]
fn results_page_is_generated_from_the_committed_json() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/results");
    let page = ins_health::app::results::render(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        read("docs/results.md"),
        page,
        "docs/results.md is stale: run `bash docs/results/generate.sh` (or only its last \
         step, `cargo run --release --example results > docs/results.md`)"
    );
    for s in ins_health::app::results::SOURCES {
        assert!(page.contains(s.args), "{} is not on the page", s.args);
    }
    assert!(
        read("README.md").contains("docs/results.md"),
        "the README links the results"
    );
}

#[test]
fn parameter_table_equals_the_code() {
    let readme = read("docs/parameters.md");
    let (begin, end) = ("<!-- params:begin -->\n", "<!-- params:end -->");
    let start = readme
        .find(begin)
        .expect("docs/parameters.md has the params:begin marker")
        + begin.len();
    let stop = readme[start..]
        .find(end)
        .expect("docs/parameters.md has the params:end marker")
        + start;
    assert_eq!(
        &readme[start..stop],
        parameter_markdown(),
        "docs/parameters.md is stale: replace its table with `cargo run -- params --markdown`"
    );
}

#[test]
fn shipped_config_is_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/ins_health.yaml");
    let p = Params::from_yaml_file(&path, "ins_health").expect("config/ins_health.yaml loads");
    assert_eq!(p, Params::default());
}

/// The README's two commands: the main job (the first `cargo run` line of its first
/// `sh` block) and `bash .ci/run`; `.ci/run` runs every command of the main job's line.
#[test]
fn readme_shows_the_two_commands_and_ci_runs_the_main_one() {
    let readme = read("README.md");
    let block = readme
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("README has a sh block");
    let main = block
        .lines()
        .find(|l| l.starts_with("cargo run --release -- "))
        .expect("the main job is a cargo run line");
    assert!(block.lines().any(|l| l == "bash .ci/run"), "{block}");
    assert!(
        main.contains("replay bags/strapdown_20min"),
        "the main job replays the shipped strapdown flight: {main}"
    );
    let ci = read(".ci/run");
    for cmd in main.split(" && ") {
        let args = cmd
            .strip_prefix("cargo run --release -- ")
            .unwrap_or_else(|| panic!("not a cargo run: {cmd}"));
        let want = format!("cargo run --release --locked -- {args}");
        assert!(ci.contains(&want), ".ci/run does not run `{want}`");
    }
}

/// The README stays a newcomer's page: at most 250 lines (validation tables and
/// measurement history live in docs/).
#[test]
fn readme_is_a_newcomers_page() {
    let n = read("README.md").lines().count();
    assert!(n <= 250, "README.md has {n} lines; move detail to docs/");
}

/// The product names no issues of the team's tracker ("issue 16", "issue #16"): a
/// reader of the code, the docs or a parameters file has no tracker to look them up in.
#[test]
fn the_product_names_no_issues() {
    let mut found = Vec::new();
    let mut stack: Vec<std::path::PathBuf> = [
        "README.md",
        "ARCHITECTURE.md",
        "RELIABILITY.md",
        "docs",
        "config",
        "src",
        "msg",
        "launch",
    ]
    .iter()
    .map(|p| Path::new(env!("CARGO_MANIFEST_DIR")).join(p))
    .collect();
    while let Some(p) = stack.pop() {
        if p.is_dir() {
            for e in std::fs::read_dir(&p).expect("readable directory") {
                stack.push(e.expect("directory entry").path());
            }
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&p) else {
            continue; // not text (figures)
        };
        let lower = text.to_ascii_lowercase();
        let words: Vec<&str> = lower.split_whitespace().collect();
        for w in words.windows(2) {
            let number = w[1].trim_start_matches('#');
            if w[0].trim_start_matches('(') == "issue"
                && number.starts_with(|c: char| c.is_ascii_digit())
            {
                found.push(format!("{}: {} {}", p.display(), w[0], w[1]));
            }
        }
    }
    assert!(found.is_empty(), "issue numbers in the product: {found:#?}");
}
