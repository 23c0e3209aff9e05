//! Radau IIA (order 5), what is its own: stiff problems (Prothero–Robinson, Van der Pol,
//! Robertson, a heat equation of dimension 20), the projection hook (f evaluated at the moved
//! state, no extra cost), counters, the fixed-step grid, its tolerance requirements, Newton
//! failing with fixed steps. Order, dense output, adaptivity, stopping and the shared failures are
//! checked for every method in `methods`.

use mechgen_runtime::integrate::{
    Dopri5, IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Radau5, Step,
    StepObserver,
};
use mechgen_runtime::nalgebra::{DVector, Dyn, Vector1, Vector2, Vector3, U1, U2, U3};
use mechgen_runtime::Control;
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

fn fmt_stats(s: &IntegrationStats) -> String {
    format!(
        "steps {} (rejected {}), rhs {}, jacobians {}, decompositions {}",
        s.accepted, s.rejected, s.rhs_evals, s.jacobians, s.decompositions
    )
}

/// Prothero–Robinson: y' = λ(y − g) + g', g = sin t; the exact solution is y = g from y(0) = 0.
fn prothero_robinson(lambda: f64) -> impl FnMut(f64, &Vector1<f64>, &mut Vector1<f64>) -> R {
    move |t, y, dy| {
        dy[0] = lambda * (y[0] - t.sin()) + t.cos();
        Ok(())
    }
}

#[test]
fn prothero_robinson_takes_large_steps() {
    for &lambda in &[-1e6, -1e7, -1e8] {
        let mut r = Radau5::new(U1, IntegratorOptions::with_tolerances(1e-6, 1e-6));
        let mut worst: f64 = 0.0;
        let mut h_max: f64 = 0.0;
        let out = r
            .integrate(
                0.0,
                &Vector1::new(0.0),
                10.0,
                prothero_robinson(lambda),
                |s: &Step<'_, U1>| {
                    worst = worst.max((s.x_new[0] - s.t_new.sin()).abs());
                    h_max = h_max.max(s.h());
                    Control::Continue
                },
            )
            .unwrap();
        eprintln!(
            "Prothero–Robinson λ = {lambda:e}, tol 1e-6: max error {worst:.3e}, largest step {h_max:.3} (= {:.1e}/|λ|), {}",
            h_max * lambda.abs(),
            fmt_stats(&out.stats)
        );
        assert!(worst < 1e-6, "error {worst:e}");
        assert!(h_max * lambda.abs() > 1e4, "steps far beyond 1/|λ|");
        assert!(out.stats.rhs_evals < 3000);
    }
}

#[test]
fn prothero_robinson_costs_far_less_than_dopri5() {
    let (lambda, t_end, tol) = (-1e6, 1.0, 1e-6);
    let opts =
        IntegratorOptions { max_steps: 10_000_000, ..IntegratorOptions::with_tolerances(tol, tol) };
    let mut r = Radau5::new(U1, opts);
    let radau = r
        .integrate(0.0, &Vector1::new(0.0), t_end, prothero_robinson(lambda), |_: &Step<'_, U1>| {
            Control::Continue
        })
        .unwrap();
    let err_radau = (r.state()[0] - t_end.sin()).abs();
    let mut d = Dopri5::new(U1, opts);
    let dopri = d
        .integrate(0.0, &Vector1::new(0.0), t_end, prothero_robinson(lambda), |_: &Step<'_, U1>| {
            Control::Continue
        })
        .unwrap();
    let err_dopri = (d.state()[0] - t_end.sin()).abs();
    let ratio = dopri.stats.rhs_evals as f64 / radau.stats.rhs_evals as f64;
    eprintln!("Prothero–Robinson λ = {lambda:e} on [0, {t_end}], tol {tol:e}:");
    eprintln!("  radau5: error {err_radau:.3e}, {}", fmt_stats(&radau.stats));
    eprintln!("  dopri5: error {err_dopri:.3e}, {}", fmt_stats(&dopri.stats));
    eprintln!("  rhs evaluations dopri5 / radau5 = {ratio:.0}");
    assert!(err_radau < 1e-6);
    assert!(ratio > 100.0, "dopri5 / radau5 rhs evaluations: {ratio}");
}

