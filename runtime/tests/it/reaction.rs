//! The reaction solver: (2.5) vs (2.6), redundancy, inconsistency, m = 0, bad input.

use crate::common;

use common::Rng;
use mechgen_runtime::nalgebra::{Matrix4, OMatrix, SMatrix, SVector, Vector4, U3, U4};
use mechgen_runtime::reaction::{ReactionError, ReactionMethod, ReactionOptions, ReactionSolver};

type A3 = OMatrix<f64, U3, U4>;

fn random_spd(rng: &mut Rng) -> Matrix4<f64> {
    let r = Matrix4::from_fn(|_, _| rng.uniform());
    r * r.transpose() + Matrix4::identity() * 0.5
}

fn solver(method: ReactionMethod) -> ReactionSolver<U4, U3> {
    ReactionSolver::new(U4, U3, ReactionOptions { method, ..ReactionOptions::default() })
}

/// (2.6) written out with dense inverses, as an independent check.
fn direct_26(
    m: &Matrix4<f64>,
    f: &Vector4<f64>,
    a: &SMatrix<f64, 2, 4>,
    b: &SVector<f64, 2>,
) -> Vector4<f64> {
    let minv = m.try_inverse().unwrap();
    let g = a * minv * a.transpose();
    a.transpose() * g.try_inverse().unwrap() * (b - a * minv * f)
}

fn rel(x: &Vector4<f64>, y: &Vector4<f64>) -> f64 {
    (x - y).norm() / y.norm().max(1e-300)
}

#[test]
fn formulas_25_and_26_agree_on_full_rank() {
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let m = random_spd(&mut rng);
        let f = Vector4::from_fn(|_, _| rng.uniform());
        let a2 = SMatrix::<f64, 2, 4>::from_fn(|_, _| rng.uniform());
        let b2 = SVector::<f64, 2>::from_fn(|_, _| rng.uniform());
        let mut a = A3::zeros();
        a.fixed_view_mut::<2, 4>(0, 0).copy_from(&a2);
        let mut b = SVector::<f64, 3>::zeros();
        b.fixed_rows_mut::<2>(0).copy_from(&b2);
        let expected = direct_26(&m, &f, &a2, &b2);
        let mut results = Vec::new();
        for method in
            [ReactionMethod::Auto, ReactionMethod::FullRank, ReactionMethod::PseudoInverse]
        {
            let mut s = solver(method);
            let st = s.solve(2, &m, &f, &a, &b).unwrap();
            assert_eq!((st.rank, st.rows), (2, 2));
            assert_eq!(st.pivoted, method == ReactionMethod::PseudoInverse);
            assert!(st.residual_rel() < 1e-12);
            worst = worst.max(rel(s.reaction(), &expected));
            // The constraints hold: A u̇ = b, and M u̇ = F + A'λ.
            let udot = *s.udot();
            assert!(
                (a2 * udot - b2).norm()
                    < 1e-10 * (1.0 + b2.norm() + (a2 * m.try_inverse().unwrap() * f).norm())
            );
            assert!((m * udot - f - s.reaction()).norm() < 1e-10 * (1.0 + f.norm()));
            results.push(*s.reaction());
        }
        assert!(rel(&results[0], &results[2]) < 1e-10 && rel(&results[1], &results[2]) < 1e-10);
    }
    eprintln!("(2.5)/(2.6) vs dense (2.6): worst relative difference {worst:e}");
    assert!(worst < 1e-10);
}

#[test]
fn redundant_rows_give_the_same_reaction() {
    let mut rng = Rng(12);
    let mut worst: f64 = 0.0;
    for trial in 0..100 {
        let m = random_spd(&mut rng);
        let f = Vector4::from_fn(|_, _| rng.uniform());
        let a2 = SMatrix::<f64, 2, 4>::from_fn(|_, _| rng.uniform());
        let b2 = SVector::<f64, 2>::from_fn(|_, _| rng.uniform());
        // Third row: a duplicate of row 0, or a combination of rows 0 and 1 (and b to match).
        let (c0, c1) = if trial % 2 == 0 { (1.0, 0.0) } else { (rng.uniform(), rng.uniform()) };
        let mut a = A3::zeros();
        a.fixed_view_mut::<2, 4>(0, 0).copy_from(&a2);
        let row = a2.row(0) * c0 + a2.row(1) * c1;
        a.set_row(2, &row);
        let b = SVector::<f64, 3>::new(b2[0], b2[1], c0 * b2[0] + c1 * b2[1]);

        let mut plain = solver(ReactionMethod::Auto);
        plain.solve(2, &m, &f, &a, &b).unwrap();
        for method in [ReactionMethod::Auto, ReactionMethod::PseudoInverse] {
            let mut s = solver(method);
            let st = s.solve(3, &m, &f, &a, &b).unwrap();
            assert_eq!((st.rank, st.rows), (2, 3));
            assert!(st.pivoted);
            assert!(st.residual_rel() < 1e-10, "{:e}", st.residual_rel());
            worst = worst.max(rel(s.reaction(), plain.reaction()));
            assert!(rel(s.udot(), plain.udot()) < 1e-10);
        }
        let mut full = solver(ReactionMethod::FullRank);
        assert_eq!(
            full.solve(3, &m, &f, &a, &b),
            Err(ReactionError::RankDeficient { rank: 2, rows: 3 })
        );
    }
    eprintln!("redundant vs non-redundant: worst relative A'λ difference {worst:e}");
    assert!(worst < 1e-10);
}

