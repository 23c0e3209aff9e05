//! `mechgen work-precision MODEL [options]`: its options, checked for form, for
//! [`mechgen_studies::work_precision`], which runs it.

use super::values::{out_dir, positive_item, repeats, tol_item, ReferenceName, Trimmed};
use crate::values::{
    count_within, gains, positive, set, stabilization, value, Gains, MethodName, StabilizationName,
};
use clap::builder::EnumValueParser;
use clap::{ArgAction, Args};
use mechgen_driver::{emit, CliError};
use mechgen_runtime::{Method, Stabilization};
use mechgen_studies::work_precision::{
    work_precision, Reference, WorkPrecisionArgs, DEFAULT_REPEATS, DEFAULT_T_END,
};
use std::path::PathBuf;

pub(crate) const WORK_PRECISION_LONG_ABOUT: &str = "\
Error against cost of the integrators on one model: every method at every tolerance (or
step size, for rk4) runs from the consistent initial state to --t-end; its final state is
compared with a reference solution's and its simulate call is timed.";

const WORK_PRECISION_AFTER_HELP: &str = "\
The error is the max-norm over the components of (q, u) at t_end of |x - x_ref| / max(1, |x_ref|)
(relative for components larger than 1, absolute for the others). Residuals: the largest |phi|
(position) and |r| (velocity) over the accepted steps. A run that fails (too many steps, at most
1e6 per run; step-size underflow; ...) is a row with status 'failed' and its message.

Files in DIR, with STEM = MODEL or MODEL-MODE (with --mode), each written under a temporary name
and renamed:
  STEM.csv             method, tol, h, error, max_position_residual, max_velocity_residual,
                       rhs_evals, steps, rejected, wall_median_s, status, message
  STEM.svg, STEM.png   error against median wall time, log-log, one line per method
  STEM-evals.svg/.png  error against right-hand side evaluations
  STEM-long.csv        with --long: method, tol, h, t, energy_error (if the model has an
                       energy), position_residual, velocity_residual
  STEM-long.svg/.png   with --long: energy error and residuals against t, log y

Progress goes to stderr when it is a terminal; the table of results and the files written to
stdout. Exit codes: 0 success (also with failed rows), 1 the reference run failed or a file
could not be written, 2 bad input.";

/// `mechgen work-precision`, as clap parses it.
#[derive(Args, Debug)]
#[command(after_help = WORK_PRECISION_AFTER_HELP)]
pub(crate) struct WorkPrecisionCli {
    /// A compiled model's name (see 'mechgen list') or the path of a .toml model file, which runs
    /// on the interpreted backend
    model: String,
    /// Set of active constraints [default: the model's default mode]
    #[arg(long, value_name = "NAME", value_parser = value, allow_hyphen_values = true)]
    mode: Option<String>,
    /// Integrators, comma-separated, each run once [default: dopri5,dop853,radau5, and rk4 when
    /// --steps is given]
    #[arg(long, value_name = "M1,M2,..", value_delimiter = ',', action = ArgAction::Set,
          value_parser = Trimmed(EnumValueParser::<MethodName>::new()))]
    methods: Option<Vec<MethodName>>,
    /// Tolerances of the adaptive methods, rtol = atol = T, each at least ten machine epsilons
    /// (about 2.2e-15) [default: 1e-3,1e-4,..,1e-10]
    #[arg(long, value_name = "T1,T2,..", value_delimiter = ',', action = ArgAction::Set,
          value_parser = tol_item, allow_hyphen_values = true)]
    tols: Option<Vec<f64>>,
    /// Step sizes of rk4, each > 0, at most 1e7 steps [default: T/1e2,T/1e3,T/1e4,T/1e5 for
    /// --t-end T, when rk4 is among --methods]
    #[arg(long, value_name = "H1,H2,..", value_delimiter = ',', action = ArgAction::Set,
          value_parser = positive_item, allow_hyphen_values = true)]
    steps: Option<Vec<f64>>,
    /// End time, > 0
    #[arg(long, value_name = "T", default_value_t = DEFAULT_T_END,
          value_parser = positive, allow_hyphen_values = true)]
    t_end: f64,
    /// Timed runs per point, >= 1; the median wall time is reported
    #[arg(long, value_name = "N", default_value_t = DEFAULT_REPEATS, value_parser = repeats,
          allow_hyphen_values = true)]
    repeats: usize,
    /// Where the reference solution comes from
    #[arg(long, value_name = "R", value_enum, default_value_t = ReferenceName::Dop853)]
    reference: ReferenceName,
    /// How drift off the constraint manifold is controlled, in every run but the reference
    /// [default: auto]
    #[arg(long, value_name = "S", value_enum)]
    stabilization: Option<StabilizationName>,
    /// Baumgarte gains alpha = A and beta = B, > 0 (B = A if left out); implies --stabilization
    /// baumgarte
    #[arg(long, value_name = "A[,B]", value_parser = gains, allow_hyphen_values = true)]
    baumgarte: Option<Gains>,
    /// Set a parameter of the model by name (repeatable; a later one wins)
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = set, allow_hyphen_values = true)]
    sets: Vec<(String, f64)>,
    /// Where the files go [default: out/work-precision/STEM]
    #[arg(long, value_name = "DIR", value_parser = out_dir,
          allow_hyphen_values = true)]
    out: Option<PathBuf>,
    /// Also one run per method to T_LONG at its middle tolerance (step size), sampling the energy
    /// error |E(t) - E(0)| (if the model has an output 'energy') and the constraint residuals
    /// against time
    #[arg(long, value_name = "T_LONG", value_parser = positive, allow_hyphen_values = true)]
    long: Option<f64>,
}

impl WorkPrecisionCli {
    pub(crate) fn resolve(self) -> Result<WorkPrecisionArgs, CliError> {
        let methods = self.methods.map(|names| {
            let mut methods: Vec<Method> = Vec::new();
            for m in names.into_iter().map(Method::from) {
                // A method named twice is run once.
                if !methods.contains(&m) {
                    methods.push(m);
                }
            }
            methods
        });
        let wp = WorkPrecisionArgs {
            mode: self.mode,
            methods,
            tols: self.tols,
            steps: self.steps,
            t_end: self.t_end,
            repeats: self.repeats,
            reference: match self.reference {
                ReferenceName::Dop853 => Reference::Dop853,
                ReferenceName::Analytic => Reference::Analytic,
            },
            // Without --stabilization the sweep has always run with the runtime's default, auto.
            stabilization: stabilization(
                self.stabilization,
                self.baumgarte,
                Stabilization::default(),
            )?,
            sets: self.sets,
            out: self.out,
            long: self.long,
            ..WorkPrecisionArgs::new(&self.model)
        };
        for &h in wp.steps.iter().flatten() {
            count_within("--steps", h, wp.t_end.max(wp.long.unwrap_or(0.0)), "fixed steps")?;
        }
        Ok(wp)
    }
}

/// Runs the study and prints its table.
pub fn execute(args: &WorkPrecisionArgs) -> Result<(), CliError> {
    emit(&work_precision(args)?)
}
