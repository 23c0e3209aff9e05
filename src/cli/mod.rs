//! The `mechgen` command (SPEC §8): `list`, `run MODEL [options]`, help; exit codes 0/1/2.

pub mod args;
pub mod bench;
pub mod check;
pub mod output;
pub mod run;
pub mod paper;

use args::{Command, HelpTopic};
use mechgen::models::MODELS;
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
  mechgen run MODEL [options]   simulate a compiled model (options: mechgen run --help)
  mechgen paper [--out DIR]     the seed paper's example: Figures 1-4 (SVG, PNG) and a table
                                of its key numbers, into DIR (default out/paper)
  mechgen check FILE            parse, derive and check a model file at its initial state;
                                print sizes, ranks, sparsity, operation counts, times
  mechgen bench MODEL [options] time the right-hand side, reaction solve, one step and a whole
                                simulation: generated vs interpreted (vs hand-written for
                                sphere_skew_lines S2), medians and ratios (mechgen bench --help)
  mechgen help [run|list|bench] this text, or the help of a command
  mechgen --version

Exit codes: 0 success, 1 simulation failure (reported with time, mode and state), 2 bad input.
";

pub const RUN_USAGE: &str = "\
Usage: mechgen run MODEL [options]

MODEL is the name of a compiled model (see 'mechgen list') or the path of a .toml model file,
which runs on the interpreted backend (no rebuild).

Options (also accepted as --name=value):
  --mode NAME          set of active constraints (default: the model's default mode)
  --t-end T            end time, > 0 (default 10); the run starts at t = 0
  --method NAME        integrator; available: dopri5 (default)
  --rtol R             relative tolerance, > 0 (default 1e-8)
  --atol A             absolute tolerance, >= 0 (default 1e-10)
  --dt H               initial step, > 0 (default: chosen automatically)
  --set NAME=VALUE     set a parameter of the model by name (repeatable)
  --backend B          generated (default for compiled models) | interpreted (the model's
                       file, evaluated at run time; refused if it changed since the build)
  --no-switch          stop at the first unilateral release instead of switching modes.
                       Accepted, but models have no release events yet, so it changes nothing.
  --csv FILE           write the trajectory as CSV: a header row t, every q, every u, every
                       output by name; a row at t = 0 and at every accepted step, or with
                       --sample at t0 + k*DT and at t_end. The file is written under a temporary
                       name in the same directory and renamed when the run succeeds: a failed
                       run leaves no CSV (and an existing FILE untouched).
  --sample DT          sampling interval for --csv, > 0 (dense output of the integrator)
  --json               print the summary as one JSON object on stdout
  -h, --help           this text

Exit codes: 0 success, 1 simulation failure, 2 bad input.
";

pub const LIST_USAGE: &str = "\
Usage: mechgen list

One line per compiled model: name, nq (coordinates), n (velocities), its modes with the
number of constraint rows of each, and the default mode.
";

/// Runs the command line `args` (without the program name); prints and returns the exit code.
pub fn main(args: &[String]) -> ExitCode {
    match dispatch(args) {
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

fn dispatch(args: &[String]) -> Result<(), CliError> {
    match args::parse(args)? {
        Command::Help(HelpTopic::General) => print!("{USAGE}"),
        Command::Help(HelpTopic::Run) => print!("{RUN_USAGE}"),
        Command::Help(HelpTopic::List) => print!("{LIST_USAGE}"),
        Command::Help(HelpTopic::Bench) => print!("{}", bench::BENCH_USAGE),
        Command::Bench(bench_args) => {
            let report = bench::bench(&bench_args)?;
            if bench_args.json {
                println!("{}", bench::json(&report));
            } else {
                print!("{}", bench::human(&report));
            }
        }
        Command::Version => println!("mechgen {}", env!("CARGO_PKG_VERSION")),
        Command::List => print!("{}", output::list(MODELS)),
        Command::Paper(dir) => {
            print!("{}", paper::paper(&dir)?);
            println!("\nwritten into {}", dir.display());
        }
        Command::Check(file) => print!("{}", check::check(&file)?),
        Command::Run(run_args) => {
            let report = run::run(&run_args)?;
            if run_args.json {
                println!("{}", output::json(&report));
            } else {
                print!("{}", output::human(&report));
            }
        }
    }
    Ok(())
}

/// `" (did you mean 'x'?)"` for the candidate closest to `word`, if it is close; else `""`.
pub fn suggest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let w = word.to_lowercase();
    let best = candidates.into_iter().map(|c| (levenshtein(&w, &c.to_lowercase()), c)).min_by_key(|&(d, _)| d);
    match best {
        Some((d, c)) if d > 0 && d <= (word.chars().count() / 3).max(2) => format!(" (did you mean '{c}'?)"),
        Some((0, c)) if c != word => format!(" (did you mean '{c}'?)"),
        _ => String::new(),
    }
}

/// Edit distance (insertions, deletions, substitutions).
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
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
    }
}
