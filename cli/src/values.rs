//! What one value on the command line must be, shared by the commands: the value parsers (a
//! positive number, a tolerance `f64` can reach, an output directory that is not a file), the
//! names of the integrators and stabilizations, and the limits that keep a command from running
//! into what cannot work (more CSV rows or fixed steps than [`MAX_COUNT`]).
//!
//! As before clap, an option's value may begin with `-` but not with `--` (`allow_hyphen_values`
//! and [`value`]): `--atol -1e-9` meets the range check (clap's own negative numbers leave out
//! `-1e-9`), `--csv -x.csv` is a file, `--csv --json` a missing value.

use clap::ValueEnum;
use mechgen_driver::CliError;
use mechgen_runtime::projection::ProjectionOptions;
use mechgen_runtime::{Method, Stabilization};
use std::path::PathBuf;

/// Gain `α = β` of `--stabilization baumgarte` without `--baumgarte`, 1/time: the residuals then
/// decay like `e^(−10 t)`, faster than the motion of the unit-sized models (pendulum period ≈ 2)
/// while the eigenvalue −10 stays far inside the stability region of the explicit methods at
/// their usual step sizes.
pub const DEFAULT_BAUMGARTE_GAIN: f64 = 10.0;

/// The smallest `--rtol` (`--tols`) accepted: ten machine epsilons. Below it no integrator can
/// meet the tolerance in `f64` arithmetic, and a run would only fail at its first step.
pub const MIN_RTOL: f64 = 10.0 * f64::EPSILON;

/// The most CSV rows (`--sample`) and fixed steps (rk4's `--dt`, work-precision's `--steps`) a
/// command takes, refused up front rather than run into: 10 million (a CSV of about 2 GB for the
/// sphere; the runtime's own step cap, `SimOptions::max_steps`, is the same).
pub const MAX_COUNT: f64 = 1e7;

/// Integrators of `--method` and `--methods`: [`Method::ALL`] by their names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum MethodName {
    /// Classical Runge-Kutta of order 4, fixed step
    #[value(name = "rk4")]
    Rk4,
    /// Dormand-Prince 5(4), adaptive
    #[value(name = "dopri5")]
    Dopri5,
    /// Dormand-Prince 8(5,3), adaptive
    #[value(name = "dop853")]
    Dop853,
    /// Radau IIA of order 5, implicit, adaptive: for stiff models
    #[value(name = "radau5")]
    Radau5,
}

impl From<MethodName> for Method {
    fn from(m: MethodName) -> Self {
        match m {
            MethodName::Rk4 => Method::Rk4,
            MethodName::Dopri5 => Method::Dopri5,
            MethodName::Dop853 => Method::Dop853,
            MethodName::Radau5 => Method::Radau5,
        }
    }
}

/// `--stabilization`: [`Stabilization::NAMES`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum StabilizationName {
    /// As none, except that an accepted state is projected (as with projection) where the reaction
    /// solve shows the drift amplified, near a singular configuration
    Auto,
    /// The drift is only tracked (and reported)
    None,
    /// A u' = b - 2 alpha r - beta^2 phi, gains from --baumgarte (default 10)
    Baumgarte,
    /// The state projected onto phi = 0 and r = 0 after every accepted step, least change in the
    /// M metric
    Projection,
}

/// `--baumgarte ALPHA[,BETA]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Gains {
    pub(crate) alpha: f64,
    pub(crate) beta: f64,
}

/// `--stabilization NAME` and `--baumgarte ALPHA[,BETA]` as one [`Stabilization`]: the named
/// method with its default settings, `--baumgarte` alone implying baumgarte; `default` without
/// either.
pub(crate) fn stabilization(
    named: Option<StabilizationName>,
    gains: Option<Gains>,
    default: Stabilization,
) -> Result<Stabilization, CliError> {
    match (named, gains) {
        (None, None) => Ok(default),
        (Some(StabilizationName::Auto), None) => Ok(Stabilization::Auto),
        (Some(StabilizationName::None), None) => Ok(Stabilization::None),
        (Some(StabilizationName::Baumgarte), None) => {
            Ok(Stabilization::baumgarte(DEFAULT_BAUMGARTE_GAIN))
        }
        (Some(StabilizationName::Projection), None) => {
            Ok(Stabilization::Projection(ProjectionOptions::default()))
        }
        (None | Some(StabilizationName::Baumgarte), Some(Gains { alpha, beta })) => {
            Ok(Stabilization::Baumgarte { alpha, beta })
        }
        (Some(other), Some(_)) => Err(CliError::usage(format!(
            "--baumgarte gives the gains of --stabilization baumgarte, not of '{}'; drop one of \
             the two",
            other.to_possible_value().map_or_else(String::new, |v| v.get_name().to_string())
        ))),
    }
}

