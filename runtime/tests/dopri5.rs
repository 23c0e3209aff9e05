//! Dormand–Prince 5(4): order, dense output, adaptivity, counters, errors.

use mechgen_runtime::nalgebra::{Vector1, Vector2, U1, U2};
use mechgen_runtime::{Control, Dopri5, IntegrateError, Integrator, IntegratorOptions, Step};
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

fn decay_error_fixed(h: f64) -> f64 {
    let mut d = Dopri5::new(U1, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector1::new(1.0), 1.0, decay, |_: &Step<'_, U1>| Control::Continue).unwrap();
    (d.state()[0] - (-1.0f64).exp()).abs()
}

fn oscillator_error_fixed(h: f64) -> f64 {
    let mut d = Dopri5::new(U2, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector2::new(1.0, 0.0), 5.0, oscillator, |_: &Step<'_, U2>| {
        Control::Continue
    })
    .unwrap();
    (d.state() - Vector2::new(5.0f64.cos(), -5.0f64.sin())).norm()
}

fn observed_orders(err: impl Fn(f64) -> f64, hs: &[f64]) -> Vec<f64> {
    hs.windows(2).map(|w| (err(w[0]) / err(w[1])).log2() / (w[0] / w[1]).log2()).collect()
}

#[test]
fn order_five_with_fixed_steps() {
    let hs = [0.2, 0.1, 0.05, 0.025];
    let p1 = observed_orders(decay_error_fixed, &hs);
    let p2 = observed_orders(oscillator_error_fixed, &hs);
    eprintln!("observed orders: y' = -y {p1:?}; oscillator {p2:?}");
    for p in p1.iter().chain(&p2) {
        assert!((4.7..5.4).contains(p), "observed order {p}");
    }
}

#[test]
fn adaptive_error_follows_tolerance() {
    // For a 5th-order method with error-per-step control the global error scales ≈ tol^(5/6)…tol.
    let mut errs = Vec::new();
    for &tol in &[1e-6, 1e-8, 1e-10, 1e-12] {
        let mut d = Dopri5::new(U2, IntegratorOptions::with_tolerances(tol, tol));
        let out = d
            .integrate(0.0, &Vector2::new(1.0, 0.0), 10.0, oscillator, |_: &Step<'_, U2>| {
                Control::Continue
            })
            .unwrap();
        let err = (d.state() - Vector2::new(10.0f64.cos(), -10.0f64.sin())).norm();
        eprintln!(
            "tol {tol:e}: error {err:e}, steps {}, rejected {}, rhs {}",
            out.stats.accepted, out.stats.rejected, out.stats.rhs_evals
        );
        // rhs count: 1 initial + 1 for the initial-step heuristic + 6 per attempted step (FSAL).
        assert_eq!(out.stats.rhs_evals, 2 + 6 * (out.stats.accepted + out.stats.rejected));
        assert!(err < 100.0 * tol, "error {err:e} at tol {tol:e}");
        errs.push(err);
    }
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(ratio > 10.0 && ratio < 1000.0, "error ratio per 100× tolerance: {ratio}");
    }
}

#[test]
fn exact_solution_of_decay_adaptive() {
    let mut d = Dopri5::new(U1, IntegratorOptions::with_tolerances(1e-12, 1e-14));
    let mut worst: f64 = 0.0;
    d.integrate(0.0, &Vector1::new(1.0), 5.0, decay, |s: &Step<'_, U1>| {
        worst = worst.max((s.x_new[0] - (-s.t_new).exp()).abs() / (-s.t_new).exp());
        Control::Continue
    })
    .unwrap();
    eprintln!("y' = -y, rtol 1e-12: worst relative error along the path {worst:e}");
    assert!(worst < 1e-10);
    assert_eq!(d.t(), 5.0);
}

/// One step of size h from the exact state; the largest interpolation error inside the step.
fn dense_local_error(h: f64) -> f64 {
    let mut d = Dopri5::new(U2, IntegratorOptions::fixed_step(h));
    let mut worst: f64 = 0.0;
    let mut y = Vector2::zeros();
    d.integrate(
        0.3,
        &Vector2::new(0.3f64.cos(), -0.3f64.sin()),
        0.3 + h,
        oscillator,
        |s: &Step<'_, U2>| {
            for k in 0..=20 {
                let t = s.t_old + s.h() * k as f64 / 20.0;
                s.interpolate(t, &mut y);
                worst = worst.max((y - Vector2::new(t.cos(), -t.sin())).norm());
            }
            Control::Continue
        },
    )
    .unwrap();
    worst
}

