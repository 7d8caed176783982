//! The lexer: rule text into tokens with spans; a character it does not know is a
//! diagnostic and is skipped.

use crate::diag::{Diagnostic, Span};

#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
    Ident(String),
    Var(String),
    Int(i64),
    Float(f64),
    Str(String),
    Punct(&'static str),
    Eof,
}

impl Tok {
    pub(super) fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("`{s}`"),
            Tok::Var(s) => format!("`?{s}`"),
            Tok::Int(i) => format!("`{i}`"),
            Tok::Float(x) => format!("`{x}`"),
            Tok::Str(s) => format!("string {s:?}"),
            Tok::Punct(p) => format!("`{p}`"),
            Tok::Eof => "end of file".to_string(),
        }
    }
}

const PUNCTS: &[&str] = &[
    "<-", "==", "!=", "<=", ">=", "(", ")", ",", ":", ".", "=", "<", ">", "+", "-", "*", "/", "%",
    "&", "|", "~",
];

pub(super) fn lex(src: &str, file: &str, diags: &mut Vec<Diagnostic>) -> Vec<(Tok, Span)> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = 1u32;
    let mut line_start = 0usize;
    // Columns count characters. They are counted on from the previous span of the same line,
    // so that a long line costs linear time.
    let mut last = (0usize, 1u32);
    let mut span_at = |pos: usize, line: u32, line_start: usize| {
        if last.0 < line_start {
            last = (line_start, 1);
        }
        last.1 += src[last.0..pos].chars().count() as u32;
        last.0 = pos;
        Span { line, col: last.1 }
    };
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'\n' {
            i += 1;
            line += 1;
            line_start = i;
            continue;
        }
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if c == b'#' || c == b';' {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let span = span_at(i, line, line_start);
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push((Tok::Ident(src[start..i].to_string()), span));
            continue;
        }
        if c == b'?' {
            let start = i + 1;
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            if i == start {
                diags.push(Diagnostic::new(
                    file,
                    span,
                    "a variable name after `?`",
                    "`?` alone",
                ));
                continue;
            }
            out.push((Tok::Var(src[start..i].to_string()), span));
            continue;
        }
        if c.is_ascii_digit() {
            let start = i;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
            let mut is_float = false;
            if i + 1 < bytes.len() && bytes[i] == b'.' && bytes[i + 1].is_ascii_digit() {
                is_float = true;
                i += 1;
                while i < bytes.len() && bytes[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let save = i;
                i += 1;
                if i < bytes.len() && (bytes[i] == b'+' || bytes[i] == b'-') {
                    i += 1;
                }
                if i < bytes.len() && bytes[i].is_ascii_digit() {
                    is_float = true;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                } else {
                    i = save;
                }
            }
            let text = &src[start..i];
            if is_float {
                // `1e999` reads as infinity, which has no literal to print back as.
                match text.parse::<f64>() {
                    Ok(x) if x.is_finite() => out.push((Tok::Float(x), span)),
                    _ => diags.push(Diagnostic::new(
                        file,
                        span,
                        "a finite number",
                        &format!("`{text}`"),
                    )),
                }
            } else {
                match text.parse::<i64>() {
                    Ok(x) => out.push((Tok::Int(x), span)),
                    Err(_) => diags.push(Diagnostic::new(
                        file,
                        span,
                        "an integer that fits in 64 bits",
                        &format!("`{text}`"),
                    )),
                }
            }
            continue;
        }
        if c == b'"' {
            i += 1;
            let mut s = String::new();
            let mut closed = false;
            while i < bytes.len() {
                let ch = src[i..].chars().next().unwrap_or('\0');
                if ch == '"' {
                    i += 1;
                    closed = true;
                    break;
                }
                if ch == '\n' {
                    break;
                }
                // A backslash escapes the next character, but not the end of the line: a
                // string ends at the line (and the line count must see the newline).
                if ch == '\\' && i + 1 < bytes.len() && bytes[i + 1] != b'\n' {
                    let esc = src[i + 1..].chars().next().unwrap_or('\0');
                    s.push(match esc {
                        'n' => '\n',
                        't' => '\t',
                        other => other,
                    });
                    i += 1 + esc.len_utf8();
                    continue;
                }
                s.push(ch);
                i += ch.len_utf8();
            }
            if !closed {
                diags.push(Diagnostic::new(file, span, "a closing `\"`", "end of line"));
            }
            out.push((Tok::Str(s), span));
            continue;
        }
        if let Some(p) = PUNCTS.iter().find(|p| src[i..].starts_with(**p)) {
            i += p.len();
            out.push((Tok::Punct(p), span));
            continue;
        }
        let ch = src[i..].chars().next().unwrap_or('\0');
        diags.push(Diagnostic::new(
            file,
            span,
            "a token",
            &format!("character {ch:?}"),
        ));
        i += ch.len_utf8().max(1);
    }
    let span = span_at(bytes.len(), line, line_start);
    out.push((Tok::Eof, span));
    out
}
