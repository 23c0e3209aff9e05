//! [`DynModel`]: what a program does with a model it chose at run time, object-safe, and
//! [`Concrete`], which gives it to every [`Model`].

use super::benchmark::{self, Benchmark, Work};
use crate::contact::{evaluate_forces_with, ForceOptions, ForcesReport};
use crate::init::{
    consistent_initial_values_with, InitError, InitOptions, InitReport, InitialOverrides,
};
use crate::integrate::Control;
use crate::mode_selection::{select_mode_with, ModeSelection};
use crate::model::{Dims, Model, ModelAllocator, ModelInfo};
use crate::motion::{SimError, StateReport};
use crate::reaction::kernel::KernelContext;
use crate::reaction::{ReactionError, ReactionOptions, ReactionStats};
use crate::simulate::{
    evaluate_reaction_with, simulate_reporting, ReactionReport, RunFailure, RunFigures, SimOptions,
    Summary,
};
use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, OVector, U1};

/// The observer of [`DynModel::simulate`]: `(t, mode, q, u)`, as [`simulate`](crate::simulate())
/// calls its own.
pub type StateObserver<'a> = dyn FnMut(f64, usize, &[f64], &[f64]) -> Control + 'a;

/// The end of a run through [`DynModel::simulate`]: the run's figures (which it dereferences to,
/// as [`Summary`] does) and its initial and final states as plain vectors.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub figures: RunFigures,
    /// The final state, at `figures.t`.
    pub q: Vec<f64>,
    pub u: Vec<f64>,
    /// The consistent initial state, at `t0` (how it was obtained: `figures.init`).
    pub initial_q: Vec<f64>,
    pub initial_u: Vec<f64>,
}

impl std::ops::Deref for RunSummary {
    type Target = RunFigures;
    fn deref(&self) -> &RunFigures {
        &self.figures
    }
}

impl<M: Model> From<Summary<M>> for RunSummary
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn from(s: Summary<M>) -> RunSummary {
        RunSummary {
            q: s.q.as_slice().to_vec(),
            u: s.u.as_slice().to_vec(),
            initial_q: s.init.q.as_slice().to_vec(),
            initial_u: s.init.u.as_slice().to_vec(),
            figures: s.figures,
        }
    }
}

/// A model behind a trait object (see the [module](super)): a [`Model`] becomes one as
/// [`Concrete`] (`Box::new(Concrete(model))`, or `&Concrete(model)` for a borrowed one).
///
/// Slices stand for the vectors and matrices of [`Model`]: `q` has `dims().q` entries, `u`
/// `dims().u`, a matrix its column-major entries (`A` and `∂φ/∂q` with `dims().c` rows). The model
/// functions keep the contracts of their [`Model`] namesakes (rows written at the top, the rest
/// left as it was; zeros kept at structural zeros for the `_nonzeros` forms).
pub trait DynModel: Send {
    /// The model's description (names, modes, contacts, …).
    fn info(&self) -> &'static ModelInfo;
    /// Its sizes: coordinates, velocities, the most constraint rows of a mode, the state.
    fn dims(&self) -> Dims<Dyn, Dyn, Dyn, Dyn>;
    /// The current value of parameter `index` (order of [`ModelInfo::parameters`]).
    fn param(&self, index: usize) -> f64;
    /// Sets parameter `index`.
    fn set_param(&mut self, index: usize, value: f64);
    /// A copy with the same parameters.
    fn boxed_clone(&self) -> Box<dyn DynModel>;

    /// [`simulate_with`]: the run, monomorphised for the model; the observer sees every state the
    /// run reports.
    fn simulate(
        &self,
        options: &SimOptions,
        overrides: InitialOverrides<'_>,
        observer: &mut StateObserver<'_>,
    ) -> Result<RunSummary, SimError> {
        self.simulate_reporting(options, overrides, observer).map_err(|f| f.error)
    }

    /// [`simulate_reporting`]: [`simulate`](Self::simulate), with the summary of a run that
    /// failed after it started.
    // One failure per run, off the hot path: its error is not worth a box of its own.
    #[allow(clippy::result_large_err)]
    fn simulate_reporting(
        &self,
        options: &SimOptions,
        overrides: InitialOverrides<'_>,
        observer: &mut StateObserver<'_>,
    ) -> Result<RunSummary, RunFailure<RunSummary>>;

    /// [`select_mode_with`]: the starting mode that the initial state fits.
    fn select_mode(
        &self,
        t0: f64,
        init: &InitOptions,
        overrides: InitialOverrides<'_>,
        condition_tol: f64,
        gap_tol: f64,
    ) -> Result<ModeSelection, SimError>;