/// The value of an option: anything but another option. A value may begin with one `-` (`-1e-9`,
/// `-` for standard input, a file `-x.csv`), not with `--`: `--csv --json` is `--csv` without its
/// value.
pub(crate) fn value(s: &str) -> Result<String, String> {
    if s.starts_with("--") {
        return Err("expected a value, not an option".into());
    }
    Ok(s.to_string())
}

/// A finite number.
pub(crate) fn number(s: &str) -> Result<f64, String> {
    value(s)?;
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("expected a finite number".into()),
        Err(_) => Err("expected a number".into()),
    }
}

/// A number `> 0`.
pub(crate) fn positive(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x <= 0.0 {
        return Err("must be > 0".into());
    }
    Ok(x)
}

/// A number `>= 0`.
pub(crate) fn non_negative(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x < 0.0 {
        return Err("must be >= 0".into());
    }
    Ok(x)
}

/// `--growth-limit`: a number `>= 1`, or `inf` (no blow-up check).
pub(crate) fn growth_limit(s: &str) -> Result<f64, String> {
    value(s)?;
    if s == "inf" {
        return Ok(f64::INFINITY);
    }
    let g = number(s)?;
    if g < 1.0 {
        return Err("must be >= 1 (or inf: no blow-up check)".into());
    }
    Ok(g)
}

/// `run --t-end`: `> 0`.
pub(crate) fn t_end(s: &str) -> Result<f64, String> {
    let t = number(s)?;
    if t <= 0.0 {
        return Err("must be > 0 (the run starts at t = 0)".into());
    }
    Ok(t)
}

/// A relative tolerance: `> 0` and at least [`MIN_RTOL`].
pub(crate) fn rtol(s: &str) -> Result<f64, String> {
    let rtol = positive(s)?;
    if rtol < MIN_RTOL {
        return Err(format!(
            "below what f64 arithmetic can reach; use at least {MIN_RTOL:e} (ten machine \
             epsilons)"
        ));
    }
    Ok(rtol)
}

/// `ALPHA` or `ALPHA,BETA`: positive finite gains, `BETA = ALPHA` if left out.
pub(crate) fn gains(v: &str) -> Result<Gains, String> {
    let gain = |s: &str| -> Result<f64, String> {
        let g = number(s.trim())?;
        if g <= 0.0 {
            return Err(format!("gains must be > 0, got {g}"));
        }
        Ok(g)
    };
    Ok(match v.split_once(',') {
        Some((a, b)) => Gains { alpha: gain(a)?, beta: gain(b)? },
        None => {
            let a = gain(v)?;
            Gains { alpha: a, beta: a }
        }
    })
}

/// `--set NAME=VALUE`.
pub(crate) fn set(v: &str) -> Result<(String, f64), String> {
    value(v)?;
    let Some((name, value)) = v.split_once('=').filter(|(n, _)| !n.trim().is_empty()) else {
        return Err("needs NAME=VALUE".into());
    };
    let name = name.trim();
    let x = number(value.trim()).map_err(|e| format!("{name}: {e}"))?;
    Ok((name.to_string(), x))
}

/// `--csv FILE`: not empty.
pub(crate) fn csv_path(v: &str) -> Result<PathBuf, String> {
    value(v)?;
    if v.is_empty() {
        return Err("needs a file name".into());
    }
    Ok(PathBuf::from(v))
}

/// `span / step` within [`MAX_COUNT`], or a usage error naming `what` (`"--sample"`, `"--dt"`).
pub(crate) fn count_within(what: &str, step: f64, span: f64, unit: &str) -> Result<(), CliError> {
    let count = span / step;
    if count > MAX_COUNT {
        return Err(CliError::usage(format!(
            "{what} {step:e} over t = 0 .. {span} means {count:.1e} {unit}; at most \
             {MAX_COUNT:.0e} (raise {what} or shorten the run)"
        )));
    }
    Ok(())
}
