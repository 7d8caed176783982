//! The symbolic state as plain values of this crate: what the recorder stores, the log encodes
//! and the operator sees, independent of an engine's symbol table.

use std::fmt;

/// A value of the symbolic state (in the instruction log: `{"sym": …}`, `{"int": …}`,
/// `{"float": …}` or `{"pos": {"kind", "object", "offset_m"}}`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum StateValue {
    /// A symbol (`open`, `none`, an object's name).
    Sym(String),
    /// An integer.
    Int(i64),
    /// A number.
    Float(f64),
    /// A symbolic position of an object, such as `pre(probe_1)`, with an offset in the
    /// object's frame, metres.
    Pos {
        /// Position name (`pre`, `grip`, `place`, …).
        kind: String,
        /// The object it belongs to.
        object: String,
        /// Offset in the object's frame, metres.
        offset_m: [f64; 3],
    },
}

impl StateValue {
    /// A symbol.
    pub fn sym(s: &str) -> StateValue {
        StateValue::Sym(s.to_owned())
    }

    /// A position without offset.
    pub fn pos(kind: &str, object: &str) -> StateValue {
        StateValue::Pos {
            kind: kind.to_owned(),
            object: object.to_owned(),
            offset_m: [0.0; 3],
        }
    }

    /// The object this value refers to: the symbol itself or the position's object.
    pub fn object_ref(&self) -> Option<&str> {
        match self {
            StateValue::Sym(s) => Some(s),
            StateValue::Pos { object, .. } => Some(object),
            _ => None,
        }
    }

    /// The value as a number.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            StateValue::Int(i) => Some(*i as f64),
            StateValue::Float(f) => Some(*f),
            _ => None,
        }
    }
}

/// Formats a number the way the rule printer does: shortest round-trip form, with a `.0` for
/// integral values.
pub(crate) fn number_text(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

impl fmt::Display for StateValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateValue::Sym(s) => f.write_str(s),
            StateValue::Int(i) => write!(f, "{i}"),
            StateValue::Float(x) => f.write_str(&number_text(*x)),
            StateValue::Pos {
                kind,
                object,
                offset_m,
            } => {
                if *offset_m == [0.0; 3] {
                    write!(f, "{kind}({object})")
                } else {
                    write!(
                        f,
                        "offset({kind}({object}), {}, {}, {})",
                        number_text(offset_m[0]),
                        number_text(offset_m[1]),
                        number_text(offset_m[2])
                    )
                }
            }
        }
    }
}

/// One fact of the symbolic state: `subject.attribute = value`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct StateFact {
    /// Whose attribute (`robot`, `gripper`, an object).
    pub subject: String,
    /// The attribute.
    pub attribute: String,
    /// Its value.
    pub value: StateValue,
}

impl StateFact {
    /// A fact.
    pub fn new(subject: &str, attribute: &str, value: StateValue) -> StateFact {
        StateFact {
            subject: subject.to_owned(),
            attribute: attribute.to_owned(),
            value,
        }
    }

    /// `subject.attribute`.
    pub fn key(&self) -> (String, String) {
        (self.subject.clone(), self.attribute.clone())
    }
}

impl fmt::Display for StateFact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{} = {}", self.subject, self.attribute, self.value)
    }
}
