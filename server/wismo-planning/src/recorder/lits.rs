//! The literals the relevant recorder writes: `subject.attribute == v` (or `!= v`) of the
//! symbolic state with the operation's objects as `?g` and `?t`, the keys worth testing and
//! their cost, and a rule's conditions read back as literals.

use super::*;

pub(super) fn sym_lit(s: &str) -> Expr {
    Expr::Lit(Literal::Sym(s.to_owned()), span())
}

/// Prints one rule and parses it back: the canonical form the library stores, so that a
/// learned rule and the same rule read from its file compare equal.
pub(crate) fn canonical(rule: RuleDecl) -> RuleDecl {
    let text = print(&SourceFile {
        items: vec![Item::Rule(rule.clone())],
    });
    let (file, diags) = parse("learned", &text);
    match file.items.into_iter().next() {
        Some(Item::Rule(r)) if diags.is_empty() => r,
        _ => rule,
    }
}

/// A generalised value: the state value with the operation's objects replaced by `?g` / `?t`,
/// or `None` if it refers to another object (a value of this operation's business only in that
/// it is *not* one of ours).
pub(super) fn gen_value(v: &StateValue, op: &Operation, world: &World) -> Option<Expr> {
    let role = |o: &str| {
        if o == op.gripped {
            Some(Involved::Gripped)
        } else if o == op.target {
            Some(Involved::Target)
        } else {
            None
        }
    };
    match v {
        StateValue::Sym(s) => match role(s) {
            Some(r) => Some(Expr::Var(name(r.var()))),
            None if world.object(s).is_some() => None,
            None => Some(sym_lit(s)),
        },
        StateValue::Int(i) => Some(Expr::Lit(Literal::Int(*i), span())),
        StateValue::Float(x) => Some(num(*x)),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => role(object).map(|r| {
            ParamValue::Position {
                kind: kind.clone(),
                of: r,
                offset_m: *offset_m,
            }
            .expr()
        }),
    }
}

/// A value written literally (the naive recorder): only the operation's objects become variables.
pub(super) fn literal_value(v: &StateValue, op: &Operation, world: &World) -> Expr {
    match v {
        StateValue::Sym(s) => gen_value(v, op, world).unwrap_or_else(|| sym_lit(s)),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => gen_value(v, op, world).unwrap_or_else(|| {
            let p = Expr::Call(name(kind), vec![sym_lit(object)]);
            if *offset_m == [0.0; 3] {
                p
            } else {
                let mut args = vec![p];
                args.extend(offset_m.iter().map(|x| num(*x)));
                Expr::Call(name("offset"), args)
            }
        }),
        other => gen_value(other, op, world).unwrap_or_else(|| sym_lit("nil")),
    }
}

pub(super) fn subject_term(subject: &str, op: &Operation) -> Term {
    if subject == op.gripped {
        Term::Var(name("g"))
    } else if subject == op.target {
        Term::Var(name("t"))
    } else {
        Term::Lit(Literal::Sym(subject.to_owned()), span())
    }
}

pub(super) fn state_cond(
    subject: &str,
    attribute: &str,
    cmp: CmpOp,
    value: Expr,
    op: &Operation,
) -> Condition {
    Condition::State(StateTest {
        span: span(),
        object: subject_term(subject, op),
        attribute: name(attribute),
        op: cmp,
        value,
    })
}

pub(super) fn value_of<'a>(
    state: &'a [StateFact],
    key: &(String, String),
) -> Option<&'a StateValue> {
    state
        .iter()
        .find(|f| f.subject == key.0 && f.attribute == key.1)
        .map(|f| &f.value)
}

/// Priority of attributes when the fewest conditions are chosen: the robot's position first,
/// then the gripper, then the objects' own state.
pub(super) fn priority(key: &(String, String), op: &Operation) -> (u8, String, String) {
    let p = match key.0.as_str() {
        "robot" => 0,
        "gripper" if key.1 == "holding" => 1,
        "gripper" => 2,
        s if s == op.gripped => 3,
        _ => 4,
    };
    (p, key.0.clone(), key.1.clone())
}

