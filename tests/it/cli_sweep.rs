//! `mechgen sweep` and `mechgen sweep merge`: the table does not depend on `--jobs`, a row is the
//! run alone, shards merge into the whole, a failing case is a row, random and tabled cases,
//! the heat map, and bad input (exit 2, one `error:` line, nothing written).

use crate::common::cli::{mechgen, stderr, stdout, tmpdir};
use std::path::Path;

/// The sphere's S2 over a 3 × 3 grid of its spin and position, to t = 3.
const GRID: &[&str] = &[
    "sweep",
    "sphere_skew_lines",
    "--t-end",
    "3",
    "--grid",
    "omega0=-2:-1:3",
    "--grid",
    "X0=2,2.5,3",
];

/// A table: its comment lines, its column names, its rows.
struct Table {
    comments: Vec<String>,
    columns: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Table {
        let text = std::fs::read_to_string(path).unwrap();
        let comments =
            text.lines().take_while(|l| l.starts_with('#')).map(str::to_string).collect();
        let body: String =
            text.lines().filter(|l| !l.starts_with('#')).map(|l| l.to_string() + "\n").collect();
        let mut r = csv::Reader::from_reader(body.as_bytes());
        let columns = r.headers().unwrap().iter().map(str::to_string).collect();
        let rows = r.records().map(|r| r.unwrap().iter().map(str::to_string).collect()).collect();
        Table { comments, columns, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.columns.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
    }

    fn cell(&self, row: usize, name: &str) -> &str {
        &self.rows[row][self.col(name)]
    }

    /// The rows without `wall_s`, the one column that may differ between two runs.
    fn without_wall(&self) -> Vec<Vec<String>> {
        let w = self.col("wall_s");
        self.rows
            .iter()
            .map(|r| {
                r.iter().enumerate().filter(|(i, _)| *i != w).map(|(_, c)| c.clone()).collect()
            })
            .collect()
    }
}

fn sweep(extra: &[&str], out: &Path) -> std::process::Output {
    let mut args: Vec<&str> = GRID.to_vec();
    args.extend_from_slice(extra);
    let out = out.to_str().unwrap();
    args.extend_from_slice(&["--out", out]);
    mechgen(&args)
}

#[test]
fn the_table_does_not_depend_on_jobs_and_a_row_is_the_run_alone() {
    let dir = tmpdir("sweep_jobs");
    let (one, two) = (dir.join("one.csv"), dir.join("two.csv"));
    for (jobs, path) in [("1", &one), ("2", &two)] {
        let o = sweep(&["--jobs", jobs], path);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(stdout(&o).contains("status      ok 9"), "{}", stdout(&o));
    }
    let (a, b) = (Table::read(&one), Table::read(&two));
    assert_eq!(a.comments, b.comments);
    assert_eq!(a.without_wall(), b.without_wall());
    assert_eq!(a.rows.len(), 9);
    // Case order: the first axis varies slowest.
    for (i, row) in a.rows.iter().enumerate() {
        assert_eq!(row[0], i.to_string());
    }
    assert_eq!((a.cell(1, "omega0"), a.cell(1, "X0")), ("-2", "2.5"));
    assert_eq!((a.cell(3, "omega0"), a.cell(3, "X0")), ("-1.5", "2"));
    // Row 5 is `mechgen run` with the same values: the same final state, bit for bit.
    let o = mechgen(&[
        "run",
        "sphere_skew_lines",
        "--t-end",
        "3",
        "--set",
        "omega0=-1.5",
        "--set",
        "X0=3",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let run: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(a.cell(5, "final_mode"), run["final_mode"].as_str().unwrap());
    for q in ["X", "Y", "Z"] {
        let cell: f64 = a.cell(5, &format!("final.q.{q}")).parse().unwrap();
        assert_eq!(cell, run["final"]["q"][q].as_f64().unwrap(), "final q.{q}");
    }
    let events = run["events"].as_array().unwrap();
    assert_eq!(a.cell(5, "events"), events.len().to_string());
    if let Some(e) = events.first() {
        assert_eq!(a.cell(5, "event1.t").parse::<f64>().unwrap(), e["t"].as_f64().unwrap());
        assert_eq!(a.cell(5, "event1.kind"), e["kind"].as_str().unwrap());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_merge_into_the_whole_sweep() {
    let dir = tmpdir("sweep_shards");
    let whole = dir.join("whole.csv");
    assert_eq!(sweep(&[], &whole).status.code(), Some(0));
    let shard = |k: usize| dir.join(format!("shard{k}.csv"));
    for k in 1..=4 {
        let o = sweep(&["--shard", &format!("{k}/4"), "--jobs", "1"], &shard(k));
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    // 9 cases in 4 shards: 2, 2, 2, 3.
    let sizes: Vec<usize> = (1..=4).map(|k| Table::read(&shard(k)).rows.len()).collect();
    assert_eq!(sizes, [2, 2, 2, 3]);
    let merged = dir.join("merged.csv");
    let s = |k: usize| shard(k).to_str().unwrap().to_string();
    let o = mechgen(&["sweep", "merge", merged.to_str().unwrap(), &s(3), &s(1), &s(4), &s(2)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (w, m) = (Table::read(&whole), Table::read(&merged));
    assert_eq!(w.comments, m.comments, "the merged header is the whole sweep's");
    assert_eq!(w.without_wall(), m.without_wall());

    // Not the shards of one whole sweep: refused, and nothing written.
    let other = dir.join("other.csv");
    let o = mechgen(&[
        "sweep",
        "sphere_skew_lines",
        "--t-end",
        "2",
        "--grid",
        "omega0=-2:-1:3",
        "--grid",
        "X0=2,2.5,3",
        "--shard",
        "2/4",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bad = dir.join("bad.csv");
    let b = bad.to_str().unwrap();
    let other = other.to_str().unwrap().to_string();
    for (files, why) in [
        (vec![s(1), s(2), s(4)], "missing 3/4"),
        (vec![s(1), s(2), s(2), s(3), s(4)], "given twice"),
        (vec![s(1), other, s(3), s(4)], "options differ"),
        (vec![whole.to_str().unwrap().to_string(), s(1)], "numbers of shards differ"),
    ] {
        let mut args = vec!["sweep", "merge", b];
        args.extend(files.iter().map(String::as_str));
        let o = mechgen(&args);
        assert_eq!(o.status.code(), Some(2), "{why}: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{why}: {}", stderr(&o));
        assert!(!bad.exists(), "{why}: a refused merge writes nothing");
    }
    // A shard whose rows were cut: refused, with the row.
    let text = std::fs::read_to_string(shard(4)).unwrap();
    let cut: String =
        text.lines().take(text.lines().count() - 1).map(|l| format!("{l}\n")).collect();
    std::fs::write(shard(4), cut).unwrap();
    let o = mechgen(&["sweep", "merge", b, &s(1), &s(2), &s(3), &s(4)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 rows; shard 4/4 has 3 cases"), "{}", stderr(&o));
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_failing_case_is_a_row() {
    // The pendulum from the horizontal: a vertical velocity is tangent to the circle, a horizontal
    // one is radial, which the rod does not allow (the projection would remove it).
    let dir = tmpdir("sweep_failing");
    let out = dir.join("t.csv");
    let o = mechgen(&[
        "sweep",
        "pendulum",
        "--t-end",
        "1",
        "--grid",
        "u.vx=0,1",
        "--grid",
        "u.vy=0,-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "some runs failed: exit 1");
    assert!(stderr(&o).contains("2 of 4 runs did not end ok"), "{}", stderr(&o));
    let t = Table::read(&out);
    assert_eq!(t.rows.len(), 4, "the whole table is written");
    let status: Vec<&str> = (0..4).map(|i| t.cell(i, "status")).collect();
    assert_eq!(status, ["ok", "ok", "init", "init"]);
    assert!(t.cell(2, "message").contains("prescribed velocity u[0]"), "{}", t.cell(2, "message"));
    assert_eq!(t.cell(2, "final.q.x"), "", "a failed run has no final state");
    assert_eq!(t.cell(1, "t_final"), "1");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn random_and_tabled_cases() {
    let dir = tmpdir("sweep_random");
    let run = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let mut args = vec!["sweep", "pendulum", "--t-end", "0.5"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = mechgen(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        Table::read(&out)
    };
    let dists = ["--dist", "theta0=uniform(0.1,1)", "--dist", "g=normal(9.81,0.1)"];
    let a = run(&[&["--random", "6", "--seed", "3"][..], &dists].concat(), "a.csv");
    let b = run(&[&["--random", "6", "--seed", "3", "--jobs", "1"][..], &dists].concat(), "b.csv");
    let c = run(&[&["--random", "6", "--seed", "4"][..], &dists].concat(), "c.csv");
    assert_eq!(a.without_wall(), b.without_wall(), "the same seed, the same cases");
    assert_ne!(a.cell(0, "theta0"), c.cell(0, "theta0"), "another seed, other cases");
    for i in 0..6 {
        let theta0: f64 = a.cell(i, "theta0").parse().unwrap();
        assert!((0.1..1.0).contains(&theta0), "{theta0}");
    }
    // The same values as a table of cases: the same rows.
    let table = dir.join("cases.csv");
    let text: String = std::iter::once("# drawn above\ntheta0, g\n".to_string())
        .chain((0..6).map(|i| format!("{}, {}\n", a.cell(i, "theta0"), a.cell(i, "g"))))
        .collect();
    std::fs::write(&table, text).unwrap();
    let d = run(&["--cases", table.to_str().unwrap()], "d.csv");
    assert_eq!(a.without_wall(), d.without_wall());
    assert_ne!(a.comments, d.comments, "a different case list, a different sweep id");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(feature = "studies")]
#[test]
fn the_heat_map_is_drawn() {
    let dir = tmpdir("sweep_plot");
    let out = dir.join("t.csv");
    let o = sweep(&["--plot", "event1.t"], &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let svg = std::fs::read_to_string(dir.join("t-event1.t.svg")).unwrap();
    assert!(svg.contains("event1.t over omega0 and X0"), "the title");
    let png = std::fs::read(dir.join("t-event1.t.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_sweeps_exit_2_and_write_nothing() {
    let dir = tmpdir("sweep_bad");
    let out = dir.join("t.csv");
    let o = out.to_str().unwrap();
    let bad_cases = dir.join("bad_cases.csv");
    std::fs::write(&bad_cases, "theta0,g\n0.5,9.81\n0.5,x\n").unwrap();
    let bc = bad_cases.to_str().unwrap();
    let pendulum = |extra: &[&str]| -> Vec<String> {
        ["sweep", "pendulum", "--out", o].iter().chain(extra).map(|s| s.to_string()).collect()
    };
    for (args, says) in [
        (pendulum(&["--grid", "theta0=1:2"]), "a range is START:STOP:COUNT"),
        (pendulum(&["--grid", "theta0=1:2:0"]), "COUNT '0' must be a whole number"),
        (pendulum(&["--grid", "theta0=1,,2"]), "empty item"),
        (pendulum(&["--grid", "theta0"]), "needs NAME=START:STOP:COUNT"),
        (pendulum(&["--grid", "theta0=a,b"]), "is not a number"),
        (pendulum(&["--grid", "theta0=1:nan:3"]), "is not finite"),
        (pendulum(&["--grid", "theta=1,2"]), "no parameter 'theta' (did you mean 'theta0'?)"),
        (pendulum(&["--grid", "q.z=1,2"]), "no coordinate 'q.z'"),
        (pendulum(&["--grid", "g=1,2", "--grid", "g=3"]), "'g' is varied twice"),
        (
            pendulum(&["--grid", "g=1:2:10000", "--grid", "theta0=1:2:10000"]),
            "more than 10000000 cases",
        ),
        (pendulum(&[]), "a sweep needs its cases"),
        (pendulum(&["--random", "5"]), "add --dist"),
        (pendulum(&["--dist", "g=uniform(1,2)"]), "--random"),
        (pendulum(&["--random", "5", "--dist", "g=uniform(2,1)"]), "needs A < B"),
        (pendulum(&["--random", "5", "--dist", "g=poisson(2,1)"]), "unknown distribution"),
        (pendulum(&["--random", "0", "--dist", "g=uniform(1,2)"]), "from 1 to"),
        (pendulum(&["--grid", "g=1,2", "--random", "3", "--dist", "g=uniform(1,2)"]), "one way"),
        (pendulum(&["--cases", bc]), "line 3, column g: value 'x' is not a number"),
        (pendulum(&["--cases", "/nonexistent/cases.csv"]), "cannot be read"),
        (pendulum(&["--grid", "g=1,2", "--shard", "0/3"]), "1 <= K <= N"),
        (pendulum(&["--grid", "g=1,2", "--jobs", "0"]), "from 1 to 1024"),
        (pendulum(&["--grid", "g=1,2", "--events", "65"]), "from 0 to 64"),
        (pendulum(&["--grid", "g=1,2", "--plot", "t_final"]), "two axes"),
        (
            pendulum(&["--grid", "g=1,2", "--grid", "m=1,2", "--plot", "status"]),
            "not a numeric column",
        ),
        (
            pendulum(&["--grid", "g=1,2", "--grid", "m=1,2", "--plot", "t_fnal"]),
            "did you mean 't_final'",
        ),
        (pendulum(&["--grid", "g=1,2", "--method", "rk4"]), "needs the step size"),
        (pendulum(&["--grid", "g=1,2", "--mode", "nope"]), "has no mode 'nope'"),
        (
            ["sweep", "pendulum", "--grid", "g=1,2", "--out", dir.to_str().unwrap()]
                .map(String::from)
                .to_vec(),
            "is a directory",
        ),
        (["sweep", "merge", o].map(String::from).to_vec(), "SHARD_FILES"),
        (["sweep", "merge", o, bc].map(String::from).to_vec(), "not a table of mechgen sweep"),
    ] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let r = mechgen(&args);
        let err = stderr(&r);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: expected '{says}' in: {err}");
        assert!(err.starts_with("error: ") && err.lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote the table");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
