//! Diagnostics located in model files: `file:line:col`, the line with a caret under the
//! offending text, and a hint. Errors are collected and reported together.

use std::fmt;
use std::ops::Range;

/// One error in a model file. `span` is a byte range into the file's text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub message: String,
    pub span: Range<usize>,
    pub hint: Option<String>,
}

impl Diagnostic {
    pub fn new(message: impl Into<String>, span: Range<usize>) -> Diagnostic {
        Diagnostic { message: message.into(), span, hint: None }
    }

    pub fn with_hint(mut self, hint: impl Into<String>) -> Diagnostic {
        self.hint = Some(hint.into());
        self
    }
}

/// All errors of one model file, with what is needed to render them.
#[derive(Clone, Debug)]
pub struct FileErrors {
    pub path: String,
    pub source: String,
    pub diagnostics: Vec<Diagnostic>,
}

/// 1-based line and column (in characters) of byte offset `at`.
pub fn line_col(source: &str, at: usize) -> (usize, usize) {
    let at = at.min(source.len());
    let before = &source[..floor_char_boundary(source, at)];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The longest source line quoted whole; a longer one (a generated model file's 60 KB sum) is
/// quoted as this many characters around the caret, with `…` where it is cut.
pub const MAX_QUOTED_CHARS: usize = 120;

/// The part of `text` to quote for a caret at character `at` underlining `width` characters:
/// the text shown, the caret's column in it, and the underline's width within it.
fn window(text: &str, at: usize, width: usize) -> (String, usize, usize) {
    let n = text.chars().count();
    if n <= MAX_QUOTED_CHARS {
        return (text.to_string(), at, width);
    }
    // A third of the window before the caret, the rest after it.
    let start = at.saturating_sub(MAX_QUOTED_CHARS / 3).min(n.saturating_sub(MAX_QUOTED_CHARS));
    let stop = (start + MAX_QUOTED_CHARS).min(n);
    let mut shown: String = text.chars().skip(start).take(stop - start).collect();
    let lead = usize::from(start > 0);
    if start > 0 {
        shown.insert(0, '…');
    }
    if stop < n {
        shown.push('…');
    }
    let caret_at = at - start + lead;
    let width = width.min(stop.saturating_sub(at)).max(1);
    (shown, caret_at, width)
}

impl FileErrors {
    /// One of the diagnostics as the file's errors show it, without the leading `error: `: its
    /// message, then `--> path:line:col`, the line, a caret under the span and the hint, each
    /// line ending in a newline (the form of a compiler's message, which says `error:` itself).
    pub fn located(&self, d: &Diagnostic) -> String {
        use std::fmt::Write;
        let mut f = String::new();
        let (line, col) = line_col(&self.source, d.span.start);
        let _ = writeln!(f, "{}", d.message);
        let gutter = line.to_string().len();
        let _ = writeln!(f, "{:gutter$}--> {}:{}:{}", "", self.path, line, col);
        let text = self.source.lines().nth(line - 1).unwrap_or("");
        let _ = writeln!(f, "{:gutter$} |", "");
        // Underline to the end of the span or of the line, whichever comes first.
        let line_chars = text.chars().count();
        let end = floor_char_boundary(&self.source, d.span.end.min(self.source.len()));
        let (end_line, end_col) = line_col(&self.source, end);
        let width = if end_line == line && end_col > col {
            end_col - col
        } else {
            line_chars.saturating_sub(col - 1).max(1)
        };
        let (shown, caret_at, width) = window(text, col - 1, width.max(1));
        let _ = writeln!(f, "{line} | {shown}");
        let _ = writeln!(f, "{:gutter$} | {}{}", "", " ".repeat(caret_at), "^".repeat(width));
        if let Some(h) = &d.hint {
            let _ = writeln!(f, "{:gutter$} = hint: {h}", "");
        }
        f
    }
}

impl fmt::Display for FileErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, d) in self.diagnostics.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "error: {}", self.located(d))?;
        }
        let n = self.diagnostics.len();
        write!(f, "{} error{} in {}", n, if n == 1 { "" } else { "s" }, self.path)
    }
}

impl std::error::Error for FileErrors {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_line_is_quoted_around_the_caret() {
        let long = format!("force = [\"{} + bad\"]", vec!["x"; 5000].join(" + "));
        let at = long.find("bad").unwrap();
        let e = FileErrors {
            path: "m.toml".into(),
            source: long.clone(),
            diagnostics: vec![Diagnostic::new("unknown name `bad`", at..at + 3)],
        };
        let text = e.to_string();
        let quoted = text.lines().find(|l| l.starts_with("1 | ")).unwrap();
        let caret = text.lines().find(|l| l.contains('^')).unwrap();
        assert!(
            quoted.chars().count() <= MAX_QUOTED_CHARS + 6 && quoted.starts_with("1 | …"),
            "{quoted}"
        );
        // The caret is under `bad`, three characters wide.
        let col = caret.find('^').unwrap();
        assert_eq!(caret.matches('^').count(), 3);
        assert_eq!(
            quoted.chars().skip(col).take(3).collect::<String>(),
            "bad",
            "{quoted}\n{caret}"
        );
        assert!(text.contains(&format!("--> m.toml:1:{}", at + 1)), "the column is the real one");
        // A short line is quoted whole.
        assert_eq!(window("abc", 1, 1), ("abc".to_string(), 1, 1));
    }

    #[test]
    fn renders_location_caret_and_hint() {
        let source = "[model]\nname = \"x\"\nfoo = \"a ^ 2\"\n".to_string();
        let at = source.find('^').unwrap();
        let e = FileErrors {
            path: "m.toml".into(),
            source,
            diagnostics: vec![Diagnostic::new("bad power", at..at + 1).with_hint("use powi")],
        };
        let text = e.to_string();
        assert!(text.contains("--> m.toml:3:10"), "{text}");
        assert!(text.contains("3 | foo = \"a ^ 2\"\n  |          ^\n  = hint: use powi"), "{text}");
    }
}
