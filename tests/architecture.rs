//! ARCHITECTURE.md's layer table is the rule: every `crate::` path in a file of `src/`
//! names only its own layer or a layer its row says it depends on, and the core uses no
//! crate but those the document names. Test code (`tests.rs`, `#[cfg(test)]` items) may
//! reach anywhere.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A layer of the table: its name, the top-level modules its folders hold, and the
/// layers it may use.
#[derive(Debug)]
struct Layer {
    name: String,
    modules: Vec<String>,
    depends_on: Vec<String>,
}

/// The table under "One crate, ... layers" in ARCHITECTURE.md.
fn layers(doc: &str) -> Vec<Layer> {
    let mut out = Vec::new();
    for line in doc.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if cells.len() != 4 || cells[0] == "layer" || cells[0].starts_with("---") {
            continue;
        }
        let modules: Vec<String> = cells[1]
            .split('`')
            .filter_map(|f| f.strip_prefix("src/"))
            .map(|f| f.trim_end_matches('/').trim_end_matches(".rs").to_string())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        if modules.is_empty() {
            continue;
        }
        let depends_on = match cells[3] {
            "-" => Vec::new(),
            d => d.split(',').map(|s| s.trim().to_string()).collect(),
        };
        out.push(Layer {
            name: cells[0].to_string(),
            modules,
            depends_on,
        });
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The production lines of a file: comments, and `#[cfg(test)]` items (to their closing
/// brace), left out.
fn production_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut skipping = false;
    let mut depth = 0i64;
    let mut opened = false;
    for (i, line) in text.lines().enumerate() {
        let code = line.split(" //").next().unwrap_or("");
        let t = code.trim();
        if t.starts_with("//") {
            continue;
        }
        if !skipping && t.starts_with("#[cfg(test)]") {
            skipping = true;
            depth = 0;
            opened = false;
            continue;
        }
        if skipping {
            for c in t.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            // An item without a body (`mod tests;`, `use ...;`) ends at its semicolon.
            if (opened && depth <= 0) || (!opened && t.ends_with(';')) {
                skipping = false;
            }
            continue;
        }
        out.push((i + 1, t.to_string()));
    }
    out
}

/// The top-level modules named by `crate::` paths in a line, `crate::{a::x, b}` included.
fn crate_modules(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(k) = rest.find("crate::") {
        let after = &rest[k + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            let mut depth = 1;
            let mut item = String::new();
            let mut at_start = true;
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    ',' if depth == 1 => at_start = true,
                    c if depth == 1 && at_start && (c.is_alphanumeric() || c == '_') => {
                        item.push(c);
                    }
                    _ => {
                        if !item.is_empty() {
                            out.push(std::mem::take(&mut item));
                        }
                        if depth == 1 && !c.is_whitespace() {
                            at_start = false;
                        }
                    }
                }
            }
            if !item.is_empty() {
                out.push(item);
            }
        } else {
            let name: String = after
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push(name);
            }
        }
        rest = after;
    }
    out
}

#[test]
fn the_parser_reads_paths_groups_and_test_items() {
    assert_eq!(crate_modules("use crate::io::msgs;"), ["io"]);
    assert_eq!(
        crate_modules("use crate::{estimation::x, io::{a, b}, sim};"),
        ["estimation", "io", "sim"]
    );
    assert_eq!(
        crate_modules("let x = crate::params::P::new(crate::sim::S);"),
        ["params", "sim"]
    );
    let lines = production_lines(
        "use crate::a;\n// crate::b\n#[cfg(test)]\nmod tests {\n    use crate::c;\n}\n#[cfg(test)]\nuse crate::d;\nfn f() { crate::e::g() }\n",
    );
    let names: Vec<String> = lines.iter().flat_map(|(_, l)| crate_modules(l)).collect();
    assert_eq!(names, ["a", "e"]);
}

