//! mechgen-cli: the command line of mechgen proper (SPEC §8) — `list`, `run MODEL [options]`,
//! `check FILE`, help, `--version`; exit codes 0/1/2 — as a library, with the pieces every command
//! shares: [`CliError`], the argument parser ([`args`], which also reads the options of the study
//! commands, [`study_args`]), model resolution ([`run`]), output formats ([`output`]), the one
//! rule for every file written ([`files`], with the temporary-file registry of [`cleanup`]),
//! [`emit`] and [`suggest`].
//!
//! The study commands (`work-precision`, `paper`, `bench`, `stress`) are not run here: the
//! `mechgen` binary hands them to the crate that has them; [`execute`] refuses them.
#![forbid(unsafe_code)]

pub mod args;
pub mod check;
pub mod cleanup;
pub mod files;
pub mod model_file;
pub mod output;
pub mod run;
pub mod study_args;

use args::{Command, HelpTopic};
use mechgen_models::MODELS;
use std::fmt;
use std::process::ExitCode;

/// A failure with its exit code: 1 simulation (or output) failure, 2 bad input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CliError {
    pub code: u8,
    pub message: String,
    /// The message is already a rendered report (model-file diagnostics with their own
    /// `error:` lines): print it as it is.
    pub rendered: bool,
}

