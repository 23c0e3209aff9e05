//! `ForceSolver` (minimum-norm `H x = y`) against an independent reference, and the event
//! locator on functions with known roots.

use crate::common;

use common::Rng;
use mechgen_runtime::contact::{ForceOptions, ForceSolver};
use mechgen_runtime::events::{locate_first, Direction, EventLocator, LocateError, LocateOptions};
use mechgen_runtime::nalgebra::{DMatrix, DVector, SymmetricEigen};

/// `H = B C` with `B` (n × r) and `C` (r × k) random: rank r (almost surely).
fn structured(rng: &mut Rng, n: usize, k: usize, r: usize) -> DMatrix<f64> {
    let b = DMatrix::from_fn(n, r, |_, _| rng.uniform());
    let c = DMatrix::from_fn(r, k, |_, _| rng.uniform());
    b * c
}

/// Reference `H⁺ y` from the eigen-decomposition of `H'H` with a relative cutoff:
/// `x = V diag(1/σ²) V' H' y` over the eigenvalues above `1e-10 · max`.
fn reference(h: &DMatrix<f64>, y: &DVector<f64>) -> (DVector<f64>, usize, DMatrix<f64>) {
    let k = h.ncols();
    let eig = SymmetricEigen::new(h.transpose() * h);
    let max = eig.eigenvalues.iter().fold(0.0f64, |a, &v| a.max(v));
    let hty = h.transpose() * y;
    let mut x = DVector::zeros(k);
    let mut rank = 0;
    let mut null = Vec::new();
    for j in 0..k {
        let v = eig.eigenvectors.column(j);
        if eig.eigenvalues[j] > 1e-10 * max {
            rank += 1;
            x += v * (v.dot(&hty) / eig.eigenvalues[j]);
        } else {
            null.push(v.into_owned());
        }
    }
    let null = if null.is_empty() { DMatrix::zeros(k, 0) } else { DMatrix::from_columns(&null) };
    (x, rank, null)
}

#[test]
fn minimum_norm_against_the_reference() {
    let mut rng = Rng(20240611);
    // (n, k, rank): full column rank, dependent columns, more columns than rows, both.
    let cases = [(6, 3, 3), (6, 4, 2), (3, 5, 3), (4, 6, 2), (2, 2, 1), (5, 1, 1)];
    let mut worst: f64 = 0.0;
    for &(n, k, r) in &cases {
        for trial in 0..20 {
            let h = structured(&mut rng, n, k, r);
            let x_any = DVector::from_fn(k, |_, _| rng.uniform());
            let y = &h * &x_any; // in range(H)
            let mut fs = ForceSolver::with_sizes(n, k + 1, 0, ForceOptions::default());
            fs.basis_mut().columns_mut(0, k).copy_from(&h);
            let st = fs.decompose(k, y.as_slice()).unwrap();
            let (x_ref, rank_ref, null_ref) = reference(&h, &y);
            let x = DVector::from_column_slice(fs.x());
            assert_eq!(
                (st.rank, rank_ref, st.columns),
                (r, r, k),
                "case {n}×{k} rank {r}, trial {trial}"
            );
            assert_eq!(st.determinate, r == k);
            let err = (&x - &x_ref).norm() / x_ref.norm();
            worst = worst.max(err);
            assert!(err < 1e-10, "case {n}×{k} rank {r}: |x − x_ref|/|x_ref| = {err:e}");
            assert!(st.residual_rel < 1e-12, "residual {:e}", st.residual_rel);
            // x ⊥ null(H) (minimum norm), and the solver's null space is one.
            assert!((null_ref.transpose() * &x).norm() < 1e-10 * x.norm());
            let ns = fs.null_space();
            assert_eq!(ns.len(), k - r);
            for v in &ns {
                let v = DVector::from_column_slice(v);
                assert!((&h * &v).norm() < 1e-12 * h.norm(), "H n = {:e}", (&h * &v).norm());
                assert!((v.norm() - 1.0).abs() < 1e-12 && v.dot(&x).abs() < 1e-10 * x.norm());
            }
            for (a, va) in ns.iter().enumerate() {
                for vb in &ns[..a] {
                    let d: f64 = va.iter().zip(vb).map(|(p, q)| p * q).sum();
                    assert!(d.abs() < 1e-12);
                }
            }
        }
    }
    eprintln!("ForceSolver vs eigen-decomposition reference: worst relative error {worst:e} over {} matrices", cases.len() * 20);
}

