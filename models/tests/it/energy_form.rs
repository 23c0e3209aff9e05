//! The energy form of `[dynamics]` (`M` and `F` derived from `T*` by Boltzmann–Hamel) against
//! independent computations: the unicycle in body-frame velocities against the same system with
//! `M` and `F` derived by hand (`unicycle_explicit`), the double pendulum against its Lagrange
//! equations written out by hand, and energy conservation; the paper's P-form
//! (`[quasi_velocities]`, `u = P q̇`) against the same quasi-velocities given by their rates; and
//! one system in two choices of quasi-velocities (body frame, lab frame), the same motion.

use crate::common::{model, output, simulate, Rng};
use mechgen_runtime::nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use mechgen_runtime::{Control, SimOptions};

fn close(what: &str, a: &[f64], b: &[f64]) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())), "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn unicycle_energy_form_equals_the_hand_derived_explicit_form() {
    let (e, h) = (model("unicycle_energy"), model("unicycle_explicit"));
    let mut rng = Rng::new(5);
    for _ in 0..50 {
        let t = rng.uniform(0.0, 3.0);
        let q = Vector3::from_fn(|_, _| rng.uniform(-3.0, 3.0));
        let u = Vector3::from_fn(|_, _| rng.uniform(-2.0, 2.0));
        let (q, u) = (q.as_slice(), u.as_slice());
        let (mut me, mut mh) = (Matrix3::zeros(), Matrix3::zeros());
        e.mass(t, q, me.as_mut_slice());
        h.mass(t, q, mh.as_mut_slice());
        close("M", me.as_slice(), mh.as_slice());
        let (mut fe, mut fh) = (Vector3::zeros(), Vector3::zeros());
        e.force(t, q, u, fe.as_mut_slice());
        h.force(t, q, u, fh.as_mut_slice());
        close("F", fe.as_slice(), fh.as_slice());
    }
    // And the same motion.
    let opts = SimOptions {
        t_end: 5.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.5),
        ..Default::default()
    };
    let mut a = Vec::new();
    simulate(&*e, &opts, |t, _, q, u| {
        a.push((t, Vector3::from_column_slice(q), Vector3::from_column_slice(u)));
        Control::Continue
    })
    .unwrap();
    let mut k = 0;
    simulate(&*h, &opts, |t, _, q, u| {
        let (q, u) = (Vector3::from_column_slice(q), Vector3::from_column_slice(u));
        let (ta, qa, ua) = &a[k];
        assert_eq!(*ta, t);
        assert!((qa - q).amax() < 1e-9 && (ua - u).amax() < 1e-9, "t = {t}: {qa} {q} {ua} {u}");
        k += 1;
        Control::Continue
    })
    .unwrap();
    assert_eq!(k, a.len());
}

#[test]
fn double_pendulum_matches_its_lagrange_equations_and_conserves_energy() {
    let model = model("double_pendulum");
    let (m1, m2, l1, l2, g) = (1.0, 0.5, 1.0, 0.7, 9.81);
    let mut rng = Rng::new(8);
    for _ in 0..50 {
        let q = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
        let u = Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        let d = q[0] - q[1];
        let c12 = m2 * l1 * l2 * d.cos();
        let mh = Matrix2::new((m1 + m2) * l1 * l1, c12, c12, m2 * l2 * l2);
        let s12 = m2 * l1 * l2 * d.sin();
        let fh = Vector2::new(
            -s12 * u[1] * u[1] - (m1 + m2) * g * l1 * q[0].sin(),
            s12 * u[0] * u[0] - m2 * g * l2 * q[1].sin(),
        );
        let (mut mm, mut f) = (Matrix2::zeros(), Vector2::zeros());
        model.mass(0.0, q.as_slice(), mm.as_mut_slice());
        model.force(0.0, q.as_slice(), u.as_slice(), f.as_mut_slice());
        close("M", mm.as_slice(), mh.as_slice());
        close("F", f.as_slice(), fh.as_slice());
    }
    let energy = output(&*model, "energy");
    let opts = SimOptions {
        t_end: 20.0,
        rtol: 1e-12,
        atol: 1e-12,
        sample: Some(0.01),
        ..Default::default()
    };
    let mut out = vec![0.0; 1];
    let (mut e0, mut de) = (None, 0.0f64);
    simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[energy]);
        de = de.max((out[energy] - e).abs());
        Control::Continue
    })
    .unwrap();
    println!("double pendulum: max |ΔE| over 20 s = {de:e} (E0 = {:?})", e0);
    assert!(de < 1e-9, "energy drift {de}");
}

