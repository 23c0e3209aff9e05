//! Consistent initial values (docs/design/integrators.md#initial-values).
//!
//! 1. Position: from [`Model::initial_coordinates`], Gauss–Newton on the mode's position
//!    constraints `φ(t,q) = 0`, moving only the coordinates that are not fixed
//!    ([`ModelInfo::fixed_coordinates`](crate::ModelInfo)). The step is the minimum-norm one,
//!    `Δq = −J'(J J')⁺ φ` with `J` the Jacobian restricted to the free columns, computed with the
//!    pivoted Cholesky of `J J'` (redundant position constraints are fine, as in (2.5)); a simple
//!    backtracking keeps the residual decreasing far from the solution.
//! 2. Velocity: [`Model::initial_velocities`] at the consistent `q`; if the velocity-level
//!    residual `r = velocity_residual(t,q,u)` is not ≈ 0, `u` is projected with minimum change in
//!    the `M` metric: `u ← u − M⁻¹A'(A M⁻¹A')⁺ r` (`A = ∂r/∂u`), iterated for constraints nonlinear in
//!    `u`. That step is exactly the reaction formula with `F = 0`, `b = −r`, so it reuses
//!    [`ReactionSolver`] and inherits its rank handling and consistency check.

use crate::linalg::{LinalgError, PivotedCholesky};
use crate::model::{Model, ModelAllocator};
use crate::reaction::{ReactionError, ReactionOptions, ReactionSolver};
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};
use std::fmt;

/// Settings of the consistent initialization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitOptions {
    /// Newton iterations allowed (position and velocity stage each).
    pub max_iterations: usize,
    /// Converged when every `|φ_i| ≤ position_tol · ‖∂φ_i/∂q‖₁ · max_j |q_j|`: relative to the
    /// size of the row's terms at `q`, so that a model converges alike at every length scale
    /// (`φ` of a rod at 1e6 m cannot be below one rounding unit of 1e6).
    pub position_tol: f64,
    /// Converged when every `|r_i| ≤ velocity_tol · ‖A_i‖₁ · max_j |u_j|` (relative in the same
    /// way; a state at rest with `r = 0` converges at once).
    pub velocity_tol: f64,
    /// Relative pivot tolerance for the rank decisions (as [`ReactionOptions::rank_tol_rel`]).
    pub rank_tol_rel: f64,
}

impl Default for InitOptions {
    fn default() -> Self {
        Self { max_iterations: 50, position_tol: 1e-12, velocity_tol: 1e-12, rank_tol_rel: 1e-12 }
    }
}

/// Failures of the consistent initialization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InitError {
    /// NaN/inf in the named quantity (`"q"`, `"φ"`, `"∂φ/∂q"`, `"u"`, `"r"`).
    NonFinite { quantity: &'static str },
    /// Gauss–Newton on `φ = 0` did not reach the tolerance.
    PositionNotConverged { residual: f64, iterations: usize },
    /// The velocity projection did not reach the tolerance.
    VelocityNotConverged { residual: f64, iterations: usize },
    /// The velocity projection failed (e.g. inconsistent velocity constraints, `M` not SPD).
    Projection(ReactionError),
    /// A velocity prescribed by [`InitialOverrides::u`] is not consistent with the mode's
    /// constraints: the projection moved it (index into the quasi-velocities).
    VelocityNotKept { index: usize, asked: f64, got: f64 },
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            InitError::NonFinite { quantity } => write!(f, "initial values: non-finite {quantity}"),
            InitError::PositionNotConverged { residual, iterations } => write!(
                f,
                "initial values: position constraints not satisfied after {iterations} Newton iterations (max |φ| = {residual:e})"
            ),
            InitError::VelocityNotConverged { residual, iterations } => write!(
                f,
                "initial values: velocity constraints not satisfied after {iterations} projections (max |r| = {residual:e})"
            ),
            InitError::Projection(e) => write!(f, "initial values: velocity projection failed: {e}"),
            InitError::VelocityNotKept { index, asked, got } => write!(
                f,
                "initial values: the prescribed velocity u[{index}] = {asked:e} is not consistent with the mode's constraints (the projection moved it to {got:e})"
            ),
        }
    }
}

impl std::error::Error for InitError {}

/// Consistent initial values and how they were obtained.
#[derive(Clone, Debug)]
pub struct InitialValues<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub q: OVector<f64, M::Q>,
    pub u: OVector<f64, M::U>,
    pub report: InitReport,
}

/// How consistent initial values were obtained: iterations and residuals, figures that do not
/// depend on the model's sizes ([`RunFigures::init`](crate::RunFigures::init)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InitReport {
    /// Gauss–Newton iterations on `φ = 0` (0 if the guess was consistent).
    pub position_iterations: usize,
    /// `max |φ_i|` at the returned `q`.
    pub position_residual: f64,
    /// Rank of the free-column Jacobian at the last iteration (0 without position constraints).
    pub position_rank: usize,
    /// `max |r_i|` of the model's initial velocities, before projection.
    pub velocity_residual_before: f64,
    /// `max |r_i|` at the returned `u`.
    pub velocity_residual: f64,
    /// Projection iterations (0 if the initial velocities were consistent).
    pub velocity_iterations: usize,
    /// `|Δu|_M = sqrt(Δu' M Δu)` of the total velocity change made by the projection.
    pub velocity_change: f64,
}

