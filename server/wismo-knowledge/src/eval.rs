//! Expression evaluation over a partial match.

use std::sync::Arc;

use crate::expr::{Builtin, RExpr};
use crate::syntax::BinOp;
use crate::syntax::CmpOp;
use crate::value::{Position, Sym, Symbols, Value};

/// The symbol `false` (interned first by the loader).
pub(crate) const FALSE: Sym = Sym(0);
/// The symbol `true`.
pub(crate) const TRUE: Sym = Sym(1);

/// Truth of a value: everything but `nil` and `false` is true.
pub(crate) fn truthy(v: &Value) -> bool {
    !matches!(v, Value::Nil | Value::Sym(FALSE))
}

fn boolean(b: bool) -> Value {
    Value::Sym(if b { TRUE } else { FALSE })
}

/// What an expression can read: variables of the partial match, frame attributes, functions.
pub(crate) trait Env {
    /// The value of a rule variable.
    fn var(&self, cond: u16, slot: u16) -> Value;
    /// A static frame attribute of an object.
    fn attr(&self, object: &Value, attr: Sym) -> Value;
    /// A declared function's body and number of locals.
    fn function(&self, id: u32) -> Option<(&RExpr, u16)>;
}

/// An evaluation error.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct EvalError(pub String);

type R = Result<Value, EvalError>;

fn num(v: &Value, what: &str) -> Result<f64, EvalError> {
    v.as_f64()
        .ok_or_else(|| EvalError(format!("{what} expects a number")))
}

/// Compares two values: numbers numerically, anything else structurally (only `==`, `!=`).
#[inline]
pub(crate) fn compare(op: CmpOp, a: &Value, b: &Value) -> bool {
    if let (Some(x), Some(y)) = (a.as_f64(), b.as_f64()) {
        return match op {
            CmpOp::Eq => x == y,
            CmpOp::Ne => x != y,
            CmpOp::Lt => x < y,
            CmpOp::Le => x <= y,
            CmpOp::Gt => x > y,
            CmpOp::Ge => x >= y,
        };
    }
    match op {
        CmpOp::Eq => a == b,
        CmpOp::Ne => a != b,
        _ => false,
    }
}

/// How deep evaluation may nest, counting every subexpression and every function call. The
/// parser bounds the depth of one expression; this bounds a chain of calls (a recursive
/// function), so that evaluation ends with an error instead of overflowing the stack. One
/// level takes about 4.3 KiB of stack in a debug build, so 200 levels stay well inside a
/// 2 MiB thread stack.
const MAX_EVAL_DEPTH: u32 = 200;

/// Evaluates an expression. `locals` holds function parameters and `let` bindings; `depth` is
/// the nesting of the evaluation that asks (0 at the top).
pub(crate) fn eval(e: &RExpr, env: &dyn Env, locals: &mut Vec<Value>, depth: u32) -> R {
    if depth > MAX_EVAL_DEPTH {
        return Err(EvalError(format!(
            "expressions and function calls nested more than {MAX_EVAL_DEPTH} deep"
        )));
    }
    let depth = depth + 1;
    Ok(match e {
        RExpr::Lit(v) => v.clone(),
        RExpr::Var(l) => env.var(l.cond, l.slot),
        RExpr::Local(i) => locals.get(*i as usize).cloned().unwrap_or(Value::Nil),
        RExpr::Attr(o, a) => {
            let o = eval(o, env, locals, depth)?;
            env.attr(&o, *a)
        }
        RExpr::Pos(kind, obj) => match eval(obj, env, locals, depth)? {
            Value::Sym(object) => Value::Pos(Arc::new(Position {
                kind: *kind,
                object,
                offset_m: [0.0; 3],
            })),
            _ => return Err(EvalError("a position needs an object name".to_string())),
        },
        RExpr::Builtin(b, args) => {
            let mut vals = Vec::with_capacity(args.len());
            for a in args {
                vals.push(eval(a, env, locals, depth)?);
            }
            builtin(*b, &vals)?
        }
        RExpr::User(id, args) => {
            let Some((body, nlocals)) = env.function(*id) else {
                return Err(EvalError("function has no body".to_string()));
            };
            let mut frame = Vec::with_capacity(nlocals as usize);
            for a in args {
                frame.push(eval(a, env, locals, depth)?);
            }
            frame.resize(nlocals as usize, Value::Nil);
            eval(body, env, &mut frame, depth)?
        }
        RExpr::Bin(op, a, b) => match op {
            BinOp::And => {
                let a = eval(a, env, locals, depth)?;
                if !truthy(&a) {
                    return Ok(boolean(false));
                }
                boolean(truthy(&eval(b, env, locals, depth)?))
            }
            BinOp::Or => {
                let a = eval(a, env, locals, depth)?;
                if truthy(&a) {
                    return Ok(boolean(true));
                }
                boolean(truthy(&eval(b, env, locals, depth)?))
            }
            BinOp::Cmp(c) => {
                let a = eval(a, env, locals, depth)?;
                let b = eval(b, env, locals, depth)?;
                boolean(compare(*c, &a, &b))
            }
            _ => {
                let a = eval(a, env, locals, depth)?;
                let b = eval(b, env, locals, depth)?;
                arith(*op, &a, &b)?
            }
        },
        RExpr::Neg(a) => match eval(a, env, locals, depth)? {
            Value::Int(i) => Value::Int(i.wrapping_neg()),
            Value::Float(x) => Value::Float(-x),
            _ => return Err(EvalError("`-` expects a number".to_string())),
        },
        RExpr::Not(a) => boolean(!truthy(&eval(a, env, locals, depth)?)),
        RExpr::If(c, a, b) => {
            if truthy(&eval(c, env, locals, depth)?) {
                eval(a, env, locals, depth)?
            } else {
                eval(b, env, locals, depth)?
            }
        }
        RExpr::Let(slot, a, b) => {
            let v = eval(a, env, locals, depth)?;
            let i = *slot as usize;
            if locals.len() <= i {
                locals.resize(i + 1, Value::Nil);
            }
            locals[i] = v;
            eval(b, env, locals, depth)?
        }
    })
}

