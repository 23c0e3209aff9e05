//! `mechgen check FILE` on every bad model file of the generator's corpus
//! (`codegen/tests/bad_models/*.toml`): exit code 2, the located errors on stderr (with the path
//! as given on the command line and a caret), nothing on stdout, no panic.

use std::path::Path;
use std::process::Command;

#[test]
fn check_rejects_every_bad_model_file_with_located_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("codegen/tests/bad_models");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 30, "the corpus has only {} files", names.len());

    let mut failures = Vec::new();
    for name in &names {
        let rel = format!("codegen/tests/bad_models/{name}");
        let out = Command::new(env!("CARGO_BIN_EXE_mechgen"))
            .args(["check", &rel])
            .current_dir(root)
            .output()
            .expect("run mechgen");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let mut problems = Vec::new();
        if out.status.code() != Some(2) {
            problems.push(format!("exit code {:?}, expected 2", out.status.code()));
        }
        if !stderr.contains(&format!(" --> {rel}:")) {
            problems.push(format!("stderr lacks ` --> {rel}:`"));
        }
        if !stderr.lines().any(|l| l.trim_start().starts_with('|') && l.contains('^')) {
            problems.push("stderr has no caret line".to_string());
        }
        if stderr.contains("panicked") {
            problems.push("mechgen panicked".to_string());
        }
        if !stdout.is_empty() {
            problems.push("stdout is not empty".to_string());
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{rel}: {}\n--- stdout ---\n{stdout}\n--- stderr ---\n{stderr}",
                problems.join("; ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} files:\n\n{}",
        failures.len(),
        names.len(),
        failures.join("\n\n")
    );
}
