//! The checks every integration method gets, as tables over the methods: order of convergence
//! with fixed steps, the dense output (local order, exactness at the ends, midpoints along a
//! run), adaptivity, the observer stopping, the zero-length interval, failures (step size
//! underflow, non-finite states, too many steps, errors of the right-hand side and of the
//! projection) and invalid input. A row gives a method the problem's settings and bounds it had
//! in its own file; what only one method has stays in that method's module.

use mechgen_runtime::integrate::{
    Dop853, Dopri5, IntegrateError, IntegrationStats, Integrator, IntegratorOptions, Outcome,
    Radau5, Rk4, Step, StepObserver,
};
use mechgen_runtime::nalgebra::allocator::Allocator;
use mechgen_runtime::nalgebra::{DefaultAllocator, Dim, OVector, Vector1, Vector2, U1, U2};
use mechgen_runtime::{Control, Method};
use std::convert::Infallible;

use Method::{Dop853 as DOP853, Dopri5 as DOPRI5, Radau5 as RADAU5, Rk4 as RK4};

type R = Result<(), Infallible>;

/// What an integration left: its result and the integrator's `t()`, `state()`, `stats()` after it.
pub struct Run<X: Dim, E>
where
    DefaultAllocator: Allocator<X>,
{
    pub result: Result<Outcome, IntegrateError<E>>,
    pub t: f64,
    pub state: OVector<f64, X>,
    pub stats: IntegrationStats,
}

impl<X: Dim, E: std::fmt::Debug> Run<X, E>
where
    DefaultAllocator: Allocator<X>,
{
    /// The outcome of a run that must succeed.
    pub fn outcome(&self, method: Method) -> Outcome {
        match &self.result {
            Ok(out) => *out,
            Err(e) => panic!("{method}: {e:?}"),
        }
    }
}

/// Integrates with `method` (a fresh integrator with `options`).
pub fn integrate<X: Dim, E, F, O>(
    method: Method,
    options: IntegratorOptions,
    t0: f64,
    x0: &OVector<f64, X>,
    t_end: f64,
    rhs: F,
    observer: O,
) -> Run<X, E>
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    O: StepObserver<X, E>,
{
    fn with<I: Integrator<X>, X: Dim, E, F, O>(
        options: IntegratorOptions,
        t0: f64,
        x0: &OVector<f64, X>,
        t_end: f64,
        rhs: F,
        observer: O,
    ) -> Run<X, E>
    where
        DefaultAllocator: Allocator<X>,
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
        O: StepObserver<X, E>,
    {
        let mut integrator = I::new(x0.shape_generic().0, options);
        let result = integrator.integrate(t0, x0, t_end, rhs, observer);
        Run {
            result,
            t: integrator.t(),
            state: integrator.state().clone(),
            stats: integrator.stats(),
        }
    }
    match method {
        Method::Rk4 => with::<Rk4<X>, X, E, F, O>(options, t0, x0, t_end, rhs, observer),
        Method::Dopri5 => with::<Dopri5<X>, X, E, F, O>(options, t0, x0, t_end, rhs, observer),
        Method::Dop853 => with::<Dop853<X>, X, E, F, O>(options, t0, x0, t_end, rhs, observer),
        Method::Radau5 => with::<Radau5<X>, X, E, F, O>(options, t0, x0, t_end, rhs, observer),
    }
}

/// The settings `IntegratorOptions::default()` had before the defaults were unified in
/// `mechgen_runtime::defaults` (rtol 1e-6, atol 1e-9, 10⁶ steps): the tests that ran with them
/// still do, so that they compute what they did.
pub fn former_defaults() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-6,
        atol: 1e-9,
        max_steps: 1_000_000,
        ..IntegratorOptions::default()
    }
}

pub fn decay(_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>) -> R {
    dy[0] = -y[0];
    Ok(())
}

pub fn oscillator(_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) -> R {
    dy[0] = y[1];
    dy[1] = -y[0];
    Ok(())
}

/// y' = y², y(0) = 1: y = 1/(1 − t) has a pole at t = 1.
pub fn square(_t: f64, y: &Vector1<f64>, dy: &mut Vector1<f64>) -> R {
    dy[0] = y[0] * y[0];
    Ok(())
}

