//! The crate's layout, checked on its source text: no module imports one that (directly or
//! through others) imports it, and no function outside the tests is longer than
//! [`MAX_FN_LINES`] lines.
//!
//! A module is a file of `src/` (`src/a/b.rs` is `a::b`, `src/a/mod.rs` and `src/a.rs` are
//! `a`). Module `m` depends on module `n` where the code of `m` (comments and string literals
//! removed, test modules included) names a path `crate::n::…`, `super::…` resolved to `n`, or a
//! child `c::…` of `m` (a bare path to a module `m` declares); a path is resolved to the
//! longest module it starts with, and a name the crate root re-exports (`crate::VerifyError`)
//! to the module it comes from. The dependency graph must have no cycle: a module that
//! re-exports its children (`claims/mod.rs`) is never imported by them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The longest a function outside the tests may be (its `fn` line to its closing brace).
const MAX_FN_LINES: usize = 150;

/// `src` with comments and the contents of string and char literals replaced by spaces
/// (newlines kept, so line numbers stay).
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut o = String::with_capacity(src.len());
    let blank = |o: &mut String, ch: char| o.push(if ch == '\n' { '\n' } else { ' ' });
    let mut i = 0;
    while i < c.len() {
        let at = |k: usize| c.get(k).copied().unwrap_or('\0');
        let prev_ident = i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_');
        if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                blank(&mut o, c[i]);
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    o.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    o.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut o, c[i]);
                    i += 1;
                }
            }
        } else if c[i] == 'r' && !prev_ident && (at(i + 1) == '"' || at(i + 1) == '#') {
            // A raw string r"…" or r#"…"# (or an identifier starting with r).
            let mut k = i + 1;
            while at(k) == '#' {
                k += 1;
            }
            if at(k) != '"' {
                o.push(c[i]);
                i += 1;
                continue;
            }
            let hashes = k - i - 1;
            o.push('"');
            i = k + 1;
            while i < c.len() {
                if c[i] == '"' && (0..hashes).all(|h| at(i + 1 + h) == '#') {
                    o.push('"');
                    i += 1 + hashes;
                    break;
                }
                blank(&mut o, c[i]);
                i += 1;
            }
        } else if c[i] == '"' {
            o.push('"');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    blank(&mut o, c[i]);
                    i += 1;
                }
                if i < c.len() {
                    blank(&mut o, c[i]);
                    i += 1;
                }
            }
            o.push('"');
            i += 1;
        } else if c[i] == '\'' && (at(i + 1) == '\\' || at(i + 2) == '\'') {
            // A char literal ('x', '\'', '\u{..}'); otherwise a lifetime.
            o.push('\'');
            i += 1;
            if c[i] == '\\' {
                o.push(' ');
                i += 1;
            }
            while i < c.len() && c[i] != '\'' {
                o.push(' ');
                i += 1;
            }
            o.push('\'');
            i += 1;
        } else {
            o.push(c[i]);
            i += 1;
        }
    }
    o
}

/// One source file: its module path and its code (comments and literals removed).
struct File {
    path: PathBuf,
    module: Vec<String>,
    code: String,
    /// The first line of its `#[cfg(test)] mod tests` (0: none).
    tests_from: usize,
}

fn files(src: &Path) -> Vec<File> {
    let mut out = Vec::new();
    let mut dirs = vec![src.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut module: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if module.last().is_some_and(|m| m == "mod" || m == "lib") {
                    module.pop();
                }
                let text = std::fs::read_to_string(&p).unwrap();
                let code = code_only(&text);
                let lines: Vec<&str> = code.lines().collect();
                let tests_from = lines
                    .iter()
                    .enumerate()
                    .find(|(k, l)| {
                        l.trim() == "#[cfg(test)]"
                            && lines.get(k + 1).is_some_and(|n| n.contains("mod tests"))
                    })
                    .map_or(0, |(k, _)| k + 1);
                out.push(File {
                    path: p,
                    module,
                    code,
                    tests_from,
                });
            }
        }
    }
    out.sort_by(|a, b| a.module.cmp(&b.module));
    out
}

