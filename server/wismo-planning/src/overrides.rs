//! Which hand-written rules a learned rule overrides: those of the same kind that could fire in
//! the same situation. Learned rules are in a higher tier of the engine's conflict resolution
//! (they fire first, and the classification keeps what they set), so where both apply the
//! learned one wins; the review and the rules page show which hand-written rules that concerns.
//!
//! "Could fire in the same situation" is decided on the conditions alone, conservatively: two
//! rules are apart only if a condition of one contradicts a condition of the other — another
//! operator word, classes of the same object neither of which is a subclass of the other, or the
//! same state attribute or sensor required to hold different values (`== a` against `== b`, or
//! `== a` against `!= a`), or a test on the operator variable (`test ?op != screw`) that the
//! other rule's operator word fails. Other tests and template patterns are not compared. A
//! rule's operator word (or the declared operators its tests on the operator variable admit)
//! brings the classes the declarations give the objects, where the rule tests no class of its
//! own: a `grasp_probe` rule does not override the screwdriver's `drive`, whose `screw` wants
//! a tool.

use std::collections::BTreeMap;

use wismo_knowledge::{BinOp, CmpOp, Condition, Expr, Literal, RuleDecl, Term};

use crate::learned::LearnedRule;
use crate::operators::Operators;
use crate::text::{OperationRoles, operation_roles};

/// The conditions of a rule in a form two rules can be compared in: variables of the
/// operation's objects renamed to their roles.
struct Situation {
    operator: Option<String>,
    /// Tests on the operator variable alone (`test ?op == screw or ?op == unscrew`).
    operator_tests: Vec<Expr>,
    /// The operator variable's name.
    operator_var: Option<String>,
    /// Per role, the classes it may have: one a class test names, or those of the declared
    /// operators the rule may fire for (any of them).
    classes: BTreeMap<&'static str, Vec<String>>,
    /// (subject, attribute) → literals `(op, value text)`.
    state: BTreeMap<(String, String), Vec<(CmpOp, String)>>,
    sensors: BTreeMap<String, Vec<(CmpOp, String)>>,
}

/// A ground value's text (a literal, or a position of one of the roles), or `None` when it
/// depends on a variable other than the roles (then it can equal anything).
fn ground_text(e: &Expr, roles: &BTreeMap<String, &'static str>) -> Option<String> {
    match e {
        Expr::Lit(Literal::Sym(s), _) => Some(s.clone()),
        Expr::Lit(Literal::Int(i), _) => Some(format!("{}", *i as f64)),
        Expr::Lit(Literal::Float(x), _) => Some(format!("{x}")),
        Expr::Var(v) => roles.get(&v.text).map(|r| format!("?{r}")),
        Expr::Call(f, args) => {
            let args: Option<Vec<String>> = args.iter().map(|a| ground_text(a, roles)).collect();
            Some(format!("{}({})", f.text, args?.join(", ")))
        }
        Expr::Neg(_, inner) => ground_text(inner, roles).map(|t| format!("-{t}")),
        _ => None,
    }
}

fn term_text(t: &Term, roles: &BTreeMap<String, &'static str>) -> String {
    match t {
        Term::Var(v) => roles
            .get(&v.text)
            .map_or_else(|| format!("?{}", v.text), |r| format!("?{r}")),
        Term::Lit(Literal::Sym(s), _) => s.clone(),
        Term::Lit(l, _) => format!("{l:?}"),
        Term::Any(_) => "_".to_owned(),
    }
}

fn situation(decl: &RuleDecl, declared: &Operators) -> Situation {
    let OperationRoles {
        operator,
        operator_var,
        roles,
        ..
    } = operation_roles(decl);
    let mut s = Situation {
        operator,
        operator_tests: Vec::new(),
        operator_var: operator_var.clone(),
        classes: BTreeMap::new(),
        state: BTreeMap::new(),
        sensors: BTreeMap::new(),
    };
    for c in &decl.conditions {
        match c {
            Condition::Test(_, e)
                if operator_var
                    .as_deref()
                    .is_some_and(|v| eval_operator(e, v, "").is_some()) =>
            {
                s.operator_tests.push(e.clone());
            }
            Condition::Isa { var, class } => {
                if let Some(r) = roles.get(&var.text) {
                    s.classes.insert(r, vec![class.text.clone()]);
                }
            }
            Condition::State(t) => {
                if let Some(v) = ground_text(&t.value, &roles) {
                    s.state
                        .entry((term_text(&t.object, &roles), t.attribute.text.clone()))
                        .or_default()
                        .push((t.op, v));
                }
            }
            Condition::Sensor {
                name, op, value, ..
            } => {
                if let Some(v) = ground_text(value, &roles) {
                    s.sensors
                        .entry(name.text.clone())
                        .or_default()
                        .push((*op, v));
                }
            }
            _ => {}
        }
    }
    // The declared operators the rule may fire for, and the classes they give its objects.
    let admitted: Vec<&wismo_knowledge::Operator> = match (&s.operator, &s.operator_var) {
        (Some(word), _) => declared.get(word).into_iter().collect(),
        (None, Some(var)) => declared
            .iter()
            .filter(|o| {
                s.operator_tests
                    .iter()
                    .all(|t| eval_operator(t, var, &o.name) != Some(false))
            })
            .collect(),
        (None, None) => Vec::new(),
    };
    if !admitted.is_empty() {
        for (role, class) in [
            (
                "g",
                admitted
                    .iter()
                    .map(|o| o.gripped_class())
                    .collect::<Vec<_>>(),
            ),
            ("t", admitted.iter().map(|o| o.target_class()).collect()),
        ] {
            let mut class: Vec<String> = class.into_iter().map(str::to_owned).collect();
            class.sort();
            class.dedup();
            s.classes.entry(role).or_insert(class);
        }
    }
    s
}

