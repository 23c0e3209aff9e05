//! The `mechgen` command; see [`cli`] and SPEC §8.
#![forbid(unsafe_code)]

mod cli;
mod report;

fn main() -> std::process::ExitCode {
    cli::cleanup::install();
    let args: Vec<String> =
        std::env::args_os().skip(1).map(|a| a.to_string_lossy().into_owned()).collect();
    cli::main(&args)
}
