//! The command line, parsed with clap (derive): `mechgen [list | run MODEL [options] |
//! work-precision MODEL [options] | bench MODEL [options] | paper | stress | check FILE |
//! completions SHELL | help [COMMAND]]`.
//!
//! What one value must be (a positive number, a tolerance `f64` can reach, an output directory
//! that is not a file) is checked by its value parser; what options mean together (rk4 needs
//! `--dt`, `--sample` needs `--csv`, the number of steps or rows) is checked after parsing. Both
//! happen before anything runs, and every refusal is one `error:` line with exit code 2. As
//! before clap, an option's value may begin with `-` but not with `--` (`allow_hyphen_values` and
//! [`value`]): `--atol -1e-9` meets the range check (clap's own negative numbers leave out
//! `-1e-9`), `--csv -x.csv` is a file, `--csv --json` a missing value.

// Without the feature `studies` the options of the study commands are parsed by nobody.
#![cfg_attr(not(feature = "studies"), allow(dead_code, unused_imports))]

use crate::study_args::{self, BenchArgs, Reference, StressArgs, WorkPrecisionArgs};
use crate::study_args::{DEFAULT_REPEATS, DEFAULT_SECONDS};
use crate::sweep::cases::{self, Dist, GridAxis};
use crate::sweep::merge::MergeArgs;
use crate::sweep::{CaseSpec, SweepArgs};
use crate::CliError;
use clap::builder::{EnumValueParser, PossibleValue, TypedValueParser};
use clap::{ArgAction, Args, CommandFactory, Parser, Subcommand, ValueEnum};
use clap_complete::Shell;
use mechgen_runtime::{Method, ProjectionOptions, Stabilization};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The model run by `mechgen` without arguments.
pub const DEFAULT_MODEL: &str = "sphere_skew_lines";
/// `run --t-end` without the option.
pub const DEFAULT_T_END: f64 = 10.0;
/// `run --rtol` without the option: the runtime's default.
pub const DEFAULT_RTOL: f64 = mechgen_runtime::defaults::RTOL;
/// `run --atol` without the option: the runtime's default.
pub const DEFAULT_ATOL: f64 = mechgen_runtime::defaults::ATOL;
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

/// The longest `bench --seconds`: an hour per measurement.
pub const MAX_BENCH_SECONDS: f64 = 3600.0;

/// What to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Text to print on standard output with exit code 0: a help page (`--help`, `-h`,
    /// `help [COMMAND]`), the version (`--version`, `-V`) or a completion script
    /// (`completions SHELL`).
    Print(String),
    List,
    Run(RunArgs),
    /// `mechgen check FILE` (`-`: standard input).
    Check(String),
    /// `mechgen paper [--out DIR]`.
    Paper(PathBuf),
    /// `mechgen bench MODEL [--mode NAME] [--json] [--seconds S]`.
    Bench(BenchArgs),
    /// `mechgen work-precision MODEL [options]`.
    WorkPrecision(WorkPrecisionArgs),
    /// `mechgen stress [--out DIR] [--quick]`.
    Stress(StressArgs),
    /// `mechgen sweep MODEL [options]`.
    Sweep(Box<SweepArgs>),
    /// `mechgen sweep merge OUT SHARD_FILES…`.
    SweepMerge(MergeArgs),
}

/// Where `mechgen run` evaluates the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The compiled model (the default for a compiled model's name)
    Generated,
    /// The model's file, evaluated at run time (refused if it changed since the build); the
    /// only backend of a model file
    Interpreted,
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
            csv: None,
            sample: None,
            json: false,
        }
    }
}

/// Parses the arguments after the program name. `completions SHELL` is answered here, as a
/// text to print: its script is made from the same parser.
pub fn parse(args: &[String]) -> Result<Command, CliError> {
    let argv = std::iter::once("mechgen").chain(args.iter().map(String::as_str));
    let cli = match Cli::try_parse_from(argv) {
        Ok(cli) => cli,
        // Help and version: clap's text, on standard output, exit 0.
        Err(e) if e.exit_code() == 0 => return Ok(Command::Print(e.render().to_string())),
        Err(e) => return Err(CliError::usage(one_line(&e, args.first()))),
    };
    Ok(match cli.command {
        None => Command::Run(RunArgs::new(DEFAULT_MODEL)),
        Some(Cmd::List) => Command::List,
        Some(Cmd::Run(r)) => Command::Run(r.resolve()?),
        #[cfg(feature = "studies")]
        Some(Cmd::WorkPrecision(w)) => Command::WorkPrecision(w.resolve()?),
        #[cfg(feature = "studies")]
        Some(Cmd::Paper(p)) => Command::Paper(p.out),
        Some(Cmd::Check(c)) => Command::Check(c.file),
        #[cfg(feature = "studies")]
        Some(Cmd::Bench(b)) => Command::Bench(BenchArgs {
            mode: b.mode,
            json: b.json,
            seconds: b.seconds,
            ..BenchArgs::new(&b.model)
        }),
        #[cfg(feature = "studies")]
        Some(Cmd::Stress(s)) => Command::Stress(StressArgs { out: s.out, quick: s.quick }),
        Some(Cmd::Completions(c)) => Command::Print(completions(c.shell)),
        Some(Cmd::Sweep(w)) => w.resolve()?,
    })
}