/// The oscillator's solution through (1, 0) at t = 0.
pub fn exact(t: f64) -> Vector2<f64> {
    Vector2::new(t.cos(), -t.sin())
}

/// An observer that never stops (a fn item: closures passed as observers need their parameter
/// typed, `|s: &Step<'_, U1>|`, to be general over the step's lifetime).
pub fn keep_going<X: Dim>(_: &Step<'_, X>) -> Control
where
    DefaultAllocator: Allocator<X>,
{
    Control::Continue
}

/// Numbers in scientific notation, for the figures the tests print.
pub fn sci(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", items.join(", "))
}

pub fn observed_orders(errs: &[f64], hs: &[f64]) -> Vec<f64> {
    errs.windows(2)
        .zip(hs.windows(2))
        .map(|(e, h)| (e[0] / e[1]).log2() / (h[0] / h[1]).log2())
        .collect()
}

pub fn fmt_stats(s: &IntegrationStats) -> String {
    format!(
        "steps {} (rejected {}), rhs {}, jacobians {}, decompositions {}",
        s.accepted, s.rejected, s.rhs_evals, s.jacobians, s.decompositions
    )
}

/// Fixed steps: `y' = −y` on `[0, decay.0]` and the oscillator on `[0, oscillator.0]` with the
/// step sizes given, and the range the observed orders must be in.
struct OrderCase {
    method: Method,
    decay: (f64, &'static [f64]),
    oscillator: (f64, &'static [f64]),
    orders: std::ops::Range<f64>,
}

const ORDER_CASES: [OrderCase; 4] = [
    OrderCase {
        method: RK4,
        decay: (2.0, &[0.2, 0.1, 0.05, 0.025]),
        oscillator: (5.0, &[0.2, 0.1, 0.05, 0.025]),
        orders: 3.8..4.3,
    },
    OrderCase {
        method: DOPRI5,
        decay: (1.0, &[0.2, 0.1, 0.05, 0.025]),
        oscillator: (5.0, &[0.2, 0.1, 0.05, 0.025]),
        orders: 4.7..5.4,
    },
    // Step sizes that divide the intervals exactly, large enough that the global errors
    // (≥ 1e-13) stay well above round-off (≈ 1e-16 per step, a few dozen steps).
    OrderCase {
        method: DOP853,
        decay: (4.0, &[1.0, 0.5, 0.25]),
        oscillator: (8.0, &[2.0, 1.0, 0.5, 0.25]),
        orders: 7.6..8.6,
    },
    OrderCase {
        method: RADAU5,
        decay: (2.0, &[0.4, 0.2, 0.1, 0.05]),
        oscillator: (4.0, &[0.4, 0.2, 0.1, 0.05]),
        orders: 4.6..5.5,
    },
];

#[test]
fn order_with_fixed_steps() {
    for case in &ORDER_CASES {
        let method = case.method;
        let (t1, hs1) = case.decay;
        let (t2, hs2) = case.oscillator;
        let e1: Vec<f64> = hs1
            .iter()
            .map(|&h| {
                let opts = IntegratorOptions::fixed_step(h);
                let run = integrate(method, opts, 0.0, &Vector1::new(1.0), t1, decay, keep_going);
                run.outcome(method);
                assert_eq!(run.t, t1, "{method}: t()");
                (run.state[0] - (-t1).exp()).abs()
            })
            .collect();
        let e2: Vec<f64> = hs2
            .iter()
            .map(|&h| {
                let opts = IntegratorOptions::fixed_step(h);
                let x0 = Vector2::new(1.0, 0.0);
                let run = integrate(method, opts, 0.0, &x0, t2, oscillator, keep_going);
                run.outcome(method);
                (run.state - exact(t2)).norm()
            })
            .collect();
        let p1 = observed_orders(&e1, hs1);
        let p2 = observed_orders(&e2, hs2);
        eprintln!(
            "{method:>7}: y' = -y on [0, {t1}], h = {hs1:?}: errors {}, observed orders {p1:.3?}",
            sci(&e1)
        );
        eprintln!(
            "{method:>7}: oscillator on [0, {t2}], h = {hs2:?}: errors {}, observed orders {p2:.3?}",
            sci(&e2)
        );
        for p in p1.iter().chain(&p2) {
            assert!(case.orders.contains(p), "{method}: observed order {p}");
        }
    }
}

/// One fixed step of each size from the exact state of the oscillator at 0.3: the largest error
/// of the dense output at `θ = k/20` (`k` in `samples`), whose log2 ratios per halving must be in
/// `orders` (local order + 1); with `end`, also the error at the step's end.
struct DenseCase {
    method: Method,
    hs: [f64; 4],
    samples: std::ops::RangeInclusive<usize>,
    orders: std::ops::Range<f64>,
    end: Option<std::ops::Range<f64>>,
}

const DENSE_CASES: [DenseCase; 4] = [
    // The cubic Hermite interpolant of exact end values and slopes errs by
    // x⁗(ξ)/4! · θ²(1 − θ)² h⁴; RK4's end value (error O(h⁵)) and slopes (O(h⁵), times h) do not
    // change that: the local error inside a step is O(h⁴), an interpolant of order 3.
    DenseCase {
        method: RK4,
        hs: [0.2, 0.1, 0.05, 0.025],
        samples: 1..=19,
        orders: 3.8..4.3,
        end: None,
    },
    DenseCase {
        method: DOPRI5,
        hs: [0.4, 0.2, 0.1, 0.05],
        samples: 0..=20,
        orders: 4.6..5.6,
        end: None,
    },
    // A continuous extension of order 7 has local error O(h⁸) inside the step (an error ratio
    // of 2⁸ per halving), against O(h⁹) of the 8th-order solution at its end.
    DenseCase {
        method: DOP853,
        hs: [1.6, 0.8, 0.4, 0.2],
        samples: 1..=19,
        orders: 7.5..8.6,
        end: Some(8.5..9.6),
    },
    // The cubic collocation polynomial: local error O(h⁴) inside the step (stage order 3).
    DenseCase {
        method: RADAU5,
        hs: [0.4, 0.2, 0.1, 0.05],
        samples: 0..=20,
        orders: 3.6..4.6,
        end: None,
    },
];

#[test]
fn dense_output_local_order() {
    for case in &DENSE_CASES {
        let method = case.method;
        let t0 = 0.3;
        let errs: Vec<(f64, f64)> = case
            .hs
            .iter()
            .map(|&h| {
                let (mut inside, mut end): (f64, f64) = (0.0, 0.0);
                let mut y = Vector2::zeros();
                let opts = IntegratorOptions::fixed_step(h);
                let observer = |s: &Step<'_, U2>| {
                    for k in case.samples.clone() {
                        let t = s.t_old + s.h() * k as f64 / 20.0;
                        s.interpolate(t, &mut y);
                        inside = inside.max((y - exact(t)).norm());
                    }
                    end = (s.x_new - exact(s.t_new)).norm();
                    Control::Continue
                };
                integrate(method, opts, t0, &exact(t0), t0 + h, oscillator, observer)
                    .outcome(method);
                (inside, end)
            })
            .collect();
        let inside: Vec<f64> = errs.iter().map(|e| e.0).collect();
        let end: Vec<f64> = errs.iter().map(|e| e.1).collect();
        let p_inside = observed_orders(&inside, &case.hs);
        let p_end = observed_orders(&end, &case.hs);
        eprintln!(
            "{method:>7}: dense output, one step of h = {:?}: local errors inside {}, log2 ratios {p_inside:.3?}; at the end {}, {p_end:.3?}",
            case.hs,
            sci(&inside),
            sci(&end)
        );
        for p in &p_inside {
            assert!(case.orders.contains(p), "{method}: local order of the dense output {p}");
        }
        if let Some(range) = &case.end {
            for p in &p_end {
                assert!(range.contains(p), "{method}: local order at the end {p}");
            }
        }
    }
}

/// The dense output along a run on the oscillator from (1, 0): bit for bit the states at both
/// ends of every step; inside (θ = k/10), off the solution by less than `bound`; `steps`
/// accepted steps.
struct EndsCase {
    method: Method,
    options: IntegratorOptions,
    t_end: f64,
    bound: Option<f64>,
    steps: Option<usize>,
}

fn ends_cases() -> [EndsCase; 4] {
    [
        // 42 steps of 0.07, then 0.06.
        EndsCase {
            method: RK4,
            options: IntegratorOptions::fixed_step(0.07),
            t_end: 3.0,
            bound: None,
            steps: Some(43),
        },
        EndsCase {
            method: DOPRI5,
            options: IntegratorOptions::with_tolerances(1e-10, 1e-10),
            t_end: 20.0,
            bound: Some(1e-8),
            steps: None,
        },
        EndsCase {
            method: DOP853,
            options: IntegratorOptions::with_tolerances(1e-10, 1e-10),
            t_end: 20.0,
            bound: Some(1e-8),
            steps: None,
        },
        EndsCase {
            method: RADAU5,
            options: IntegratorOptions::with_tolerances(1e-8, 1e-8),
            t_end: 10.0,
            bound: Some(1e-6),
            steps: None,
        },
    ]
}

#[test]
fn dense_output_is_exact_at_both_ends() {
    for case in ends_cases() {
        let method = case.method;
        let mut worst: f64 = 0.0;
        let mut y = Vector2::zeros();
        let mut previous = Vector2::new(1.0, 0.0);
        let mut steps = 0;
        let observer = |s: &Step<'_, U2>| {
            s.interpolate(s.t_old, &mut y);
            assert_eq!(y, previous, "{method}: dense output at t_old = {}", s.t_old);
            s.interpolate(s.t_new, &mut y);
            assert_eq!(y, *s.x_new, "{method}: dense output at t_new = {}", s.t_new);
            for k in 1..10 {
                let t = s.t_old + s.h() * k as f64 / 10.0;
                s.interpolate(t, &mut y);
                worst = worst.max((y - exact(t)).norm());
            }
            previous = *s.x_new;
            steps += 1;
            Control::Continue
        };
        let x0 = Vector2::new(1.0, 0.0);
        let out = integrate(method, case.options, 0.0, &x0, case.t_end, oscillator, observer)
            .outcome(method);
        eprintln!("{method:>7}: dense output along a run: worst error inside {worst:.3e} over {steps} steps");
        assert_eq!(steps, out.stats.accepted, "{method}");
        if let Some(bound) = case.bound {
            assert!(worst < bound, "{method}: dense output error {worst:e}");
        }
        if let Some(n) = case.steps {
            assert_eq!(steps, n, "{method}");
        }
    }
}

#[test]
fn dense_output_at_midpoints_of_a_fixed_step_run() {
    // Globally, the midpoint values carry the solution's error O(h^p) plus the interpolation's
    // local error (O(h⁸) for DOP853, O(h⁴) for RK4's Hermite interpolant): observed order p.
    let cases: [(Method, f64, [f64; 4], std::ops::Range<f64>); 2] = [
        (RK4, 5.0, [0.2, 0.1, 0.05, 0.025], 3.8..4.3),
        (DOP853, 8.0, [1.0, 0.5, 0.25, 0.125], 7.4..8.6),
    ];
    for (method, t_end, hs, orders) in cases {
        let errs: Vec<f64> = hs
            .iter()
            .map(|&h| {
                let mut worst: f64 = 0.0;
                let mut y = Vector2::zeros();
                let observer = |s: &Step<'_, U2>| {
                    let t = s.t_old + 0.5 * s.h();
                    s.interpolate(t, &mut y);
                    worst = worst.max((y - exact(t)).norm());
                    Control::Continue
                };
                let opts = IntegratorOptions::fixed_step(h);
                let x0 = Vector2::new(1.0, 0.0);
                integrate(method, opts, 0.0, &x0, t_end, oscillator, observer).outcome(method);
                worst
            })
            .collect();
        let p = observed_orders(&errs, &hs);
        eprintln!(
            "{method:>7}: dense output at midpoints over [0, {t_end}], h = {hs:?}: errors {}, observed orders {p:.3?}",
            sci(&errs)
        );
        for p in p {
            assert!(orders.contains(&p), "{method}: observed order at midpoints {p}");
        }
    }
}

