//! Dormand–Prince 8(5,3): order, dense output, adaptivity, counters, errors, the projection hook.
//! (The tableau itself — row sums, the 200 order conditions up to order 8, the embedded formulas,
//! the dense output's conditions — is checked by the unit tests in `src/integrate/dop853.rs`.)

use mechgen_runtime::integrate::dop853::hairer_step_control;
use mechgen_runtime::nalgebra::allocator::Allocator;
use mechgen_runtime::nalgebra::{DefaultAllocator, Dim, Vector1, Vector2, U1, U2};
use mechgen_runtime::{
    Control, Dop853, IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Step,
    StepObserver,
};
use std::convert::Infallible;

type R = Result<(), Infallible>;

fn decay(_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>) -> R {
    dy[0] = -y[0];
    Ok(())
}

fn oscillator(_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> R {
    dy[0] = y[1];
    dy[1] = -y[0];
    Ok(())
}

/// The oscillator's solution through (1, 0) at t = 0.
fn exact(t: f64) -> Vector2<f64> {
    Vector2::new(t.cos(), -t.sin())
}

/// Evaluations the method makes without projections: 1 at the start, 1 in HINIT (when `h0` is
/// not given), 11 per attempted step, 4 per accepted one (FSAL stage 13 and dense stages 14–16).
fn expected_rhs(stats: &IntegrationStats, hinit: bool) -> usize {
    1 + usize::from(hinit) + 11 * (stats.accepted + stats.rejected) + 4 * stats.accepted
}

fn decay_error_fixed(h: f64) -> f64 {
    let mut d = Dop853::new(U1, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector1::new(1.0), 4.0, decay, keep_going).unwrap();
    (d.state()[0] - (-4.0f64).exp()).abs()
}

fn oscillator_error_fixed(h: f64) -> f64 {
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector2::new(1.0, 0.0), 8.0, oscillator, keep_going).unwrap();
    (d.state() - exact(8.0)).norm()
}

/// An observer that never stops (a fn item: closures passed as observers need their parameter
/// typed, `|s: &Step<'_, U1>|`, to be general over the step's lifetime).
fn keep_going<X: Dim>(_: &Step<'_, X>) -> Control
where
    DefaultAllocator: Allocator<X>,
{
    Control::Continue
}

/// Numbers in scientific notation, for the figures the tests print.
fn sci(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", items.join(", "))
}

fn observed_orders(errs: &[f64], hs: &[f64]) -> Vec<f64> {
    errs.windows(2)
        .zip(hs.windows(2))
        .map(|(e, h)| (e[0] / e[1]).log2() / (h[0] / h[1]).log2())
        .collect()
}

#[test]
fn order_eight_with_fixed_steps() {
    // Step sizes that divide the intervals exactly, large enough that the global errors
    // (≥ 1e-13) stay well above round-off (≈ 1e-16 per step, a few dozen steps).
    let hs1 = [1.0, 0.5, 0.25];
    let hs2 = [2.0, 1.0, 0.5, 0.25];
    let e1: Vec<f64> = hs1.iter().map(|&h| decay_error_fixed(h)).collect();
    let e2: Vec<f64> = hs2.iter().map(|&h| oscillator_error_fixed(h)).collect();
    let p1 = observed_orders(&e1, &hs1);
    let p2 = observed_orders(&e2, &hs2);
    eprintln!("y' = -y on [0, 4], h = {hs1:?}: errors {}, observed orders {p1:.3?}", sci(&e1));
    eprintln!("oscillator on [0, 8], h = {hs2:?}: errors {}, observed orders {p2:.3?}", sci(&e2));
    for p in p1.iter().chain(&p2) {
        assert!((7.6..8.6).contains(p), "observed order {p}");
    }
}

#[test]
fn adaptive_error_follows_tolerance() {
    let mut errs = Vec::new();
    for &tol in &[1e-5, 1e-7, 1e-9, 1e-11] {
        let mut d = Dop853::new(U2, IntegratorOptions::with_tolerances(tol, tol));
        let out = d.integrate(0.0, &Vector2::new(1.0, 0.0), 10.0, oscillator, keep_going).unwrap();
        let err = (d.state() - exact(10.0)).norm();
        eprintln!(
            "tol {tol:e}: error {err:.3e}, steps {}, rejected {}, rhs {}",
            out.stats.accepted, out.stats.rejected, out.stats.rhs_evals
        );
        assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats, true));
        assert_eq!(out.stats, d.stats());
        assert_eq!(out.t, 10.0);
        assert!(err < 10.0 * tol, "error {err:e} at tol {tol:e}");
        errs.push(err);
    }
    // Error per step ∝ h⁹ controlled by tol: the global error falls by ~100^(8/9) ≈ 60 per 100×
    // tolerance; accept a wide band around it.
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        eprintln!("error ratio per 100× tolerance: {ratio:.1}");
        assert!(ratio > 10.0 && ratio < 1000.0, "error ratio per 100× tolerance: {ratio}");
    }
}

