//! mechgen: mechanical models compiled at build time, and what the `mechgen` command runs.
//!
//! Every file in `models/` is turned by `build.rs` (through `mechgen-codegen`) into a module here,
//! e.g. [`models::pendulum`], whose `Model` implements [`mechgen_runtime::Model`].
#![forbid(unsafe_code)]

pub use mechgen_runtime as runtime;

/// The compiled models (generated; see `models/*.toml`).
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));
}

pub mod reference;