#[test]
fn y_outside_the_range_gets_the_least_squares_solution_and_a_residual() {
    let mut rng = Rng(7);
    for &(n, k, r) in &[(5, 2, 2), (5, 3, 2)] {
        let h = structured(&mut rng, n, k, r);
        let y = DVector::from_fn(n, |_, _| rng.uniform());
        let mut fs = ForceSolver::with_sizes(n, k, 0, ForceOptions::default());
        fs.basis_mut().copy_from(&h);
        let st = fs.decompose(k, y.as_slice()).unwrap();
        let (x_ref, _, _) = reference(&h, &y);
        let x = DVector::from_column_slice(fs.x());
        assert!((&x - &x_ref).norm() < 1e-10 * x_ref.norm(), "{n}×{k}: {x} vs {x_ref}");
        let res = (&h * &x - &y).norm();
        assert!((st.residual - res).abs() < 1e-12 && st.residual_rel > 0.1, "{st:?}");
    }
}

#[test]
fn zero_columns_and_bad_input() {
    let mut fs = ForceSolver::with_sizes(3, 0, 0, ForceOptions::default());
    let st = fs.decompose(0, &[3.0, 0.0, 4.0]).unwrap();
    assert_eq!(
        (st.columns, st.rank, st.determinate, st.residual, st.residual_rel),
        (0, 0, true, 5.0, 1.0)
    );
    assert!(fs.x().is_empty() && fs.null_space().is_empty());
    let st = fs.decompose(0, &[0.0; 3]).unwrap();
    assert_eq!((st.residual, st.residual_rel), (0.0, 0.0));
    let mut fs = ForceSolver::with_sizes(2, 1, 0, ForceOptions::default());
    fs.basis_mut()[(1, 0)] = f64::NAN;
    assert!(fs.decompose(1, &[1.0, 0.0]).is_err());
    fs.basis_mut()[(1, 0)] = 1.0;
    assert!(fs.decompose(1, &[f64::NAN, 0.0]).is_err());
    // A zero column: rank 0 of 1, indeterminate, x = 0.
    fs.basis_mut().fill(0.0);
    let st = fs.decompose(1, &[0.0, 0.0]).unwrap();
    assert_eq!((st.rank, st.determinate, fs.x()[0]), (0, false, 0.0));
    assert_eq!(fs.null_space(), vec![vec![1.0]]);
}

type NoErr = std::convert::Infallible;

fn eval_all(fs: &[fn(f64) -> f64]) -> impl FnMut(f64, &mut [f64]) -> Result<(), NoErr> + '_ {
    move |t, g| {
        for (gi, f) in g.iter_mut().zip(fs) {
            *gi = f(t);
        }
        Ok(())
    }
}

#[test]
fn locates_the_earliest_root() {
    let fs: [fn(f64) -> f64; 3] = [|t| (t - 0.7).cos() - 0.2, |t| 0.9 - t * t, |t| (3.0 * t).sin()];
    // Roots: f0 falls at t = 0.7 + acos(0.2) ≈ 2.0694; f1 falls at 0.948683; f2 = sin 3t changes sign at π/3.
    let (t0, t1) = (0.5, 2.5);
    let g0: Vec<f64> = fs.iter().map(|f| f(t0)).collect();
    let g1: Vec<f64> = fs.iter().map(|f| f(t1)).collect();
    let dirs = [Direction::Falling, Direction::Falling, Direction::Either];
    let c = locate_first(t0, t1, &g0, &g1, &dirs, eval_all(&fs)).unwrap().unwrap();
    let exact = 0.9f64.sqrt();
    eprintln!(
        "earliest root {:.16} (exact {exact:.16}), {} iterations, converged {}",
        c.t, c.iterations, c.converged
    );
    assert_eq!(c.index, 1);
    assert!(
        c.converged
            && (c.t - exact).abs() <= 1e-12 * 2.5
            && c.t >= exact - 1e-15
            && c.t_before <= exact + 1e-15
    );
    assert!(fs[1](c.t) < 0.0);
    assert!(c.iterations < 30, "{} iterations", c.iterations);

    // Ignoring f1 and f2, the fall of f0.
    let dirs = [Direction::Falling, Direction::Ignore, Direction::Ignore];
    let c = locate_first(t0, t1, &g0, &g1, &dirs, eval_all(&fs)).unwrap().unwrap();
    assert_eq!(c.index, 0);
    assert!((c.t - (0.7 + 0.2f64.acos())).abs() < 1e-11);
    // sin 3t has the same sign at both ends (two roots inside, invisible there); a trial point
    // that falls between them reveals the earlier one, which is then reported: it is a real, and
    // earlier, crossing.
    let dirs = [Direction::Falling, Direction::Ignore, Direction::Either];
    let c = locate_first(t0, t1, &g0, &g1, &dirs, eval_all(&fs)).unwrap().unwrap();
    let pi3 = std::f64::consts::FRAC_PI_3;
    assert!(
        (c.index == 2 && (c.t - pi3).abs() < 1e-11)
            || (c.index == 0 && (c.t - (0.7 + 0.2f64.acos())).abs() < 1e-11),
        "{c:?}"
    );

    // No crossing: None, and a rising Falling function is not an event.
    let g: [fn(f64) -> f64; 1] = [|t: f64| t - 1.0];
    assert_eq!(
        locate_first(0.0, 2.0, &[-1.0], &[1.0], &[Direction::Falling], eval_all(&g)).unwrap(),
        None
    );
    let c = locate_first(0.0, 2.0, &[-1.0], &[1.0], &[Direction::Either], eval_all(&g))
        .unwrap()
        .unwrap();
    assert!((c.t - 1.0).abs() < 2e-12);
}