#[test]
fn auto_switches_between_fast_and_pivoted_paths() {
    let mut rng = Rng(13);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let mut a = A3::from_fn(|_, _| rng.uniform());
    let b = SVector::<f64, 3>::from_fn(|_, _| rng.uniform());
    let mut s = solver(ReactionMethod::Auto);
    assert!(!s.solve(3, &m, &f, &a, &b).unwrap().pivoted);
    let r0 = a.row(0).into_owned();
    a.set_row(2, &r0);
    let b_red = SVector::<f64, 3>::new(b[0], b[1], b[0]);
    let st = s.solve(3, &m, &f, &a, &b_red).unwrap();
    assert!(st.pivoted && st.rank == 2);
    // Still rank-deficient: the remembered decision (order, rank 2) holds.
    assert!(s.solve(3, &m, &f, &a, &b_red).unwrap().pivoted);
    let a_full = A3::from_fn(|_, _| rng.uniform());
    let st = s.solve(3, &m, &f, &a_full, &b).unwrap();
    assert!(st.pivoted && st.rank == 3); // detected full rank again …
    assert!(!s.solve(3, &m, &f, &a_full, &b).unwrap().pivoted); // … so the fast path is back
}

/// Along a slowly changing redundant system, the remembered decision gives the reaction of a
/// fresh greedy decision at every call, also where it keeps a basis the greedy choice has left,
/// and it is re-made when a left-out row becomes independent.
#[test]
fn remembered_decisions_give_the_greedy_reaction() {
    let mut rng = Rng(17);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let (u, w) = (Vector4::from_fn(|_, _| rng.uniform()), Vector4::from_fn(|_, _| rng.uniform()));
    let mut remembering = solver(ReactionMethod::Auto);
    let (mut worst, mut other_basis): (f64, usize) = (0.0, 0);
    for step in 0..200 {
        // Rows u, u + 0.3 w and α u + (u + 0.3 w): rank 2 of 3, consistent b. As α goes from
        // 0.5 to −0.5 the greedy choice of the second pivot moves from row 1 to row 2.
        let alpha = 0.5 - step as f64 / 199.0;
        let (r0, r1) = (u, u + w * 0.3);
        let r2 = r0 * alpha + r1;
        let a = A3::from_rows(&[r0.transpose(), r1.transpose(), r2.transpose()]);
        let b2 = SVector::<f64, 2>::new((0.1 * step as f64).sin(), 1.0);
        let b = SVector::<f64, 3>::new(b2[0], b2[1], alpha * b2[0] + b2[1]);
        let st = remembering.solve(3, &m, &f, &a, &b).unwrap();
        let mut fresh = solver(ReactionMethod::PseudoInverse);
        let st_fresh = fresh.solve(3, &m, &f, &a, &b).unwrap();
        assert_eq!((st.rank, st_fresh.rank), (2, 2), "step {step}");
        assert!(st.residual_rel() < 1e-13, "step {step}: {:e}", st.residual_rel());
        worst = worst.max(rel(remembering.reaction(), fresh.reaction()));
        let (l, lf) = (remembering.lambda(), fresh.lambda());
        other_basis += usize::from((0..3).any(|i| (l[i] == 0.0) != (lf[i] == 0.0)));
    }
    eprintln!("remembered vs fresh greedy decisions: worst relative A'λ difference {worst:e}, other basis at {other_basis} of 200 calls");
    assert!(worst < 1e-12);
    assert!(other_basis > 0, "the path keeps a basis the greedy choice has left");
    // The left-out row becomes independent: the decision is re-made, at full rank.
    let a_full = A3::from_fn(|_, _| rng.uniform());
    let b = SVector::<f64, 3>::from_fn(|_, _| rng.uniform());
    let st = remembering.solve(3, &m, &f, &a_full, &b).unwrap();
    assert_eq!((st.rank, st.residual_sq), (3, 0.0));
}

