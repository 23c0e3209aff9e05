//! Every file `mechgen` writes (the CSV of a run, the reports and figures of `paper`,
//! `work-precision` and `stress`), by one rule, so that nothing is clobbered:
//!
//! - a symbolic link is followed, and its target is written (the link stays);
//! - a regular file, or nothing yet, is written atomically: a temporary file beside it, created
//!   new (`O_EXCL`) under a name no one can plant in advance (a random part), registered for
//!   removal on SIGINT, SIGTERM and SIGHUP ([`crate::cleanup`]), renamed onto the destination when
//!   complete, removed otherwise — an existing file stays untouched on failure;
//! - a FIFO or a character device (a terminal, a pipe given as a path) is written directly;
//! - a directory, or a file that must not be replaced (the model file being run), is refused:
//!   [`Refused`], bad input (exit 2).

use crate::cleanup::TempFile;
use crate::error::CliError;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A destination that cannot be written by the rule above: what it is ("is a directory").
#[derive(Debug)]
pub struct Refused(pub String);

impl fmt::Display for Refused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Refused {}

/// Why [`OutFile::create`] cannot write a destination.
#[derive(Debug)]
pub enum CreateError {
    /// The destination is not one to write ([`Refused`]: bad input).
    Refused(Refused),
    /// Opening or creating failed.
    Open(io::Error),
}

impl From<CreateError> for io::Error {
    fn from(e: CreateError) -> Self {
        match e {
            CreateError::Refused(r) => io::Error::new(io::ErrorKind::InvalidInput, r),
            CreateError::Open(e) => e,
        }
    }
}

/// `context: e` as a command's error: bad input (exit 2) when `e` is a [`Refused`]
/// destination, a failure (exit 1) otherwise.
pub fn cli_error(context: &str, e: &io::Error) -> CliError {
    if e.get_ref().is_some_and(|inner| inner.is::<Refused>()) {
        CliError::usage(format!("{context}: {e}"))
    } else {
        CliError::failure(format!("{context}: {e}"))
    }
}

/// An output file being written by the rule of this module.
pub struct OutFile {
    /// The destination (symbolic links resolved).
    target: PathBuf,
    /// The temporary file, `None` when the destination is written directly.
    temp: Option<TempFile>,
    writer: Option<BufWriter<File>>,
}

impl OutFile {
    /// Opens the destination `path` (or creates its temporary file). `protect`: a file that must
    /// not be replaced (the model file being run).
    pub fn create(path: &Path, protect: Option<&Path>) -> Result<Self, CreateError> {
        let refused = |what: &str| CreateError::Refused(Refused(what.to_string()));
        let target = resolve_links(path).map_err(CreateError::Refused)?;
        let meta = fs::metadata(&target).ok();
        if meta.as_ref().is_some_and(fs::Metadata::is_dir) {
            return Err(refused("is a directory"));
        }
        if let (Some(m), Some(protected)) =
            (meta.as_ref(), protect.and_then(|f| fs::metadata(f).ok()))
        {
            if same_file(m, &protected) {
                return Err(refused("is the model file being run; give another file"));
            }
        }
        if meta.as_ref().is_some_and(|m| !m.is_file()) {
            // A FIFO, a device: written as it is, never replaced.
            let file = OpenOptions::new().write(true).open(&target).map_err(CreateError::Open)?;
            return Ok(Self { target, temp: None, writer: Some(BufWriter::new(file)) });
        }
        let file_name = target
            .file_name()
            .ok_or_else(|| refused("has no file name"))?
            .to_string_lossy()
            .into_owned();
        let dir = target.parent().unwrap_or(Path::new(""));
        let mut last_error = None;
        for _ in 0..16 {
            match TempFile::create_new(dir.join(temp_name(&file_name))) {
                Ok((file, temp)) => {
                    return Ok(Self {
                        target,
                        temp: Some(temp),
                        writer: Some(BufWriter::new(file)),
                    })
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_error = Some(e),
                Err(e) => return Err(CreateError::Open(e)),
            }
        }
        Err(CreateError::Open(
            last_error.unwrap_or_else(|| io::Error::other("no temporary file could be created")),
        ))
    }

    /// The destination (symbolic links resolved).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file, while there is one.
    #[cfg(test)]
    pub fn temp(&self) -> Option<&Path> {
        self.temp.as_ref().map(TempFile::path)
    }

    pub fn writer(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.writer.as_mut().ok_or_else(|| io::Error::other("file already closed"))
    }

    /// Flushes; a temporary file is synced and renamed onto the destination.
    pub fn finish(mut self) -> io::Result<()> {
        let w = self.writer.take().ok_or_else(|| io::Error::other("file already closed"))?;
        let file = w.into_inner().map_err(io::IntoInnerError::into_error)?;
        if let Some(temp) = self.temp.take() {
            file.sync_all()?;
            drop(file);
            temp.persist(&self.target)?;
        }
        Ok(())
    }
}

impl Drop for OutFile {
    fn drop(&mut self) {
        // Closed before the temporary file (if still there) is removed by its own drop.
        drop(self.writer.take());
    }
}

/// Writes `bytes` to `path` by the rule of this module, in one go. A refused destination is an
/// error of kind `InvalidInput` whose inner error is a [`Refused`] naming `path` (see
/// [`cli_error`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut out = OutFile::create(path, None).map_err(|e| match e {
        CreateError::Refused(why) => {
            CreateError::Refused(Refused(format!("'{}' {why}", path.display())))
        }
        open => open,
    })?;
    out.writer()?.write_all(bytes)?;
    out.finish()
}

