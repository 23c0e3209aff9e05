//! Dormand–Prince 8(5,3), what is its own: `dop853.f`'s step size control, an error in a stage of
//! the dense output, the projection hook and the rhs count with it. Order, dense output,
//! adaptivity, the other failures and invalid input are checked for every method in `methods`.
//! (The tableau itself — row sums, the 200 order conditions up to order 8, the embedded formulas,
//! the dense output's conditions — is checked by the unit tests in `src/integrate/dop853.rs`.)

use mechgen_runtime::integrate::dop853::hairer_step_control;
use mechgen_runtime::integrate::{
    Dop853, IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Step, StepObserver,
};
use mechgen_runtime::nalgebra::allocator::Allocator;
use mechgen_runtime::nalgebra::{DefaultAllocator, Dim, Vector1, Vector2, U1, U2};
use mechgen_runtime::Control;
use std::convert::Infallible;

type R = Result<(), Infallible>;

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

/// An observer that never stops (a fn item: closures passed as observers need their parameter
/// typed, `|s: &Step<'_, U1>|`, to be general over the step's lifetime).
fn keep_going<X: Dim>(_: &Step<'_, X>) -> Control
where
    DefaultAllocator: Allocator<X>,
{
    Control::Continue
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
fn dense_output_stage_errors_propagate() {
    // (Errors in the stages of a step and at the start: `methods::rhs_errors_propagate`.)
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
