//! The classical Runge–Kutta method: order, the Hermite dense output, fixed steps landing on
//! `t_end`, counters, errors, the projection hook.

use mechgen_runtime::nalgebra::allocator::Allocator;
use mechgen_runtime::nalgebra::{DefaultAllocator, Dim, Vector1, Vector2, U1, U2};
use mechgen_runtime::{
    Control, IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Rk4, Step,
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

/// 1 evaluation at the start, 4 per step (stages 2–4 and f at the new state, which is the next
/// step's first stage).
fn expected_rhs(stats: &IntegrationStats) -> usize {
    1 + 4 * stats.accepted
}

fn decay_error(h: f64) -> f64 {
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector1::new(1.0), 2.0, decay, keep_going).unwrap();
    (d.state()[0] - (-2.0f64).exp()).abs()
}

fn oscillator_error(h: f64) -> f64 {
    let mut d = Rk4::new(U2, IntegratorOptions::fixed_step(h));
    d.integrate(0.0, &Vector2::new(1.0, 0.0), 5.0, oscillator, keep_going).unwrap();
    (d.state() - exact(5.0)).norm()
}

#[test]
fn order_four() {
    let hs = [0.2, 0.1, 0.05, 0.025];
    let e1: Vec<f64> = hs.iter().map(|&h| decay_error(h)).collect();
    let e2: Vec<f64> = hs.iter().map(|&h| oscillator_error(h)).collect();
    let p1 = observed_orders(&e1, &hs);
    let p2 = observed_orders(&e2, &hs);
    eprintln!("rk4 y' = -y on [0, 2], h = {hs:?}: errors {}, observed orders {p1:.3?}", sci(&e1));
    eprintln!(
        "rk4 oscillator on [0, 5], h = {hs:?}: errors {}, observed orders {p2:.3?}",
        sci(&e2)
    );
    for p in p1.iter().chain(&p2) {
        assert!((3.8..4.3).contains(p), "observed order {p}");
    }
}

/// One step of size h from the exact state: the largest error of the dense output inside.
fn dense_local_error(h: f64) -> f64 {
    let t0 = 0.3;
    let mut d = Rk4::new(U2, IntegratorOptions::fixed_step(h));
    let mut worst: f64 = 0.0;
    let mut y = Vector2::zeros();
    d.integrate(t0, &exact(t0), t0 + h, oscillator, |s: &Step<'_, U2>| {
        for k in 1..20 {
            let t = s.t_old + s.h() * k as f64 / 20.0;
            s.interpolate(t, &mut y);
            worst = worst.max((y - exact(t)).norm());
        }
        Control::Continue
    })
    .unwrap();
    worst
}

#[test]
fn hermite_dense_output_is_of_order_three() {
    // The cubic Hermite interpolant of exact end values and slopes errs by
    // x⁗(ξ)/4! · θ²(1 − θ)² h⁴; RK4's end value (error O(h⁵)) and slopes (O(h⁵), times h) do not
    // change that: the local error inside a step is O(h⁴), an interpolant of order 3.
    let hs = [0.2, 0.1, 0.05, 0.025];
    let errs: Vec<f64> = hs.iter().map(|&h| dense_local_error(h)).collect();
    let p = observed_orders(&errs, &hs);
    eprintln!(
        "rk4 Hermite dense output, one step of h = {hs:?}: local errors {}, log2 ratios {p:.3?}",
        sci(&errs)
    );
    for p in p {
        assert!(
            (3.8..4.3).contains(&p),
            "local order of the dense output {p} (expected 4 = 3 + 1)"
        );
    }
}

