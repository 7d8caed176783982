//! Reading CLIPS fact files (`(template (slot value) …)` per fact), such as the standard
//! Manners and Waltz inputs. Pure text processing: the caller reads the file.

use crate::engine::{Engine, EngineError};
use crate::value::Value;

/// An error in a CLIPS fact file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClipsFactsError {
    /// The text is not a sequence of `(template (slot value) …)` forms.
    #[error("line {line}: expected {expected}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// What was expected.
        expected: &'static str,
    },
    /// The engine rejected a fact (unknown template or slot).
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// Asserts every fact of a CLIPS fact file, in file order. Integers and floats become numbers,
/// everything else a symbol. Returns the number of facts read.
pub fn assert_clips_facts(engine: &mut Engine, text: &str) -> Result<usize, ClipsFactsError> {
    let mut tokens: Vec<(usize, &str)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split(';').next().unwrap_or("");
        let mut rest = line;
        while !rest.is_empty() {
            rest = rest.trim_start();
            if rest.is_empty() {
                break;
            }
            if rest.starts_with('(') || rest.starts_with(')') {
                tokens.push((i + 1, &rest[..1]));
                rest = &rest[1..];
                continue;
            }
            let end = rest
                .find(|c: char| c.is_whitespace() || c == '(' || c == ')')
                .unwrap_or(rest.len());
            tokens.push((i + 1, &rest[..end]));
            rest = &rest[end..];
        }
    }
    let mut n = 0;
    let mut i = 0;
    let line_of = |i: usize| tokens.get(i).map_or(0, |t| t.0);
    while i < tokens.len() {
        if tokens[i].1 != "(" {
            return Err(ClipsFactsError::Syntax {
                line: line_of(i),
                expected: "`(` starting a fact",
            });
        }
        let Some((_, template)) = tokens.get(i + 1).copied() else {
            return Err(ClipsFactsError::Syntax {
                line: line_of(i),
                expected: "a template name",
            });
        };
        i += 2;
        let mut slots: Vec<(&str, Value)> = Vec::new();
        loop {
            match tokens.get(i).map(|t| t.1) {
                Some(")") => {
                    i += 1;
                    break;
                }
                Some("(") => {
                    let (Some(name), Some(value), Some(")")) = (
                        tokens.get(i + 1).map(|t| t.1),
                        tokens.get(i + 2).map(|t| t.1),
                        tokens.get(i + 3).map(|t| t.1),
                    ) else {
                        return Err(ClipsFactsError::Syntax {
                            line: line_of(i),
                            expected: "`(slot value)`",
                        });
                    };
                    let v = if let Ok(x) = value.parse::<i64>() {
                        Value::Int(x)
                    } else if let Ok(x) = value.parse::<f64>() {
                        Value::Float(x)
                    } else {
                        engine.sym(value.trim_matches('"'))
                    };
                    slots.push((name, v));
                    i += 4;
                }
                _ => {
                    return Err(ClipsFactsError::Syntax {
                        line: line_of(i),
                        expected: "`(slot value)` or `)`",
                    });
                }
            }
        }
        engine.assert_fact(template, &slots)?;
        n += 1;
    }
    Ok(n)
}