/// rhs evaluations without projections, where the method's count is exact.
fn expected_rhs(method: Method, stats: &IntegrationStats, hinit: bool) -> Option<usize> {
    let attempted = stats.accepted + stats.rejected;
    match method {
        // 1 evaluation at the start, 4 per step (stages 2–4 and f at the new state).
        RK4 => Some(1 + 4 * stats.accepted),
        // 1 initial + 1 for the initial-step heuristic + 6 per attempted step (FSAL).
        DOPRI5 => Some(1 + usize::from(hinit) + 6 * attempted),
        // 11 per attempted step, 4 per accepted one (FSAL stage 13 and dense stages 14–16).
        DOP853 => Some(1 + usize::from(hinit) + 11 * attempted + 4 * stats.accepted),
        RADAU5 => None,
    }
}

#[test]
fn adaptive_error_follows_tolerance() {
    // Oscillator on [0, 10]: the error below `factor`·tol, and falling by at least `ratio.0` (at
    // most `ratio.1`) per 100× tolerance. For DOP853 the error per step ∝ h⁹ controlled by tol
    // gives a global error falling by ~100^(8/9) ≈ 60; for DOPRI5 ≈ tol^(5/6)…tol.
    struct Case {
        method: Method,
        tols: [f64; 4],
        factor: f64,
        ratio: (f64, Option<f64>),
    }
    let cases = [
        Case {
            method: DOPRI5,
            tols: [1e-6, 1e-8, 1e-10, 1e-12],
            factor: 100.0,
            ratio: (10.0, Some(1000.0)),
        },
        Case {
            method: DOP853,
            tols: [1e-5, 1e-7, 1e-9, 1e-11],
            factor: 10.0,
            ratio: (10.0, Some(1000.0)),
        },
        Case {
            method: RADAU5,
            tols: [1e-4, 1e-6, 1e-8, 1e-10],
            factor: 100.0,
            ratio: (10.0, None),
        },
    ];
    for Case { method, tols, factor, ratio: (lo, hi) } in cases {
        let mut errs = Vec::new();
        for tol in tols {
            let opts = IntegratorOptions::with_tolerances(tol, tol);
            let x0 = Vector2::new(1.0, 0.0);
            let run = integrate(method, opts, 0.0, &x0, 10.0, oscillator, keep_going);
            let out = run.outcome(method);
            let err = (run.state - exact(10.0)).norm();
            eprintln!("{method:>7}: tol {tol:e}: error {err:.3e}, {}", fmt_stats(&out.stats));
            if let Some(n) = expected_rhs(method, &out.stats, true) {
                assert_eq!(out.stats.rhs_evals, n, "{method}: rhs count");
            }
            assert_eq!(out.stats, run.stats, "{method}");
            assert_eq!(out.t, 10.0, "{method}");
            assert!(err < factor * tol, "{method}: error {err:e} at tol {tol:e}");
            errs.push(err);
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(ratio > lo, "{method}: error ratio per 100× tolerance: {ratio}");
            if let Some(hi) = hi {
                assert!(ratio < hi, "{method}: error ratio per 100× tolerance: {ratio}");
            }
        }
    }
}

