//! The `mechgen` command: the CLI proper (`mechgen-cli`: `list`, `run`, `check`, `completions`,
//! help; docs/cli.md) and, with the default feature `studies`, the study commands
//! (`mechgen-studies`: `work-precision`, `paper`, `bench`, `stress`). Built without that feature,
//! the study commands are absent from the parser, its help and its completions: they exit 2
//! naming the feature, and `mechgen --help` says so.
#![forbid(unsafe_code)]

use mechgen_cli::args;
use mechgen_cli::CliError;
use std::process::ExitCode;

fn main() -> ExitCode {
    mechgen_cli::cleanup::install();
    let args: Vec<String> =
        std::env::args_os().skip(1).map(|a| a.to_string_lossy().into_owned()).collect();
    mechgen_cli::exit_code(dispatch(&args))
}

/// Parses the command line and runs its command: a study command in mechgen-studies, which hands
/// every other to the CLI proper.
#[cfg(feature = "studies")]
fn dispatch(args: &[String]) -> Result<(), CliError> {
    mechgen_studies::dispatch(args::parse(args)?)
}

/// Without the studies: a study command (or its help) is refused before its arguments are read.
#[cfg(not(feature = "studies"))]
fn dispatch(args: &[String]) -> Result<(), CliError> {
    if let Some(name) = mechgen_cli::study_command(args) {
        return Err(CliError::usage(format!(
            "'mechgen {name}' is absent: this mechgen was built without the studies feature \
             (a default feature; build with --features studies)"
        )));
    }
    mechgen_cli::execute(args::parse(args)?)
}