fn ident(c: &[char], mut i: usize) -> (String, usize) {
    let mut s = String::new();
    while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
        s.push(c[i]);
        i += 1;
    }
    (s, i)
}

fn skip_ws(c: &[char], mut i: usize) -> usize {
    while i < c.len() && c[i].is_whitespace() {
        i += 1;
    }
    i
}

/// The paths starting at `c[i]` (after a `crate::`-like prefix): `a::b`, or the members of a
/// `{…}` group, each as its segments.
fn paths(c: &[char], i: usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) -> usize {
    let mut i = skip_ws(c, i);
    if c.get(i) == Some(&'{') {
        i += 1;
        loop {
            i = skip_ws(c, i);
            match c.get(i) {
                Some('}') | None => return i + 1,
                Some(',') => i += 1,
                _ => {
                    let before = i;
                    i = paths(c, i, prefix.clone(), out);
                    // `as alias` and anything else up to the next member.
                    while i < c.len() && c[i] != ',' && c[i] != '}' {
                        i += 1;
                    }
                    if i == before {
                        i += 1;
                    }
                }
            }
        }
    }
    let (name, j) = ident(c, i);
    if name.is_empty() {
        out.push(prefix);
        return i.max(j);
    }
    let mut p = prefix;
    match name.as_str() {
        "super" => {
            p.pop();
        }
        "self" => {}
        _ => p.push(name),
    }
    let k = skip_ws(c, j);
    if c.get(k) == Some(&':') && c.get(k + 1) == Some(&':') {
        paths(c, k + 2, p, out)
    } else {
        out.push(p);
        j
    }
}

/// Every module `file` depends on, with the line of the first reference.
fn dependencies(
    file: &File,
    modules: &BTreeSet<Vec<String>>,
    root_exports: &BTreeMap<String, Vec<String>>,
) -> BTreeMap<Vec<String>, usize> {
    let c: Vec<char> = file.code.chars().collect();
    let line_of = |i: usize| c[..i].iter().filter(|x| **x == '\n').count() + 1;
    let children: Vec<String> = modules
        .iter()
        .filter(|m| m.len() == file.module.len() + 1 && m.starts_with(&file.module))
        .map(|m| m.last().unwrap().clone())
        .collect();
    let mut deps = BTreeMap::new();
    let mut i = 0;
    while i < c.len() {
        let boundary =
            i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_' || c[i - 1] == ':');
        let (word, j) = ident(&c, i);
        if word.is_empty() {
            i += 1;
            continue;
        }
        let after = skip_ws(&c, j);
        let is_path = c.get(after) == Some(&':') && c.get(after + 1) == Some(&':');
        if boundary && is_path {
            let line = line_of(i);
            let in_tests = file.tests_from > 0 && line >= file.tests_from;
            let base: Option<Vec<String>> = match word.as_str() {
                "crate" => Some(Vec::new()),
                // In the test module `super` is the file's own module.
                "super" if in_tests => Some(file.module.clone()),
                "super" => Some(file.module[..file.module.len().saturating_sub(1)].to_vec()),
                w if children.iter().any(|ch| ch == w) => {
                    let mut m = file.module.clone();
                    m.push(w.to_string());
                    Some(m)
                }
                _ => None,
            };
            if let Some(base) = base {
                let start = if word == "crate" || word == "super" {
                    after + 2
                } else {
                    i
                };
                let prefix = if word == "crate" || word == "super" {
                    base
                } else {
                    file.module.clone()
                };
                let mut found = Vec::new();
                let end = paths(&c, start, prefix, &mut found);
                for p in found {
                    let target = (0..=p.len())
                        .rev()
                        .map(|n| p[..n].to_vec())
                        .find(|m| modules.contains(m))
                        .unwrap_or_default();
                    let target = if target.is_empty() {
                        match p.first().and_then(|n| root_exports.get(n)) {
                            Some(m) => m.clone(),
                            None => continue,
                        }
                    } else {
                        target
                    };
                    if target != file.module {
                        deps.entry(target).or_insert(line);
                    }
                }
                i = end.max(j);
                continue;
            }
        }
        i = j;
    }
    deps
}

