//! The CSV of a run (`--csv PATH`).

use mechgen_driver::files::{CreateError, OutFile};
use mechgen_driver::CliError;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// The CSV of a run (`--csv PATH`), written by the rule of every file `mechgen` writes
/// ([`mechgen_driver::files`]): a symbolic link is followed, a FIFO or device written directly, a regular
/// file replaced atomically when the run succeeds (an existing file stays untouched on failure);
/// a directory, or the model file being run, is refused (bad input, exit 2). `--csv -` writes to
/// standard output.
pub struct CsvFile {
    out: CsvOut,
}

enum CsvOut {
    File(OutFile),
    Stdout(BufWriter<io::StdoutLock<'static>>),
}

/// The name of standard output in the summary and in messages.
const STDOUT_NAME: &str = "<stdout>";

impl CsvFile {
    /// Opens the destination (or creates the temporary file); a bad destination is bad input
    /// (exit 2). `model_file`: the model file being run, which the CSV must not replace.
    pub fn create(path: &Path, model_file: Option<&Path>) -> Result<Self, CliError> {
        if is_stdout(path) {
            return Ok(Self { out: CsvOut::Stdout(BufWriter::new(io::stdout().lock())) });
        }
        let shown = path.display();
        match OutFile::create(path, model_file) {
            Ok(out) => Ok(Self { out: CsvOut::File(out) }),
            Err(CreateError::Refused(why)) => {
                Err(CliError::usage(format!("--csv '{shown}' {why}")))
            }
            Err(CreateError::Open(e)) => {
                Err(CliError::usage(format!("cannot create the CSV '{shown}': {e}")))
            }
        }
    }

    /// The destination as shown: its path (symbolic links resolved), or `<stdout>`.
    pub fn shown(&self) -> String {
        match &self.out {
            CsvOut::File(f) => f.target().display().to_string(),
            CsvOut::Stdout(_) => STDOUT_NAME.to_string(),
        }
    }

    /// Whether `e`, from [`CsvFile::line`], says that the reader of standard output went away.
    pub fn reader_gone(&self, e: &io::Error) -> bool {
        matches!(self.out, CsvOut::Stdout(_)) && e.kind() == io::ErrorKind::BrokenPipe
    }

    /// Writes one comma-separated line.
    pub fn line<S: AsRef<str>>(&mut self, cells: impl IntoIterator<Item = S>) -> io::Result<()> {
        let w: &mut dyn Write = match &mut self.out {
            CsvOut::File(f) => f.writer()?,
            CsvOut::Stdout(w) => w,
        };
        for (i, c) in cells.into_iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            w.write_all(c.as_ref().as_bytes())?;
        }
        w.write_all(b"\n")
    }

    /// Flushes; a regular file is synced and renamed onto the destination. Dropped without it,
    /// the temporary file is removed. A reader of standard output that went away by now has had
    /// all it wanted: not an error.
    pub fn finish(self) -> io::Result<()> {
        match self.out {
            CsvOut::File(f) => f.finish(),
            CsvOut::Stdout(mut w) => match w.flush() {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                other => other,
            },
        }
    }
}

/// Whether `--csv PATH` means standard output (`-`).
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}
