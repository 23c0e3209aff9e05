//! The rolling disk (coin) of `models/rolling_disk.toml`: energy form in `u = q̇` with two
//! nonholonomic rolling constraints, started on a steady circular motion.
//!
//! The steady relation is derived from the Newton–Euler equations about the centre (see the model
//! file): with tilt θ0 from the vertical, heading rate Ω, spin rate s, `K = C + m r²`,
//!
//! `m g r sin θ0 = A Ω² sin θ0 cos θ0 + K (s − Ω sin θ0) Ω cos θ0`,
//!
//! and the contact point runs on a circle of radius `Rc = r s / Ω`. For given θ0 and `Rc`
//! (`s = Rc Ω / r`) this gives `Ω² = m g r sin θ0 / (cos θ0 (K Rc / r − (K − A) sin θ0))`; for the
//! thin disk, in the centre's speed `V` and radius `R_G = Rc − r sin θ0`, the classical
//! `tan θ0 = V²/(g R_G) (3/2 + r sin θ0 / (4 R_G))`. The model instead computes Ω from θ0 and the
//! spin (a quadratic in Ω, the root of smaller |Ω|), from Lagrange's equations of its `T` and `V`;
//! the tests check that the two agree and that the motion stays steady for 100 revolutions.

use crate::common::{model_with, simulate, zero_state};
use mechgen_models::rolling_disk;
use mechgen_runtime::{Control, DynModel, SimOptions};
use std::f64::consts::PI;

const M: f64 = 1.0;
const R: f64 = 0.1;
const G: f64 = 9.81;
const THETA0: f64 = 0.3;
/// Radius of the contact point's circle.
const RC: f64 = 0.5;

fn output(name: &str) -> usize {
    rolling_disk::INFO.outputs.iter().position(|&o| o == name).unwrap()
}

/// Heading rate Ω and spin s of the steady motion with tilt θ0 and contact-path radius `Rc`.
fn steady(theta0: f64, rc: f64) -> (f64, f64) {
    let (a, c) = (M * R * R / 4.0, M * R * R / 2.0);
    let k = c + M * R * R;
    let omega =
        (M * G * R * theta0.sin() / (theta0.cos() * (k * rc / R - (k - a) * theta0.sin()))).sqrt();
    (omega, rc * omega / R)
}

/// The disk with tilt θ0, spin `s0` and relative spin error `err` at t = 0.
fn disk(s0: f64, err: f64) -> Box<dyn DynModel> {
    let values =
        [("m", M), ("r", R), ("g", G), ("theta0", THETA0), ("s0", s0), ("spin_error", err)];
    model_with("rolling_disk", &values)
}

#[derive(Debug, Default)]
struct Drift {
    tilt: f64,
    heading_rate: f64,
    spin: f64,
    energy_rel: f64,
    radius: f64,
    curvature: f64,
}

/// Integrates for `revs` revolutions of the heading (at the steady Ω), returning the largest
/// deviations from the steady values, the final heading, the run's largest velocity residual and
/// the tilt at every accepted step.
fn run(
    model: &dyn DynModel,
    omega: f64,
    s: f64,
    revs: f64,
    tol: f64,
) -> (Drift, f64, f64, Vec<f64>) {
    let t_end = revs * 2.0 * PI / omega;
    let opts =
        SimOptions { t_end, rtol: tol, atol: tol, max_steps: 10_000_000, ..Default::default() };
    let mut out = vec![0.0; rolling_disk::INFO.outputs.len()];
    let (mut d, mut e0, mut tilts) = (Drift::default(), None, Vec::new());
    let (ie, it, ih, ic) =
        (output("energy"), output("tilt"), output("heading_rate"), output("curvature"));
    let summary = simulate(model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[ie]);
        d.energy_rel = d.energy_rel.max(((out[ie] - e) / e).abs());
        d.tilt = d.tilt.max((out[it] - THETA0).abs());
        tilts.push(out[it]);
        d.heading_rate = d.heading_rate.max((out[ih] - omega).abs());
        d.spin = d.spin.max((u[4] - s).abs());
        d.curvature = d.curvature.max((out[ic] - omega / s / R).abs());
        // The contact point starts at the origin heading along +x, leaning to +y: the circle's
        // centre is (0, Rc).
        let rc = R * s / omega;
        d.radius = d.radius.max(((q[0]).hypot(q[1] - rc) - rc).abs());
        Control::Continue
    })
    .unwrap();
    println!(
        "  {} steps, {} rejected, {:.2} s wall; final ψ = {:.12} (2π·{:.12})",
        summary.steps,
        summary.rejected,
        summary.wall_s,
        summary.q[2],
        summary.q[2] / (2.0 * PI)
    );
    (d, summary.q[2], summary.max_constraint_residual.velocity, tilts)
}

