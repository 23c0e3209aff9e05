//! A rheonomic model: the pendulum on a support driven horizontally, `x_s(t) = a sin(Ω t)`
//! (`models/moving_support_pendulum.toml`), whose `T*(t, θ, w)` depends on `t` explicitly.
//! Checked against computations that do not use mechgen's derivation:
//!
//! - the generated `M` and `F` against the equation derived by hand, `M = m l²`,
//!   `F = −m l (g sin θ + ẍ_s cos θ)`;
//! - the bob's energy is not conserved (and is, with the support at rest);
//! - its change equals the work of the rod on the bob, `∫ F_rod · v_bob dt`, with
//!   `F_rod = m a_bob − m g⃗` (Newton for the bob), `a_bob` from the state and the hand-derived
//!   `l ẇ = −g sin θ − ẍ_s cos θ`, integrated by composite Simpson on dense-output samples.

use crate::common::{model, model_with, output, simulate, Rng};
use mechgen_models::moving_support_pendulum::Params;
use mechgen_runtime::nalgebra::{Matrix1, Vector1};
use mechgen_runtime::{Control, DynModel, SimOptions};

/// The parameters the tests use: the model file's defaults (those of the registry's model), as
/// plain numbers for the equations by hand.
fn params() -> Params {
    Params::default()
}

/// The model with the model file's parameters, as [`params`] has them.
fn msp() -> Box<dyn DynModel> {
    model("moving_support_pendulum")
}

/// The support's prescribed velocity and acceleration, by hand.
fn support(p: &Params, t: f64) -> (f64, f64) {
    (p.a * p.Omega * (p.Omega * t).cos(), -p.a * p.Omega * p.Omega * (p.Omega * t).sin())
}

/// `ẇ` from the equation of motion derived by hand: `l ẇ = −g sin θ − ẍ_s cos θ`.
fn wdot(p: &Params, t: f64, th: f64) -> f64 {
    let (_, xs_dd) = support(p, t);
    -(p.g * th.sin() + xs_dd * th.cos()) / p.l
}

/// The bob's velocity, by hand.
fn v_bob(p: &Params, t: f64, th: f64, w: f64) -> [f64; 2] {
    let (xs_d, _) = support(p, t);
    [xs_d + p.l * w * th.cos(), p.l * w * th.sin()]
}

/// The rod's force on the bob, `m a_bob − m g⃗`, with `a_bob` from the state and the hand EOM.
fn rod_force(p: &Params, t: f64, th: f64, w: f64) -> [f64; 2] {
    let (_, xs_dd) = support(p, t);
    let wd = wdot(p, t, th);
    let (s, c) = th.sin_cos();
    let acc = [xs_dd + p.l * (wd * c - w * w * s), p.l * (wd * s + w * w * c)];
    [p.m * acc[0], p.m * acc[1] + p.m * p.g]
}

/// The bob's mechanical energy, by hand: `m/2 |v_bob|² + m g y_bob`, `y_bob = −l cos θ`.
fn energy(p: &Params, t: f64, th: f64, w: f64) -> f64 {
    let v = v_bob(p, t, th, w);
    p.m * (v[0] * v[0] + v[1] * v[1]) / 2.0 - p.m * p.g * p.l * th.cos()
}

/// `(t, θ, w, E from the model's output)` at `t = k·dt` over `[0, t_end]`, rtol = atol = 1e-12.
fn samples(model: &dyn DynModel, t_end: f64, dt: f64) -> Vec<(f64, f64, f64, f64)> {
    let ie = output(model, "energy");
    let opts =
        SimOptions { t_end, rtol: 1e-12, atol: 1e-12, sample: Some(dt), ..Default::default() };
    let mut out = vec![0.0; model.info().outputs.len()];
    let mut s = Vec::new();
    simulate(model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        s.push((t, q[0], u[0], out[ie]));
        Control::Continue
    })
    .unwrap();
    s
}

#[test]
fn mass_and_force_equal_the_hand_derived_equation() {
    let p = params();
    let model = msp();
    let mut rng = Rng::new(31);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let t = rng.uniform(0.0, 10.0);
        let q = Vector1::new(rng.uniform(-3.0, 3.0));
        let u = Vector1::new(rng.uniform(-4.0, 4.0));
        let (mut m, mut f) = (Matrix1::zeros(), Vector1::zeros());
        model.mass(t, q.as_slice(), m.as_mut_slice());
        model.force(t, q.as_slice(), u.as_slice(), f.as_mut_slice());
        let (_, xs_dd) = support(&p, t);
        let mh = p.m * p.l * p.l;
        let fh = -p.m * p.l * (p.g * q[0].sin() + xs_dd * q[0].cos());
        assert!((m[0] - mh).abs() <= 1e-12 * mh.abs(), "M at t = {t}, q = {q}: {} vs {mh}", m[0]);
        // Relative to the size of the terms of F (F itself can pass near 0).
        let scale = p.m * p.l * (p.g + xs_dd.abs());
        let e = (f[0] - fh).abs() / scale;
        worst = worst.max(e);
        assert!(e <= 1e-12, "F at t = {t}, q = {q}, u = {u}: {} vs {fh}", f[0]);
    }
    println!("moving support: generated F vs hand F, worst relative difference {worst:e}");
}