/// The completion script of `shell` for `mechgen`.
pub fn completions(shell: Shell) -> String {
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "mechgen", &mut script);
    String::from_utf8_lossy(&script).into_owned()
}

/// A clap error as one line, without the `error: ` that [`crate::exit_code`] puts in front: its
/// message, the list of accepted values and the tip (`a similar argument exists: '--t-end'`), not
/// the usage block; for an unknown or missing argument, the help page of the command (`first`,
/// the first argument, if it names one) to see.
fn one_line(e: &clap::Error, first: Option<&String>) -> String {
    let text = e.render().to_string();
    let text = text.strip_prefix("error: ").unwrap_or(&text);
    let mut line = String::new();
    for part in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if part.starts_with("Usage:") || part.starts_with("For more information") {
            break;
        }
        // Clap's "to pass '--frob' as a value, use '-- --frob'" only misleads here: no
        // command takes a value beginning with '-' after `--`.
        if part.starts_with("tip: to pass") {
            continue;
        }
        if part.starts_with("tip:") {
            line.push_str(&format!(" ({part})"));
        } else {
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(part);
        }
    }
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::UnknownArgument
            | ErrorKind::MissingRequiredArgument
            | ErrorKind::InvalidSubcommand
    ) {
        let command = first
            .filter(|c| *c != "help" && Cli::command().find_subcommand(c.as_str()).is_some())
            .map_or_else(String::new, |c| format!(" {c}"));
        line.push_str(&format!(" (see 'mechgen{command} --help')"));
    }
    line
}

/// The end of `mechgen --help`; a build without the studies adds a paragraph.
macro_rules! main_after_help {
    () => {
        "\
Without a command, mechgen runs the embedded example: sphere_skew_lines in its default mode (S2)
up to t = 10, and prints a summary. Options take their value as --name VALUE or --name=VALUE.
'mechgen help COMMAND' or 'mechgen COMMAND --help' prints the help of a command.

Exit codes: 0 success, 1 simulation failure (reported with time, mode and state), 2 bad input.
Interrupted by SIGINT, SIGTERM or SIGHUP, mechgen removes the temporary files it was writing and
ends by the signal (status 130, 143, 129 in a shell)."
    };
}

#[cfg(feature = "studies")]
const MAIN_AFTER_HELP: &str = main_after_help!();
#[cfg(not(feature = "studies"))]
const MAIN_AFTER_HELP: &str = concat!(
    main_after_help!(),
    "

This mechgen was built without the studies feature: work-precision, paper, bench and stress
are absent (build with --features studies)."
);

/// `mechgen`: the commands.
#[derive(Parser, Debug)]
#[command(
    name = "mechgen",
    version,
    about = "mechgen: mechanical models compiled into Rust, integrated with the constraint-reaction \
             formula",
    after_help = MAIN_AFTER_HELP,
    // `--t-end 1 --t-end 2`: the later one wins, as for `--set`.
    args_override_self = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// One line per compiled model: name, nq, n, modes (rows), default mode
    #[command(
        long_about = "One line per compiled model: name, nq (coordinates), n (velocities), its \
                      modes with the number of constraint rows of each, and the default mode."
    )]
    List,
    /// Simulate a compiled model or a model file
    #[command(long_about = RUN_LONG_ABOUT)]
    Run(RunCli),
    #[cfg(feature = "studies")]
    /// Error at t_end against run time and rhs evaluations, per method and tolerance
    #[command(long_about = WORK_PRECISION_LONG_ABOUT)]
    WorkPrecision(WorkPrecisionCli),
    #[cfg(feature = "studies")]
    /// The seed paper's example: Figures 1-4 (SVG, PNG) and a table of its key numbers
    #[command(
        long_about = "Reproduces the seed paper's example, the sphere on two skew lines: Figures \
                      1-4 (SVG and PNG) and a table of its key numbers (paper.md), written into \
                      DIR."
    )]
    Paper(PaperCli),
    /// Parse, derive and check a model file: sizes, ranks, sparsity, operation counts
    #[command(long_about = CHECK_LONG_ABOUT)]
    Check(CheckCli),
    #[cfg(feature = "studies")]
    /// Time generated against interpreted (and hand-written) code: medians and ratios
    #[command(long_about = BENCH_LONG_ABOUT)]
    Bench(BenchCli),
    #[cfg(feature = "studies")]
    /// The stiff and extreme cases suite: a report with figures
    #[command(
        long_about = "Runs the suite of stiff and extreme cases and writes its report (REPORT.md) \
                      and figures into DIR."
    )]
    Stress(StressCli),
    /// Many runs of one model (a grid, random draws, a table of cases), one row per run
    #[command(long_about = SWEEP_LONG_ABOUT)]
    Sweep(SweepCli),
    /// Print the shell completion script of mechgen (bash, zsh, fish, elvish, powershell)
    #[command(long_about = COMPLETIONS_LONG_ABOUT)]
    Completions(CompletionsCli),
}

