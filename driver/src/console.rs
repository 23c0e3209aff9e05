//! Standard output and error as a Unix tool writes them: a reader that went away ends the output
//! quietly; the exit code says how the command ended.

use crate::error::CliError;
use std::io::Write;
use std::process::ExitCode;

/// Prints the error of a command, if any, and gives its exit code.
pub fn exit_code(result: Result<(), CliError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.rendered => {
            eprintln!("{}", e.message);
            ExitCode::from(e.code)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.code)
        }
    }
}

/// Writes `text` to standard output. A reader that went away (`mechgen run … | head -1`) ends the
/// output quietly, as for any Unix tool, and the command goes on to its exit code; any other
/// failure to write (a full disk behind `> file`) is a failure of the command.
pub fn emit(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::failure(format!("cannot write to standard output: {e}"))),
    }
}

/// Writes `text` to standard error; a failure there (a closed pipe) has nowhere to be reported.
pub fn emit_stderr(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(text.as_bytes()).and_then(|()| err.flush());
}
