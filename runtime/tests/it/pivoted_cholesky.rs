//! Property tests of the pivoted Cholesky on structured inputs `G = B B'`, against an independent
//! minimum-norm computation from `SymmetricEigen` (pseudo-inverse from eigenpairs, relative cutoff).

use crate::common;

use common::Rng;
use mechgen_runtime::linalg::PivotedCholesky;
use mechgen_runtime::nalgebra::{DMatrix, DVector, Dyn, SymmetricEigen};

/// `B'G⁺c` with `G⁺` from the eigenpairs of `G`, eigenvalues below `cutoff · λ_max` dropped.
///
/// Two steps of iterative refinement (`λ += G⁺(c − Gλ)`) follow, because nalgebra's
/// `SymmetricEigen` deflates 2×2 blocks with a rotation computed from `λ₁ − d₂`, which can lose
/// about half the digits of some eigenvectors (seen: 5e-10 relative error in `B'G⁺c` on a
/// well-conditioned `B`); refinement restores full accuracy without changing the method.
fn reference_reaction(
    b: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DVector<f64>,
    cutoff: f64,
) -> (DVector<f64>, usize) {
    let eig = SymmetricEigen::new(g.clone());
    let lmax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    let rank = eig.eigenvalues.iter().filter(|&&ev| ev > cutoff * lmax).count();
    let apply_pinv = |rhs: &DVector<f64>| {
        let mut out = DVector::zeros(g.nrows());
        for k in 0..g.nrows() {
            let ev = eig.eigenvalues[k];
            if ev > cutoff * lmax {
                let v = eig.eigenvectors.column(k);
                out += v * (v.dot(rhs) / ev);
            }
        }
        out
    };
    let mut lambda = apply_pinv(c);
    for _ in 0..2 {
        let r = c - g * &lambda;
        lambda += apply_pinv(&r);
    }
    (b.transpose() * lambda, rank)
}

enum Kind {
    FullRank,
    /// Some rows are random combinations of others.
    Combination,
    /// Some rows duplicated (possibly scaled).
    Duplicate,
    /// Some rows zero.
    Zero,
    /// A combination plus a perturbation of relative size `delta`.
    Near(f64),
}

/// `B` (`m × n`) with `independent` random rows and the rest made dependent as `kind` says.
fn build(rng: &mut Rng, m: usize, n: usize, independent: usize, kind: &Kind) -> DMatrix<f64> {
    let mut b = DMatrix::from_fn(m, n, |_, _| rng.uniform());
    for i in independent..m {
        let row = match kind {
            Kind::FullRank => continue,
            Kind::Combination | Kind::Near(_) => {
                let mut r = b.row(0) * 0.0;
                for k in 0..independent {
                    r += b.row(k) * rng.uniform();
                }
                if let Kind::Near(delta) = kind {
                    // A perturbation orthogonal to the independent rows, of size delta · (largest
                    // row norm), so that the Schur pivot is ≈ delta² relative: well defined rank.
                    let scale = (0..independent).map(|k| b.row(k).norm()).fold(0.0, f64::max);
                    let mut p = b.row(0) * 0.0;
                    for j in 0..n {
                        p[j] = rng.uniform();
                    }
                    for _ in 0..2 {
                        let basis = b.rows(0, independent).transpose().qr().q();
                        let pt = p.transpose();
                        let proj = &basis * (basis.transpose() * &pt);
                        p = (pt - proj).transpose();
                    }
                    r += &p * (delta * scale / p.norm());
                }
                r
            }
            Kind::Duplicate => {
                b.row(rng.below(independent)) * (if rng.uniform() > 0.0 { 1.0 } else { -2.5 })
            }
            Kind::Zero => b.row(0) * 0.0,
        };
        b.set_row(i, &row);
    }
    // Shuffle rows so that dependent rows are not always last.
    for i in (1..m).rev() {
        let j = rng.below(i + 1);
        b.swap_rows(i, j);
    }
    b
}