/// Every `|v_i| ≤ tol · ‖J_i‖₁ · scale` over the first `m` rows of `v` and `j` (the relative
/// convergence test of [`InitOptions`]).
fn within<C: Dim, N: Dim>(
    v: &OVector<f64, C>,
    j: &OMatrix<f64, C, N>,
    m: usize,
    scale: f64,
    tol: f64,
) -> bool
where
    DefaultAllocator: nalgebra::allocator::Allocator<C> + nalgebra::allocator::Allocator<C, N>,
{
    (0..m).all(|i| v[i].abs() <= tol * scale * j.row(i).lp_norm(1))
}

fn max_abs<C: nalgebra::Dim>(v: &OVector<f64, C>, m: usize) -> f64
where
    DefaultAllocator: nalgebra::allocator::Allocator<C>,
{
    (0..m).map(|i| v[i].abs()).fold(0.0, f64::max)
}

fn finite<C: nalgebra::Dim>(v: &OVector<f64, C>, m: usize) -> bool
where
    DefaultAllocator: nalgebra::allocator::Allocator<C>,
{
    (0..m).all(|i| v[i].is_finite())
}

/// Initial values that replace the model file's for one run (a case of a sweep,
/// [`crate::batch`]), as `(index, value)` pairs: a coordinate given here is prescribed, held
/// fixed by the position stage like one in `[initial] fixed`; a velocity given here replaces the
/// model's before the projection, which must then leave it in place
/// ([`InitError::VelocityNotKept`] otherwise): a prescribed value is the value, or an error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InitialOverrides<'a> {
    pub q: &'a [(usize, f64)],
    pub u: &'a [(usize, f64)],
}

/// How far a prescribed velocity may move in the projection: round-off of the projection's
/// solve, relative to `1 + |value|`.
const KEPT_TOL_REL: f64 = 1e-9;

/// Consistent `(q, u)` for `mode` at time `t`.
pub fn consistent_initial_values<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    options: &InitOptions,
) -> Result<InitialValues<M>, InitError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    consistent_initial_values_with(model, mode, t, options, InitialOverrides::default())
}

