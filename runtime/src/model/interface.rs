//! The interface between a model (generated at build time, or later interpreted) and the runtime.
//!
//! Notation follows the paper: coordinates `q` (length `nq`), quasi-velocities `u` (length `n`),
//! `q̇ = W(t,q) u + w(t,q)`, equations of motion `M u̇ = F + A'λ`, constraints at acceleration
//! level `A u̇ = b`.
//!
//! Every size is a nalgebra dimension, so that a generated model uses `Const<N>` (stack storage,
//! no allocation on the hot path) while an interpreted model with sizes known only at run time
//! can use `Dyn` through the same trait.
//!
//! This file holds the [`Model`] trait, which names the reaction kernel's context and figures, so
//! it sits above the reaction solve; the description it returns ([`ModelInfo`]) is below it, in
//! `info.rs`.

use super::dims::{Dims, ModelAllocator};
use super::info::ModelInfo;
use crate::reaction::kernel::KernelContext;
use crate::reaction::{ReactionError, ReactionStats};
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// A mechanical system `M u̇ = F + A'λ`, `A u̇ = b`, `q̇ = W u + w`.
///
/// Functions that fill constraint rows write the rows of the mode's constraints at the top of the
/// output, in mode order, and return how many rows they wrote; rows below are left untouched.
/// No function allocates.
///
/// `Clone + Send`: a batch of runs ([`crate::batch`]) gives each worker thread its own copy of
/// the model, whose parameters it sets case by case.
pub trait Model: Clone + Send
where
    DefaultAllocator: ModelAllocator<Self::Q, Self::U, Self::C, Self::X>,
{
    type Q: Dim;
    type U: Dim;
    type C: Dim;
    type X: Dim;

    fn info(&self) -> &'static ModelInfo;
    fn dims(&self) -> Dims<Self::Q, Self::U, Self::C, Self::X>;

    /// The current value of parameter `index` (order of [`ModelInfo::parameters`]).
    fn param(&self, index: usize) -> f64;
    /// Sets parameter `index` and recomputes everything that depends on parameters only.
    fn set_param(&mut self, index: usize, value: f64);

    /// `q̇ = W(t,q) u + w(t,q)`.
    fn rates(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        qdot: &mut OVector<f64, Self::Q>,
    );
    /// The mass matrix `M(t,q)` (symmetric positive definite).
    fn mass(&self, t: f64, q: &OVector<f64, Self::Q>, m: &mut OMatrix<f64, Self::U, Self::U>);

    /// [`mass`](Self::mass) into a buffer that holds zeros at every structural zero of `M`
    /// (a buffer made zero and written by this method only): generated code then skips
    /// zeroing them, which for a model of many bodies is most of the work (`n²` entries for
    /// `n` nonzeros). The default writes all of `M`.
    fn mass_nonzeros(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        m: &mut OMatrix<f64, Self::U, Self::U>,
    ) {
        self.mass(t, q, m);
    }

    /// [`constraint_accel`](Self::constraint_accel) of `mode` into buffers that hold zeros at
    /// every structural zero of the mode's rows of `A` (made zero and written by this method
    /// for this mode only), as [`mass_nonzeros`](Self::mass_nonzeros). The default writes all
    /// of the rows.
    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut OMatrix<f64, Self::C, Self::U>,
        b: &mut OVector<f64, Self::C>,
    ) -> usize {
        self.constraint_accel(mode, t, q, u, a, b)
    }
    /// The diagonal of `M` into `d`, for a model whose `M` is diagonal by structure
    /// ([`ModelInfo::mass_diagonal`]): all that the reaction solve reads of it, without the `n²`
    /// entries of a matrix. `false` when the model does not provide it (the default; generated
    /// and interpreted models do for a diagonal `M`): then callers use [`mass`](Self::mass).
    fn diagonal_mass(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        d: &mut OVector<f64, Self::U>,
    ) -> bool {
        let _ = (t, q, d);
        false
    }

    /// `A` and `b` of `mode` as the block solve reads them
    /// ([`ReactionSolver::solve_from`](crate::reaction::ReactionSolver::solve_from)): each block's
    /// rows over their patterns, block after block ([`ModeInfo::blocks`](super::ModeInfo::blocks),
    /// [`RowBlock::pattern_start`](super::RowBlock::pattern_start)), every one of the
    /// [`ModeInfo::packed_len`](super::ModeInfo::packed_len) entries written (structural zeros
    /// included), and `b` as [`constraint_accel`](Self::constraint_accel) writes it; returns the
    /// rows. `None` when the model does not provide it (the default, and a mode without blocks):
    /// then callers use `constraint_accel`.
    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut [f64],
        b: &mut OVector<f64, Self::C>,
    ) -> Option<usize> {
        let _ = (mode, t, q, u, a, b);
        None
    }

    /// The applied and inertial forces `F(t,q,u)`.
    fn force(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        f: &mut OVector<f64, Self::U>,
    );

    /// `A(t,q,u)` and `b(t,q,u)` of `A u̇ = b` for `mode`.
    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut OMatrix<f64, Self::C, Self::U>,
        b: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// `φ(t,q)` of the mode's position constraints.
    fn position_residual(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        phi: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// `∂φ/∂q` of the mode's position constraints.
    fn position_jacobian(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        jac: &mut OMatrix<f64, Self::C, Self::Q>,
    ) -> usize;

    /// The velocity-level form of every constraint of the mode: `a(t,q,u)` for velocity
    /// constraints, `(∂φ/∂q)(W u + w) + ∂φ/∂t` for position constraints. Its `u`-Jacobian is `A`.
    fn velocity_residual(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        r: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// The `[outputs]` of the model file; `out.len() == info().outputs.len()`.
    fn outputs(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    );

    /// `H`, whose columns are the generalized forces of the mode's unknown reaction components:
    /// `(∂v_P/∂u)'` (three columns) for a free reaction, `(∂v_P/∂u)' d` for one along `d`, in the
    /// order of [`ModeInfo::reactions`](super::ModeInfo::reactions). `H x = A'λ` gives the physical
    /// reactions `x`. Writes the first `n` rows of the first `reaction_columns` columns of `h` (at
    /// least `n × max columns`) and returns the number of columns.
    fn reaction_basis(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        h: &mut nalgebra::DMatrix<f64>,
    ) -> usize;

    /// The mode's unilateral conditions at reaction components `x` (as solved from `H x = A'λ`),
    /// written as `g ≥ 0` while the condition holds (`a <= b` becomes `g = b − a`). Returns the
    /// number written (= `ModeInfo::conditions.len()`).
    fn conditions(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        x: &[f64],
        g: &mut [f64],
    ) -> usize;

    /// Gap function of every contact (`> 0` apart); `NaN` for a contact without one.
    fn gaps(&self, t: f64, q: &OVector<f64, Self::Q>, g: &mut [f64]);

    /// The rate of every contact's gap, `dg/dt = (∂g/∂q) q̇ + ∂g/∂t` (negative while the contact
    /// approaches; affine in `u`); `NaN` for a contact without a gap. Generated models derive it
    /// symbolically; this default, for hand-written models, takes a central difference of
    /// [`Self::gaps`] along `q̇` (accurate to about `1e-8` relative; it allocates, and is only
    /// called at impacts).
    fn gap_rates(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    ) {
        let mut qdot = q.clone_owned();
        self.rates(t, q, u, &mut qdot);
        let scale = q.iter().chain(qdot.iter()).fold(1.0f64, |a, v| a.max(v.abs()));
        let h = 1e-6 / scale;
        let mut qa = q.clone_owned();
        let mut qb = q.clone_owned();
        qa.axpy(-h, &qdot, 1.0);
        qb.axpy(h, &qdot, 1.0);
        let mut ga = vec![0.0; out.len()];
        self.gaps(t - h, &qa, &mut ga);
        self.gaps(t + h, &qb, out);
        for (o, a) in out.iter_mut().zip(&ga) {
            *o = (*o - a) / (2.0 * h);
        }
    }

    /// The user-declared event expressions, one per [`ModelInfo::events`].
    fn events(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, e: &mut [f64]);

    /// The declared invariants, one per [`ModelInfo::invariants`]. The default, for models that
    /// declare none (hand-written ones), writes nothing.
    fn invariants(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    ) {
        let _ = (t, q, u, out);
    }

    /// Initial coordinates from the model file: values for fixed coordinates, guesses for the rest.
    fn initial_coordinates(&self, q: &mut OVector<f64, Self::Q>);
    /// Initial velocities from the model file, evaluated at the (consistent) initial coordinates.
    fn initial_velocities(&self, t: f64, q: &OVector<f64, Self::Q>, u: &mut OVector<f64, Self::U>);

    /// `u̇` and `A'λ` of `mode` through a reaction kernel specialized at build time, where the
    /// model has one ([`ModeInfo::kernel`](super::ModeInfo::kernel)): `G = A M⁻¹ A'` and
    /// `c = b − A M⁻¹ F` formed from the structure of `A` and a diagonal or constant `M`, then the
    /// kernel's run-time step (`solve_kernel`, which generated code reaches through `__private`).
    /// Same formula, options and rank decision as
    /// [`ReactionSolver::solve`](crate::reaction::ReactionSolver::solve) on `mass`, `force` and
    /// `constraint_accel`. `None`: no kernel for this mode (the default), use the generic solver.
    #[allow(clippy::too_many_arguments)]
    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        ctx: &mut KernelContext,
        udot: &mut OVector<f64, Self::U>,
        reaction: &mut OVector<f64, Self::U>,
    ) -> Option<Result<ReactionStats, ReactionError>> {
        let _ = (mode, t, q, u, ctx, udot, reaction);
        None
    }
}