/// Van der Pol in Hairer's scaling: y1' = y2, y2' = ((1 − y1²) y2 − y1)/ε.
fn van_der_pol(t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> R {
    let _ = t;
    const EPS: f64 = 1e-6;
    dy[0] = y[1];
    dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / EPS;
    Ok(())
}

fn van_der_pol_run(y0: Vector2<f64>, rtol: f64, atol: f64) -> (Vector2<f64>, IntegrationStats) {
    let mut r = Radau5::new(U2, IntegratorOptions::with_tolerances(rtol, atol));
    let out =
        r.integrate(0.0, &y0, 2.0, van_der_pol, |_: &Step<'_, U2>| Control::Continue).unwrap();
    (*r.state(), out.stats)
}

#[test]
fn van_der_pol_error_decreases_with_tolerance() {
    let y0 = Vector2::new(2.0, -0.66);
    let (reference, ref_stats) = van_der_pol_run(y0, 1e-12, 1e-12);
    eprintln!("Van der Pol ε = 1e-6, y(0) = (2, −0.66): reference y(2) = {:.15e}, {:.15e} (rtol 1e-12; {})", reference[0], reference[1], fmt_stats(&ref_stats));
    let mut errs = Vec::new();
    for &tol in &[1e-4, 1e-6, 1e-8, 1e-10] {
        let (y, stats) = van_der_pol_run(y0, tol, tol);
        let err = (y - reference).component_div(&reference.abs()).amax();
        eprintln!("  tol {tol:e}: relative error {err:.3e}, {}", fmt_stats(&stats));
        errs.push(err);
    }
    assert!(errs[0] < 1e-2, "tol 1e-4: {}", errs[0]);
    for w in errs.windows(2) {
        assert!(w[0] / w[1] > 5.0, "error ratio per 100× tolerance: {}", w[0] / w[1]);
    }
    assert!(errs[3] < 1e-8);
}

#[test]
fn van_der_pol_matches_the_published_reference() {
    // Test Set for IVP Solvers (Bari), problem VDPOL: μ = 1000 on [0, 2000], y(0) = (2, 0),
    // y(2000) = (1.706167732170469, −0.8928097010248125e-3). With t = τ/μ, y2 = μ·dy1/dτ this is
    // Hairer's scaled form with ε = 1/μ² = 1e-6 on [0, 2]: y2(2) = −0.8928097010248125.
    let published = Vector2::new(1.706167732170469, -0.8928097010248125);
    for &tol in &[1e-6, 1e-9] {
        let (y, stats) = van_der_pol_run(Vector2::new(2.0, 0.0), tol, tol);
        let err = (y - published).component_div(&published.abs()).amax();
        eprintln!("Van der Pol y(0) = (2, 0), tol {tol:e}: relative error to the published y(2) {err:.3e}, {}", fmt_stats(&stats));
        assert!(err < 1e3 * tol, "tol {tol:e}: {err:e}");
    }
}

fn robertson(_t: f64, y: &Vector3<f64>, dy: &mut Vector3<f64>) -> R {
    let r1 = 0.04 * y[0];
    let r2 = 1e4 * y[1] * y[2];
    let r3 = 3e7 * y[1] * y[1];
    dy[0] = -r1 + r2;
    dy[1] = r1 - r2 - r3;
    dy[2] = r3;
    Ok(())
}

#[test]
fn robertson_conserves_mass_and_agrees_with_a_tight_run() {
    let y0 = Vector3::new(1.0, 0.0, 0.0);
    let t_end = 40.0;
    let mut tight = Radau5::new(U3, IntegratorOptions::with_tolerances(1e-12, 1e-18));
    let tight_out =
        tight.integrate(0.0, &y0, t_end, robertson, |_: &Step<'_, U3>| Control::Continue).unwrap();
    let reference = *tight.state();
    eprintln!(
        "Robertson y({t_end}) at rtol 1e-12: {:.12e} {:.12e} {:.12e} ({})",
        reference[0],
        reference[1],
        reference[2],
        fmt_stats(&tight_out.stats)
    );
    for &(rtol, atol) in &[(1e-4, 1e-10), (1e-7, 1e-13)] {
        let mut r = Radau5::new(U3, IntegratorOptions::with_tolerances(rtol, atol));
        let mut drift: f64 = 0.0;
        let out = r
            .integrate(0.0, &y0, t_end, robertson, |s: &Step<'_, U3>| {
                drift = drift.max((s.x_new.sum() - 1.0).abs());
                Control::Continue
            })
            .unwrap();
        let err = (r.state() - reference).component_div(&reference).amax();
        eprintln!("  rtol {rtol:e}, atol {atol:e}: max |y1+y2+y3 − 1| = {drift:.2e}, relative error {err:.3e}, {}", fmt_stats(&out.stats));
        assert!(drift < 1e-10, "mass drift {drift:e}");
        assert!(err < 100.0 * rtol, "relative error {err:e}");
    }
}

#[test]
fn heat_equation_of_dimension_20_with_dyn() {
    // y' = D y, D the second difference on 20 interior points of [0, 1] (Dirichlet), eigenvalues
    // λ_k = −4/Δx²·sin²(kπΔx/2) from −9.9 to −1.76e3, eigenvectors sin(kπ j Δx): stiff, linear.
    let n = 20;
    let dx = 1.0 / (n + 1) as f64;
    let mode = |k: usize| {
        DVector::from_fn(n, |j, _| (std::f64::consts::PI * k as f64 * (j + 1) as f64 * dx).sin())
    };
    let lam =
        |k: usize| -4.0 / (dx * dx) * (std::f64::consts::PI * k as f64 * dx / 2.0).sin().powi(2);
    let y0 = mode(1) + mode(n);
    let t_end = 0.5;
    let exact = mode(1) * (lam(1) * t_end).exp() + mode(n) * (lam(n) * t_end).exp();
    let mut r = Radau5::new(Dyn(n), IntegratorOptions::with_tolerances(1e-8, 1e-10));
    let out = r
        .integrate(
            0.0,
            &y0,
            t_end,
            |_t, y: &DVector<f64>, dy: &mut DVector<f64>| -> R {
                for j in 0..n {
                    let left = if j > 0 { y[j - 1] } else { 0.0 };
                    let right = if j + 1 < n { y[j + 1] } else { 0.0 };
                    dy[j] = (left - 2.0 * y[j] + right) / (dx * dx);
                }
                Ok(())
            },
            |_: &Step<'_, Dyn>| Control::Continue,
        )
        .unwrap();
    let err = (r.state() - &exact).amax();
    eprintln!(
        "heat equation n = {n}, tol 1e-8: max error {err:.3e} (solution ≈ {:.3e}), {}",
        exact.amax(),
        fmt_stats(&out.stats)
    );
    assert!(err < 1e-8);
    // Linear problem: Newton converges at once, so the Jacobian is kept for most steps.
    assert!(out.stats.jacobians < out.stats.accepted / 2, "{}", fmt_stats(&out.stats));
    // Each Jacobian costs n evaluations.
    assert!(
        out.stats.rhs_evals
            >= 1 + n * out.stats.jacobians + 3 * (out.stats.accepted + out.stats.rejected)
    );
}

/// Moves the oscillator's state onto the unit circle after every step.
struct OntoCircle {
    projections: usize,
    /// Largest distance between the dense output's end and the moved state.
    largest_move: f64,
    worst_radius: f64,
}

impl StepObserver<U2, &'static str> for &mut OntoCircle {
    fn project(&mut self, _t: f64, x: &mut Vector2<f64>) -> Result<bool, &'static str> {
        let r = x.norm();
        *x /= r;
        self.projections += 1;
        Ok(true)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        let mut end = Vector2::zeros();
        step.interpolate(step.t_new, &mut end);
        self.largest_move = self.largest_move.max((end - step.x_new).norm());
        self.worst_radius = self.worst_radius.max((step.x_new.norm() - 1.0).abs());
        Control::Continue
    }
}