const RUN_LONG_ABOUT: &str = "\
Simulates a compiled model or a model file from its consistent initial state, with a choice of
integrator (rk4, dopri5, dop853, radau5) and of constraint stabilization (auto, none, baumgarte,
projection); prints a summary of the run (or --json) and can write its trajectory as CSV.";

const COMPLETIONS_LONG_ABOUT: &str = "\
Prints the completion script of mechgen for SHELL on standard output, e.g.
  mechgen completions bash > ~/.local/share/bash-completion/completions/mechgen
  mechgen completions zsh > ~/.zfunc/_mechgen     (a directory in $fpath)
  mechgen completions fish > ~/.config/fish/completions/mechgen.fish";

/// Integrators of `--method` and `--methods`: [`Method::ALL`] by their names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum MethodName {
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
enum StabilizationName {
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

/// `--reference`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ReferenceName {
    /// DOP853 at rtol = atol = 1e-13 without stabilization, checked against DOP853 at 1e-12
    /// (their difference is printed: errors near it are not resolved)
    Dop853,
    /// A closed-form solution (no model has one yet)
    Analytic,
}

/// `--baumgarte ALPHA[,BETA]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Gains {
    alpha: f64,
    beta: f64,
}

/// `--stabilization NAME` and `--baumgarte ALPHA[,BETA]` as one [`Stabilization`]: the named
/// method with its default settings, `--baumgarte` alone implying baumgarte; `default` without
/// either.
fn stabilization(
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
struct RunCli {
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
    fn resolve(self) -> Result<RunArgs, CliError> {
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
struct SimCli {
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
          help = format!("Absolute tolerance, >= 0; not used by rk4 [default: {DEFAULT_ATOL:e}]"))]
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
    backend: Option<Backend>,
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
}

impl SimCli {
    /// `run`'s settings for `model` with these options, checked together.
    fn resolve(self, model: &str) -> Result<RunArgs, CliError> {
        let run = RunArgs {
            mode: self.mode,
            t_end: self.t_end,
            method: self.method.into(),
            rtol: self.rtol.unwrap_or(DEFAULT_RTOL),
            atol: self.atol.unwrap_or(DEFAULT_ATOL),
            dt: self.dt,
            stabilization: stabilization(self.stabilization, self.baumgarte, Stabilization::Auto)?,
            sets: self.sets,
            backend: self.backend.unwrap_or(Backend::Generated),
            no_switch: self.no_switch,
            capture_velocity: self.capture_velocity,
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
        if self.backend == Some(Backend::Generated)
            && (run.model.ends_with(".toml") || run.model == super::model_file::STDIN)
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

const SWEEP_LONG_ABOUT: &str = "\
Runs one model many times, on every core: over a grid of values (the Cartesian product of the
--grid axes), over random draws (--random N with a --dist per varied name), or over the rows of a
table (--cases FILE.csv). A varied NAME is a parameter, an initial coordinate q.X (prescribed:
held fixed by the consistent initialization) or an initial velocity u.vX (which the constraints
must allow: a case whose projection moves it fails). Every run has the settings of 'mechgen run'.

Writes one row per run, in case order whatever --jobs: the case index, the varied values, status
(ok, or the class of failure) and message, the start and final modes, t_final, steps, rhs_evals,
the number of events and the first K events (time, kind, contact, q), the final q, u and
outputs, the largest constraint residuals and wall_s. A failing run is a row, never the end of
the sweep. 'mechgen sweep merge OUT SHARDS...' joins the tables of --shard K/N runs.";

const SWEEP_AFTER_HELP: &str = "\
The table is CSV, written under a temporary name and renamed when the sweep ends (--out, or
standard output); its first lines are comments (# model, options, cases, sweep id, shard) that
'mechgen sweep merge' checks: read it with pandas.read_csv(f, comment='#'). A progress bar goes
to standard error when it is a terminal, the summary (or --json) to standard output (standard
error when the table is on standard output).

Exit codes: 0 every run ended ok, 1 some did not (the whole table is written; their rows say
why) or the table could not be written, 2 bad input.";

/// `mechgen sweep`, as clap parses it.
#[derive(Args, Debug)]
#[command(
    after_help = SWEEP_AFTER_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct SweepCli {
    #[command(subcommand)]
    merge: Option<SweepCmd>,
    /// A compiled model's name (see 'mechgen list') or the path of a .toml model file
    #[arg(required = true)]
    model: Option<String>,
    #[command(flatten)]
    sim: SimCli,
    /// A grid axis: NAME=START:STOP:COUNT (COUNT values, both ends included) or NAME=V1,V2,...;
    /// repeatable: the Cartesian product, the first axis varying slowest
    #[arg(long, value_name = "NAME=START:STOP:COUNT|NAME=V1,V2,..", value_parser = grid_axis,
          allow_hyphen_values = true)]
    grid: Vec<GridAxis>,
    /// N random cases, each varied NAME drawn by its --dist
    #[arg(long, value_name = "N", value_parser = case_count)]
    random: Option<usize>,
    /// The seed of --random: case i draws from stream i of ChaCha8 seeded with S
    #[arg(long, value_name = "S", default_value_t = 0, requires = "random")]
    seed: u64,
    /// The law of a varied NAME of --random: NAME=uniform(A,B) or NAME=normal(MU,SIGMA); repeatable
    #[arg(long, value_name = "NAME=uniform(A,B)|NAME=normal(MU,SIGMA)", value_parser = dist,
          allow_hyphen_values = true, requires = "random")]
    dist: Vec<Dist>,
    /// One case per row of a CSV file: a header of varied names, then numbers
    #[arg(long, value_name = "FILE.csv", value_parser = csv_path)]
    cases: Option<PathBuf>,
    /// Worker threads, >= 1 [default: one per core]
    #[arg(long, value_name = "N", value_parser = jobs)]
    jobs: Option<usize>,
    /// Run the K-th of N contiguous slices of the case list (a job array over machines)
    #[arg(long, value_name = "K/N", value_parser = shard)]
    shard: Option<(usize, usize)>,
    /// The table, CSV (- : standard output) [default: standard output]
    #[arg(long, value_name = "FILE.csv", value_parser = csv_path, allow_hyphen_values = true)]
    out: Option<PathBuf>,
    /// Events with their own columns (event1.t, event1.kind, ...)
    #[arg(long, value_name = "K", default_value_t = 4, value_parser = event_count)]
    events: usize,
    /// A heat map of a numeric COLUMN over the two --grid axes, beside --out (OUT-COLUMN.svg
    /// and .png)
    #[arg(long, value_name = "COLUMN", value_parser = value)]
    plot: Option<String>,
    /// Print the summary as one JSON object
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand, Debug)]
enum SweepCmd {
    /// Join the tables of the shards of one sweep (--shard K/N) into the sweep's table
    #[command(after_help = "Exit codes: 0 success, 1 the table could not be written, 2 bad \
                            input (files that are not the shards of one sweep, or not all of \
                            them).")]
    Merge(MergeCli),
}

