//! [`Erased`]: a model behind `dyn DynModel` as a [`Model`] again, with `Dyn` sizes.
//!
//! For generic code that needs the [`Model`] trait itself, such as the checks that compare a
//! compiled model's functions with a second formulation of the same model (its expression graph,
//! its interpreter, finite differences): compiled once for `Erased` instead of once per model.
//! Every call copies its vectors between `Dyn` and the model's own storage, which keeps the
//! numbers bit for bit but costs time and allocations: a simulation goes through
//! [`DynModel::simulate`], which runs on the concrete model.

use super::dyn_model::DynModel;
use crate::model::{Dims, Model, ModelInfo};
use crate::reaction::kernel::KernelContext;
use crate::reaction::{ReactionError, ReactionStats};
use nalgebra::{DMatrix, DVector, Dyn};

/// A `Box<dyn DynModel>` as a [`Model`] (see the [module](self)).
pub struct Erased(pub Box<dyn DynModel>);

impl Clone for Erased {
    fn clone(&self) -> Self {
        Erased(self.0.boxed_clone())
    }
}

impl Model for Erased {
    type Q = Dyn;
    type U = Dyn;
    type C = Dyn;
    type X = Dyn;

    fn info(&self) -> &'static ModelInfo {
        self.0.info()
    }
    fn dims(&self) -> Dims<Dyn, Dyn, Dyn, Dyn> {
        self.0.dims()
    }
    fn param(&self, index: usize) -> f64 {
        self.0.param(index)
    }
    fn set_param(&mut self, index: usize, value: f64) {
        self.0.set_param(index, value)
    }
    fn rates(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, qdot: &mut DVector<f64>) {
        self.0.rates(t, q.as_slice(), u.as_slice(), qdot.as_mut_slice())
    }
    fn mass(&self, t: f64, q: &DVector<f64>, m: &mut DMatrix<f64>) {
        self.0.mass(t, q.as_slice(), m.as_mut_slice())
    }
    fn mass_nonzeros(&self, t: f64, q: &DVector<f64>, m: &mut DMatrix<f64>) {
        self.0.mass_nonzeros(t, q.as_slice(), m.as_mut_slice())
    }
    fn diagonal_mass(&self, t: f64, q: &DVector<f64>, d: &mut DVector<f64>) -> bool {
        self.0.diagonal_mass(t, q.as_slice(), d.as_mut_slice())
    }
    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        a: &mut DMatrix<f64>,
        b: &mut DVector<f64>,
    ) -> usize {
        let (q, u) = (q.as_slice(), u.as_slice());
        self.0.constraint_accel_nonzeros(mode, t, q, u, a.as_mut_slice(), b.as_mut_slice())
    }
    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        a: &mut [f64],
        b: &mut DVector<f64>,
    ) -> Option<usize> {
        self.0.constraint_accel_packed(mode, t, q.as_slice(), u.as_slice(), a, b.as_mut_slice())
    }
    fn force(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, f: &mut DVector<f64>) {
        self.0.force(t, q.as_slice(), u.as_slice(), f.as_mut_slice())
    }
    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        a: &mut DMatrix<f64>,
        b: &mut DVector<f64>,
    ) -> usize {
        let (q, u) = (q.as_slice(), u.as_slice());
        self.0.constraint_accel(mode, t, q, u, a.as_mut_slice(), b.as_mut_slice())
    }
    fn position_residual(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        phi: &mut DVector<f64>,
    ) -> usize {
        self.0.position_residual(mode, t, q.as_slice(), phi.as_mut_slice())
    }
    fn position_jacobian(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        jac: &mut DMatrix<f64>,
    ) -> usize {
        self.0.position_jacobian(mode, t, q.as_slice(), jac.as_mut_slice())
    }
    fn velocity_residual(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        r: &mut DVector<f64>,
    ) -> usize {
        self.0.velocity_residual(mode, t, q.as_slice(), u.as_slice(), r.as_mut_slice())
    }
    fn outputs(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, out: &mut [f64]) {
        self.0.outputs(t, q.as_slice(), u.as_slice(), out)
    }
    fn reaction_basis(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        h: &mut DMatrix<f64>,
    ) -> usize {
        self.0.reaction_basis(mode, t, q.as_slice(), u.as_slice(), h)
    }
    fn conditions(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        x: &[f64],
        g: &mut [f64],
    ) -> usize {
        self.0.conditions(mode, t, q.as_slice(), u.as_slice(), x, g)
    }
    fn gaps(&self, t: f64, q: &DVector<f64>, g: &mut [f64]) {
        self.0.gaps(t, q.as_slice(), g)
    }
    fn gap_rates(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, out: &mut [f64]) {
        self.0.gap_rates(t, q.as_slice(), u.as_slice(), out)
    }
    fn events(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, e: &mut [f64]) {
        self.0.events(t, q.as_slice(), u.as_slice(), e)
    }
    fn invariants(&self, t: f64, q: &DVector<f64>, u: &DVector<f64>, out: &mut [f64]) {
        self.0.invariants(t, q.as_slice(), u.as_slice(), out)
    }
    fn initial_coordinates(&self, q: &mut DVector<f64>) {
        self.0.initial_coordinates(q.as_mut_slice())
    }
    fn initial_velocities(&self, t: f64, q: &DVector<f64>, u: &mut DVector<f64>) {
        self.0.initial_velocities(t, q.as_slice(), u.as_mut_slice())
    }
    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &DVector<f64>,
        u: &DVector<f64>,
        ctx: &mut KernelContext,
        udot: &mut DVector<f64>,
        reaction: &mut DVector<f64>,
    ) -> Option<Result<ReactionStats, ReactionError>> {
        let (udot, reaction) = (udot.as_mut_slice(), reaction.as_mut_slice());
        self.0.kernel_accel(mode, t, q.as_slice(), u.as_slice(), ctx, udot, reaction)
    }
}
