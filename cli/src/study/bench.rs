//! `mechgen bench MODEL [options]`: its options, for [`mechgen_studies::bench`], which measures.

use super::values::seconds;
use crate::values::value;
use clap::Args;
use mechgen_driver::{emit, CliError};
use mechgen_studies::bench::{bench, human, json, BenchArgs, DEFAULT_SECONDS};

pub(crate) const BENCH_LONG_ABOUT: &str = "\
Times, for the compiled MODEL (generated code), its model file evaluated by the interpreter
(TapeModel), and, for the sphere in mode S2, the hand-written reference:
  rhs              one right-hand side ModeRhs::eval (q', M, F, A, b, reaction solve, u'),
                   through the build-time reaction kernel where the backend has one
  model_functions  the model functions alone: q', M, F, A, b
  reaction         one reaction solve (ReactionSolver::solve) on precomputed M, F, A, b
  step             one Dormand-Prince step of fixed size 1e-3 (7 right-hand sides)
  simulation       a whole simulate to t_end = 1 at rtol 1e-8, atol 1e-10
  simulation_dyn   the same through dyn DynModel, as 'mechgen run' runs it (the cost of
                   choosing the model at run time is the difference)
at the mode's consistent initial state; prints the median ns per call over 15 batches and the
ratios interpreted/generated and generated/hand-written. Numbers are from one run: they vary
with the machine and its load; nothing is asserted about them.";

/// `mechgen bench`.
#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 success, 1 a backend failed (e.g. no consistent initial state), 2 \
                  bad input."
)]
pub(crate) struct BenchCli {
    /// A compiled model's name (see 'mechgen list')
    pub(crate) model: String,
    /// Set of active constraints [default: the model's default mode]
    #[arg(long, value_name = "NAME", value_parser = value, allow_hyphen_values = true)]
    pub(crate) mode: Option<String>,
    /// One JSON object instead of the table
    ///
    /// One JSON object: {"model", "mode", "rhs": {"generated_ns", "interpreted_ns",
    /// "hand_written_ns", "interpreted_over_generated", "generated_over_hand_written"},
    /// "model_functions": {..}, "reaction": {..}, "step": {..}, "simulation": {..},
    /// "simulation_dyn": {..}}; null where a backend is absent
    #[arg(long)]
    pub(crate) json: bool,
    /// Time per measurement and backend, > 0 and at most 3600 (an hour)
    #[arg(long, value_name = "S", default_value_t = DEFAULT_SECONDS, value_parser = seconds,
          allow_hyphen_values = true)]
    pub(crate) seconds: f64,
}

impl BenchCli {
    pub(crate) fn resolve(self) -> BenchArgs {
        BenchArgs {
            mode: self.mode,
            json: self.json,
            seconds: self.seconds,
            ..BenchArgs::new(&self.model)
        }
    }
}

/// Measures and prints the table (or `--json`).
pub fn execute(args: &BenchArgs) -> Result<(), CliError> {
    let report = bench(args)?;
    if args.json {
        emit(&format!("{}\n", json(&report)))
    } else {
        emit(&human(&report))
    }
}
