//! Stage 1: text → abstract syntax tree with spans.
//!
//! The parser never panics and never stops at the first error: each error becomes a
//! [`Diagnostic`] and the parser skips to the next top-level keyword, so one bad item does
//! not hide the others.

mod lex;
mod parse;
mod print;

pub use parse::{parse, parse_rules};
pub use print::print;
pub(crate) use print::{condition, expr};

use crate::diag::Span;
use crate::text::RESERVED;

/// Top-level keywords; they start an item and cannot be used as bare symbols.
pub(crate) const ITEM_KEYWORDS: &[&str] = &[
    "rule", "template", "function", "facts", "class", "instance", "operator",
];

// ---------------------------------------------------------------------------------------------
// AST
// ---------------------------------------------------------------------------------------------

/// A parsed source file: its items in source order.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFile {
    /// The items in source order.
    pub items: Vec<Item>,
}

/// A top-level item.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `template name(slot, …)`.
    Template(TemplateDecl),
    /// `function name(?a, …) = expr`.
    Function(FunctionDecl),
    /// `rule name … when … then …`.
    Rule(RuleDecl),
    /// `facts …`: initial facts.
    Facts(FactsDecl),
    /// `class name < parent …`.
    Class(ClassDecl),
    /// `instance name : class …`.
    Instance(InstanceDecl),
    /// `operator name summary "…" roles … goal … [check …]`: a task-level operator.
    Operator(OperatorDecl),
}

/// A name with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Name {
    /// The text.
    pub text: String,
    /// Where it is.
    pub span: Span,
}

/// A template declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct TemplateDecl {
    /// Template name.
    pub name: Name,
    /// Slot names in order.
    pub slots: Vec<Name>,
}

/// A pure function usable in expressions.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionDecl {
    /// Function name.
    pub name: Name,
    /// Parameter variables (without `?`).
    pub params: Vec<Name>,
    /// Body.
    pub body: Expr,
}

/// The four WISMO rule kinds, plus `general` for rules outside the S&P cycle (benchmarks).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RuleKind {
    /// Selects the next elementary action type.
    Action,
    /// Computes parameters of the selected action.
    Parameter,
    /// Classifies the state after an action from the sensor batch.
    Classify,
    /// Updates the model.
    Update,
    /// Any other rule.
    General,
}

impl RuleKind {
    /// The keyword used in rule files.
    pub fn keyword(self) -> &'static str {
        match self {
            RuleKind::Action => "action",
            RuleKind::Parameter => "parameter",
            RuleKind::Classify => "classify",
            RuleKind::Update => "update",
            RuleKind::General => "general",
        }
    }

    fn from_keyword(s: &str) -> Option<RuleKind> {
        Some(match s {
            "action" => RuleKind::Action,
            "parameter" => RuleKind::Parameter,
            "classify" => RuleKind::Classify,
            "update" => RuleKind::Update,
            "general" => RuleKind::General,
            _ => return None,
        })
    }
}

/// A rule.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleDecl {
    /// Rule name.
    pub name: Name,
    /// Rule kind (default `general`).
    pub kind: RuleKind,
    /// Salience (default 0); higher fires first.
    pub salience: i64,
    /// Conditions (left-hand side).
    pub conditions: Vec<Condition>,
    /// Actions (right-hand side).
    pub actions: Vec<Action>,
}

/// A term in operation and state conditions: a variable, a symbol or `_`.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// `?x`.
    Var(Name),
    /// A literal.
    Lit(Literal, Span),
    /// `_`: anything.
    Any(Span),
}

/// A literal constant.
#[derive(Clone, Debug, PartialEq)]
pub enum Literal {
    /// `nil`.
    Nil,
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A symbol or quoted string.
    Sym(String),
}

/// Comparison operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CmpOp {
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

impl CmpOp {
    /// Operator text.
    pub fn text(self) -> &'static str {
        match self {
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }
}

/// A slot constraint inside a pattern: `?x`, `~?y`, `a | b`, `?l & (B | "-")`, `> ?bp`.
#[derive(Clone, Debug, PartialEq)]
pub enum Constraint {
    /// A variable: binds on first occurrence, tests equality afterwards.
    Var(Name),
    /// A literal: tests equality.
    Lit(Literal, Span),
    /// `~c`: the negation of a constraint.
    Not(Box<Constraint>),
    /// `op expr`: compares the slot value with an expression.
    Cmp(CmpOp, Expr),
    /// `a | b | …`.
    Or(Vec<Constraint>),
    /// `a & b & …`.
    And(Vec<Constraint>),
}

/// A condition of a rule's left-hand side.
#[derive(Clone, Debug, PartialEq)]
pub enum Condition {
    /// `[?f <-] template(slot: constraint, …)`.
    Pattern {
        /// Fact variable bound to the matched fact.
        binding: Option<Name>,
        /// Template name.
        template: Name,
        /// Slot constraints.
        slots: Vec<(Name, Constraint)>,
    },
    /// `operation OPERATOR GRIPPED TARGET`.
    Operation {
        /// Span of the keyword.
        span: Span,
        /// Operator, gripped object, target object.
        terms: [Term; 3],
    },
    /// `state OBJECT.ATTRIBUTE op expr`.
    State(StateTest),
    /// `sensor NAME op expr`.
    Sensor {
        /// Span of the keyword.
        span: Span,
        /// Sensor name.
        name: Name,
        /// Comparison.
        op: CmpOp,
        /// Right-hand side.
        value: Expr,
    },
    /// `?x isa CLASS`, honouring inheritance.
    Isa {
        /// The object variable.
        var: Name,
        /// The class.
        class: Name,
    },
    /// `?x.attribute op expr`: a test on a static frame attribute (inherited).
    Attribute(AttributeTest),
    /// `not condition`.
    Not(Span, Box<Condition>),
    /// `test expr`.
    Test(Span, Expr),
}

