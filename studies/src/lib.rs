//! mechgen-studies: the studies that the `mechgen` command runs besides its CLI proper, and what
//! they are made of.
//!
//! - [`paper`]: `mechgen paper`, the seed paper's example (Figures 1–4 and its key numbers);
//! - [`stress`]: `mechgen stress`, the stiff and extreme cases suite and its report;
//! - [`work_precision`]: `mechgen work-precision`, error against cost of the integrators;
//! - [`bench`]: `mechgen bench`, generated code against the interpreter and the hand-written
//!   [`reference`] model (the sphere on two skew lines in S2, also measured by `benches/rhs.rs`);
//! - [`report`]: the figures ([`report::plot`]) and the accuracy study of the reaction formulas
//!   ([`report::conditioning`], in double-double: [`report::double_double`]).
//!
//! They run compiled models (`mechgen-models`) through the runtime and share the CLI's pieces
//! (`mechgen-cli`: its errors, argument parser, model resolution and the rule for written files).
//! [`dispatch`] runs a parsed command line: a study command here, any other in the CLI proper.
#![forbid(unsafe_code)]

pub mod bench;
pub mod paper;
pub mod reference;
pub mod release_map;
pub mod report;
pub mod rocking;
pub mod stress;
pub mod work_precision;

use mechgen_cli::args::Command;
use mechgen_cli::{emit, CliError};

/// Runs `command`: a study command here, every other by the CLI proper
/// ([`mechgen_cli::execute`]).
pub fn dispatch(command: Command) -> Result<(), CliError> {
    match command {
        Command::WorkPrecision(wp_args) => emit(&work_precision::work_precision(&wp_args)?),
        Command::Stress(stress_args) => stress::run(&stress_args),
        Command::Bench(bench_args) => {
            let report = bench::bench(&bench_args)?;
            if bench_args.json {
                emit(&format!("{}\n", bench::json(&report)))
            } else {
                emit(&bench::human(&report))
            }
        }
        Command::Paper(dir) => {
            emit(&paper::paper(&dir)?)?;
            emit(&format!("\nwritten into {}\n", dir.display()))
        }
        Command::Sweep(sweep_args) => {
            mechgen_cli::sweep::execute(&sweep_args, Some(&report::heat_map::write_heat_map))
        }
        command => mechgen_cli::execute(command),
    }
}