    /// [`consistent_initial_values_with`]: `(q, u)` and how they were obtained.
    fn consistent_initial_values(
        &self,
        mode: usize,
        t0: f64,
        options: &InitOptions,
        overrides: InitialOverrides<'_>,
    ) -> Result<(Vec<f64>, Vec<f64>, InitReport), InitError>;

    /// [`evaluate_forces_with`]: the physical reactions at a state, by name.
    #[allow(clippy::too_many_arguments)]
    fn evaluate_forces(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        reaction: &ReactionOptions,
        forces: &ForceOptions,
    ) -> Result<ForcesReport, SimError>;

    /// [`evaluate_reaction_with`]: the reaction at a state as plain matrices.
    fn evaluate_reaction(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        options: &ReactionOptions,
    ) -> Result<ReactionReport, ReactionError>;

    /// A state with the model's names, for messages.
    fn state_report(&self, mode: usize, t: f64, q: &[f64], u: &[f64]) -> StateReport;

    /// The work `what` at the consistent initial state of `mode`, ready to be repeated and timed
    /// (the loop runs on the concrete model).
    fn benchmark(&self, what: Benchmark, mode: usize) -> Result<Work<'_>, String>;

    // The model functions, as [`Model`] has them.
    fn rates(&self, t: f64, q: &[f64], u: &[f64], qdot: &mut [f64]);
    fn mass(&self, t: f64, q: &[f64], m: &mut [f64]);
    fn mass_nonzeros(&self, t: f64, q: &[f64], m: &mut [f64]);
    fn diagonal_mass(&self, t: f64, q: &[f64], d: &mut [f64]) -> bool;
    fn force(&self, t: f64, q: &[f64], u: &[f64], f: &mut [f64]);
    #[allow(clippy::too_many_arguments)]
    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> usize;
    #[allow(clippy::too_many_arguments)]
    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> usize;
    #[allow(clippy::too_many_arguments)]
    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Option<usize>;
    fn position_residual(&self, mode: usize, t: f64, q: &[f64], phi: &mut [f64]) -> usize;
    fn position_jacobian(&self, mode: usize, t: f64, q: &[f64], jac: &mut [f64]) -> usize;
    fn velocity_residual(&self, mode: usize, t: f64, q: &[f64], u: &[f64], r: &mut [f64]) -> usize;
    fn outputs(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]);
    fn reaction_basis(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        h: &mut DMatrix<f64>,
    ) -> usize;
    #[allow(clippy::too_many_arguments)]
    fn conditions(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        x: &[f64],
        g: &mut [f64],
    ) -> usize;
    fn gaps(&self, t: f64, q: &[f64], g: &mut [f64]);
    fn gap_rates(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]);
    fn events(&self, t: f64, q: &[f64], u: &[f64], e: &mut [f64]);
    fn invariants(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]);
    fn initial_coordinates(&self, q: &mut [f64]);
    fn initial_velocities(&self, t: f64, q: &[f64], u: &mut [f64]);
    #[allow(clippy::too_many_arguments)]
    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        ctx: &mut KernelContext,
        udot: &mut [f64],
        reaction: &mut [f64],
    ) -> Option<Result<ReactionStats, ReactionError>>;
}

impl Clone for Box<dyn DynModel> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// A vector of dimension `d` holding `x`.
fn vector<D: Dim>(d: D, x: &[f64]) -> OVector<f64, D>
where
    DefaultAllocator: Allocator<D>,
{
    OVector::from_column_slice_generic(d, U1, x)
}

/// `f` on a matrix holding `out`'s entries, which then holds the matrix's: the buffer keeps the
/// entries `f` leaves alone, as the model functions expect.
fn through<R: Dim, C: Dim, T>(
    r: R,
    c: C,
    out: &mut [f64],
    f: impl FnOnce(&mut OMatrix<f64, R, C>) -> T,
) -> T
where
    DefaultAllocator: Allocator<R, C>,
{
    let mut m = OMatrix::<f64, R, C>::from_column_slice_generic(r, c, out);
    let value = f(&mut m);
    out.copy_from_slice(m.as_slice());
    value
}

/// A concrete model as a [`DynModel`]: each call runs on `M`, monomorphised. (A wrapper rather
/// than an impl for every `M`, so that a crate with both traits in scope calls a concrete model's
/// functions without naming the trait.)
#[derive(Clone, Debug, Default)]
pub struct Concrete<M>(pub M);

