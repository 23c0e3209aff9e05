//! Time integration: the methods, and what they share.
//!
//! - [`rk4`]: the classical Runge–Kutta method of order 4, fixed step, cubic Hermite dense output;
//! - [`runge_kutta`]: the driver of the explicit adaptive methods, one step loop (FSAL, error
//!   control, dense output, the observer) for every [`tableau::Tableau`]; the methods are data:
//!   - [`dopri5`]: Dormand–Prince 5(4), adaptive, FSAL, 4th-order dense output (Hairer, Nørsett &
//!     Wanner, *Solving ODEs I*, code `dopri5.f`);
//!   - [`dop853`]: Dormand–Prince 8(5,3), adaptive, 7th-order dense output (`dop853.f`);
//! - [`radau5`]: Radau IIA of order 5, implicit and L-stable, for stiff systems, with a Jacobian
//!   by finite differences and the collocation polynomial as dense output (*Solving ODEs II*,
//!   `radau5.f`).
//!
//! Every method implements [`Integrator`]: `integrate(t0, x0, t_end, rhs, observer)`, calling the
//! [`StepObserver`] after every accepted step with a [`Step`] (the new state and the step's dense
//! output). The observer may first move the accepted state ([`StepObserver::project`], e.g. onto
//! the constraint manifold); the method then evaluates `f` there again before going on.
//!
//! The adaptive methods share Hairer's step size controller, the count of attempted steps and the
//! step size underflow check (private module `step_control`), and the calls of the observer
//! (`project_state`, `report`).

pub mod dop853;
pub mod dopri5;
pub mod radau5;
pub mod rk4;
pub mod runge_kutta;
mod step_control;
pub mod tableau;

pub use dop853::Dop853;
pub use dopri5::Dopri5;
pub use radau5::Radau5;
pub use rk4::Rk4;
pub use runge_kutta::{ExplicitMethod, RungeKutta};
pub use tableau::Tableau;

use crate::defaults;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};
use std::fmt;

/// Settings shared by the integrators; a method reads the ones that apply to it (RK4 only `h0`,
/// `max_steps`). The defaults are those of [`crate::defaults`], the same as a run's
/// ([`SimOptions`](crate::SimOptions)); the step size control settings are Hairer's (`dopri5.f`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorOptions {
    /// Default [`defaults::RTOL`].
    pub rtol: f64,
    /// Default [`defaults::ATOL`].
    pub atol: f64,
    /// Initial step; `None` (default): Hairer's heuristic (`HINIT`).
    pub h0: Option<f64>,
    /// Largest step (default [`defaults::H_MAX`]: the whole interval).
    pub h_max: f64,
    /// Smallest allowed step; below it (or below round-off of `t`) [`IntegrateError::StepSizeUnderflow`].
    /// Default [`defaults::H_MIN`].
    pub h_min: f64,
    /// Attempted steps (accepted + rejected) before [`IntegrateError::TooManySteps`]. Default
    /// [`defaults::MAX_STEPS`].
    pub max_steps: usize,
    /// Safety factor on the step size prediction. Default [`defaults::SAFETY`].
    pub safety: f64,
    /// Step size ratio limits `h_new / h ∈ [fac_min, fac_max]`. Defaults [`defaults::FAC_MIN`],
    /// [`defaults::FAC_MAX`].
    pub fac_min: f64,
    pub fac_max: f64,
    /// PI control exponent (Hairer's `BETA`, default [`defaults::BETA`]); 0 gives the classical I
    /// controller.
    pub beta: f64,
    /// `false`: take steps of exactly `h0` (the last one shortened) without error control; for
    /// order tests and reference runs. RK4 is always fixed-step. Default `true`.
    pub adaptive: bool,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        Self {
            rtol: defaults::RTOL,
            atol: defaults::ATOL,
            h0: None,
            h_max: defaults::H_MAX,
            h_min: defaults::H_MIN,
            max_steps: defaults::MAX_STEPS,
            safety: defaults::SAFETY,
            fac_min: defaults::FAC_MIN,
            fac_max: defaults::FAC_MAX,
            beta: defaults::BETA,
            adaptive: true,
        }
    }
}

impl IntegratorOptions {
    /// Adaptive with the given tolerances, other settings default.
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Self { rtol, atol, ..Self::default() }
    }
    /// Fixed steps of size `h`.
    pub fn fixed_step(h: f64) -> Self {
        Self { h0: Some(h), adaptive: false, ..Self::default() }
    }
}

