//! The `mechgen` command: the command line of `mechgen-cli` (docs/cli.md). With the default
//! feature `studies` it has the study commands of `mechgen-studies` (`work-precision`, `paper`,
//! `bench`, `stress`); built without it, they are absent from the parser, its help and its
//! completions: they exit 2 naming the feature, and `mechgen --help` says so.
#![forbid(unsafe_code)]

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> =
        std::env::args_os().skip(1).map(|a| a.to_string_lossy().into_owned()).collect();
    mechgen_cli::main(&args)
}