/// The value of a test over the operator variable `var` alone when it is `operator`; `None` if
/// the test refers to anything else.
fn eval_operator(e: &Expr, var: &str, operator: &str) -> Option<bool> {
    let atom = |e: &Expr| match e {
        Expr::Var(v) if v.text == var => Some(operator.to_owned()),
        Expr::Lit(Literal::Sym(s), _) => Some(s.clone()),
        _ => None,
    };
    match e {
        Expr::Bin(BinOp::Cmp(op @ (CmpOp::Eq | CmpOp::Ne)), a, b) => {
            // Only comparisons of the variable with a symbol.
            let var_side = matches!(**a, Expr::Var(_)) || matches!(**b, Expr::Var(_));
            let (x, y) = (atom(a)?, atom(b)?);
            var_side.then_some((x == y) == (*op == CmpOp::Eq))
        }
        Expr::Bin(BinOp::And, a, b) => {
            Some(eval_operator(a, var, operator)? & eval_operator(b, var, operator)?)
        }
        Expr::Bin(BinOp::Or, a, b) => {
            Some(eval_operator(a, var, operator)? | eval_operator(b, var, operator)?)
        }
        Expr::Not(_, a) => eval_operator(a, var, operator).map(|x| !x),
        _ => None,
    }
}

/// Whether two sets of literals on one attribute contradict each other.
fn contradict(a: &[(CmpOp, String)], b: &[(CmpOp, String)]) -> bool {
    a.iter().any(|(oa, va)| {
        b.iter().any(|(ob, vb)| match (oa, ob) {
            (CmpOp::Eq, CmpOp::Eq) => va != vb,
            (CmpOp::Eq, CmpOp::Ne) | (CmpOp::Ne, CmpOp::Eq) => va == vb,
            _ => false,
        })
    })
}

/// Whether the two rules could fire in the same situation.
fn overlap(a: &Situation, b: &Situation, is_subclass: &dyn Fn(&str, &str) -> bool) -> bool {
    if let (Some(x), Some(y)) = (&a.operator, &b.operator)
        && x != y
    {
        return false;
    }
    for (lit, other) in [(a, b), (b, a)] {
        if let (Some(word), Some(var)) = (&lit.operator, &other.operator_var)
            && other
                .operator_tests
                .iter()
                .any(|t| eval_operator(t, var, word) == Some(false))
        {
            return false;
        }
    }
    for (role, ca) in &a.classes {
        if let Some(cb) = b.classes.get(role)
            && !ca
                .iter()
                .any(|x| cb.iter().any(|y| is_subclass(x, y) || is_subclass(y, x)))
        {
            return false;
        }
    }
    for (key, la) in &a.state {
        if b.state.get(key).is_some_and(|lb| contradict(la, lb)) {
            return false;
        }
    }
    for (key, la) in &a.sensors {
        if b.sensors.get(key).is_some_and(|lb| contradict(la, lb)) {
            return false;
        }
    }
    true
}

/// The hand-written rules (`written`) that `learned` overrides: same kind, and could fire in the
/// same situation; in the order given. `is_subclass(c, a)` tells whether class `c` is `a` or
/// below it; `declared` gives the classes an operator word implies.
pub fn overridden_rules(
    learned: &LearnedRule,
    written: &[RuleDecl],
    declared: &Operators,
    is_subclass: &dyn Fn(&str, &str) -> bool,
) -> Vec<String> {
    let mine = situation(&learned.decl, declared);
    written
        .iter()
        .filter(|w| w.kind == learned.decl.kind)
        .filter(|w| overlap(&mine, &situation(w, declared), is_subclass))
        .map(|w| w.name.text.clone())
        .collect()
}
