//! The impact law (formula (2.5) at impulse level) against closed forms: a ball on a floor with
//! restitution, Housner's rocking block (the ratio `1 − (3/2) sin²α`), a rod landing flat on three
//! collinear supports (redundant rows, indeterminate impulses, a unique jump), and an
//! independent minimum-energy solve on random systems.

use crate::common::Rng;
use mechgen_runtime::contact::ImpactSolver;
use mechgen_runtime::nalgebra::{Matrix3, OMatrix, SMatrix, Vector3, U3, U4};
use mechgen_runtime::reaction::{ReactionError, ReactionOptions};

fn solver() -> ImpactSolver<U3, U4> {
    ImpactSolver::new(U3, U4, ReactionOptions::default())
}

/// `A` (up to 4 rows of 3 columns) from its rows, zero below.
fn rows(r: &[[f64; 3]]) -> OMatrix<f64, U4, U3> {
    let mut a = OMatrix::<f64, U4, U3>::zeros();
    for (i, row) in r.iter().enumerate() {
        for j in 0..3 {
            a[(i, j)] = row[j];
        }
    }
    a
}

fn v(x: &[f64]) -> SMatrix<f64, 4, 1> {
    let mut out = SMatrix::<f64, 4, 1>::zeros();
    for (i, xi) in x.iter().enumerate() {
        out[i] = *xi;
    }
    out
}

fn kinetic(m: &Matrix3<f64>, u: &Vector3<f64>) -> f64 {
    0.5 * u.dot(&(m * u))
}

/// A particle in the plane (u = vx, vy, and a spectator coordinate) lands on the floor `y = 0`:
/// Newton's law asks for `v_y⁺ = −e v_y⁻`; the tangential velocity is kept (frictionless), and the
/// kinetic energy of the normal motion is multiplied by `e²`.
#[test]
fn a_ball_on_a_floor_bounces_with_its_restitution() {
    let m = Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, 0.7));
    let a = rows(&[[0.0, 1.0, 0.0]]);
    for e in [0.0, 0.3, 0.8, 1.0] {
        let u_minus = Vector3::new(1.5, -4.0, 0.25);
        let mut s = solver();
        let stats = s.jump(1, &m, &a, &u_minus, &v(&[-e * u_minus[1]])).unwrap();
        let u_plus = u_minus + s.du();
        assert_eq!(stats.rank, 1);
        assert!((u_plus[1] - 4.0 * e).abs() < 1e-14, "e = {e}: {u_plus}");
        assert_eq!((u_plus[0], u_plus[2]), (1.5, 0.25), "tangential and spectator kept");
        // The impulse is the momentum change, along the normal only.
        let impulse = s.impulse();
        assert!((impulse[1] - 2.0 * 4.0 * (1.0 + e)).abs() < 1e-13, "{impulse}");
        assert!(impulse[0].abs() < 1e-15 && impulse[2].abs() < 1e-15);
        let normal = |u: &Vector3<f64>| 0.5 * 2.0 * u[1] * u[1];
        assert!((normal(&u_plus) - e * e * normal(&u_minus)).abs() < 1e-12);
    }
}

/// Housner's rocking block (a rectangle of width 2b, height 2h, mass m, `J = m(b² + h²)/3`): it
/// rotates about its corner O1 with `ω⁻` and lands flat on its other corner O2, a plastic impact
/// without slip (both velocity components of O2 vanish after it). The impulse passes through O2,
/// so the angular momentum about O2 is kept, and `ω⁺ = ω⁻ (1 − (3/2) sin²α)`, `α = atan(b/h)`.
#[test]
fn housners_rocking_block_keeps_the_ratio_of_angular_velocities() {
    let mut rng = Rng(18);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let (b, h, mass) = (0.1 + rng.uniform().abs(), 0.1 + 2.0 * rng.uniform().abs(), 3.0);
        let omega = 2.0 * rng.uniform();
        let j = mass * (b * b + h * h) / 3.0;
        let m = Matrix3::from_diagonal(&Vector3::new(mass, mass, j));
        // u = (vx, vy, ω) of the centre; flat (θ = 0), O1 = (−b, −h), O2 = (b, −h) from it.
        // Rotation about O1: v_G = ω ẑ × (b, h) = ω (−h, b).
        let u_minus = Vector3::new(-omega * h, omega * b, omega);
        // v_O2 = v_G + ω ẑ × (b, −h) = (vx + ω h, vy + ω b).
        let a = rows(&[[1.0, 0.0, h], [0.0, 1.0, b]]);
        let mut s = solver();
        let stats = s.jump(2, &m, &a, &u_minus, &v(&[0.0, 0.0])).unwrap();
        assert_eq!(stats.rank, 2);
        let u_plus = u_minus + s.du();
        let alpha = (b / h).atan();
        let ratio = 1.0 - 1.5 * alpha.sin().powi(2);
        worst = worst.max((u_plus[2] - ratio * omega).abs() / omega.abs().max(1e-3));
        // After it, the block turns about O2: v_G = ω⁺ ẑ × (−b, h) = ω⁺ (−h, −b).
        assert!(
            (u_plus[0] + u_plus[2] * h).abs() < 1e-12 && (u_plus[1] + u_plus[2] * b).abs() < 1e-12
        );
        // A plastic impact loses energy.
        assert!(kinetic(&m, &u_plus) <= kinetic(&m, &u_minus) * (1.0 + 1e-14));
    }
    assert!(worst < 1e-13, "ω⁺/ω⁻ against 1 − (3/2) sin²α: {worst:e}");
}

