//! What `mechgen work-precision` runs: its options ([`WorkPrecisionArgs`]), and the settings
//! (a method at a tolerance or step size) of the sweep and of the long runs ([`plan`]).

use mechgen_driver::CliError;
use mechgen_runtime::{Method, SimOptions, Stabilization};
use std::path::PathBuf;

/// `--t-end` default.
pub const DEFAULT_T_END: f64 = 10.0;
/// `--repeats` default.
pub const DEFAULT_REPEATS: usize = 5;

/// Where the reference solution comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reference {
    /// DOP853 at `rtol = atol = 1e-13` ([`REFERENCE_TOL`]).
    #[default]
    Dop853,
    /// A closed-form solution of the model.
    Analytic,
}

/// The options of `mechgen work-precision`, parsed and checked for form.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkPrecisionArgs {
    pub model: String,
    /// `None`: the model's default mode.
    pub mode: Option<String>,
    /// `None`: dopri5, dop853, radau5, and rk4 when `steps` is given.
    pub methods: Option<Vec<Method>>,
    /// `None`: [`DEFAULT_TOLS`] (1e-3 … 1e-10 by decades).
    pub tols: Option<Vec<f64>>,
    /// `None`: [`DEFAULT_STEP_FRACTIONS`] of `t_end` (100 to 100 000 RK4 steps).
    pub steps: Option<Vec<f64>>,
    pub t_end: f64,
    pub repeats: usize,
    pub reference: Reference,
    pub stabilization: Stabilization,
    pub sets: Vec<(String, f64)>,
    /// `None`: `out/work-precision/<stem>`.
    pub out: Option<PathBuf>,
    pub long: Option<f64>,
}

impl WorkPrecisionArgs {
    pub fn new(model: &str) -> Self {
        Self {
            model: model.to_string(),
            mode: None,
            methods: None,
            tols: None,
            steps: None,
            t_end: DEFAULT_T_END,
            repeats: DEFAULT_REPEATS,
            reference: Reference::Dop853,
            stabilization: Stabilization::None,
            sets: Vec::new(),
            out: None,
            long: None,
        }
    }
}

/// Tolerance (`rtol = atol`) of the DOP853 reference run.
pub const REFERENCE_TOL: f64 = 1e-13;
/// Tolerance of the second DOP853 run that checks the reference: how far it lies from the
/// reference estimates the error of the reference itself (an upper estimate: the reference is the
/// tighter run), below which the errors of the sweep are not resolved.
pub const REFERENCE_CHECK_TOL: f64 = 1e-12;
/// `--tols` default: 1e-3 … 1e-10 by decades.
pub const DEFAULT_TOLS: [f64; 8] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
/// `--steps` default, as fractions of `t_end`: 100 to 100 000 RK4 steps.
pub const DEFAULT_STEP_FRACTIONS: [f64; 4] = [1e-2, 1e-3, 1e-4, 1e-5];
/// Attempted steps allowed per sweep run: far more than any tolerance of the list needs on a
/// non-stiff model, and a stiff case that an explicit method cannot do fails in seconds rather
/// than after `SimOptions`' ten million.
pub const SWEEP_MAX_STEPS: usize = 1_000_000;
/// Samples of a `--long` trace (at least this spacing between them, plus the end).
pub const LONG_SAMPLES: usize = 1000;

/// What sets the accuracy of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Accuracy {
    /// `rtol = atol = tol` of an adaptive method.
    Tol(f64),
    /// The fixed step of RK4.
    Step(f64),
}

/// One run of the sweep: a method at a tolerance or step size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub method: Method,
    pub accuracy: Accuracy,
}

impl Setting {
    /// `base` with this method and accuracy.
    pub(super) fn options(&self, base: &SimOptions) -> SimOptions {
        match self.accuracy {
            Accuracy::Tol(tol) => {
                SimOptions { method: self.method, rtol: tol, atol: tol, dt: None, ..*base }
            }
            Accuracy::Step(h) => SimOptions { method: self.method, dt: Some(h), ..*base },
        }
    }

    pub(super) fn tol(&self) -> Option<f64> {
        match self.accuracy {
            Accuracy::Tol(t) => Some(t),
            Accuracy::Step(_) => None,
        }
    }

