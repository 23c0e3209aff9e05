//! The pendulum on a sliding cart (`models/sliding_pendulum.toml`): its mass matrix is constant
//! and not diagonal, so the generated right-hand side applies `M⁻¹` through a Cholesky factor
//! computed once per parameter set (the generator's kernel module, `MassForm::Constant`). Checked
//! against what such a system must do: conserve horizontal momentum and energy, and oscillate
//! with the small-amplitude period `2π √(M0 l / (g (M0 + m)))`.

use crate::common::{model, set_param, simulate};
use mechgen_models::sliding_pendulum;
use mechgen_runtime::{Control, SimOptions};

fn output(name: &str) -> usize {
    sliding_pendulum::INFO.outputs.iter().position(|o| *o == name).unwrap()
}

#[test]
fn constant_mass_uses_the_build_time_factor() {
    let info = &sliding_pendulum::INFO;
    assert!(!info.mass_diagonal);
    assert!(info.modes.iter().all(|m| m.kernel), "every mode has the reaction kernel");
}

#[test]
fn momentum_and_energy_are_conserved() {
    let model = model("sliding_pendulum");
    let opts = SimOptions {
        t_end: 20.0,
        rtol: 1e-12,
        atol: 1e-12,
        sample: Some(0.01),
        ..Default::default()
    };
    let (e, p) = (output("energy"), output("momentum_x"));
    let mut out = vec![0.0; sliding_pendulum::INFO.outputs.len()];
    let (mut e0, mut de, mut dp, mut x_range) = (None, 0.0f64, 0.0f64, (0.0f64, 0.0f64));
    simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e_start = *e0.get_or_insert(out[e]);
        de = de.max((out[e] - e_start).abs());
        dp = dp.max(out[p].abs());
        x_range = (x_range.0.min(q[0]), x_range.1.max(q[0]));
        Control::Continue
    })
    .unwrap();
    let scale = 1.0 * 9.81 * 1.0; // m g l
    println!(
        "max |ΔE| = {de:e} (m g l = {scale}), max |p_x| = {dp:e}, cart X in [{:.4}, {:.4}]",
        x_range.0, x_range.1
    );
    assert!(de < 1e-9 * scale, "energy drift {de}");
    assert!(dp < 1e-9, "momentum {dp}");
    // The cart really moves (the coupling through the off-diagonal M is exercised).
    assert!(x_range.1 - x_range.0 > 0.1);
}

#[test]
fn small_oscillation_period() {
    let mut model = model("sliding_pendulum");
    set_param(&mut *model, "theta0", 1e-3);
    let (m0, m, l, g) = (2.0f64, 1.0f64, 1.0f64, 9.81f64);
    let expected = 2.0 * std::f64::consts::PI * (m0 * l / (g * (m0 + m))).sqrt();
    let opts = SimOptions {
        t_end: 2.5 * expected,
        rtol: 1e-12,
        atol: 1e-14,
        sample: Some(1e-4),
        ..Default::default()
    };
    let mut samples: Vec<(f64, f64)> = Vec::new();
    simulate(&*model, &opts, |t, _, q, _| {
        samples.push((t, q[2]));
        Control::Continue
    })
    .unwrap();
    // Downward zero crossings of rx (released at rx > 0), by linear interpolation.
    let crossings: Vec<f64> = samples
        .windows(2)
        .filter(|w| w[0].1 > 0.0 && w[1].1 <= 0.0)
        .map(|w| w[0].0 + w[0].1 / (w[0].1 - w[1].1) * (w[1].0 - w[0].0))
        .collect();
    assert!(crossings.len() >= 2, "{crossings:?}");
    let period = crossings[1] - crossings[0];
    let err = (period - expected).abs() / expected;
    println!("period {period:.9} s, small-amplitude formula {expected:.9} s, relative difference {err:e}");
    // Amplitude 1e-3: the nonlinear correction is ~θ0²/16 ≈ 6e-8; linear interpolation on
    // 1e-4 s samples is good to ~1e-9 s.
    assert!(err < 1e-6, "period {period} vs {expected}");
}
