//! The options of `mechgen run`, as clap parses them ([`RunCli`]) and as the run takes them
//! ([`RunArgs`]), with the settings of a simulation that `mechgen sweep` shares ([`SimCli`]).
//! What one value must be is checked by its value parser ([`crate::values`]); what options mean
//! together (rk4 needs `--dt`, `--sample` needs `--csv`, the number of rows) by `resolve`.

use crate::values::{
    count_within, csv_path, gains, growth_limit, non_negative, positive, rtol, set, stabilization,
    t_end, value, Gains, MethodName, StabilizationName, MIN_RTOL,
};
use clap::{Args, ValueEnum};
use mechgen_driver::models::Backend;
use mechgen_driver::{model_file, CliError};
use mechgen_runtime::{Method, Stabilization};
use std::path::PathBuf;

/// The model run by `mechgen` without arguments.
pub const DEFAULT_MODEL: &str = "sphere_skew_lines";
/// `run --t-end` without the option.
pub const DEFAULT_T_END: f64 = 10.0;
/// `run --rtol` without the option: the runtime's default.
pub const DEFAULT_RTOL: f64 = mechgen_runtime::defaults::RTOL;
/// `run --atol` without the option: the runtime's default.
pub const DEFAULT_ATOL: f64 = mechgen_runtime::defaults::ATOL;

/// `--backend`: where the model is evaluated ([`Backend`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum BackendName {
    /// The compiled model (the default for a compiled model's name)
    Generated,
    /// The model's file, evaluated at run time (refused if it changed since the build); the
    /// only backend of a model file
    Interpreted,
}

impl From<BackendName> for Backend {
    fn from(b: BackendName) -> Self {
        match b {
            BackendName::Generated => Backend::Generated,
            BackendName::Interpreted => Backend::Interpreted,
        }
    }
}

/// The options of `mechgen run`, parsed and checked for form (not yet against the model).
#[derive(Clone, Debug, PartialEq)]
pub struct RunArgs {
    pub model: String,
    /// `None`: the model's default mode.
    pub mode: Option<String>,
    pub t_end: f64,
    pub method: Method,
    pub rtol: f64,
    pub atol: f64,
    /// Initial step of the adaptive methods, the fixed step of RK4 (which requires it).
    pub dt: Option<f64>,
    pub stabilization: Stabilization,
    /// `--set NAME=VALUE`, in command-line order (a later one wins).
    pub sets: Vec<(String, f64)>,
    pub backend: Backend,
    pub no_switch: bool,
    /// `--capture-velocity V`: closures approaching slower than this are captured.
    pub capture_velocity: Option<f64>,
    /// `--growth-limit G`: the blow-up check's factor (`SimOptions::growth_limit`).
    pub growth_limit: f64,
    pub csv: Option<PathBuf>,
    pub sample: Option<f64>,
    pub json: bool,
}

impl RunArgs {
    /// The defaults of docs/cli.md ("Run defaults") for `model`.
    pub fn new(model: &str) -> Self {
        Self {
            model: model.to_string(),
            mode: None,
            t_end: DEFAULT_T_END,
            method: Method::Dopri5,
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            dt: None,
            stabilization: Stabilization::Auto,
            sets: Vec::new(),
            backend: Backend::Generated,
            no_switch: false,
            capture_velocity: None,
            growth_limit: mechgen_runtime::defaults::GROWTH_LIMIT,
            csv: None,
            sample: None,
            json: false,
        }
    }
}

/// The long help of `mechgen run`.
pub(crate) const RUN_LONG_ABOUT: &str = "\
Simulates a compiled model or a model file from its consistent initial state, with a choice of
integrator (rk4, dopri5, dop853, radau5) and of constraint stabilization (auto, none, baumgarte,
projection); prints a summary of the run (or --json) and can write its trajectory as CSV.";

macro_rules! exit_codes_run {
    () => {
        "Exit codes: 0 success, 1 simulation failure, 2 bad input."
    };
}