#[derive(Args, Debug)]
struct MergeCli {
    /// The merged table (CSV), written under a temporary name and renamed
    #[arg(value_name = "OUT", value_parser = csv_path)]
    out: PathBuf,
    /// The shards' tables, in any order
    #[arg(value_name = "SHARD_FILES", required = true, num_args = 1..)]
    shards: Vec<PathBuf>,
}

impl SweepCli {
    fn resolve(self) -> Result<Command, CliError> {
        if let Some(SweepCmd::Merge(m)) = self.merge {
            return Ok(Command::SweepMerge(MergeArgs { out: m.out, shards: m.shards }));
        }
        let model = self.model.unwrap_or_default();
        let run = self.sim.resolve(&model)?;
        let cases = match (self.grid.is_empty(), self.random, self.cases) {
            (false, None, None) => CaseSpec::Grid(self.grid),
            (true, Some(count), None) => {
                if self.dist.is_empty() {
                    return Err(CliError::usage(
                        "--random N draws each varied name by its law: add --dist \
                         NAME=uniform(A,B) or --dist NAME=normal(MU,SIGMA)",
                    ));
                }
                CaseSpec::Random { count, seed: self.seed, dists: self.dist }
            }
            (true, None, Some(file)) => CaseSpec::File(file),
            (true, None, None) => {
                return Err(CliError::usage(
                    "a sweep needs its cases: --grid NAME=START:STOP:COUNT (repeatable), \
                     --random N with --dist, or --cases FILE.csv",
                ))
            }
            _ => {
                return Err(CliError::usage(
                    "give the cases one way: --grid, --random or --cases, not more than one",
                ))
            }
        };
        Ok(Command::Sweep(Box::new(SweepArgs {
            run,
            cases,
            jobs: self.jobs.unwrap_or(0),
            shard: self.shard.unwrap_or((1, 1)),
            out: self.out,
            events: self.events,
            plot: self.plot,
            json: self.json,
        })))
    }
}

fn grid_axis(s: &str) -> Result<GridAxis, String> {
    value(s)?;
    cases::parse_grid(s)
}

fn dist(s: &str) -> Result<Dist, String> {
    value(s)?;
    cases::parse_dist(s)
}

fn shard(s: &str) -> Result<(usize, usize), String> {
    value(s)?;
    cases::parse_shard(s)
}

/// `--random N`: from 1 to [`cases::MAX_CASES`].
fn case_count(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if (1..=cases::MAX_CASES).contains(&n) => Ok(n),
        _ => Err(format!("needs a whole number from 1 to {}", cases::MAX_CASES)),
    }
}

/// `--jobs N`: from 1 to 1024.
fn jobs(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if (1..=1024).contains(&n) => Ok(n),
        _ => Err("needs a whole number from 1 to 1024".into()),
    }
}

/// `--events K`: from 0 to 64.
fn event_count(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if n <= 64 => Ok(n),
        _ => Err("needs a whole number from 0 to 64".into()),
    }
}

const WORK_PRECISION_LONG_ABOUT: &str = "\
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
struct WorkPrecisionCli {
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
    #[arg(long, value_name = "T", default_value_t = study_args::DEFAULT_T_END,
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
    fn resolve(self) -> Result<WorkPrecisionArgs, CliError> {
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

/// `mechgen paper`.
#[derive(Args, Debug)]
#[command(after_help = "Exit codes: 0 success, 1 a failure, 2 bad input.")]
struct PaperCli {
    /// Where the figures and the table go
    #[arg(long, value_name = "DIR", default_value = "out/paper", value_parser = out_dir,
          allow_hyphen_values = true)]
    out: PathBuf,
}

