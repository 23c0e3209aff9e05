//! Simulation failures are reported, not hidden, and never leave a half-written file: NaN in
//! `F`, step-size underflow at a singularity, constraints that become inconsistent. Each model
//! file in tests/fixtures/ runs interpreted (`mechgen run FILE`): exit code 1, a message with
//! the time, the mode and the state, and no CSV.

use serde_json::Value;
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

/// `mechgen run ARGS` in the repository's root: (exit code, stdout, stderr).
fn mechgen(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_mechgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (o.status.code(), text(&o.stdout), text(&o.stderr))
}

/// A divergent integration (a tolerance far too loose for a stiff system) is a failure with the
/// reason, not a summary of residuals of 1e69 with exit 0.
#[test]
fn a_divergent_run_is_a_failure() {
    for (model, rtol) in [("spring_mounted_pendulum", "0.5"), ("stiff_spring_pendulum", "0.1")] {
        let (code, out, err) = mechgen(&["run", model, "--rtol", rtol]);
        assert_eq!(code, Some(1), "{model}: {err}");
        assert!(
            err.contains("the state blew up") || err.contains("left the constraint manifold"),
            "{model}: {err}"
        );
        assert!(out.contains("stopped") && out.contains("NOT at t_end"), "{model}: {out}");
        assert!(!err.contains("panicked"));
    }
}

/// `--json` writes the report of every run that started, with its status and why it stopped:
/// failures of the run (the fixtures above), a declared invariant that failed, and a run that
/// completed. A run that never started (a usage error) writes none.
#[test]
fn every_run_that_started_writes_its_json_report() {
    for fixture in ["nan_force", "singular_force", "inconsistent_later"] {
        let file = format!("tests/fixtures/{fixture}.toml");
        let (code, out, err) = mechgen(&["run", &file, "--t-end", "3", "--json"]);
        assert_eq!(code, Some(1), "{fixture}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).expect(&out);
        assert_eq!(v["status"], "failed", "{fixture}: {out}");
        let stop = &v["stopped_early"];
        assert!(stop["failure"].is_string() && stop["requested"] == false, "{fixture}: {out}");
        assert!(v["failure"].as_str().is_some_and(|f| err.contains(f)), "{fixture}: {out}");
        assert!(stop["t"].as_f64().is_some_and(|t| t > 0.0 && t < 3.0), "{fixture}: {out}");
        assert_eq!(v["final"]["t"], stop["t"], "{fixture}: {out}");
    }
    let (code, out, _) = mechgen(&["run", "spring_mounted_pendulum", "--rtol", "0.5", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).expect(&out);
    assert_eq!((code, &v["status"]), (Some(1), &"failed".into()));
    assert!(["blow_up", "drift"].contains(&v["stopped_early"]["failure"].as_str().unwrap()));
    // The shipped four_bar at its defaults fails its energy invariant (docs/validation.md).
    let (code, out, _) = mechgen(&["run", "four_bar", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).expect(&out);
    assert_eq!((code, &v["status"]), (Some(1), &"invariant_failed".into()), "{out}");
    assert!(v["failure"].as_str().unwrap().contains("invariant energy"));
    let (code, out, _) = mechgen(&["run", "pendulum", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).expect(&out);
    assert_eq!((code, &v["status"], &v["failure"]), (Some(0), &"completed".into(), &Value::Null));
    let (code, out, _) = mechgen(&["run", "pendulum", "--mode", "nope", "--json"]);
    assert_eq!((code, out.as_str()), (Some(2), ""));
}

/// A contact that penetrates without an impact (here: an initial state inside the floor, in the
/// mode of flight) fails the run at once, interpreted and compiled; the run's `--json` report
/// says so. (A gap that cannot close at all, one without coordinates, is refused by `check`:
/// `codegen/tests/bad_models/92_gap_without_coordinates.toml`.)
#[test]
fn a_contact_that_penetrates_without_an_impact_is_a_failure() {
    for model in ["bouncing_ball", "tests/fixtures/drop_onto_floor.toml"] {
        let (code, out, err) = mechgen(&["run", model, "--set", "h=-0.5", "--json"]);
        assert_eq!(code, Some(1), "{model}: {err}");
        assert!(err.contains("penetrates without an impact"), "{model}: {err}");
        assert!(err.contains("gap is -5.000e-1"), "{model}: {err}");
        let v: Value = serde_json::from_str(&out).expect(&out);
        assert_eq!(v["stopped_early"]["failure"], "penetration", "{model}: {out}");
    }
}

/// `--atol 0`, which `help run` allows, is pure relative control (it failed at t = 0 with a step
/// size underflow): the pendulum runs with each method, the seed's sphere gives its releases.
#[test]
fn atol_zero_runs() {
    for method in ["dopri5", "dop853", "radau5"] {
        let (code, _, err) = mechgen(&["run", "pendulum", "--atol", "0", "--method", method]);
        assert_eq!(code, Some(0), "{method}: {err}");
    }
    let (code, out, err) = mechgen(&["run", "sphere_skew_lines", "--atol", "0"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("t = 3.6555692"), "{out}");
}