const RUN_AFTER_LONG_HELP: &str = concat!(
    "\
The summary reports, besides the final state: steps, rejected steps, right-hand side evaluations,
Jacobians and LU decompositions (radau5), projections, and the drift: the largest position and
velocity residuals over the run (JSON: drift.max, also max_constraint_residual) and at its end
(drift.final).

What a run certifies (exit 1, after the summary or with the time, mode and state, when one fails):
  - it reached t_end, unless a stop was asked for (--no-switch, an event with stop = true);
    otherwise 'stopped at t = ...: reason' (JSON: stopped_early);
  - at every accepted state the reaction solve is consistent: a small backward error AND
    constraint accelerations right to 1e-3 of themselves (a huge lambda cannot hide a residual);
  - every declared invariant ([[invariants]]) stays within its tolerance (JSON: invariants);
  - at every accepted state each contact's declared reactions produce the force of its
    constraints to 1e-6 ('reaction fit'; JSON: reaction_residual; CSV: residual:CONTACT);
    otherwise 'at' or 'direction' is wrong there, and the run fails naming the contact;
  - indeterminate reactions (rank H below the unknowns) are reported, and a unilateral condition
    that changes along null(H) is named and never decides a release (JSON: indeterminate,
    unchecked_conditions);
  - a release continues only in a mode where the released contact really opens, or keeps part of
    the contact (rolling turns into sliding) where it would otherwise close at once;
  - a released contact closes only after its gap opened beyond the run's noise and then
    approaches for real; a rank change of A inside a mode is recorded as an event (rank_change);
  - a closure is an impact (the seed's formula at impulse level, Newton's restitution of the
    contact): the contacts that take part are chosen so that every normal impulse pushes and no
    contact left out approaches after it, or the run fails; a bounce too small to resolve, or
    slower than the capture velocity, is captured (kind capture), which ends a Zeno sequence.

",
    exit_codes_run!()
);

/// `mechgen run`, as clap parses it; [`RunCli::resolve`] makes it a [`RunArgs`].
#[derive(Args, Debug)]
#[command(after_help = exit_codes_run!(), after_long_help = RUN_AFTER_LONG_HELP)]
pub(crate) struct RunCli {
    /// A compiled model's name (see 'mechgen list'), or the path of a .toml model file, which
    /// runs on the interpreted backend (no rebuild); - reads the model file from standard input
    /// (named <stdin> in its diagnostics)
    model: String,
    #[command(flatten)]
    sim: SimCli,
    /// Write the trajectory as CSV (- : standard output)
    ///
    /// A header row t, every q, every u, every output by name (for a
    /// model with contacts also its reactions, conditions, gaps, reaction fits, the rank of A and
    /// the mode); a row at t = 0 and at every accepted step, or with --sample at t0 + k*DT and at
    /// t_end. --csv - writes it to standard output, and the summary (or --json) to standard error;
    /// a reader that goes away (| head) stops the run, with exit code 0. The file is written under
    /// a temporary name in the same directory and renamed when the run succeeds: a failed or
    /// interrupted run (SIGINT, SIGTERM, SIGHUP) leaves no CSV and no temporary file (and an
    /// existing FILE untouched). A symbolic link is followed; a FIFO or device is written
    /// directly; the model file being run is refused.
    #[arg(long, value_name = "FILE", value_parser = csv_path, allow_hyphen_values = true)]
    csv: Option<PathBuf>,
    /// Sampling interval of the CSV (needs --csv), > 0, at most 1e7 rows (dense output)
    #[arg(long, value_name = "DT", value_parser = positive, allow_hyphen_values = true)]
    sample: Option<f64>,
    /// Print the summary as one JSON object on standard output (standard error with --csv -)
    #[arg(long)]
    json: bool,
}

impl RunCli {
    /// The options with their defaults, and what they mean together checked.
    pub(crate) fn resolve(self) -> Result<RunArgs, CliError> {
        let run = RunArgs {
            csv: self.csv,
            sample: self.sample,
            json: self.json,
            ..self.sim.resolve(&self.model)?
        };
        if let Some(sample) = run.sample {
            if run.csv.is_none() {
                return Err(CliError::usage(
                    "--sample sets the rows of the CSV and needs --csv FILE",
                ));
            }
            count_within("--sample", sample, run.t_end, "CSV rows")?;
        }
        Ok(run)
    }
}

