//! Rule text the S&P level writes: names and numbers as rule expressions, and an expression or
//! a rule as the knowledge crate's printer writes it (what the library stores, the review shows
//! and the rule checks compare).

use std::collections::BTreeMap;

use wismo_knowledge::{
    Action as RAction, Condition, Expr, Item, Literal, Name, RuleDecl, RuleKind, SourceFile, Span,
    Term, print,
};

/// The span of generated rule text (it has no source).
pub(crate) fn span() -> Span {
    Span::default()
}

/// A name of generated rule text.
pub(crate) fn name(s: &str) -> Name {
    Name {
        text: s.to_owned(),
        span: span(),
    }
}

/// A number as a rule expression (a negative one as a negation, as the printer writes it).
pub(crate) fn num(x: f64) -> Expr {
    if x < 0.0 {
        Expr::Neg(span(), Box::new(Expr::Lit(Literal::Float(-x), span())))
    } else {
        Expr::Lit(Literal::Float(x), span())
    }
}

/// The text of an expression as the printer writes it.
pub(crate) fn expr_text(e: &Expr) -> String {
    let rule = RuleDecl {
        name: name("x"),
        kind: RuleKind::Parameter,
        salience: 0,
        conditions: Vec::new(),
        actions: vec![RAction::Param(name("x"), e.clone())],
    };
    let text = print(&SourceFile {
        items: vec![Item::Rule(rule)],
    });
    text.split_once("param x = ")
        .map(|(_, r)| r.trim().to_owned())
        .unwrap_or_default()
}

/// A rule printed alone.
pub(crate) fn rule_text(decl: &RuleDecl) -> String {
    print(&SourceFile {
        items: vec![Item::Rule(decl.clone())],
    })
}

/// What a rule's `operation` conditions say of the operation it fires for.
pub(crate) struct OperationRoles {
    /// Whether the rule has an `operation` condition at all.
    pub(crate) has_operation: bool,
    /// The operator word the condition names.
    pub(crate) operator: Option<String>,
    /// The variable the condition binds to the operator, where it names none.
    pub(crate) operator_var: Option<String>,
    /// The role of each variable bound to an operation object: `g` the gripped one, `t` the
    /// target.
    pub(crate) roles: BTreeMap<String, &'static str>,
}

/// The operation a rule fires for as its `operation` conditions say it (the last one's operator
/// where there are several).
pub(crate) fn operation_roles(decl: &RuleDecl) -> OperationRoles {
    let mut out = OperationRoles {
        has_operation: false,
        operator: None,
        operator_var: None,
        roles: BTreeMap::new(),
    };
    for c in &decl.conditions {
        if let Condition::Operation { terms, .. } = c {
            out.has_operation = true;
            match &terms[0] {
                Term::Lit(Literal::Sym(x), _) => out.operator = Some(x.clone()),
                Term::Var(v) => out.operator_var = Some(v.text.clone()),
                _ => {}
            }
            for (t, role) in [(&terms[1], "g"), (&terms[2], "t")] {
                if let Term::Var(v) = t {
                    out.roles.insert(v.text.clone(), role);
                }
            }
        }
    }
    out
}