#[test]
fn decay_along_an_adaptive_run() {
    // y' = −y at rtol 1e-12, atol 1e-14: the relative error along the path.
    for (method, bound) in [(DOPRI5, 1e-10), (DOP853, 1e-11)] {
        let mut worst: f64 = 0.0;
        let observer = |s: &Step<'_, U1>| {
            worst = worst.max((s.x_new[0] - (-s.t_new).exp()).abs() / (-s.t_new).exp());
            Control::Continue
        };
        let opts = IntegratorOptions::with_tolerances(1e-12, 1e-14);
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 5.0, decay, observer);
        let out = run.outcome(method);
        eprintln!(
            "{method:>7}: y' = -y, rtol 1e-12: worst relative error along the path {worst:.3e} in {} steps",
            out.stats.accepted
        );
        assert!(worst < bound, "{method}: {worst:e}");
        assert_eq!(run.t, 5.0, "{method}");
    }
}

#[test]
fn observer_can_stop() {
    // Fixed steps of 0.1; the observer stops at the step ending at 0.5 (within `tol`).
    for (method, tol) in [(RK4, 1e-15), (DOPRI5, 1e-12), (DOP853, 1e-12), (RADAU5, 1e-12)] {
        let observer = |s: &Step<'_, U1>| {
            if s.t_new >= 0.5 - 1e-12 {
                Control::Stop
            } else {
                Control::Continue
            }
        };
        let opts = IntegratorOptions::fixed_step(0.1);
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 10.0, decay, observer);
        let out = run.outcome(method);
        assert!(out.stopped, "{method}");
        assert!((out.t - 0.5).abs() < tol, "{method}: {}", out.t);
        assert_eq!(run.t, out.t, "{method}");
        assert_eq!(out.stats.accepted, 5, "{method}");
    }
}