#[test]
fn projection_hook_moves_the_state_and_f_is_evaluated_there() {
    let mut r = Radau5::new(U2, IntegratorOptions::with_tolerances(1e-6, 1e-6));
    let mut observer = OntoCircle { projections: 0, largest_move: 0.0, worst_radius: 0.0 };
    let mut calls = 0usize;
    let out = r
        .integrate(
            0.0,
            &Vector2::new(1.0, 0.0),
            20.0,
            |_t, y: &Vector2<f64>, dy: &mut Vector2<f64>| {
                calls += 1;
                dy[0] = y[1];
                dy[1] = -y[0];
                Ok(())
            },
            &mut observer,
        )
        .unwrap();
    let err = (r.state() - Vector2::new(20.0f64.cos(), -20.0f64.sin())).norm();
    eprintln!(
        "projection onto the circle: {} projections, largest move {:.2e}, worst radius error {:.1e}, final error {err:.2e}, {}",
        observer.projections,
        observer.largest_move,
        observer.worst_radius,
        fmt_stats(&out.stats)
    );
    assert_eq!(observer.projections, out.stats.accepted);
    assert!(observer.worst_radius < 1e-15);
    assert!(observer.largest_move > 0.0 && observer.largest_move < 1e-5);
    assert!((r.state().norm() - 1.0).abs() < 1e-15);
    assert!(err < 1e-4);
    assert_eq!(calls, out.stats.rhs_evals);
}

