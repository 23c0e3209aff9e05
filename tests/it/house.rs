//! The rules of the house, checked on the source tree so that they stay true:
//!
//! - no circle of files: within a crate, the files' imports (`crate::…`, `super::…`, `self::…`
//!   and a declared child module's path) point one way; a folder's `mod.rs` (or the crate's
//!   `lib.rs`) may use its files, its files never import from it;
//! - no file over [`MAX_LINES`] lines of code outside its tests (the `#[cfg(test)]` module at its
//!   end does not count);
//! - no issue number cited in source or tests: history belongs in git and the CHANGELOG.

use proc_macro2::{Delimiter, TokenStream, TokenTree};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The most lines a source file may have before its tests.
const MAX_LINES: usize = 800;

/// The crates' source folders, from the workspace root.
const CRATES: &[&str] = &[
    "runtime/src",
    "codegen/src",
    "models/src",
    "test-models/src",
    "driver/src",
    "cli/src",
    "studies/src",
    "macros/src",
    "src",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file below `src` (`simulate/monitor.rs` → `["simulate", "monitor"]`,
/// `lib.rs` → `[]`), and whether it is a folder's own file (`mod.rs`, `lib.rs`, `main.rs`).
fn module_of(src: &Path, file: &Path) -> (Vec<String>, bool) {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> =
        rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    let own = matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main"));
    if own {
        parts.pop();
    }
    (parts, own)
}

/// The text of a file up to its test module (`mod tests {` and the attributes before it, such
/// as `#[cfg(test)]`): the tests inside a file do not count.
fn before_tests(text: &str) -> &str {
    let Some(i) = text.find("\nmod tests {") else { return text };
    let mut end = i;
    // Back over the attribute lines (`#[cfg(test)]`, `#[cfg(all(test, …))]`) above it.
    while let Some(j) = text[..end].rfind('\n') {
        if text[j + 1..end].trim_start().starts_with("#[") {
            end = j;
        } else {
            break;
        }
    }
    &text[..end]
}

/// Every path a file names that starts at `crate`, `super`, `self` or one of `children`, as its
/// segments (a `use` group `a::{b, c::d}` gives `a::b` and `a::c::d`).
fn paths(tokens: TokenStream, children: &BTreeSet<String>, out: &mut Vec<Vec<String>>) {
    let tokens: Vec<TokenTree> = tokens.into_iter().collect();
    let mut i = 0;
    while i < tokens.len() {
        // An inline module (`mod tests { … }`) has paths of its own scope: not the file's.
        if let (TokenTree::Ident(m), Some(TokenTree::Ident(_)), Some(TokenTree::Group(g))) =
            (&tokens[i], tokens.get(i + 1), tokens.get(i + 2))
        {
            if m == "mod" && g.delimiter() == Delimiter::Brace {
                i += 3;
                continue;
            }
        }
        match &tokens[i] {
            TokenTree::Group(g) => paths(g.stream(), children, out),
            TokenTree::Ident(id) => {
                let first = id.to_string();
                let starts = matches!(first.as_str(), "crate" | "super" | "self")
                    || children.contains(&first);
                let after_colon =
                    i >= 1 && matches!(&tokens[i - 1], TokenTree::Punct(p) if p.as_char() == ':');
                if starts && !after_colon && is_path_sep(&tokens, i + 1) {
                    let (end, found) = path_at(&tokens, i);
                    out.extend(found);
                    i = end;
                    continue;
                }
            }
            _ => {}
        }
        i += 1;
    }
}

fn is_path_sep(tokens: &[TokenTree], i: usize) -> bool {
    matches!((tokens.get(i), tokens.get(i + 1)),
        (Some(TokenTree::Punct(a)), Some(TokenTree::Punct(b))) if a.as_char() == ':' && b.as_char() == ':')
}

/// The path starting at `tokens[i]` (an identifier followed by `::`): its expansions, and the
/// index after it.
fn path_at(tokens: &[TokenTree], mut i: usize) -> (usize, Vec<Vec<String>>) {
    let mut prefix = Vec::new();
    loop {
        match tokens.get(i) {
            Some(TokenTree::Ident(id)) => {
                prefix.push(id.to_string());
                i += 1;
                if is_path_sep(tokens, i) {
                    i += 2;
                    continue;
                }
                return (i, vec![prefix]);
            }
            Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Brace => {
                let mut all = Vec::new();
                for item in split_commas(g.stream()) {
                    if item.is_empty() {
                        continue;
                    }
                    let (_, found) = path_at(&item, 0);
                    for tail in found {
                        let tail: Vec<String> = tail.into_iter().filter(|s| s != "self").collect();
                        all.push(prefix.iter().cloned().chain(tail).collect());
                    }
                }
                return (i + 1, all);
            }
            _ => return (i, vec![prefix]),
        }
    }
}

fn split_commas(stream: TokenStream) -> Vec<Vec<TokenTree>> {
    let mut items = vec![Vec::new()];
    for t in stream {
        match &t {
            TokenTree::Punct(p) if p.as_char() == ',' => items.push(Vec::new()),
            _ => items.last_mut().unwrap().push(t),
        }
    }
    items
}

/// The child modules a file declares (`mod name;`, `pub mod name;`).
fn declared_children(tokens: TokenStream) -> BTreeSet<String> {
    let tokens: Vec<TokenTree> = tokens.into_iter().collect();
    let mut out = BTreeSet::new();
    for w in tokens.windows(3) {
        if let (TokenTree::Ident(m), TokenTree::Ident(name), TokenTree::Punct(semi)) =
            (&w[0], &w[1], &w[2])
        {
            if m == "mod" && semi.as_char() == ';' {
                out.insert(name.to_string());
            }
        }
    }
    out
}

/// The files of one crate that import each other in a circle, each circle as its files.
fn circles(src: &Path) -> Vec<Vec<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeMap<Vec<String>, (PathBuf, bool)> = files
        .iter()
        .map(|f| {
            let (m, own) = module_of(src, f);
            (m, (f.clone(), own))
        })
        .collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, (file, own)) in &modules {
        let text = std::fs::read_to_string(file).unwrap();
        let tokens = TokenStream::from_str(before_tests(&text))
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let children = declared_children(tokens.clone());
        let mut found = Vec::new();
        paths(tokens, &children, &mut found);
        // `super` of a folder's own file is the folder's parent; of any other file, its folder.
        let parent: Vec<String> = m[..m.len().saturating_sub(1)].to_vec();
        let _ = own;
        for p in found {
            let mut target: Vec<String> = match p[0].as_str() {
                "crate" => Vec::new(),
                "self" => m.clone(),
                "super" => parent.clone(),
                _ => m.clone(),
            };
            let rest = if children.contains(&p[0]) { &p[..] } else { &p[1..] };
            let mut rest = rest.iter().peekable();
            while rest.peek().is_some_and(|s| *s == "super") {
                target.pop();
                rest.next();
            }
            target.extend(rest.cloned());
            // The longest prefix that is a module of the crate.
            while !target.is_empty() && !modules.contains_key(&target) {
                target.pop();
            }
            if target != *m {
                edges.entry(m.clone()).or_default().insert(target);
            }
        }
    }
    strongly_connected(&modules.keys().cloned().collect::<Vec<_>>(), &edges)
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|c| {
            c.iter().map(|m| if m.is_empty() { "<root>".into() } else { m.join("/") }).collect()
        })
        .collect()
}