#[test]
fn hairer_defaults_for_dop853_work_too() {
    // dop853.f's own step size control (0.9, [0.333, 6], β = 0) instead of the shared defaults.
    for opts in [
        IntegratorOptions::with_tolerances(1e-9, 1e-9),
        hairer_step_control(IntegratorOptions::with_tolerances(1e-9, 1e-9)),
    ] {
        let mut d = Dop853::new(U2, opts);
        let out = d.integrate(0.0, &Vector2::new(1.0, 0.0), 10.0, oscillator, keep_going).unwrap();
        let err = (d.state() - exact(10.0)).norm();
        eprintln!(
            "safety {}, fac [{}, {}], beta {}: error {err:.3e}, steps {}, rejected {}",
            opts.safety,
            opts.fac_min,
            opts.fac_max,
            opts.beta,
            out.stats.accepted,
            out.stats.rejected
        );
        assert!(err < 1e-8);
        assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats, true));
    }
}

#[test]
fn decay_along_an_adaptive_run() {
    let mut d = Dop853::new(U1, IntegratorOptions::with_tolerances(1e-12, 1e-14));
    let mut worst: f64 = 0.0;
    let out = d
        .integrate(0.0, &Vector1::new(1.0), 5.0, decay, |s: &Step<'_, U1>| {
            worst = worst.max((s.x_new[0] - (-s.t_new).exp()).abs() / (-s.t_new).exp());
            Control::Continue
        })
        .unwrap();
    eprintln!(
        "y' = -y, rtol 1e-12: worst relative error along the path {worst:.3e} in {} steps",
        out.stats.accepted
    );
    assert!(worst < 1e-11);
    assert_eq!(d.t(), 5.0);
}

/// One step of size h from the exact state at 0.3: the largest error of the dense output
/// inside the step (θ = 0.05 … 0.95), and the error at its end.
fn dense_local_error(h: f64) -> (f64, f64) {
    let t0 = 0.3;
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(h));
    let (mut inside, mut end): (f64, f64) = (0.0, 0.0);
    let mut y = Vector2::zeros();
    d.integrate(t0, &exact(t0), t0 + h, oscillator, |s: &Step<'_, U2>| {
        for k in 1..20 {
            let t = s.t_old + s.h() * k as f64 / 20.0;
            s.interpolate(t, &mut y);
            inside = inside.max((y - exact(t)).norm());
        }
        end = (s.x_new - exact(s.t_new)).norm();
        Control::Continue
    })
    .unwrap();
    (inside, end)
}

