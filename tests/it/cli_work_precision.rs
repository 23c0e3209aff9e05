//! `mechgen work-precision`: the files it writes (CSV columns and rows, figures), failed runs as
//! rows, `--long`, and exit code 2 on bad input. Never its timings (machines are shared and
//! noisy): only that errors fall with the tolerance.

use crate::common::cli::{entries, mechgen, stderr, stdout, tmpdir};
use std::path::Path;

const HEADER: &str =
    "method,tol,h,error,max_position_residual,max_velocity_residual,rhs_evals,steps,rejected,wall_median_s,status,message";

/// The cells of one CSV record; a quoted cell (the message) may hold commas.
fn cells(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                out.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(String::new()),
            c => out.last_mut().unwrap().push(c),
        }
    }
    out
}

/// Header and records of a CSV file.
fn read_csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let n = header.split(',').count();
    let rows: Vec<Vec<String>> = lines.map(cells).collect();
    for r in &rows {
        assert_eq!(r.len(), n, "record {r:?}");
    }
    (header, rows)
}

fn assert_picture(dir: &Path, stem: &str) {
    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
    let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
    assert!(png.len() > 1000, "{stem}.png: {} bytes", png.len());
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png signature");
}

#[test]
fn quick_sweep_on_the_pendulum() {
    let dir = tmpdir("sweep");
    let o = mechgen(&[
        "work-precision",
        "pendulum",
        "--t-end",
        "1",
        "--tols",
        "1e-4,1e-6,1e-8",
        "--repeats",
        "1",
        "--methods",
        "dopri5,dop853,radau5,rk4",
        "--steps",
        "0.01,0.005",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Not a terminal: no progress on stderr.
    assert!(stderr(&o).is_empty(), "stderr: {}", stderr(&o));

    let (header, rows) = read_csv(&dir.join("pendulum.csv"));
    assert_eq!(header, HEADER);
    let expected: Vec<(&str, &str, &str)> = ["dopri5", "dop853", "radau5"]
        .iter()
        .flat_map(|m| ["1e-4", "1e-6", "1e-8"].map(|t| (*m, t, "")))
        .chain([("rk4", "", "0.01"), ("rk4", "", "0.005")])
        .collect();
    assert_eq!(rows.len(), expected.len());
    for (r, (method, tol, h)) in rows.iter().zip(&expected) {
        assert_eq!(r[0], *method);
        assert_eq!(r[1].parse::<f64>().ok(), tol.parse::<f64>().ok(), "{r:?}");
        assert_eq!(r[2].parse::<f64>().ok(), h.parse::<f64>().ok(), "{r:?}");
        assert_eq!(r[10], "ok", "{r:?}");
        assert_eq!(r[11], "");
        let error: f64 = r[3].parse().unwrap();
        assert!(error > 0.0 && error < 1e-2, "{r:?}");
        let evals: u64 = r[6].parse().unwrap();
        let steps: u64 = r[7].parse().unwrap();
        assert!(evals > steps && steps > 0, "{r:?}");
        // The rod holds to about the tolerance.
        assert!(r[4].parse::<f64>().unwrap() < 1e-2, "{r:?}");
        assert!(r[9].parse::<f64>().unwrap() > 0.0, "{r:?}");
    }
    // Tighter tolerance, smaller error (dopri5 is in its asymptotic range here).
    let dopri5: Vec<f64> =
        rows.iter().filter(|r| r[0] == "dopri5").map(|r| r[3].parse().unwrap()).collect();
    assert!(dopri5.windows(2).all(|w| w[1] < w[0]), "dopri5 errors {dopri5:?}");
    // RK4 is of order 4: halving h divides the error by about 16.
    let rk4: Vec<f64> =
        rows.iter().filter(|r| r[0] == "rk4").map(|r| r[3].parse().unwrap()).collect();
    let ratio = rk4[0] / rk4[1];
    assert!((8.0..32.0).contains(&ratio), "rk4 errors {rk4:?}");

    for stem in ["pendulum", "pendulum-evals"] {
        assert_picture(&dir, stem);
    }
    let svg = std::fs::read_to_string(dir.join("pendulum.svg")).unwrap();
    for text in ["dopri5", "dop853", "radau5", "rk4", "pendulum", "swinging", "t_end = 1"] {
        assert!(svg.contains(text), "{text} missing from the SVG");
    }
    // Nothing else, no temporary file.
    assert_eq!(
        entries(&dir),
        [
            "pendulum-evals.png",
            "pendulum-evals.svg",
            "pendulum.csv",
            "pendulum.png",
            "pendulum.svg"
        ]
    );

    let out = stdout(&o);
    for part in [
        "pendulum",
        "dop853 at rtol = atol = 1e-13",
        "reference check",
        "max(1, |x_ref|)",
        "tol 1e-6",
        "h 0.005",
        "written:",
    ] {
        assert!(out.contains(part), "{part} missing:\n{out}");
    }
    assert!(out.contains(dir.join("pendulum.csv").to_str().unwrap()), "{out}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn long_runs_sample_energy_and_drift() {
    let dir = tmpdir("long");
    let o = mechgen(&[
        "work-precision",
        "pendulum",
        "--t-end",
        "1",
        "--tols",
        "1e-5,1e-6,1e-7",
        "--methods",
        "dopri5,dop853",
        "--repeats",
        "1",
        "--long",
        "20",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (header, rows) = read_csv(&dir.join("pendulum-long.csv"));
    assert_eq!(header, "method,tol,h,t,energy_error,position_residual,velocity_residual");
    for method in ["dopri5", "dop853"] {
        let mine: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == method).collect();
        assert!(mine.len() > 100, "{method}: {} samples", mine.len());
        // At the middle tolerance; from t = 0 (no energy error yet) to t = 20.
        assert!(mine.iter().all(|r| r[1].parse::<f64>().unwrap() == 1e-6));
        let t: Vec<f64> = mine.iter().map(|r| r[3].parse().unwrap()).collect();
        assert_eq!((t[0], *t.last().unwrap()), (0.0, 20.0), "{method}");
        assert!(t.windows(2).all(|w| w[1] > w[0]), "{method}: time not increasing");
        assert_eq!(mine[0][4].parse::<f64>().unwrap(), 0.0);
        let energy_error = mine.iter().map(|r| r[4].parse::<f64>().unwrap()).fold(0.0, f64::max);
        assert!(energy_error > 0.0 && energy_error < 1e-2, "{method}: energy error {energy_error}");
    }
    assert_picture(&dir, "pendulum-long");
    let svg = std::fs::read_to_string(dir.join("pendulum-long.svg")).unwrap();
    assert!(svg.contains("energy error") && svg.contains("position residual"), "panels");
    assert!(stdout(&o).contains("long runs to t = 20"), "{}", stdout(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run that fails is a row, not an abort: RK4 with a step far outside its stability region on
/// the stiff spring blows up (the run's growth check stops it before it overflows).
#[test]
fn a_failing_run_is_a_row() {
    let dir = tmpdir("fail");
    let o = mechgen(&[
        "work-precision",
        "stiff_spring_pendulum",
        "--t-end",
        "10",
        "--methods",
        "rk4",
        "--steps",
        "0.1,0.01",
        "--repeats",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (_, rows) = read_csv(&dir.join("stiff_spring_pendulum.csv"));
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0][10], "failed", "{:?}", rows[0]);
    assert!(rows[0][11].contains("the state blew up"), "{:?}", rows[0]);
    assert!(rows[0][3..10].iter().all(String::is_empty), "{:?}", rows[0]);
    assert_eq!(rows[1][10], "ok", "{:?}", rows[1]);
    assert!(stdout(&o).contains("failed: "), "{}", stdout(&o));
    assert_picture(&dir, "stiff_spring_pendulum");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A model file runs on the interpreted backend; `--mode` goes into the file names.
#[test]
fn model_file_and_mode_in_the_stem() {
    let dir = tmpdir("file");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/models/pendulum.toml");
    let o = mechgen(&[
        "work-precision",
        file,
        "--mode",
        "swinging",
        "--t-end",
        "0.5",
        "--methods",
        "dopri5",
        "--tols",
        "1e-5",
        "--repeats",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("interpreted backend"), "{}", stdout(&o));
    assert_eq!(
        entries(&dir),
        [
            "pendulum-swinging-evals.png",
            "pendulum-swinging-evals.svg",
            "pendulum-swinging.csv",
            "pendulum-swinging.png",
            "pendulum-swinging.svg"
        ]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_exits_2() {
    let dir = tmpdir("bad");
    let out = dir.to_str().unwrap();
    for (args, expect) in [
        (
            &["work-precision", "pendulum", "--methods", "dopri5,rk5"][..],
            "a similar value exists: 'rk4'",
        ),
        (&["work-precision", "pendulm"], "did you mean 'pendulum'"),
        (&["work-precision", "pendulum", "--mode", "swingin"], "did you mean 'swinging'"),
        (&["work-precision", "pendulum", "--tols", "1e-4,0"], "'--tols <T1,T2,..>': must be > 0"),
        (&["work-precision", "pendulum", "--tols", "1e-4,-1e-6"], "'-1e-6' for '--tols"),
        (&["work-precision", "pendulum", "--steps", "0.01", "--methods", "dopri5"], "rk4"),
        (&["work-precision", "pendulum", "--repeats", "0"], "--repeats"),
        (&["work-precision", "pendulum", "--reference", "analytic"], "closed-form"),
        (
            &["work-precision", "pendulum", "--stabilization", "projektion"],
            "a similar value exists: 'projection'",
        ),
        (&["work-precision", "pendulum", "--set", "gg=1"], "did you mean 'g'"),
        (&["work-precision", "pendulum", "--tol", "1e-3"], "a similar argument exists: '--tols'"),
        (&["work-precision"], "required arguments were not provided: <MODEL>"),
    ] {
        let args: Vec<&str> = args.iter().copied().chain(["--out", out]).collect();
        let o = mechgen(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(expect),
            "{args:?}: expected '{expect}' in: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(o.stdout.is_empty(), "{args:?}: printed on stdout");
    }
    // Nothing was run, nothing written.
    assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn help() {
    for args in [&["work-precision", "--help"][..], &["help", "work-precision"]] {
        let o = mechgen(args);
        assert_eq!(o.status.code(), Some(0));
        let out = stdout(&o);
        for opt in [
            "--methods",
            "--tols",
            "--steps",
            "--t-end",
            "--repeats",
            "--reference",
            "--stabilization",
            "--baumgarte",
            "--set",
            "--out",
            "--long",
        ] {
            assert!(out.contains(opt), "{opt} missing from the help");
        }
    }
}
