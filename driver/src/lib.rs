//! mechgen-driver: what the commands of `mechgen` share below the command line, so that the
//! command line (`mechgen-cli`) and the studies (`mechgen-studies`) stand on it side by side:
//!
//! - [`models`]: a model named on the command line — a compiled model by name, or a model file
//!   run by the interpreter — as one value, `Box<dyn DynModel>` ([`models::resolve`]), with its
//!   mode and parameters resolved and its failures worded;
//! - [`CliError`]: a command's failure with its exit code (1 the run, 2 bad input);
//! - [`files`]: the one rule for every file a command writes (atomic, never clobbering), with the
//!   temporary files that an interrupted command removes ([`cleanup`]);
//! - [`model_file`]: what a model path is, and reading it within bounds;
//! - [`console`]: writing to standard output and error as a Unix tool does;
//! - [`text`]: how numbers and settings are written; [`suggest`]: "did you mean";
//! - [`heat_map`]: a heat map a sweep asks the studies to draw.
#![forbid(unsafe_code)]

pub mod cleanup;
pub mod console;
mod error;
pub mod files;
pub mod heat_map;
pub mod model_file;
pub mod models;
pub mod suggest;
pub mod text;

pub use console::{emit, emit_stderr, exit_code};
pub use error::CliError;
pub use suggest::suggest;