/// `model` behind `dyn DynModel`.
pub fn boxed<M>(model: M) -> Box<dyn DynModel>
where
    M: Model + 'static,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    Box::new(Concrete(model))
}

impl<M> DynModel for Concrete<M>
where
    M: Model + 'static,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn info(&self) -> &'static ModelInfo {
        self.0.info()
    }

    fn dims(&self) -> Dims<Dyn, Dyn, Dyn, Dyn> {
        let d = self.0.dims();
        Dims { q: Dyn(d.q.value()), u: Dyn(d.u.value()), c: Dyn(d.c.value()), x: Dyn(d.x.value()) }
    }

    fn param(&self, index: usize) -> f64 {
        self.0.param(index)
    }

    fn set_param(&mut self, index: usize, value: f64) {
        self.0.set_param(index, value)
    }

    fn boxed_clone(&self) -> Box<dyn DynModel> {
        Box::new(Concrete(self.0.clone()))
    }

    fn simulate_reporting(
        &self,
        options: &SimOptions,
        overrides: InitialOverrides<'_>,
        observer: &mut StateObserver<'_>,
    ) -> Result<RunSummary, RunFailure<RunSummary>> {
        simulate_reporting(&self.0, options, overrides, |t, mode, q, u| {
            observer(t, mode, q.as_slice(), u.as_slice())
        })
        .map(RunSummary::from)
        .map_err(|f| RunFailure {
            error: f.error,
            partial: f.partial.map(|s| Box::new(RunSummary::from(*s))),
        })
    }

    fn select_mode(
        &self,
        t0: f64,
        init: &InitOptions,
        overrides: InitialOverrides<'_>,
        condition_tol: f64,
        gap_tol: f64,
    ) -> Result<ModeSelection, SimError> {
        select_mode_with(&self.0, t0, init, overrides, condition_tol, gap_tol)
    }

    fn consistent_initial_values(
        &self,
        mode: usize,
        t0: f64,
        options: &InitOptions,
        overrides: InitialOverrides<'_>,
    ) -> Result<(Vec<f64>, Vec<f64>, InitReport), InitError> {
        let init = consistent_initial_values_with(&self.0, mode, t0, options, overrides)?;
        Ok((init.q.as_slice().to_vec(), init.u.as_slice().to_vec(), init.report))
    }

    fn evaluate_forces(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        reaction: &ReactionOptions,
        forces: &ForceOptions,
    ) -> Result<ForcesReport, SimError> {
        let d = self.0.dims();
        evaluate_forces_with(&self.0, mode, t, &vector(d.q, q), &vector(d.u, u), reaction, forces)
    }

    fn evaluate_reaction(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        options: &ReactionOptions,
    ) -> Result<ReactionReport, ReactionError> {
        let d = self.0.dims();
        evaluate_reaction_with(&self.0, mode, t, &vector(d.q, q), &vector(d.u, u), options)
    }

    fn state_report(&self, mode: usize, t: f64, q: &[f64], u: &[f64]) -> StateReport {
        let d = self.0.dims();
        StateReport::new(&self.0, mode, t, &vector(d.q, q), &vector(d.u, u))
    }

    fn benchmark(&self, what: Benchmark, mode: usize) -> Result<Work<'_>, String> {
        // The simulation as a program that chose the model at run time has it: through the
        // vtable, with an observer behind one too.
        let dynamic: &dyn DynModel = self;
        let through_dyn = move |options: &SimOptions| {
            let mut observer = |_: f64, _: usize, _: &[f64], _: &[f64]| Control::Continue;
            dynamic
                .simulate(options, InitialOverrides::default(), &mut observer)
                .map(drop)
                .map_err(|e| e.to_string())
        };
        benchmark::work(&self.0, through_dyn, what, mode)
    }

    fn rates(&self, t: f64, q: &[f64], u: &[f64], qdot: &mut [f64]) {
        let d = self.0.dims();
        through(d.q, U1, qdot, |qdot| self.0.rates(t, &vector(d.q, q), &vector(d.u, u), qdot))
    }

    fn mass(&self, t: f64, q: &[f64], m: &mut [f64]) {
        let d = self.0.dims();
        through(d.u, d.u, m, |m| self.0.mass(t, &vector(d.q, q), m))
    }

    fn mass_nonzeros(&self, t: f64, q: &[f64], m: &mut [f64]) {
        let d = self.0.dims();
        through(d.u, d.u, m, |m| self.0.mass_nonzeros(t, &vector(d.q, q), m))
    }

    fn diagonal_mass(&self, t: f64, q: &[f64], out: &mut [f64]) -> bool {
        let d = self.0.dims();
        through(d.u, U1, out, |out| self.0.diagonal_mass(t, &vector(d.q, q), out))
    }

    fn force(&self, t: f64, q: &[f64], u: &[f64], f: &mut [f64]) {
        let d = self.0.dims();
        through(d.u, U1, f, |f| self.0.force(t, &vector(d.q, q), &vector(d.u, u), f))
    }

    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> usize {
        let d = self.0.dims();
        let (q, u) = (vector(d.q, q), vector(d.u, u));
        through(d.c, d.u, a, |a| {
            through(d.c, U1, b, |b| self.0.constraint_accel(mode, t, &q, &u, a, b))
        })
    }

    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> usize {
        let d = self.0.dims();
        let (q, u) = (vector(d.q, q), vector(d.u, u));
        through(d.c, d.u, a, |a| {
            through(d.c, U1, b, |b| self.0.constraint_accel_nonzeros(mode, t, &q, &u, a, b))
        })
    }

    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Option<usize> {
        let d = self.0.dims();
        let (q, u) = (vector(d.q, q), vector(d.u, u));
        through(d.c, U1, b, |b| self.0.constraint_accel_packed(mode, t, &q, &u, a, b))
    }

    fn position_residual(&self, mode: usize, t: f64, q: &[f64], phi: &mut [f64]) -> usize {
        let d = self.0.dims();
        through(d.c, U1, phi, |phi| self.0.position_residual(mode, t, &vector(d.q, q), phi))
    }

    fn position_jacobian(&self, mode: usize, t: f64, q: &[f64], jac: &mut [f64]) -> usize {
        let d = self.0.dims();
        through(d.c, d.q, jac, |jac| self.0.position_jacobian(mode, t, &vector(d.q, q), jac))
    }

    fn velocity_residual(&self, mode: usize, t: f64, q: &[f64], u: &[f64], r: &mut [f64]) -> usize {
        let d = self.0.dims();
        let (q, u) = (vector(d.q, q), vector(d.u, u));
        through(d.c, U1, r, |r| self.0.velocity_residual(mode, t, &q, &u, r))
    }

    fn outputs(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]) {
        let d = self.0.dims();
        self.0.outputs(t, &vector(d.q, q), &vector(d.u, u), out)
    }

    fn reaction_basis(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        h: &mut DMatrix<f64>,
    ) -> usize {
        let d = self.0.dims();
        self.0.reaction_basis(mode, t, &vector(d.q, q), &vector(d.u, u), h)
    }

    fn conditions(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        x: &[f64],
        g: &mut [f64],
    ) -> usize {
        let d = self.0.dims();
        self.0.conditions(mode, t, &vector(d.q, q), &vector(d.u, u), x, g)
    }

    fn gaps(&self, t: f64, q: &[f64], g: &mut [f64]) {
        let d = self.0.dims();
        self.0.gaps(t, &vector(d.q, q), g)
    }

    fn gap_rates(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]) {
        let d = self.0.dims();
        self.0.gap_rates(t, &vector(d.q, q), &vector(d.u, u), out)
    }

    fn events(&self, t: f64, q: &[f64], u: &[f64], e: &mut [f64]) {
        let d = self.0.dims();
        self.0.events(t, &vector(d.q, q), &vector(d.u, u), e)
    }

    fn invariants(&self, t: f64, q: &[f64], u: &[f64], out: &mut [f64]) {
        let d = self.0.dims();
        self.0.invariants(t, &vector(d.q, q), &vector(d.u, u), out)
    }

    fn initial_coordinates(&self, q: &mut [f64]) {
        let d = self.0.dims();
        through(d.q, U1, q, |q| self.0.initial_coordinates(q))
    }

    fn initial_velocities(&self, t: f64, q: &[f64], u: &mut [f64]) {
        let d = self.0.dims();
        through(d.u, U1, u, |u| self.0.initial_velocities(t, &vector(d.q, q), u))
    }

    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &[f64],
        u: &[f64],
        ctx: &mut KernelContext,
        udot: &mut [f64],
        reaction: &mut [f64],
    ) -> Option<Result<ReactionStats, ReactionError>> {
        let d = self.0.dims();
        let (q, u) = (vector(d.q, q), vector(d.u, u));
        through(d.u, U1, udot, |udot| {
            through(d.u, U1, reaction, |reaction| {
                self.0.kernel_accel(mode, t, &q, &u, ctx, udot, reaction)
            })
        })
    }
}
