//! How a symbol and a float are written in rule text, shared by the printer (`syntax`) and
//! the display of values (`value`): both must write what the lexer reads back.

use std::fmt;

/// Words with a fixed meaning in rule text (the item keywords among them); they cannot be used
/// as bare symbols.
pub(crate) const RESERVED: &[&str] = &[
    "rule", "template", "function", "facts", "class", "instance", "operator", "when", "then",
    "not", "test", "isa", "kind", "salience", "if", "else", "let", "in", "and", "or", "nil",
];

/// True if `name` can be written without quotes.
pub(crate) fn is_plain_ident(name: &str) -> bool {
    let mut chars = name.chars();
    let Some(first) = chars.next() else {
        return false;
    };
    (first.is_ascii_alphabetic() || first == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !RESERVED.contains(&name)
        && name != "_"
}

/// Formats a float so that it reads back as a float (always with a decimal point).
pub(crate) fn format_float(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

/// Writes a symbol bare when it lexes as an identifier, quoted otherwise.
pub(crate) fn write_symbol(f: &mut impl fmt::Write, name: &str) -> fmt::Result {
    if is_plain_ident(name) {
        write!(f, "{name}")
    } else {
        write!(f, "\"")?;
        for c in name.chars() {
            match c {
                '"' => write!(f, "\\\"")?,
                '\\' => write!(f, "\\\\")?,
                '\n' => write!(f, "\\n")?,
                c => write!(f, "{c}")?,
            }
        }
        write!(f, "\"")
    }
}