#[test]
fn projected_state_is_where_f_is_evaluated_next() {
    struct Shift;
    impl StepObserver<U1, Infallible> for Shift {
        fn project(&mut self, _t: f64, x: &mut Vector1<f64>) -> Result<bool, Infallible> {
            x[0] += 0.125;
            Ok(true)
        }
        fn accepted(&mut self, _step: &Step<'_, U1>) -> Control {
            Control::Continue
        }
    }
    let mut r = Radau5::new(U1, IntegratorOptions::fixed_step(0.25));
    let mut seen = Vec::new();
    r.integrate(
        0.0,
        &Vector1::new(1.0),
        1.0,
        |t, y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            seen.push((t, y[0]));
            dy[0] = -y[0];
            Ok(())
        },
        Shift,
    )
    .unwrap();
    // f(0.25, ·) is evaluated at the moved state (the step's end plus 0.125): the next step's
    // error estimate and Jacobian are taken there, and the next step starts from it.
    let x1 = (-0.25f64).exp() + 0.125;
    assert!(
        seen.iter().any(|&(t, y)| t == 0.25 && (y - x1).abs() < 1e-7),
        "no evaluation at the moved state {x1}"
    );
    let expected =
        (-1.0f64).exp() + 0.125 * ((-0.75f64).exp() + (-0.5f64).exp() + (-0.25f64).exp() + 1.0);
    assert!((r.state()[0] - expected).abs() < 1e-6, "{} vs {expected}", r.state()[0]);
}

#[test]
fn projection_errors_propagate() {
    struct Fails;
    impl StepObserver<U1, &'static str> for Fails {
        fn project(&mut self, _t: f64, _x: &mut Vector1<f64>) -> Result<bool, &'static str> {
            Err("no projection")
        }
        fn accepted(&mut self, _step: &Step<'_, U1>) -> Control {
            Control::Continue
        }
    }
    let mut r = Radau5::new(
        U1,
        IntegratorOptions {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 1_000_000,
            ..IntegratorOptions::default()
        },
    );
    let rhs = |_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> Result<(), &'static str> {
        dy[0] = -y[0];
        Ok(())
    };
    assert_eq!(
        r.integrate(0.0, &Vector1::new(1.0), 1.0, rhs, Fails),
        Err(IntegrateError::Rhs("no projection"))
    );
}

#[test]
fn counters_count_every_evaluation() {
    let mut r = Radau5::new(U2, IntegratorOptions::with_tolerances(1e-6, 1e-6));
    let mut calls = 0usize;
    let out = r
        .integrate(
            0.0,
            &Vector2::new(2.0, -0.66),
            2.0,
            |t, y: &Vector2<f64>, dy: &mut Vector2<f64>| {
                calls += 1;
                van_der_pol(t, y, dy)
            },
            |_: &Step<'_, U2>| Control::Continue,
        )
        .unwrap();
    let s = out.stats;
    eprintln!("Van der Pol tol 1e-6: {}; rhs calls {calls}", fmt_stats(&s));
    assert_eq!(calls, s.rhs_evals);
    assert_eq!(s, r.stats());
    assert!(s.jacobians >= 1 && s.decompositions >= s.jacobians);
    // Initial f, 2 per Jacobian, at least one Newton iteration (3 evaluations) per attempted step,
    // f at every new state but the last.
    assert!(s.rhs_evals >= 1 + 2 * s.jacobians + 3 * (s.accepted + s.rejected) + s.accepted - 1);
    // Reuse: fewer Jacobians and factorizations than steps.
    assert!(s.jacobians < s.accepted && s.decompositions < s.accepted + s.rejected);
    assert!(s.rejected > 0, "the relaxation oscillation needs some rejections");

    // Nothing to do: no evaluation.
    let out = r
        .integrate(1.0, &Vector2::new(2.0, 0.0), 1.0, van_der_pol, |_: &Step<'_, U2>| {
            Control::Continue
        })
        .unwrap();
    assert_eq!(out.stats, IntegrationStats::default());
    // A fresh run resets the counters.
    let out = r
        .integrate(0.0, &Vector2::new(1.0, 0.0), 0.5, oscillator, |_: &Step<'_, U2>| {
            Control::Continue
        })
        .unwrap();
    assert!(out.stats.accepted < s.accepted && out.stats.rhs_evals < s.rhs_evals);
}

