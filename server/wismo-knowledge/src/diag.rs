//! Diagnostics: file:line:col, what was expected and what was found.

use std::fmt;

/// A position in a source file (1-based line and column, in characters).
///
/// Spans compare equal regardless of position so that syntax trees compare structurally
/// (parse → print → parse is the identity up to layout).
#[derive(Clone, Copy, Debug, Default, Eq)]
pub struct Span {
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub col: u32,
}

impl PartialEq for Span {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

/// An error found while loading rules or facts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// File name as given to the loader.
    pub file: String,
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub col: u32,
    /// What the loader expected.
    pub expected: String,
    /// What it found instead.
    pub found: String,
}

impl Diagnostic {
    pub(crate) fn new(file: &str, span: Span, expected: &str, found: &str) -> Diagnostic {
        Diagnostic {
            file: file.to_string(),
            line: span.line,
            col: span.col,
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: error: expected {}, found {}",
            self.file, self.line, self.col, self.expected, self.found
        )
    }
}