/// The attributes the demonstration's situations differ in, restricted to the robot, the
/// gripper and the operation's two objects, in priority order.
pub(super) fn relevant_keys(states: &[&[StateFact]], op: &Operation) -> Vec<(String, String)> {
    let subjects = ["robot", "gripper", op.gripped.as_str(), op.target.as_str()];
    let mut keys: Vec<(String, String)> = Vec::new();
    for s in states {
        for f in s.iter() {
            if subjects.contains(&f.subject.as_str()) && !keys.contains(&f.key()) {
                keys.push(f.key());
            }
        }
    }
    keys.retain(|k| {
        let first = value_of(states[0], k);
        states.iter().any(|s| value_of(s, k) != first)
    });
    keys.sort_by_key(|k| priority(k, op));
    keys
}

/// A condition the relevant recorder may put into a rule: `subject.attribute == v` or `!= v`,
/// with the operation's objects written `?g` and `?t`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Lit {
    /// `(subject, attribute)` with the instance names of the operation.
    pub(crate) key: (String, String),
    /// `==` (true) or `!=`.
    pub(crate) eq: bool,
    /// The value as rules print it (`pre(?g)`, `none`).
    pub(crate) text: String,
    pub(super) expr: Expr,
}

impl Lit {
    pub(super) fn new(key: &(String, String), eq: bool, expr: Expr) -> Lit {
        Lit {
            key: key.clone(),
            eq,
            text: expr_text(&expr),
            expr,
        }
    }

    /// Whether the literal holds in `state` (a missing attribute satisfies nothing).
    pub(crate) fn holds_in(&self, state: &[StateFact], op: &Operation, world: &World) -> bool {
        let Some(v) = value_of(state, &self.key) else {
            return false;
        };
        let t = gen_value(v, op, world).map(|e| expr_text(&e));
        (t.as_deref() == Some(self.text.as_str())) == self.eq
    }

    /// Whether some value satisfies both literals (on the same key).
    pub(super) fn compatible(&self, other: &Lit) -> bool {
        match (self.eq, other.eq) {
            (true, true) => self.text == other.text,
            (false, false) => true,
            _ => self.text != other.text,
        }
    }

    pub(super) fn condition(&self, op: &Operation) -> Condition {
        let cmp = if self.eq { CmpOp::Eq } else { CmpOp::Ne };
        state_cond(&self.key.0, &self.key.1, cmp, self.expr.clone(), op)
    }
}

pub(super) fn role_text(subject: &str, op: &Operation) -> String {
    if subject == op.gripped {
        "?g".to_owned()
    } else if subject == op.target {
        "?t".to_owned()
    } else {
        subject.to_owned()
    }
}

/// Whether two rules' literals can hold at once: on every attribute both constrain, every
/// pair of literals is compatible.
pub(crate) fn overlap(a: &[Lit], b: &[Lit]) -> bool {
    a.iter()
        .all(|x| b.iter().filter(|y| y.key == x.key).all(|y| x.compatible(y)))
}

/// The decision of a step as text: the action and its parameters.
pub(crate) fn decision_text(action: &str, params: &[(String, ParamValue)]) -> String {
    let p: Vec<String> = params
        .iter()
        .map(|(n, v)| format!("{n} = {}", v.text()))
        .collect();
    format!("{action} {}", p.join(", "))
}

/// The literals of a rule's `state` conditions on the operation's subjects, or `None` when the
/// rule has conditions of another form the recorder cannot compare.
pub(crate) fn rule_lits(decl: &RuleDecl, op: &Operation) -> Vec<Lit> {
    let mut out = Vec::new();
    for c in &decl.conditions {
        if let Condition::State(StateTest {
            object,
            attribute,
            op: cmp,
            value,
            ..
        }) = c
        {
            let subject = match object {
                Term::Var(v) if v.text == "g" => op.gripped.clone(),
                Term::Var(v) if v.text == "t" => op.target.clone(),
                Term::Lit(Literal::Sym(s), _) => s.clone(),
                _ => continue,
            };
            if subject == "action" {
                continue;
            }
            let eq = match cmp {
                CmpOp::Eq => true,
                CmpOp::Ne => false,
                _ => continue,
            };
            out.push(Lit::new(
                &(subject, attribute.text.clone()),
                eq,
                value.clone(),
            ));
        }
    }
    out
}
