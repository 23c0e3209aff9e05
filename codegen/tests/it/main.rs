//! The integration tests of mechgen-codegen, one binary (one link) with a module per subject.
//! Run one subject with a filter: `cargo test -p mechgen-codegen --test it golden`.

mod bad_models;
mod diagnostics;
mod fuzz;
mod golden;
mod interned_info;
mod long_expressions;
mod reaction_check;
