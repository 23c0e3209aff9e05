//! `mechgen paper [--out DIR]`: the seed paper's example, by [`mechgen_studies::paper`].

use super::values::out_dir;
use clap::Args;
use mechgen_driver::{emit, CliError};
use std::path::{Path, PathBuf};

/// `mechgen paper`.
#[derive(Args, Debug)]
#[command(after_help = "Exit codes: 0 success, 1 a failure, 2 bad input.")]
pub(crate) struct PaperCli {
    /// Where the figures and the table go
    #[arg(long, value_name = "DIR", default_value = "out/paper", value_parser = out_dir,
          allow_hyphen_values = true)]
    pub(crate) out: PathBuf,
}

/// Writes the figures and the table into `dir`, and prints the table.
pub fn execute(dir: &Path) -> Result<(), CliError> {
    emit(&mechgen_studies::paper::paper(dir)?)?;
    emit(&format!("\nwritten into {}\n", dir.display()))
}
