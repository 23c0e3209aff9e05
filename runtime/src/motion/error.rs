//! What a failure of a run reports: the state with the model's names ([`StateReport`]) inside a
//! [`SimError`], the error of every stage of a run (the reaction solve, the projection,
//! consistent initial values, the contacts, the integration).

use super::state::split_state;
use crate::init::InitError;
use crate::model::{Model, ModelAllocator};
use crate::projection::ProjectionError;
use crate::reaction::ReactionError;
use nalgebra::{DefaultAllocator, OVector, U1};
use std::fmt;

/// The state at a failure, with names, for error messages.
#[derive(Clone, Debug, PartialEq)]
pub struct StateReport {
    pub t: f64,
    pub mode: &'static str,
    pub q: Vec<(String, f64)>,
    pub u: Vec<(String, f64)>,
}

impl StateReport {
    pub fn new<M: Model>(
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info();
        let named = |names: &[&str], prefix: &str, v: &[f64]| {
            v.iter()
                .enumerate()
                .map(|(i, &x)| {
                    (names.get(i).map_or_else(|| format!("{prefix}[{i}]"), |s| s.to_string()), x)
                })
                .collect()
        };
        Self {
            t,
            mode: info.modes.get(mode).map_or("?", |m| m.name),
            q: named(info.coordinates, "q", q.as_slice()),
            u: named(info.velocities, "u", u.as_slice()),
        }
    }

    pub(crate) fn from_state<M: Model>(
        model: &M,
        mode: usize,
        t: f64,
        x: &OVector<f64, M::X>,
    ) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let d = model.dims();
        let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
        split_state(x, &mut q, &mut u);
        Self::new(model, mode, t, &q, &u)
    }
}

/// Full precision, with an exponent where plain digits would be long (`2.5e-17`, not
/// `0.000000000000000025`).
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if self.0 != 0.0 && a.is_finite() && !(1e-4..1e9).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

impl fmt::Display for StateReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at t = {} in mode '{}', q = {{", Num(self.t), self.mode)?;
        for (i, (n, v)) in self.q.iter().enumerate() {
            write!(f, "{}{n} = {}", if i > 0 { ", " } else { "" }, Num(*v))?;
        }
        write!(f, "}}, u = {{")?;
        for (i, (n, v)) in self.u.iter().enumerate() {
            write!(f, "{}{n} = {}", if i > 0 { ", " } else { "" }, Num(*v))?;
        }
        write!(f, "}}")
    }
}

/// Failures of [`simulate`](crate::simulate()).
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// NaN/inf in `what` (`"state"`, `"derivative"`).
    NonFinite {
        what: &'static str,
        at: StateReport,
    },
    StepSizeUnderflow {
        h: f64,
        at: StateReport,
    },
    TooManySteps {
        steps: usize,
        at: StateReport,
    },
    Reaction {
        error: ReactionError,
        at: StateReport,
    },
    /// The projection onto the constraint manifold after a step failed.
    Projection {
        error: ProjectionError,
        at: StateReport,
    },
    /// A release after which no mode is consistent: without the contact its gap closes at once
    /// (`gap_accel < 0`), and no mode keeping part of it has its conditions hold
    /// (`simulate/release.rs`).
    InadmissibleRelease {
        contact: &'static str,
        target: &'static str,
        gap_accel: f64,
        at: StateReport,
    },
    /// The constraints became (nearly) dependent along the motion, and the reaction solve at an
    /// accepted state left the constraint accelerations wrong by `residual_rhs_rel` of themselves
    /// although its backward error is `backward`: `λ` amplified by the near-dependence.
    SingularConfiguration {
        residual_rhs_rel: f64,
        backward: f64,
        rank: usize,
        rank_at_start: usize,
        rows: usize,
        at: StateReport,
    },
    /// The declared reactions of `contact` cannot produce the constraint force it exerts: their
    /// best fit leaves `residual` of it (relative) at a checked state, above `tol`
    /// ([`ForceOptions::fit_tol_rel`](crate::contact::ForceOptions)); `at` or `direction` is wrong
    /// there.
    ReactionFit {
        contact: &'static str,
        residual: f64,
        tol: f64,
        at: StateReport,
    },
    /// No set of the contacts at zero gap gives an admissible impact at the closure of
    /// `contact` (`reason` says why the last candidate failed), or the mode it leads to was not
    /// generated.
    Impact {
        contact: &'static str,
        reason: String,
        at: StateReport,
    },
    /// A constraint residual beyond the bound the run's tolerances allow (`simulate/drift.rs`):
    /// the motion left the constraint manifold. `level` is `"position"` (`φ`) or `"velocity"`
    /// (`r`).
    Drift {
        level: &'static str,
        constraint: &'static str,
        residual: f64,
        bound: f64,
        at: StateReport,
    },
    /// The gap of `contact`, not active in the mode, is `gap`, below `−margin` (the run's noise),
    /// and no impact took it: the contact passes through where it should act (it started so, or
    /// its closure was not seen).
    Penetration {
        contact: &'static str,
        gap: f64,
        margin: f64,
        at: StateReport,
    },
    /// The coordinate or velocity `name` grew to `value`, beyond `bound`: `limit` times what the
    /// motion at the run's start explains (`simulate/growth.rs`).
    BlowUp {
        name: &'static str,
        value: f64,
        bound: f64,
        limit: f64,
        at: StateReport,
    },
    Init(InitError),
    InvalidInput(String),
}