/// Failures; `E` is the error type of the right-hand side.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegrateError<E> {
    /// The right-hand side failed.
    Rhs(E),
    /// The step size became smaller than `h_min` or than the round-off of `t`.
    StepSizeUnderflow { t: f64, h: f64 },
    /// `max_steps` attempted steps without reaching the end.
    TooManySteps { t: f64, steps: usize },
    /// The state became NaN/inf with a fixed step (adaptive mode rejects such steps instead).
    NonFinite { t: f64 },
    /// Bad arguments (non-finite or backward interval or initial state, non-positive tolerances,
    /// step size control settings out of range).
    InvalidInput(&'static str),
}

impl<E: fmt::Display> fmt::Display for IntegrateError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::Rhs(e) => write!(f, "{e}"),
            IntegrateError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} (h = {h:e})")
            }
            IntegrateError::TooManySteps { t, steps } => {
                write!(f, "too many steps ({steps}) at t = {t}")
            }
            IntegrateError::NonFinite { t } => write!(f, "non-finite state at t = {t}"),
            IntegrateError::InvalidInput(s) => write!(f, "invalid input: {s}"),
        }
    }
}

impl<E: fmt::Debug + fmt::Display> std::error::Error for IntegrateError<E> {}

/// What the observer wants after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    Stop,
}

/// Counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    pub accepted: usize,
    pub rejected: usize,
    /// Every evaluation of the right-hand side, including those for Jacobians by finite
    /// differences and after a projection of the state.
    pub rhs_evals: usize,
    /// Jacobians `∂f/∂x` computed (implicit methods).
    pub jacobians: usize,
    /// LU decompositions of the Newton matrix (implicit methods).
    pub decompositions: usize,
}

/// How an integration ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Time reached (`t_end`, or the end of the step after which the observer stopped).
    pub t: f64,
    /// Whether the observer asked to stop.
    pub stopped: bool,
    pub stats: IntegrationStats,
}

/// The checks every integrator makes before its first step: a finite interval forward in time,
/// a finite initial state and, with step size control (`controlled`), settings under which it
/// makes sense (the controllers' `f64::clamp` between `1/fac_max` and `1/fac_min` panics on
/// inverted or NaN bounds). Each method then checks what is its own: tolerances, initial step.
pub(crate) fn check_input<X: Dim>(
    opt: &IntegratorOptions,
    controlled: bool,
    t0: f64,
    t_end: f64,
    x0: &OVector<f64, X>,
) -> Result<(), &'static str>
where
    DefaultAllocator: Allocator<X>,
{
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err("need finite t0 <= t_end");
    }
    if controlled
        && !(opt.safety > 0.0
            && opt.fac_min > 0.0
            && opt.fac_min <= 1.0
            && opt.fac_max >= 1.0
            && opt.beta >= 0.0)
    {
        return Err("step size control: need safety > 0, 0 < fac_min <= 1 <= fac_max, beta >= 0");
    }
    if !x0.iter().all(|v| v.is_finite()) {
        return Err("non-finite initial state");
    }
    Ok(())
}

/// Dense output of one accepted step on `[t_old, t_new]`.
pub trait DenseOutput<X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    /// The state at `t ∈ [t_old, t_new]` (exact, up to round-off, at both ends).
    fn interpolate(&self, t: f64, out: &mut OVector<f64, X>);
}

/// One accepted step as seen by the observer: the new state and the dense output on
/// `[t_old, t_new]`.
pub struct Step<'a, X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    pub t_old: f64,
    pub t_new: f64,
    pub x_new: &'a OVector<f64, X>,
    pub dense: &'a dyn DenseOutput<X>,
}

impl<X: Dim> Step<'_, X>
where
    DefaultAllocator: Allocator<X>,
{
    /// The method's continuous extension at `t ∈ [t_old, t_new]`.
    pub fn interpolate(&self, t: f64, out: &mut OVector<f64, X>) {
        self.dense.interpolate(t, out)
    }

    /// `t_new − t_old`.
    pub fn h(&self) -> f64 {
        self.t_new - self.t_old
    }
}

