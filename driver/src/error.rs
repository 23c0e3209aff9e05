//! [`CliError`]: how a command fails, with its exit code.

use std::fmt;

/// A failure with its exit code: 1 simulation (or output) failure, 2 bad input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CliError {
    pub code: u8,
    pub message: String,
    /// The message is already a rendered report (model-file diagnostics with their own
    /// `error:` lines): print it as it is.
    pub rendered: bool,
}

impl CliError {
    /// Bad input (exit 2).
    pub fn usage(message: impl Into<String>) -> Self {
        Self { code: 2, message: message.into(), rendered: false }
    }
    /// The run itself failed (exit 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self { code: 1, message: message.into(), rendered: false }
    }
    /// Located errors in a model file (exit 2), rendered by the generator.
    pub fn diagnostics(rendered: impl Into<String>) -> Self {
        Self { code: 2, message: rendered.into(), rendered: true }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for CliError {}