#[test]
fn dense_output_is_of_order_seven() {
    // A continuous extension of order 7 has local error O(h⁸) inside the step (an error ratio
    // of 2⁸ per halving), against O(h⁹) of the 8th-order solution at its end.
    let hs = [1.6, 0.8, 0.4, 0.2];
    let errs: Vec<(f64, f64)> = hs.iter().map(|&h| dense_local_error(h)).collect();
    let inside: Vec<f64> = errs.iter().map(|e| e.0).collect();
    let end: Vec<f64> = errs.iter().map(|e| e.1).collect();
    let p_inside = observed_orders(&inside, &hs);
    let p_end = observed_orders(&end, &hs);
    eprintln!(
        "dense output, one step of h = {hs:?}: local errors inside {}, log2 ratios {p_inside:.3?}",
        sci(&inside)
    );
    eprintln!("  at the step's end: {}, log2 ratios {p_end:.3?}", sci(&end));
    for p in &p_inside {
        assert!((7.5..8.6).contains(p), "local order of the dense output {p} (expected 8 = 7 + 1)");
    }
    for p in &p_end {
        assert!((8.5..9.6).contains(p), "local order at the end {p} (expected 9 = 8 + 1)");
    }
}

/// Fixed steps of h over [0, 8]: the largest error of the dense output at θ = 1/2 along the run.
fn dense_global_midpoint_error(h: f64) -> f64 {
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(h));
    let mut worst: f64 = 0.0;
    let mut y = Vector2::zeros();
    d.integrate(0.0, &Vector2::new(1.0, 0.0), 8.0, oscillator, |s: &Step<'_, U2>| {
        let t = s.t_old + 0.5 * s.h();
        s.interpolate(t, &mut y);
        worst = worst.max((y - exact(t)).norm());
        Control::Continue
    })
    .unwrap();
    worst
}

#[test]
fn dense_output_at_midpoints_of_a_fixed_step_run() {
    // Globally, the midpoint values carry the solution's error O(h⁸) plus the interpolation's
    // local error O(h⁸): observed order 8.
    let hs = [1.0, 0.5, 0.25, 0.125];
    let errs: Vec<f64> = hs.iter().map(|&h| dense_global_midpoint_error(h)).collect();
    let p = observed_orders(&errs, &hs);
    eprintln!(
        "dense output at midpoints, fixed steps h = {hs:?}: errors {}, observed orders {p:.3?}",
        sci(&errs)
    );
    for p in p {
        assert!((7.4..8.6).contains(&p), "observed order at midpoints {p}");
    }
}

#[test]
fn dense_output_is_exact_at_both_ends() {
    let mut d = Dop853::new(U2, IntegratorOptions::with_tolerances(1e-10, 1e-10));
    let mut worst: f64 = 0.0;
    let mut y = Vector2::zeros();
    let mut previous = Vector2::new(1.0, 0.0);
    let mut steps = 0;
    d.integrate(0.0, &previous.clone(), 20.0, oscillator, |s: &Step<'_, U2>| {
        s.interpolate(s.t_old, &mut y);
        assert_eq!(y, previous, "dense output at t_old");
        s.interpolate(s.t_new, &mut y);
        assert_eq!(y, *s.x_new, "dense output at t_new");
        for k in 1..10 {
            let t = s.t_old + s.h() * k as f64 / 10.0;
            s.interpolate(t, &mut y);
            worst = worst.max((y - exact(t)).norm());
        }
        previous = *s.x_new;
        steps += 1;
        Control::Continue
    })
    .unwrap();
    eprintln!("dense output error along an adaptive run at tol 1e-10: {worst:.3e} ({steps} steps)");
    assert!(worst < 1e-8);
}

#[test]
fn fixed_steps_count_and_land_on_t_end() {
    // [0, 1] in steps of 0.3: 0.3, 0.6, 0.9, then 0.1 (shortened), no HINIT evaluation.
    let mut d = Dop853::new(U1, IntegratorOptions::fixed_step(0.3));
    let mut ends = Vec::new();
    let out = d
        .integrate(0.0, &Vector1::new(1.0), 1.0, decay, |s: &Step<'_, U1>| {
            ends.push(s.t_new);
            Control::Continue
        })
        .unwrap();
    assert_eq!(ends.len(), 4);
    assert_eq!(*ends.last().unwrap(), 1.0);
    assert_eq!(out.t, 1.0);
    assert_eq!(out.stats.rejected, 0);
    assert_eq!(out.stats.rhs_evals, 1 + 15 * 4);
    assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats, false));
}

