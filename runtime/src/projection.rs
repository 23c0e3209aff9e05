//! Projection of a state onto the constraint manifold of a mode, with minimum change in the
//! kinetic-energy metric `M` (the stabilization "projection after each accepted step", and the
//! velocity stage of the consistent initialization).
//!
//! - Positions: Gauss–Newton on the mode's position constraints `φ(t,q) = 0`. A change of the
//!   coordinates is written `Δq = W δ` with `δ` in quasi-velocity units (`q̇ = W u + w`, so `W δ` is
//!   the coordinate change that a velocity `δ` over unit time would make); the step minimizes
//!   `δ' M δ` subject to the linearized constraints `J W δ = −φ`:
//!   `δ = −M⁻¹ A_φ' (A_φ M⁻¹ A_φ')⁺ φ`, where `A_φ = J W` are exactly the rows of `A` (the
//!   `u`-Jacobian of the velocity residual) that belong to the position constraints. That is the
//!   reaction formula with `F = 0` and `b = −φ`, so [`ReactionSolver`] does it, with its rank
//!   decision for redundant constraints.
//! - Velocities: `u ← u − M⁻¹ A' (A M⁻¹ A')⁺ r`, `r` the velocity residual of every constraint of
//!   the mode, iterated for constraints nonlinear in `u`: the same formula with `b = −r`.
//!
//! Every buffer lives in [`ManifoldProjection`]; projecting does not allocate.

use crate::model::{ConstraintKind, Model, ModelAllocator, ModelInfo};
use crate::reaction::{ReactionError, ReactionOptions, ReactionSolver};
use nalgebra::{DefaultAllocator, OMatrix, OVector, U1};
use std::fmt;

/// Settings of the projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionOptions {
    /// Converged when `max |φ_i| ≤ position_tol` (units of `φ`), or when an iteration no longer
    /// halves the residual (round-off level reached).
    pub position_tol: f64,
    /// Converged when `max |r_i| ≤ velocity_tol` (units of the velocity residual).
    pub velocity_tol: f64,
    /// Iterations allowed per stage.
    pub max_iterations: usize,
}

impl Default for ProjectionOptions {
    fn default() -> Self {
        // Round-off level for unit-sized systems; the drift an accepted step leaves is about the
        // local error (≈ rtol), so two Gauss–Newton iterations usually suffice.
        Self { position_tol: 1e-13, velocity_tol: 1e-13, max_iterations: 10 }
    }
}

/// A projection that did not converge or could not be solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ProjectionError {
    /// `max |φ|` (position) or `max |r|` (velocity) still above the tolerance.
    NotConverged { stage: &'static str, residual: f64, iterations: usize },
    /// NaN/inf in the named quantity.
    NonFinite { quantity: &'static str },
    /// The least-change system failed (inconsistent constraints, `M` not positive definite).
    Solve(ReactionError),
}

impl fmt::Display for ProjectionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ProjectionError::NotConverged { stage, residual, iterations } => {
                write!(f, "{stage} projection did not converge in {iterations} iterations (max residual {residual:e})")
            }
            ProjectionError::NonFinite { quantity } => {
                write!(f, "projection: non-finite {quantity}")
            }
            ProjectionError::Solve(e) => write!(f, "projection: {e}"),
        }
    }
}

impl std::error::Error for ProjectionError {}

/// What one projection did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProjectionStats {
    pub position_iterations: usize,
    pub velocity_iterations: usize,
    /// `max |φ|` and `max |r|` before the projection.
    pub position_before: f64,
    pub velocity_before: f64,
}

/// Workspace of the projection onto the constraint manifold of one mode.
pub struct ManifoldProjection<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub mode: usize,
    pub options: ProjectionOptions,
    /// For each row of `A` (in the mode's row order): its row in `φ` if it is a position row.
    position_row: Vec<Option<usize>>,
    phi: OVector<f64, M::C>,
    r: OVector<f64, M::C>,
    mass: OMatrix<f64, M::U, M::U>,
    zero_force: OVector<f64, M::U>,
    a: OMatrix<f64, M::C, M::U>,
    b: OVector<f64, M::C>,
    /// The position rows of `A`, compacted to the first rows.
    a_phi: OMatrix<f64, M::C, M::U>,
    q_rates: OVector<f64, M::Q>,
    q_rates0: OVector<f64, M::Q>,
    zero_u: OVector<f64, M::U>,
    solver: ReactionSolver<M::U, M::C>,
}

