//! The master's modules import each other without a circle (no module imports one that
//! imports it, directly or through others), read from the sources in `src/`: every
//! `crate::…` and `super::…` path outside comments and `#[cfg(test)]` code, in `use` lines
//! and inline, and a `use child::…` of a module's own submodule, resolved to the longest
//! module the path names (an item of the crate root, such as a re-export, is the module
//! `crate`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Graph = BTreeMap<String, BTreeSet<String>>;

/// The module of a source file under `src/`: `lib.rs` is `crate`, `ssp/mod.rs` is `ssp`,
/// `ssp/read.rs` is `ssp::read`.
fn module_of(rel: &Path) -> String {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|l| l == "mod") {
        parts.pop();
    }
    if parts == ["lib"] {
        return "crate".into();
    }
    parts.join("::")
}

/// The code of a file without comment lines and without what follows its `#[cfg(test)]`
/// (the unit tests, whose `super` is the file itself).
fn code(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            break;
        }
        if !t.starts_with("//") {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The paths written at `s` (after a `crate::`, `super::` or `use `): `a::b::{c, d::e}` gives
/// `a::b::c` and `a::b::d::e`, each as segments.
fn paths_at(s: &str) -> Vec<Vec<String>> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut prefix: Vec<String> = Vec::new();
    let mut rest = s.trim_start();
    loop {
        if let Some(group) = rest.strip_prefix('{') {
            let with_prefix = |p: Vec<String>| prefix.iter().cloned().chain(p).collect();
            return group_items(group)
                .into_iter()
                .flat_map(paths_at)
                .map(with_prefix)
                .collect();
        }
        let end = rest.find(|c: char| !ident(c)).unwrap_or(rest.len());
        if end == 0 {
            return vec![prefix];
        }
        prefix.push(rest[..end].to_string());
        match rest[end..].strip_prefix("::") {
            Some(r) => rest = r.trim_start(),
            None => return vec![prefix],
        }
    }
}

