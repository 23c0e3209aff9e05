//! Reading a model file within bounds, for every reader of model files: the build
//! ([`crate::Config::compile`]), a scene's model file ([`crate::model::load_scene`]) and the
//! command line (`mechgen run` and `check`, whose `cli/src/model_file.rs` adds standard input).
//!
//! A model file must be a regular file (a symlink is followed) of at most [`MAX_SOURCE_BYTES`],
//! in UTF-8. Anything else is refused with what it is, before a byte is read: a directory, a FIFO
//! (whose reader would block until a writer comes), a device (`/dev/zero` never ends), a symlink
//! loop. The size is checked on the metadata and again while reading, so a file that grows
//! meanwhile cannot exhaust memory.

use std::io::Read;
use std::path::Path;

/// The largest model file read: 16 MiB. The largest file in `models/` is about 10 KB; a
/// generated model file of a large system fits many times over.
pub const MAX_SOURCE_BYTES: u64 = 16 * 1024 * 1024;

/// Why a model file cannot be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SourceError {
    /// What the path is or what failed, to follow its name: "is a FIFO (named pipe), not a
    /// regular file".
    Unreadable(String),
    /// The whole message, located: "`name:line:col`: the model file is not valid UTF-8 there …".
    NotUtf8(String),
}

impl SourceError {
    /// The message about the file `name`.
    pub fn message(&self, name: &str) -> String {
        match self {
            SourceError::Unreadable(why) => format!("model file '{name}' {why}"),
            SourceError::NotUtf8(m) => m.clone(),
        }
    }
}

/// The text of the model file at `path` (named `name` in messages).
pub fn read(path: &Path, name: &str) -> Result<String, SourceError> {
    let bad = SourceError::Unreadable;
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => match path.symlink_metadata() {
            Ok(_) => bad("is a symbolic link to nothing".into()),
            Err(_) => bad("does not exist".into()),
        },
        _ => bad(format!("cannot be read: {e}")),
    })?;
    if !meta.is_file() {
        return Err(bad(format!("is {}, not a regular file", kind_of(&meta))));
    }
    if meta.len() > MAX_SOURCE_BYTES {
        return Err(bad(format!(
            "has {} bytes; model files are limited to {MAX_SOURCE_BYTES} bytes (16 MiB)",
            meta.len()
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot be read: {e}")))?;
    let bytes = read_bounded(file).map_err(|e| bad(format!("cannot be read: {e}")))?;
    if bytes.len() as u64 > MAX_SOURCE_BYTES {
        return Err(bad(format!(
            "grew beyond {MAX_SOURCE_BYTES} bytes (16 MiB) while it was read"
        )));
    }
    utf8(bytes, name)
}

/// At most [`MAX_SOURCE_BYTES`] + 1 bytes of `reader` (one more than allowed, to tell that
/// there are more).
pub fn read_bounded(reader: impl Read) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    reader.take(MAX_SOURCE_BYTES + 1).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// `bytes` as text, or an error at `name:line:col` of the first byte that is not UTF-8.
pub fn utf8(bytes: Vec<u8>, name: &str) -> Result<String, SourceError> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let (line, col) = line_col(&bytes[..at]);
        SourceError::NotUtf8(format!("{name}:{line}:{col}: the model file is not valid UTF-8 there (byte 0x{:02x}); save it as UTF-8", bytes[at]))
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
