//! The generated `A`, `b`, `φ`, `∂φ/∂q` and velocity forms of every compiled model, checked
//! against central finite differences of the generated functions themselves at random states.
//!
//! Along any path `t(s) = t + s`, `q(s) = q + s q̇`, `u(s) = u + s u̇` with `q̇ = W u + w`, the
//! velocity form `r(t,q,u)` of the constraints satisfies `dr/ds = A u̇ − b`: that checks `b`
//! (every term of it) independently of how it was derived. `A = ∂r/∂u` and `∂φ/∂q` are checked
//! column by column, and for position constraints `r = (∂φ/∂q) q̇ + ∂φ/∂t`.

use crate::common::Rng;
use mechgen_runtime::nalgebra::{DefaultAllocator, OMatrix, OVector};
use mechgen_runtime::{Erased, Model, ModelAllocator};

const H: f64 = 1e-5;

fn close(fd: f64, exact: f64, scale: f64) -> bool {
    (fd - exact).abs() <= 1e-6 * (scale + exact.abs() + fd.abs())
}

struct CheckDerivatives;

impl CheckDerivatives {
    fn visit<M: Model>(self, model: M) -> usize
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info();
        let d = model.dims();
        let (nq, n) = (info.coordinates.len(), info.velocities.len());
        let mut rng = Rng::new(7);
        let mut checked = 0;
        let mut q0 = OVector::<f64, M::Q>::zeros_generic(d.q, nalgebra_u1());
        model.initial_coordinates(&mut q0);
        for trial in 0..20 {
            let t = rng.uniform(-1.0, 1.0);
            // Near the model's initial coordinates, where its expressions are defined.
            let q = OVector::<f64, M::Q>::from_fn_generic(d.q, nalgebra_u1(), |i, _| {
                q0[i] + rng.uniform(-0.3, 0.3)
            });
            let u = OVector::<f64, M::U>::from_fn_generic(d.u, nalgebra_u1(), |_, _| {
                rng.uniform(-1.0, 1.0)
            });
            let udot = OVector::<f64, M::U>::from_fn_generic(d.u, nalgebra_u1(), |_, _| {
                rng.uniform(-1.0, 1.0)
            });
            let mut qdot = OVector::<f64, M::Q>::zeros_generic(d.q, nalgebra_u1());
            model.rates(t, &q, &u, &mut qdot);

            let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
            model.mass(t, &q, &mut mass);
            assert_eq!(mass, mass.transpose(), "{}: M symmetric", info.name);

            for (k, mode) in info.modes.iter().enumerate() {
                let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
                let mut b = OVector::<f64, M::C>::zeros_generic(d.c, nalgebra_u1());
                let rows = model.constraint_accel(k, t, &q, &u, &mut a, &mut b);
                assert_eq!(rows, mode.rows);
                let r_at = |s: f64, du: Option<(usize, f64)>| {
                    let mut r = OVector::<f64, M::C>::zeros_generic(d.c, nalgebra_u1());
                    let qs = &q + &qdot * s;
                    let mut us = &u + &udot * s;
                    if let Some((j, e)) = du {
                        us[j] += e;
                    }
                    model.velocity_residual(k, t + s, &qs, &us, &mut r);
                    r
                };
                // dr/ds = A u̇ − b
                let (rp, rm) = (r_at(H, None), r_at(-H, None));
                let audot = &a * &udot;
                for i in 0..rows {
                    let fd = (rp[i] - rm[i]) / (2.0 * H);
                    let exact = audot[i] - b[i];
                    assert!(
                        close(fd, exact, 1.0),
                        "{} mode {} row {i} trial {trial}: d/dt r = {fd}, A u̇ − b = {exact}",
                        info.name,
                        mode.name
                    );
                    checked += 1;
                }
                // A = ∂r/∂u
                for j in 0..n {
                    let (rp, rm) = (r_at(0.0, Some((j, H))), r_at(0.0, Some((j, -H))));
                    for i in 0..rows {
                        let fd = (rp[i] - rm[i]) / (2.0 * H);
                        assert!(
                            close(fd, a[(i, j)], 1.0),
                            "{} mode {}: A[{i},{j}] = {}, fd {fd}",
                            info.name,
                            mode.name,
                            a[(i, j)]
                        );
                        checked += 1;
                    }
                }
                // ∂φ/∂q, and the velocity form of position constraints.
                let mut jac = OMatrix::<f64, M::C, M::Q>::zeros_generic(d.c, d.q);
                let prow = model.position_jacobian(k, t, &q, &mut jac);
                assert_eq!(prow, mode.position_rows);
                let phi_at = |tt: f64, qq: &OVector<f64, M::Q>| {
                    let mut phi = OVector::<f64, M::C>::zeros_generic(d.c, nalgebra_u1());
                    model.position_residual(k, tt, qq, &mut phi);
                    phi
                };
                for j in 0..nq {
                    let mut qp = q.clone();
                    qp[j] += H;
                    let mut qm = q.clone();
                    qm[j] -= H;
                    let (pp, pm) = (phi_at(t, &qp), phi_at(t, &qm));
                    for i in 0..prow {
                        let fd = (pp[i] - pm[i]) / (2.0 * H);
                        assert!(
                            close(fd, jac[(i, j)], 1.0),
                            "{} mode {}: ∂φ{i}/∂q{j} = {}, fd {fd}",
                            info.name,
                            mode.name,
                            jac[(i, j)]
                        );
                        checked += 1;
                    }
                }
                let (pp, pm) = (phi_at(t + H, &(&q + &qdot * H)), phi_at(t - H, &(&q - &qdot * H)));
                let r = r_at(0.0, None);
                let mut row = 0;
                for &c in mode.constraints {
                    let ci = &info.constraints[c];
                    if ci.kind == mechgen_runtime::ConstraintKind::Position {
                        // Position rows come first in φ in mode order; in r they sit at `row`.
                        let pi = mode
                            .constraints
                            .iter()
                            .take_while(|&&x| x != c)
                            .filter(|&&x| {
                                info.constraints[x].kind
                                    == mechgen_runtime::ConstraintKind::Position
                            })
                            .map(|&x| info.constraints[x].rows)
                            .sum::<usize>();
                        for i in 0..ci.rows {
                            let fd = (pp[pi + i] - pm[pi + i]) / (2.0 * H);
                            assert!(
                                close(fd, r[row + i], 1.0),
                                "{} mode {}: dφ/dt = {fd}, velocity form {}",
                                info.name,
                                mode.name,
                                r[row + i]
                            );
                            checked += 1;
                        }
                    }
                    row += ci.rows;
                }
            }
        }
        checked
    }
}