impl CliError {
    /// Bad input (exit 2).
    pub fn usage(message: impl Into<String>) -> Self {
        Self { code: 2, message: message.into(), rendered: false }
    }
    /// The run itself failed (exit 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self { code: 1, message: message.into(), rendered: false }
    }
    /// Located errors in a model file (exit 2), rendered by the generator.
    pub fn diagnostics(rendered: impl Into<String>) -> Self {
        Self { code: 2, message: rendered.into(), rendered: true }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

pub const USAGE: &str = "\
mechgen: mechanical models compiled into Rust, integrated with the constraint-reaction formula

Usage:
  mechgen                       run the embedded example: sphere_skew_lines in its default
                                mode (S2) up to t = 10, and print a summary
  mechgen list                  one line per compiled model: name, nq, n, modes (rows), default
  mechgen run MODEL [options]   simulate a compiled model or a model file, with a choice of
                                integrator (rk4, dopri5, dop853, radau5) and of constraint
                                stabilization (options: mechgen run --help)
  mechgen work-precision MODEL [options]
                                error at t_end against run time and right-hand side
                                evaluations, for every method and tolerance, against a
                                reference solution: CSV and log-log diagrams
                                (mechgen work-precision --help)
  mechgen paper [--out DIR]     the seed paper's example: Figures 1-4 (SVG, PNG) and a table
                                of its key numbers, into DIR (default out/paper)
  mechgen check FILE            parse, derive and check a model file at its initial state;
                                print sizes, ranks, sparsity, operation counts, times
  mechgen bench MODEL [options] time the right-hand side, reaction solve, one step and a whole
                                simulation: generated vs interpreted (vs hand-written for
                                sphere_skew_lines S2), medians and ratios (mechgen bench --help)
  mechgen stress [--out DIR] [--quick]
                                the stiff and extreme cases suite: a report with figures in DIR
                                (default docs/stress); --quick: fewer, shorter cases
  mechgen help [TOPIC]          this text, or the help of a command: run, list, bench,
                                work-precision, stress, check, paper
  mechgen --version

Exit codes: 0 success, 1 simulation failure (reported with time, mode and state), 2 bad input.
Interrupted by SIGINT, SIGTERM or SIGHUP, mechgen removes the temporary files it was writing and
ends by the signal (status 130, 143, 129 in a shell).
";

pub const RUN_USAGE: &str = "\
Usage: mechgen run MODEL [options]

MODEL is the name of a compiled model (see 'mechgen list') or the path of a .toml model file,
which runs on the interpreted backend (no rebuild); - reads the model file from standard input
(named <stdin> in its diagnostics).

Options (also accepted as --name=value):
  --mode NAME          set of active constraints (default: the model's default mode)
  --t-end T            end time, > 0 (default 10); the run starts at t = 0
  --method NAME        integrator: dopri5 (default; Dormand-Prince 5(4)), dop853 (Dormand-
                       Prince 8(5,3)), radau5 (Radau IIA order 5, implicit, for stiff models),
                       rk4 (classical Runge-Kutta, fixed step: needs --dt)
  --rtol R             relative tolerance, >= 2.2e-15 (default 1e-8; not used by rk4)
  --atol A             absolute tolerance, >= 0 (default 1e-10; not used by rk4)
  --dt H               initial step, > 0 (default: chosen automatically); the fixed step of rk4
                       (at most 1e7 steps)
  --stabilization S    how drift off the constraint manifold is controlled (it is reported in
                       every case): auto (default: none, except that an accepted state is
                       projected where the reaction solve shows the drift amplified, near a
                       singular configuration); none; baumgarte (A u' = b - 2 alpha r - beta^2
                       phi, gains from --baumgarte, default 10); projection (the state projected
                       onto phi = 0 and r = 0 after every accepted step, least change in the M
                       metric)
  --baumgarte A[,B]    Baumgarte gains alpha = A and beta = B, > 0 (B = A if left out); implies
                       --stabilization baumgarte
  --set NAME=VALUE     set a parameter of the model by name (repeatable)
  --backend B          generated (default for compiled models) | interpreted (the model's
                       file, evaluated at run time; refused if it changed since the build)
  --no-switch          stop the run at the first unilateral release instead of switching to
                       the mode without that contact; the release is still located and
                       recorded (events, final state at the release)
  --csv FILE           write the trajectory as CSV: a header row t, every q, every u, every
                       output by name; a row at t = 0 and at every accepted step, or with
                       --sample at t0 + k*DT and at t_end. --csv - writes it to standard output,
                       and the summary (or --json) to standard error; a reader that goes away
                       (| head) stops the run, with exit code 0. The file is written under a temporary
                       name in the same directory and renamed when the run succeeds: a failed
                       or interrupted run (SIGINT, SIGTERM, SIGHUP) leaves no CSV and no
                       temporary file (and an existing FILE untouched). A symbolic link is
                       followed; a FIFO or device is written directly; the model file being run
                       is refused.
  --sample DT          sampling interval for --csv (needed), > 0, at most 1e7 rows (dense output)
  --json               print the summary as one JSON object on stdout (stderr with --csv -)
  -h, --help           this text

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
    approaches for real; a rank change of A inside a mode is recorded as an event (rank_change).

Exit codes: 0 success, 1 simulation failure, 2 bad input.
";

pub const CHECK_USAGE: &str = "\
Usage: mechgen check FILE

Parses, derives and checks a model file (or a scene file) as the build does, without compiling
anything: names, sizes and dependencies, then every declared mode at its consistent initial state
with the runtime's own algorithms (M positive definite, the position constraints solvable from
the guesses, the constraints consistent, nothing non-finite, the declared reactions able to
produce the constraint force). Prints the sizes, each mode's rows and rank at the initial state,
the sparsity of M and A, the reaction kernel, operation counts, generated lines and times.

Errors are reported as file:line:col with the line, a caret under the offending text and a hint,
all errors of the file together. FILE - reads the model from standard input (named <stdin>).

Exit codes: 0 the model passes, 2 bad input (errors in the file, or it cannot be read).
";

pub const LIST_USAGE: &str = "\
Usage: mechgen list

One line per compiled model: name, nq (coordinates), n (velocities), its modes with the
number of constraint rows of each, and the default mode.
";

/// Prints the error of a command, if any, and gives its exit code.
pub fn exit_code(result: Result<(), CliError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.rendered => {
            eprintln!("{}", e.message);
            ExitCode::from(e.code)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.code)
        }
    }
}

/// The study commands: parsed here ([`study_args`]), run elsewhere.
pub const STUDY_COMMANDS: &[&str] = &["work-precision", "paper", "bench", "stress"];

/// The study command that the command line `args` names, as its command (`mechgen bench …`) or
/// as a help topic (`mechgen help bench`), before its arguments are read.
pub fn study_command(args: &[String]) -> Option<&'static str> {
    let name = match args {
        [help, topic, ..] if help == "help" => topic,
        [command, ..] => command,
        [] => return None,
    };
    STUDY_COMMANDS.iter().copied().find(|c| c == name)
}