#[test]
fn hermite_dense_output_at_midpoints_globally() {
    // Along a run both the states (global error O(h⁴)) and the interpolation (local O(h⁴))
    // give order 4 at midpoints.
    let hs = [0.2, 0.1, 0.05, 0.025];
    let errs: Vec<f64> = hs
        .iter()
        .map(|&h| {
            let mut d = Rk4::new(U2, IntegratorOptions::fixed_step(h));
            let mut worst: f64 = 0.0;
            let mut y = Vector2::zeros();
            d.integrate(0.0, &Vector2::new(1.0, 0.0), 5.0, oscillator, |s: &Step<'_, U2>| {
                let t = s.t_old + 0.5 * s.h();
                s.interpolate(t, &mut y);
                worst = worst.max((y - exact(t)).norm());
                Control::Continue
            })
            .unwrap();
            worst
        })
        .collect();
    let p = observed_orders(&errs, &hs);
    eprintln!("rk4 dense output at midpoints along [0, 5], h = {hs:?}: errors {}, observed orders {p:.3?}", sci(&errs));
    for p in p {
        assert!((3.8..4.3).contains(&p), "observed order at midpoints {p}");
    }
}

#[test]
fn hermite_dense_output_is_exact_at_both_ends() {
    let mut d = Rk4::new(U2, IntegratorOptions::fixed_step(0.07));
    let mut previous = Vector2::new(1.0, 0.0);
    let mut y = Vector2::zeros();
    let mut steps = 0;
    d.integrate(0.0, &previous.clone(), 3.0, oscillator, |s: &Step<'_, U2>| {
        s.interpolate(s.t_old, &mut y);
        assert_eq!(y, previous, "at t_old");
        s.interpolate(s.t_new, &mut y);
        assert_eq!(y, *s.x_new, "at t_new");
        previous = *s.x_new;
        steps += 1;
        Control::Continue
    })
    .unwrap();
    assert_eq!(steps, 43); // 42 steps of 0.07, then 0.06
}

#[test]
fn last_step_is_shortened_to_land_on_t_end() {
    // [0, 1] in steps of 0.3: ends at 0.3, 0.6, 0.9 (each t0 + k·h), then 1 exactly.
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(0.3));
    let mut steps = Vec::new();
    let out = d
        .integrate(0.0, &Vector1::new(1.0), 1.0, decay, |s: &Step<'_, U1>| {
            steps.push((s.t_old, s.t_new));
            Control::Continue
        })
        .unwrap();
    eprintln!("rk4 steps over [0, 1] with h = 0.3: {steps:?}");
    assert_eq!(steps.len(), 4);
    for (k, &(_, t_new)) in steps.iter().take(3).enumerate() {
        assert_eq!(t_new, (k + 1) as f64 * 0.3);
    }
    assert_eq!(steps[3].1, 1.0);
    assert!((steps[3].1 - steps[3].0 - 0.1).abs() < 1e-15);
    assert_eq!((out.t, d.t(), out.stopped), (1.0, 1.0, false));
    // Many steps: no drift of t (step k ends at t0 + k·h) and still exactly t_end.
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(1e-3));
    let out = d.integrate(0.1, &Vector1::new(1.0), 2.1, decay, keep_going).unwrap();
    assert_eq!(out.t, 2.1);
    assert_eq!(out.stats.accepted, 2000);
}

#[test]
fn rhs_count_is_four_per_step_plus_one() {
    for (h, t_end) in [(0.1, 1.0), (0.3, 1.0), (0.25, 10.0)] {
        let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(h));
        let out = d.integrate(0.0, &Vector1::new(1.0), t_end, decay, keep_going).unwrap();
        assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats), "h = {h}");
        assert_eq!(out.stats.rejected, 0);
        assert_eq!(out.stats, d.stats());
    }
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(0.1));
    let out = d.integrate(0.0, &Vector1::new(1.0), 1.0, decay, keep_going).unwrap();
    assert_eq!((out.stats.accepted, out.stats.rhs_evals), (10, 41));
}

