//! Rule text the S&P level writes: names and numbers as rule expressions, and an expression or
//! a rule as the knowledge crate's printer writes it (what the library stores, the review shows
//! and the rule checks compare).

use wismo_knowledge::{
    Action as RAction, Expr, Item, Literal, Name, RuleDecl, RuleKind, SourceFile, Span, print,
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
