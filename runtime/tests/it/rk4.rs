//! The classical Runge–Kutta method, what is its own: fixed steps on the grid `t0 + k·h` landing on
//! `t_end`, the rhs count, the step size it needs, the projection hook. Order, the Hermite dense
//! output (order 3, exact ends, midpoints along a run), stopping and the failures are checked for
//! every method in `methods`.

use mechgen_runtime::integrate::{
    IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Rk4, Step, StepObserver,
};
use mechgen_runtime::nalgebra::allocator::Allocator;
use mechgen_runtime::nalgebra::{DefaultAllocator, Dim, Vector1, Vector2, U1, U2};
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

/// An observer that never stops (a fn item: closures passed as observers need their parameter
/// typed, `|s: &Step<'_, U1>|`, to be general over the step's lifetime).
fn keep_going<X: Dim>(_: &Step<'_, X>) -> Control
where
    DefaultAllocator: Allocator<X>,
{
    Control::Continue
}

/// 1 evaluation at the start, 4 per step (stages 2–4 and f at the new state, which is the next
/// step's first stage).
fn expected_rhs(stats: &IntegrationStats) -> usize {
    1 + 4 * stats.accepted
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
