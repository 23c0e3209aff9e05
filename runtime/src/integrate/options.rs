//! What a run asks of an integrator: the settings the methods share ([`IntegratorOptions`]),
//! their failures ([`IntegrateError`]), the checks of the input before the first step, and the
//! methods by name ([`Method`]).

use crate::defaults;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};
use std::fmt;

/// Settings shared by the integrators; a method reads the ones that apply to it (RK4 only `h0`,
/// `max_steps`). The defaults are those of [`crate::defaults`], the same as a run's
/// ([`SimOptions`](crate::SimOptions)); the step size control settings are Hairer's (`dopri5.f`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorOptions {
    /// Default [`defaults::RTOL`].
    pub rtol: f64,
    /// Default [`defaults::ATOL`].
    pub atol: f64,
    /// `Some((k, a))`: components `k..` have the absolute tolerance `a` instead of `atol` (a
    /// run's velocities, whose scale is not that of its coordinates). Default `None`.
    pub atol_tail: Option<(usize, f64)>,
    /// Initial step; `None` (default): Hairer's heuristic (`HINIT`).
    pub h0: Option<f64>,
    /// Largest step (default [`defaults::H_MAX`]: the whole interval).
    pub h_max: f64,
    /// Smallest allowed step; below it (or below round-off of `t`) [`IntegrateError::StepSizeUnderflow`].
    /// Default [`defaults::H_MIN`].
    pub h_min: f64,
    /// Attempted steps (accepted + rejected) before [`IntegrateError::TooManySteps`]. Default
    /// [`defaults::MAX_STEPS`].
    pub max_steps: usize,
    /// Safety factor on the step size prediction. Default [`defaults::SAFETY`].
    pub safety: f64,
    /// Step size ratio limits `h_new / h ∈ [fac_min, fac_max]`. Defaults [`defaults::FAC_MIN`],
    /// [`defaults::FAC_MAX`].
    pub fac_min: f64,
    pub fac_max: f64,
    /// PI control exponent (Hairer's `BETA`, default [`defaults::BETA`]); 0 gives the classical I
    /// controller.
    pub beta: f64,
    /// `false`: take steps of exactly `h0` (the last one shortened) without error control; for
    /// order tests and reference runs. RK4 is always fixed-step. Default `true`.
    pub adaptive: bool,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        Self {
            rtol: defaults::RTOL,
            atol: defaults::ATOL,
            atol_tail: None,
            h0: None,
            h_max: defaults::H_MAX,
            h_min: defaults::H_MIN,
            max_steps: defaults::MAX_STEPS,
            safety: defaults::SAFETY,
            fac_min: defaults::FAC_MIN,
            fac_max: defaults::FAC_MAX,
            beta: defaults::BETA,
            adaptive: true,
        }
    }
}

impl IntegratorOptions {
    /// Adaptive with the given tolerances, other settings default.
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Self { rtol, atol, ..Self::default() }
    }
    /// The absolute tolerance of component `i`.
    pub fn atol_of(&self, i: usize) -> f64 {
        match self.atol_tail {
            Some((k, a)) if i >= k => a,
            _ => self.atol,
        }
    }

    /// Fixed steps of size `h`.
    pub fn fixed_step(h: f64) -> Self {
        Self { h0: Some(h), adaptive: false, ..Self::default() }
    }
}

/// Failures; `E` is the error type of the right-hand side.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegrateError<E> {
    /// The right-hand side failed.
    Rhs(E),
    /// The step size became smaller than `h_min` or than the round-off of `t`.
    StepSizeUnderflow { t: f64, h: f64 },
    /// `max_steps` attempted steps without reaching the end.
    TooManySteps { t: f64, steps: usize },
    /// The state became NaN/inf with a fixed step (adaptive mode rejects such steps instead).
    NonFinite { t: f64 },
    /// Bad arguments (non-finite or backward interval or initial state, non-positive tolerances,
    /// step size control settings out of range).
    InvalidInput(&'static str),
}

impl<E: fmt::Display> fmt::Display for IntegrateError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::Rhs(e) => write!(f, "{e}"),
            IntegrateError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} (h = {h:e})")
            }
            IntegrateError::TooManySteps { t, steps } => {
                write!(f, "too many steps ({steps}) at t = {t}")
            }
            IntegrateError::NonFinite { t } => write!(f, "non-finite state at t = {t}"),
            IntegrateError::InvalidInput(s) => write!(f, "invalid input: {s}"),
        }
    }
}

impl<E: fmt::Debug + fmt::Display> std::error::Error for IntegrateError<E> {}

/// The checks every integrator makes before its first step: a finite interval forward in time,
/// a finite initial state and, with step size control (`controlled`), settings under which it
/// makes sense (the controllers' `f64::clamp` between `1/fac_max` and `1/fac_min` panics on
/// inverted or NaN bounds). Each method then checks what is its own: tolerances, initial step.
pub(crate) fn check_input<X: Dim>(
    opt: &IntegratorOptions,
    controlled: bool,
    t0: f64,
    t_end: f64,
    x0: &OVector<f64, X>,
) -> Result<(), &'static str>
where
    DefaultAllocator: Allocator<X>,
{
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err("need finite t0 <= t_end");
    }
    if controlled
        && !(opt.safety > 0.0
            && opt.fac_min > 0.0
            && opt.fac_min <= 1.0
            && opt.fac_max >= 1.0
            && opt.beta >= 0.0)
    {
        return Err("step size control: need safety > 0, 0 < fac_min <= 1 <= fac_max, beta >= 0");
    }
    if !x0.iter().all(|v| v.is_finite()) {
        return Err("non-finite initial state");
    }
    Ok(())
}

/// The integration methods, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    Rk4,
    Dopri5,
    Dop853,
    Radau5,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::Rk4, Method::Dopri5, Method::Dop853, Method::Radau5];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Dop853 => "dop853",
            Method::Radau5 => "radau5",
        }
    }

    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Order of the solution (of the error estimator's higher-order formula).
    pub fn order(self) -> u32 {
        match self {
            Method::Rk4 => 4,
            Method::Dopri5 => 5,
            Method::Dop853 => 8,
            Method::Radau5 => 5,
        }
    }

    /// Whether the method controls its step size by an error estimate (RK4 does not: it takes
    /// steps of [`IntegratorOptions::h0`]).
    pub fn adaptive(self) -> bool {
        !matches!(self, Method::Rk4)
    }

    /// Whether the method is implicit (for stiff systems).
    pub fn implicit(self) -> bool {
        matches!(self, Method::Radau5)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
