//! A run checks its own state (`simulate/drift.rs`, `simulate/growth.rs`): a motion that leaves
//! the constraint manifold beyond what its tolerances allow, or that grows past anything its start
//! explains, stops with an error that says which and where; the same motion integrated well
//! passes, and a run that fails after it started still gives its summary so far.

use crate::common;

use common::pendulum::{Pendulum, CONSTRAINED, FREE};
use mechgen_runtime::{
    simulate, simulate_reporting, Control, InitialOverrides, Method, SimError, SimOptions,
    Stabilization, StopReason,
};

const G: f64 = 9.81;

/// Dormand–Prince at `rtol = atol = tol` without stabilization, 200 s of the pendulum from the
/// horizontal.
fn unstabilized(tol: f64) -> SimOptions {
    SimOptions {
        mode: CONSTRAINED,
        stabilization: Stabilization::None,
        rtol: tol,
        atol: tol,
        t_end: 200.0,
        ..SimOptions::default()
    }
}

#[test]
fn a_run_that_leaves_the_manifold_stops_with_the_drift() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    // At 1e-5 without stabilization the rod's length drifts by about 5e-4 per second: beyond
    // the bound ‖∂φ/∂q‖₁ (1e3 · 1e-5 · l + 1e3 · 1e-5) ≤ 2√2 · 2e-2 within 200 s.
    let e = simulate(&p, &unstabilized(1e-5), |_, _, _, _| Control::Continue).unwrap_err();
    let SimError::Drift { level, constraint, residual, bound, at } = &e else {
        panic!("expected a drift failure, got {e}");
    };
    assert_eq!((*level, *constraint), ("position", "rod"));
    assert!(residual > bound && *bound < 6e-2, "{e}");
    assert!(at.t > 1.0 && at.t < 200.0, "{e}");
    assert!(e.to_string().contains("left the constraint manifold"), "{e}");
    // The same run with the default stabilization (Auto), which projects once the drift reaches
    // a tenth of the bound, and the same without stabilization at a tolerance that holds the
    // drift: both reach t_end within the bound.
    let tight = SimOptions { t_end: 20.0, ..unstabilized(1e-10) };
    for o in [SimOptions { stabilization: Stabilization::Auto, ..unstabilized(1e-5) }, tight] {
        let s = simulate(&p, &o, |_, _, _, _| Control::Continue).unwrap();
        assert!(s.stopped_early.is_none() && s.t == o.t_end);
        assert!(s.drift_bound_ratio > 0.0 && s.drift_bound_ratio < 1.0, "{}", s.drift_bound_ratio);
    }
}

/// RK4 at a fixed step `dt`, 200 s.
fn rk4(dt: f64) -> SimOptions {
    SimOptions {
        mode: CONSTRAINED,
        method: Method::Rk4,
        dt: Some(dt),
        t_end: 200.0,
        ..SimOptions::default()
    }
}

#[test]
fn the_drift_bound_scales_with_the_model() {
    // The same pendulum at 1e6 m and at 1e-6 m (g scaled alike, so the period is the same), at
    // the default tolerances with atol scaled too: the bound is relative to the run's own
    // magnitudes, so the ratio of drift to bound is the same order at every scale.
    let mut ratios = Vec::new();
    for s in [1e-6, 1.0, 1e6] {
        let p = Pendulum::horizontal(1.0, G * s, s);
        let o =
            SimOptions { mode: CONSTRAINED, t_end: 5.0, atol: 1e-10 * s, ..SimOptions::default() };
        let r = simulate(&p, &o, |_, _, _, _| Control::Continue).unwrap();
        assert!(r.stopped_early.is_none(), "scale {s}");
        ratios.push(r.drift_bound_ratio);
    }
    let (lo, hi) = ratios.iter().fold((f64::MAX, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi < 1e-2 && hi <= 10.0 * lo, "drift / bound at 1e-6, 1, 1e6: {ratios:?}");
}

#[test]
fn free_fall_is_no_blow_up_even_at_the_tightest_growth_limit() {
    // y = −g t²/2, v = −g t: inside the envelope S + ‖q̇0‖ τ + ‖u̇0‖ τ² with G = 1.
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let o = SimOptions { mode: FREE, t_end: 1e3, growth_limit: 1.0, ..SimOptions::default() };
    let s = simulate(&p, &o, |_, _, _, _| Control::Continue).unwrap();
    assert!((s.q[1] + 0.5 * G * 1e6).abs() < 1e-6 * 0.5 * G * 1e6, "y = {}", s.q[1]);
}

#[test]
fn an_unstable_step_is_a_blow_up() {
    // RK4 at h = 1.2 on the pendulum (ω = √(g/l) ≈ 3.1, so h ω is beyond RK4's stability
    // interval): the amplitude grows by a factor every step, off the manifold too. Without
    // stabilization (RK4 is held only to the manifold's own size, which grows with it), the
    // growth check stops it, naming the component and its bound.
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let o = SimOptions { stabilization: Stabilization::None, ..rk4(1.2) };
    let e = simulate(&p, &o, |_, _, _, _| Control::Continue).unwrap_err();
    let SimError::BlowUp { name, value, bound, limit, at } = &e else {
        panic!("expected a blow-up, got {e}");
    };
    assert!(["x", "y", "vx", "vy"].contains(name), "{e}");
    assert!(value.abs() > *bound && *limit == 1e6 && at.t < 200.0, "{e}");
    assert!(e.to_string().contains("the state blew up"), "{e}");
}

#[test]
fn a_run_that_fails_after_it_started_gives_its_summary_so_far() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let mut seen = 0usize;
    let f =
        simulate_reporting(&p, &unstabilized(1e-5), InitialOverrides::default(), |_, _, _, _| {
            seen += 1;
            Control::Continue
        })
        .unwrap_err();
    let partial = f.partial.expect("the run had started");
    let stop = partial.stopped_early.expect("it stopped before t_end");
    assert_eq!(stop.reason, StopReason::Failed { class: "drift" });
    assert!(!stop.reason.requested());
    let at = f.error.state().unwrap();
    assert_eq!((stop.t, partial.t), (at.t, at.t));
    assert_eq!((partial.q[0], partial.u[1]), (at.q[0].1, at.u[1].1));
    assert!(partial.steps > 0 && seen > 1, "steps {}", partial.steps);
    // A run that never started (bad input) has no summary.
    let bad = SimOptions { mode: 7, ..SimOptions::default() };
    let f =
        simulate_reporting(&p, &bad, InitialOverrides::default(), |_, _, _, _| Control::Continue)
            .unwrap_err();
    assert!(f.partial.is_none() && matches!(f.error, SimError::InvalidInput(_)));
}

