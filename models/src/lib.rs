//! mechgen-models: the mechanical models of `models/*.toml`, compiled into Rust at build time.
//!
//! Every model file beside this crate's manifest is turned by `build.rs` (through
//! `mechgen-codegen`) into a module here, e.g. [`pendulum`], whose `Model` implements
//! [`mechgen_runtime::Model`] (re-exported as [`runtime`]); so are the n-link pendulums on a
//! cart (`nlink_1`, `nlink_2`, `nlink_5`, and with the feature `nlink-large` 10, 20, 50) and the
//! constraint families. [`models()`] lists them all as values (`mechgen_runtime::CompiledModel`:
//! the description, the file each was built from, a constructor behind `dyn DynModel`), which the
//! command line and the studies run; the models' runs are compiled here, once.
#![forbid(unsafe_code)]

pub use mechgen_runtime as runtime;

include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));
