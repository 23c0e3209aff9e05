//! The integration tests of the `mechgen` binary, one test binary with a module per subject: each
//! runs the command (`CARGO_BIN_EXE_mechgen`) and checks what it prints, writes and exits with;
//! and the rules of the house on the source tree (`house`).
//! Run one subject with a filter: `cargo test -p mechgen --test it cli_bench`. The study
//! commands' tests need the feature `studies` (a default).

mod common;

mod cli;
mod cli_bad_models;
#[cfg(feature = "studies")]
mod cli_bench;
#[cfg(feature = "studies")]
mod cli_stress;
mod cli_sweep;
#[cfg(feature = "studies")]
mod cli_work_precision;
mod house;
mod runtime_failures;