#[test]
fn fixed_steps_land_on_the_grid() {
    let mut r = Radau5::new(U1, IntegratorOptions::fixed_step(0.1));
    let mut ends = Vec::new();
    let out = r
        .integrate(0.0, &Vector1::new(1.0), 1.05, decay, |s: &Step<'_, U1>| {
            ends.push(s.t_new);
            Control::Continue
        })
        .unwrap();
    assert_eq!(out.stats.accepted, 11);
    assert_eq!(out.stats.rejected, 0);
    for (k, t) in ends[..10].iter().enumerate() {
        assert_eq!(*t, (k + 1) as f64 * 0.1);
    }
    assert_eq!(*ends.last().unwrap(), 1.05);
    assert!((r.state()[0] - (-1.05f64).exp()).abs() < 1e-9);
}

#[test]
fn invalid_input() {
    let run = |opts: IntegratorOptions, t0: f64, y0: f64, t_end: f64| {
        Radau5::new(U1, opts)
            .integrate(t0, &Vector1::new(y0), t_end, decay, |_: &Step<'_, U1>| Control::Continue)
    };
    let d = IntegratorOptions {
        rtol: 1e-6,
        atol: 1e-9,
        max_steps: 1_000_000,
        ..IntegratorOptions::default()
    };
    let invalid = |r: Result<_, IntegrateError<Infallible>>| {
        matches!(r, Err(IntegrateError::InvalidInput(_)))
    };
    assert!(invalid(run(d, 1.0, 1.0, 0.0)), "backward");
    assert!(invalid(run(d, 0.0, 1.0, f64::INFINITY)), "infinite end");
    assert!(invalid(run(d, 0.0, f64::NAN, 1.0)), "NaN state");
    assert!(invalid(run(IntegratorOptions::with_tolerances(0.0, 1e-6), 0.0, 1.0, 1.0)), "rtol = 0");
    assert!(
        invalid(run(IntegratorOptions::with_tolerances(1e-16, 1e-6), 0.0, 1.0, 1.0)),
        "rtol below 10 eps"
    );
    assert!(invalid(run(IntegratorOptions::with_tolerances(1e-6, 0.0), 0.0, 1.0, 1.0)), "atol = 0");
    assert!(invalid(run(IntegratorOptions { h0: Some(-0.1), ..d }, 0.0, 1.0, 1.0)), "negative h0");
    assert!(
        invalid(run(IntegratorOptions { h0: None, adaptive: false, ..d }, 0.0, 1.0, 1.0)),
        "fixed steps without h0"
    );
    assert!(invalid(run(IntegratorOptions { h_max: 0.0, ..d }, 0.0, 1.0, 1.0)), "h_max = 0");
    // Step size control settings that would make `f64::clamp` panic, or make no sense.
    assert!(
        invalid(run(IntegratorOptions { fac_min: 0.5, fac_max: 0.4, ..d }, 0.0, 1.0, 1.0)),
        "inverted bounds"
    );
    assert!(
        invalid(run(IntegratorOptions { fac_min: f64::NAN, ..d }, 0.0, 1.0, 1.0)),
        "NaN fac_min"
    );
    assert!(
        invalid(run(IntegratorOptions { safety: -1.0, ..d }, 0.0, 1.0, 1.0)),
        "negative safety"
    );
}

fn square(_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>) -> R {
    dy[0] = y[0] * y[0];
    Ok(())
}

#[test]
fn fixed_step_newton_failure_is_reported() {
    // y' = y² with y(0) = 1 and h = 0.5: the stage equations have no real solution near y.
    let mut r = Radau5::new(U1, IntegratorOptions::fixed_step(0.5));
    let res =
        r.integrate(0.0, &Vector1::new(1.0), 2.0, square, |_: &Step<'_, U1>| Control::Continue);
    eprintln!("y' = y², fixed h = 0.5: {res:?}");
    assert!(matches!(res, Err(IntegrateError::NonFinite { .. })), "{res:?}");
}
