//! The `mechgen` command line (docs/cli.md): output formats, exit codes, no half-written files.

use crate::common::cli::{entries, mechgen, stderr, stdout, tmpdir};
use serde_json::Value;
use std::path::Path;
use std::process::Output;

/// Header and numeric rows of a CSV written by `--csv` (a final `mode` column, written for
/// models with contacts, is left out).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let with_mode = header.last().is_some_and(|h| h == "mode");
    if with_mode {
        header.pop();
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let cells = if with_mode { &cells[..cells.len() - 1] } else { &cells[..] };
            let r: Vec<f64> = cells
                .iter()
                .map(|c| c.parse::<f64>().unwrap_or_else(|_| panic!("bad cell '{c}'")))
                .collect();
            assert_eq!(r.len(), header.len(), "row length: {l}");
            r
        })
        .collect();
    (header, rows)
}

fn json_of(o: &Output) -> Value {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

/// Exit code 2 with a one-line `error:` and no panic.
fn assert_bad_input(args: &[&str]) -> String {
    let o = mechgen(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: stderr {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(stdout(&o).is_empty(), "{args:?}: stdout {}", stdout(&o));
    err
}

#[test]
fn list_shows_every_model_and_the_sphere_modes() {
    let o = mechgen(&["list"]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), mechgen_models::models().len(), "{out}");
    for name in [
        "disk_on_circle",
        "hostile_text",
        "knife_edge",
        "particle_on_circle",
        "pendulum",
        "sliding_pendulum",
        "sphere_s2",
        "sphere_skew_lines",
    ] {
        assert!(out.lines().any(|l| l.starts_with(name)), "{name} missing: {out}");
    }
    let sphere = out.lines().find(|l| l.starts_with("sphere_skew_lines")).unwrap();
    for part in [
        "nq=3",
        "n=6",
        "S1(8)",
        "S2(5)",
        "S4(2)",
        "default S2",
        "after releases and closures: touch2+roll2(4)",
        "free(0)",
    ] {
        assert!(sphere.contains(part), "{part} missing: {sphere}");
    }
}

/// The commands listed by the general help (the first word of each line of its `Commands:`).
fn commands_of(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| *l != "Commands:")
        .skip(1)
        .take_while(|l| !l.is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// Every command, in the order of the general help.
const COMMANDS: [&str; 10] = [
    "list",
    "run",
    "work-precision",
    "paper",
    "check",
    "bench",
    "stress",
    "sweep",
    "completions",
    "help",
];

#[test]
fn help_texts() {
    for args in [&["--help"][..], &["help"], &["-h"]] {
        let o = mechgen(args);
        assert_eq!(o.status.code(), Some(0));
        let out = stdout(&o);
        assert!(out.contains("Usage: mechgen [COMMAND]"), "{out}");
        assert_eq!(commands_of(&out), COMMANDS, "{out}");
        assert!(
            out.contains("Exit codes: 0 success") && out.contains("sphere_skew_lines"),
            "{out}"
        );
    }
    for args in [&["run", "--help"][..], &["help", "run"], &["run", "pendulum", "-h"]] {
        let o = mechgen(args);
        assert_eq!(o.status.code(), Some(0));
        let out = stdout(&o);
        for opt in [
            "--mode",
            "--t-end",
            "--method",
            "--rtol",
            "--atol",
            "--dt",
            "--stabilization",
            "--baumgarte",
            "--set",
            "--backend",
            "--no-switch",
            "--csv",
            "--sample",
            "--json",
        ] {
            assert!(out.contains(opt), "{opt} missing from run help");
        }
        for method in ["rk4", "dopri5", "dop853", "radau5"] {
            assert!(out.contains(method), "{method} missing from run help");
        }
    }
}

/// `mechgen help run` says what `--no-switch` does: it stops at the first release, which is
/// still recorded (it used to say that the option changes nothing).
#[test]
fn run_help_says_what_no_switch_does() {
    let out = stdout(&mechgen(&["help", "run"]));
    let at = out.find("--no-switch").expect("--no-switch in run help");
    let entry: String = out[at..]
        .lines()
        .take_while(|l| !l.trim_start().starts_with("--csv"))
        .flat_map(str::split_whitespace)
        .collect::<Vec<_>>()
        .join(" ");
    let entry = entry.to_lowercase();
    assert!(!entry.contains("changes nothing"), "{entry}");
    assert!(
        entry.contains("stop the run at the first unilateral release")
            && entry.contains("still located and recorded"),
        "{entry}"
    );
    // And it does: the particle leaves the circle at t ≈ 0.9 s and the run ends there, with
    // the release as its one event, in the mode it was released from.
    let v =
        json_of(&mechgen(&["run", "particle_on_circle", "--t-end", "3", "--json", "--no-switch"]));
    let events = v["events"].as_array().unwrap();
    assert_eq!(events.len(), 1, "{v}");
    assert_eq!(events[0]["kind"], "release", "{v}");
    assert_eq!(v["final_mode"], "sliding", "{v}");
    assert!(v["final"]["t"].as_f64().unwrap() < 3.0, "{v}");
}

/// The commands of the README's list ("The command line") are those of the general help, and
/// each prints a page of its own (`mechgen help C` and `mechgen C --help`).
#[cfg(feature = "studies")]
#[test]
fn every_command_of_the_readme_has_a_help_page() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let block = readme.split("## The command line").nth(1).unwrap().split("```").nth(1).unwrap();
    // (`mechgen` alone, the embedded default, is followed by its description, not a command.)
    let mut listed: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("mechgen ") && !l.starts_with("mechgen  "))
        .map(|l| l.split_whitespace().nth(1).unwrap())
        .filter(|c| *c != "help")
        .collect();
    let mut general = commands_of(&stdout(&mechgen(&["help"])));
    general.retain(|c| c != "help");
    listed.sort_unstable();
    listed.dedup(); // `sweep` and `sweep merge`
    general.sort_unstable();
    assert_eq!(listed, general, "the README's commands against `mechgen help`'s");
    assert!(listed.contains(&"check") && listed.contains(&"completions"), "{listed:?}");
    for c in &listed {
        for args in [&["help", c][..], &[c, "--help"]] {
            let o = mechgen(args);
            assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
            assert!(
                stdout(&o).contains(&format!("\nUsage: mechgen {c}")),
                "{args:?}: {}",
                stdout(&o)
            );
        }
    }
    let check = stdout(&mechgen(&["help", "check"]));
    assert!(
        check.contains("Usage: mechgen check <FILE>") && check.contains("Exit codes"),
        "{check}"
    );
}

#[test]
fn json_summary_has_the_spec_keys() {
    let v = json_of(&mechgen(&["run", "pendulum", "--t-end", "1", "--json"]));
    for key in [
        "model",
        "mode",
        "final_mode",
        "method",
        "rtol",
        "atol",
        "t_end",
        "steps",
        "rejected",
        "rhs_evals",
        "wall_s",
        "final",
        "max_constraint_residual",
        "events",
        "params",
        "rank",
        "consistency_residual",
        "init",
    ] {
        assert!(v.get(key).is_some(), "key {key} missing: {v}");
    }
    assert_eq!(v["model"], "pendulum");
    assert_eq!(v["mode"], "swinging");
    assert_eq!(v["final_mode"], "swinging");
    assert_eq!(v["method"], "dopri5");
    assert_eq!(v["rtol"].as_f64(), Some(1e-8));
    assert_eq!(v["atol"].as_f64(), Some(1e-10));
    assert_eq!(v["t_end"].as_f64(), Some(1.0));
    assert!(v["steps"].as_u64().unwrap() > 0);
    assert!(v["rhs_evals"].as_u64().unwrap() > v["steps"].as_u64().unwrap());
    assert!(v["wall_s"].as_f64().unwrap() >= 0.0);
    assert_eq!(v["events"], Value::Array(vec![]));
    let fin = &v["final"];
    assert_eq!(fin["t"].as_f64(), Some(1.0));
    for (group, names) in
        [("q", &["x", "y"][..]), ("u", &["vx", "vy"]), ("outputs", &["energy", "theta"])]
    {
        for n in names {
            assert!(fin[group][n].as_f64().is_some(), "final.{group}.{n}: {fin}");
        }
    }
    let (x, y) = (fin["q"]["x"].as_f64().unwrap(), fin["q"]["y"].as_f64().unwrap());
    assert!(((x * x + y * y).sqrt() - 1.0).abs() < 1e-6, "left the rod: {x}, {y}");
    assert!(v["max_constraint_residual"]["position"].as_f64().unwrap() < 1e-6);
    assert!(v["max_constraint_residual"]["velocity"].as_f64().is_some());
    assert_eq!(v["params"]["g"].as_f64(), Some(9.81));
    assert_eq!(v["rank"]["min"].as_u64(), Some(1));
    assert_eq!(v["rank"]["max"].as_u64(), Some(1));
    assert!(v["consistency_residual"].as_f64().is_some());
    assert!(v["init"]["position_iterations"].as_u64().is_some());
    assert!(v["init"]["velocity_change"].as_f64().is_some());
}

#[test]
fn pendulum_csv_conserves_energy() {
    let dir = tmpdir("energy");
    let csv = dir.join("p.csv");
    let o = mechgen(&["run", "pendulum", "--t-end", "2", "--csv", csv.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (header, rows) = read_csv(&csv);
    assert_eq!(header, ["t", "x", "y", "vx", "vy", "energy", "theta"]);
    let v = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json"]));
    // Without --sample: a row at t = 0 and at every accepted step.
    assert_eq!(rows.len() as u64, v["steps"].as_u64().unwrap() + 1);
    assert_eq!(rows[0][0], 0.0);
    assert_eq!(rows.last().unwrap()[0], 2.0);
    assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]), "time not increasing");
    let e0 = rows[0][5];
    let drift = rows.iter().map(|r| (r[5] - e0).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-5, "energy drift {drift} (m g l = 9.81)");
    // It really swings: the bob goes down.
    assert!(rows.iter().any(|r| r[2] < -0.9));
    assert_eq!(entries(&dir), ["p.csv"], "temporary file left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sphere_s4_sampled_csv() {
    let dir = tmpdir("sphere");
    let csv = dir.join("x.csv");
    let o = mechgen(&[
        "run",
        "sphere_skew_lines",
        "--mode",
        "S4",
        "--t-end",
        "0.5",
        "--csv",
        csv.to_str().unwrap(),
        "--sample",
        "0.1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("S4"));
    let (header, rows) = read_csv(&csv);
    assert_eq!(
        header[..15],
        [
            "t",
            "X",
            "Y",
            "Z",
            "vX",
            "vY",
            "vZ",
            "wx",
            "wy",
            "wz",
            "omega_c1c2",
            "v_c1",
            "v_c2x",
            "energy",
            "dist_c1c2"
        ]
    );
    // Then every reaction component, every condition, every gap, the fit of each contact's
    // reactions, and the rank of A.
    assert_eq!(
        header[15..],
        [
            "R1[0]",
            "R1[1]",
            "R1[2]",
            "mu1",
            "R2[0]",
            "R2[1]",
            "R2[2]",
            "mu2",
            "holds:R1",
            "holds:mu1",
            "holds:R2",
            "holds:mu2",
            "gap:line1",
            "gap:line2",
            "residual:line1",
            "residual:line2",
            "rank"
        ]
    );
    // In S4 the sliding reactions are active, the rolling ones are not.
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert!(
        rows[0][col("R1[0]")].is_nan()
            && rows[0][col("mu1")] < 0.0
            && rows[0][col("holds:mu1")] > 0.0
    );
    assert!(rows.iter().all(|r| r[col("rank")] == 2.0), "S4: rank 2 of 2");
    assert!(
        rows.iter().all(|r| r[col("residual:line1")] < 1e-12 && r[col("residual:line2")] < 1e-12),
        "S4: both contacts fit"
    );
    assert_eq!(rows.len(), 6);
    for (k, r) in rows.iter().enumerate() {
        assert!((r[0] - 0.1 * k as f64).abs() < 1e-12, "row {k}: t = {}", r[0]);
    }
    assert_eq!(rows[5][0], 0.5);
    // X is fixed initially; the sphere stays on both lines.
    assert_eq!(rows[0][1], 2.5);
    assert_eq!(entries(&dir), ["x.csv"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn set_parameters() {
    let base = json_of(&mechgen(&["run", "pendulum", "--t-end", "1", "--json"]));
    let v = json_of(&mechgen(&["run", "pendulum", "--t-end", "1", "--json", "--set", "g=0"]));
    assert_eq!(v["params"]["g"].as_f64(), Some(0.0));
    // Released at rest without gravity: it stays where it is.
    let (y0, y1) = (v["init"]["q"]["y"].as_f64().unwrap(), v["final"]["q"]["y"].as_f64().unwrap());
    assert!((y1 - y0).abs() < 1e-12, "y moved from {y0} to {y1} with g = 0");
    let yb = base["final"]["q"]["y"].as_f64().unwrap();
    assert!((yb - y0).abs() > 0.1, "with gravity the pendulum swings: {yb}");
    // Longer rod, several settings.
    let v = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "0.5",
        "--json",
        "--set",
        "l=2",
        "--set=m=3",
    ]));
    assert_eq!(v["params"]["l"].as_f64(), Some(2.0));
    assert_eq!(v["params"]["m"].as_f64(), Some(3.0));
    let (x, y) = (v["final"]["q"]["x"].as_f64().unwrap(), v["final"]["q"]["y"].as_f64().unwrap());
    assert!(((x * x + y * y).sqrt() - 2.0).abs() < 1e-6);

    let err = assert_bad_input(&["run", "pendulum", "--set", "nosuch=1"]);
    assert!(err.contains("nosuch") && err.contains("parameters"), "{err}");
    for p in ["m", "l", "g", "theta0"] {
        assert!(err.contains(p), "{err}");
    }
    let err = assert_bad_input(&["run", "pendulum", "--set", "gg=1"]);
    assert!(err.contains("did you mean 'g'"), "{err}");
    assert_bad_input(&["run", "pendulum", "--set", "g=abc"]);
    assert_bad_input(&["run", "pendulum", "--set", "g"]);
}

#[test]
fn bad_input_exits_2() {
    let err = assert_bad_input(&["run", "pendulm"]);
    assert!(err.contains("did you mean 'pendulum'"), "{err}");
    assert!(err.contains("knife_edge") && err.contains("sphere_skew_lines"), "{err}");
    let err = assert_bad_input(&["run", "sphere_skew_lines", "--mode", "S3"]);
    assert!(err.contains("S1") && err.contains("S4"), "{err}");
    let err = assert_bad_input(&["run", "pendulum", "--frobnicate"]);
    assert!(err.contains("--frobnicate"), "{err}");
    let err = assert_bad_input(&["run", "pendulum", "--t_end", "1"]);
    assert!(err.contains("a similar argument exists: '--t-end'"), "{err}");
    assert_bad_input(&["run", "pendulum", "--rtol", "abc"]);
    assert_bad_input(&["run", "pendulum", "--rtol", "-1e-6"]);
    assert_bad_input(&["run", "pendulum", "--atol", "-1"]);
    assert_bad_input(&["run", "pendulum", "--t-end", "0"]);
    assert_bad_input(&["run", "pendulum", "--t-end", "-1"]);
    assert_bad_input(&["run", "pendulum", "--t-end", "inf"]);
    assert_bad_input(&["run", "pendulum", "--t-end"]);
    assert_bad_input(&["run", "pendulum", "--dt", "0"]);
    assert_bad_input(&["run", "pendulum", "--sample", "-0.1"]);
    assert_bad_input(&["run", "pendulum", "--json=yes"]);
    assert_bad_input(&["run"]);
    assert_bad_input(&["run", "pendulum", "knife_edge"]);
    assert_bad_input(&["frobnicate"]);
    // RK4 takes fixed steps: without --dt it is bad input, with a hint.
    let err = assert_bad_input(&["run", "pendulum", "--method", "rk4"]);
    assert!(err.contains("--dt") && err.contains("dopri5"), "{err}");
    let err = assert_bad_input(&["run", "pendulum", "--method", "dop835"]);
    assert!(err.contains("a similar value exists: 'dop853'") && err.contains("radau5"), "{err}");
    let err = assert_bad_input(&["run", "pendulum", "--stabilization", "baumgart"]);
    assert!(
        err.contains("a similar value exists: 'baumgarte'") && err.contains("projection"),
        "{err}"
    );
    assert_bad_input(&["run", "pendulum", "--baumgarte", "0"]);
    assert_bad_input(&["run", "pendulum", "--baumgarte", "1,x"]);
    assert_bad_input(&["run", "pendulum", "--baumgarte", "inf"]);
    assert_bad_input(&["run", "pendulum", "--baumgarte", "2", "--stabilization", "projection"]);
    let err = assert_bad_input(&["run", "no_such_model", "--backend", "interpreted"]);
    assert!(err.contains("unknown model 'no_such_model'"), "{err}");
    assert_bad_input(&["run", "pendulum", "--backend", "jit"]);
    let err = assert_bad_input(&["run", "no/such/model.toml"]);
    assert!(err.contains("no such model file") && err.contains("pendulum"), "{err}");
    let dir = tmpdir("badcsv");
    let missing = dir.join("no/such/dir/x.csv");
    assert_bad_input(&["run", "pendulum", "--csv", missing.to_str().unwrap()]);
    assert_bad_input(&["run", "pendulum", "--csv", dir.to_str().unwrap()]);
    assert!(entries(&dir).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn options_that_change_nothing_yet_are_accepted() {
    let a = json_of(&mechgen(&["run", "pendulum", "--t-end", "0.5", "--json"]));
    let b = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "0.5",
        "--json",
        "--no-switch",
        "--method",
        "dopri5",
        "--backend",
        "generated",
    ]));
    assert_eq!(a["final"], b["final"]);
    let c = json_of(&mechgen(&[
        "run", "pendulum", "--t-end", "0.5", "--json", "--rtol", "1e-10", "--atol", "1e-12",
        "--dt", "1e-4",
    ]));
    assert!(c["steps"].as_u64() > a["steps"].as_u64());
    assert_eq!(c["rtol"].as_f64(), Some(1e-10));
}

#[test]
fn methods_and_their_counters() {
    let a = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json"]));
    let b = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json", "--method", "dop853"]));
    assert_eq!(b["method"], "dop853");
    assert_eq!(b["stabilization"]["name"], "auto");
    // Both solve the same problem to about the tolerance.
    for (k, x) in a["final"]["q"].as_object().unwrap() {
        let (x, y) = (x.as_f64().unwrap(), b["final"]["q"][k].as_f64().unwrap());
        assert!((x - y).abs() < 1e-5, "{k}: dopri5 {x}, dop853 {y}");
    }
    for key in ["jacobians", "decompositions", "projections"] {
        assert_eq!(b[key].as_u64(), Some(0), "{key}: {b}");
    }
    let r = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json", "--method", "radau5"]));
    assert_eq!(r["method"], "radau5");
    assert!(
        r["jacobians"].as_u64().unwrap() > 0 && r["decompositions"].as_u64().unwrap() > 0,
        "{r}"
    );
    let k = json_of(&mechgen(&[
        "run", "pendulum", "--t-end", "2", "--json", "--method", "rk4", "--dt", "1e-3",
    ]));
    assert_eq!(k["method"], "rk4");
    assert_eq!(k["steps"].as_u64(), Some(2000));
    assert_eq!(k["rejected"].as_u64(), Some(0));
    let o = mechgen(&["run", "pendulum", "--t-end", "2", "--method", "rk4", "--dt", "1e-3"]);
    assert!(stdout(&o).contains("fixed step 0.001"), "{}", stdout(&o));
}

#[test]
fn stabilization_and_drift() {
    let none = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "10",
        "--json",
        "--stabilization",
        "none",
    ]));
    let proj = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "10",
        "--json",
        "--stabilization",
        "projection",
    ]));
    assert_eq!(none["stabilization"]["name"], "none");
    assert_eq!(proj["stabilization"]["name"], "projection");
    let drift = |v: &Value, when: &str, what: &str| {
        v["drift"][when][what].as_f64().unwrap_or_else(|| panic!("drift.{when}.{what}: {v}"))
    };
    // The old key stays, with the same numbers as drift.max.
    for what in ["position", "velocity"] {
        assert_eq!(none["max_constraint_residual"][what], none["drift"]["max"][what]);
        assert!(drift(&none, "final", what) <= drift(&none, "max", what));
    }
    // Without stabilization the rod drifts by about the tolerance; projected after every step it
    // stays at round-off.
    assert!(drift(&none, "max", "position") > 1e-10, "{none}");
    assert!(drift(&proj, "max", "position") < 1e-12, "{proj}");
    assert!(drift(&proj, "final", "position") < 1e-12, "{proj}");
    assert!(proj["projections"].as_u64().unwrap() >= proj["steps"].as_u64().unwrap(), "{proj}");

    // Baumgarte: gains in the summary, BETA defaulting to ALPHA.
    let b = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json", "--baumgarte", "5"]));
    assert_eq!(b["stabilization"]["name"], "baumgarte");
    assert_eq!(
        (b["stabilization"]["alpha"].as_f64(), b["stabilization"]["beta"].as_f64()),
        (Some(5.0), Some(5.0))
    );
    let b = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "2",
        "--json",
        "--stabilization=baumgarte",
        "--baumgarte=4,2",
    ]));
    assert_eq!(
        (b["stabilization"]["alpha"].as_f64(), b["stabilization"]["beta"].as_f64()),
        (Some(4.0), Some(2.0))
    );
    let o = mechgen(&["run", "pendulum", "--t-end", "2", "--baumgarte", "4,2"]);
    let out = stdout(&o);
    assert!(
        out.lines().any(
            |l| l.starts_with("stabilization") && l.contains("baumgarte (alpha = 4, beta = 2)")
        ),
        "{out}"
    );
    assert!(out.contains("at the end"), "{out}");
}