#[test]
fn zero_length_interval() {
    // Nothing to do: no evaluation, the state as given.
    for method in Method::ALL {
        let opts =
            if method.adaptive() { former_defaults() } else { IntegratorOptions::fixed_step(0.1) };
        let run = integrate(method, opts, 2.0, &Vector1::new(3.0), 2.0, decay, keep_going);
        let out = run.outcome(method);
        assert_eq!(
            (out.t, out.stopped, out.stats),
            (2.0, false, IntegrationStats::default()),
            "{method}"
        );
        assert_eq!(run.state[0], 3.0, "{method}");
        assert_eq!(run.t, 2.0, "{method}");
    }
}

#[test]
fn blow_up_is_a_step_size_underflow() {
    // y' = y² from 1 at tolerance 1e-8: the step size underflows near the pole at t = 1.
    for (method, within) in [(DOPRI5, 1e-6), (DOP853, 1e-6), (RADAU5, 1e-3)] {
        let opts = IntegratorOptions::with_tolerances(1e-8, 1e-8);
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 2.0, square, keep_going);
        eprintln!(
            "{method:>7}: y' = y²: {:?}, stopped at t = {}, y = {:e}, {}",
            run.result,
            run.t,
            run.state[0],
            fmt_stats(&run.stats)
        );
        match run.result {
            Err(IntegrateError::StepSizeUnderflow { t, .. }) => {
                assert!((t - 1.0).abs() < within, "{method}: t = {t}")
            }
            other => panic!("{method}: expected StepSizeUnderflow, got {other:?}"),
        }
    }
}