#[test]
fn steady_circular_rolling_holds_for_100_revolutions() {
    let (omega, s) = steady(THETA0, RC);
    let model = disk(s, 0.0);
    // The model's Ω (its root of the quadratic in Ω for θ0 and s) is the test's (from θ0 and Rc).
    let (mut q, mut u) = zero_state(&*model);
    model.initial_coordinates(&mut q);
    model.initial_velocities(0.0, &q, &mut u);
    println!(
        "θ0 = {THETA0}, Rc = {RC}: Ω = {omega:.15}, s = {s:.15}; model's Ω = {:.15}, u(0) = {:?}",
        u[2],
        u.as_slice()
    );
    assert!((u[2] - omega).abs() < 1e-12 * omega, "model's Ω {} vs {omega}", u[2]);
    assert!(
        (u[4] - s).abs() < 1e-12 * s && (u[0] - R * s).abs() < 1e-12 && u[1] == 0.0 && u[3] == 0.0
    );
    // The classical form of the relation, in the centre's speed and radius.
    let (v, rg) = (R * (s - omega * THETA0.sin()), RC - R * THETA0.sin());
    assert!((v / rg - omega).abs() < 1e-12 * omega);
    let classical = v * v / (G * rg) * (1.5 + R * THETA0.sin() / (4.0 * rg));
    assert!((classical - THETA0.tan()).abs() < 1e-12, "tan θ0 = {} vs {classical}", THETA0.tan());
    let mut out = vec![0.0; rolling_disk::INFO.outputs.len()];
    model.outputs(0.0, &q, &u, &mut out);
    assert!(out[output("steady_residual")].abs() < 1e-14, "{}", out[output("steady_residual")]);

    let (d, psi_end, vres, _) = run(&*model, omega, s, 100.0, 1e-12);
    println!("100 revolutions, rtol = atol = 1e-12: max deviations {d:?}, ψ(t_end) − 200π = {:e}, max velocity residual {vres:e}", psi_end - 200.0 * PI);
    // On the steady motion the tilt, heading rate and spin are a fixed point of the equations
    // (the model's F vanishes in those rows up to round-off), so the integrator leaves them
    // alone up to round-off: measured 3.3e-15 (tilt), 5.9e-14 (heading rate), 5.5e-14 (spin),
    // 5.7e-14 (curvature, 1/m). The limits are ~300 times that and still tiny against what a
    // wrong relation gives: the tilt oscillates by ≈ 0.29·|δs/s| for a small spin error δs (2.9e-7
    // rad for 1e-6; 0.0226 rad for the test below's 10%), so 1e-12 would show a relative spin
    // error of ~4e-12.
    assert!(d.tilt < 1e-12, "tilt drift {}", d.tilt);
    assert!(d.heading_rate < 1e-11 * omega, "heading rate drift {}", d.heading_rate);
    assert!(d.spin < 1e-11 * s, "spin drift {}", d.spin);
    assert!(d.curvature < 1e-11 / RC, "curvature drift {}", d.curvature);
    // Energy, the contact path and the rolling constraint drift with the integrator's global error
    // in (vx, vy) and (x, y), which turn 100 times at 1e-12 per step (~2e4 steps; there is no
    // constraint stabilization): measured energy 2.3e-12 relative (= m V·|δv|/E with the velocity
    // residual 3.7e-12), the contact point's distance from the circle's centre 2.1e-10 m off Rc,
    // ψ(t_end) 3.0e-12 from 200π. Limits: about 10 times the measurement.
    assert!(d.energy_rel < 2e-11, "energy drift {}", d.energy_rel);
    assert!(d.radius < 2e-9, "contact path radius drift {}", d.radius);
    assert!((psi_end - 200.0 * PI).abs() < 3e-11, "ψ(t_end) = {psi_end} vs 200π");
    assert!(vres < 4e-11, "rolling constraint residual {vres}");
}

/// With the spin 10% off the steady value (θ0 and Ω kept) the disk is not on a steady motion:
/// the tilt oscillates by much more than the first test's tolerance, so that test could not pass
/// by accident (e.g. with a motion that is steady for any spin).
#[test]
fn wrong_spin_makes_the_tilt_oscillate() {
    let (omega, s) = steady(THETA0, RC);
    let model = disk(s, 0.1);
    let mut out = vec![0.0; rolling_disk::INFO.outputs.len()];
    let (mut q, mut u) = zero_state(&*model);
    model.initial_coordinates(&mut q);
    model.initial_velocities(0.0, &q, &mut u);
    model.outputs(0.0, &q, &u, &mut out);
    assert!((u[4] - 1.1 * s).abs() < 1e-12 * s && (u[2] - omega).abs() < 1e-12 * omega);
    println!(
        "spin 10% high: steady-relation residual at t = 0: {:e}",
        out[output("steady_residual")]
    );
    let (d, _, _, tilts) = run(&*model, omega, 1.1 * s, 5.0, 1e-10);
    // Oscillation, not drift: the tilt returns to θ0 (within 1e-3 of the swing) after each dip.
    let (lo, hi) = (THETA0 - d.tilt, THETA0 - 1e-3 * d.tilt);
    let (mut dips, mut returns, mut below) = (0, 0, false);
    for &th in &tilts {
        if !below && th < THETA0 - 0.5 * d.tilt {
            (below, dips) = (true, dips + 1);
        } else if below && th > hi {
            (below, returns) = (false, returns + 1);
        }
    }
    println!("spin 10% high, 5 revolutions: max deviations {d:?}; tilt in [{lo:.6}, {THETA0}], {dips} dips, {returns} returns");
    // Measured: the tilt swings down by 0.0226 rad (2e10 times the first test's bound) and back,
    // 36 times in the 15.2 s of 5 steady revolutions; the steady motion is stable (the swing is
    // the same over 100 revolutions, and proportional to a small spin error: 2.9e-7 for 1e-6).
    assert!(d.tilt > 1e-2 && d.tilt < 0.05, "tilt deviation {}", d.tilt);
    assert!(dips >= 3 && returns >= 3, "{dips} dips, {returns} returns");
    assert!(d.heading_rate > 1e-2 * omega, "heading rate deviation {} only", d.heading_rate);
    // Energy is still conserved (the constraints are ideal and the system is conservative).
    assert!(d.energy_rel < 1e-8, "energy drift {}", d.energy_rel);
}