#[test]
fn observer_can_stop() {
    let mut d = Dop853::new(U1, IntegratorOptions::fixed_step(0.1));
    let out = d
        .integrate(0.0, &Vector1::new(1.0), 10.0, decay, |s: &Step<'_, U1>| {
            if s.t_new >= 0.5 - 1e-12 {
                Control::Stop
            } else {
                Control::Continue
            }
        })
        .unwrap();
    assert!(out.stopped);
    assert!((out.t - 0.5).abs() < 1e-12);
    assert_eq!(d.t(), out.t);
    assert_eq!(out.stats.accepted, 5);
}

#[test]
fn zero_length_interval() {
    let mut d = Dop853::new(
        U1,
        IntegratorOptions {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 1_000_000,
            ..IntegratorOptions::default()
        },
    );
    let out = d.integrate(2.0, &Vector1::new(3.0), 2.0, decay, keep_going).unwrap();
    assert_eq!((out.t, out.stopped, out.stats), (2.0, false, IntegrationStats::default()));
    assert_eq!(d.state()[0], 3.0);
}

#[test]
fn blow_up_is_a_step_size_underflow() {
    // y' = y², y(0) = 1: y = 1/(1 − t) has a pole at t = 1.
    let mut d = Dop853::new(U1, IntegratorOptions::with_tolerances(1e-8, 1e-8));
    let r = d.integrate(
        0.0,
        &Vector1::new(1.0),
        2.0,
        |_t, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> R {
            dy[0] = y[0] * y[0];
            Ok(())
        },
        keep_going,
    );
    match r {
        Err(IntegrateError::StepSizeUnderflow { t, .. }) => {
            assert!((t - 1.0).abs() < 1e-6, "t = {t}")
        }
        other => panic!("expected StepSizeUnderflow, got {other:?}"),
    }
}

#[test]
fn fixed_step_blow_up_is_non_finite() {
    // y' = y² from y = 1e200 with h = 1: the stages overflow.
    let mut d = Dop853::new(U1, IntegratorOptions::fixed_step(1.0));
    let r = d.integrate(
        0.0,
        &Vector1::new(1e200),
        2.0,
        |_t, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> R {
            dy[0] = y[0] * y[0];
            Ok(())
        },
        keep_going,
    );
    assert!(matches!(r, Err(IntegrateError::NonFinite { .. })), "{r:?}");
}

#[test]
fn too_many_steps() {
    let mut d = Dop853::new(
        U1,
        IntegratorOptions { max_steps: 10, ..IntegratorOptions::with_tolerances(1e-12, 1e-12) },
    );
    let r = d.integrate(0.0, &Vector1::new(1.0), 1000.0, decay, keep_going);
    assert!(matches!(r, Err(IntegrateError::TooManySteps { steps: 10, .. })), "{r:?}");
    // The state is that of the last accepted step.
    assert!(d.t() > 0.0 && d.t() < 1000.0);
    assert!((d.state()[0] - (-d.t()).exp()).abs() < 1e-10);
}

