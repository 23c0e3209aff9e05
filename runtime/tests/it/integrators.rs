//! The same checks for every method through the [`Integrator`] interface: accuracy (pendulum
//! energy, oscillator solution), landing on `t_end`, stopping, and the `project` hook.

use mechgen_runtime::integrate::{
    Dop853, Dopri5, Integrator, IntegratorOptions, Outcome, Radau5, Rk4, Step, StepObserver,
};
use mechgen_runtime::nalgebra::{Vector2, U2};
use mechgen_runtime::{Control, Method};
use std::convert::Infallible;

type R = Result<(), Infallible>;

/// The pendulum θ'' = −sin θ as (θ, ω); energy ω²/2 − cos θ.
fn pendulum(_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> R {
    dy[0] = y[1];
    dy[1] = -y[0].sin();
    Ok(())
}

fn energy(y: &Vector2<f64>) -> f64 {
    0.5 * y[1] * y[1] - y[0].cos()
}

fn oscillator(_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> R {
    dy[0] = y[1];
    dy[1] = -y[0];
    Ok(())
}

/// Tolerance 1e-10 for the adaptive methods, steps of 1e-3 for RK4.
fn options(method: Method) -> IntegratorOptions {
    if method.adaptive() {
        IntegratorOptions::with_tolerances(1e-10, 1e-10)
    } else {
        IntegratorOptions::fixed_step(1e-3)
    }
}

/// Counts the hook's calls; optionally reports a "move" without moving (so the trajectory must
/// stay the same while f is evaluated once more per step).
struct Counting {
    claim_moved: bool,
    projections: usize,
    accepted: usize,
    /// Whether every `project` came right before the `accepted` of the same step.
    in_order: bool,
    pending_t: Option<f64>,
}

impl Counting {
    fn new(claim_moved: bool) -> Self {
        Self { claim_moved, projections: 0, accepted: 0, in_order: true, pending_t: None }
    }
}

// `&mut`, so that the test can read the counts afterwards.
impl StepObserver<U2, Infallible> for &mut Counting {
    fn project(&mut self, t: f64, _x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        self.in_order &= self.pending_t.is_none();
        self.pending_t = Some(t);
        self.projections += 1;
        Ok(self.claim_moved)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        self.in_order &= self.pending_t == Some(step.t_new);
        self.pending_t = None;
        self.accepted += 1;
        Control::Continue
    }
}

/// Moves every accepted state onto the oscillator's invariant circle x² + v² = 1.
struct ToCircle {
    projections: usize,
    worst_seen: f64,
}

impl StepObserver<U2, Infallible> for &mut ToCircle {
    fn project(&mut self, _t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        *x /= x.norm();
        self.projections += 1;
        Ok(true)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        self.worst_seen = self.worst_seen.max((step.x_new.norm() - 1.0).abs());
        Control::Continue
    }
}

/// Puts every accepted state onto the oscillator's solution through (1, 0) at t = 0, and records
/// how far each step after the first (which starts from the projected state) ended from it.
struct ToExact {
    worst_after_first: f64,
}

impl StepObserver<U2, Infallible> for &mut ToExact {
    fn project(&mut self, t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
        *x = Vector2::new(t.cos(), -t.sin());
        Ok(true)
    }
    fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
        if step.t_old > 0.0 {
            let mut end = Vector2::zeros();
            step.interpolate(step.t_new, &mut end);
            self.worst_after_first = self
                .worst_after_first
                .max((end - Vector2::new(step.t_new.cos(), -step.t_new.sin())).norm());
        }
        Control::Continue
    }
}

/// Evaluations of f a projection adds per accepted step. The explicit methods evaluate
/// f(t_new, x_new) before the observer (FSAL, and the dense output needs it) and once more at the
/// moved state; Radau5 evaluates f(t_new, x_new) only after the observer, at the moved state, so a
/// projection costs it nothing extra (see `src/integrate/radau5.rs`).
fn projection_cost(method: Method) -> usize {
    match method {
        Method::Rk4 | Method::Dopri5 | Method::Dop853 => 1,
        Method::Radau5 => 0,
    }
}

fn check_outcome<I: Integrator<U2>>(method: Method, integrator: &I, out: &Outcome, t_end: f64) {
    assert_eq!(out.t, t_end, "{method}: Outcome.t");
    assert_eq!(integrator.t(), t_end, "{method}: t()");
    assert!(!out.stopped, "{method}");
    assert_eq!(out.stats, integrator.stats(), "{method}: stats");
    assert!(
        out.stats.accepted > 0 && out.stats.rhs_evals > out.stats.accepted,
        "{method}: {:?}",
        out.stats
    );
}

/// All checks for one method.
fn check<I: Integrator<U2>>(method: Method) {
    let opts = options(method);

    // Accuracy: the pendulum's energy along the run, the oscillator's solution at the end.
    let x0 = Vector2::new(1.0, 0.0);
    let e0 = energy(&x0);
    let mut integ = I::new(U2, opts);
    let mut worst_energy: f64 = 0.0;
    // The dense output at both ends against the states (the trait promises them up to round-off;
    // the per-method tests check bitwise equality where the method guarantees it).
    let (mut previous, mut worst_ends, mut y) = (x0, 0.0f64, Vector2::zeros());
    let t_end = 20.0;
    let out = integ
        .integrate(0.0, &x0, t_end, pendulum, |s: &Step<'_, U2>| {
            worst_energy = worst_energy.max((energy(s.x_new) - e0).abs());
            s.interpolate(s.t_old, &mut y);
            worst_ends = worst_ends.max((y - previous).amax());
            s.interpolate(s.t_new, &mut y);
            worst_ends = worst_ends.max((y - s.x_new).amax());
            previous = *s.x_new;
            Control::Continue
        })
        .unwrap();
    assert!(
        worst_ends <= 16.0 * f64::EPSILON,
        "{method}: dense output off the states at the ends by {worst_ends:e}"
    );
    check_outcome(method, &integ, &out, t_end);
    let mut integ = I::new(U2, opts);
    let out_osc =
        integ.integrate(0.0, &x0, t_end, oscillator, |_: &Step<'_, U2>| Control::Continue).unwrap();
    check_outcome(method, &integ, &out_osc, t_end);
    let osc_err = (integ.state() - Vector2::new(t_end.cos(), -t_end.sin())).norm();
    eprintln!(
        "{method:>7}: pendulum over [0, {t_end}]: energy error {worst_energy:.2e}, dense output at the ends off by {worst_ends:.1e} ({} steps, {} rejected, {} rhs, {} jacobians, {} LU); \
         oscillator error at {t_end}: {osc_err:.2e}",
        out.stats.accepted, out.stats.rejected, out.stats.rhs_evals, out.stats.jacobians, out.stats.decompositions
    );
    assert!(worst_energy < 1e-8, "{method}: energy error {worst_energy:e}");
    assert!(osc_err < 1e-8, "{method}: oscillator error {osc_err:e}");

    // Landing on t_end exactly also from an awkward start and length.
    let (t0, t1) = (0.1, 0.1 + 7.0 / 3.0);
    let mut integ = I::new(U2, opts);
    let out =
        integ.integrate(t0, &x0, t1, oscillator, |_: &Step<'_, U2>| Control::Continue).unwrap();
    check_outcome(method, &integ, &out, t1);

    // The observer stops: at the end of the first step reaching t = 2.
    let mut integ = I::new(U2, opts);
    let mut calls = 0;
    let mut stop_at = f64::NAN;
    let out = integ
        .integrate(0.0, &x0, t_end, pendulum, |s: &Step<'_, U2>| {
            calls += 1;
            if s.t_new >= 2.0 {
                stop_at = s.t_new;
                Control::Stop
            } else {
                Control::Continue
            }
        })
        .unwrap();
    assert!(out.stopped, "{method}: did not stop");
    assert_eq!(out.t, stop_at, "{method}: Outcome.t after a stop");
    assert_eq!(integ.t(), stop_at, "{method}: t() after a stop");
    assert!(stop_at < t_end);
    assert_eq!(out.stats.accepted, calls, "{method}: one observer call per accepted step");

    // The project hook: once per accepted step, right before `accepted`.
    let reference = {
        let mut integ = I::new(U2, opts);
        let out =
            integ.integrate(0.0, &x0, 5.0, pendulum, |_: &Step<'_, U2>| Control::Continue).unwrap();
        (out.stats, *integ.state())
    };
    for claim_moved in [false, true] {
        let mut integ = I::new(U2, opts);
        let mut obs = Counting::new(claim_moved);
        let out = integ.integrate(0.0, &x0, 5.0, pendulum, &mut obs).unwrap();
        assert_eq!(obs.projections, out.stats.accepted, "{method}: project calls");
        assert_eq!(obs.accepted, out.stats.accepted, "{method}: accepted calls");
        assert!(obs.in_order, "{method}: project not right before accepted");
        // The state was not moved: the same steps and the same result.
        assert_eq!(out.stats.accepted, reference.0.accepted, "{method}");
        assert_eq!(*integ.state(), reference.1, "{method}: an unmoved state changed the result");
        let extra = out.stats.rhs_evals - reference.0.rhs_evals;
        let expected = if claim_moved { projection_cost(method) * out.stats.accepted } else { 0 };
        assert_eq!(
            extra, expected,
            "{method}: extra evaluations after projections (moved: {claim_moved})"
        );
    }
    // After a real move the next step starts from the moved state: start 10% off the
    // oscillator's solution through (1, 0) and put every accepted state onto it; then each later
    // step's own end (the dense output at t_new, before the move) is off by one local error only.
    let mut integ = I::new(U2, opts);
    let mut obs = ToExact { worst_after_first: 0.0 };
    integ.integrate(0.0, &Vector2::new(1.1, 0.0), 5.0, oscillator, &mut obs).unwrap();
    eprintln!("{method:>7}: projected onto the exact solution: largest one-step error after the first step {:.2e}", obs.worst_after_first);
    assert!(
        obs.worst_after_first < 1e-8,
        "{method}: a step after a projection is off by {:e}",
        obs.worst_after_first
    );
    // A real move onto the oscillator's invariant circle.
    let mut integ = I::new(U2, opts);
    let mut obs = ToCircle { projections: 0, worst_seen: 0.0 };
    let out = integ.integrate(0.0, &x0, t_end, oscillator, &mut obs).unwrap();
    assert_eq!(obs.projections, out.stats.accepted, "{method}");
    assert!(obs.worst_seen < 1e-15, "{method}: the observer did not see the projected state");
    assert!((integ.state().norm() - 1.0).abs() < 1e-15, "{method}");
    let phase_err = (integ.state() - Vector2::new(t_end.cos(), -t_end.sin())).norm();
    assert!(phase_err < 1e-8, "{method}: projected run error {phase_err:e}");
}

#[test]
fn rk4() {
    check::<Rk4<U2>>(Method::Rk4);
}

#[test]
fn dopri5() {
    check::<Dopri5<U2>>(Method::Dopri5);
}

#[test]
fn dop853() {
    check::<Dop853<U2>>(Method::Dop853);
}

#[test]
fn radau5() {
    check::<Radau5<U2>>(Method::Radau5);
}

/// `Integrator::RHS_AT_ACCEPTED_STATE`: whether the last right-hand side evaluated before the
/// observer sees an accepted state is `f(t_new, x_new)` (the runtime's checks at accepted states
/// rely on it, or evaluate again). Every step of a pendulum run, for every method.
fn last_rhs_is_at_the_accepted_state<I: Integrator<U2>>(method: Method) -> bool {
    use std::cell::Cell;
    let last = Cell::new((f64::NAN, Vector2::new(f64::NAN, f64::NAN)));
    struct Watch<'c> {
        last: &'c Cell<(f64, Vector2<f64>)>,
        at_project: bool,
        at_accepted: bool,
    }
    impl StepObserver<U2, Infallible> for &mut Watch<'_> {
        fn project(&mut self, t: f64, x: &mut Vector2<f64>) -> Result<bool, Infallible> {
            let (tl, xl) = self.last.get();
            self.at_project &= tl == t && xl == *x;
            Ok(false)
        }
        fn accepted(&mut self, step: &Step<'_, U2>) -> Control {
            let (tl, xl) = self.last.get();
            self.at_accepted &= tl == step.t_new && xl == *step.x_new;
            Control::Continue
        }
    }
    let mut watch = Watch { last: &last, at_project: true, at_accepted: true };
    let mut integrator = I::new(U2, options(method));
    integrator
        .integrate(
            0.0,
            &Vector2::new(1.0, 0.0),
            2.0,
            |t, y: &Vector2<f64>, dy: &mut Vector2<f64>| {
                last.set((t, *y));
                pendulum(t, y, dy)
            },
            &mut watch,
        )
        .unwrap();
    assert_eq!(
        watch.at_project, watch.at_accepted,
        "{method:?}: without a projection both see the same evaluation"
    );
    watch.at_accepted
}

#[test]
fn rhs_at_accepted_state_is_what_each_method_declares() {
    assert_eq!(
        last_rhs_is_at_the_accepted_state::<Rk4<U2>>(Method::Rk4),
        Rk4::<U2>::RHS_AT_ACCEPTED_STATE
    );
    assert_eq!(
        last_rhs_is_at_the_accepted_state::<Dopri5<U2>>(Method::Dopri5),
        Dopri5::<U2>::RHS_AT_ACCEPTED_STATE
    );
    assert_eq!(
        last_rhs_is_at_the_accepted_state::<Dop853<U2>>(Method::Dop853),
        Dop853::<U2>::RHS_AT_ACCEPTED_STATE
    );
    assert_eq!(
        last_rhs_is_at_the_accepted_state::<Radau5<U2>>(Method::Radau5),
        Radau5::<U2>::RHS_AT_ACCEPTED_STATE
    );
}
