//! `mechgen bench`: the shape of its JSON and its exit codes on bad input. Never its timings
//! (machines are shared and noisy; the numbers are quoted from one run in BENCHMARKS.md).

use crate::common::cli::mechgen;
use serde_json::Value;

const MEASUREMENTS: [&str; 6] =
    ["rhs", "model_functions", "reaction", "step", "simulation", "simulation_dyn"];

fn positive(v: &Value, what: &str) -> f64 {
    let x = v.as_f64().unwrap_or_else(|| panic!("{what}: not a number: {v}"));
    assert!(x > 0.0 && x.is_finite(), "{what}: {x}");
    x
}

#[test]
fn json_has_one_object_per_measurement() {
    let o = mechgen(&["bench", "pendulum", "--seconds", "0.2", "--json"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    let v: Value =
        serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"));
    assert_eq!(v["model"], "pendulum");
    assert_eq!(v["mode"], "swinging");
    for key in MEASUREMENTS {
        let m = &v[key];
        assert!(m.is_object(), "{key}: {m}");
        let g = positive(&m["generated_ns"], "generated_ns");
        let i = positive(&m["interpreted_ns"], "interpreted_ns");
        // No hand-written pendulum: null, and so its ratio.
        assert!(m["hand_written_ns"].is_null(), "{key}: {m}");
        assert!(m["generated_over_hand_written"].is_null(), "{key}: {m}");
        let r = positive(&m["interpreted_over_generated"], "interpreted_over_generated");
        assert!((r - i / g).abs() <= 1e-9 * r, "{key}: ratio {r} vs {i}/{g}");
    }
}

#[test]
fn table_names_every_measurement_and_backend() {
    let o = mechgen(&["bench", "pendulum", "--seconds=0.05"]);
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    for word in ["generated", "interpreted", "hand-written", "interp/gen", "gen/hand"] {
        assert!(out.contains(word), "missing '{word}' in:\n{out}");
    }
    for key in MEASUREMENTS {
        assert!(out.lines().any(|l| l.starts_with(key)), "no row '{key}' in:\n{out}");
    }
}

#[test]
fn bad_input_exits_2() {
    for (args, expect) in [
        (&["bench", "pendulm"][..], "unknown model 'pendulm'"),
        (&["bench", "pendulum", "--mode", "S9"], "no mode 'S9'"),
        (&["bench", "pendulum", "--seconds", "-1"], "--seconds"),
        (&["bench", "pendulum", "--frobnicate"], "unexpected argument '--frobnicate'"),
        (&["bench"], "required arguments were not provided: <MODEL>"),
    ] {
        let o = mechgen(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: expected '{expect}' in: {err}");
        assert!(o.stdout.is_empty(), "{args:?}: printed on stdout");
    }
    let o = mechgen(&["bench", "pendulm"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("did you mean 'pendulum'"));
}

#[test]
fn help() {
    let o = mechgen(&["bench", "--help"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("Usage: mechgen bench [OPTIONS] <MODEL>"));
}