#[test]
fn every_crate_path_follows_the_layer_table() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let table = layers(&doc);
    assert!(table.len() >= 6, "layer table not found: {table:?}");
    let names: BTreeSet<&str> = table.iter().map(|l| l.name.as_str()).collect();
    let layer_of: BTreeMap<&str, &Layer> = table
        .iter()
        .flat_map(|l| l.modules.iter().map(move |m| (m.as_str(), l)))
        .collect();
    // Every top-level module of the crate belongs to a layer of the table.
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).expect("src/lib.rs");
    for m in lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
    {
        assert!(
            layer_of.contains_key(m),
            "src/{m} is in no layer of ARCHITECTURE.md"
        );
    }
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    files.sort();
    let mut wrong = Vec::new();
    let mut used: BTreeSet<(String, String)> = BTreeSet::new();
    for f in &files {
        let rel = f.strip_prefix(root().join("src")).expect("under src");
        let top = rel
            .components()
            .next()
            .map(|c| {
                c.as_os_str()
                    .to_string_lossy()
                    .trim_end_matches(".rs")
                    .to_string()
            })
            .unwrap_or_default();
        let Some(layer) = layer_of.get(top.as_str()) else {
            continue; // lib.rs, main.rs
        };
        if rel.file_name().is_some_and(|n| n == "tests.rs")
            || rel.components().any(|c| c.as_os_str() == "tests")
        {
            continue;
        }
        let allowed: BTreeSet<&str> = if layer.depends_on == ["everything"] {
            names.clone()
        } else {
            for d in &layer.depends_on {
                assert!(
                    names.contains(d.as_str()),
                    "{}: unknown layer {d}",
                    layer.name
                );
            }
            layer.depends_on.iter().map(String::as_str).collect()
        };
        let text = std::fs::read_to_string(f).expect("source file");
        for (n, line) in production_lines(&text) {
            for m in crate_modules(&line) {
                let Some(target) = layer_of.get(m.as_str()) else {
                    continue; // a re-export at the crate root (`crate::Params`)
                };
                if target.name == layer.name {
                    continue;
                }
                used.insert((layer.name.clone(), target.name.clone()));
                if !allowed.contains(target.name.as_str()) {
                    wrong.push(format!(
                        "src/{}:{n}: {} uses {} (`crate::{m}`): {}",
                        rel.display(),
                        layer.name,
                        target.name,
                        line
                    ));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "uses the layer table of ARCHITECTURE.md does not allow:\n{}",
        wrong.join("\n")
    );
    // And the table claims no edge the code does not have (it stays true both ways).
    for l in &table {
        if l.depends_on == ["everything"] {
            continue;
        }
        for d in &l.depends_on {
            assert!(
                used.contains(&(l.name.clone(), d.clone())),
                "ARCHITECTURE.md: {} depends on {d}, but no file of it uses it",
                l.name
            );
        }
    }
}

#[test]
fn the_core_uses_only_the_crates_the_document_names() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    // "the core uses no crate but `a`, `b` and `c`"
    let sentence = doc
        .lines()
        .find(|l| l.contains("the core uses no crate but"))
        .expect("ARCHITECTURE.md names the core's crates");
    let named: BTreeSet<String> = sentence
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    assert!(!named.is_empty());
    let mut files = Vec::new();
    rust_files(&root().join("src/estimation"), &mut files);
    let own = ["crate", "super", "self", "std", "core", "alloc"];
    let mut found = BTreeSet::new();
    let mut wrong = Vec::new();
    for f in &files {
        if f.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(f).expect("source file");
        // Modules declared in the file itself (`mod published { .. }`, `mod align;`).
        let local: BTreeSet<String> = text
            .lines()
            .filter_map(|l| {
                let l = l.trim();
                l.strip_prefix("pub mod ")
                    .or_else(|| l.strip_prefix("pub(crate) mod "))
                    .or_else(|| l.strip_prefix("mod "))
                    .or_else(|| l.strip_prefix("macro_rules! "))
            })
            .map(|l| {
                l.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect()
            })
            .collect();
        for (n, line) in production_lines(&text) {
            for c in &named {
                if line.contains(&format!("{c}::")) {
                    found.insert(c.clone());
                }
            }
            let Some(path) = line
                .strip_prefix("use ")
                .or_else(|| line.strip_prefix("pub use "))
                .or_else(|| line.strip_prefix("pub(crate) use "))
            else {
                continue;
            };
            let krate: String = path
                .trim_start_matches("::")
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            // (an enum's variants, `use Check::{..}`, are not a crate)
            if own.contains(&krate.as_str())
                || krate.is_empty()
                || krate.starts_with(|c: char| c.is_uppercase())
            {
                continue;
            }
            // A `use` of a sibling module brought in by `mod` (use align::...).
            let sibling = f.with_file_name(format!("{krate}.rs")).exists()
                || f.with_extension("").join(format!("{krate}.rs")).exists()
                || f.with_extension("").join(&krate).is_dir();
            if sibling || local.contains(&krate) {
                continue;
            }
            if !named.contains(&krate) {
                let rel = f.strip_prefix(root()).unwrap_or(f);
                wrong.push(format!("{}:{n}: {line}", rel.display()));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "the core uses crates ARCHITECTURE.md does not name:\n{}",
        wrong.join("\n")
    );
    assert_eq!(
        found, named,
        "ARCHITECTURE.md names crates the core does not use"
    );
}