/// `path` with its symbolic links followed (also to a target that does not exist yet); at most
/// 40 links, as the kernel allows.
fn resolve_links(path: &Path) -> Result<PathBuf, Refused> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p)
                    .map_err(|e| Refused(format!("is a symbolic link that cannot be read: {e}")))?;
                p = if link.is_absolute() {
                    link
                } else {
                    p.parent().unwrap_or(Path::new("")).join(link)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(Refused("has too many levels of symbolic links".into()))
}

/// Whether two metadata describe the same file (device and inode; on other systems, never).
fn same_file(a: &fs::Metadata, b: &fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        a.dev() == b.dev() && a.ino() == b.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        false
    }
}

/// `.NAME.RANDOM.tmp`, with `NAME` cut so that the whole stays within 255 bytes, and 64 random
/// bits (std's randomly seeded hasher) so that the name cannot be guessed and planted.
fn temp_name(file_name: &str) -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    let random = h.finish();
    let mut keep = file_name.len().min(200);
    while !file_name.is_char_boundary(keep) {
        keep -= 1;
    }
    format!(".{}.{random:016x}.tmp", &file_name[..keep])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mechgen-files-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_directory_is_refused_as_bad_input() {
        let d = dir("dir");
        let report = d.join("REPORT.md");
        fs::create_dir(&report).unwrap();
        let e = write_atomic(&report, b"x").unwrap_err();
        let c = cli_error("cannot write REPORT.md", &e);
        assert_eq!(
            (c.code, c.message),
            (2, format!("cannot write REPORT.md: '{}' is a directory", report.display()))
        );
        let e = write_atomic(&d.join("missing/REPORT.md"), b"x").unwrap_err();
        assert_eq!(cli_error("x", &e).code, 1, "{e}");
        assert_eq!(names(&d), ["REPORT.md"]);
        fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn fifos_are_written_directly() {
        let d = dir("fifo");
        let fifo = d.join("fig.svg");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"<svg/>").unwrap();
        assert_eq!(reader.join().unwrap(), b"<svg/>");
        use std::os::unix::fs::FileTypeExt;
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "still a FIFO");
        assert_eq!(names(&d), ["fig.svg"]);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn temporary_files_are_registered_until_renamed_and_fit_255_bytes() {
        let d = dir("registered");
        let long = d.join(format!("{}.png", "é".repeat(125)));
        let mut out = OutFile::create(&long, None).unwrap();
        let temp = out.temp().unwrap().to_path_buf();
        assert!(temp.file_name().unwrap().len() <= 255, "{temp:?}");
        assert!(super::super::cleanup::registered().contains(&temp));
        out.writer().unwrap().write_all(b"png").unwrap();
        out.finish().unwrap();
        assert!(!super::super::cleanup::registered().contains(&temp));
        assert_eq!(fs::read(&long).unwrap(), b"png");

        let out = OutFile::create(&d.join("dropped"), None).unwrap();
        let temp = out.temp().unwrap().to_path_buf();
        drop(out);
        assert!(!temp.exists() && !super::super::cleanup::registered().contains(&temp));
        assert_eq!(names(&d).len(), 1);
        fs::remove_dir_all(&d).unwrap();
    }
}