const CHECK_LONG_ABOUT: &str = "\
Parses, derives and checks a model file (or a scene file) as the build does, without compiling
anything: names, sizes and dependencies, then every declared mode at its consistent initial state
with the runtime's own algorithms (M positive definite, the position constraints solvable from
the guesses, the constraints consistent, nothing non-finite, the declared reactions able to
produce the constraint force). Prints the sizes, each mode's rows and rank at the initial state,
the sparsity of M and A, the reaction kernel, operation counts, generated lines and times.

Errors are reported as file:line:col with the line, a caret under the offending text and a hint,
all errors of the file together.";

/// `mechgen check`.
#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 the model passes, 2 bad input (errors in the file, or it cannot \
                  be read)."
)]
struct CheckCli {
    /// The model file; - reads the model from standard input (named <stdin>)
    #[arg(value_name = "FILE")]
    file: String,
}

const BENCH_LONG_ABOUT: &str = "\
Times, for the compiled MODEL (generated code), its model file evaluated by the interpreter
(TapeModel), and, for the sphere in mode S2, the hand-written reference:
  rhs              one right-hand side ModeRhs::eval (q', M, F, A, b, reaction solve, u'),
                   through the build-time reaction kernel where the backend has one
  model_functions  the model functions alone: q', M, F, A, b
  reaction         one reaction solve (ReactionSolver::solve) on precomputed M, F, A, b
  step             one Dormand-Prince step of fixed size 1e-3 (7 right-hand sides)
  simulation       a whole simulate to t_end = 1 at rtol 1e-8, atol 1e-10
at the mode's consistent initial state; prints the median ns per call over 15 batches and the
ratios interpreted/generated and generated/hand-written. Numbers are from one run: they vary
with the machine and its load; nothing is asserted about them.";

/// `mechgen bench`.
#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 success, 1 a backend failed (e.g. no consistent initial state), 2 \
                  bad input."
)]
struct BenchCli {
    /// A compiled model's name (see 'mechgen list')
    model: String,
    /// Set of active constraints [default: the model's default mode]
    #[arg(long, value_name = "NAME", value_parser = value, allow_hyphen_values = true)]
    mode: Option<String>,
    /// One JSON object instead of the table
    ///
    /// One JSON object: {"model", "mode", "rhs": {"generated_ns", "interpreted_ns",
    /// "hand_written_ns", "interpreted_over_generated", "generated_over_hand_written"},
    /// "model_functions": {..}, "reaction": {..}, "step": {..}, "simulation": {..}}; null where a
    /// backend is absent
    #[arg(long)]
    json: bool,
    /// Time per measurement and backend, > 0 and at most 3600 (an hour)
    #[arg(long, value_name = "S", default_value_t = DEFAULT_SECONDS, value_parser = seconds,
          allow_hyphen_values = true)]
    seconds: f64,
}

/// `mechgen stress`.
#[derive(Args, Debug)]
#[command(after_help = "Exit codes: 0 success, 1 a failure, 2 bad input.")]
struct StressCli {
    /// Where the report and its figures go
    #[arg(long, value_name = "DIR", default_value = "docs/stress", value_parser = out_dir,
          allow_hyphen_values = true)]
    out: PathBuf,
    /// Fewer and shorter cases, with the same report layout
    #[arg(long)]
    quick: bool,
}

/// `mechgen completions`.
#[derive(Args, Debug)]
struct CompletionsCli {
    /// The shell
    #[arg(value_enum)]
    shell: Shell,
}

/// A value parser that trims the value before `P` reads it (`--methods 'dopri5, rk4'`), with
/// `P`'s possible values for the help and the completions.
#[derive(Clone)]
struct Trimmed<P>(P);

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

/// The value of an option: anything but another option. A value may begin with one `-` (`-1e-9`,
/// `-` for standard input, a file `-x.csv`), not with `--`: `--csv --json` is `--csv` without its
/// value.
fn value(s: &str) -> Result<String, String> {
    if s.starts_with("--") {
        return Err("expected a value, not an option".into());
    }
    Ok(s.to_string())
}

/// A finite number.
fn number(s: &str) -> Result<f64, String> {
    value(s)?;
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("expected a finite number".into()),
        Err(_) => Err("expected a number".into()),
    }
}

/// A number `> 0`.
fn positive(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x <= 0.0 {
        return Err("must be > 0".into());
    }
    Ok(x)
}

/// A number `>= 0`.
fn non_negative(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x < 0.0 {
        return Err("must be >= 0".into());
    }
    Ok(x)
}

/// `run --t-end`: `> 0`.
fn t_end(s: &str) -> Result<f64, String> {
    let t = number(s)?;
    if t <= 0.0 {
        return Err("must be > 0 (the run starts at t = 0)".into());
    }
    Ok(t)
}

/// A relative tolerance: `> 0` and at least [`MIN_RTOL`].
fn rtol(s: &str) -> Result<f64, String> {
    let rtol = positive(s)?;
    if rtol < MIN_RTOL {
        return Err(format!(
            "below what f64 arithmetic can reach; use at least {MIN_RTOL:e} (ten machine \
             epsilons)"
        ));
    }
    Ok(rtol)
}