/// Tarjan's strongly connected components.
fn strongly_connected(
    nodes: &[Vec<String>],
    edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on_stack: BTreeSet<Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit(s: &mut State<'_>, v: &[String]) {
        let n = s.index.len();
        s.index.insert(v.to_vec(), n);
        s.low.insert(v.to_vec(), n);
        s.stack.push(v.to_vec());
        s.on_stack.insert(v.to_vec());
        let next: Vec<Vec<String>> =
            s.edges.get(v).map(|e| e.iter().cloned().collect()).unwrap_or_default();
        for w in next {
            if !s.index.contains_key(&w) {
                visit(s, &w);
                let lw = s.low[&w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(&w) {
                let iw = s.index[&w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(&w);
                let done = w == v;
                component.push(w);
                if done {
                    break;
                }
            }
            s.out.push(component);
        }
    }
    let mut s = State {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in nodes {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn no_circle_of_files() {
    let mut found = Vec::new();
    for krate in CRATES {
        for c in circles(&root().join(krate)) {
            found.push(format!("{krate}: {}", c.join(" <-> ")));
        }
    }
    assert!(found.is_empty(), "files that import each other in a circle:\n{}", found.join("\n"));
}

#[test]
fn the_circle_check_sees_a_circle() {
    let dir = std::env::temp_dir().join(format!("mechgen-house-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(dir.join("a/mod.rs"), "mod inner;\npub use inner::X;\n").unwrap();
    std::fs::write(dir.join("a/inner.rs"), "use super::Y;\npub struct X;\n").unwrap();
    std::fs::write(dir.join("b.rs"), "use crate::a::{self, X};\npub(super) fn f() {}\n").unwrap();
    let found = circles(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(found, vec![vec!["a/inner".to_string(), "a".to_string()]]);
}

#[test]
fn no_file_over_the_limit() {
    let mut long = Vec::new();
    for krate in CRATES {
        let mut files = Vec::new();
        rust_files(&root().join(krate), &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let lines = before_tests(&text).lines().count();
            if lines > MAX_LINES {
                long.push(format!("{} ({lines} lines)", f.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "files over {MAX_LINES} lines before their tests:\n{}",
        long.join("\n")
    );
}

#[test]
fn no_issue_numbers_in_source_or_tests() {
    let mut files = Vec::new();
    for dir in [
        "runtime",
        "codegen",
        "models",
        "test-models",
        "driver",
        "cli",
        "studies",
        "macros",
        "src",
        "tests",
        "examples",
    ] {
        collect_sources(&root().join(dir), &mut files);
    }
    let mut cited = Vec::new();
    // This file's own examples of what counts.
    let this = root().join("tests/it/house.rs");
    for f in files.into_iter().filter(|f| *f != this) {
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            if cites_an_issue(line) {
                cited.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(cited.is_empty(), "issue numbers cited:\n{}", cited.join("\n"));
}

/// Rust sources and model files, outside build output.
fn collect_sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "target") {
                collect_sources(&p, out);
            }
        } else if p.extension().is_some_and(|e| e == "rs" || e == "toml") {
            out.push(p);
        }
    }
}

/// `issue 16`, `(issue 4)`, `issues 15 and 16`: a number after the word issue (this
/// project's history), but not another project's (`nalgebra issue #1172`) when it names the
/// project.
fn cites_an_issue(line: &str) -> bool {
    let lower = line.to_lowercase();
    let mut rest = lower.as_str();
    while let Some(i) = rest.find("issue") {
        let before = &rest[..i];
        let after = rest[i + 5..].trim_start_matches('s').trim_start();
        let after = after.strip_prefix('#').unwrap_or(after);
        let other_project = before.trim_end().ends_with("nalgebra") || after.starts_with("s/");
        if after.starts_with(|c: char| c.is_ascii_digit()) && !other_project {
            return true;
        }
        rest = &rest[i + 5..];
    }
    false
}

#[test]
fn what_counts_as_citing_an_issue() {
    assert!(cites_an_issue("the CSV (issue 16): the old"));
    assert!(cites_an_issue("Systems of variable structure (issue 4): physical"));
    assert!(cites_an_issue("before issues 15 and 16"));
    assert!(!cites_an_issue("docs/design/reactions.md warns of it: nalgebra issue #1172"));
    assert!(!cites_an_issue("an issue of the model file"));
}
