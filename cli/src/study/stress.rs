//! `mechgen stress [--out DIR] [--quick]`: its options, for [`mechgen_studies::stress`], which
//! runs the suite and writes its report.

use super::values::out_dir;
use clap::Args;
use mechgen_driver::CliError;
use mechgen_studies::stress::StressArgs;
use std::path::PathBuf;

/// `mechgen stress`.
#[derive(Args, Debug)]
#[command(after_help = "Exit codes: 0 success, 1 a failure, 2 bad input.")]
pub(crate) struct StressCli {
    /// Where the report and its figures go
    #[arg(long, value_name = "DIR", default_value = "docs/stress", value_parser = out_dir,
          allow_hyphen_values = true)]
    pub(crate) out: PathBuf,
    /// Fewer and shorter cases, with the same report layout
    #[arg(long)]
    pub(crate) quick: bool,
}

impl StressCli {
    pub(crate) fn resolve(self) -> StressArgs {
        StressArgs { out: self.out, quick: self.quick }
    }
}

/// Runs the suite; it prints where its report went.
pub fn execute(args: &StressArgs) -> Result<(), CliError> {
    mechgen_studies::stress::run(args)
}
