//! The n-link pendulum on a cart, made by `mechgen_codegen::family::n_link_cart` and compiled by
//! `build.rs` (n = 1, 2, 5 here): the one-link member is the same physical system as
//! `sliding_pendulum` (a pendulum on a free cart, there in Cartesian coordinates relative to the
//! cart with two constraints, here in the cart position and the angle with none); the members
//! conserve energy; and the generated `M` of `nlink_2` is the one derived by hand.

use crate::common::{model, output, set_param, simulate, Rng};
use mechgen_models::{nlink_1, sliding_pendulum};
use mechgen_runtime::nalgebra::{Matrix3, Vector3};
use mechgen_runtime::{Control, DynModel, ModelInfo, SimOptions};

fn set_params(model: &mut dyn DynModel, values: &[(&str, f64)]) {
    for &(name, v) in values {
        set_param(model, name, v);
    }
}

const SAME: [(&str, f64); 5] = [("M0", 2.0), ("m", 1.0), ("l", 1.0), ("g", 9.81), ("theta0", 0.5)];

#[test]
fn one_link_is_the_sliding_pendulum() {
    let (mut cart, mut sliding) = (model("nlink_1"), model("sliding_pendulum"));
    set_params(&mut *cart, &SAME);
    set_params(&mut *sliding, &SAME);
    assert!(nlink_1::INFO.modes.iter().all(|m| m.rows == 0), "no constraints");
    let opts = |info: &ModelInfo| SimOptions {
        mode: info.default_mode,
        t_end: 5.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.1),
        ..Default::default()
    };
    // (t, x, th1, vx, w1)
    let mut a: Vec<[f64; 5]> = Vec::new();
    simulate(&*cart, &opts(&nlink_1::INFO), |t, _, q, u| {
        a.push([t, q[0], q[1], u[0], u[1]]);
        Control::Continue
    })
    .unwrap();
    let mut b: Vec<[f64; 5]> = Vec::new();
    simulate(&*sliding, &opts(&sliding_pendulum::INFO), |t, _, q, u| {
        // q = (X, Y, rx, ry), u = (VX, VY, wx, wy)
        let (rx, ry, wx, wy) = (q[2], q[3], u[2], u[3]);
        let theta = rx.atan2(-ry);
        let theta_dot = (rx * wy - ry * wx) / (rx * rx + ry * ry);
        b.push([t, q[0], theta, u[0], theta_dot]);
        Control::Continue
    })
    .unwrap();
    assert_eq!(a.len(), b.len());
    assert_eq!(a.len(), 51);
    let mut worst = [0.0f64; 5];
    for (x, y) in a.iter().zip(&b) {
        assert!((x[0] - y[0]).abs() < 1e-12, "sample times {} and {}", x[0], y[0]);
        for k in 1..5 {
            worst[k] = worst[k].max((x[k] - y[k]).abs());
        }
    }
    println!(
        "max |Δ| over t in [0, 5]: x {:e}, th1 {:e}, vx {:e}, w1 {:e}",
        worst[1], worst[2], worst[3], worst[4]
    );
    for (k, what) in [(1, "x"), (2, "th1"), (3, "vx"), (4, "w1")] {
        assert!(worst[k] < 1e-8, "{what} differs by {}", worst[k]);
    }
    // The motion is not trivial: the cart moves and the angle swings through zero.
    assert!(a.iter().any(|s| s[1].abs() > 0.05) && a.iter().any(|s| s[2] < -0.3));
}

fn energy_drift(model: &dyn DynModel) -> (f64, f64) {
    let info = model.info();
    let energy = output(model, "energy");
    let opts = SimOptions {
        mode: info.default_mode,
        t_end: 10.0,
        rtol: 1e-12,
        atol: 1e-12,
        sample: Some(0.01),
        ..Default::default()
    };
    let mut out = vec![0.0; info.outputs.len()];
    let (mut e0, mut de) = (None, 0.0f64);
    simulate(model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[energy]);
        de = de.max((out[energy] - e).abs());
        Control::Continue
    })
    .unwrap();
    (e0.unwrap(), de)
}

#[test]
fn two_and_five_links_conserve_energy() {
    let (e2, d2) = energy_drift(&*model("nlink_2"));
    let (e5, d5) = energy_drift(&*model("nlink_5"));
    println!(
        "nlink_2: E0 = {e2}, max |ΔE| / |E0| = {:e}; nlink_5: E0 = {e5}, max |ΔE| / |E0| = {:e}",
        d2 / e2.abs(),
        d5 / e5.abs()
    );
    // E0 = −m g l cos θ0 · n(n+1)/2 (at rest).
    let e0 = |n: f64| -9.81 * 0.5f64.cos() * n * (n + 1.0) / 2.0;
    assert!((e2 - e0(2.0)).abs() < 1e-12 && (e5 - e0(5.0)).abs() < 1e-12, "{e2} {e5}");
    assert!(d2 < 1e-9 * e2.abs(), "nlink_2 energy drift {d2}");
    assert!(d5 < 1e-9 * e5.abs(), "nlink_5 energy drift {d5}");
}

/// A two-link pendulum on a cart, `q = (x, θ1, θ2)`: bob 1 at `(x + l sin θ1, −l cos θ1)`, bob 2
/// at `l (sin θ2, −cos θ2)` from bob 1, so `T = M0 ẋ²/2 + m (|v1|² + |v2|²)/2` gives
/// `M = [[M0 + 2m, 2ml cos θ1, ml cos θ2], [·, 2ml², ml² cos(θ1 − θ2)], [·, ·, ml²]]`.
fn hand_mass(m0: f64, m: f64, l: f64, q: &Vector3<f64>) -> Matrix3<f64> {
    let (c1, c2, c12) = (q[1].cos(), q[2].cos(), (q[1] - q[2]).cos());
    let (a, b, c) = (2.0 * m * l * c1, m * l * c2, m * l * l * c12);
    Matrix3::new(m0 + 2.0 * m, a, b, a, 2.0 * m * l * l, c, b, c, m * l * l)
}

#[test]
fn two_link_mass_matrix_is_the_hand_derived_one() {
    let mut rng = Rng::new(42);
    let mut model = model("nlink_2");
    for set in 0..5 {
        let (m0, m, l) = if set == 0 {
            (2.0, 1.0, 1.0)
        } else {
            (rng.uniform(0.5, 5.0), rng.uniform(0.1, 3.0), rng.uniform(0.2, 2.0))
        };
        set_params(&mut *model, &[("M0", m0), ("m", m), ("l", l)]);
        for _ in 0..20 {
            let t = rng.uniform(0.0, 3.0);
            let q = Vector3::from_fn(|_, _| rng.uniform(-4.0, 4.0));
            let mut mm = Matrix3::zeros();
            model.mass(t, q.as_slice(), mm.as_mut_slice());
            let expected = hand_mass(m0, m, l, &q);
            for (i, (x, y)) in mm.iter().zip(expected.iter()).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-12 * (1.0 + y.abs()),
                    "M[{i}] = {x}, expected {y} (q = {q:?}, M0 {m0}, m {m}, l {l})"
                );
            }
        }
    }
}