#[test]
fn invalid_input() {
    let x0 = Vector1::new(1.0);
    let run = |opts: IntegratorOptions, t0: f64, x0: &Vector1<f64>, t_end: f64| {
        let mut d = Dop853::new(U1, opts);
        d.integrate(t0, x0, t_end, decay, keep_going)
    };
    let invalid = |r: Result<_, IntegrateError<Infallible>>| {
        matches!(r, Err(IntegrateError::InvalidInput(_)))
    };
    let ok = IntegratorOptions {
        rtol: 1e-6,
        atol: 1e-9,
        max_steps: 1_000_000,
        ..IntegratorOptions::default()
    };
    assert!(invalid(run(ok, 1.0, &x0, 0.0)), "backward interval");
    assert!(invalid(run(ok, 0.0, &x0, f64::INFINITY)), "infinite t_end");
    assert!(invalid(run(ok, f64::NAN, &x0, 1.0)), "NaN t0");
    assert!(invalid(run(ok, 0.0, &Vector1::new(f64::NAN), 1.0)), "NaN x0");
    assert!(
        invalid(run(IntegratorOptions::with_tolerances(0.0, 0.0), 0.0, &x0, 1.0)),
        "zero tolerances"
    );
    assert!(
        invalid(run(IntegratorOptions::with_tolerances(-1e-6, 1e-6), 0.0, &x0, 1.0)),
        "negative rtol"
    );
    assert!(invalid(run(IntegratorOptions { h0: Some(-0.1), ..ok }, 0.0, &x0, 1.0)), "negative h0");
    assert!(invalid(run(IntegratorOptions { h0: Some(0.0), ..ok }, 0.0, &x0, 1.0)), "zero h0");
    assert!(invalid(run(IntegratorOptions { fac_min: 2.0, ..ok }, 0.0, &x0, 1.0)), "fac_min > 1");
    assert!(invalid(run(IntegratorOptions { fac_max: 0.5, ..ok }, 0.0, &x0, 1.0)), "fac_max < 1");
    assert!(invalid(run(IntegratorOptions { safety: 0.0, ..ok }, 0.0, &x0, 1.0)), "zero safety");
    // Fixed steps ignore the tolerances.
    assert!(run(
        IntegratorOptions { rtol: 0.0, atol: 0.0, ..IntegratorOptions::fixed_step(0.1) },
        0.0,
        &x0,
        1.0
    )
    .is_ok());
}

#[test]
fn rhs_errors_propagate() {
    // Failing in a stage of a step (t > 0.5), and at the start (every t).
    let fail_after = |t_fail: f64| {
        move |t: f64, _y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            if t > t_fail {
                return Err("boom");
            }
            dy[0] = 1.0;
            Ok(())
        }
    };
    let mut d = Dop853::new(
        U1,
        IntegratorOptions {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 1_000_000,
            ..IntegratorOptions::default()
        },
    );
    assert_eq!(
        d.integrate(0.0, &Vector1::new(1.0), 1.0, fail_after(0.5), keep_going),
        Err(IntegrateError::Rhs("boom"))
    );
    assert_eq!(
        d.integrate(0.0, &Vector1::new(1.0), 1.0, fail_after(-1.0), keep_going),
        Err(IntegrateError::Rhs("boom"))
    );
    // Only the dense-output stage 14 fails: with one step of h = 1 from 0 it is the only
    // evaluation at t = c14·h = 0.1 exactly.
    let mut d = Dop853::new(U1, IntegratorOptions::fixed_step(1.0));
    let r = d.integrate(
        0.0,
        &Vector1::new(1.0),
        1.0,
        |t: f64, _y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            if t == 0.1 {
                return Err("dense");
            }
            dy[0] = 1.0;
            Ok(())
        },
        keep_going,
    );
    assert_eq!(r, Err(IntegrateError::Rhs("dense")));
}

/// Moves every accepted state of the oscillator back onto its invariant circle x² + v² = 1.
struct ToCircle {
    projections: usize,
    worst_invariant: f64,
    worst_move: f64,
}

// `&mut`, so that the test can read the counts afterwards.
impl StepObserver<U2, Infallible> for &mut ToCircle {
    fn project(&mut self, _t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        let r = x.norm();
        self.worst_move = self.worst_move.max((r - 1.0).abs());
        *x /= r;
        self.projections += 1;
        Ok(true)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        // The observer sees the moved state …
        self.worst_invariant = self.worst_invariant.max((step.x_new.norm_squared() - 1.0).abs());
        // … while the dense output still ends at the method's own.
        let mut y = Vector2::zeros();
        step.interpolate(step.t_new, &mut y);
        assert!((y - step.x_new).norm() <= self.worst_move + 1e-15);
        Control::Continue
    }
}

