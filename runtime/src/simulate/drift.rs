//! The drift off the constraint manifold ([`Drift`]): the residuals `φ(t,q)` and `r(t,q,u)` at
//! every checked state, their maxima for the summary, and the bound a run may not exceed.
//!
//! The reaction formula enforces the constraints at acceleration level only, so the residuals
//! grow with the integration error; a run whose residuals outgrow what its tolerances allow is
//! not on the manifold any more (a diverging integration, a tolerance too loose for the motion),
//! and stops with [`SimError::Drift`] instead of reporting a motion of some other system.
//!
//! The bound of a row is the first-order image, through the row's own derivatives, of an error
//! the integrator's tolerances let pass, with room for its accumulation over the run:
//!
//! ```text
//! |φ_i| ≤ ‖∂φ_i/∂q‖₁ · (min(K·rtol, 1) · Lq + K · atol)      (position rows)
//! |r_i| ≤ ‖A_i‖₁     · (min(K·rtol, 1) · Lu + K · atol)      (every row, velocity form)
//! ```
//!
//! with `K =` [`SimOptions::drift_limit`](crate::SimOptions::drift_limit) (default
//! [`defaults::DRIFT_LIMIT`](crate::defaults::DRIFT_LIMIT)), `Lq`, `Lu` the largest `|q_j|`, `|u_j|` of the run so far (its own
//! scale, so the bound means the same at 1e-6 m and at 1e6 m), and the row norms the largest seen
//! in the segment (refreshed where a residual first looks too large, so that a row whose
//! derivatives were small at the segment start is not judged by them). `min(K·rtol, 1)`: whatever
//! the tolerance, a residual as large as the coordinates themselves is never a motion on the
//! manifold. RK4, which takes fixed steps without error control, has no tolerance to hold its
//! residuals to: its runs get that loosest bound (`rtol = 1` above).

use super::summary::ConstraintResidual;
use crate::model::{Model, ModelAllocator};
use crate::motion::{SimError, StateReport};
use nalgebra::{DefaultAllocator, OMatrix, OVector, U1};

/// The constraint residuals of a run, their maxima, and their bound.
pub(crate) struct Drift<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    phi: OVector<f64, M::C>,
    r: OVector<f64, M::C>,
    /// `∂φ/∂q` and `A` (with `b`) where the row norms are refreshed.
    jac: OMatrix<f64, M::C, M::Q>,
    a: OMatrix<f64, M::C, M::U>,
    b: OVector<f64, M::C>,
    /// Per row, the largest `‖∂φ_i/∂q‖₁` (position rows, in the order of `φ`) and `‖A_i‖₁` (every
    /// row) seen in the segment.
    norm_q: OVector<f64, M::C>,
    norm_u: OVector<f64, M::C>,
    /// The rows of `φ` and `r` at the last [`track`](Self::track).
    mp: usize,
    mr: usize,
    /// The largest `|q_j|` and `|u_j|` of the run so far.
    scale_q: f64,
    scale_u: f64,
    pub(crate) max: ConstraintResidual,
    /// The largest residual relative to its bound over the run (below 1 in every run that goes
    /// on), and at the last checked state (where [`Stabilization::Auto`] projects the next
    /// accepted state once it passes [`AUTO_DRIFT_PROJECTION`]).
    ///
    /// [`Stabilization::Auto`]: crate::Stabilization::Auto
    /// [`AUTO_DRIFT_PROJECTION`]: crate::stabilization::AUTO_DRIFT_PROJECTION
    pub(crate) max_ratio: f64,
    pub(crate) last_ratio: f64,
}

