//! The interface of every integration method: [`Integrator`], the accepted [`Step`] with its
//! [`DenseOutput`], the [`StepObserver`] called after each step (and [`on_step`] for a closure),
//! what it answers ([`Control`]) and how an integration ended ([`Outcome`], [`IntegrationStats`]),
//! and the two calls of the observer the methods share (`project_state`, `report`).

use super::options::{IntegrateError, IntegratorOptions};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};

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
