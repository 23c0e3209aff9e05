//! mechgen: the compiled models (now the crate mechgen-models) and a hand-written reference.
#![forbid(unsafe_code)]

pub use mechgen_models as models;
pub use mechgen_runtime as runtime;

pub mod reference;