fn nalgebra_u1() -> mechgen_runtime::nalgebra::U1 {
    mechgen_runtime::nalgebra::U1
}

#[test]
fn generated_derivatives_match_finite_differences() {
    assert!(crate::common::every_model().count() >= 3);
    for entry in crate::common::every_model() {
        let info = entry.info;
        let checked = CheckDerivatives.visit(Erased((entry.new)()));
        assert!(
            checked > 0 || info.modes.iter().all(|m| m.rows == 0),
            "{}: nothing checked",
            info.name
        );
        println!("{}: {checked} derivative entries checked", info.name);
    }
}

/// The pendulum's `A` and `b` against the hand derivation: with `r = |q|`,
/// `A = q'/r`, `b = −|v|²/r + (q·v)²/r³`.
#[test]
fn pendulum_matches_hand_derivation() {
    // The model functions by slices (through `dyn DynModel`) are the concrete ones, bit for bit.
    let model = crate::common::model("pendulum");
    let mut rng = Rng::new(3);
    for _ in 0..50 {
        let q = mechgen_runtime::nalgebra::SVector::<f64, 2>::from([
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
        ]);
        let u = mechgen_runtime::nalgebra::SVector::<f64, 2>::from([
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
        ]);
        // `A` (1 × 2) column-major: `a[k]` is `A[(0, k)]`.
        let (mut a, mut b) = ([0.0; 2], [0.0; 1]);
        assert_eq!(model.constraint_accel(0, 0.0, q.as_slice(), u.as_slice(), &mut a, &mut b), 1);
        let r = q.norm();
        let qv = q.dot(&u);
        assert!((a[0] - q[0] / r).abs() < 1e-14 && (a[1] - q[1] / r).abs() < 1e-14);
        let b_hand = -u.norm_squared() / r + qv * qv / r.powi(3);
        assert!((b[0] - b_hand).abs() < 1e-12 * (1.0 + b_hand.abs()), "{} vs {b_hand}", b[0]);
    }
}