/// Arithmetic. Integers stay integers for `+ - * %`; `/` always gives a float, as in CLIPS.
fn arith(op: BinOp, a: &Value, b: &Value) -> R {
    if let (Value::Int(x), Value::Int(y)) = (a, b) {
        return Ok(match op {
            BinOp::Add => Value::Int(x.wrapping_add(*y)),
            BinOp::Sub => Value::Int(x.wrapping_sub(*y)),
            BinOp::Mul => Value::Int(x.wrapping_mul(*y)),
            BinOp::Rem => {
                if *y == 0 {
                    return Err(EvalError("remainder by zero".to_string()));
                }
                Value::Int(x.wrapping_rem(*y))
            }
            BinOp::Div => {
                if *y == 0 {
                    return Err(EvalError("division by zero".to_string()));
                }
                Value::Float(*x as f64 / *y as f64)
            }
            _ => return Err(EvalError("not an arithmetic operator".to_string())),
        });
    }
    let x = num(a, "arithmetic")?;
    let y = num(b, "arithmetic")?;
    Ok(Value::Float(match op {
        BinOp::Add => x + y,
        BinOp::Sub => x - y,
        BinOp::Mul => x * y,
        BinOp::Div => {
            if y == 0.0 {
                return Err(EvalError("division by zero".to_string()));
            }
            x / y
        }
        BinOp::Rem => x % y,
        _ => return Err(EvalError("not an arithmetic operator".to_string())),
    }))
}

fn builtin(b: Builtin, v: &[Value]) -> R {
    let arg = |i: usize| v.get(i).cloned().unwrap_or(Value::Nil);
    Ok(match b {
        Builtin::Pi => Value::Float(std::f64::consts::PI),
        Builtin::Abs => match arg(0) {
            Value::Int(i) => Value::Int(i.wrapping_abs()),
            other => Value::Float(num(&other, "abs")?.abs()),
        },
        Builtin::Min | Builtin::Max => {
            let (a, c) = (arg(0), arg(1));
            let less = compare(CmpOp::Lt, &a, &c);
            let pick_a = if b == Builtin::Min {
                less || !compare(CmpOp::Lt, &c, &a)
            } else {
                !less
            };
            if pick_a { a } else { c }
        }
        Builtin::Mod => arith(BinOp::Rem, &arg(0), &arg(1))?,
        Builtin::Atan => Value::Float(num(&arg(0), "atan")?.atan()),
        Builtin::Atan2 => Value::Float(num(&arg(0), "atan2")?.atan2(num(&arg(1), "atan2")?)),
        Builtin::Sqrt => Value::Float(num(&arg(0), "sqrt")?.sqrt()),
        Builtin::Integer => match arg(0) {
            Value::Int(i) => Value::Int(i),
            other => Value::Int(num(&other, "integer")?.trunc() as i64),
        },
        Builtin::Float => Value::Float(num(&arg(0), "float")?),
        Builtin::Offset => match arg(0) {
            Value::Pos(p) => {
                let mut p = (*p).clone();
                for (i, o) in p.offset_m.iter_mut().enumerate() {
                    *o += num(&arg(i + 1), "offset")?;
                }
                Value::Pos(Arc::new(p))
            }
            _ => {
                return Err(EvalError(
                    "offset expects a position such as `pre(?g)`".to_string(),
                ));
            }
        },
    })
}

struct NoEnv;

impl Env for NoEnv {
    fn var(&self, _cond: u16, _slot: u16) -> Value {
        Value::Nil
    }
    fn attr(&self, _object: &Value, _attr: Sym) -> Value {
        Value::Nil
    }
    fn function(&self, _id: u32) -> Option<(&RExpr, u16)> {
        None
    }
}

/// Evaluates an expression without variables (initial facts).
pub(crate) fn eval_const(e: &RExpr, _symbols: &Symbols) -> Option<Value> {
    eval(e, &NoEnv, &mut Vec::new(), 0).ok()
}
