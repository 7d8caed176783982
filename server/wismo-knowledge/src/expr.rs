//! Resolved expressions: what `resolve` makes of an expression of the rule text and what
//! `eval` evaluates (variables and functions are indices here, built-ins an enum).

use crate::syntax::BinOp;
use crate::value::{Sym, Value};

/// The slot index that stands for "the fact itself" in a [`VarLoc`].
pub(crate) const FACT_SLOT: u16 = u16::MAX;

/// Where a variable's value comes from: a slot of the fact matched by a condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct VarLoc {
    pub cond: u16,
    pub slot: u16,
}

/// Built-in functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Builtin {
    Abs,
    Min,
    Max,
    Mod,
    Atan,
    Atan2,
    Pi,
    Sqrt,
    Integer,
    Float,
    Offset,
}

impl Builtin {
    pub(crate) fn lookup(name: &str) -> Option<(Builtin, usize)> {
        Some(match name {
            "abs" => (Builtin::Abs, 1),
            "min" => (Builtin::Min, 2),
            "max" => (Builtin::Max, 2),
            "mod" => (Builtin::Mod, 2),
            "atan" => (Builtin::Atan, 1),
            "atan2" => (Builtin::Atan2, 2),
            "pi" => (Builtin::Pi, 0),
            "sqrt" => (Builtin::Sqrt, 1),
            "integer" => (Builtin::Integer, 1),
            "float" => (Builtin::Float, 1),
            "offset" => (Builtin::Offset, 4),
            _ => return None,
        })
    }
}

/// A resolved expression.
#[derive(Clone, Debug)]
pub(crate) enum RExpr {
    Lit(Value),
    Var(VarLoc),
    Local(u16),
    Attr(Box<RExpr>, Sym),
    Builtin(Builtin, Vec<RExpr>),
    User(u32, Vec<RExpr>),
    Pos(Sym, Box<RExpr>),
    Bin(BinOp, Box<RExpr>, Box<RExpr>),
    Neg(Box<RExpr>),
    Not(Box<RExpr>),
    If(Box<RExpr>, Box<RExpr>, Box<RExpr>),
    Let(u16, Box<RExpr>, Box<RExpr>),
}

impl RExpr {
    /// True if the expression reads no variable of the rule (it may still read frames).
    pub(crate) fn is_const(&self) -> bool {
        match self {
            RExpr::Lit(_) | RExpr::Local(_) => true,
            RExpr::Var(_) => false,
            RExpr::Attr(a, _) | RExpr::Pos(_, a) | RExpr::Neg(a) | RExpr::Not(a) => a.is_const(),
            RExpr::Builtin(_, args) | RExpr::User(_, args) => args.iter().all(RExpr::is_const),
            RExpr::Bin(_, a, b) | RExpr::Let(_, a, b) => a.is_const() && b.is_const(),
            RExpr::If(a, b, c) => a.is_const() && b.is_const() && c.is_const(),
        }
    }
}
