//! Operators declared in the rule language: `operator NAME summary "…" roles gripped ?g isa
//! CLASS, target ?t isa CLASS goal state … check …`, resolved into [`Operator`] values.
//!
//! An operator is the first word of an operation (`put, probe_1, freezer`). Its declaration
//! states the classes its two objects must have, its goal as a conjunction of `state`
//! conditions (what holds in the symbolic state once the operation is done), and the checks
//! made before the operation starts. Checks are values, like effects: the caller performs
//! them (the planning crate checks a container's free places for [`Check::Room`]).

use crate::diag::{Diagnostic, Span};
use crate::syntax::{
    self, AttributeTest, CmpOp, Condition, Expr, Literal, OperatorDecl, StateTest, Term,
};

/// Who a goal condition or a check talks about.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The operation's gripped object.
    Gripped,
    /// The operation's target object.
    Target,
    /// A fixed subject of the symbolic state (`robot`, `gripper`).
    Subject(String),
}

/// The value a goal condition wants.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Want {
    /// A symbol.
    Symbol(String),
    /// The name of the gripped or target object.
    Object(Role),
    /// A typed position of the gripped or target object, e.g. `pre(?t)`.
    Position(String, Role),
}

/// One conjunct of a goal: `subject.attribute == value`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Goal {
    /// Whose attribute.
    pub subject: Role,
    /// Which attribute.
    pub attribute: String,
    /// The value it must have.
    pub value: Want,
}

/// A check made before an operation starts; the caller performs it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Check {
    /// `room(?t, ?g)`: the container has a free place for the object (or holds it already);
    /// an object that is no container always has room.
    Room {
        /// The container.
        container: Role,
        /// The object that goes in.
        object: Role,
    },
}

/// The checks the language knows, for diagnostics and lists.
pub const CHECKS: &[&str] = &["`room(CONTAINER, OBJECT)`"];

/// A resolved operator declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct Operator {
    /// The operator word (`put`).
    pub name: String,
    /// What it does, for the workbench's lists.
    pub summary: String,
    /// The gripped object's variable (without `?`) and class.
    pub gripped: (String, String),
    /// The target object's variable (without `?`) and class.
    pub target: (String, String),
    /// The goal, a conjunction.
    pub goal: Vec<Goal>,
    /// The checks before the operation starts, in declaration order.
    pub checks: Vec<Check>,
    /// `file:line` of the declaration.
    pub origin: String,
    /// The declaration in canonical text (the printer's).
    pub text: String,
}

impl Operator {
    /// Class the gripped object must belong to (inheritance honoured).
    pub fn gripped_class(&self) -> &str {
        &self.gripped.1
    }

    /// Class the target object must belong to.
    pub fn target_class(&self) -> &str {
        &self.target.1
    }

    fn role_text(&self, r: &Role) -> String {
        match r {
            Role::Gripped => format!("?{}", self.gripped.0),
            Role::Target => format!("?{}", self.target.0),
            Role::Subject(s) => s.clone(),
        }
    }

    /// A goal condition as the declaration writes it: `?g.location == ?t`.
    pub fn goal_text(&self, g: &Goal) -> String {
        let value = match &g.value {
            Want::Symbol(s) => s.clone(),
            Want::Object(r) => self.role_text(r),
            Want::Position(kind, r) => format!("{kind}({})", self.role_text(r)),
        };
        format!("{}.{} == {value}", self.role_text(&g.subject), g.attribute)
    }

    /// A check as the declaration writes it: `room(?t, ?g)`.
    pub fn check_text(&self, c: &Check) -> String {
        match c {
            Check::Room { container, object } => {
                format!(
                    "room({}, {})",
                    self.role_text(container),
                    self.role_text(object)
                )
            }
        }
    }
}

