//! What a model path on the command line is, and reading it within bounds: one rule for every
//! subcommand (`run`, `check`, `bench`, `work-precision`).
//!
//! A model file must be a regular file (a symlink is followed) of at most [`MAX_MODEL_BYTES`],
//! in UTF-8; `-` is standard input, read within the same bounds and named `<stdin>` in
//! diagnostics. Anything else is refused with a message that says what the path is, before a byte
//! is read: a directory, a FIFO (whose reader would block until a writer comes), a device
//! (`/dev/zero` never ends), a symlink loop. The size is checked on the metadata and again while
//! reading, so a file that grows meanwhile cannot exhaust memory.

#[cfg(feature = "check")]
use crate::error::CliError;
#[cfg(feature = "check")]
use mechgen_codegen::source_file;
use std::path::Path;

/// The largest model file read: 16 MiB ([`source_file::MAX_SOURCE_BYTES`]).
#[cfg(feature = "check")]
pub const MAX_MODEL_BYTES: u64 = source_file::MAX_SOURCE_BYTES;

/// The model path that means standard input.
pub const STDIN: &str = "-";

/// `path` as diagnostics name it: itself, or `<stdin>` for [`STDIN`].
pub fn display_name(path: &str) -> &str {
    if path == STDIN {
        "<stdin>"
    } else {
        path
    }
}

/// Whether `name` is meant as a path rather than a compiled model's name: it names a file
/// (`.toml`), has a directory part, exists, or is `-` (standard input).
pub fn is_path(name: &str) -> bool {
    name == STDIN
        || name.ends_with(".toml")
        || name.contains('/')
        || name.contains(std::path::MAIN_SEPARATOR)
        || Path::new(name).symlink_metadata().is_ok()
}

/// The text of model file `path` (or standard input), or a usage error (exit 2) saying why it
/// cannot be one (the rules: [`source_file`]).
#[cfg(feature = "check")]
pub fn read(path: &str) -> Result<String, CliError> {
    if path == STDIN {
        return read_stdin();
    }
    source_file::read(Path::new(path), path).map_err(|e| CliError::usage(e.message(path)))
}

/// The model text on standard input: at most [`MAX_MODEL_BYTES`] are taken, in UTF-8.
#[cfg(feature = "check")]
fn read_stdin() -> Result<String, CliError> {
    let bytes = source_file::read_bounded(std::io::stdin().lock())
        .map_err(|e| CliError::usage(format!("the model on standard input cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(CliError::usage(format!(
            "the model on standard input has more than {MAX_MODEL_BYTES} bytes (16 MiB), the limit of model files"
        )));
    }
    source_file::utf8(bytes, display_name(STDIN))
        .map_err(|e| CliError::usage(e.message(display_name(STDIN))))
}
