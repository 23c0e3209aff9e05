//! mechgen-codegen: model files to specialized Rust at build time.
#![forbid(unsafe_code)]

pub mod expr;
