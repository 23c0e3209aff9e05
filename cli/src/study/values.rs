//! What one value of a study command must be (the command line's shared value parsers are in
//! [`crate::values`]): comma-separated lists of tolerances and step sizes, methods read trimmed,
//! repeats, seconds, an output directory, the reference of work-precision.

use crate::values::{number, positive, rtol, value};
use clap::builder::{PossibleValue, TypedValueParser};
use clap::ValueEnum;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The longest `bench --seconds`: an hour per measurement.
pub const MAX_BENCH_SECONDS: f64 = 3600.0;

/// `--reference`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum ReferenceName {
    /// DOP853 at rtol = atol = 1e-13 without stabilization, checked against DOP853 at 1e-12
    /// (their difference is printed: errors near it are not resolved)
    Dop853,
    /// A closed-form solution (no model has one yet)
    Analytic,
}

/// A value parser that trims the value before `P` reads it (`--methods 'dopri5, rk4'`), with
/// `P`'s possible values for the help and the completions.
#[derive(Clone)]
pub(crate) struct Trimmed<P>(pub(crate) P);

impl<P: TypedValueParser> TypedValueParser for Trimmed<P> {
    type Value = P::Value;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<Self::Value, clap::Error> {
        match value.to_str() {
            Some(s) => self.0.parse_ref(cmd, arg, OsStr::new(s.trim())),
            None => self.0.parse_ref(cmd, arg, value),
        }
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        self.0.possible_values()
    }
}

/// One item of a comma-separated list, trimmed; not empty.
pub(crate) fn item(s: &str) -> Result<&str, String> {
    match s.trim() {
        "" => Err("the list is comma-separated, without empty items".into()),
        s => Ok(s),
    }
}

/// An item of `--tols`.
pub(crate) fn tol_item(s: &str) -> Result<f64, String> {
    rtol(item(s)?)
}

/// An item of `--steps`.
pub(crate) fn positive_item(s: &str) -> Result<f64, String> {
    positive(item(s)?)
}

/// `--repeats`: a whole number `>= 1`.
pub(crate) fn repeats(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("needs a whole number >= 1".into()),
    }
}

/// `bench --seconds`: `> 0` and at most [`MAX_BENCH_SECONDS`].
pub(crate) fn seconds(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(v > 0.0 && v <= MAX_BENCH_SECONDS) {
        return Err(format!("must be > 0 and at most {MAX_BENCH_SECONDS} (an hour)"));
    }
    Ok(v)
}

/// An output directory that is not something else already (a file, a FIFO): the command would
/// fail after its work, when it writes.
pub(crate) fn out_dir(v: &str) -> Result<PathBuf, String> {
    value(v)?;
    if v.is_empty() {
        return Err("needs a directory".into());
    }
    let dir = Path::new(v);
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err("exists and is not a directory".into()),
        _ => Ok(dir.to_path_buf()),
    }
}