/// `[quasi_velocities]` (`u = P(q) q̇`, `W = P⁻¹` derived) gives the same rates, `M` and `F` as
/// the rates written out (`unicycle_energy`), also at θ = π/2 where eliminating with the pivot
/// `cos θ` would divide by zero.
#[test]
fn p_form_equals_the_same_velocities_given_by_their_rates() {
    let (p, e) = (model("unicycle_p_form"), model("unicycle_energy"));
    let mut rng = Rng::new(21);
    for k in 0..50 {
        let t = rng.uniform(0.0, 3.0);
        let mut q = Vector3::from_fn(|_, _| rng.uniform(-3.0, 3.0));
        if k == 0 {
            q[2] = std::f64::consts::FRAC_PI_2;
        }
        let u = Vector3::from_fn(|_, _| rng.uniform(-2.0, 2.0));
        let (q, u) = (q.as_slice(), u.as_slice());
        let (mut rp, mut re) = (Vector3::zeros(), Vector3::zeros());
        p.rates(t, q, u, rp.as_mut_slice());
        e.rates(t, q, u, re.as_mut_slice());
        close("q̇", rp.as_slice(), re.as_slice());
        let (mut mp, mut me) = (Matrix3::zeros(), Matrix3::zeros());
        p.mass(t, q, mp.as_mut_slice());
        e.mass(t, q, me.as_mut_slice());
        close("M", mp.as_slice(), me.as_slice());
        let (mut fp, mut fe) = (Vector3::zeros(), Vector3::zeros());
        p.force(t, q, u, fp.as_mut_slice());
        e.force(t, q, u, fe.as_mut_slice());
        close("F", fp.as_slice(), fe.as_slice());
    }
}

/// One system, two choices of quasi-velocities: body frame (`unicycle_energy`) and lab frame
/// `u = q̇` (`unicycle_lab`). Same coordinates along the motion, and the lab velocities map onto
/// the body ones, over a run in which θ turns through several multiples of π/2.
#[test]
fn body_and_lab_frame_velocities_give_the_same_motion() {
    let (body, lab) = (model("unicycle_energy"), model("unicycle_lab"));
    let opts = SimOptions {
        t_end: 10.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.25),
        ..Default::default()
    };
    let mut a = Vec::new();
    simulate(&*body, &opts, |t, _, q, u| {
        a.push((t, Vector3::from_column_slice(q), Vector3::from_column_slice(u)));
        Control::Continue
    })
    .unwrap();
    let (mut k, mut worst, mut theta_end) = (0, 0.0f64, 0.0);
    simulate(&*lab, &opts, |t, _, q, v| {
        let q = Vector3::from_column_slice(q);
        let (tb, qb, ub) = &a[k];
        assert_eq!(*tb, t);
        let (c, s) = (q[2].cos(), q[2].sin());
        let mapped = Vector3::new(v[0] * c + v[1] * s, -v[0] * s + v[1] * c, v[2]);
        worst = worst.max((qb - q).amax()).max((ub - mapped).amax());
        theta_end = q[2];
        k += 1;
        Control::Continue
    })
    .unwrap();
    println!(
        "body vs lab frame: max difference {worst:e} over {k} samples; θ(10) = {theta_end:.3}"
    );
    assert_eq!(k, a.len());
    assert!(
        theta_end > 0.3 + 2.0 * std::f64::consts::PI,
        "θ should turn through several quadrants: {theta_end}"
    );
    let speed = a.iter().fold(0.0f64, |m, (_, _, u)| m.max(u.amax()));
    assert!(worst < 1e-8 * (1.0 + speed), "{worst} (largest velocity {speed})");
}
