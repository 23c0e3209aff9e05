//! mechgen-cli: the command line of `mechgen` (docs/cli.md), on clap — `list`, `run MODEL
//! [options]` (and `mechgen` alone: the main job), `sweep MODEL [options]`, `sweep merge`, `check
//! FILE`, `completions SHELL`, help, `--version`, and with the feature `studies` the study
//! commands `work-precision`, `bench`, `stress`, `paper` (their work is mechgen-studies'); exit
//! codes 0/1/2.
//!
//! One module per command, each with its options next to it: [`run`], [`sweep`], [`check`],
//! [`list`], [`study`]; the root parser ([`command`]) and the value parsers the commands share
//! ([`values`]). What the commands share below the command line (models by name or file, the
//! error with its exit code, the rule for every file written) is mechgen-driver's.
#![recursion_limit = "256"] // the run summary is one `json!` object (src/run/json.rs)
#![forbid(unsafe_code)]

pub mod check;
pub mod command;
pub mod list;
pub mod run;
#[cfg(feature = "studies")]
pub mod study;
pub mod sweep;
pub mod values;

use command::Command;
use mechgen_driver::{emit, CliError};
use std::process::ExitCode;

/// The study commands, which a build without the feature `studies` leaves out.
pub const STUDY_COMMANDS: &[&str] = &["work-precision", "paper", "bench", "stress"];

/// `mechgen` with the arguments after the program name: parses them, runs the command, prints
/// its error if any, and gives the exit code.
pub fn main(args: &[String]) -> ExitCode {
    mechgen_driver::cleanup::install();
    mechgen_driver::exit_code(parse_and_execute(args))
}

fn parse_and_execute(args: &[String]) -> Result<(), CliError> {
    #[cfg(not(feature = "studies"))]
    if let Some(name) = study_command(args) {
        // Refused before its arguments are read, with what would bring it.
        return Err(CliError::usage(format!(
            "'mechgen {name}' is absent: this mechgen was built without the studies feature \
             (a default feature; build with --features studies)"
        )));
    }
    execute(command::parse(args)?)
}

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

/// Runs a parsed command.
pub fn execute(command: Command) -> Result<(), CliError> {
    match command {
        Command::Print(text) => emit(&text),
        Command::List => emit(&list::list(mechgen_driver::models::compiled())),
        Command::Check(file) => emit(&check::check(&file)?),
        Command::Run(args) => run::execute(&args),
        Command::Sweep(sweep_command) => sweep::execute_command(&sweep_command),
        #[cfg(feature = "studies")]
        Command::WorkPrecision(args) => study::work_precision::execute(&args),
        #[cfg(feature = "studies")]
        Command::Bench(args) => study::bench::execute(&args),
        #[cfg(feature = "studies")]
        Command::Stress(args) => study::stress::execute(&args),
        #[cfg(feature = "studies")]
        Command::Paper(dir) => study::paper::execute(&dir),
    }
}
