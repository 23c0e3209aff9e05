//! mechgen-test-models: models that only the tests need, compiled by `build.rs`, so that the
//! command line's build (`mechgen-models`) does not compile them:
//!
//! - the model files of this folder (`coupled_p_form`, 31,000 generated lines, whose 9 × 9 `P` is
//!   inverted at run time, and `coupled_rates`, the same system with its rates given), as modules
//!   and the registry [`models`];
//! - [`in_pieces`]: some of the models again, emitted with every body of more than 16 operations
//!   in pieces of about 8, for the test that the pieces compute what the whole bodies do.
#![forbid(unsafe_code)]
// All generated code: clippy's lints allowed for the whole crate do not run at all (allowed only
// per module, as the generated modules do, they still run, and took over 3 minutes of
// `cargo clippy` on the 31,000 lines of `coupled_p_form`).
#![allow(clippy::all)]

include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));

/// Some of the models again, emitted with every body of more than 16 operations in pieces of
/// about 8 (`mechgen_codegen::Config::piece_ops`): for the test that the pieces compute what
/// the whole bodies do (`models/tests/it/pieces.rs`).
pub mod in_pieces {
    include!(concat!(env!("OUT_DIR"), "/in_pieces/nlink_5.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/pendulums_3.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/loop_chain_3.rs"));
    include!(concat!(env!("OUT_DIR"), "/in_pieces/sphere_skew_lines.rs"));

    /// The generated source of each of these modules, for the test that it is cut in pieces.
    pub const SOURCES: [&str; 4] = [
        include_str!(concat!(env!("OUT_DIR"), "/in_pieces/nlink_5.rs")),
        include_str!(concat!(env!("OUT_DIR"), "/in_pieces/pendulums_3.rs")),
        include_str!(concat!(env!("OUT_DIR"), "/in_pieces/loop_chain_3.rs")),
        include_str!(concat!(env!("OUT_DIR"), "/in_pieces/sphere_skew_lines.rs")),
    ];
}