/// A test of the symbolic state: `state OBJECT.ATTRIBUTE op expr`, a rule's condition or an
/// operator's goal.
#[derive(Clone, Debug, PartialEq)]
pub struct StateTest {
    /// Span of the keyword.
    pub span: Span,
    /// Object.
    pub object: Term,
    /// Attribute.
    pub attribute: Name,
    /// Comparison.
    pub op: CmpOp,
    /// Right-hand side.
    pub value: Expr,
}

/// A test of a static frame attribute (inherited): `?x.attribute op expr`.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeTest {
    /// The object variable.
    pub var: Name,
    /// The attribute.
    pub attribute: Name,
    /// Comparison.
    pub op: CmpOp,
    /// Right-hand side.
    pub value: Expr,
}

/// Binary operators in expressions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `%`
    Rem,
    /// A comparison.
    Cmp(CmpOp),
    /// `and`
    And,
    /// `or`
    Or,
}

impl BinOp {
    fn text(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Rem => "%",
            BinOp::Cmp(c) => c.text(),
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }

    fn precedence(self) -> u8 {
        match self {
            BinOp::Or => 1,
            BinOp::And => 2,
            BinOp::Cmp(_) => 4,
            BinOp::Add | BinOp::Sub => 5,
            BinOp::Mul | BinOp::Div | BinOp::Rem => 6,
        }
    }
}

/// An expression.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A literal.
    Lit(Literal, Span),
    /// `?x`.
    Var(Name),
    /// `?x.attribute`: a static frame attribute of the object bound to `?x`.
    Attr(Name, Name),
    /// `name(args)`: a built-in, a declared function, or a symbolic position such as `pre(?g)`.
    Call(Name, Vec<Expr>),
    /// `a op b`.
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// `-a`.
    Neg(Span, Box<Expr>),
    /// `not a`.
    Not(Span, Box<Expr>),
    /// `if c then a else b`.
    If(Span, Box<Expr>, Box<Expr>, Box<Expr>),
    /// `let ?x = a in b`.
    Let(Name, Box<Expr>, Box<Expr>),
}

impl Expr {
    /// The span of the start of the expression.
    pub fn span(&self) -> Span {
        match self {
            Expr::Lit(_, s) | Expr::Neg(s, _) | Expr::Not(s, _) | Expr::If(s, ..) => *s,
            Expr::Var(n) | Expr::Attr(n, _) | Expr::Call(n, _) | Expr::Let(n, ..) => n.span,
            Expr::Bin(_, a, _) => a.span(),
        }
    }
}

/// An action of a rule's right-hand side.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// `action NAME`: selects the next elementary action type.
    Action(Name),
    /// `param NAME = expr`: computes an action parameter.
    Param(Name, Expr),
    /// `set OBJECT.ATTRIBUTE = expr`: updates the symbolic state.
    Set(Term, Name, Expr),
    /// `assert template(slot: expr, …)`.
    Assert(Name, Vec<(Name, Expr)>),
    /// `retract ?f`.
    Retract(Name),
    /// `modify ?f(slot: expr, …)`.
    Modify(Name, Vec<(Name, Expr)>),
    /// `halt`: stops the run after this rule.
    Halt(Span),
}

/// A block of initial facts.
#[derive(Clone, Debug, PartialEq)]
pub struct FactsDecl {
    /// Span of the keyword.
    pub span: Span,
    /// The facts.
    pub facts: Vec<FactDecl>,
}

/// One initial fact.
#[derive(Clone, Debug, PartialEq)]
pub enum FactDecl {
    /// `template(slot: literal, …)`.
    Template(Name, Vec<(Name, Literal)>),
    /// `state object.attribute = literal`.
    State(Name, Name, Expr),
    /// `operation op gripped target`.
    Operation(Span, [Name; 3]),
    /// `sensor name = literal`.
    Sensor(Name, Literal),
}

/// `class name [< parent] [attributes(k = v, …)] [positions(p, …)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassDecl {
    /// Class name.
    pub name: Name,
    /// Parent class.
    pub parent: Option<Name>,
    /// Attributes with default values.
    pub attributes: Vec<(Name, Literal)>,
    /// Position names.
    pub positions: Vec<Name>,
}

/// `instance name : class [part_of other] [attributes(k = v, …)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceDecl {
    /// Instance name.
    pub name: Name,
    /// Its class.
    pub class: Name,
    /// The object it is part of.
    pub part_of: Option<Name>,
    /// Attributes overriding the class's.
    pub attributes: Vec<(Name, Literal)>,
}

/// `operator NAME summary "…" roles gripped ?g isa CLASS, target ?t isa CLASS goal
/// state … [check CALL, …]`: a task-level operator (the first word of an operation), the
/// classes of its two objects, the goal that holds when it is done, and the checks made before
/// it starts.
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorDecl {
    /// The operator word (`put`).
    pub name: Name,
    /// What it does, for lists.
    pub summary: String,
    /// The gripped object's variable and class.
    pub gripped: RoleDecl,
    /// The target object's variable and class.
    pub target: RoleDecl,
    /// The goal: `state` conditions, all of which hold when the operation is done.
    pub goal: Vec<Condition>,
    /// Checks before the operation starts, as calls (`room(?t, ?g)`).
    pub checks: Vec<Expr>,
}

/// One role of an operator: `gripped ?g isa part`.
#[derive(Clone, Debug, PartialEq)]
pub struct RoleDecl {
    /// The variable the goal and checks name the object by.
    pub var: Name,
    /// The class the object must belong to (inheritance honoured).
    pub class: Name,
}