/// Consistent `(q, u)` for `mode` at time `t` from the model's initial values with `overrides`
/// in place of some of them.
pub fn consistent_initial_values_with<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    options: &InitOptions,
    overrides: InitialOverrides<'_>,
) -> Result<InitialValues<M>, InitError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let dims = model.dims();
    let nq = dims.q.value();
    let fixed = model.info().fixed_coordinates;
    let is_free = |j: usize| {
        !fixed.get(j).copied().unwrap_or(false) && !overrides.q.iter().any(|&(k, _)| k == j)
    };

    let mut q = OVector::<f64, M::Q>::zeros_generic(dims.q, U1);
    model.initial_coordinates(&mut q);
    for &(j, v) in overrides.q {
        q[j] = v;
    }
    if !q.iter().all(|v| v.is_finite()) {
        return Err(InitError::NonFinite { quantity: "q" });
    }

    // --- Position stage: Gauss–Newton with minimum-norm steps on the free coordinates.
    let mut phi = OVector::<f64, M::C>::zeros_generic(dims.c, U1);
    let mut jac = OMatrix::<f64, M::C, M::Q>::zeros_generic(dims.c, dims.q);
    let mut g = OMatrix::<f64, M::C, M::C>::zeros_generic(dims.c, dims.c);
    let mut y = OVector::<f64, M::C>::zeros_generic(dims.c, U1);
    let mut dq = OVector::<f64, M::Q>::zeros_generic(dims.q, U1);
    let mut q_trial = q.clone();
    let mut factor = PivotedCholesky::new(dims.c);

    let mut mp = model.position_residual(mode, t, &q, &mut phi);
    if !finite(&phi, mp) {
        return Err(InitError::NonFinite { quantity: "φ" });
    }
    let mut residual = max_abs(&phi, mp);
    let mut iterations = 0;
    let mut position_rank = 0;
    // The last Newton step was too short to make progress.
    let mut stalled = false;
    loop {
        let mj = model.position_jacobian(mode, t, &q, &mut jac);
        debug_assert_eq!(
            mj, mp,
            "position_jacobian and position_residual disagree on the row count"
        );
        if within(&phi, &jac, mp, q.amax(), options.position_tol) {
            break;
        }
        if iterations >= options.max_iterations || stalled {
            // No progress possible (singular point or no solution with these fixed coordinates).
            return Err(InitError::PositionNotConverged { residual, iterations });
        }
        iterations += 1;
        for j in 0..nq {
            if !is_free(j) {
                for i in 0..mp {
                    jac[(i, j)] = 0.0;
                }
            }
        }
        if !(0..nq).all(|j| (0..mp).all(|i| jac[(i, j)].is_finite())) {
            return Err(InitError::NonFinite { quantity: "∂φ/∂q" });
        }
        // G = J J' (free columns only), G y = φ, Δq = J' y.
        for i in 0..mp {
            for k in 0..=i {
                let s: f64 = (0..nq).map(|j| jac[(i, j)] * jac[(k, j)]).sum();
                g[(i, k)] = s;
                g[(k, i)] = s;
            }
        }
        position_rank =
            factor.factor_pivoted(&g, mp, options.rank_tol_rel).map_err(|e| match e {
                LinalgError::NonFinite { .. } => InitError::NonFinite { quantity: "∂φ/∂q" },
                LinalgError::SmallPivot { .. } => unreachable!(),
            })?;
        factor.solve_basic(&phi, &mut y);
        for j in 0..nq {
            dq[j] = (0..mp).map(|i| jac[(i, j)] * y[i]).sum();
        }
        // Backtracking on |φ|₂: accept the first of 1, 1/2, 1/4, … that decreases it.
        let norm0: f64 = (0..mp).map(|i| phi[i] * phi[i]).sum::<f64>().sqrt();
        let mut s = 1.0;
        loop {
            q_trial.copy_from(&q);
            q_trial.axpy(-s, &dq, 1.0);
            mp = model.position_residual(mode, t, &q_trial, &mut phi);
            let norm: f64 = (0..mp).map(|i| phi[i] * phi[i]).sum::<f64>().sqrt();
            if norm < norm0 || s < 1e-4 {
                break;
            }
            s *= 0.5;
        }
        let step = s * dq.amax();
        q.copy_from(&q_trial);
        if !finite(&phi, mp) || !q.iter().all(|v| v.is_finite()) {
            return Err(InitError::NonFinite { quantity: "φ" });
        }
        residual = max_abs(&phi, mp);
        stalled = step <= 1e-15 * (1.0 + q.amax());
    }

    // --- Velocity stage.
    let mut u = OVector::<f64, M::U>::zeros_generic(dims.u, U1);
    model.initial_velocities(t, &q, &mut u);
    for &(j, v) in overrides.u {
        u[j] = v;
    }
    if !u.iter().all(|v| v.is_finite()) {
        return Err(InitError::NonFinite { quantity: "u" });
    }
    let mut r = OVector::<f64, M::C>::zeros_generic(dims.c, U1);
    let mut mr = model.velocity_residual(mode, t, &q, &u, &mut r);
    if !finite(&r, mr) {
        return Err(InitError::NonFinite { quantity: "r" });
    }
    let velocity_residual_before = max_abs(&r, mr);
    let mut velocity_residual = velocity_residual_before;
    let mut velocity_iterations = 0;
    let mut velocity_change = 0.0;
    let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(dims.c, dims.u);
    let mut b = OVector::<f64, M::C>::zeros_generic(dims.c, U1);
    model.constraint_accel(mode, t, &q, &u, &mut a, &mut b);
    if !within(&r, &a, mr, u.amax(), options.velocity_tol) {
        let u0 = u.clone();
        let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(dims.u, dims.u);
        let zero_force = OVector::<f64, M::U>::zeros_generic(dims.u, U1);
        let ropts =
            ReactionOptions { rank_tol_rel: options.rank_tol_rel, ..ReactionOptions::default() };
        let mut solver = ReactionSolver::for_model(model, ropts);
        model.mass(t, &q, &mut mass);
        loop {
            if velocity_iterations > 0 && within(&r, &a, mr, u.amax(), options.velocity_tol) {
                break;
            }
            if velocity_iterations >= options.max_iterations {
                return Err(InitError::VelocityNotConverged {
                    residual: velocity_residual,
                    iterations: velocity_iterations,
                });
            }
            velocity_iterations += 1;
            let ma = model.constraint_accel(mode, t, &q, &u, &mut a, &mut b);
            debug_assert_eq!(
                ma, mr,
                "constraint_accel and velocity_residual disagree on the row count"
            );
            // F = 0, b = −r: then u̇ = −M⁻¹A'(A M⁻¹A')⁺ r is the M-orthogonal correction.
            for i in 0..mr {
                b[i] = -r[i];
            }
            let blocks = model.info().modes[mode].blocks;
            solver
                .solve_in_blocks(blocks, mr, &mass, &zero_force, &a, &b)
                .map_err(InitError::Projection)?;
            u += solver.udot();
            mr = model.velocity_residual(mode, t, &q, &u, &mut r);
            if !finite(&r, mr) {
                return Err(InitError::NonFinite { quantity: "r" });
            }
            velocity_residual = max_abs(&r, mr);
        }
        let du = &u - &u0;
        velocity_change = du.dot(&(&mass * &du)).max(0.0).sqrt();
        for &(index, asked) in overrides.u {
            if (u[index] - asked).abs() > KEPT_TOL_REL * (1.0 + asked.abs()) {
                return Err(InitError::VelocityNotKept { index, asked, got: u[index] });
            }
        }
    }

    Ok(InitialValues {
        q,
        u,
        report: InitReport {
            position_iterations: iterations,
            position_residual: residual,
            position_rank,
            velocity_residual_before,
            velocity_residual,
            velocity_iterations,
            velocity_change,
        },
    })
}