impl<M: Model> ManifoldProjection<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub fn new(
        model: &M,
        mode: usize,
        options: ProjectionOptions,
        reaction: ReactionOptions,
    ) -> Self {
        let d = model.dims();
        let info = model.info();
        Self {
            mode,
            options,
            position_row: position_rows(info, mode),
            phi: OVector::zeros_generic(d.c, U1),
            r: OVector::zeros_generic(d.c, U1),
            mass: OMatrix::zeros_generic(d.u, d.u),
            zero_force: OVector::zeros_generic(d.u, U1),
            a: OMatrix::zeros_generic(d.c, d.u),
            b: OVector::zeros_generic(d.c, U1),
            a_phi: OMatrix::zeros_generic(d.c, d.u),
            q_rates: OVector::zeros_generic(d.q, U1),
            q_rates0: OVector::zeros_generic(d.q, U1),
            zero_u: OVector::zeros_generic(d.u, U1),
            // A projection of a state that drifted is consistent only up to the drift; the
            // converged residual is checked instead.
            solver: ReactionSolver::for_model(
                model,
                ReactionOptions { consistency_tol_rel: f64::INFINITY, ..reaction },
            ),
        }
    }

    /// Projects `(q, u)` at `t` onto `φ = 0`, then onto `r = 0` (both of `self.mode`).
    pub fn project(
        &mut self,
        model: &M,
        t: f64,
        q: &mut OVector<f64, M::Q>,
        u: &mut OVector<f64, M::U>,
    ) -> Result<ProjectionStats, ProjectionError> {
        let mut stats = ProjectionStats::default();
        self.project_positions(model, t, q, &mut stats)?;
        self.project_velocities(model, t, q, u, &mut stats)?;
        Ok(stats)
    }

    /// The position stage (see the module documentation).
    fn project_positions(
        &mut self,
        model: &M,
        t: f64,
        q: &mut OVector<f64, M::Q>,
        stats: &mut ProjectionStats,
    ) -> Result<(), ProjectionError> {
        let mode = self.mode;
        let mut mp = model.position_residual(mode, t, q, &mut self.phi);
        let mut residual = max_abs(&self.phi, mp, "φ")?;
        stats.position_before = residual;
        if mp == 0 {
            return Ok(());
        }
        let mut previous = f64::INFINITY;
        // Stops at the tolerance, or at round-off level: when an iteration no longer halves the
        // residual (a tolerance in absolute units cannot suit every length scale).
        while residual > self.options.position_tol && residual < 0.5 * previous {
            previous = residual;
            if stats.position_iterations >= self.options.max_iterations {
                return Err(ProjectionError::NotConverged {
                    stage: "position",
                    residual,
                    iterations: stats.position_iterations,
                });
            }
            stats.position_iterations += 1;
            model.mass(t, q, &mut self.mass);
            // A at u = 0: its rows do not depend on u for position constraints (A_φ = J W).
            let m = model.constraint_accel(mode, t, q, &self.zero_u, &mut self.a, &mut self.b);
            self.a_phi.fill(0.0);
            for (row, p) in self.position_row.iter().take(m).enumerate() {
                if let Some(p) = *p {
                    for j in 0..self.a.ncols() {
                        self.a_phi[(p, j)] = self.a[(row, j)];
                    }
                    self.b[p] = -self.phi[p];
                }
            }
            self.solver
                .solve(mp, &self.mass, &self.zero_force, &self.a_phi, &self.b)
                .map_err(ProjectionError::Solve)?;
            // Δq = W δ = rates(δ) − rates(0), since q̇ is affine in u.
            model.rates(t, q, self.solver.udot(), &mut self.q_rates);
            model.rates(t, q, &self.zero_u, &mut self.q_rates0);
            *q += &self.q_rates;
            *q -= &self.q_rates0;
            mp = model.position_residual(mode, t, q, &mut self.phi);
            residual = max_abs(&self.phi, mp, "φ")?;
        }
        Ok(())
    }

    /// The velocity stage (see the module documentation).
    pub fn project_velocities(
        &mut self,
        model: &M,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &mut OVector<f64, M::U>,
        stats: &mut ProjectionStats,
    ) -> Result<(), ProjectionError> {
        let mode = self.mode;
        let mut mr = model.velocity_residual(mode, t, q, u, &mut self.r);
        let mut residual = max_abs(&self.r, mr, "r")?;
        stats.velocity_before = residual;
        if residual <= self.options.velocity_tol {
            return Ok(());
        }
        model.mass(t, q, &mut self.mass);
        let mut previous = f64::INFINITY;
        while residual > self.options.velocity_tol && residual < 0.5 * previous {
            previous = residual;
            if stats.velocity_iterations >= self.options.max_iterations {
                return Err(ProjectionError::NotConverged {
                    stage: "velocity",
                    residual,
                    iterations: stats.velocity_iterations,
                });
            }
            stats.velocity_iterations += 1;
            let ma = model.constraint_accel(mode, t, q, u, &mut self.a, &mut self.b);
            debug_assert_eq!(
                ma, mr,
                "constraint_accel and velocity_residual disagree on the row count"
            );
            // F = 0, b = −r: then u̇ = −M⁻¹A'(A M⁻¹A')⁺ r is the M-orthogonal correction.
            for i in 0..mr {
                self.b[i] = -self.r[i];
            }
            self.solver
                .solve(mr, &self.mass, &self.zero_force, &self.a, &self.b)
                .map_err(ProjectionError::Solve)?;
            *u += self.solver.udot();
            mr = model.velocity_residual(mode, t, q, u, &mut self.r);
            residual = max_abs(&self.r, mr, "r")?;
        }
        Ok(())
    }
}

/// For each row of `A` of `mode`: its row in `φ` if it belongs to a position constraint. Rows of
/// `A` and of `φ` both follow the mode's constraints in order (`ModeInfo::constraints`).
pub(crate) fn position_rows(info: &ModelInfo, mode: usize) -> Vec<Option<usize>> {
    let mut rows = Vec::new();
    let mut p = 0;
    for &c in info.modes[mode].constraints {
        let ci = &info.constraints[c];
        for _ in 0..ci.rows {
            if ci.kind == ConstraintKind::Position {
                rows.push(Some(p));
                p += 1;
            } else {
                rows.push(None);
            }
        }
    }
    rows
}

/// `max |v_i|` over the first `m` entries; an error if one is not finite.
fn max_abs<C: nalgebra::Dim>(
    v: &OVector<f64, C>,
    m: usize,
    quantity: &'static str,
) -> Result<f64, ProjectionError>
where
    DefaultAllocator: nalgebra::allocator::Allocator<C>,
{
    let mut max = 0.0f64;
    for i in 0..m {
        if !v[i].is_finite() {
            return Err(ProjectionError::NonFinite { quantity });
        }
        max = max.max(v[i].abs());
    }
    Ok(max)
}