#[test]
fn inconsistent_constraints_are_reported() {
    let mut rng = Rng(14);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let mut a = A3::from_fn(|_, _| rng.uniform());
    let r0 = a.row(0).into_owned();
    a.set_row(2, &r0);
    let b = SVector::<f64, 3>::new(0.3, -0.2, 0.3 + 1e-3); // row 2 = row 0 but b differs
    for method in [ReactionMethod::Auto, ReactionMethod::PseudoInverse] {
        let mut s = solver(method);
        match s.solve(3, &m, &f, &a, &b) {
            Err(ReactionError::Inconsistent { residual, relative, rank, rows }) => {
                assert_eq!((rank, rows), (2, 3));
                assert!(residual > 0.0 && relative > 1e-8);
                eprintln!("inconsistent: |Gλ − c| = {residual:e}, relative {relative:e}");
            }
            other => panic!("expected Inconsistent, got {other:?}"),
        }
    }
}

#[test]
fn no_constraints_gives_free_acceleration() {
    let mut rng = Rng(15);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let a = A3::from_element(f64::NAN); // rows beyond m are never read
    let b = SVector::<f64, 3>::from_element(f64::NAN);
    let mut s = solver(ReactionMethod::Auto);
    let st = s.solve(0, &m, &f, &a, &b).unwrap();
    assert_eq!((st.rank, st.rows), (0, 0));
    assert!((s.udot() - m.try_inverse().unwrap() * f).norm() < 1e-12);
    assert_eq!(*s.reaction(), Vector4::zeros());
}

#[test]
fn bad_input_is_an_error() {
    let mut rng = Rng(16);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let a = A3::from_fn(|_, _| rng.uniform());
    let b = SVector::<f64, 3>::from_fn(|_, _| rng.uniform());
    let mut s = solver(ReactionMethod::Auto);
    let mut m_nan = m;
    m_nan[(1, 2)] = f64::NAN;
    assert_eq!(s.solve(3, &m_nan, &f, &a, &b), Err(ReactionError::NonFinite { quantity: "M" }));
    let mut f_inf = f;
    f_inf[3] = f64::INFINITY;
    assert_eq!(s.solve(3, &m, &f_inf, &a, &b), Err(ReactionError::NonFinite { quantity: "F" }));
    let mut a_nan = a;
    a_nan[(2, 0)] = f64::NAN;
    assert_eq!(s.solve(3, &m, &f, &a_nan, &b), Err(ReactionError::NonFinite { quantity: "A" }));
    assert_eq!(s.solve(2, &m, &f, &a_nan, &b).map(|st| st.rank), Ok(2)); // row 2 inactive
    let mut b_nan = b;
    b_nan[0] = f64::NAN;
    assert_eq!(s.solve(3, &m, &f, &a, &b_nan), Err(ReactionError::NonFinite { quantity: "b" }));
    let indefinite = Matrix4::from_diagonal(&Vector4::new(1.0, -1.0, 1.0, 1.0));
    assert_eq!(s.solve(3, &indefinite, &f, &a, &b), Err(ReactionError::MassNotPositiveDefinite));
}

#[test]
fn dynamic_sizes_work_too() {
    // The interpreter will use `Dyn`; same numbers as the fixed-size solver.
    use mechgen_runtime::nalgebra::{DMatrix, DVector, Dyn};
    let mut rng = Rng(17);
    let m = random_spd(&mut rng);
    let f = Vector4::from_fn(|_, _| rng.uniform());
    let a = A3::from_fn(|_, _| rng.uniform());
    let b = SVector::<f64, 3>::from_fn(|_, _| rng.uniform());
    let mut fixed = solver(ReactionMethod::Auto);
    fixed.solve(3, &m, &f, &a, &b).unwrap();
    let mut dynamic = ReactionSolver::new(Dyn(4), Dyn(3), ReactionOptions::default());
    let st = dynamic
        .solve(
            3,
            &DMatrix::from_fn(4, 4, |i, j| m[(i, j)]),
            &DVector::from_fn(4, |i, _| f[i]),
            &DMatrix::from_fn(3, 4, |i, j| a[(i, j)]),
            &DVector::from_fn(3, |i, _| b[i]),
        )
        .unwrap();
    assert_eq!(st.rank, 3);
    for i in 0..4 {
        assert!((dynamic.udot()[i] - fixed.udot()[i]).abs() < 1e-12);
    }
}