impl<M: Model> Drift<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) fn new(model: &M) -> Self {
        let d = model.dims();
        Self {
            phi: OVector::zeros_generic(d.c, U1),
            r: OVector::zeros_generic(d.c, U1),
            jac: OMatrix::zeros_generic(d.c, d.q),
            a: OMatrix::zeros_generic(d.c, d.u),
            b: OVector::zeros_generic(d.c, U1),
            norm_q: OVector::zeros_generic(d.c, U1),
            norm_u: OVector::zeros_generic(d.c, U1),
            mp: 0,
            mr: 0,
            scale_q: 0.0,
            scale_u: 0.0,
            max: ConstraintResidual::default(),
            max_ratio: 0.0,
            last_ratio: 0.0,
        }
    }

    /// At the start of a segment in `mode`: the row norms of the new mode at `(t, q, u)`.
    pub(crate) fn start_segment(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) {
        self.norm_q.fill(0.0);
        self.norm_u.fill(0.0);
        self.refresh_norms(model, mode, t, q, u);
        self.scale_q = q.iter().fold(self.scale_q, |m, v| m.max(v.abs()));
        self.scale_u = u.iter().fold(self.scale_u, |m, v| m.max(v.abs()));
    }

    /// The largest `|q_j|` and `|u_j|` of the run so far (the checked states).
    pub(crate) fn scales(&self) -> (f64, f64) {
        (self.scale_q, self.scale_u)
    }

    /// The row norms at `(t, q, u)`, kept where larger than those seen.
    fn refresh_norms(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) {
        let mp = model.position_jacobian(mode, t, q, &mut self.jac);
        for i in 0..mp {
            self.norm_q[i] = self.norm_q[i].max(self.jac.row(i).lp_norm(1));
        }
        let m = model.constraint_accel(mode, t, q, u, &mut self.a, &mut self.b);
        for i in 0..m {
            self.norm_u[i] = self.norm_u[i].max(self.a.row(i).lp_norm(1));
        }
    }

    /// The residuals at `(t, q, u)` (the maxima unchanged).
    pub(crate) fn at(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) -> ConstraintResidual {
        let saved = self.max;
        self.max = ConstraintResidual::default();
        self.track(model, mode, t, q, u);
        std::mem::replace(&mut self.max, saved)
    }

    /// Updates the maxima with the residuals at `(t, q, u)`; `φ` and `r` keep them for
    /// [`check`](Self::check).
    pub(crate) fn track(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) {
        let mp = model.position_residual(mode, t, q, &mut self.phi);
        let mr = model.velocity_residual(mode, t, q, u, &mut self.r);
        (self.mp, self.mr) = (mp, mr);
        // NaN-propagating max: a NaN residual must not be hidden by f64::max.
        for i in 0..mp {
            let v = self.phi[i].abs();
            if v > self.max.position || v.is_nan() {
                self.max.position = v;
            }
        }
        for i in 0..mr {
            let v = self.r[i].abs();
            if v > self.max.velocity || v.is_nan() {
                self.max.velocity = v;
            }
        }
    }

    /// After [`track`](Self::track) at `(t, q, u)`: the residuals against their bound (see the
    /// module documentation) for `tolerances = (rtol, atol, K)`; a [`SimError::Drift`] names the
    /// row furthest beyond it.
    pub(crate) fn check(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
        tolerances: (f64, f64, f64),
    ) -> Result<(), SimError> {
        let (rtol, atol, limit) = tolerances;
        self.scale_q = q.iter().fold(self.scale_q, |m, v| m.max(v.abs()));
        self.scale_u = u.iter().fold(self.scale_u, |m, v| m.max(v.abs()));
        if self.worst(rtol, atol, limit).1 <= 1.0 {
            return Ok(());
        }
        // The row norms at this state may be larger than those seen so far.
        self.refresh_norms(model, mode, t, q, u);
        let (row, ratio) = self.worst(rtol, atol, limit);
        if ratio <= 1.0 {
            return Ok(());
        }
        let Some((position, i)) = row else { return Ok(()) };
        let (residual, norm, scale) = if position {
            (self.phi[i], self.norm_q[i], self.scale_q)
        } else {
            (self.r[i], self.norm_u[i], self.scale_u)
        };
        Err(SimError::Drift {
            level: if position { "position" } else { "velocity" },
            constraint: row_constraint(model, mode, position, i),
            residual: residual.abs(),
            bound: bound(norm, scale, rtol, atol, limit),
            at: StateReport::new(model, mode, t, q, u),
        })
    }

    /// The row with the largest residual relative to its bound (`(is a position row, index)`),
    /// and that ratio (recorded in `max_ratio`; NaN counts as beyond).
    fn worst(&mut self, rtol: f64, atol: f64, limit: f64) -> (Option<(bool, usize)>, f64) {
        let (mp, mr) = (self.mp, self.mr);
        let mut worst = (None, 0.0f64);
        let mut consider = |position: bool, i: usize, residual: f64, norm: f64, scale: f64| {
            let ratio = residual.abs() / bound(norm, scale, rtol, atol, limit);
            let ratio = if ratio.is_nan() { f64::INFINITY } else { ratio };
            if ratio > worst.1 {
                worst = (Some((position, i)), ratio);
            }
        };
        for i in 0..mp {
            consider(true, i, self.phi[i], self.norm_q[i], self.scale_q);
        }
        for i in 0..mr {
            consider(false, i, self.r[i], self.norm_u[i], self.scale_u);
        }
        self.max_ratio = self.max_ratio.max(worst.1.min(1.0));
        self.last_ratio = worst.1;
        worst
    }
}

/// The bound of a row whose derivatives have norm `norm`, at the run's scale `scale`.
fn bound(norm: f64, scale: f64, rtol: f64, atol: f64, limit: f64) -> f64 {
    norm * ((limit * rtol).min(1.0) * scale + limit * atol)
}

/// The name of the constraint that row `i` of `φ` (`position`) or of `r` belongs to.
fn row_constraint<M: Model>(model: &M, mode: usize, position: bool, i: usize) -> &'static str
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let mut seen = 0;
    for &c in info.modes[mode].constraints {
        let ci = &info.constraints[c];
        if position && ci.kind != crate::model::ConstraintKind::Position {
            continue;
        }
        if i < seen + ci.rows {
            return ci.name;
        }
        seen += ci.rows;
    }
    "?"
}
