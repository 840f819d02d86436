//! ARCHITECTURE.md's layer table is the rule: every `crate::` path in a file of `src/`
//! names only its own layer or a layer its row says it depends on, and the core uses no
//! crate but those the document names. Test code (`tests.rs`, `#[cfg(test)]` items) may
//! reach anywhere. The files are read as Rust by `syn` (paths, `use` trees, the tokens
//! of macro calls), so comments and strings never count.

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

/// What the production code of a file names. Items under `#[cfg(test)]` are left out;
/// paths inside macro calls are read from their tokens (`crate :: X`).
#[derive(Default)]
struct Names {
    /// (line, module) of every `crate::module`, in paths and `use` trees.
    crate_modules: Vec<(usize, String)>,
    /// (line, first segment) of every `use` tree that does not start at `crate`.
    use_roots: Vec<(usize, String)>,
    /// The first segment of every other path (which crates a file names at all).
    path_roots: BTreeSet<String>,
    /// Modules and macros the file declares (`mod align;`, `macro_rules! declare`).
    local: BTreeSet<String>,
}

fn is_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg") && a.parse_args::<syn::Ident>().is_ok_and(|i| i == "test")
    })
}

impl<'ast> syn::visit::Visit<'ast> for Names {
    fn visit_item(&mut self, i: &'ast syn::Item) {
        match i {
            syn::Item::Mod(m) => {
                self.local.insert(m.ident.to_string());
            }
            syn::Item::Macro(syn::ItemMacro { ident: Some(m), .. }) => {
                self.local.insert(m.to_string());
            }
            _ => {}
        }
        let attrs = match i {
            syn::Item::Mod(x) => &x.attrs,
            syn::Item::Fn(x) => &x.attrs,
            syn::Item::Use(x) => &x.attrs,
            syn::Item::Impl(x) => &x.attrs,
            syn::Item::Const(x) => &x.attrs,
            syn::Item::Struct(x) => &x.attrs,
            _ => &Vec::new(),
        };
        if !is_test(attrs) {
            syn::visit::visit_item(self, i);
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        let mut segs = p.segments.iter();
        if let Some(first) = segs.next() {
            if first.ident == "crate" {
                if let Some(m) = segs.next() {
                    let line = m.ident.span().start().line;
                    self.crate_modules.push((line, m.ident.to_string()));
                }
            } else {
                self.path_roots.insert(first.ident.to_string());
            }
        }
        syn::visit::visit_path(self, p);
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        let tops: Vec<&syn::UseTree> = match &u.tree {
            syn::UseTree::Group(g) => g.items.iter().collect(),
            t => vec![t],
        };
        for t in tops {
            let (ident, rest) = match t {
                syn::UseTree::Path(p) => (&p.ident, Some(&*p.tree)),
                syn::UseTree::Name(n) => (&n.ident, None),
                syn::UseTree::Rename(r) => (&r.ident, None),
                _ => continue,
            };
            let line = ident.span().start().line;
            if ident == "crate" {
                for m in rest.map(use_heads).unwrap_or_default() {
                    self.crate_modules.push((line, m));
                }
            } else {
                self.use_roots.push((line, ident.to_string()));
                self.path_roots.insert(ident.to_string());
            }
        }
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        use proc_macro2::TokenTree::{Ident, Punct};
        let tokens = flatten(m.tokens.clone());
        for w in tokens.windows(4) {
            if let (Ident(c), Punct(a), Punct(b), Ident(module)) = (&w[0], &w[1], &w[2], &w[3])
                && c == "crate"
                && a.as_char() == ':'
                && b.as_char() == ':'
            {
                let line = module.span().start().line;
                self.crate_modules.push((line, module.to_string()));
            }
        }
        syn::visit::visit_macro(self, m);
    }
}

/// The first names under a `use crate::` tree: `io` of `io::msgs`, each of a group.
fn use_heads(t: &syn::UseTree) -> Vec<String> {
    match t {
        syn::UseTree::Path(p) => vec![p.ident.to_string()],
        syn::UseTree::Name(n) => vec![n.ident.to_string()],
        syn::UseTree::Rename(r) => vec![r.ident.to_string()],
        syn::UseTree::Group(g) => g.items.iter().flat_map(use_heads).collect(),
        syn::UseTree::Glob(_) => Vec::new(),
    }
}

fn flatten(ts: proc_macro2::TokenStream) -> Vec<proc_macro2::TokenTree> {
    let mut out = Vec::new();
    for t in ts {
        match t {
            proc_macro2::TokenTree::Group(g) => out.extend(flatten(g.stream())),
            t => out.push(t),
        }
    }
    out
}

fn read(text: &str) -> Names {
    let file = syn::parse_file(text).unwrap_or_else(|e| panic!("does not parse: {e}"));
    let mut n = Names::default();
    syn::visit::Visit::visit_file(&mut n, &file);
    n
}

#[test]
fn the_reader_sees_paths_groups_macros_and_skips_test_items() {
    let n = read(
        "use crate::a;\n// crate::b\nuse crate::{estimation::x, io::{p, q}};\n#[cfg(test)]\nmod tests {\n    use crate::c;\n}\n#[cfg(test)]\nuse crate::d;\nfn f() { crate::e::g(); println!(\"{}\", crate::h::X); nalgebra::zero(); }\nuse statrs::erf;\n",
    );
    let modules: Vec<&str> = n.crate_modules.iter().map(|(_, m)| m.as_str()).collect();
    assert_eq!(modules, ["a", "estimation", "io", "e", "h"]);
    assert_eq!(n.crate_modules[0].0, 1, "line numbers");
    assert!(n.path_roots.contains("nalgebra"));
    assert_eq!(n.use_roots, [(11, "statrs".to_string())]);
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
        for (n, m) in read(&text).crate_modules {
            let Some(target) = layer_of.get(m.as_str()) else {
                continue; // a re-export at the crate root (`crate::Params`)
            };
            if target.name == layer.name {
                continue;
            }
            used.insert((layer.name.clone(), target.name.clone()));
            if !allowed.contains(target.name.as_str()) {
                wrong.push(format!(
                    "src/{}:{n}: {} uses {} (`crate::{m}`)",
                    rel.display(),
                    layer.name,
                    target.name,
                ));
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
        let n = read(&text);
        found.extend(n.path_roots.intersection(&named).cloned());
        for (line, krate) in &n.use_roots {
            // (an enum's variants, `use Check::{..}`, are not a crate)
            if own.contains(&krate.as_str())
                || krate.starts_with(|c: char| c.is_uppercase())
                || n.local.contains(krate)
            {
                continue;
            }
            // A `use` of a sibling module declared by the parent (`use align::...`).
            let sibling = f.with_file_name(format!("{krate}.rs")).exists()
                || f.with_extension("").join(format!("{krate}.rs")).exists()
                || f.with_extension("").join(krate).is_dir();
            if !sibling && !named.contains(krate) {
                let rel = f.strip_prefix(root()).unwrap_or(f);
                wrong.push(format!("{}:{line}: use {krate}", rel.display()));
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
