//! A coupled block too large for Cramer's rule (9 × 9), inverted numerically at every call with
//! the derivative rule `∂(P⁻¹) = −P⁻¹(∂P)P⁻¹` (`Graph::inverse`, `linalg::inverse`):
//! `coupled_p_form` (u = (I + a b') q̇, P inverted at run time) against `coupled_rates` (the same
//! system with q̇ = P⁻¹u written out by Sherman–Morrison, and its W' y = p inverted at run time
//! instead), against a numeric inverse computed here, and energy conservation.

use crate::common::{model, output, simulate, Rng};
use mechgen_runtime::nalgebra::{SMatrix, SVector};
use mechgen_runtime::{Control, SimOptions};
use mechgen_test_models::coupled_p_form;

type V9 = SVector<f64, 9>;
type M9 = SMatrix<f64, 9, 9>;

fn close(what: &str, a: &[f64], b: &[f64]) {
    let scale = a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-12 * (1.0 + scale), "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn run_time_inverse_equals_the_closed_form_and_a_numeric_inverse() {
    let (p, r) = (model("coupled_p_form"), model("coupled_rates"));
    assert!(!coupled_p_form::INFO.mass_diagonal || coupled_p_form::INFO.modes[0].kernel);
    let eps = 0.3;
    let mut rng = Rng::new(3);
    for _ in 0..30 {
        let q = V9::from_fn(|_, _| rng.uniform(-2.0, 2.0));
        let u = V9::from_fn(|_, _| rng.uniform(-1.0, 1.0));
        let (mut qp, mut qr) = (V9::zeros(), V9::zeros());
        p.rates(0.0, q.as_slice(), u.as_slice(), qp.as_mut_slice());
        r.rates(0.0, q.as_slice(), u.as_slice(), qr.as_mut_slice());
        close("q̇ (P-form vs Sherman–Morrison)", qp.as_slice(), qr.as_slice());
        // Independent: P from a, b, inverted by nalgebra.
        let a = V9::from_fn(|i, _| eps * (q[i] + (i + 1) as f64).sin());
        let b = V9::from_fn(|j, _| eps * q[j].cos());
        let pm = M9::identity() + a * b.transpose();
        let qn = pm.lu().solve(&u).unwrap();
        close("q̇ (P-form vs LU)", qp.as_slice(), qn.as_slice());
        let (mut fp, mut fr) = (V9::zeros(), V9::zeros());
        p.force(0.0, q.as_slice(), u.as_slice(), fp.as_mut_slice());
        r.force(0.0, q.as_slice(), u.as_slice(), fr.as_mut_slice());
        close("F", fp.as_slice(), fr.as_slice());
    }
}

#[test]
fn both_formulations_give_the_same_motion_and_conserve_energy() {
    let (p, r) = (model("coupled_p_form"), model("coupled_rates"));
    let opts = SimOptions {
        t_end: 3.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.25),
        ..Default::default()
    };
    let energy = output(&*p, "energy");
    let mut out = vec![0.0; coupled_p_form::INFO.outputs.len()];
    let mut a = Vec::new();
    let (mut e0, mut de) = (None, 0.0f64);
    simulate(&*p, &opts, |t, _, q, u| {
        p.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[energy]);
        de = de.max((out[energy] - e).abs());
        a.push((t, V9::from_column_slice(q), V9::from_column_slice(u)));
        Control::Continue
    })
    .unwrap();
    let mut worst = 0.0f64;
    let mut k = 0;
    simulate(&*r, &opts, |t, _, q, u| {
        let (q, u) = (V9::from_column_slice(q), V9::from_column_slice(u));
        let (tp, qp, up) = &a[k];
        assert_eq!(*tp, t);
        worst = worst.max((qp - q).amax()).max((up - u).amax());
        k += 1;
        Control::Continue
    })
    .unwrap();
    println!(
        "coupled 9 × 9: P-form vs rates written out, max difference {worst:e}; energy drift {de:e}"
    );
    assert_eq!(k, a.len());
    assert!(worst < 1e-8, "{worst}");
    assert!(de < 1e-8, "{de}");
}