/// What an integrator calls after every accepted step. A function `FnMut(&Step) -> Control` is an
/// observer that never moves the state (wrap a closure in [`on_step`]).
pub trait StepObserver<X: Dim, E>
where
    DefaultAllocator: Allocator<X>,
{
    /// Called first, with the accepted state at `t`: may move it (a projection onto the constraint
    /// manifold) and then returns `true`; the integrator evaluates `f` there again (counted in
    /// [`IntegrationStats::rhs_evals`]). The step's dense output is not changed: at `t_new` it
    /// still gives the state before the move, which differs by the size of the local error.
    fn project(&mut self, _t: f64, _x: &mut OVector<f64, X>) -> Result<bool, E> {
        Ok(false)
    }
    /// Called with the accepted (and possibly moved) state; `Stop` ends the integration.
    fn accepted(&mut self, step: &Step<'_, X>) -> Control;
}

impl<X: Dim, E, F> StepObserver<X, E> for F
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(&Step<'_, X>) -> Control,
{
    fn accepted(&mut self, step: &Step<'_, X>) -> Control {
        self(step)
    }
}

/// A closure as a [`StepObserver`] that never moves the state: `on_step(|step| Control::Continue)`.
/// (Rust infers a closure's signature for any lifetime of `&Step` only from an `FnMut` bound, which
/// this function has and a bound `O: StepObserver` has not.)
pub fn on_step<X: Dim, F>(f: F) -> OnStep<F>
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(&Step<'_, X>) -> Control,
{
    OnStep(f)
}

/// See [`on_step`].
pub struct OnStep<F>(F);

impl<X: Dim, E, F> StepObserver<X, E> for OnStep<F>
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(&Step<'_, X>) -> Control,
{
    fn accepted(&mut self, step: &Step<'_, X>) -> Control {
        (self.0)(step)
    }
}

/// The observer's first call after an accepted step at `t`: [`StepObserver::project`]; if it moved
/// `x`, `f(t, x)` is evaluated there again into `f` (counted). Returns whether it moved.
pub(crate) fn project_state<X: Dim, E, F, O>(
    observer: &mut O,
    rhs: &mut F,
    t: f64,
    x: &mut OVector<f64, X>,
    f: &mut OVector<f64, X>,
    stats: &mut IntegrationStats,
) -> Result<bool, IntegrateError<E>>
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    O: StepObserver<X, E>,
{
    let moved = observer.project(t, x).map_err(IntegrateError::Rhs)?;
    if moved {
        rhs(t, x, f).map_err(IntegrateError::Rhs)?;
        stats.rhs_evals += 1;
    }
    Ok(moved)
}

/// The observer's second call after an accepted step: [`StepObserver::accepted`]. The outcome if
/// the integration ends with this step (the observer stopped, or it was the `last`).
pub(crate) fn report<X: Dim, E, O>(
    observer: &mut O,
    step: &Step<'_, X>,
    last: bool,
    stats: IntegrationStats,
) -> Option<Outcome>
where
    DefaultAllocator: Allocator<X>,
    O: StepObserver<X, E>,
{
    let stopped = observer.accepted(step) == Control::Stop;
    (stopped || last).then_some(Outcome { t: step.t_new, stopped, stats })
}

/// A time integrator of `x' = f(t, x)`, forward in time.
pub trait Integrator<X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    /// Whether the last call of `rhs` before [`StepObserver::project`] and, without a
    /// projection, before [`StepObserver::accepted`] is `f(t_new, x_new)` (FSAL methods): an
    /// observer that needs the right-hand side at the accepted state (the reaction there) need
    /// not evaluate it again. Checked by `runtime/tests/it/integrators.rs`.
    const RHS_AT_ACCEPTED_STATE: bool;

    /// A workspace for states of dimension `dim`; [`integrate`](Self::integrate) does not
    /// allocate for fixed sizes.
    fn new(dim: X, options: IntegratorOptions) -> Self
    where
        Self: Sized;

    /// Integrates from `(t0, x0)` to `t_end`, calling `observer` after every accepted step.
    /// Counters are reset at the start.
    fn integrate<E, F, O>(
        &mut self,
        t0: f64,
        x0: &OVector<f64, X>,
        t_end: f64,
        rhs: F,
        observer: O,
    ) -> Result<Outcome, IntegrateError<E>>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
        O: StepObserver<X, E>;

    /// The time and state of the last accepted step (after a failure: where it stopped).
    fn t(&self) -> f64;
    fn state(&self) -> &OVector<f64, X>;
    fn stats(&self) -> IntegrationStats;
}

/// The integration methods, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    Rk4,
    Dopri5,
    Dop853,
    Radau5,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Radau5];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Dop853 => "dop853",
            Method::Radau5 => "radau5",
        }
    }

    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Order of the solution (of the error estimator's higher-order formula).
    pub fn order(self) -> u32 {
        match self {
            Method::Rk4 => 4,
            Method::Dopri5 => 5,
            Method::Dop853 => 8,
            Method::Radau5 => 5,
        }
    }

    /// Whether the method controls its step size by an error estimate (RK4 does not: it takes
    /// steps of [`IntegratorOptions::h0`]).
    pub fn adaptive(self) -> bool {
        !matches!(self, Method::Rk4)
    }

    /// Whether the method is implicit (for stiff systems).
    pub fn implicit(self) -> bool {
        matches!(self, Method::Radau5)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