/// Runs a command of the CLI proper. A study command (or its help) is refused with exit 2: the
/// `mechgen` binary does not bring it here.
pub fn execute(command: Command) -> Result<(), CliError> {
    match command {
        Command::Help(HelpTopic::General) => emit(USAGE)?,
        Command::Help(HelpTopic::Run) => emit(RUN_USAGE)?,
        Command::Help(HelpTopic::List) => emit(LIST_USAGE)?,
        Command::Help(HelpTopic::Check) => emit(CHECK_USAGE)?,
        Command::Help(
            HelpTopic::Bench | HelpTopic::WorkPrecision | HelpTopic::Stress | HelpTopic::Paper,
        )
        | Command::WorkPrecision(_)
        | Command::Stress(_)
        | Command::Bench(_)
        | Command::Paper(_) => return Err(CliError::usage(
            "a study command (work-precision, paper, bench, stress) is not run by the CLI proper",
        )),
        Command::Version => emit(&format!("mechgen {}\n", env!("CARGO_PKG_VERSION")))?,
        Command::List => emit(&output::list(MODELS))?,
        Command::Check(file) => emit(&check::check(&file)?)?,
        Command::Run(run_args) => {
            let report = run::run(&run_args)?;
            let summary = if run_args.json {
                format!("{}\n", output::json(&report))
            } else {
                output::human(&report)
            };
            // With the CSV on standard output, the summary goes to standard error: never mixed.
            if run_args.csv.as_deref().is_some_and(output::is_stdout) {
                emit_stderr(&summary);
            } else {
                emit(&summary)?;
            }
            // A run whose answer cannot be trusted as complete exits 1, after its report.
            if let Some(why) = report.failure() {
                return Err(CliError::failure(why));
            }
        }
    }
    Ok(())
}

/// Writes `text` to standard output. A reader that went away (`mechgen run … | head -1`) ends the
/// output quietly, as for any Unix tool, and the command goes on to its exit code; any other
/// failure to write (a full disk behind `> file`) is a failure of the command.
pub fn emit(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::failure(format!("cannot write to standard output: {e}"))),
    }
}

/// Writes `text` to standard error; a failure there (a closed pipe) has nowhere to be reported.
pub fn emit_stderr(text: &str) {
    use std::io::Write;
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(text.as_bytes()).and_then(|()| err.flush());
}

/// `" (did you mean 'x'?)"` for the candidate closest to `word`, if it is close; else `""`.
pub fn suggest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let w = word.to_lowercase();
    let best = candidates
        .into_iter()
        .map(|c| (levenshtein(&w, &c.to_lowercase()), c))
        .min_by_key(|&(d, _)| d);
    match best {
        Some((d, c)) if d > 0 && d <= (word.chars().count() / 3).max(2) => {
            format!(" (did you mean '{c}'?)")
        }
        Some((0, c)) if c != word => format!(" (did you mean '{c}'?)"),
        _ => String::new(),
    }
}

/// Edit distance: insertions, deletions, substitutions and swaps of two neighbouring characters
/// (the optimal string alignment distance), so that a typo like `dop835` is one edit from
/// `dop853`, nearer than `dopri5`.
fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // Rows i − 2, i − 1 and i of the distance table.
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut row: Vec<usize> = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        row[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut d = (prev[j - 1] + cost).min(prev[j] + 1).min(row[j - 1] + 1);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(before[j - 2] + 1);
            }
            row[j] = d;
        }
        std::mem::swap(&mut before, &mut prev);
        std::mem::swap(&mut prev, &mut row);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn did_you_mean() {
        assert_eq!(levenshtein("pendulm", "pendulum"), 1);
        assert_eq!(suggest("pendulm", ["knife_edge", "pendulum"]), " (did you mean 'pendulum'?)");
        assert_eq!(suggest("xyz", ["knife_edge", "pendulum"]), "");
        assert_eq!(suggest("s2", ["S1", "S2"]), " (did you mean 'S2'?)");
        assert_eq!(levenshtein("dop835", "dop853"), 1);
        assert_eq!(levenshtein("", "abc"), 3);
        assert_eq!(levenshtein("kitten", "sitting"), 3);
        assert_eq!(
            suggest("dop835", ["rk4", "dopri5", "dop853", "radau5"]),
            " (did you mean 'dop853'?)"
        );
    }
}
