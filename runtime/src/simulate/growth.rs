//! The check for blow-up ([`Growth`]): a state that grows past anything the motion at its start
//! can explain is a diverging integration (an unstable step size, a tolerance too loose for a
//! stiff system), not a motion, and stops the run with [`SimError::BlowUp`].
//!
//! A motion that starts at `(q0, u0)` with rates `(q̇0, u̇0)` and keeps forces of the size it starts
//! with moves at most as `q0 + q̇0 τ + u̇0 τ²/2`, `u0 + u̇0 τ` (`τ = t − t0`); a bounded motion
//! (an oscillation, a rotation) stays far below that. So every component is held to
//!
//! ```text
//! |q_j(t)| ≤ G · (S + ‖q̇0‖ τ + ‖u̇0‖ τ²),    |u_j(t)| ≤ G · (S + ‖u̇0‖ τ)
//! ```
//!
//! with `G =` [`SimOptions::growth_limit`] (default [`defaults::GROWTH_LIMIT`]) and `S` the
//! larger of `‖q0‖`, `‖u0‖` and `atol / rtol` (the magnitude below which the error control is
//! absolute: the integrator's own zero), all maximum norms. Only a motion whose forces grow by more
//! than `G` over the run, exponentially, can pass it legitimately (a parametric resonance over many
//! e-foldings); `growth_limit = ∞` turns the check off.
//!
//! [`defaults::GROWTH_LIMIT`]: crate::defaults::GROWTH_LIMIT

use super::options::SimOptions;
use crate::model::{Model, ModelAllocator};
use crate::motion::{SimError, StateReport};
use nalgebra::{DefaultAllocator, OVector};

/// The envelope of the run's state, fixed at its start.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Growth {
    limit: f64,
    t0: f64,
    /// `S`, `‖q̇0‖`, `‖u̇0‖` of the module documentation.
    scale: f64,
    rate_q: f64,
    rate_u: f64,
}

impl Growth {
    /// The check off until [`start`](Self::start).
    pub(crate) fn off() -> Self {
        Growth { limit: f64::INFINITY, t0: 0.0, scale: 0.0, rate_q: 0.0, rate_u: 0.0 }
    }

    /// The envelope of a run starting at `(t0, q0, u0)` with derivative `xdot0 = (q̇0, u̇0)`.
    pub(crate) fn start(
        options: &SimOptions,
        t0: f64,
        q0: &[f64],
        u0: &[f64],
        xdot0: &[f64],
    ) -> Self {
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let zero = if options.rtol > 0.0 { options.atol / options.rtol } else { 0.0 };
        let (qdot, udot) = xdot0.split_at(q0.len());
        Growth {
            limit: options.growth_limit,
            t0,
            scale: norm(q0).max(norm(u0)).max(zero),
            rate_q: norm(qdot),
            rate_u: norm(udot),
        }
    }

    /// The state at `t` in `mode` against the envelope: the first component beyond it.
    pub(crate) fn check<M: Model>(
        &self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) -> Result<(), SimError>
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        if self.limit == f64::INFINITY {
            return Ok(());
        }
        let tau = (t - self.t0).abs();
        let bound_q = self.limit * (self.scale + self.rate_q * tau + self.rate_u * tau * tau);
        let bound_u = self.limit * (self.scale + self.rate_u * tau);
        let info = model.info();
        let beyond = |v: &[f64], bound: f64| v.iter().position(|x| x.abs() > bound);
        let (name, value, bound) = if let Some(j) = beyond(q.as_slice(), bound_q) {
            (info.coordinates.get(j).copied().unwrap_or("q"), q[j], bound_q)
        } else if let Some(j) = beyond(u.as_slice(), bound_u) {
            (info.velocities.get(j).copied().unwrap_or("u"), u[j], bound_u)
        } else {
            return Ok(());
        };
        Err(SimError::BlowUp {
            name,
            value,
            bound,
            limit: self.limit,
            at: StateReport::new(model, mode, t, q, u),
        })
    }
}