#[test]
fn difficult_shapes_converge_within_the_cap() {
    // Very flat on one side (Illinois must not stall), a step function (bisection), a root at an end.
    let opts = LocateOptions::default();
    let mut loc = EventLocator::new(1, opts);
    let flat: [fn(f64) -> f64; 1] = [|t: f64| 1e-3 - t.powi(9)];
    let root = 1e-3f64.powf(1.0 / 9.0);
    let c = loc
        .locate(0.0, 1.0, &[flat[0](0.0)], &[flat[0](1.0)], &[Direction::Falling], eval_all(&flat))
        .unwrap()
        .unwrap();
    eprintln!("t^9: root {:.15} vs {root:.15}, {} iterations", c.t, c.iterations);
    assert!(c.converged && (c.t - root).abs() < 1e-12);
    let step: [fn(f64) -> f64; 1] = [|t: f64| if t < 0.3 { 1.0 } else { -1.0 }];
    let c = loc
        .locate(0.0, 1.0, &[1.0], &[-1.0], &[Direction::Falling], eval_all(&step))
        .unwrap()
        .unwrap();
    assert!(c.converged && (c.t - 0.3).abs() < 1e-12 && c.iterations <= 60, "{c:?}");
    // Root exactly at t_new (value 0 counts as crossed for Either, not for Falling).
    let lin: [fn(f64) -> f64; 1] = [|t: f64| 1.0 - t];
    let c = loc
        .locate(0.0, 1.0, &[1.0], &[0.0], &[Direction::Either], eval_all(&lin))
        .unwrap()
        .unwrap();
    assert!((c.t - 1.0).abs() < 1e-12);
    assert_eq!(
        loc.locate(0.0, 1.0, &[1.0], &[0.0], &[Direction::Falling], eval_all(&lin)).unwrap(),
        None
    );
    // Large t: the tolerance is relative.
    let far: [fn(f64) -> f64; 1] = [|t: f64| 1e6 + 0.25 - t];
    let c = loc
        .locate(1e6, 1e6 + 1.0, &[0.25], &[-0.75], &[Direction::Falling], eval_all(&far))
        .unwrap()
        .unwrap();
    assert!((c.t - (1e6 + 0.25)).abs() <= 1e-12 * 1e6 * 1.01);
    // The cap: never more evaluations than allowed.
    let mut loc2 = EventLocator::new(1, LocateOptions { max_iterations: 5, ..opts });
    let c = loc2
        .locate(0.0, 1.0, &[flat[0](0.0)], &[flat[0](1.0)], &[Direction::Falling], eval_all(&flat))
        .unwrap()
        .unwrap();
    assert!(!c.converged && c.iterations == 5 && c.t_before <= root && c.t >= root);
}

#[test]
fn nan_is_an_error_not_a_hang() {
    let nan_inside: [fn(f64) -> f64; 1] =
        [|t: f64| if t > 0.4 && t < 0.6 { f64::NAN } else { 0.5 - t }];
    let r = locate_first(0.0, 1.0, &[0.5], &[-0.5], &[Direction::Falling], eval_all(&nan_inside));
    assert!(matches!(r, Err(LocateError::NonFinite { index: 0, .. })), "{r:?}");
    let r =
        locate_first(0.0, 1.0, &[f64::NAN], &[-0.5], &[Direction::Falling], eval_all(&nan_inside));
    assert!(matches!(r, Err(LocateError::NonFinite { t, index: 0 }) if t == 0.0), "{r:?}");
    // An ignored function may be NaN.
    let r = locate_first(
        0.0,
        1.0,
        &[f64::NAN, 0.5],
        &[f64::NAN, -0.5],
        &[Direction::Ignore, Direction::Falling],
        |t, g: &mut [f64]| {
            g[0] = f64::NAN;
            g[1] = 0.5 - t;
            Ok::<(), NoErr>(())
        },
    );
    assert!((r.unwrap().unwrap().t - 0.5).abs() < 1e-12);
    // Errors of the closure pass through.
    let r = locate_first(0.0, 1.0, &[0.5], &[-0.5], &[Direction::Falling], |_, _| Err("boom"));
    assert_eq!(r, Err(LocateError::Eval("boom")));
}
