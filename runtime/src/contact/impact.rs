//! The velocity jump of an ideal impact: the seed paper's formula (2.5) at the level of impulses.
//!
//! At a closure the velocities jump from `u⁻` to `u⁺ = u⁻ + Δu` under an impulse `A'Λ` of the
//! constraints that take part (rows `A`), which asks for the constraint velocities `A u⁺ = v⁺`:
//! `M Δu = A'Λ`, `A Δu = v⁺ − A u⁻`. That is `M u̇ = F + A'λ`, `A u̇ = b` with `F = 0` and
//! `b = v⁺ − A u⁻`, so
//!
//! ```text
//! Δu = M⁻¹A'(A M⁻¹A')⁺ (v⁺ − A u⁻),      A'Λ = M Δu,
//! ```
//!
//! and the same rank-revealing solve ([`ReactionSolver`]) computes it, with its rank decision and
//! consistency check: it holds for redundant contacts too (a rod landing flat on three collinear
//! supports: `A` has rank 2 of 3 rows, the three impulses are indeterminate, `Δu` is unique).
//! `Δu` is the change of least kinetic energy `½ Δu' M Δu` that gives `A u⁺ = v⁺`.
//!
//! What `v⁺` asks for is the contact's law, not this module's: Newton's `−e` times the normal
//! velocity before on a gap row, `0` on the rows of a rolling or sticking contact.

use crate::reaction::{ReactionError, ReactionOptions, ReactionSolver, ReactionStats};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

/// Workspace for impact jumps of systems with `U` velocities and up to `C` rows; allocation-free
/// after construction, as the reaction solve it drives.
#[derive(Clone, Debug)]
pub struct ImpactSolver<U: Dim, C: Dim>
where
    DefaultAllocator:
        Allocator<U, U> + Allocator<U> + Allocator<C> + Allocator<C, C> + Allocator<U, C>,
{
    solver: ReactionSolver<U, C>,
    zero_force: OVector<f64, U>,
    /// `v⁺ − A u⁻`, the constraint velocities the jump must make.
    c: OVector<f64, C>,
}

impl<U: Dim, C: Dim> ImpactSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    /// With the options of the reaction solve (its rank rule and consistency tolerance).
    pub fn new(u: U, c: C, options: ReactionOptions) -> Self {
        Self {
            solver: ReactionSolver::new(u, c, options),
            zero_force: OVector::zeros_generic(u, U1),
            c: OVector::zeros_generic(c, U1),
        }
    }

    /// The jump `Δu` that takes `u⁻` to `A u⁺ = v⁺` on the first `m` rows of `a_mat` and
    /// `v_plus`, through the least kinetic energy change. Read it with [`Self::du`], the impulse
    /// with [`Self::impulse`]; the stats give the rank of `A` and the consistency of `v⁺` (rows
    /// that ask for incompatible velocities are an error, as inconsistent constraints are).
    pub fn jump(
        &mut self,
        m: usize,
        mass: &OMatrix<f64, U, U>,
        a_mat: &OMatrix<f64, C, U>,
        u_minus: &OVector<f64, U>,
        v_plus: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        assert!(m <= v_plus.nrows(), "ImpactSolver: {m} rows exceed the storage");
        self.c.fill(0.0);
        for i in 0..m {
            let mut au = 0.0;
            for j in 0..u_minus.nrows() {
                au += a_mat[(i, j)] * u_minus[j];
            }
            self.c[i] = v_plus[i] - au;
        }
        self.solver.solve(m, mass, &self.zero_force, a_mat, &self.c)
    }

    /// The jump `Δu` that changes the constraint velocities of the first `m` rows of `a_mat` by
    /// `dv` (`A Δu = dv`), through the least kinetic energy change: [`Self::jump`] with
    /// `dv = v⁺ − A u⁻` given directly, for rows whose velocity form has a part that does not
    /// depend on `u` (a moving support, a nonholonomic row) or is not held at zero.
    pub fn jump_by(
        &mut self,
        m: usize,
        mass: &OMatrix<f64, U, U>,
        a_mat: &OMatrix<f64, C, U>,
        dv: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        self.solver.solve(m, mass, &self.zero_force, a_mat, dv)
    }

    /// `Δu` of the last jump.
    pub fn du(&self) -> &OVector<f64, U> {
        self.solver.udot()
    }

    /// The impulse `A'Λ = M Δu` of the last jump.
    pub fn impulse(&self) -> &OVector<f64, U> {
        self.solver.reaction()
    }

    /// `Λ`, one basic solution (indeterminate where `A` is rank-deficient; `A'Λ` is not).
    pub fn lambda(&self) -> &OVector<f64, C> {
        self.solver.lambda()
    }
}
