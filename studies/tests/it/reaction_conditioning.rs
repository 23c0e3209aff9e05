//! The accuracy study of the reaction formulas (2.4)–(2.6) against the condition number
//! (studies/src/report/conditioning.rs) and its double-double reference
//! (studies/src/report/double_double.rs). `cargo test -p mechgen-studies --test it
//! reaction_conditioning -- --nocapture` prints the table and the findings.

use mechgen_runtime::nalgebra::{DMatrix, DVector};
use mechgen_runtime::reaction::{ReactionOptions, ReactionSolver};
use mechgen_studies::report::conditioning::{
    markdown_table, reference_reaction, study, ConditioningRow, Problem, EPS,
};
use mechgen_studies::report::double_double::Dd;

/// `|x − y|` in double-double, rounded.
fn dd_diff(x: Dd, y: Dd) -> f64 {
    (x - y).abs().to_f64()
}

#[test]
fn double_double_exact_cases() {
    // 2⁵³ + 1 is not an f64, but is a double-double.
    let big = Dd::from(2f64.powi(53)) + 1.0;
    assert_eq!(big, Dd { hi: 2f64.powi(53), lo: 1.0 });
    assert_eq!((big - 2f64.powi(53)).to_f64(), 1.0);
    // (1 + 2⁻⁶⁰) − 1 = 2⁻⁶⁰ exactly (f64 gives 0).
    assert_eq!((Dd::ONE + 2f64.powi(-60) - 1.0).to_f64(), 2f64.powi(-60));
    // (2²⁷ + 1)² = 2⁵⁴ + 2²⁸ + 1: 55 bits, exact.
    let x = Dd::from(2f64.powi(27) + 1.0);
    assert_eq!(x * x, Dd::new(2f64.powi(54) + 2f64.powi(28), 1.0));
    // Products and quotients that are exact in real arithmetic come out to ~1e-32.
    assert!(dd_diff(Dd::ONE / 3.0 * 3.0, Dd::ONE) < 1e-32);
    assert!(dd_diff(Dd::from(10.0) / 7.0 * 7.0, Dd::from(10.0)) < 1e-31);
    let r = Dd::from(2.0).sqrt();
    assert!(dd_diff(r * r, Dd::from(2.0)) < 1e-31);
    // 0.1 (the f64 value, exactly 3602879701896397/2⁵⁵) times 10 is 1 + 2⁻⁵⁴ exactly.
    assert_eq!(Dd::from(0.1) * 10.0, Dd { hi: 1.0, lo: 2f64.powi(-54) });
}

/// One constraint row: `G = a M⁻¹ a'` is a number and `A'λ = a' c / G` is explicit. With
/// `M = diag(3, 5, 7)`, `a = (1, 2, 3)`, `F = (1, 1, 1)`, `b = 1`:
/// `G = 1/3 + 4/5 + 9/7 = 254/105`, `a·M⁻¹F = 1/3 + 2/5 + 3/7 = 122/105`, `c = −17/105`,
/// `λ = −17/254`, `A'λ = −(17, 34, 51)/254`.
#[test]
fn reference_matches_the_closed_form_of_one_row() {
    let p = Problem {
        mass: DMatrix::from_diagonal(&DVector::from_column_slice(&[3.0, 5.0, 7.0])),
        force: DVector::from_element(3, 1.0),
        a: DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 3.0]),
        b: DVector::from_element(1, 1.0),
        independent_rows: None,
        diagonal_mass: true,
    };
    let reference = reference_reaction(&p).expect("full rank");
    for (j, r) in reference.iter().enumerate() {
        let exact = Dd::from(-17.0 * (j + 1) as f64) / 254.0;
        assert!(dd_diff(*r, exact) < 1e-31, "component {j}: {r} vs {exact}");
    }
    // The runtime agrees to f64 precision.
    let mut solver = ReactionSolver::new(
        mechgen_runtime::nalgebra::Dyn(3),
        mechgen_runtime::nalgebra::Dyn(1),
        ReactionOptions::default(),
    );
    let stats = solver.solve(1, &p.mass, &p.force, &p.a, &p.b).expect("a consistent single row");
    assert_eq!(stats.rank, 1);
    for (j, r) in reference.iter().enumerate() {
        assert!((solver.reaction()[j] - r.to_f64()).abs() <= 2.0 * EPS * r.to_f64().abs());
    }
}

fn label(r: &ConditioningRow) -> String {
    format!("{} {} = {:e}", r.family, r.parameter_name, r.parameter)
}

