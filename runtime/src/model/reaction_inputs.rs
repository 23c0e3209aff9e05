//! What ties the reaction solve to a model: a solver sized for it
//! ([`ReactionSolver::for_model`]) and `M`, `F`, `A`, `b` of one mode as the solve reads them
//! ([`ReactionInputs`]). Here, above the [`Model`] trait, because the solver itself
//! (`crate::reaction`) sits below the trait and reads only the model's description.
//!
//! Why the inputs are a type of their own: a model of many bodies has `n²` entries of `M` and
//! `m n` of `A`, of which it computes `O(n)`. Where the model provides them (generated and
//! interpreted models do), a diagonal `M` is evaluated as its diagonal ([`Model::diagonal_mass`])
//! and the rows of a mode with blocks over their row patterns
//! ([`Model::constraint_accel_packed`]), in the layout [`ReactionSolver::solve_from`] reads: the
//! right-hand side then touches neither matrix, and their storage is never made. Otherwise the
//! matrices are evaluated, with their structural zeros written once ([`Model::mass_nonzeros`]).

use super::dims::ModelAllocator;
use super::interface::Model;
use crate::reaction::{
    MassInput, ReactionError, ReactionOptions, ReactionSolver, ReactionStats, RowsInput,
};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

impl<U: Dim, C: Dim> ReactionSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    /// A solver sized for `model`, using its structure (a diagonal `M` is divided, not factored).
    pub fn for_model<M>(model: &M, options: ReactionOptions) -> Self
    where
        M: Model<U = U, C = C>,
        DefaultAllocator: ModelAllocator<M::Q, U, C, M::X>,
    {
        let d = model.dims();
        Self::for_info(d.u, d.c, model.info(), options)
    }
}

/// The inputs of the reaction solve of one mode, evaluated in the cheapest form the model has
/// ([`evaluate`](Self::evaluate)), and solved in that form ([`solve`](Self::solve)).
/// Allocation-free after the first evaluation.
pub struct ReactionInputs<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    mode: usize,
    /// Use the packed forms where the model provides them (default `true`); `false` always
    /// evaluates the matrices (for comparisons).
    pub use_packed: bool,
    /// The dense matrices, made at the first evaluation that needs them; zero there and
    /// written only by `*_nonzeros`, so their structural zeros stay zero.
    mass: Option<OMatrix<f64, M::U, M::U>>,
    a: Option<OMatrix<f64, M::C, M::U>>,
    mass_diag: OVector<f64, M::U>,
    a_packed: Vec<f64>,
    force: OVector<f64, M::U>,
    b: OVector<f64, M::C>,
    /// The forms of the last evaluation, and its rows.
    diagonal: bool,
    packed: bool,
    rows: usize,
}

impl<M: Model> ReactionInputs<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub fn new(model: &M, mode: usize) -> Self {
        let d = model.dims();
        Self {
            mode,
            use_packed: true,
            mass: None,
            a: None,
            mass_diag: OVector::zeros_generic(d.u, U1),
            a_packed: vec![0.0; model.info().modes[mode].packed_len()],
            force: OVector::zeros_generic(d.u, U1),
            b: OVector::zeros_generic(d.c, U1),
            diagonal: false,
            packed: false,
            rows: 0,
        }
    }

    /// Evaluates `M`, `F`, `A`, `b` at `(t, q, u)`; returns the mode's rows.
    pub fn evaluate(
        &mut self,
        model: &M,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) -> usize {
        let info = model.info();
        let d = model.dims();
        self.diagonal =
            self.use_packed && info.mass_diagonal && model.diagonal_mass(t, q, &mut self.mass_diag);
        if !self.diagonal {
            let mass = self.mass.get_or_insert_with(|| OMatrix::zeros_generic(d.u, d.u));
            model.mass_nonzeros(t, q, mass);
        }
        model.force(t, q, u, &mut self.force);
        let packed = if self.use_packed && !info.modes[self.mode].blocks.is_empty() {
            model.constraint_accel_packed(self.mode, t, q, u, &mut self.a_packed, &mut self.b)
        } else {
            None
        };
        self.packed = packed.is_some();
        self.rows = match packed {
            Some(rows) => rows,
            None => {
                let a = self.a.get_or_insert_with(|| OMatrix::zeros_generic(d.c, d.u));
                model.constraint_accel_nonzeros(self.mode, t, q, u, a, &mut self.b)
            }
        };
        self.rows
    }

    /// `b` of the last evaluation (for a correction such as Baumgarte's before the solve).
    pub fn b_mut(&mut self) -> &mut OVector<f64, M::C> {
        &mut self.b
    }

    /// [`ReactionSolver::solve_from`] on the last evaluation, block by block where the mode
    /// has blocks.
    pub fn solve(
        &self,
        model: &M,
        solver: &mut ReactionSolver<M::U, M::C>,
    ) -> Result<ReactionStats, ReactionError> {
        let blocks = model.info().modes[self.mode].blocks;
        let mass = match (&self.mass, self.diagonal) {
            (Some(mass), false) => MassInput::Matrix(mass),
            _ => MassInput::Diagonal(&self.mass_diag),
        };
        let a = match (&self.a, self.packed) {
            (Some(a), false) => RowsInput::Matrix(a),
            _ => RowsInput::Packed(&self.a_packed),
        };
        solver.solve_from(blocks, self.rows, mass, &self.force, a, &self.b)
    }

    /// Whether the last evaluation gave `M` as its diagonal, and `A` over row patterns.
    pub fn forms(&self) -> (bool, bool) {
        (self.diagonal, self.packed)
    }
}