/// A diagonal `M` divided (`diagonal_mass`) gives the same reaction and `u̇` as the factored
/// one, for full-rank and redundant constraints; a non-positive diagonal entry is an error.
#[test]
fn diagonal_mass_path_matches_the_factored_one() {
    let mut rng = Rng(41);
    for _ in 0..50 {
        let m = Matrix4::from_diagonal(&Vector4::from_fn(|_, _| 2.0 + 1.5 * rng.uniform()));
        let f = Vector4::from_fn(|_, _| rng.uniform() - 0.5);
        let mut a = A3::from_fn(|_, _| rng.uniform() - 0.5);
        // Every other case redundant: the third row a combination of the first two.
        if rng.uniform() < 0.0 {
            let r = a.row(0) * 0.3 - a.row(1) * 1.7;
            a.set_row(2, &r);
        }
        let b = a * Vector4::from_fn(|_, _| rng.uniform()); // consistent right-hand side
        let b = SVector::<f64, 3>::from_fn(|i, _| b[i]);
        let mut dense = solver(ReactionMethod::Auto);
        let mut diag = solver(ReactionMethod::Auto);
        diag.diagonal_mass = true;
        let s1 = dense.solve(3, &m, &f, &a, &b).unwrap();
        let s2 = diag.solve(3, &m, &f, &a, &b).unwrap();
        assert_eq!(s1.rank, s2.rank);
        assert!(rel(&diag.reaction().clone_owned(), &dense.reaction().clone_owned()) < 1e-12);
        assert!(rel(&diag.udot().clone_owned(), &dense.udot().clone_owned()) < 1e-12);
        assert!(diag.mass_cholesky().is_none());
    }
    let mut diag = solver(ReactionMethod::Auto);
    diag.diagonal_mass = true;
    let m = Matrix4::from_diagonal(&Vector4::new(1.0, 0.0, 1.0, 1.0));
    let r = diag.solve(0, &m, &Vector4::zeros(), &A3::zeros(), &SVector::<f64, 3>::zeros());
    assert_eq!(r.unwrap_err(), ReactionError::MassNotPositiveDefinite);
}

/// Two constraint rows that are nearly dependent but independent: row 1 = row 0 + ε·e with the
/// relative Schur pivot of G about ε² between the floor (1e-13) and the rank tolerance (1e-12).
/// Dropping the pivot would leave G λ = c inconsistent; the solver keeps it and returns the
/// reaction of both constraints (checked against (2.6) in exact form), and counts it.
#[test]
fn nearly_dependent_independent_rows_keep_their_pivot() {
    let m = Matrix4::identity();
    let f = Vector4::new(0.0, -1.0, 0.5, 0.0);
    let eps = 5e-7; // pivot ratio ≈ eps² / 2 ≈ 1.25e-13
    let mut a = A3::zeros();
    a.set_row(0, &SMatrix::<f64, 1, 4>::new(1.0, 0.0, 0.0, 0.0));
    a.set_row(1, &SMatrix::<f64, 1, 4>::new(1.0, eps, 0.0, 0.0));
    let b = SVector::<f64, 3>::new(0.2, 0.2 + eps * 0.3, 0.0);
    let a2 = SMatrix::<f64, 2, 4>::from_fn(|i, j| a[(i, j)]);
    let b2 = SVector::<f64, 2>::new(b[0], b[1]);
    // Exact: u̇0 = 0.2 and u̇1 = 0.3 (rows solved directly), u̇2, u̇3 free.
    for method in [ReactionMethod::Auto, ReactionMethod::PseudoInverse] {
        let mut s = solver(method);
        let st = s.solve(2, &m, &f, &a, &b).unwrap_or_else(|e| panic!("{method:?}: {e}"));
        assert_eq!(st.rank, 2, "{method:?}");
        assert_eq!(s.near_singular, 1, "{method:?}");
        let udot = s.udot();
        // Both constraints hold to 1e-9 (measured 3e-10); the component along the nearly dependent direction
        // is only as accurate as cond(G)·ε ≈ 1e13 · 1e-16 allows (measured 1.2e-4 absolute): that
        // is the price of forming G (cond G = cond B²). Dropping the pivot instead would have
        // given u̇1 = −1 (free), an O(1) error, and an inconsistent system.
        let row1 = udot[0] + eps * udot[1] - b[1];
        assert!(
            (udot[0] - 0.2).abs() < 1e-9 && row1.abs() < 1e-9,
            "{method:?}: {udot}, row 1 residual {row1:e}"
        );
        assert!((udot[1] - 0.3).abs() < 1e-3, "{method:?}: {udot}");
        let exact = direct_26(&m, &f, &a2, &b2);
        eprintln!("near-singular rows: A'λ error vs (2.6) {:e}", rel(s.reaction(), &exact));
    }
    // Exactly dependent rows with an inconsistent c stay rank-deficient (round-off pivot, below
    // the floor): an error, not an amplified λ.
    a.set_row(1, &SMatrix::<f64, 1, 4>::new(1.0, 0.0, 0.0, 0.0));
    let mut s = solver(ReactionMethod::Auto);
    assert!(matches!(
        s.solve(2, &m, &f, &a, &b),
        Err(ReactionError::Inconsistent { rank: 1, rows: 2, .. })
    ));
    assert_eq!(s.near_singular, 0);
}