/// Resolves one declaration; every problem is a diagnostic at its place.
pub(crate) fn resolve(file: &str, o: &OperatorDecl) -> Result<Operator, Vec<Diagnostic>> {
    let mut diags = Vec::new();
    let mut err = |span: Span, expected: &str, found: &str| {
        diags.push(Diagnostic::new(file, span, expected, found));
    };
    if o.summary.trim().is_empty() {
        err(
            o.name.span,
            "a summary that says what the operator does",
            "an empty one",
        );
    }
    if o.gripped.var.text == o.target.var.text {
        err(
            o.target.var.span,
            "a target variable other than the gripped one",
            &format!("`?{}` again", o.target.var.text),
        );
    }
    let role = |name: &str| {
        if name == o.gripped.var.text {
            Some(Role::Gripped)
        } else if name == o.target.var.text {
            Some(Role::Target)
        } else {
            None
        }
    };
    let roles_expected = format!(
        "a role variable (`?{}` or `?{}`)",
        o.gripped.var.text, o.target.var.text
    );
    let mut goal = Vec::new();
    for c in &o.goal {
        let Condition::State(StateTest {
            span,
            object,
            attribute,
            op,
            value,
        }) = c
        else {
            err(
                condition_span(c),
                "a goal condition `state OBJECT.ATTRIBUTE == VALUE`",
                &format!("`{}`", syntax::condition(c)),
            );
            continue;
        };
        if *op != CmpOp::Eq {
            err(
                *span,
                "`==` in a goal condition",
                &format!("`{}`", op.text()),
            );
            continue;
        }
        let subject = match object {
            Term::Var(v) => match role(&v.text) {
                Some(r) => r,
                None => {
                    err(v.span, &roles_expected, &format!("`?{}`", v.text));
                    continue;
                }
            },
            Term::Lit(Literal::Sym(s), _) => Role::Subject(s.clone()),
            Term::Lit(_, s) | Term::Any(s) => {
                err(
                    *s,
                    "an object name or a role variable",
                    "a value that is neither",
                );
                continue;
            }
        };
        let wanted = match value {
            Expr::Lit(Literal::Sym(s), _) => Want::Symbol(s.clone()),
            Expr::Var(v) => match role(&v.text) {
                Some(r) => Want::Object(r),
                None => {
                    err(v.span, &roles_expected, &format!("`?{}`", v.text));
                    continue;
                }
            },
            Expr::Call(kind, args) if args.len() == 1 => match &args[0] {
                Expr::Var(v) if let Some(r) = role(&v.text) => Want::Position(kind.text.clone(), r),
                other => {
                    err(
                        other.span(),
                        &roles_expected,
                        &format!("`{}`", syntax::expr(other)),
                    );
                    continue;
                }
            },
            other => {
                err(
                    other.span(),
                    "a symbol, a role variable or a position such as `pre(?t)`",
                    &format!("`{}`", syntax::expr(other)),
                );
                continue;
            }
        };
        goal.push(Goal {
            subject,
            attribute: attribute.text.clone(),
            value: wanted,
        });
    }
    if o.goal.is_empty() {
        err(
            o.name.span,
            "a goal of at least one `state` condition",
            "no condition",
        );
    }
    let mut checks = Vec::new();
    for c in &o.checks {
        let roles_of = |args: &[Expr]| -> Option<Vec<Role>> {
            args.iter()
                .map(|a| match a {
                    Expr::Var(v) => role(&v.text),
                    _ => None,
                })
                .collect()
        };
        match c {
            Expr::Call(name, args) if name.text == "room" => match roles_of(args).as_deref() {
                Some([container, object]) if container != object => checks.push(Check::Room {
                    container: container.clone(),
                    object: object.clone(),
                }),
                _ => err(
                    name.span,
                    &format!(
                        "`room(CONTAINER, OBJECT)` on the two role variables (`?{}`, `?{}`)",
                        o.target.var.text, o.gripped.var.text
                    ),
                    &format!("`{}`", syntax::expr(c)),
                ),
            },
            other => err(
                other.span(),
                &format!("a check ({})", CHECKS.join(", ")),
                &format!("`{}`", syntax::expr(other)),
            ),
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let text = syntax::print(&syntax::SourceFile {
        items: vec![syntax::Item::Operator(o.clone())],
    });
    Ok(Operator {
        name: o.name.text.clone(),
        summary: o.summary.clone(),
        gripped: (o.gripped.var.text.clone(), o.gripped.class.text.clone()),
        target: (o.target.var.text.clone(), o.target.class.text.clone()),
        goal,
        checks,
        origin: format!("{file}:{}", o.name.span.line),
        text,
    })
}

/// Where a condition starts.
fn condition_span(c: &Condition) -> Span {
    match c {
        Condition::Operation { span, .. }
        | Condition::State(StateTest { span, .. })
        | Condition::Sensor { span, .. }
        | Condition::Not(span, _)
        | Condition::Test(span, _) => *span,
        Condition::Isa { var, .. } | Condition::Attribute(AttributeTest { var, .. }) => var.span,
        Condition::Pattern {
            binding, template, ..
        } => binding.as_ref().map_or(template.span, |b| b.span),
    }
}
