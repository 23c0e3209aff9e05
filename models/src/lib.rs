//! mechgen-models: the mechanical models of `models/*.toml`, compiled into Rust at build time.
//!
//! Every model file beside this crate's manifest is turned by `build.rs` (through
//! `mechgen-codegen`) into a module here, e.g. [`pendulum`], whose `Model` implements
//! [`mechgen_runtime::Model`] (re-exported as [`runtime`]); so are the n-link pendulums on a
//! cart (`nlink_1`, `nlink_2`, `nlink_5`, and with the feature `nlink-large` 10, 20, 50).
//! [`MODELS`] lists them all, [`MODEL_FILES`] names the file each was built from, and
//! [`visit_model`] hands one, by name, to generic code.
#![forbid(unsafe_code)]

pub use mechgen_runtime as runtime;

include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));

/// Some of the models again, emitted with every body of more than 16 operations in pieces of
/// about 8 (`mechgen_codegen::Config::piece_ops`): for the test that the pieces compute what
/// the whole bodies do (tests/it/pieces.rs). Not for use.
#[doc(hidden)]
pub mod in_pieces {
    include!(concat!(env!("OUT_DIR"), "/in_pieces/nlink_5.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/pendulums_3.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/loop_chain_3.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/sphere_skew_lines.rs"));
}