#[test]
fn the_study_runs_and_the_formulas_behave_as_expected() {
    let rows = study();
    eprintln!("{}", markdown_table(&rows));
    eprintln!("{}", mechgen_studies::report::conditioning::findings(&rows));
    assert!(rows.len() >= 40, "every family's grid is in the table");

    for r in &rows {
        // The reference is trustworthy where the errors below are judged (its own error is
        // about cond(G)·1e-32).
        if r.cond_g <= 1e16 {
            assert!(
                r.reference_check <= 1e-14,
                "{}: reference check {:e}",
                label(r),
                r.reference_check
            );
        }
        // Up to cond(G) = 1e6 every formula agrees with the reference to 1e-8.
        if r.cond_g <= 1e6 {
            let errors = [r.err_26, Some(r.err_24), r.auto.rel_error, r.pinv.rel_error];
            assert!(
                errors.iter().all(|e| e.is_some_and(|e| e <= 1e-8)),
                "{}: {errors:?}",
                label(r)
            );
        }
        if r.cond_g.is_finite() {
            // (2.6) loses at most about cond(G)·ε.
            if let Some(e) = r.err_26 {
                assert!(
                    e <= 1e3 * r.cond_g * EPS + 1e-14,
                    "{}: (2.6) error {e:e}, cond {:e}",
                    label(r),
                    r.cond_g
                );
            }
            // (2.4) at most about sqrt(cond(G))·ε = cond(B)·ε, while it keeps full rank.
            if r.rank_24 == r.rows {
                assert!(
                    r.err_24 <= 1e3 * r.cond_g.sqrt() * EPS,
                    "{}: (2.4) error {:e}, cond {:e}",
                    label(r),
                    r.err_24,
                    r.cond_g
                );
            }
            // The runtime, where it decides full rank and returns a reaction, does as well as (2.6).
            if let (Some(e), Some(k)) = (r.auto.rel_error, r.auto.rank) {
                if k == r.rows {
                    assert!(e <= 1e3 * r.cond_g * EPS + 1e-14, "{}: runtime error {e:e}", label(r));
                }
            }
        }
        // The runtime never fails other than by its rank and consistency checks.
        for o in [&r.auto, &r.pinv] {
            assert!(
                o.rank.is_some(),
                "{}: the runtime failed before deciding a rank: {:?}",
                label(r),
                o.error
            );
        }
    }

    // Exactly redundant rows: the runtime and (2.4) see the redundancy and are exact.
    let redundant: Vec<&ConditioningRow> = rows.iter().filter(|r| r.exactly_redundant).collect();
    assert!(!redundant.is_empty());
    for r in redundant {
        assert!(r.auto.rank.is_some_and(|k| k < r.rows), "{}: rank {:?}", label(r), r.auto.rank);
        assert!(r.auto.error.is_none(), "{}: {:?}", label(r), r.auto.error);
        assert!(r.auto.rel_error.is_some_and(|e| e <= 1e-14) && r.err_24 <= 1e-14, "{}", label(r));
        assert!(r.rank_24 < r.rows);
    }

    // The squaring of the condition number: with a near-redundant row, (2.6) is worse than (2.4)
    // by orders of magnitude at the largest cond(G) where both still have digits.
    let levers = rows
        .iter()
        .filter(|r| {
            r.family == "redundant levers"
                && r.rank_24 == r.rows
                && r.err_26.is_some_and(|e| e < 0.1)
        })
        .max_by(|a, b| a.cond_g.total_cmp(&b.cond_g))
        .expect("a near-redundant row with digits left");
    assert!(
        levers.err_26.unwrap() >= 100.0 * levers.err_24,
        "{}: {:?} vs {:e}",
        label(levers),
        levers.err_26,
        levers.err_24
    );

    // Where the runtime's rank decision changes inside a grid, the bisection adds a bracket: a
    // full-rank row followed by a rank-deficient one, 0.1 % apart.
    let mut families: Vec<&str> = rows.iter().map(|r| r.family).collect();
    families.dedup();
    for family in families {
        let switch: Vec<&ConditioningRow> =
            rows.iter().filter(|r| r.family == family && r.at_switch).collect();
        match switch[..] {
            [] => {}
            [hi, lo] => {
                assert_eq!(hi.auto.rank, Some(hi.rows), "{}", label(hi));
                assert!(lo.auto.rank.is_some_and(|k| k < lo.rows), "{}", label(lo));
                assert!(
                    (hi.parameter / lo.parameter).ln().abs() < 2e-3,
                    "{} / {}",
                    label(hi),
                    label(lo)
                );
            }
            _ => panic!("{family}: {} switch rows", switch.len()),
        }
    }
}