#[test]
fn consistent_initial_values_converge_alike_at_every_scale() {
    // The pendulum (φ = x² + y² − l², x fixed) at 1e-6, 1 and 1e6 m from a guess y0 = −l/2:
    // Newton reaches the root y = −l cos 1 to a rounding unit of l² (1e-4 at 1e6 m), which an
    // absolute tolerance of 1e-10 never accepts. The tolerance is relative to the row's terms,
    // so it converges alike at every scale, in as many iterations.
    let mut iterations = Vec::new();
    for s in [1e-6, 1.0, 1e6] {
        let p =
            Pendulum { x0: s * 1f64.sin(), y0: -0.5 * s, ..Pendulum::horizontal(1.0, G * s, s) };
        let o =
            SimOptions { mode: CONSTRAINED, t_end: 1.0, atol: 1e-10 * s, ..SimOptions::default() };
        let r = simulate(&p, &o, |_, _, _, _| Control::Continue)
            .unwrap_or_else(|e| panic!("scale {s}: {e}"));
        let y = r.init.q[1];
        assert!((y + s * 1f64.cos()).abs() <= 1e-12 * s, "scale {s}: y = {y}");
        iterations.push(r.init.report.position_iterations);
    }
    assert!(iterations.iter().all(|&k| k == iterations[0]), "{iterations:?}");
}

/// `K(k)` by the arithmetic-geometric mean.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    // Quadratic convergence: a few iterations reach the rounding of a and b.
    for _ in 0..10 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

#[test]
fn atol_zero_is_pure_relative_control_and_runs_alike_at_every_scale() {
    // The pendulum from the horizontal at rest, lengths scaled by s (g too, so time is not):
    // its exact period is T = 4 √(l/g) K(sin 45°) at every scale. At t = T it is back at rest at
    // the horizontal, where a timing error δ shows as vy = −g δ: δ/T is the relative error of
    // the period. With atol = 0 it is the same at 1e-6, 1 and 1e6 m; with the default absolute
    // atol = 1e-10 it is not (too loose at 1e-6 m, which is the model's own size there).
    let period = 4.0 / G.sqrt() * elliptic_k(std::f64::consts::FRAC_1_SQRT_2);
    let error = |s: f64, atol: f64| {
        let p = Pendulum::horizontal(1.0, G * s, s);
        let o = SimOptions { mode: CONSTRAINED, t_end: period, atol, ..SimOptions::default() };
        let r = simulate(&p, &o, |_, _, _, _| Control::Continue)
            .unwrap_or_else(|e| panic!("scale {s}, atol {atol}: {e}"));
        assert!(r.stopped_early.is_none());
        (r.u[1] / (G * s)).abs() / period
    };
    let relative: Vec<f64> = [1e-6, 1.0, 1e6].iter().map(|&s| error(s, 0.0)).collect();
    eprintln!("period error with atol = 0 at 1e-6, 1, 1e6 m: {relative:?}");
    let (lo, hi) = relative.iter().fold((f64::MAX, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
    assert!(hi < 1e-7 && hi <= 3.0 * lo, "{relative:?}");
    let absolute = error(1e-6, 1e-10);
    eprintln!("at 1e-6 m with atol = 1e-10: {absolute:e}");
    assert!(absolute > 10.0 * hi, "{absolute:e} against {relative:?}");
}