/// Factorizes `G = B B'` in storage larger than `m` (leading block only), checks rank, `Gλ = c`
/// and `B'λ` against the eigen reference.
fn check(
    rng: &mut Rng,
    m: usize,
    n: usize,
    independent: usize,
    kind: Kind,
    expected_rank: usize,
) -> f64 {
    let b = build(rng, m, n, independent, &kind);
    let g = &b * b.transpose();
    let y = DVector::from_fn(m, |_, _| rng.uniform());
    let c = &g * &y;

    let cap = m + 2;
    let mut gs = DMatrix::from_element(cap, cap, f64::NAN); // garbage outside the leading block
    gs.view_mut((0, 0), (m, m)).copy_from(&g);
    let mut cs = DVector::from_element(cap, f64::NAN);
    cs.rows_mut(0, m).copy_from(&c);
    let mut pc = PivotedCholesky::new(Dyn(cap));
    let rank = pc.factor_pivoted(&gs, m, 1e-12).unwrap();
    assert_eq!(rank, expected_rank, "rank of {m}×{n} B with {independent} independent rows");
    let mut lambda = DVector::zeros(cap);
    pc.solve_basic(&cs, &mut lambda);
    let lambda = lambda.rows(0, m).into_owned();
    // Basic solution: zero outside the pivot rows.
    for &k in &pc.perm()[rank..] {
        assert_eq!(lambda[k], 0.0);
    }
    let residual = (&g * &lambda - &c).norm() / c.norm().max(f64::MIN_POSITIVE);
    assert!(residual < 1e-9, "|Gλ − c|/|c| = {residual:e}");

    let reaction = b.transpose() * &lambda;
    let (reference, ref_rank) = reference_reaction(&b, &g, &c, 1e-12);
    assert_eq!(ref_rank, expected_rank);
    let err = (&reaction - &reference).norm() / reference.norm().max(f64::MIN_POSITIVE);
    assert!(err < 1e-10, "B'λ differs from the eigen reference by {err:e} (relative)");
    // And it is the exact B'y (c = G y is in the range: B'G⁺BB'y = projection of B'y = B'y).
    let exact = b.transpose() * &y;
    let err_exact = (&reaction - &exact).norm() / exact.norm().max(f64::MIN_POSITIVE);
    if !matches!(kind, Kind::Near(_)) {
        assert!(err_exact < 1e-10, "B'λ vs B'y: {err_exact:e}");
    }
    err
}

#[test]
fn full_rank_random() {
    let mut rng = Rng(1);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let n = 1 + rng.below(8);
        let m = 1 + rng.below(n);
        worst = worst.max(check(&mut rng, m, n, m, Kind::FullRank, m));
    }
    eprintln!("full rank: worst relative B'λ difference {worst:e}");
}

#[test]
fn rank_deficient_combinations_duplicates_zeros() {
    let mut rng = Rng(2);
    let mut worst: f64 = 0.0;
    for trial in 0..300 {
        let n = 2 + rng.below(7);
        let independent = 1 + rng.below(n.min(5));
        let m = independent + 1 + rng.below(4);
        let kind = match trial % 3 {
            0 => Kind::Combination,
            1 => Kind::Duplicate,
            _ => Kind::Zero,
        };
        worst = worst.max(check(&mut rng, m, n, independent, kind, independent));
    }
    eprintln!("rank-deficient: worst relative B'λ difference {worst:e}");
}

#[test]
fn more_rows_than_columns() {
    // m > n: rank at most n.
    let mut rng = Rng(3);
    for _ in 0..100 {
        let n = 1 + rng.below(4);
        let m = n + 1 + rng.below(4);
        check(&mut rng, m, n, n, Kind::Combination, n);
    }
}

#[test]
fn nearly_singular() {
    let mut rng = Rng(4);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let n = 3 + rng.below(5);
        let independent = 1 + rng.below(n - 1); // < n: room for an orthogonal perturbation
        let m = independent + 1;
        // Independent part 1e-4: pivot ~1e-8 of the largest, above the tolerance: full rank.
        worst = worst.max(check(&mut rng, m, n, independent, Kind::Near(1e-4), m));
        // Independent part 1e-12: pivot ~1e-24, below: the row counts as dependent.
        worst = worst.max(check(&mut rng, m, n, independent, Kind::Near(1e-12), independent));
    }
    eprintln!("nearly singular: worst relative B'λ difference {worst:e}");
}

#[test]
fn unpivoted_agrees_on_full_rank_and_refuses_singular() {
    let mut rng = Rng(5);
    for _ in 0..50 {
        let n = 2 + rng.below(6);
        let m = 1 + rng.below(n);
        let b = build(&mut rng, m, n, m, &Kind::FullRank);
        let g = &b * b.transpose();
        let c = DVector::from_fn(m, |_, _| rng.uniform());
        let mut pc = PivotedCholesky::new(Dyn(m));
        let mut l1 = DVector::zeros(m);
        let mut l2 = DVector::zeros(m);
        pc.factor_unpivoted(&g, m, 1e-12).unwrap();
        pc.solve_basic(&c, &mut l1);
        pc.factor_pivoted(&g, m, 1e-12).unwrap();
        pc.solve_basic(&c, &mut l2);
        let d = (b.transpose() * (&l1 - &l2)).norm() / (b.transpose() * &l2).norm();
        assert!(d < 1e-10, "{d:e}");
    }
    let mut rng = Rng(6);
    let b = build(&mut rng, 3, 4, 2, &Kind::Combination);
    let g = &b * b.transpose();
    let mut pc = PivotedCholesky::new(Dyn(3));
    assert!(pc.factor_unpivoted(&g, 3, 1e-12).is_err());
}

#[test]
fn non_finite_input_returns_error() {
    let mut g = DMatrix::<f64>::identity(3, 3);
    g[(2, 1)] = f64::INFINITY;
    let mut pc = PivotedCholesky::new(Dyn(3));
    assert!(pc.factor_pivoted(&g, 3, 1e-12).is_err());
    g[(2, 1)] = f64::NAN;
    assert!(pc.factor_unpivoted(&g, 3, 1e-12).is_err());
}
