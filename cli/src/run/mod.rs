//! `mechgen run MODEL [options]` (and `mechgen` without a command): one simulation, its summary
//! (for people, or `--json`) and its CSV.
//!
//! - [`args`]: the options, as clap parses them and as the run takes them;
//! - [`runner`]: the run itself, on the model resolved as one `dyn DynModel`;
//! - [`report`]: what a run reports, independent of the model, and when it fails;
//! - [`human`], [`json`]: the summary; [`csv`]: the trajectory.

pub mod args;
pub mod csv;
pub mod human;
pub mod json;
pub mod report;
pub mod runner;

use args::RunArgs;
use mechgen_driver::{emit, emit_stderr, CliError};

/// Runs `args`, prints the summary, and fails (exit 1, after the summary) when the run's answer
/// cannot be trusted as complete.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    let report = runner::run(args)?;
    let summary =
        if args.json { format!("{}\n", json::json(&report)) } else { human::human(&report) };
    // With the CSV on standard output, the summary goes to standard error: never mixed.
    if args.csv.as_deref().is_some_and(csv::is_stdout) {
        emit_stderr(&summary);
    } else {
        emit(&summary)?;
    }
    match report.failure() {
        Some(why) => Err(CliError::failure(why)),
        None => Ok(()),
    }
}