fn crate_files() -> Vec<File> {
    files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"))
}

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// The dependency graph of the crate's modules (module -> (dependency -> line)).
fn graph(files: &[File]) -> BTreeMap<Vec<String>, BTreeMap<Vec<String>, usize>> {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| f.module.clone()).collect();
    // `pub use a::…::Name;` of the crate root: Name comes from module a.
    let mut root_exports = BTreeMap::new();
    if let Some(lib) = files.iter().find(|f| f.module.is_empty()) {
        for l in lib.code.lines() {
            if let Some(rest) = l.trim().strip_prefix("pub use ") {
                let segs: Vec<String> = rest
                    .trim_end_matches(';')
                    .split("::")
                    .map(|s| s.trim().to_string())
                    .collect();
                if let (Some(first), Some(last)) = (segs.first(), segs.last()) {
                    root_exports.insert(last.clone(), vec![first.clone()]);
                }
            }
        }
    }
    files
        .iter()
        .filter(|f| !f.module.is_empty())
        .map(|f| (f.module.clone(), dependencies(f, &modules, &root_exports)))
        .collect()
}

/// A cycle of `g`, if it has one, as its modules in order.
fn cycle(g: &BTreeMap<Vec<String>, BTreeMap<Vec<String>, usize>>) -> Option<Vec<Vec<String>>> {
    // Colour: 0 unvisited, 1 on the stack, 2 done.
    fn visit(
        m: &Vec<String>,
        g: &BTreeMap<Vec<String>, BTreeMap<Vec<String>, usize>>,
        colour: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        colour.insert(m.clone(), 1);
        stack.push(m.clone());
        for d in g.get(m).into_iter().flat_map(|d| d.keys()) {
            match colour.get(d).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == d).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(d.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(d, g, colour, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        colour.insert(m.clone(), 2);
        None
    }
    let mut colour = BTreeMap::new();
    for m in g.keys() {
        if colour.get(m).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, g, &mut colour, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_module_imports_a_module_that_imports_it() {
    let files = crate_files();
    let g = graph(&files);
    // The checker sees the crate: the claims table depends on the analyses it runs.
    let claims_deps: Vec<String> = g
        .iter()
        .filter(|(m, _)| m.first().is_some_and(|n| n == "claims"))
        .flat_map(|(_, d)| d.keys().map(|k| name(k)))
        .collect();
    assert!(
        claims_deps.iter().any(|d| d == "reduced"),
        "{claims_deps:?}"
    );
    if let Some(c) = cycle(&g) {
        let steps: Vec<String> = c
            .windows(2)
            .map(|w| {
                let file = files.iter().find(|f| f.module == w[0]).unwrap();
                format!(
                    "{} -> {} ({}:{})",
                    name(&w[0]),
                    name(&w[1]),
                    file.path.display(),
                    g[&w[0]][&w[1]]
                )
            })
            .collect();
        panic!("import cycle:\n{}", steps.join("\n"));
    }
}

/// The checker finds a cycle where there is one, through a `{…}` group, `super::` and a bare
/// child path, and ignores comments, strings and a test module's `super::*`.
#[test]
fn the_cycle_check_sees_groups_super_and_child_paths_and_nothing_else() {
    let f = |module: &[&str], text: &str| File {
        path: PathBuf::from(module.join("/")),
        module: module.iter().map(|s| s.to_string()).collect(),
        code: code_only(text),
        tests_from: text
            .lines()
            .position(|l| l.trim() == "#[cfg(test)]")
            .map_or(0, |k| k + 1),
    };
    let lib = f(&[], "pub mod a;\npub use e::Error;\n");
    let a = f(
        &["a"],
        "use crate::{x::Y, b};\n// crate::c::Z\nconst S: &str = \"crate::c\";\nfn g() -> char { '\"' }\n",
    );
    let b = f(&["b"], "fn f() -> crate::Error { todo!() }\n");
    let e = f(&["e"], "use crate::a::T;\n");
    let x = f(
        &["x"],
        "mod k;\nfn f() { k::g() }\n#[cfg(test)]\nmod tests { use super::*; }\n",
    );
    let k = f(&["x", "k"], "pub fn g() { super::super::b::f() }\n");
    let g = graph(&[lib, a, b, e, x, k]);
    let deps = |m: &str| -> Vec<String> {
        let key: Vec<String> = m.split("::").map(str::to_string).collect();
        g[&key].keys().map(|d| name(d)).collect()
    };
    assert_eq!(deps("a"), ["b", "x"]);
    assert_eq!(deps("b"), ["e"]);
    assert_eq!(deps("x"), ["x::k"]);
    assert_eq!(deps("x::k"), ["b"]);
    let c = cycle(&g).expect("a -> b -> e -> a");
    assert_eq!(c.len(), 4, "{c:?}");
    let without: BTreeMap<_, _> = g
        .into_iter()
        .filter(|(m, _)| m != &vec!["e".to_string()])
        .collect();
    assert!(cycle(&without).is_none());
}

/// `(name, first line, lines)` of every function with a body in `code`, before line `until`
/// (0: to the end).
fn functions(code: &str, until: usize) -> Vec<(String, usize, usize)> {
    let c: Vec<char> = code.chars().collect();
    let mut line = 1;
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i] == '\n' {
            line += 1;
        }
        let boundary = i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_');
        if boundary && c[i..].starts_with(&['f', 'n', ' ']) {
            let (fname, _) = ident(&c, skip_ws(&c, i + 3));
            if until > 0 && line >= until {
                break;
            }
            // The body: the first `{` before a `;` (a declaration has none).
            let mut k = i + 3;
            while k < c.len() && c[k] != '{' && c[k] != ';' {
                k += 1;
            }
            if !fname.is_empty() && c.get(k) == Some(&'{') {
                let mut depth = 0;
                let mut end = k;
                while end < c.len() {
                    match c[end] {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    end += 1;
                }
                let lines = c[i..=end.min(c.len() - 1)]
                    .iter()
                    .filter(|x| **x == '\n')
                    .count()
                    + 1;
                out.push((fname, line, lines));
            }
        }
        i += 1;
    }
    out
}

#[test]
fn no_function_outside_the_tests_is_longer_than_the_limit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut sources: Vec<(PathBuf, String, usize)> = crate_files()
        .into_iter()
        .map(|f| (f.path, f.code, f.tests_from))
        .collect();
    for e in std::fs::read_dir(root.join("examples")).unwrap() {
        let p = e.unwrap().path();
        let code = code_only(&std::fs::read_to_string(&p).unwrap());
        sources.push((p, code, 0));
    }
    let mut long = Vec::new();
    let mut seen = 0;
    for (path, code, tests_from) in &sources {
        for (name, line, lines) in functions(code, *tests_from) {
            seen += 1;
            if lines > MAX_FN_LINES {
                long.push(format!(
                    "{}:{line} fn {name}: {lines} lines",
                    path.display()
                ));
            }
        }
    }
    assert!(seen > 200, "only {seen} functions found");
    assert!(
        long.is_empty(),
        "functions longer than {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn function_lengths_are_counted_from_fn_to_its_closing_brace() {
    let code = code_only(
        "fn a() {\n    let s = \"}\";\n}\ntrait T { fn d(&self); }\nfn b() -> u8 { 1 }\n#[cfg(test)]\nmod tests {\n fn c() {}\n}\n",
    );
    assert_eq!(
        functions(&code, 6),
        [("a".to_string(), 1, 3), ("b".to_string(), 5, 1)]
    );
}
