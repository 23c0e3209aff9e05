//! What a model path on the command line is, and reading it within bounds: one rule for every
//! subcommand (`run`, `check`, `bench`, `work-precision`).
//!
//! A model file must be a regular file (a symlink is followed) of at most [`MAX_MODEL_BYTES`],
//! in UTF-8; `-` is standard input, read within the same bounds and named `<stdin>` in
//! diagnostics. Anything else is refused with a message that says what the path is, before a byte
//! is read: a directory, a FIFO (whose reader would block until a writer comes), a device
//! (`/dev/zero` never ends), a symlink loop. The size is checked on the metadata and again while
//! reading, so a file that grows meanwhile cannot exhaust memory.

use super::CliError;
use std::io::Read;
use std::path::Path;

/// The largest model file read: 16 MiB. The largest file in `models/` is about 10 KB; a
/// generated model file of a large system (thousands of bodies) fits many times over.
pub const MAX_MODEL_BYTES: u64 = 16 * 1024 * 1024;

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
        || name.ends_with(".toml") || name.contains('/') || name.contains(std::path::MAIN_SEPARATOR) || Path::new(name).symlink_metadata().is_ok()
}

/// The text of model file `path`, or a usage error (exit 2) saying why it cannot be one.
pub fn read(path: &str) -> Result<String, CliError> {
    if path == STDIN {
        return read_stdin();
    }
    let bad = |why: String| CliError::usage(format!("model file '{path}' {why}"));
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => match Path::new(path).symlink_metadata() {
            Ok(_) => bad("is a symbolic link to nothing".into()),
            Err(_) => bad("does not exist".into()),
        },
        _ => bad(format!("cannot be read: {e}")),
    })?;
    if !meta.is_file() {
        return Err(bad(format!("is {}, not a regular file", kind_of(&meta))));
    }
    if meta.len() > MAX_MODEL_BYTES {
        return Err(bad(format!("has {} bytes; model files are limited to {MAX_MODEL_BYTES} bytes (16 MiB)", meta.len())));
    }
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot be read: {e}")))?;
    let mut bytes = Vec::new();
    file.take(MAX_MODEL_BYTES + 1).read_to_end(&mut bytes).map_err(|e| bad(format!("cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(bad(format!("grew beyond {MAX_MODEL_BYTES} bytes (16 MiB) while it was read")));
    }
    utf8(bytes, path)
}

/// The model text on standard input: at most [`MAX_MODEL_BYTES`] are taken (one more is read to
/// tell that there are more), in UTF-8.
fn read_stdin() -> Result<String, CliError> {
    let mut bytes = Vec::new();
    std::io::stdin()
        .lock()
        .take(MAX_MODEL_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| CliError::usage(format!("the model on standard input cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(CliError::usage(format!(
            "the model on standard input has more than {MAX_MODEL_BYTES} bytes (16 MiB), the limit of model files"
        )));
    }
    utf8(bytes, display_name(STDIN))
}

/// `bytes` as text, or an error at `name:line:col` of the first byte that is not UTF-8.
fn utf8(bytes: Vec<u8>, name: &str) -> Result<String, CliError> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let (line, col) = line_col(&bytes[..at]);
        CliError::usage(format!("{name}:{line}:{col}: the model file is not valid UTF-8 there (byte 0x{:02x}); save it as UTF-8", bytes[at]))
    })
}

/// Line and column (1-based, in characters) just after the valid UTF-8 text `before`.
fn line_col(before: &[u8]) -> (usize, usize) {
    let text = std::str::from_utf8(before).unwrap_or("");
    let line = text.matches('\n').count() + 1;
    let col = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// What a path that is not a regular file is, in words.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if meta.is_dir() {
        "a directory"
    } else {
        "not a file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_of_the_first_bad_byte() {
        assert_eq!(line_col(b""), (1, 1));
        assert_eq!(line_col(b"ab"), (1, 3));
        assert_eq!(line_col(b"a\nbc"), (2, 3));
        assert_eq!(line_col("x\n\u{e9}t\u{e9} ".as_bytes()), (2, 5));
    }
}