#[test]
fn fixed_step_blow_up_is_non_finite() {
    // y' = y² from y = 1e200 with h = 1: the stages overflow in the first step.
    for method in [RK4, DOPRI5, DOP853] {
        let opts = IntegratorOptions::fixed_step(1.0);
        let run = integrate(method, opts, 0.0, &Vector1::new(1e200), 2.0, square, keep_going);
        assert!(
            matches!(run.result, Err(IntegrateError::NonFinite { .. })),
            "{method}: {:?}",
            run.result
        );
    }
}

#[test]
fn too_many_steps() {
    // `max_steps` attempted steps, then TooManySteps with that count; the integrator is left at
    // the last accepted step (within the interval; with `accuracy`, on the solution).
    let cases: [(Method, IntegratorOptions, usize, f64, Option<f64>); 4] = [
        (RK4, IntegratorOptions::fixed_step(0.1), 5, 1.0, None),
        (DOPRI5, IntegratorOptions::with_tolerances(1e-12, 1e-12), 10, 100.0, None),
        (DOP853, IntegratorOptions::with_tolerances(1e-12, 1e-12), 10, 1000.0, Some(1e-10)),
        (RADAU5, IntegratorOptions::with_tolerances(1e-10, 1e-10), 10, 100.0, None),
    ];
    for (method, opts, max_steps, t_end, accuracy) in cases {
        let opts = IntegratorOptions { max_steps, ..opts };
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), t_end, decay, keep_going);
        assert!(
            matches!(run.result, Err(IntegrateError::TooManySteps { steps, .. }) if steps == max_steps),
            "{method}: {:?}",
            run.result
        );
        assert!(run.t > 0.0 && run.t < t_end, "{method}: t = {}", run.t);
        if let Some(accuracy) = accuracy {
            assert!((run.state[0] - (-run.t).exp()).abs() < accuracy, "{method}");
        }
    }
    // Exactly max_steps steps are enough.
    let opts = IntegratorOptions { max_steps: 10, ..IntegratorOptions::fixed_step(0.1) };
    for method in Method::ALL {
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 1.0, decay, keep_going);
        assert!(run.result.is_ok(), "{method}: {:?}", run.result);
    }
}

