//! The reaction at one state as a report of plain dynamic matrices ([`ReactionReport`]), for tests
//! and printed reports.

use crate::model::{Model, ModelAllocator};
use crate::reaction::{ReactionError, ReactionOptions, ReactionSolver};
use nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};

/// Everything about the reaction at one state, as plain dynamic matrices (allocates; for tests and
/// reports, not for the hot path).
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionReport {
    /// `A` (`rows × n`).
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub mass: DMatrix<f64>,
    pub force: DVector<f64>,
    /// A basic solution `λ` (not unique when rank-deficient).
    pub lambda: DVector<f64>,
    /// The generalized reaction `A'λ` (unique).
    pub reaction: DVector<f64>,
    pub udot: DVector<f64>,
    pub rows: usize,
    pub rank: usize,
    /// `|G λ − c|` and relative to `|c|`.
    pub residual: f64,
    pub residual_rel: f64,
}

/// The reaction at `(t, q, u)` in `mode`, with default [`ReactionOptions`].
pub fn evaluate_reaction<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> Result<ReactionReport, ReactionError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    evaluate_reaction_with(model, mode, t, q, u, &ReactionOptions::default())
}

/// [`evaluate_reaction`] with explicit options.
pub fn evaluate_reaction_with<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    options: &ReactionOptions,
) -> Result<ReactionReport, ReactionError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let n = d.u.value();
    let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
    let mut force = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
    let mut b = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    model.mass(t, q, &mut mass);
    model.force(t, q, u, &mut force);
    let m = model.constraint_accel(mode, t, q, u, &mut a, &mut b);
    let mut solver = ReactionSolver::for_model(model, *options);
    let stats = solver.solve(m, &mass, &force, &a, &b)?;
    Ok(ReactionReport {
        a: DMatrix::from_fn(m, n, |i, j| a[(i, j)]),
        b: DVector::from_fn(m, |i, _| b[i]),
        mass: DMatrix::from_fn(n, n, |i, j| mass[(i, j)]),
        force: DVector::from_fn(n, |i, _| force[i]),
        lambda: DVector::from_fn(m, |i, _| solver.lambda()[i]),
        reaction: DVector::from_fn(n, |i, _| solver.reaction()[i]),
        udot: DVector::from_fn(n, |i, _| solver.udot()[i]),
        rows: m,
        rank: stats.rank,
        residual: stats.residual(),
        residual_rel: stats.residual_rel(),
    })
}
