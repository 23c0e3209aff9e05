//! `mechgen stress --quick`: the report and its figures are written, with every section, and the
//! numbers the issue asks the report to show are there (explicit against implicit cost, drift with
//! and without projection, the scale invariances, the reaction-formula accuracy table, the
//! redundant parallelogram through its singular configuration).

use std::process::Command;

#[test]
fn quick_stress_report_has_every_section_and_figure() {
    let dir = std::env::temp_dir().join(format!("mechgen-stress-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_mechgen"))
        .args(["stress", "--quick", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = std::fs::read_to_string(dir.join("REPORT.md")).unwrap();
    for heading in [
        "## 1. A pendulum with a stiff spring",
        "## 2. Constraint drift",
        "## 3. Mass ratios and length scales",
        "## 4. Dependent constraint gradients",
        "### The seed's S1",
        "### A four-bar",
        "### Accuracy of (2.4), (2.5) and (2.6)",
        "## 5. A singular configuration inside a redundant mode",
    ] {
        assert!(report.contains(heading), "missing {heading:?}");
    }
    for stem in ["stiff-spring-work-precision", "drift-long", "drift-long-energy", "four-bar-gram"]
    {
        for ext in ["svg", "png"] {
            let f = dir.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&f).map(|m| m.len() > 1000).unwrap_or(false),
                "{} missing or empty",
                f.display()
            );
        }
    }
    // The projection row of the drift table: residual at round-off.
    let projection =
        report.lines().find(|l| l.starts_with("| projection |")).expect("projection row");
    let max_phi: f64 = projection.split('|').nth(2).unwrap().trim().parse().unwrap();
    assert!(max_phi < 1e-12, "projection drift {max_phi:e}");
    let none = report
        .lines()
        .find(|l| l.starts_with("| none |") && l.matches('|').count() == 9)
        .expect("none row");
    let none_phi: f64 = none.split('|').nth(2).unwrap().trim().parse().unwrap();
    assert!(none_phi > 1e3 * max_phi, "no stabilization should drift: {none_phi:e}");
    singular_configuration_rows(&report);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Section 5: a row per method and amplitude, each either reaching t_end or showing its failure;
/// below π/2 (θ0 = 1) every method reaches t_end with the pendulum's period; the findings are
/// there.
fn singular_configuration_rows(report: &str) {
    let section = &report[report.find("## 5. A singular configuration").unwrap()..];
    let cells = |l: &str| {
        l.split(" | ")
            .map(|c| c.trim_matches(|ch: char| ch == '|' || ch.is_whitespace()).to_string())
            .collect::<Vec<_>>()
    };
    let header = cells(
        section
            .lines()
            .find(|l| l.starts_with("| method | θ0 | outcome"))
            .expect("the runs' table"),
    );
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name:?} in {header:?}"))
    };
    for method in ["dopri5", "dop853", "radau5"] {
        for theta0 in ["1", "2.5"] {
            let row = section
                .lines()
                .find(|l| l.starts_with(&format!("| {method} | {theta0} |")))
                .unwrap_or_else(|| panic!("no row {method} {theta0}"));
            let row = cells(row);
            assert_eq!(row.len(), header.len(), "{row:?}");
            let outcome = &row[col("outcome")];
            assert!(
                outcome.starts_with("reached t = 10.000") || outcome.starts_with("failed: "),
                "{method} {theta0}: {outcome}"
            );
            if theta0 == "1" {
                assert!(outcome.starts_with("reached"), "{method} at θ0 = 1: {outcome}");
                let err: f64 = row[col("rel. error")].parse().unwrap();
                assert!(err < 1e-6, "{method} at θ0 = 1: period error {err:e}");
            }
        }
    }
    assert!(section.contains("Findings of this run:"), "no findings");
}