#[test]
fn projection_is_applied_and_f_reevaluated() {
    let mut d = Dop853::new(U2, IntegratorOptions::with_tolerances(1e-6, 1e-6));
    let mut obs = ToCircle { projections: 0, worst_invariant: 0.0, worst_move: 0.0 };
    let out = d.integrate(0.0, &Vector2::new(1.0, 0.0), 50.0, oscillator, &mut obs).unwrap();
    eprintln!(
        "projection onto the circle: {} steps, {} projections, largest move {:.3e}, invariant after {:.1e}, rhs {}",
        out.stats.accepted, obs.projections, obs.worst_move, obs.worst_invariant, out.stats.rhs_evals
    );
    assert_eq!(obs.projections, out.stats.accepted);
    assert!(obs.worst_move > 0.0, "nothing to project");
    assert!(obs.worst_invariant < 1e-15);
    // One more evaluation per projection.
    assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats, true) + obs.projections);
    assert!((d.state().norm() - 1.0).abs() < 1e-15);
}

/// Replaces every accepted state by the exact solution: then only the re-evaluated f keeps the
/// next step consistent (with a stale FSAL stage the run would carry the initial error along).
struct ToExact;

impl StepObserver<U2, Infallible> for ToExact {
    fn project(&mut self, t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        *x = exact(t);
        Ok(true)
    }
    fn accepted(&mut self, _step: &Step<'_, U2>) -> Control {
        Control::Continue
    }
}

#[test]
fn next_step_starts_from_the_projected_state() {
    // Start 10% off the solution through (1, 0): after the first projection the integration
    // follows the exact solution to within the local error of one step.
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(0.25));
    d.integrate(0.0, &Vector2::new(1.1, 0.0), 5.0, oscillator, ToExact).unwrap();
    assert_eq!(*d.state(), exact(5.0));
    // Look at the last step's end before the projection: run to 5 and compare the dense output.
    let mut before = Vector2::zeros();
    let mut last_err: f64 = 0.0;
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(0.25));
    struct Check<'a> {
        before: &'a mut Vector2<f64>,
        last_err: &'a mut f64,
    }
    impl StepObserver<U2, Infallible> for Check<'_> {
        fn project(&mut self, t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
            *x = exact(t);
            Ok(true)
        }
        fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
            step.interpolate(step.t_new, self.before);
            if step.t_old > 0.0 {
                // Steps after the first start on the exact solution.
                *self.last_err = self.last_err.max((*self.before - exact(step.t_new)).norm());
            }
            Control::Continue
        }
    }
    let out = d
        .integrate(
            0.0,
            &Vector2::new(1.1, 0.0),
            5.0,
            oscillator,
            Check { before: &mut before, last_err: &mut last_err },
        )
        .unwrap();
    eprintln!("projection onto the exact solution, h = 0.25: largest one-step error after the first step {last_err:.3e}");
    assert!(last_err < 1e-10, "{last_err:e}: the step after a projection did not start from it");
    assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats, false) + out.stats.accepted);
}

#[test]
fn projection_errors_propagate() {
    struct Fails;
    impl StepObserver<U2, &'static str> for Fails {
        fn project(&mut self, t: f64, _x: &mut Vector2<f64>) -> Result<bool, &'static str> {
            if t > 1.0 {
                Err("projection failed")
            } else {
                Ok(false)
            }
        }
        fn accepted(&mut self, _step: &Step<'_, U2>) -> Control {
            Control::Continue
        }
    }
    let mut d = Dop853::new(U2, IntegratorOptions::fixed_step(0.5));
    let r = d.integrate(
        0.0,
        &Vector2::new(1.0, 0.0),
        3.0,
        |_t, y: &Vector2<f64>, dy: &mut Vector2<f64>| -> Result<(), &'static str> {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        },
        Fails,
    );
    assert_eq!(r, Err(IntegrateError::Rhs("projection failed")));
    // Nothing projected (Ok(false)): no extra evaluations for the two steps that passed.
    assert_eq!(d.t(), 1.5);
}