#[test]
fn dense_output_is_locally_fifth_order() {
    let hs = [0.4, 0.2, 0.1, 0.05];
    let errs: Vec<f64> = hs.iter().map(|&h| dense_local_error(h)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("dense output local errors {errs:?}, orders {orders:?}");
    for p in orders {
        assert!((4.6..5.6).contains(&p), "local order of the dense output {p}");
    }
}

#[test]
fn dense_output_along_an_adaptive_run() {
    let mut d = Dopri5::new(U2, IntegratorOptions::with_tolerances(1e-10, 1e-10));
    let mut worst: f64 = 0.0;
    let mut y = Vector2::zeros();
    d.integrate(0.0, &Vector2::new(1.0, 0.0), 20.0, oscillator, |s: &Step<'_, U2>| {
        // Exact at both ends.
        s.interpolate(s.t_new, &mut y);
        assert_eq!(y, *s.x_new);
        for k in 1..10 {
            let t = s.t_old + s.h() * k as f64 / 10.0;
            s.interpolate(t, &mut y);
            worst = worst.max((y - Vector2::new(t.cos(), -t.sin())).norm());
        }
        Control::Continue
    })
    .unwrap();
    eprintln!("dense output error along an adaptive run at tol 1e-10: {worst:e}");
    assert!(worst < 1e-8);
}

#[test]
fn observer_can_stop() {
    let mut d = Dopri5::new(U1, IntegratorOptions::fixed_step(0.1));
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
    assert_eq!(out.stats.accepted, 5);
}

#[test]
fn blow_up_is_a_step_size_underflow() {
    // y' = y², y(0) = 1: y = 1/(1 − t) has a pole at t = 1.
    let mut d = Dopri5::new(U1, IntegratorOptions::with_tolerances(1e-8, 1e-8));
    let r = d.integrate(
        0.0,
        &Vector1::new(1.0),
        2.0,
        |_t, y: &Vector1<f64>, dy: &mut Vector1<f64>| -> R {
            dy[0] = y[0] * y[0];
            Ok(())
        },
        |_: &Step<'_, U1>| Control::Continue,
    );
    match r {
        Err(IntegrateError::StepSizeUnderflow { t, .. }) => {
            assert!((t - 1.0).abs() < 1e-6, "t = {t}")
        }
        other => panic!("expected StepSizeUnderflow, got {other:?}"),
    }
}

#[test]
fn too_many_steps_and_rhs_errors_propagate() {
    let mut d = Dopri5::new(
        U1,
        IntegratorOptions { max_steps: 10, ..IntegratorOptions::with_tolerances(1e-12, 1e-12) },
    );
    assert!(matches!(
        d.integrate(0.0, &Vector1::new(1.0), 100.0, decay, |_: &Step<'_, U1>| Control::Continue),
        Err(IntegrateError::TooManySteps { steps: 10, .. })
    ));
    let mut d = Dopri5::new(
        U1,
        IntegratorOptions {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 1_000_000,
            ..IntegratorOptions::default()
        },
    );
    let r = d.integrate(
        0.0,
        &Vector1::new(1.0),
        1.0,
        |t, _y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            if t > 0.5 {
                return Err("boom");
            }
            dy[0] = 1.0;
            Ok(())
        },
        |_: &Step<'_, U1>| Control::Continue,
    );
    assert_eq!(r, Err(IntegrateError::Rhs("boom")));
}

#[test]
fn invalid_input() {
    let x0 = Vector1::new(1.0);
    let run = |opts: IntegratorOptions, t0: f64, x0: &Vector1<f64>, t_end: f64| {
        Dopri5::new(U1, opts).integrate(t0, x0, t_end, decay, |_: &Step<'_, U1>| Control::Continue)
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
    assert!(invalid(run(ok, 0.0, &Vector1::new(f64::NAN), 1.0)), "NaN x0");
    assert!(
        invalid(run(IntegratorOptions::with_tolerances(0.0, 0.0), 0.0, &x0, 1.0)),
        "zero tolerances"
    );
    assert!(invalid(run(IntegratorOptions { h0: Some(0.0), ..ok }, 0.0, &x0, 1.0)), "zero h0");
    // Step size control settings that would make `f64::clamp` panic, or make no sense.
    assert!(
        invalid(run(IntegratorOptions { fac_min: 0.5, fac_max: 0.4, ..ok }, 0.0, &x0, 1.0)),
        "inverted bounds"
    );
    assert!(
        invalid(run(IntegratorOptions { fac_max: f64::NAN, ..ok }, 0.0, &x0, 1.0)),
        "NaN fac_max"
    );
    assert!(invalid(run(IntegratorOptions { safety: 0.0, ..ok }, 0.0, &x0, 1.0)), "zero safety");
    // Fixed steps without h0 take HINIT's first step, which the tolerances scale.
    assert!(
        invalid(run(
            IntegratorOptions { rtol: 0.0, atol: 0.0, h0: None, adaptive: false, ..ok },
            0.0,
            &x0,
            1.0
        )),
        "HINIT without tolerances"
    );
    // Fixed steps of a given size ignore the tolerances.
    assert!(run(
        IntegratorOptions { rtol: 0.0, atol: 0.0, ..IntegratorOptions::fixed_step(0.1) },
        0.0,
        &x0,
        1.0
    )
    .is_ok());
}