#[test]
fn no_arguments_runs_the_sphere_in_s2() {
    let o = mechgen(&[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("sphere_skew_lines"), "{out}");
    assert!(out.lines().any(|l| l.starts_with("mode") && l.contains("S2")), "{out}");
    for part in [
        "dopri5",
        "steps",
        "Newton",
        "energy",
        "constraint residual",
        "rank of A",
        "consistency",
        "final (t = 10)",
    ] {
        assert!(out.contains(part), "{part} missing: {out}");
    }
}

#[test]
fn simulation_failure_exits_1_and_leaves_no_csv() {
    let dir = tmpdir("failure");
    let csv = dir.join("k.csv");
    // J = 0: singular mass matrix, the reaction solver refuses it at the first evaluation.
    let o = mechgen(&["run", "knife_edge", "--set", "J=0", "--csv", csv.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: ") && !err.contains("panicked"), "{err}");
    assert!(err.contains("not positive definite"), "{err}");
    assert!(err.contains("t =") && err.contains("'all'") && err.contains("theta"), "{err}");
    assert!(!csv.exists());
    assert!(entries(&dir).is_empty(), "left behind: {:?}", entries(&dir));

    // Failing initialization (rod of length 0) also names time, mode and state; an existing
    // file of that name is left as it was.
    std::fs::write(&csv, "keep\n").unwrap();
    let o = mechgen(&["run", "pendulum", "--set", "l=0", "--csv", csv.to_str().unwrap(), "--json"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("t =") && err.contains("'swinging'"), "{err}");
    assert!(stdout(&o).is_empty());
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "keep\n");
    assert_eq!(entries(&dir), ["k.csv"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "studies")]
#[test]
fn paper_writes_the_six_figures_and_the_table() {
    let dir = tmpdir("paper");
    let o = mechgen(&["paper", "--out", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut expected: Vec<String> = [
        "fig1_s1_omega",
        "fig2_s2_velocities",
        "fig3_s2_reactions",
        "fig4_s4_multipliers",
        "fig5_rocking_block",
        "fig6_release_time",
    ]
    .iter()
    .flat_map(|f| [format!("{f}.png"), format!("{f}.svg")])
    .collect();
    expected.push("paper.md".into());
    expected.sort();
    assert_eq!(entries(&dir), expected);
    let table = std::fs::read_to_string(dir.join("paper.md")).unwrap();
    for part in [
        "| 3.7337 | 0.1442 |",
        "release line1 (R1 condition fails) | S2 → S4",
        "release line1 (mu1 condition fails) | S4 → touch2",
        "First stop at X = 1.27",
        "## Beyond the paper: Housner's rocking block",
        "1 − (3/2) sin²α = 0.850000",
        "## Figure 6: where the sphere first leaves a line",
    ] {
        assert!(table.contains(part), "{part} missing:\n{table}");
    }
    let svg = std::fs::read_to_string(dir.join("fig3_s2_reactions.svg")).unwrap();
    assert!(svg.contains("ρ₁·R₁") && svg.contains("μ₂"), "labels in the SVG");
    std::fs::remove_dir_all(&dir).unwrap();
    // Bad arguments.
    assert_bad_input(&["paper", "--outt", "x"]);
}

/// The files of `mechgen paper` are written like the CSV: a symbolic link at a file's
/// name is followed (its target written, the link kept; it was replaced by a regular file), a
/// directory there is bad input (exit 2; it was exit 1 after a failed rename), and no temporary
/// file is left.
#[cfg(unix)]
#[cfg(feature = "studies")]
#[test]
fn paper_files_follow_links_and_refuse_directories() {
    let dir = tmpdir("paper-links");
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    let elsewhere = dir.join("elsewhere.md");
    std::os::unix::fs::symlink("../elsewhere.md", out.join("paper.md")).unwrap();
    let o = mechgen(&["paper", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(out.join("paper.md")).unwrap().file_type().is_symlink(),
        "the link is kept"
    );
    assert!(
        std::fs::read_to_string(&elsewhere).unwrap().contains("| 3.7337 | 0.1442 |"),
        "its target holds the table"
    );
    assert_eq!(entries(&out).len(), 13, "no temporary file: {:?}", entries(&out));

    std::fs::remove_file(out.join("paper.md")).unwrap();
    std::fs::create_dir(out.join("paper.md")).unwrap();
    let err = assert_bad_input(&["paper", "--out", out.to_str().unwrap()]);
    assert!(err.contains(&format!("'{}' is a directory", out.join("paper.md").display())), "{err}");
    assert_eq!(entries(&out).len(), 13, "no temporary file: {:?}", entries(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_reports_sizes_ranks_and_operation_counts() {
    let o = mechgen(&["check", "models/sphere_skew_lines.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for part in [
        "nq = 3, n = 6",
        "S1",
        "8 rows, rank 5 at the initial state",
        "5 rows, rank 4",
        "2 rows, rank 2",
        "as trees",
        "as emitted",
        "generated",
        "time",
        "they produce the constraint force in 8 modes",
    ] {
        assert!(out.contains(part), "{part} missing:\n{out}");
    }
}

/// How each mode's reaction is solved: a kernel where it has one, else the blocks the
/// generic solve takes (one-row blocks of independent pendulums, the band of a long ladder).
#[test]
fn check_tells_how_each_mode_is_solved() {
    use mechgen_codegen::family::{loop_chain, pendulums};
    for (source, parts) in [
        (
            pendulums(40),
            &[
                "40 rows, rank 40 at the initial state, A: 80 of 3200 entries non-zero; 40 blocks, the largest of 1 row",
                "no kernel: M diagonal",
                "every mode has more than 32 rows",
            ][..],
        ),
        (
            loop_chain(12),
            &["36 rows, rank 36 at the initial state, A: 140 of 1728 entries non-zero; one block, bandwidth 3: band storage"],
        ),
        (loop_chain(3), &["kernel generated for every mode"]),
        (
            pendulums(3),
            &["3 rows, rank 3 at the initial state, A: 6 of 18 entries non-zero; kernel by blocks: 3, the largest of 1 row"],
        ),
    ] {
        let o = mechgen_with_stdin(&["check", "-"], source.into_bytes());
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let out = stdout(&o);
        for part in parts {
            assert!(out.contains(part), "{part} missing:\n{out}");
        }
    }
}

#[test]
fn check_of_a_bad_file_gives_located_errors_and_exit_2() {
    let dir = tmpdir("check");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[model]\nname = \"bad\"\n[coordinates]\nx = \"v\"\n[velocities]\nu = [\"v\"]\n[dynamics]\nmass = \"diag(1)\"\nforce = [\"x ^ 2 + y\"]\n").unwrap();
    let o = mechgen(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains(&format!("--> {}:9:13", bad.display())), "{err}");
    assert!(
        err.contains("hint: write `base.powi(n)`")
            && err.contains("unknown name `y`")
            && !err.contains("panicked"),
        "{err}"
    );
    assert!(stdout(&o).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
    assert_bad_input(&["check", "no/such/file.toml"]);
}

/// A model file runs without a rebuild (its graph evaluated), with the same results as the
/// compiled model to round-off.
#[test]
fn a_model_file_runs_interpreted_like_the_compiled_model() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/models/sphere_skew_lines.toml");
    let a = json_of(&mechgen(&["run", "sphere_skew_lines", "--t-end", "5", "--json"]));
    let b = json_of(&mechgen(&["run", file, "--t-end", "5", "--json"]));
    assert_eq!(b["backend"], "interpreted");
    assert_eq!(a["steps"], b["steps"]);
    // S2 → S4 (line 1 slides once its normal force vanishes) → touch2 (line 1 released) → free.
    assert_eq!(a["events"].as_array().unwrap().len(), 3);
    for (ea, eb) in a["events"].as_array().unwrap().iter().zip(b["events"].as_array().unwrap()) {
        assert_eq!(ea["constraint_or_contact"], eb["constraint_or_contact"]);
        assert!((ea["t"].as_f64().unwrap() - eb["t"].as_f64().unwrap()).abs() < 1e-9);
    }
    for k in ["X", "Y", "Z"] {
        let (x, y) = (a["final"]["q"][k].as_f64().unwrap(), b["final"]["q"][k].as_f64().unwrap());
        assert!((x - y).abs() < 1e-9 * (1.0 + x.abs()), "{k}: {x} vs {y}");
    }
}

/// `--backend interpreted` on a compiled model's name runs the file it was built from (recorded
/// in the registry, `models()`, unchanged since the build) on the interpreted backend, with the results of
/// the generated code to round-off.
#[test]
fn backend_interpreted_runs_a_compiled_models_file() {
    let a = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json"]));
    let b = json_of(&mechgen(&[
        "run",
        "pendulum",
        "--t-end",
        "2",
        "--backend",
        "interpreted",
        "--json",
    ]));
    assert_eq!(a["backend"], "generated");
    assert_eq!(b["backend"], "interpreted");
    assert_eq!(a["steps"], b["steps"]);
    for (k, x) in a["final"]["q"].as_object().unwrap() {
        let (x, y) = (x.as_f64().unwrap(), b["final"]["q"][k].as_f64().unwrap());
        assert!((x - y).abs() <= 1e-10 * (1.0 + x.abs()), "{k}: {x} vs {y}");
    }
}

/// A closure is an impact and the run goes on; a stop that was asked for (`--no-switch`) is
/// reported, and exits 0.
#[test]
fn a_closure_is_an_impact_and_a_stop_asked_for_is_reported() {
    // A particle dropped from h = 1 onto a floor: the gap closes at t = sqrt(2 h / g), a plastic
    // impact stops its fall, and it slides on at vx = 1.
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/drop_onto_floor.toml");
    let t1 = (2.0f64 / 9.81).sqrt();
    let o = mechgen(&["run", file, "--t-end", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("t = 0.451523641: impact ground, flying -> resting"), "{out}");
    assert!(out.contains("impacts               1 (0 of them captures)"), "{out}");
    let v = json_of(&mechgen(&["run", file, "--t-end", "2", "--json"]));
    assert!(v["stopped_early"].is_null());
    let e = &v["events"][0];
    assert_eq!((e["kind"].as_str(), e["to_mode"].as_str()), (Some("impact"), Some("resting")));
    assert!((e["t"].as_f64().unwrap() - t1).abs() < 1e-9, "{e}");
    let imp = &e["impact"];
    assert!((imp["u_before"]["vy"].as_f64().unwrap() + 9.81 * t1).abs() < 1e-8, "{imp}");
    assert_eq!(
        (imp["u_after"]["vx"].as_f64(), imp["u_after"]["vy"].as_f64()),
        (Some(1.0), Some(0.0))
    );
    assert!((imp["normal_impulses"]["ground"].as_f64().unwrap() - 9.81 * t1).abs() < 1e-8);
    assert_eq!(imp["reactions"]["N"].as_array().unwrap().len(), 1);
    assert_eq!(v["final"]["q"]["x"].as_f64(), Some(2.0));
    // --no-switch: the run stops at the closure, as asked, exit 0.
    let o = mechgen(&["run", file, "--t-end", "2", "--no-switch", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let stop = &v["stopped_early"];
    assert!((stop["t"].as_f64().unwrap() - t1).abs() < 1e-9, "{stop}");
    assert_eq!(stop["requested"], true);
    assert!(stop["reason"].as_str().unwrap().contains("contact ground closed"), "{stop}");
    // Asked for: the particle on the circle with --no-switch stops at its release, exit 0.
    let v =
        json_of(&mechgen(&["run", "particle_on_circle", "--t-end", "3", "--no-switch", "--json"]));
    assert_eq!(v["stopped_early"]["requested"], true, "{}", v["stopped_early"]);
    assert!(v["stopped_early"]["reason"].as_str().unwrap().contains("release of circle"));
}

/// `--mode auto` picks the starting mode from the initial state; `mechgen check` accepts a
/// declared mode that the initial state does not satisfy.
#[test]
fn mode_auto_selects_from_the_initial_state() {
    let v =
        json_of(&mechgen(&["run", "rocking_block", "--mode", "auto", "--t-end", "0.1", "--json"]));
    assert_eq!((v["mode"].as_str(), v["mode_auto"].as_bool()), (Some("on_A"), Some(true)));
    let v = json_of(&mechgen(&[
        "run",
        "rocking_block",
        "--mode",
        "auto",
        "--set",
        "theta0=0",
        "--t-end",
        "0.1",
        "--json",
    ]));
    assert_eq!(v["mode"].as_str(), Some("resting"), "{v}");
    let o = mechgen(&["check", "models/rocking_block.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("not satisfied by the initial state"), "{}", stdout(&o));
}

/// The JSON summary carries the invariants and the consistency figure relative to `c`.
#[test]
fn the_summary_reports_invariants_and_the_consistency_relative_to_c() {
    let v = json_of(&mechgen(&["run", "pendulum", "--t-end", "2", "--json"]));
    let inv = v["invariants"].as_array().unwrap();
    assert_eq!(inv.len(), 1);
    assert_eq!((inv[0]["name"].as_str(), inv[0]["ok"].as_bool()), (Some("energy"), Some(true)));
    assert!(v["consistency_residual_rhs_rel"].as_f64().unwrap() < 1e-9);
    assert_eq!(v["stabilization"]["name"], "auto");
}

/// The declared reactions are checked at every accepted state. A particle off a
/// sphere whose normal force is declared along a direction tilted by the parameter `tilt`: at the
/// default (0) the build accepts it, the run reports the fit (summary, JSON, CSV) and releases at
/// the closed form; the plane's force (a constraint of no contact) is not the sphere's to produce
/// and does not spoil the fit. With `--set tilt=0.1`, which the build never saw, the run fails.
#[test]
fn a_declared_reaction_that_cannot_produce_the_constraint_force_fails_the_run() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/particle_off_sphere.toml");
    let v = json_of(&mechgen(&[
        "run", file, "--t-end", "3", "--rtol", "1e-11", "--atol", "1e-12", "--json",
    ]));
    let fit = &v["reaction_residual"];
    assert!(
        fit["max"].as_f64().unwrap() < 1e-12 && fit["contacts"]["sphere"].as_f64().unwrap() < 1e-12,
        "{fit}"
    );
    assert_eq!(fit["tolerance"].as_f64(), Some(1e-6));
    let e = &v["events"][0];
    let (x, y) = (e["q"]["x"].as_f64().unwrap(), e["q"]["y"].as_f64().unwrap());
    let exact = (2.0 + 0.1f64 * 0.1 / 9.81) / 3.0;
    assert!(
        (e["kind"] == "release") && (y / x.hypot(y) - exact).abs() < 1e-9,
        "{e}: cos θ {} vs {exact}",
        y / x.hypot(y)
    );
    assert!(stdout(&mechgen(&["run", file, "--t-end", "0.1"]))
        .contains("reaction fit          max |H x - A'lambda| / |A'lambda| = "));

    let csv = std::env::temp_dir().join(format!("mechgen-fit-{}.csv", std::process::id()));
    let o = mechgen(&["run", file, "--t-end", "0.5", "--csv", csv.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let _ = std::fs::remove_file(&csv);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col =
        header.iter().position(|&c| c == "residual:sphere").expect("a residual:sphere column");
    let worst = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "residual:sphere up to {worst:e}");

    let o = mechgen(&["run", file, "--t-end", "3", "--set", "tilt=0.1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let err = stderr(&o);
    assert!(err.contains("the declared reactions of contact sphere cannot produce the constraint force: residual 1.0e-1"), "{err}");
    assert!(err.contains("check `at`") && err.contains("at t = 0 in mode 'sliding'"), "{err}");
}

/// Every command has a help page (`CMD --help`, `CMD -h`, `help CMD`) on standard output, exit
/// 0, that names its arguments and options.
#[test]
fn every_command_has_a_help_page_with_its_options() {
    let commands: &[(&str, &[&str])] = &[
        ("list", &[]),
        (
            "run",
            &[
                "<MODEL>",
                "--mode <NAME>",
                "--t-end <T>",
                "--method <NAME>",
                "--rtol <R>",
                "--atol <A>",
                "--dt <H>",
                "--stabilization <S>",
                "--baumgarte <A[,B]>",
                "--set <NAME=VALUE>",
                "--backend <B>",
                "--no-switch",
                "--csv <FILE>",
                "--sample <DT>",
                "--json",
            ],
        ),
        (
            "work-precision",
            &[
                "<MODEL>",
                "--mode <NAME>",
                "--methods <M1,M2,..>",
                "--tols <T1,T2,..>",
                "--steps <H1,H2,..>",
                "--t-end <T>",
                "--repeats <N>",
                "--reference <R>",
                "--stabilization <S>",
                "--baumgarte <A[,B]>",
                "--set <NAME=VALUE>",
                "--out <DIR>",
                "--long <T_LONG>",
            ],
        ),
        ("paper", &["--out <DIR>", "[default: out/paper]"]),
        ("check", &["<FILE>"]),
        ("bench", &["<MODEL>", "--mode <NAME>", "--json", "--seconds <S>", "[default: 0.3]"]),
        ("stress", &["--out <DIR>", "--quick", "[default: docs/stress]"]),
        (
            "sweep",
            &[
                "<MODEL>",
                "merge",
                "--grid <NAME=START:STOP:COUNT|NAME=V1,V2,..>",
                "--random <N>",
                "--seed <S>",
                "--dist <NAME=uniform(A,B)|NAME=normal(MU,SIGMA)>",
                "--cases <FILE.csv>",
                "--jobs <N>",
                "--shard <K/N>",
                "--out <FILE.csv>",
                "--events <K>",
                "--plot <COLUMN>",
                "--json",
                "--t-end <T>",
                "--set <NAME=VALUE>",
            ],
        ),
        ("completions", &["<SHELL>", "bash", "elvish", "fish", "powershell", "zsh"]),
    ];
    let general = stdout(&mechgen(&["--help"]));
    assert_eq!(
        commands_of(&general),
        commands.iter().map(|(c, _)| *c).chain(["help"]).collect::<Vec<_>>(),
        "{general}"
    );
    for (command, options) in commands {
        for args in [&[command, "--help"][..], &[command, "-h"], &["help", command]] {
            let o = mechgen(args);
            assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
            assert!(stderr(&o).is_empty(), "{args:?}: {}", stderr(&o));
            let out = stdout(&o);
            assert!(out.contains(&format!("Usage: mechgen {command}")), "{args:?}: {out}");
            for option in options.iter().chain(&["-h, --help"]) {
                assert!(out.contains(option), "{args:?}: {option} missing from\n{out}");
            }
        }
    }
    // The defaults, from the constants the options use.
    let run = stdout(&mechgen(&["run", "--help"]));
    for default in ["[default: 10]", "[default: dopri5]", "[default: 1e-8]", "[default: 1e-10]"] {
        assert!(run.contains(default), "{default} missing from\n{run}");
    }
    let o = mechgen(&["--version"]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(stdout(&o), format!("mechgen {}\n", env!("CARGO_PKG_VERSION")));
}

/// `mechgen completions SHELL` prints the completion script of every shell clap_complete knows,
/// with the commands and their options in it.
#[test]
fn completions_print_a_script_for_every_shell() {
    let o = mechgen(&["completions", "bash"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bash = stdout(&o);
    assert!(bash.contains("_mechgen()") && bash.contains("complete -F _mechgen"), "{bash}");
    for word in ["work-precision", "completions", "--no-switch", "--t-end", "dop853", "projection"]
    {
        assert!(bash.contains(word), "{word} missing from the bash script");
    }
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let o = mechgen(&["completions", shell]);
        assert_eq!(o.status.code(), Some(0), "{shell}: {}", stderr(&o));
        let script = stdout(&o);
        assert!(script.contains("mechgen") && script.contains("no-switch"), "{shell}: {script}");
    }
    let err = assert_bad_input(&["completions", "tcsh"]);
    assert!(err.contains("[possible values: bash, elvish, fish, powershell, zsh]"), "{err}");
    let err = assert_bad_input(&["completions"]);
    assert!(err.contains("<SHELL>"), "{err}");
}

/// An unknown option, in every command and before any: exit 2, one line naming it; an unknown
/// command likewise.
#[test]
fn unknown_options_and_commands_exit_2() {
    for args in [
        &["--frob"][..],
        &["list", "--frob"],
        &["run", "pendulum", "--frob"],
        &["work-precision", "pendulum", "--frob"],
        &["paper", "--frob"],
        &["check", "models/pendulum.toml", "--frob"],
        &["bench", "pendulum", "--frob"],
        &["stress", "--frob"],
        &["completions", "bash", "--frob"],
    ] {
        let err = assert_bad_input(args);
        assert!(err.contains("unexpected argument '--frob' found"), "{args:?}: {err}");
    }
    let err = assert_bad_input(&["frobnicate"]);
    assert!(err.contains("unrecognized subcommand 'frobnicate'"), "{err}");
    let err = assert_bad_input(&["runn", "pendulum"]);
    assert!(err.contains("a similar subcommand exists: 'run'"), "{err}");
    let err = assert_bad_input(&["help", "frob"]);
    assert!(err.contains("'frob'"), "{err}");
    let err = assert_bad_input(&["list", "pendulum"]);
    assert!(err.contains("unexpected argument 'pendulum'"), "{err}");
}

/// Each value that cannot work is refused by the option's own check, in every command that takes
/// it: exit 2, one line naming the option and the value, nothing run or written.
#[test]
fn hostile_values_are_refused_with_exit_2() {
    let dir = tmpdir("hostile");
    let csv = dir.join("x.csv");
    let csv = csv.to_str().unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["bench", "pendulum", "--seconds", "0"], "'0' for '--seconds <S>'"),
        (&["bench", "pendulum", "--seconds", "-1"], "'-1' for '--seconds <S>'"),
        (&["bench", "pendulum", "--seconds", "3601"], "at most 3600"),
        (&["bench", "pendulum", "--seconds", "inf"], "expected a finite number"),
        (&["bench", "pendulum", "--seconds", "nan"], "expected a finite number"),
        (&["run", "pendulum", "--rtol", "2.2e-15"], "below what f64 arithmetic can reach"),
        (&["run", "pendulum", "--rtol", "0"], "'0' for '--rtol <R>': must be > 0"),
        (&["run", "pendulum", "--atol", "-1e-9"], "'-1e-9' for '--atol <A>': must be >= 0"),
        (&["run", "pendulum", "--t-end", "1e400"], "expected a finite number"),
        (&["run", "pendulum", "--dt", "-0.1"], "'-0.1' for '--dt <H>': must be > 0"),
        (&["run", "pendulum", "--method", "rk4", "--dt", "1e-7"], "1.0e8 fixed steps"),
        (&["run", "pendulum", "--csv", csv, "--sample", "1e-7"], "1.0e8 CSV rows"),
        (&["run", "pendulum", "--csv", csv, "--sample", "0"], "'0' for '--sample <DT>'"),
        (&["run", "pendulum", "--sample", "0.01"], "needs --csv FILE"),
        (&["run", "pendulum", "--csv", ""], "'' for '--csv <FILE>': needs a file name"),
        (&["run", "pendulum", "--baumgarte", "1,0", "--csv", csv], "gains must be > 0"),
        (&["run", "pendulum", "--set", "g=inf", "--csv", csv], "g: expected a finite number"),
        (&["run", "pendulum", "--backend", "generated", "--set", "g"], "needs NAME=VALUE"),
        (&["work-precision", "pendulum", "--out", out, "--tols", "1e-16"], "below what f64"),
        (&["work-precision", "pendulum", "--out", out, "--tols", "1e-3,"], "without empty items"),
        (&["work-precision", "pendulum", "--out", out, "--steps", "1e-7"], "1.0e8 fixed steps"),
        (
            &["work-precision", "pendulum", "--out", out, "--steps", "1e-4", "--long", "1e4"],
            "1.0e8 fixed steps",
        ),
        (&["work-precision", "pendulum", "--out", out, "--repeats", "-1"], "'-1' for '--repeats"),
        (&["work-precision", "pendulum", "--out", ""], "'' for '--out <DIR>': needs a directory"),
        (&["stress", "--out", ""], "needs a directory"),
        (&["paper", "--out="], "needs a directory"),
    ];
    for (args, says) in cases {
        let err = assert_bad_input(args);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(entries(&dir).is_empty(), "nothing written: {:?}", entries(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Options whose values cannot work are refused before anything runs: exit 2, one
/// line, no panic, nothing written.
#[cfg(feature = "studies")]
#[test]
fn option_values_that_cannot_work_are_refused_up_front() {
    let dir = std::env::temp_dir().join(format!("mechgen-ranges-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let (csv, file) = (dir.join("x.csv"), file.to_str().unwrap().to_string());
    let model_file = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/drop_onto_floor.toml");
    let cases: &[(&[&str], &str)] = &[
        // Was a panic: 'cannot convert float seconds to Duration'.
        (
            &["bench", "pendulum", "--seconds", "1e20"],
            "'--seconds <S>': must be > 0 and at most 3600",
        ),
        // Was 4 GB of CSV in a minute, and 52 s of rk4 steps to the step cap.
        (
            &["run", "pendulum", "--sample", "1e-300", "--csv", csv.to_str().unwrap()],
            "means 1.0e301 CSV rows; at most 1e7",
        ),
        (
            &["run", "pendulum", "--method", "rk4", "--dt", "1e-300"],
            "means 1.0e301 fixed steps; at most 1e7",
        ),
        (&["work-precision", "pendulum", "--steps", "1e-300"], "means 1.0e301 fixed steps"),
        // Was silently ignored.
        (
            &["run", "pendulum", "--sample", "0.1"],
            "--sample sets the rows of the CSV and needs --csv",
        ),
        // Was exit 1 at t = 0.
        (&["run", "pendulum", "--rtol", "1e-300"], "below what f64 arithmetic can reach"),
        (
            &["work-precision", "pendulum", "--tols", "1e-8,1e-300"],
            "below what f64 arithmetic can reach",
        ),
        // Was the interpreter, silently.
        (
            &["run", model_file, "--backend", "generated"],
            "is a model file, which runs on the interpreted backend",
        ),
        // Was exit 1 after the work.
        (&["stress", "--out", &file], "exists and is not a directory"),
        (&["paper", "--out", &file], "exists and is not a directory"),
        (&["work-precision", "pendulum", "--out", &file], "exists and is not a directory"),
    ];
    for (args, says) in cases {
        let err = assert_bad_input(args);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!csv.exists(), "no CSV written");
    // At the limits: accepted.
    let o = mechgen(&["run", "pendulum", "--t-end", "0.01", "--rtol", "3e-15", "--atol", "1e-15"]);
    assert_ne!(o.status.code(), Some(2), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A reader that goes away does not make the tool panic: `mechgen run … | head -1`.
/// The summary of a model with a long doc string is longer than a pipe's buffer, so the write
/// meets the closed pipe for certain.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::io::Read;
    let dir = std::env::temp_dir().join(format!("mechgen-pipe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/drop_onto_floor.toml"
    ))
    .unwrap();
    let long_doc = format!("doc = \"{}\"", "a falling particle, ".repeat(20_000));
    let file = dir.join("long_doc.toml");
    std::fs::write(
        &file,
        source.replacen(
            &source.lines().find(|l| l.starts_with("doc = ")).unwrap().to_string(),
            &long_doc,
            1,
        ),
    )
    .unwrap();
    for json in [false, true] {
        let mut args = vec!["run", file.to_str().unwrap(), "--t-end", "0.4"];
        if json {
            args.push("--json");
        }
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mechgen"))
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = [0u8; 1];
        child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
        drop(child.stdout.take()); // `head -c 1` exits
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked") && err.is_empty(), "json = {json}: {err}");
        assert_eq!(o.status.code(), Some(0), "json = {json}: the run itself succeeded");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What a model path is, decided once for `run` and `check`: a path that is not a
/// regular file is refused with what it is, before a byte is read (a FIFO without a writer would
/// block; a device like `/dev/zero` never ends, and is refused the same way, untested here so as
/// not to touch `/dev`); a file beyond 16 MiB is refused by its size; a file that is
/// not UTF-8 gets the line and column of its first bad byte.
#[cfg(unix)]
#[test]
fn model_paths_that_are_not_model_files_are_refused_with_what_they_are() {
    let dir = tmpdir("paths");
    let fifo = dir.join("model.toml");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let subdir = dir.join("dir.toml");
    std::fs::create_dir(&subdir).unwrap();
    let (l1, l2) = (dir.join("loop1.toml"), dir.join("loop2.toml"));
    std::os::unix::fs::symlink(&l2, &l1).unwrap();
    std::os::unix::fs::symlink(&l1, &l2).unwrap();
    let dangling = dir.join("dangling.toml");
    std::os::unix::fs::symlink(dir.join("nothing"), &dangling).unwrap();
    let big = dir.join("big.toml");
    std::fs::File::create(&big).unwrap().set_len(17 * 1024 * 1024).unwrap(); // sparse
    let latin1 = dir.join("latin1.toml");
    std::fs::write(&latin1, b"[model]\nname = \"caf\xe9\"\n").unwrap();
    let path = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let cases = [
        (path(&fifo), "is a FIFO (named pipe), not a regular file".to_string()),
        (path(&subdir), "is a directory, not a regular file".to_string()),
        (path(&l1), "Too many levels of symbolic links".to_string()),
        (path(&dangling), "is a symbolic link to nothing".to_string()),
        (
            path(&big),
            "has 17825792 bytes; model files are limited to 16777216 bytes (16 MiB)".to_string(),
        ),
        (
            path(&latin1),
            format!("{}:2:12: the model file is not valid UTF-8 there (byte 0xe9)", path(&latin1)),
        ),
    ];
    for (p, says) in &cases {
        for command in ["run", "check"] {
            let err = assert_bad_input(&[command, p]);
            assert!(err.contains(says.as_str()), "{command} {p}: {err}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where `--csv` writes: a symbolic link is followed and stays a link, a FIFO is
/// written as it is (not replaced by a regular file), the model file being run is refused, a
/// name near the 255-byte limit still gets its temporary file, and no temporary file is left.
#[cfg(unix)]
#[test]
fn csv_destinations_are_never_clobbered() {
    let dir = tmpdir("csvdest");
    let target = dir.join("target.csv");
    std::fs::write(&target, "old\n").unwrap();
    let link = dir.join("link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = mechgen(&["run", "pendulum", "--t-end", "0.1", "--csv", link.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link is kept");
    assert!(
        std::fs::read_to_string(&target).unwrap().starts_with("t,"),
        "its target holds the CSV"
    );

    let fifo = dir.join("fifo.csv");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let o = mechgen(&["run", "pendulum", "--t-end", "0.1", "--csv", fifo.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = reader.join().unwrap();
    assert!(text.starts_with("t,") && text.lines().count() > 2, "{text}");
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "still a FIFO");

    let model = dir.join("model.toml");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/models/pendulum.toml"), &model).unwrap();
    let before = std::fs::read(&model).unwrap();
    let err = assert_bad_input(&[
        "run",
        model.to_str().unwrap(),
        "--t-end",
        "0.1",
        "--csv",
        model.to_str().unwrap(),
    ]);
    assert!(err.contains("is the model file being run"), "{err}");
    assert_eq!(std::fs::read(&model).unwrap(), before, "the model file is untouched");
    let err = assert_bad_input(&[
        "run",
        "pendulum",
        "--csv",
        concat!(env!("CARGO_MANIFEST_DIR"), "/models/pendulum.toml"),
    ]);
    assert!(err.contains("is the model file being run"), "{err}");

    let long = dir.join(format!("{}.csv", "a".repeat(250)));
    let o = mechgen(&["run", "pendulum", "--t-end", "0.1", "--csv", long.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(long.is_file());

    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            format!("{}.csv", "a".repeat(250)),
            "fifo.csv".into(),
            "link.csv".into(),
            "model.toml".into(),
            "target.csv".into()
        ],
        "no temporary file left"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The signals of `mechgen`: SIGTERM, SIGINT and SIGHUP during a long `--csv` run
/// remove the temporary file (which was left behind, 25-62 MB) and end the process by the
/// signal (status 128 + N in a shell); the destination is not created. A signal this test
/// process ignores (it would be inherited, and `mechgen` keeps it ignored) is skipped.
#[cfg(unix)]
#[test]
fn signals_remove_the_temporary_files() {
    use std::os::unix::process::ExitStatusExt;
    let ignored = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("SigIgn:"))
                .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        })
        .unwrap_or(0);
    for (name, number) in [("TERM", 15), ("INT", 2), ("HUP", 1)] {
        if ignored & (1 << (number - 1)) != 0 {
            eprintln!("SIG{name} is ignored by this test process: not tested");
            continue;
        }
        let dir = tmpdir(&format!("signal-{name}"));
        let csv = dir.join("out.csv");
        // 1e6 rows over a long run: far longer than the test waits.
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mechgen"))
            .args([
                "run",
                "pendulum",
                "--t-end",
                "1e6",
                "--sample",
                "1",
                "--rtol",
                "1e-12",
                "--csv",
                csv.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let started = std::time::Instant::now();
        while entries(&dir).is_empty() {
            assert!(
                child.try_wait().unwrap().is_none(),
                "SIG{name}: the run ended before its temporary file was seen"
            );
            assert!(started.elapsed().as_secs() < 60, "SIG{name}: no temporary file");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let temp = entries(&dir);
        assert!(
            temp.len() == 1 && temp[0].starts_with(".out.csv.") && temp[0].ends_with(".tmp"),
            "{temp:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(300)); // into the simulation
        assert!(child.try_wait().unwrap().is_none(), "SIG{name}: the run is still going");
        let pid = child.id().to_string();
        assert!(std::process::Command::new("kill")
            .args([&format!("-{name}"), &pid])
            .status()
            .unwrap()
            .success());
        let o = child.wait_with_output().unwrap();
        assert!(
            o.status.signal() == Some(number) || o.status.code() == Some(128 + number),
            "SIG{name}: {:?}, {}",
            o.status,
            stderr(&o)
        );
        assert_eq!(
            entries(&dir),
            Vec::<String>::new(),
            "SIG{name}: temporary file removed, no CSV"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// `--csv -`: the CSV on standard output, header first and nothing else; the summary
/// (or `--json`) on standard error. A reader that goes away stops the run quietly, exit 0.
#[test]
fn csv_to_stdout_and_the_summary_to_stderr() {
    for json in [false, true] {
        let mut args = vec!["run", "pendulum", "--t-end", "0.5", "--csv", "-"];
        if json {
            args.push("--json");
        }
        let o = mechgen(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let out = stdout(&o);
        let mut lines = out.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header[0], "t", "{out}");
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|c| c.parse::<f64>().unwrap_or_else(|_| panic!("bad cell '{c}' in {l}")))
                    .collect()
            })
            .collect();
        assert!(rows.len() > 10 && rows.iter().all(|r| r.len() == header.len()), "{out}");
        assert_eq!(rows.last().unwrap()[0], 0.5);
        let err = stderr(&o);
        if json {
            let v: Value =
                serde_json::from_str(&err).unwrap_or_else(|e| panic!("not JSON ({e}): {err}"));
            assert_eq!(v["csv"]["rows"], rows.len());
        } else {
            assert!(
                err.starts_with("model ")
                    && err.contains("pendulum")
                    && err.contains(&format!("({} rows)", rows.len())),
                "{err}"
            );
        }
    }

    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mechgen"))
        .args(["run", "pendulum", "--t-end", "1e5", "--sample", "0.01", "--csv", "-"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap(); // `head -1`
    assert!(first.starts_with("t,"), "{first}");
    let started = std::time::Instant::now();
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked") && !err.contains("error:"), "{err}");
    assert!(
        err.contains("stopped")
            && err.contains("the reader of the CSV on standard output went away"),
        "{err}"
    );
    assert!(started.elapsed().as_secs() < 20, "the run stopped when its reader went away");
}

/// `mechgen CMD ARGS` with `input` on its standard input.
fn mechgen_with_stdin(args: &[&str], input: Vec<u8>) -> Output {
    use std::io::Write;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mechgen"))
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // The command may stop reading early (a model beyond the limit): a closed pipe is fine.
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let o = child.wait_with_output().unwrap();
    writer.join().unwrap();
    o
}

/// A model read from standard input, `-`: `check -` and `run -` read the text with
/// the bounds of a model file (16 MiB, UTF-8) and name it `<stdin>` in their diagnostics.
#[test]
fn models_read_from_stdin() {
    let good = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/models/pendulum.toml")).unwrap();
    let o = mechgen_with_stdin(&["check", "-"], good.clone());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("model           pendulum (<stdin>)"), "{}", stdout(&o));

    let dir = tmpdir("stdin");
    let csv = dir.join("p.csv");
    let o =
        mechgen_with_stdin(&["run", "-", "--t-end", "0.5", "--csv", csv.to_str().unwrap()], good);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("interpreted backend"), "{}", stdout(&o));
    let (header, rows) = read_csv(&csv);
    assert_eq!((header[0].as_str(), rows.last().unwrap()[0]), ("t", 0.5));
    std::fs::remove_dir_all(&dir).unwrap();

    let err = assert_bad_input(&["run", "-", "--backend", "generated"]);
    assert!(err.contains("'-' is a model file"), "{err}");

    let bad = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/codegen/tests/bad_models/01_unclosed_table_header.toml"
    ))
    .unwrap();
    for command in ["check", "run"] {
        let o = mechgen_with_stdin(&[command, "-"], bad.clone());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{command}: {err}");
        assert!(
            err.contains("--> <stdin>:5:13") && err.contains("invalid table header"),
            "{command}: {err}"
        );
        assert!(stdout(&o).is_empty());

        let o = mechgen_with_stdin(&[command, "-"], b"[model]\nname = \"caf\xe9\"\n".to_vec());
        assert_eq!(o.status.code(), Some(2));
        assert!(
            stderr(&o).starts_with(
                "error: <stdin>:2:12: the model file is not valid UTF-8 there (byte 0xe9)"
            ),
            "{command}: {}",
            stderr(&o)
        );

        let o = mechgen_with_stdin(&[command, "-"], vec![b' '; 16 * 1024 * 1024 + 1]);
        assert_eq!(o.status.code(), Some(2));
        assert!(
            stderr(&o).contains("more than 16777216 bytes (16 MiB)"),
            "{command}: {}",
            stderr(&o)
        );
    }
}
