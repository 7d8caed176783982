//! Values, interned symbols and symbolic positions.

use std::collections::HashMap;
use std::fmt;
use std::hash::{Hash, Hasher};
use std::sync::Arc;

use crate::text::{format_float, write_symbol};

/// An interned symbol: an index into a [`Symbols`] table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Sym(pub u32);

/// The symbol table shared by a rule base and the engines built from it.
///
/// Interning makes symbol comparison and hashing cheap in the match network.
#[derive(Clone, Debug, Default)]
pub struct Symbols {
    names: Vec<Arc<str>>,
    index: HashMap<Arc<str>, Sym>,
}

impl Symbols {
    /// Returns the symbol for `name`, interning it if it is new.
    pub fn intern(&mut self, name: &str) -> Sym {
        if let Some(sym) = self.index.get(name) {
            return *sym;
        }
        let sym = Sym(self.names.len() as u32);
        let name: Arc<str> = Arc::from(name);
        self.names.push(name.clone());
        self.index.insert(name, sym);
        sym
    }

    /// Returns the symbol for `name` if it has been interned.
    pub fn get(&self, name: &str) -> Option<Sym> {
        self.index.get(name).copied()
    }

    /// Returns the text of a symbol.
    pub fn name(&self, sym: Sym) -> &str {
        self.names.get(sym.0 as usize).map_or("<?>", |s| s)
    }
}

/// A symbolic position relative to an object, such as `pre(probe_1)` or `grip(probe_1)`, with an
/// optional offset in metres. Geometry stays outside this crate: the caller resolves the position.
#[derive(Clone, Debug, PartialEq)]
pub struct Position {
    /// The position name (`pre`, `grip`, …).
    pub kind: Sym,
    /// The object the position belongs to.
    pub object: Sym,
    /// Offset in metres in the object's frame.
    pub offset_m: [f64; 3],
}

/// A value in a fact slot, a binding or an expression result.
#[derive(Clone, Debug)]
pub enum Value {
    /// The absent value (CLIPS `nil`); the default of every template slot.
    Nil,
    /// An integer.
    Int(i64),
    /// A floating-point number.
    Float(f64),
    /// A symbol (names, symbolic states, quoted strings).
    Sym(Sym),
    /// A symbolic position relative to an object.
    Pos(Arc<Position>),
}

impl Value {
    /// The value as a number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// The value as a symbol, if it is one.
    pub fn as_sym(&self) -> Option<Sym> {
        match self {
            Value::Sym(s) => Some(*s),
            _ => None,
        }
    }

    /// True unless the value is `nil` or the symbol `false`-like zero; used for test results.
    pub fn is_nil(&self) -> bool {
        matches!(self, Value::Nil)
    }

    /// Renders the value with the given symbol table.
    pub fn display<'a>(&'a self, symbols: &'a Symbols) -> DisplayValue<'a> {
        DisplayValue {
            value: self,
            symbols,
        }
    }
}

/// Structural equality, as used for pattern matching: an integer never equals a float
/// (as in CLIPS `eq`); floats compare by bit pattern so that equality is consistent with hashing.
impl PartialEq for Value {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Value::Nil, Value::Nil) => true,
            (Value::Int(a), Value::Int(b)) => a == b,
            (Value::Float(a), Value::Float(b)) => a.to_bits() == b.to_bits(),
            (Value::Sym(a), Value::Sym(b)) => a == b,
            (Value::Pos(a), Value::Pos(b)) => {
                a.kind == b.kind
                    && a.object == b.object
                    && a.offset_m
                        .iter()
                        .zip(b.offset_m.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => false,
        }
    }
}

impl Eq for Value {}

impl Hash for Value {
    fn hash<H: Hasher>(&self, state: &mut H) {
        match self {
            Value::Nil => 0u8.hash(state),
            Value::Int(i) => {
                1u8.hash(state);
                i.hash(state);
            }
            Value::Float(f) => {
                2u8.hash(state);
                f.to_bits().hash(state);
            }
            Value::Sym(s) => {
                3u8.hash(state);
                s.hash(state);
            }
            Value::Pos(p) => {
                4u8.hash(state);
                p.kind.hash(state);
                p.object.hash(state);
                for x in p.offset_m {
                    x.to_bits().hash(state);
                }
            }
        }
    }
}

/// Helper returned by [`Value::display`].
pub struct DisplayValue<'a> {
    value: &'a Value,
    symbols: &'a Symbols,
}

impl fmt::Display for DisplayValue<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.value {
            Value::Nil => write!(f, "nil"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{}", format_float(*x)),
            Value::Sym(s) => write_symbol(f, self.symbols.name(*s)),
            Value::Pos(p) => {
                if p.offset_m == [0.0; 3] {
                    write!(
                        f,
                        "{}({})",
                        self.symbols.name(p.kind),
                        self.symbols.name(p.object)
                    )
                } else {
                    write!(
                        f,
                        "offset({}({}), {}, {}, {})",
                        self.symbols.name(p.kind),
                        self.symbols.name(p.object),
                        format_float(p.offset_m[0]),
                        format_float(p.offset_m[1]),
                        format_float(p.offset_m[2])
                    )
                }
            }
        }
    }
}