/// The block lands on both corners at once and stays (the rest mode: 4 rows, rank 3): the jump
/// stops it dead, whichever basic solution the impulses are.
#[test]
fn a_block_landing_on_both_corners_stops_with_indeterminate_impulses() {
    let (b, h, mass) = (0.4, 1.1, 2.0);
    let m = Matrix3::from_diagonal(&Vector3::new(mass, mass, mass * (b * b + h * h) / 3.0));
    let a = rows(&[[1.0, 0.0, h], [0.0, 1.0, -b], [1.0, 0.0, h], [0.0, 1.0, b]]);
    let u_minus = Vector3::new(0.3, -2.0, 0.0);
    let mut s = solver();
    let stats = s.jump(4, &m, &a, &u_minus, &v(&[0.0; 4])).unwrap();
    assert_eq!(stats.rank, 3, "two corners' tangential rows are the same row");
    assert!((u_minus + s.du()).norm() < 1e-13, "{}", u_minus + s.du());
}

/// A rod (u = vx, vy, ω; length L) falls flat onto three collinear supports at −L/2, 0, L/2 of
/// its length, plastically: the rows `[0, 1, s_i]` have rank 2 of 3, the three impulses are
/// indeterminate (a basic solution is reported), the jump is unique: the same as with the two
/// end supports alone, and it stops the rod.
#[test]
fn a_rod_on_three_collinear_supports_stops_dead() {
    let (mass, l) = (1.5, 2.0);
    let m = Matrix3::from_diagonal(&Vector3::new(mass, mass, mass * l * l / 12.0));
    let u_minus = Vector3::new(0.0, -3.0, 0.4);
    let three = rows(&[[0.0, 1.0, -l / 2.0], [0.0, 1.0, 0.0], [0.0, 1.0, l / 2.0]]);
    let two = rows(&[[0.0, 1.0, -l / 2.0], [0.0, 1.0, l / 2.0]]);
    let mut s3 = solver();
    let mut s2 = solver();
    let stats3 = s3.jump(3, &m, &three, &u_minus, &v(&[0.0; 3])).unwrap();
    let stats2 = s2.jump(2, &m, &two, &u_minus, &v(&[0.0; 2])).unwrap();
    assert_eq!((stats3.rank, stats2.rank), (2, 2));
    assert!((s3.du() - s2.du()).norm() < 1e-14, "{} vs {}", s3.du(), s2.du());
    assert!((s3.impulse() - s2.impulse()).norm() < 1e-13);
    let u_plus = u_minus + s3.du();
    assert!(u_plus[1].abs() < 1e-14 && u_plus[2].abs() < 1e-14, "{u_plus}");
    // Whatever the basic solution, the three impulses sum to the momentum lost.
    let lambda = s3.lambda();
    assert!((lambda[0] + lambda[1] + lambda[2] - mass * 3.0).abs() < 1e-12, "{lambda}");
}

/// Redundant rows that ask for incompatible velocities (one support stops the point, its twin
/// makes it bounce) are an inconsistency, as for constraints.
#[test]
fn rows_asking_for_incompatible_velocities_are_an_error() {
    let m = Matrix3::identity();
    let a = rows(&[[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]);
    let result = solver().jump(2, &m, &a, &Vector3::new(0.0, -1.0, 0.0), &v(&[0.0, 0.5]));
    assert!(matches!(result, Err(ReactionError::Inconsistent { .. })), "{result:?}");
}

/// On random positive definite `M` and random rows (full rank and rank-deficient by a repeated
/// row), the jump is the minimum of `½ Δu' M Δu` under `A Δu = v⁺ − A u⁻`: against the
/// closed form `Δu = M⁻¹A'(A M⁻¹A')⁻¹ c` on the independent rows.
#[test]
fn the_jump_is_the_least_energy_change_that_makes_the_velocities() {
    let mut rng = Rng(2);
    let mut worst: f64 = 0.0;
    for trial in 0..300 {
        let r = Matrix3::from_fn(|_, _| rng.uniform());
        let m = r * r.transpose() + Matrix3::identity() * 0.3;
        let a2 = SMatrix::<f64, 2, 3>::from_fn(|_, _| rng.uniform());
        let u_minus = Vector3::from_fn(|_, _| rng.uniform());
        let v2 = SMatrix::<f64, 2, 1>::from_fn(|_, _| rng.uniform());
        let minv = m.try_inverse().unwrap();
        let g = a2 * minv * a2.transpose();
        let expected = minv * a2.transpose() * g.try_inverse().unwrap() * (v2 - a2 * u_minus);
        // With a third row repeating the first (and asking the same of it) on odd trials.
        let repeat = trial % 2 == 1;
        let mut a = OMatrix::<f64, U4, U3>::zeros();
        let mut vp = SMatrix::<f64, 4, 1>::zeros();
        for i in 0..2 {
            for k in 0..3 {
                a[(i, k)] = a2[(i, k)];
            }
            vp[i] = v2[i];
        }
        if repeat {
            for k in 0..3 {
                a[(2, k)] = a2[(0, k)];
            }
            vp[2] = v2[0];
        }
        let rows_used = if repeat { 3 } else { 2 };
        let mut s = solver();
        let stats = s.jump(rows_used, &m, &a, &u_minus, &vp).unwrap();
        assert_eq!(stats.rank, 2);
        worst = worst.max((s.du() - expected).norm() / expected.norm().max(1e-12));
        assert!((s.impulse() - m * s.du()).norm() < 1e-10 * (1.0 + s.impulse().norm()));
    }
    assert!(worst < 1e-9, "against the closed form: {worst:e}");
}
