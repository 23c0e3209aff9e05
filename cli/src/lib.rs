//! mechgen-cli: the command line of mechgen proper (docs/cli.md) — `list`, `run MODEL [options]`,
//! `check FILE`, `sweep MODEL [options]`, `sweep merge`, `completions SHELL`, help, `--version`;
//! exit codes 0/1/2 — as a library, with the
//! pieces every command shares: [`CliError`], the argument parser on clap ([`args`], which also
//! reads the options of the study commands, [`study_args`]), model resolution ([`run`]), output
//! formats ([`output`]), the one rule for every file written ([`files`], with the temporary-file
//! registry of [`cleanup`]), [`emit`] and [`suggest`].
//!
//! The study commands (`work-precision`, `paper`, `bench`, `stress`) are not run here: the
//! `mechgen` binary hands them to the crate that has them; [`execute`] refuses them.
#![recursion_limit = "256"] // the run summary is one `json!` object (cli/src/output.rs)
#![forbid(unsafe_code)]

pub mod args;
pub mod check;
pub mod cleanup;
pub mod files;
pub mod model_file;
pub mod output;
pub mod run;
pub mod study_args;
pub mod sweep;

use args::Command;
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
        Command::Print(text) => emit(&text)?,
        Command::WorkPrecision(_)
        | Command::Stress(_)
        | Command::Bench(_)
        | Command::Paper(_) => return Err(CliError::usage(
            "a study command (work-precision, paper, bench, stress) is not run by the CLI proper",
        )),
        Command::List => emit(&output::list(MODELS))?,
        Command::Check(file) => emit(&check::check(&file)?)?,
        // Without the studies' figures: `--plot` is refused.
        Command::Sweep(args) => sweep::execute(&args, None)?,
        Command::SweepMerge(args) => sweep::merge::execute(&args)?,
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
