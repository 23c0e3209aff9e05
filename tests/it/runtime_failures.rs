//! Simulation failures are reported, not hidden, and never leave a half-written file: NaN in
//! `F`, step-size underflow at a singularity, constraints that become inconsistent. Each model
//! file in tests/fixtures/ runs interpreted (`mechgen run FILE`): exit code 1, a message with
//! the time, the mode and the state, and no CSV.

use std::path::Path;
use std::process::Command;

fn run_failing(fixture: &str, expect: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("mechgen-fail-{}-{fixture}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("out.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_mechgen"))
        .current_dir(root)
        .args([
            "run",
            &format!("tests/fixtures/{fixture}.toml"),
            "--t-end",
            "3",
            "--csv",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{fixture}: {err}");
    assert!(err.starts_with("error: ") && err.contains(expect), "{fixture}: {err}");
    for part in [" at t = ", " in mode '", "q = {", "u = {"] {
        assert!(err.contains(part), "{fixture}: {part:?} missing from {err}");
    }
    assert!(!err.contains("panicked"));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "{fixture}: a failed run left a file");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nan_in_the_force_is_reported_with_time_mode_and_state() {
    run_failing("nan_force", "non-finite value in F");
}

#[test]
fn a_singularity_ends_in_step_size_underflow() {
    run_failing("singular_force", "step size underflow");
}

#[test]
fn constraints_that_become_inconsistent_are_an_error() {
    run_failing("inconsistent_later", "inconsistent constraints");
}