#[test]
fn rhs_errors_propagate() {
    // Failing in a stage of a step (t > 0.5): the error as given, the integrator left at or
    // before 0.5; failing at the start.
    for method in Method::ALL {
        let opts =
            if method.adaptive() { former_defaults() } else { IntegratorOptions::fixed_step(0.1) };
        let rhs = |t: f64, _y: &Vector1<f64>, dy: &mut Vector1<f64>| {
            if t > 0.5 {
                return Err("boom");
            }
            dy[0] = 1.0;
            Ok(())
        };
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 1.0, rhs, keep_going);
        assert_eq!(run.result, Err(IntegrateError::Rhs("boom")), "{method}");
        assert!(run.t <= 0.5, "{method}: t = {}", run.t);
        // Failing at once (every t).
        let fails = |_t: f64, _y: &Vector1<f64>, _dy: &mut Vector1<f64>| Err("at once");
        let run = integrate(method, opts, 0.0, &Vector1::new(1.0), 1.0, fails, keep_going);
        assert_eq!(run.result, Err(IntegrateError::Rhs("at once")), "{method}");
    }
}

#[test]
fn projection_errors_propagate() {
    // The observer's projection fails (after `t_fail`): its error ends the integration, after the
    // steps before (`t_left`).
    struct Fails(f64);
    impl StepObserver<U2, &'static str> for Fails {
        fn project(&mut self, t: f64, _x: &mut Vector2<f64>) -> Result<bool, &'static str> {
            if t > self.0 {
                Err("projection failed")
            } else {
                Ok(false)
            }
        }
        fn accepted(&mut self, _step: &Step<'_, U2>) -> Control {
            Control::Continue
        }
    }
    let rhs = |_t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>| -> Result<(), &'static str> {
        dy[0] = y[1];
        dy[1] = -y[0];
        Ok(())
    };
    let x0 = Vector2::new(1.0, 0.0);
    for method in Method::ALL {
        // Fixed steps of 0.5 on [0, 3], failing after t = 1: two steps pass.
        let opts = IntegratorOptions::fixed_step(0.5);
        let run = integrate(method, opts, 0.0, &x0, 3.0, rhs, Fails(1.0));
        assert_eq!(run.result, Err(IntegrateError::Rhs("projection failed")), "{method}");
        assert_eq!(run.t, 1.5, "{method}");
        if method.adaptive() {
            // Failing at once, adaptive.
            let run = integrate(method, former_defaults(), 0.0, &x0, 1.0, rhs, Fails(-1.0));
            assert_eq!(run.result, Err(IntegrateError::Rhs("projection failed")), "{method}");
        }
    }
}

#[test]
fn fixed_steps_land_on_t_end() {
    // [0, 1] in steps of 0.3: 0.3, 0.6, 0.9, then 0.1 (shortened); [0, 1.05] in steps of 0.1:
    // 10 steps and one of 0.05. No rejection, and t_end exactly.
    for method in Method::ALL {
        for (h, t_end, steps) in [(0.3, 1.0, 4), (0.1, 1.05, 11)] {
            let mut ends = Vec::new();
            let observer = |s: &Step<'_, U1>| {
                ends.push(s.t_new);
                Control::Continue
            };
            let opts = IntegratorOptions::fixed_step(h);
            let run = integrate(method, opts, 0.0, &Vector1::new(1.0), t_end, decay, observer);
            let out = run.outcome(method);
            assert_eq!(ends.len(), steps, "{method}: h = {h}");
            assert_eq!(*ends.last().unwrap(), t_end, "{method}");
            assert_eq!((out.t, run.t, out.stopped), (t_end, t_end, false), "{method}");
            assert_eq!(out.stats.rejected, 0, "{method}");
            assert_eq!(out.stats.accepted, steps, "{method}");
            if let Some(n) = expected_rhs(method, &out.stats, false) {
                assert_eq!(out.stats.rhs_evals, n, "{method}: rhs count");
            }
        }
    }
}

