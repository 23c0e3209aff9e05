//! The settings of a run ([`SimOptions`]), and the few of them the contact stages read.

use crate::contact::{ContactSettings, ForceOptions};
use crate::defaults;
use crate::events::LocateOptions;
use crate::init::InitOptions;
use crate::integrate::Method;
use crate::reaction::ReactionOptions;
use crate::stabilization::Stabilization;

/// Settings of [`simulate`](super::simulate()). The defaults are those of [`crate::defaults`] (the
/// integrator's step size control too: a segment's
/// [`IntegratorOptions`](crate::integrate::IntegratorOptions) are the defaults with `rtol`, `atol`,
/// `dt` and the steps left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Index into [`ModelInfo::modes`](crate::ModelInfo).
    pub mode: usize,
    /// The integrator. [`Method::Rk4`] takes fixed steps of `dt`, which it then requires.
    pub method: Method,
    /// How drift off the constraint manifold is controlled (it is reported in every case).
    /// Default [`Stabilization::Auto`], as on the command line.
    pub stabilization: Stabilization,
    pub t0: f64,
    pub t_end: f64,
    /// Default [`defaults::RTOL`].
    pub rtol: f64,
    /// Default [`defaults::ATOL`]. `0`: pure relative control: a segment's absolute tolerance is
    /// `rtol ·` [`defaults::RELATIVE_FLOOR`] `·` the largest `|q_j|` of the run so far for the
    /// coordinates, and the same of the `|u_j|` for the velocities (`atol / rtol` of the
    /// defaults at unit scale, so that a model runs alike at every scale).
    pub atol: f64,
    /// Initial step (the fixed step of RK4); `None`: the method's heuristic.
    pub dt: Option<f64>,
    /// Attempted steps allowed. Default [`defaults::MAX_STEPS`].
    pub max_steps: usize,
    /// Observer at `t0`, `t0 + k·sample` (dense output) and `t_end`; `None`: at `t0` and every
    /// accepted step.
    pub sample: Option<f64>,
    pub reaction: ReactionOptions,
    pub init: InitOptions,
    /// On a failing unilateral condition: `true` continues in the mode without that contact
    /// (`ModeInfo::releases`), `false` stops there (the release is still recorded).
    pub switch: bool,
    /// Rank decision of `H x = A'λ`.
    pub forces: ForceOptions,
    /// Root finding of events on the dense output.
    pub locate: LocateOptions,
    /// At the start of a segment a condition `g < −condition_tol · (1 + max_j |x_j|)` (beyond
    /// round-off) releases at once; values between that and 0 count as 0 (holding, at the limit).
    /// Default [`defaults::CONDITION_TOL`].
    pub condition_tol: f64,
    /// A gap of a contact that is not active in the mode is monitored for re-contact only after it
    /// has exceeded `gap_tol` since the mode began (so a contact just released does not trigger at
    /// gap = 0). Default [`defaults::GAP_TOL`] (units of the gap function).
    pub gap_tol: f64,
    /// A closure approaching slower than this (units of the gap per time) is captured: treated
    /// as plastic, with every contact at zero gap held (docs/design/variable-structure.md#zeno).
    /// A contact's own `capture_velocity` takes precedence. `None`: 0, so that only a rebound too
    /// small to resolve is captured.
    pub capture_velocity: Option<f64>,
    /// `G` of the blow-up check: the run stops ([`SimError::BlowUp`]) where a coordinate or
    /// velocity exceeds `G` times the envelope of the motion at its start (see
    /// `simulate/growth.rs`). Default [`defaults::GROWTH_LIMIT`]; `f64::INFINITY` turns the
    /// check off (a motion that grows exponentially by design).
    ///
    /// [`SimError::BlowUp`]: crate::SimError::BlowUp
    pub growth_limit: f64,
    /// `K` of the drift check: the run stops ([`SimError::Drift`]) where a constraint residual
    /// exceeds `K` times the image of the tolerances through the constraint's derivatives (see
    /// `simulate/drift.rs`). Default [`defaults::DRIFT_LIMIT`].
    ///
    /// [`SimError::Drift`]: crate::SimError::Drift
    pub drift_limit: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            mode: 0,
            method: Method::Dopri5,
            stabilization: Stabilization::Auto,
            t0: defaults::T0,
            t_end: defaults::T_END,
            rtol: defaults::RTOL,
            atol: defaults::ATOL,
            dt: None,
            max_steps: defaults::MAX_STEPS,
            sample: None,
            reaction: ReactionOptions::default(),
            init: InitOptions::default(),
            switch: true,
            forces: ForceOptions::default(),
            locate: LocateOptions::default(),
            condition_tol: defaults::CONDITION_TOL,
            gap_tol: defaults::GAP_TOL,
            capture_velocity: None,
            growth_limit: defaults::GROWTH_LIMIT,
            drift_limit: defaults::DRIFT_LIMIT,
        }
    }
}

impl SimOptions {
    /// What the contact stages (a release, an impact) read of these settings.
    pub(crate) fn contact_settings(&self) -> ContactSettings {
        ContactSettings {
            reaction: self.reaction,
            forces: self.forces,
            rtol: self.rtol,
            condition_tol: self.condition_tol,
            capture_velocity: self.capture_velocity,
            span: self.t_end - self.t0,
        }
    }
}