/// One item of a comma-separated list, trimmed; not empty.
fn item(s: &str) -> Result<&str, String> {
    match s.trim() {
        "" => Err("the list is comma-separated, without empty items".into()),
        s => Ok(s),
    }
}

/// An item of `--tols`.
fn tol_item(s: &str) -> Result<f64, String> {
    rtol(item(s)?)
}

/// An item of `--steps`.
fn positive_item(s: &str) -> Result<f64, String> {
    positive(item(s)?)
}

/// `--repeats`: a whole number `>= 1`.
fn repeats(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("needs a whole number >= 1".into()),
    }
}

/// `bench --seconds`: `> 0` and at most [`MAX_BENCH_SECONDS`].
fn seconds(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(v > 0.0 && v <= MAX_BENCH_SECONDS) {
        return Err(format!("must be > 0 and at most {MAX_BENCH_SECONDS} (an hour)"));
    }
    Ok(v)
}

/// `ALPHA` or `ALPHA,BETA`: positive finite gains, `BETA = ALPHA` if left out.
fn gains(v: &str) -> Result<Gains, String> {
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
fn set(v: &str) -> Result<(String, f64), String> {
    value(v)?;
    let Some((name, value)) = v.split_once('=').filter(|(n, _)| !n.trim().is_empty()) else {
        return Err("needs NAME=VALUE".into());
    };
    let name = name.trim();
    let x = number(value.trim()).map_err(|e| format!("{name}: {e}"))?;
    Ok((name.to_string(), x))
}

/// `--csv FILE`: not empty.
fn csv_path(v: &str) -> Result<PathBuf, String> {
    value(v)?;
    if v.is_empty() {
        return Err("needs a file name".into());
    }
    Ok(PathBuf::from(v))
}

/// An output directory that is not something else already (a file, a FIFO): the command would
/// fail after its work, when it writes.
fn out_dir(v: &str) -> Result<PathBuf, String> {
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

/// `span / step` within [`MAX_COUNT`], or a usage error naming `what` (`"--sample"`, `"--dt"`).
fn count_within(what: &str, step: f64, span: f64, unit: &str) -> Result<(), CliError> {
    let count = span / step;
    if count > MAX_COUNT {
        return Err(CliError::usage(format!(
            "{what} {step:e} over t = 0 .. {span} means {count:.1e} {unit}; at most \
             {MAX_COUNT:.0e} (raise {what} or shorten the run)"
        )));
    }
    Ok(())
}

// The tests parse the study commands too.
#[cfg(all(test, feature = "studies"))]
mod tests {
    use super::*;

    fn p(args: &[&str]) -> Result<Command, CliError> {
        parse(&args.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    fn run(args: &[&str]) -> RunArgs {
        match p(args).unwrap() {
            Command::Run(r) => r,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn defaults_and_options() {
        assert_eq!(p(&[]).unwrap(), Command::Run(RunArgs::new(DEFAULT_MODEL)));
        assert_eq!(run(&["run", "pendulum"]), RunArgs::new("pendulum"));
        let r = run(&[
            "run",
            "--t-end=2",
            "pendulum",
            "--set",
            "g=0",
            "--set",
            "l=2",
            "--json",
            "--dt",
            "1e-3",
        ]);
        assert_eq!(r.model, "pendulum");
        assert_eq!(r.t_end, 2.0);
        assert_eq!(r.sets, vec![("g".into(), 0.0), ("l".into(), 2.0)]);
        assert!(r.json);
        assert_eq!(r.dt, Some(1e-3));
        // A later occurrence wins, as before.
        assert_eq!(run(&["run", "x", "--t-end", "1", "--t-end", "3"]).t_end, 3.0);
        assert!(run(&["run", "x", "--json", "--json"]).json);
        let r = run(&["run", "-", "--csv", "-", "--sample", "0.5", "--rtol", "1e-6"]);
        assert_eq!((r.model.as_str(), r.csv.as_deref()), ("-", Some(Path::new("-"))));
        assert_eq!((r.sample, r.rtol, r.atol), (Some(0.5), 1e-6, DEFAULT_ATOL));
        assert_eq!(p(&["check", "-"]).unwrap(), Command::Check("-".into()));
        // A value may begin with one '-'.
        let r = run(&["run", "x", "--csv", "-x.csv", "--mode", "-m", "--set=g=-1"]);
        assert_eq!(r.csv.as_deref(), Some(Path::new("-x.csv")));
        assert_eq!((r.mode.as_deref(), r.sets), (Some("-m"), vec![("g".into(), -1.0)]));
        assert_eq!(p(&["paper"]).unwrap(), Command::Paper("out/paper".into()));
        assert!(
            matches!(p(&["completions", "zsh"]).unwrap(), Command::Print(s) if s.contains("#compdef mechgen"))
        );
    }

    #[test]
    fn bad_input() {
        for bad in [
            &["run", "pendulum", "--rtol", "abc"][..],
            &["run", "pendulum", "--rtol", "-1"],
            &["run", "pendulum", "--rtol", "1e-16"],
            &["run", "pendulum", "--atol", "-1e-3"],
            &["run", "pendulum", "--t-end", "0"],
            &["run", "pendulum", "--t-end", "nan"],
            &["run", "pendulum", "--t-end"],
            &["run", "pendulum", "--csv", "--json"],
            &["run", "pendulum", "--csv", ""],
            &["run", "pendulum", "--frobnicate"],
            &["run", "pendulum", "--json=1"],
            &["run", "pendulum", "--set", "g"],
            &["run", "pendulum", "--set", "=1"],
            &["run", "pendulum", "--method", "rk4"],
            &["run", "pendulum", "--method", "rk4", "--dt", "1e-9"],
            &["run", "pendulum", "--method", "rk5", "--dt", "1e-3"],
            &["run", "pendulum", "--stabilization", "projektion"],
            &["run", "pendulum", "--baumgarte", "0"],
            &["run", "pendulum", "--baumgarte", "1,-2"],
            &["run", "pendulum", "--baumgarte", "1,"],
            &["run", "pendulum", "--baumgarte", "5", "--stabilization", "projection"],
            &["run", "pendulum", "--sample", "0.1"],
            &["run", "pendulum", "--sample", "1e-9", "--csv", "x.csv"],
            &["run", "models/pendulum.toml", "--backend", "generated"],
            &["run", "pendulum", "--backend", "jit"],
            &["work-precision"],
            &["work-precision", "pendulum", "--methods", "dopri5,rk5"],
            &["work-precision", "pendulum", "--tols", "1e-3,0"],
            &["work-precision", "pendulum", "--tols", "1e-3,,1e-4"],
            &["work-precision", "pendulum", "--tols", "1e-300"],
            &["work-precision", "pendulum", "--steps", "1e-9"],
            &["work-precision", "pendulum", "--repeats", "0"],
            &["work-precision", "pendulum", "--reference", "exact"],
            &["work-precision", "pendulum", "--out", ""],
            &["work-precision", "pendulum", "--frob"],
            &["stress", "--quik"],
            &["stress", "--quick=1"],
            &["stress", "--out", "Cargo.toml"],
            &["paper", "--out", "Cargo.toml"],
            &["paper", "x"],
            &["run", "pendulum", "pendulum"],
            &["run"],
            &["frob"],
            &["--json"],
            &["list", "x"],
            &["check"],
            &["help", "frob"],
            &["completions"],
            &["completions", "tcsh"],
            &["bench"],
            &["bench", "pendulum", "--seconds", "0"],
            &["bench", "pendulum", "--seconds", "3601"],
            &["bench", "pendulum", "--seconds", "x"],
            &["bench", "pendulum", "--frob"],
            &["bench", "pendulum", "--json=1"],
        ] {
            let e = p(bad).unwrap_err();
            assert_eq!(e.code, 2, "{bad:?}");
            assert!(!e.message.is_empty() && !e.message.contains('\n'), "{bad:?}: {e}");
            assert!(!e.message.starts_with("error:"), "{bad:?}: {e}");
        }
        let says = |args: &[&str], what: &str| {
            let e = p(args).unwrap_err();
            assert!(e.message.contains(what), "{args:?}: {e}");
        };
        says(
            &["run", "x", "--t_end", "1"],
            "unexpected argument '--t_end' found (tip: a similar argument exists: '--t-end') \
             (see 'mechgen run --help')",
        );
        says(
            &["bench", "x", "--frob"],
            "unexpected argument '--frob' found (see 'mechgen bench --help')",
        );
        says(&["frob"], "unrecognized subcommand 'frob' (see 'mechgen --help')");
        says(&["--frob"], "unexpected argument '--frob' found (see 'mechgen --help')");
        says(&["run", "x", "--method", "rk4"], "--dt");
        says(&["run", "x", "--method", "dopri"], "a similar value exists: 'dopri5'");
        says(&["run", "x", "--method", "dopri"], "[possible values: rk4, dopri5, dop853, radau5]");
        says(&["run", "x", "--stabilization", "baumgart"], "a similar value exists: 'baumgarte'");
        says(&["run", "x", "--rtol", "-1"], "invalid value '-1' for '--rtol <R>': must be > 0");
        says(
            &["run", "x", "--atol", "-1e-9"],
            "invalid value '-1e-9' for '--atol <A>': must be >= 0",
        );
        says(&["work-precision", "x", "--tol", "1"], "a similar argument exists: '--tols'");
        says(
            &["run"],
            "the following required arguments were not provided: <MODEL> (see 'mechgen run \
             --help')",
        );
        for option in ["--t-end", "--mode", "--csv", "--set", "--baumgarte", "--rtol"] {
            says(
                &["run", "x", option, "--json"],
                &format!("invalid value '--json' for '{option} <"),
            );
            says(&["run", "x", option, "--json"], "expected a value, not an option");
        }
        says(&["run", "x", "--method", "--json"], "a value is required for '--method <NAME>'");
    }

    #[test]
    fn names_are_the_runtimes() {
        let names = |values: &[_]| -> Vec<String> {
            values
                .iter()
                .filter_map(|v: &MethodName| v.to_possible_value())
                .map(|v| v.get_name().to_string())
                .collect()
        };
        assert_eq!(names(MethodName::value_variants()), Method::ALL.map(Method::name));
        for m in MethodName::value_variants() {
            let name = m.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Method::from(*m).name(), name);
        }
        let stabilizations: Vec<String> = StabilizationName::value_variants()
            .iter()
            .map(|v| v.to_possible_value().unwrap().get_name().to_string())
            .collect();
        assert_eq!(stabilizations, Stabilization::NAMES);
        for s in StabilizationName::value_variants() {
            let name = s.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(stabilization(Some(*s), None, Stabilization::None).unwrap().name(), name);
        }
    }

    #[test]
    fn stabilization_options() {
        assert_eq!(run(&["run", "x"]).stabilization, Stabilization::Auto);
        assert_eq!(
            run(&["run", "x", "--stabilization", "none"]).stabilization,
            Stabilization::None
        );
        assert!(matches!(
            run(&["run", "x", "--stabilization=projection"]).stabilization,
            Stabilization::Projection(_)
        ));
        assert_eq!(
            run(&["run", "x", "--stabilization", "baumgarte"]).stabilization,
            Stabilization::baumgarte(DEFAULT_BAUMGARTE_GAIN)
        );
        // --baumgarte implies the method; BETA defaults to ALPHA; the order does not matter.
        assert_eq!(
            run(&["run", "x", "--baumgarte", "5"]).stabilization,
            Stabilization::Baumgarte { alpha: 5.0, beta: 5.0 }
        );
        assert_eq!(
            run(&["run", "x", "--baumgarte", "2,3", "--stabilization", "baumgarte"]).stabilization,
            Stabilization::Baumgarte { alpha: 2.0, beta: 3.0 }
        );
        let r = run(&["run", "x", "--method", "rk4", "--dt", "0.01"]);
        assert_eq!((r.method, r.dt), (Method::Rk4, Some(0.01)));
        assert_eq!(run(&["run", "x", "--method=radau5"]).method, Method::Radau5);
        assert_eq!(run(&["run", "x", "--backend", "interpreted"]).backend, Backend::Interpreted);
    }

    #[test]
    fn work_precision_bench_and_stress() {
        let Command::WorkPrecision(w) = p(&[
            "work-precision",
            "pendulum",
            "--methods",
            "dopri5, rk4,dopri5",
            "--tols=1e-4,1e-6",
            "--steps",
            "0.01",
            "--repeats",
            "2",
            "--long",
            "100",
            "--baumgarte",
            "3",
            "--set",
            "g=1",
        ])
        .unwrap() else {
            panic!()
        };
        assert_eq!(w.model, "pendulum");
        assert_eq!(w.methods, Some(vec![Method::Dopri5, Method::Rk4]));
        assert_eq!(w.tols, Some(vec![1e-4, 1e-6]));
        assert_eq!(w.steps, Some(vec![0.01]));
        assert_eq!((w.repeats, w.long), (2, Some(100.0)));
        assert_eq!(w.stabilization, Stabilization::baumgarte(3.0));
        assert_eq!(w.sets, vec![("g".into(), 1.0)]);
        // The defaults; a later list replaces an earlier one.
        assert_eq!(
            p(&["work-precision", "x"]).unwrap(),
            Command::WorkPrecision(WorkPrecisionArgs {
                stabilization: Stabilization::Auto,
                ..WorkPrecisionArgs::new("x")
            })
        );
        let Command::WorkPrecision(w) =
            p(&["work-precision", "x", "--tols", "1e-3,1e-4", "--tols", "1e-5"]).unwrap()
        else {
            panic!()
        };
        assert_eq!(w.tols, Some(vec![1e-5]));
        assert_eq!(
            p(&["bench", "pendulum", "--seconds=0.5", "--json"]).unwrap(),
            Command::Bench(BenchArgs { seconds: 0.5, json: true, ..BenchArgs::new("pendulum") })
        );
        assert_eq!(
            p(&["stress"]).unwrap(),
            Command::Stress(StressArgs { out: "docs/stress".into(), quick: false })
        );
        assert_eq!(
            p(&["stress", "--quick", "--out=x"]).unwrap(),
            Command::Stress(StressArgs { out: "x".into(), quick: true })
        );
    }

    #[test]
    fn help_and_version_are_printed() {
        let printed = |args: &[&str]| match p(args).unwrap() {
            Command::Print(text) => text,
            other => panic!("{args:?}: {other:?}"),
        };
        for command in ["run", "list", "bench", "work-precision", "stress", "check", "paper"] {
            for args in [&["help", command][..], &[command, "--help"], &[command, "-h"]] {
                assert!(
                    printed(args).contains(&format!("Usage: mechgen {command}")),
                    "{args:?}: {}",
                    printed(args)
                );
            }
        }
        assert!(printed(&["check", "models/pendulum.toml", "-h"]).contains("Usage: mechgen check"));
        assert_eq!(printed(&["--version"]), format!("mechgen {}\n", env!("CARGO_PKG_VERSION")));
        assert_eq!(printed(&["-V"]), printed(&["--version"]));
        assert_eq!(printed(&["help"]), printed(&["--help"]));
    }
}