#[test]
fn invalid_input() {
    // What every method refuses: a backward or non-finite interval, a non-finite state.
    let x0 = Vector1::new(1.0);
    let invalid =
        |method: Method, opts: IntegratorOptions, t0: f64, x0: &Vector1<f64>, t_end: f64| {
            let run = integrate(method, opts, t0, x0, t_end, decay, keep_going);
            matches!(run.result, Err(IntegrateError::InvalidInput(_)))
        };
    for method in Method::ALL {
        let ok =
            if method.adaptive() { former_defaults() } else { IntegratorOptions::fixed_step(0.1) };
        assert!(invalid(method, ok, 1.0, &x0, 0.0), "{method}: backward interval");
        assert!(invalid(method, ok, 0.0, &x0, f64::INFINITY), "{method}: infinite t_end");
        assert!(invalid(method, ok, f64::NAN, &x0, 1.0), "{method}: NaN t0");
        assert!(invalid(method, ok, 0.0, &Vector1::new(f64::NAN), 1.0), "{method}: NaN x0");
        assert!(
            invalid(method, IntegratorOptions { h0: Some(-0.1), ..ok }, 0.0, &x0, 1.0),
            "{method}: negative h0"
        );
        // Fixed steps without h0 (the explicit methods would take HINIT's first step, which the
        // tolerances scale, and there are none).
        let no_h0 = IntegratorOptions { rtol: 0.0, atol: 0.0, h0: None, adaptive: false, ..ok };
        assert!(
            invalid(method, no_h0, 0.0, &x0, 1.0),
            "{method}: fixed steps, no h0, no tolerances"
        );
        // Fixed steps of a given size ignore the tolerances.
        let fixed =
            IntegratorOptions { rtol: 0.0, atol: 0.0, ..IntegratorOptions::fixed_step(0.1) };
        let run = integrate(method, fixed, 0.0, &x0, 1.0, decay, keep_going);
        assert!(run.result.is_ok(), "{method}: fixed steps without tolerances: {:?}", run.result);
        if !method.adaptive() {
            continue;
        }
        // What the adaptive methods refuse too: bad tolerances, a bad first step, step size
        // control settings that would make `f64::clamp` panic, or make no sense.
        let with = |o: IntegratorOptions| invalid(method, o, 0.0, &x0, 1.0);
        assert!(with(IntegratorOptions::with_tolerances(0.0, 0.0)), "{method}: zero tolerances");
        assert!(with(IntegratorOptions::with_tolerances(-1e-6, 1e-6)), "{method}: negative rtol");
        assert!(with(IntegratorOptions { h0: Some(0.0), ..ok }), "{method}: zero h0");
        assert!(
            with(IntegratorOptions { fac_min: 0.5, fac_max: 0.4, ..ok }),
            "{method}: inverted bounds"
        );
        assert!(with(IntegratorOptions { fac_max: f64::NAN, ..ok }), "{method}: NaN fac_max");
        assert!(with(IntegratorOptions { fac_min: f64::NAN, ..ok }), "{method}: NaN fac_min");
        assert!(with(IntegratorOptions { fac_min: 2.0, ..ok }), "{method}: fac_min > 1");
        assert!(with(IntegratorOptions { fac_max: 0.5, ..ok }), "{method}: fac_max < 1");
        assert!(with(IntegratorOptions { safety: 0.0, ..ok }), "{method}: zero safety");
        assert!(with(IntegratorOptions { safety: -1.0, ..ok }), "{method}: negative safety");
    }
}