#[test]
fn missing_or_bad_step_size_is_invalid_input() {
    let x0 = Vector1::new(1.0);
    for h0 in [None, Some(0.0), Some(-0.1), Some(f64::INFINITY), Some(f64::NAN)] {
        let mut d = Rk4::new(
            U1,
            IntegratorOptions {
                h0,
                ..IntegratorOptions {
                    rtol: 1e-6,
                    atol: 1e-9,
                    max_steps: 1_000_000,
                    ..IntegratorOptions::default()
                }
            },
        );
        let r = d.integrate(0.0, &x0, 1.0, decay, keep_going);
        assert!(matches!(r, Err(IntegrateError::InvalidInput(_))), "h0 = {h0:?}: {r:?}");
    }
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(0.1));
    assert!(matches!(
        d.integrate(1.0, &x0, 0.0, decay, keep_going),
        Err(IntegrateError::InvalidInput(_))
    ));
    assert!(matches!(
        d.integrate(0.0, &Vector1::new(f64::NAN), 1.0, decay, keep_going),
        Err(IntegrateError::InvalidInput(_))
    ));
}

#[test]
fn observer_stop_too_many_steps_and_errors() {
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(0.1));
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
    assert_eq!(out.stats.accepted, 5);
    assert!((out.t - 0.5).abs() < 1e-15 && d.t() == out.t);

    let mut d =
        Rk4::new(U1, IntegratorOptions { max_steps: 5, ..IntegratorOptions::fixed_step(0.1) });
    let r = d.integrate(0.0, &Vector1::new(1.0), 1.0, decay, keep_going);
    assert!(matches!(r, Err(IntegrateError::TooManySteps { steps: 5, .. })), "{r:?}");
    // Exactly max_steps steps are enough.
    let mut d =
        Rk4::new(U1, IntegratorOptions { max_steps: 10, ..IntegratorOptions::fixed_step(0.1) });
    assert!(d.integrate(0.0, &Vector1::new(1.0), 1.0, decay, keep_going).is_ok());

    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(0.1));
    let r = d.integrate(
        0.0,
        &Vector1::new(1.0),
        1.0,
        |t: f64, _y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            if t > 0.5 {
                return Err("boom");
            }
            dy[0] = 1.0;
            Ok(())
        },
        keep_going,
    );
    assert_eq!(r, Err(IntegrateError::Rhs("boom")));

    // y' = y² from 1e200 overflows in the first step.
    let mut d = Rk4::new(U1, IntegratorOptions::fixed_step(1.0));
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

/// Moves every accepted state back onto the oscillator's invariant circle.
struct ToCircle {
    projections: usize,
    worst_invariant: f64,
}

// `&mut`, so that the test can read the counts afterwards.
impl StepObserver<U2, Infallible> for &mut ToCircle {
    fn project(&mut self, _t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        *x /= x.norm();
        self.projections += 1;
        Ok(true)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        self.worst_invariant = self.worst_invariant.max((step.x_new.norm_squared() - 1.0).abs());
        Control::Continue
    }
}

#[test]
fn projection_is_applied_and_f_reevaluated() {
    let mut d = Rk4::new(U2, IntegratorOptions::fixed_step(0.1));
    let mut obs = ToCircle { projections: 0, worst_invariant: 0.0 };
    let out = d.integrate(0.0, &Vector2::new(1.0, 0.0), 10.0, oscillator, &mut obs).unwrap();
    assert_eq!(obs.projections, out.stats.accepted);
    assert!(obs.worst_invariant < 1e-15);
    assert_eq!(out.stats.rhs_evals, expected_rhs(&out.stats) + obs.projections);
    // Without projection RK4 loses energy on the oscillator (|R(ih)| < 1): here it does not.
    let mut free = Rk4::new(U2, IntegratorOptions::fixed_step(0.1));
    free.integrate(0.0, &Vector2::new(1.0, 0.0), 10.0, oscillator, keep_going).unwrap();
    eprintln!(
        "rk4 h = 0.1 over [0, 10]: |x| = {:.12} without projection, {:.16} with",
        free.state().norm(),
        d.state().norm()
    );
    assert!(free.state().norm() < 1.0 - 1e-7);
    assert!((d.state().norm() - 1.0).abs() < 1e-15);
}