/// The settings of a simulation, shared by `run` and `sweep`.
#[derive(Args, Debug)]
pub(crate) struct SimCli {
    /// Set of active constraints, or auto: the most constrained declared mode the initial state
    /// satisfies, with its unilateral conditions holding [default: the model's default mode]
    #[arg(long, value_name = "NAME", value_parser = value, allow_hyphen_values = true)]
    mode: Option<String>,
    /// End time, > 0; the run starts at t = 0
    #[arg(long, value_name = "T", default_value_t = DEFAULT_T_END, value_parser = t_end,
          allow_hyphen_values = true)]
    t_end: f64,
    /// Integrator; rk4 takes fixed steps and needs --dt
    #[arg(long, value_name = "NAME", value_enum, default_value_t = MethodName::Dopri5)]
    method: MethodName,
    #[arg(long, value_name = "R", value_parser = rtol, allow_hyphen_values = true,
          help = format!("Relative tolerance, at least ten machine epsilons (about {MIN_RTOL:.1e}); \
                          not used by rk4 [default: {DEFAULT_RTOL:e}]"))]
    rtol: Option<f64>,
    #[arg(long, value_name = "A", value_parser = non_negative, allow_hyphen_values = true,
          help = format!("Absolute tolerance, >= 0; 0: pure relative control (each component \
                          relative to the largest coordinate, or velocity, of the run); not used \
                          by rk4 [default: {DEFAULT_ATOL:e}]"))]
    atol: Option<f64>,
    /// Initial step of the adaptive methods, > 0 [default: chosen automatically]; the fixed step
    /// of rk4, which needs it (at most 1e7 steps)
    #[arg(long, value_name = "H", value_parser = positive, allow_hyphen_values = true)]
    dt: Option<f64>,
    /// How drift off the constraint manifold is controlled (it is reported in every case)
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
    /// Where the model is evaluated [default: generated for a compiled model's name, interpreted
    /// for a model file]
    #[arg(long, value_name = "B", value_enum)]
    backend: Option<BackendName>,
    /// Stop the run at the first unilateral release or closure instead of continuing in the mode
    /// without (or with) that contact; it is still located and recorded (an event, the final
    /// state there), and the stop, asked for, exits 0
    #[arg(long)]
    no_switch: bool,
    /// Capture a closing contact (plastic impact, every contact at zero gap held) when it
    /// approaches slower than V, >= 0, in the gap's units per time; a contact's own
    /// capture_velocity wins [default: 0: only a rebound too small to resolve is captured]
    #[arg(long, value_name = "V", value_parser = non_negative, allow_hyphen_values = true)]
    capture_velocity: Option<f64>,
    /// Stop the run as blown up where a coordinate or velocity exceeds G times what the motion at
    /// its start explains (its initial values, rates and accelerations carried over the time
    /// run); inf turns the check off, for a motion that grows exponentially by design [default:
    /// 1e6]
    #[arg(long, value_name = "G", value_parser = growth_limit, allow_hyphen_values = true)]
    growth_limit: Option<f64>,
}

impl SimCli {
    /// `run`'s settings for `model` with these options, checked together.
    pub(crate) fn resolve(self, model: &str) -> Result<RunArgs, CliError> {
        let run = RunArgs {
            mode: self.mode,
            t_end: self.t_end,
            method: self.method.into(),
            rtol: self.rtol.unwrap_or(DEFAULT_RTOL),
            atol: self.atol.unwrap_or(DEFAULT_ATOL),
            dt: self.dt,
            stabilization: stabilization(self.stabilization, self.baumgarte, Stabilization::Auto)?,
            sets: self.sets,
            backend: self.backend.map_or(Backend::Generated, Backend::from),
            no_switch: self.no_switch,
            capture_velocity: self.capture_velocity,
            growth_limit: self.growth_limit.unwrap_or(mechgen_runtime::defaults::GROWTH_LIMIT),
            ..RunArgs::new(model)
        };
        if run.method == Method::Rk4 && run.dt.is_none() {
            return Err(CliError::usage(
                "--method rk4 takes fixed steps and needs the step size: add --dt H (e.g. --dt \
                 1e-3), or use an adaptive method (dopri5, dop853, radau5)",
            ));
        }
        if let Some(dt) = run.dt.filter(|_| run.method == Method::Rk4) {
            count_within("--dt", dt, run.t_end, "fixed steps")?;
        }
        if self.backend == Some(BackendName::Generated)
            && (run.model.ends_with(".toml") || run.model == model_file::STDIN)
        {
            return Err(CliError::usage(format!(
                "--backend generated runs a compiled model by its name; '{}' is a model file, \
                 which runs on the interpreted backend (leave out --backend, or give --backend \
                 interpreted)",
                run.model
            )));
        }
        Ok(run)
    }
}