#[test]
fn the_hand_rod_force_is_along_the_rod() {
    // A check of the hand equation itself: the massless rod can only pull or push along its
    // direction, so the tangential part of m a_bob − m g⃗ must vanish with the hand ẇ.
    let p = params();
    let mut rng = Rng::new(32);
    for _ in 0..50 {
        let (t, th, w) = (rng.uniform(0.0, 10.0), rng.uniform(-3.0, 3.0), rng.uniform(-4.0, 4.0));
        let f = rod_force(&p, t, th, w);
        let tangent = [th.cos(), th.sin()];
        let ft = f[0] * tangent[0] + f[1] * tangent[1];
        assert!(
            ft.abs() <= 1e-13 * p.m * (p.g + p.a * p.Omega * p.Omega + p.l * w * w),
            "t = {t}: tangential {ft}"
        );
    }
}

#[test]
fn energy_is_not_conserved_but_is_with_the_support_at_rest() {
    let p = params();
    let model = msp();
    let s = samples(&*model, 10.0, 1e-2);
    let e0 = s[0].3;
    let (mut max_dev, mut out_vs_hand) = (0.0f64, 0.0f64);
    for &(t, th, w, e) in &s {
        max_dev = max_dev.max((e - e0).abs());
        out_vs_hand = out_vs_hand.max((e - energy(&p, t, th, w)).abs());
    }
    let de = s.last().unwrap().3 - e0;
    println!("moving support: E0 = {e0:.12}, E(10) − E0 = {de:.12}, max |E − E0| = {max_dev:.6}, output vs hand E {out_vs_hand:e}");
    assert!(
        out_vs_hand <= 1e-12 * p.m * p.g * p.l,
        "the energy output differs from m/2|v|² + m g y by {out_vs_hand}"
    );
    // Measured (defaults a = 0.2 l, Ω = 2.8, sqrt(g/l) = 3.13, θ0 = 0.3): E0 = −9.2151,
    // E(10) − E0 = 14.1745 (1.4 m g l; the drive near resonance pumps the swing up), against
    // 1.4e-11 with the support at rest.
    assert!(de > 0.5 * p.m * p.g * p.l, "energy changed by only {de} over 10 s");
    assert!(max_dev >= de.abs(), "max |E − E0| = {max_dev} below the final change {de}");

    // The same pendulum with the support at rest (a = 0) is conservative: the change above is
    // the support's doing, not the integrator's.
    let fixed = model_with("moving_support_pendulum", &[("a", 0.0)]);
    let s = samples(&*fixed, 10.0, 1e-2);
    let drift = s.iter().map(|x| (x.3 - s[0].3).abs()).fold(0.0, f64::max);
    println!("support at rest: max |E − E0| over 10 s = {drift:e}");
    assert!(drift < 1e-9 * p.m * p.g * p.l, "energy drift {drift} with the support at rest");
}

#[test]
fn energy_change_equals_the_work_of_the_support() {
    let p = params();
    let model = msp();
    let h = 1e-3;
    let s = samples(&*model, 10.0, h);
    // Uniform samples, an even number of intervals (composite Simpson).
    let n = s.len() - 1;
    assert_eq!(n, 10_000, "sample count");
    for (k, x) in s.iter().enumerate() {
        assert!((x.0 - k as f64 * h).abs() < 1e-9, "sample {k} at t = {}", x.0);
    }
    let power: Vec<f64> = s
        .iter()
        .map(|&(t, th, w, _)| {
            let (f, v) = (rod_force(&p, t, th, w), v_bob(&p, t, th, w));
            f[0] * v[0] + f[1] * v[1]
        })
        .collect();
    let simpson = |step: usize| -> f64 {
        // Composite Simpson on every `step`-th sample.
        let m = n / step;
        let mut acc = power[0] + power[n];
        for i in 1..m {
            acc += if i % 2 == 1 { 4.0 } else { 2.0 } * power[i * step];
        }
        acc * (h * step as f64) / 3.0
    };
    let (work, work_2h) = (simpson(1), simpson(2));
    let de = s[n].3 - s[0].3;
    let rel = (de - work).abs() / de.abs();
    println!(
        "moving support: ΔE = {de:.15}, ∫P dt = {work:.15} (Simpson, h = 1e-3), |ΔE − ∫P|/|ΔE| = {rel:e}; \
         with h = 2e-3: {:e}",
        (de - work_2h).abs() / de.abs()
    );
    // Measured: ΔE − ∫P = −8.6e-11 (6.1e-12 relative). It is the integrator's error, not the
    // quadrature's: it scales with the tolerance (−8.0e-9, −8.3e-10, −8.6e-11, −1.2e-11, −4.3e-12
    // at rtol = atol = 1e-10 … 1e-14), while Simpson's own error, from h = 2e-3 against 1e-3, is
    // about 5e-11 at h = 2e-3 and so 3e-12 at h = 1e-3. A mistake in the derivation (a missing
    // ∂p/∂t term, say) would give an O(1) difference; the tolerance leaves a margin of 16.
    assert!(rel < 1e-10, "ΔE = {de}, work = {work}, relative difference {rel}");
}