    pub(super) fn h(&self) -> Option<f64> {
        match self.accuracy {
            Accuracy::Step(h) => Some(h),
            Accuracy::Tol(_) => None,
        }
    }

    /// `tol 1e-6` or `h 0.01`.
    pub(super) fn accuracy_text(&self) -> String {
        match self.accuracy {
            Accuracy::Tol(t) => format!("tol {t:e}"),
            Accuracy::Step(h) => format!("h {h}"),
        }
    }
}

/// The runs to do: the sweep, and with `--long` one setting per method.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Plan {
    pub(super) sweep: Vec<Setting>,
    pub(super) long: Vec<Setting>,
}

/// The methods, tolerances and step sizes of `args`, checked against each other.
pub(super) fn plan(args: &WorkPrecisionArgs) -> Result<Plan, CliError> {
    let methods = match &args.methods {
        Some(m) => m.clone(),
        None => {
            let mut m = vec![Method::Dopri5, Method::Dop853, Method::Radau5];
            if args.steps.is_some() {
                m.push(Method::Rk4);
            }
            m
        }
    };
    let fixed = methods.iter().any(|m| !m.adaptive());
    let adaptive = methods.iter().any(|m| m.adaptive());
    if args.steps.is_some() && !fixed {
        return Err(CliError::usage("--steps gives the step sizes of rk4, which is not among --methods; add it (e.g. --methods dopri5,rk4)"));
    }
    if args.tols.is_some() && !adaptive {
        return Err(CliError::usage(
            "--tols gives the tolerances of the adaptive methods, and --methods has none; add one (dopri5, dop853, radau5)",
        ));
    }
    let tols = args.tols.clone().unwrap_or_else(|| DEFAULT_TOLS.to_vec());
    let steps = args
        .steps
        .clone()
        .unwrap_or_else(|| DEFAULT_STEP_FRACTIONS.iter().map(|f| f * args.t_end).collect());
    let settings = |m: Method| -> Vec<Setting> {
        if m.adaptive() {
            tols.iter().map(|&t| Setting { method: m, accuracy: Accuracy::Tol(t) }).collect()
        } else {
            steps.iter().map(|&h| Setting { method: m, accuracy: Accuracy::Step(h) }).collect()
        }
    };
    let sweep: Vec<Setting> = methods.iter().flat_map(|&m| settings(m)).collect();
    let long = match args.long {
        Some(_) => methods
            .iter()
            .filter_map(|&m| {
                let s = settings(m);
                s.get(s.len() / 2).copied()
            })
            .collect(),
        None => Vec::new(),
    };
    Ok(Plan { sweep, long })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_defaults_and_conflicts() {
        let mut a = WorkPrecisionArgs::new("pendulum");
        let p = plan(&a).unwrap();
        assert_eq!(p.sweep.len(), 3 * DEFAULT_TOLS.len());
        assert!(p.long.is_empty());
        a.steps = Some(vec![0.01, 0.001]);
        a.long = Some(100.0);
        let p = plan(&a).unwrap();
        assert_eq!(p.sweep.len(), 3 * DEFAULT_TOLS.len() + 2);
        assert_eq!(p.long.len(), 4);
        assert_eq!(p.long[0], Setting { method: Method::Dopri5, accuracy: Accuracy::Tol(1e-7) });
        assert_eq!(p.long[3], Setting { method: Method::Rk4, accuracy: Accuracy::Step(0.001) });
        // rk4 alone: the default steps, scaled to t_end.
        let mut b = WorkPrecisionArgs::new("pendulum");
        b.methods = Some(vec![Method::Rk4]);
        b.t_end = 2.0;
        let hs: Vec<f64> = plan(&b).unwrap().sweep.iter().filter_map(|s| s.h()).collect();
        assert_eq!(hs, [2e-2, 2e-3, 2e-4, 2e-5]);
        b.tols = Some(vec![1e-3]);
        assert_eq!(plan(&b).unwrap_err().code, 2);
        let mut c = WorkPrecisionArgs::new("pendulum");
        c.methods = Some(vec![Method::Dopri5]);
        c.steps = Some(vec![0.1]);
        assert_eq!(plan(&c).unwrap_err().code, 2);
    }
}