impl SimError {
    /// The state the run failed at; `None` for a failure before the run started (its input,
    /// its initial values).
    pub fn state(&self) -> Option<&StateReport> {
        match self {
            SimError::NonFinite { at, .. }
            | SimError::StepSizeUnderflow { at, .. }
            | SimError::TooManySteps { at, .. }
            | SimError::Reaction { at, .. }
            | SimError::Projection { at, .. }
            | SimError::InadmissibleRelease { at, .. }
            | SimError::SingularConfiguration { at, .. }
            | SimError::ReactionFit { at, .. }
            | SimError::Impact { at, .. }
            | SimError::Drift { at, .. }
            | SimError::Penetration { at, .. }
            | SimError::BlowUp { at, .. } => Some(at),
            SimError::Init(_) | SimError::InvalidInput(_) => None,
        }
    }

    /// A short name of the kind of failure (`too_many_steps`, `init`, …): a sweep's `status`.
    pub fn class(&self) -> &'static str {
        match self {
            SimError::NonFinite { .. } => "non_finite",
            SimError::StepSizeUnderflow { .. } => "step_size_underflow",
            SimError::TooManySteps { .. } => "too_many_steps",
            SimError::Reaction { .. } => "reaction",
            SimError::Projection { .. } => "projection",
            SimError::InadmissibleRelease { .. } => "inadmissible_release",
            SimError::SingularConfiguration { .. } => "singular_configuration",
            SimError::ReactionFit { .. } => "reaction_fit",
            SimError::Impact { .. } => "impact",
            SimError::Drift { .. } => "drift",
            SimError::BlowUp { .. } => "blow_up",
            SimError::Penetration { .. } => "penetration",
            SimError::Init(_) => "init",
            SimError::InvalidInput(_) => "invalid_input",
        }
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::NonFinite { what, at } => write!(f, "non-finite {what} {at}"),
            SimError::StepSizeUnderflow { h, at } => write!(f, "step size underflow (h = {h:e}) {at}"),
            SimError::TooManySteps { steps, at } => write!(f, "too many steps ({steps}) {at}"),
            SimError::Reaction { error, at } => write!(f, "{error} {at}"),
            SimError::Projection { error, at } => write!(f, "{error} {at}"),
            SimError::ReactionFit { contact, residual, tol, at } => write!(
                f,
                "the declared reactions of contact {contact} cannot produce the constraint force: residual {residual:.1e} \
                 (relative, tolerance {tol:e}); check `at` (the velocity of the point the force acts at) and `direction` {at}"
            ),
            SimError::InadmissibleRelease { contact, target, gap_accel, at } => write!(
                f,
                "the release of contact {contact} is not admissible: in mode '{target}' its gap would close at once \
                 (gap acceleration {gap_accel:e}), and no mode keeping part of the contact has its unilateral conditions hold {at}"
            ),
            SimError::SingularConfiguration { residual_rhs_rel, backward, rank, rank_at_start, rows, at } => write!(
                f,
                "the motion reached a singular configuration of the constraints: the constraint accelerations are wrong by \
                 {residual_rhs_rel:.3e} of themselves (backward error {backward:.1e}: the reaction is amplified by nearly dependent rows), \
                 rank of A {rank} of {rows} rows, {rank_at_start} at the start of the mode; the method cannot carry the motion through \
                 this configuration (try the method dop853, or dopri5 with projection as the stabilization, or a smaller rtol) {at}"
            ),
            SimError::Impact { contact, reason, at } => {
                write!(f, "no admissible impact at the closure of contact {contact}: {reason} {at}")
            }
            SimError::Drift { level, constraint, residual, bound, at } => write!(
                f,
                "the motion left the constraint manifold: the {level} residual of constraint {constraint} is {residual:.3e}, \
                 beyond the {bound:.3e} the tolerances allow (a diverging integration, or a tolerance too loose for this \
                 motion: try a smaller rtol, or projection as the stabilization) {at}"
            ),
            SimError::Penetration { contact, gap, margin, at } => write!(
                f,
                "contact {contact} penetrates without an impact: its gap is {gap:.3e}, below -{margin:.1e} (the run's \
                 noise), in a mode where the contact is not active (an initial state inside the contact: start in a mode \
                 that holds it, or move the initial values) {at}"
            ),
            SimError::BlowUp { name, value, bound, limit, at } => write!(
                f,
                "the state blew up: {name} = {value:.3e}, beyond {bound:.3e} ({limit:e} times what the motion at the start \
                 explains; a diverging integration, or a tolerance too loose for a stiff system: try a smaller rtol or the \
                 method radau5; a motion that grows exponentially by design needs a larger growth limit) {at}"
            ),
            SimError::Init(e) => write!(f, "{e}"),
            SimError::InvalidInput(s) => write!(f, "invalid input: {s}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<InitError> for SimError {
    fn from(e: InitError) -> Self {
        SimError::Init(e)
    }
}