/// The comma-separated items of a `{…}` group, `group` starting after its `{`.
fn group_items(group: &str) -> Vec<&str> {
    let (mut depth, mut start) = (0, 0);
    let mut items = Vec::new();
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                items.push(&group[start..i]);
                break;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&group[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items
        .into_iter()
        .map(str::trim)
        .filter(|i| !i.is_empty())
        .collect()
}

/// The longest module of `modules` that `segments` (a path from the crate root) starts with,
/// else `crate`.
fn resolve(segments: &[String], modules: &BTreeSet<String>) -> String {
    (1..=segments.len())
        .rev()
        .map(|n| segments[..n].join("::"))
        .find(|m| modules.contains(m))
        .unwrap_or_else(|| "crate".into())
}

/// The modules `module`'s code refers to (itself left out).
fn imports(module: &str, code: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let own: Vec<String> = if module == "crate" {
        Vec::new()
    } else {
        module.split("::").map(str::to_string).collect()
    };
    let parent = &own[..own.len().saturating_sub(1)];
    let mut found = BTreeSet::new();
    let starts_path = |at: usize| {
        at == 0
            || !code[..at]
                .chars()
                .next_back()
                .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
    };
    for (base, marker) in [(&[][..], "crate::"), (parent, "super::")] {
        for (at, _) in code.match_indices(marker) {
            if !starts_path(at) {
                continue;
            }
            for p in paths_at(&code[at + marker.len()..]) {
                let full: Vec<String> = base.iter().cloned().chain(p).collect();
                found.insert(resolve(&full, modules));
            }
        }
    }
    // `use child::…` of one of the module's own submodules (a mod.rs re-exporting).
    for (at, _) in code.match_indices("use ") {
        if !starts_path(at) {
            continue;
        }
        for p in paths_at(&code[at + 4..]) {
            let full: Vec<String> = own.iter().cloned().chain(p).collect();
            let m = resolve(&full, modules);
            if m != "crate" && (own.is_empty() || m.starts_with(&format!("{}::", own.join("::")))) {
                found.insert(m);
            }
        }
    }
    found.remove(module);
    found
}

/// A circle of the graph (`a -> b -> … -> a`), if there is one.
fn circle(graph: &Graph) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &Graph,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            let mut c = path[i..].to_vec();
            c.push(m.to_string());
            return Some(c);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for n in graph.get(m).into_iter().flatten() {
            if let Some(c) = visit(n, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|m| visit(m, graph, &mut Vec::new(), &mut done))
}

/// The import graph of the sources `(path under src/, text)`.
fn graph(files: &[(PathBuf, String)]) -> Graph {
    let modules: BTreeSet<String> = files.iter().map(|(p, _)| module_of(p)).collect();
    files
        .iter()
        .map(|(p, text)| {
            let m = module_of(p);
            let i = imports(&m, &code(text), &modules);
            (m, i)
        })
        .collect()
}

fn sources(dir: &Path, under: &Path, out: &mut Vec<(PathBuf, String)>) {
    for e in std::fs::read_dir(dir).expect("read src/") {
        let p = e.expect("entry").path();
        let rel = under.join(p.file_name().expect("name"));
        if p.is_dir() {
            // src/bin holds binaries, not modules of the library.
            if rel != Path::new("bin") {
                sources(&p, &rel, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push((rel, std::fs::read_to_string(&p).expect("read")));
        }
    }
}

#[test]
fn the_master_s_modules_import_each_other_without_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, Path::new(""), &mut files);
    let g = graph(&files);
    // The graph is read, not empty: the edges the layout is built on are found.
    for (from, to) in [
        ("load", "system"),
        ("load", "ssp::read"),
        ("ssp::read", "ssp::common"),
        ("ssp::write", "system"),
        ("check", "system"),
        ("run", "check"),
        ("run", "load"),
        ("ssp", "ssp::read"),
        ("crate", "run"),
    ] {
        assert!(
            g.get(from).is_some_and(|i| i.contains(to)),
            "{from} -> {to} not found: {g:#?}"
        );
    }
    assert!(g["system"].is_empty(), "system imports {:?}", g["system"]);
    if let Some(c) = circle(&g) {
        panic!("import circle: {}\n{g:#?}", c.join(" -> "));
    }
}

/// The check finds a circle where there is one: two modules that import each other (with the
/// wrapped `use` lines, groups, inline paths and `super::` of real code), and a longer one.
#[test]
fn a_circle_is_found() {
    let files = |a: &str, b: &str| {
        vec![
            (
                PathBuf::from("lib.rs"),
                "pub mod a;\npub mod b;\n".to_string(),
            ),
            (PathBuf::from("a/mod.rs"), a.to_string()),
            (PathBuf::from("a/x.rs"), "pub struct X;\n".to_string()),
            (PathBuf::from("b.rs"), b.to_string()),
        ]
    };
    let b_uses_a = "use crate::{\n    a::Y,\n};\n";
    for a in [
        "fn f() -> crate::b::B { todo!() }\n",
        "use super::b::B;\n",
        "use crate::{b::B, a::x};\n",
    ] {
        let g = graph(&files(a, b_uses_a));
        assert!(circle(&g).is_some(), "{a:?}: {g:#?}");
    }
    // A comment and a test module mentioning the other module are no imports.
    let a = "// crate::b::B\nfn f() {}\n#[cfg(test)]\nmod tests { use crate::b::B; }\n";
    let g = graph(&files(a, b_uses_a));
    assert_eq!(circle(&g), None, "{g:#?}");
    assert!(g["b"].contains("a") && g["a"].is_empty(), "{g:#?}");
    // a -> b -> crate -> a: the root's re-export closes a longer circle.
    let g = graph(&[
        (PathBuf::from("lib.rs"), "pub use a::A;\n".to_string()),
        (PathBuf::from("a.rs"), "use crate::b::B;\n".to_string()),
        (PathBuf::from("b.rs"), "use crate::A;\n".to_string()),
    ]);
    let c = circle(&g).expect("a circle through the root");
    assert_eq!(c.len(), 4, "{c:?}");
}
