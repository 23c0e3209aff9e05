//! A corpus of bad model files (`tests/bad_models/*.toml`), each with one (or two) mistakes
//! described in its first line. For each, `generate` must fail, without panicking, and its
//! rendered errors must equal the snapshot `X.stderr` next to it. Review a change in the messages,
//! then accept it with `MECHGEN_BLESS=1 cargo test -p mechgen-codegen --test it bad_models`.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

fn corpus() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_models");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// `generate`'s rendered errors for one corpus file, or why there are none.
fn render(file: &Path) -> Result<String, String> {
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    let rel = format!("tests/bad_models/{name}");
    let source = std::fs::read_to_string(file).map_err(|e| format!("{rel}: cannot read: {e}"))?;
    match catch_unwind(AssertUnwindSafe(|| mechgen_codegen::generate(&rel, &source))) {
        Ok(Err(e)) => Ok(e.to_string()),
        Ok(Ok(_)) => Err(format!("{rel}: generate accepted a bad model file")),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("{rel}: generate panicked: {msg}"))
        }
    }
}

/// The shape every message must have: located in the file, with a caret, no panic.
fn check_shape(name: &str, text: &str) -> Vec<String> {
    let mut problems = Vec::new();
    let prefix = format!(" --> tests/bad_models/{name}:");
    let located = text.lines().any(|l| {
        l.find(&prefix).is_some_and(|i| {
            let rest = &l[i + prefix.len()..];
            let mut parts = rest.splitn(2, ':');
            let line = parts.next().unwrap_or("");
            let col = parts.next().unwrap_or("");
            !line.is_empty()
                && line.bytes().all(|b| b.is_ascii_digit())
                && !col.is_empty()
                && col.bytes().all(|b| b.is_ascii_digit())
        })
    });
    if !located {
        problems.push(format!("{name}: no `{prefix}LINE:COL` location"));
    }
    let caret = text.lines().any(|l| l.trim_start().starts_with('|') && l.contains('^'));
    if !caret {
        problems.push(format!("{name}: no caret line"));
    }
    if text.contains("panicked") {
        problems.push(format!("{name}: the message mentions a panic"));
    }
    if !text.starts_with("error: ") {
        problems.push(format!("{name}: the message does not start with `error: `"));
    }
    problems
}

#[test]
fn bad_model_files_get_the_expected_located_errors() {
    let files = corpus();
    assert!(files.len() >= 30, "the corpus has only {} files", files.len());
    let bless = std::env::var_os("MECHGEN_BLESS").is_some();
    let mut failures = Vec::new();
    for file in &files {
        let name = file.file_name().unwrap().to_string_lossy().into_owned();
        let text = match render(file) {
            Ok(t) => t,
            Err(why) => {
                failures.push(why);
                continue;
            }
        };
        failures.extend(check_shape(&name, &text));
        let snap = file.with_extension("stderr");
        if bless {
            std::fs::write(&snap, &text)
                .unwrap_or_else(|e| panic!("write {}: {e}", snap.display()));
            continue;
        }
        match std::fs::read_to_string(&snap) {
            Err(_) => failures.push(format!(
                "{name}: no snapshot {} (create it with MECHGEN_BLESS=1, then read it)\n--- actual ---\n{text}",
                snap.display()
            )),
            Ok(expected) if expected != text => failures.push(format!(
                "{name}: the errors differ from {}\n--- expected ---\n{expected}\n--- actual ---\n{text}",
                snap.display()
            )),
            Ok(_) => {}
        }
    }
    assert!(failures.is_empty(), "{} problem(s):\n\n{}", failures.len(), failures.join("\n\n"));
}

/// Every snapshot belongs to a corpus file (a renamed model must not leave a stale one behind).
#[test]
fn every_snapshot_has_its_model_file() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_models");
    let orphans: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "stderr") && !p.with_extension("toml").exists()
        })
        .map(|p| p.display().to_string())
        .collect();
    assert!(orphans.is_empty(), "snapshots without a model file: {orphans:?}");
}

/// Each corpus file says in its first line what is wrong with it.
#[test]
fn every_bad_model_file_starts_with_a_comment() {
    for file in corpus() {
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(
            text.starts_with("# "),
            "{}: the first line should be a comment saying what is wrong",
            file.display()
        );
    }
}
