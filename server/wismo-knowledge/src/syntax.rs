//! Stage 1: text → abstract syntax tree with spans.
//!
//! The parser never panics and never stops at the first error: each error becomes a
//! [`Diagnostic`] and the parser skips to the next top-level keyword, so one bad item does
//! not hide the others.

use crate::diag::{Diagnostic, Span};
use crate::text::{RESERVED, format_float, write_symbol};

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
    State {
        /// Span of the keyword.
        span: Span,
        /// Object.
        object: Term,
        /// Attribute.
        attribute: Name,
        /// Comparison.
        op: CmpOp,
        /// Right-hand side.
        value: Expr,
    },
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
    Attribute {
        /// The object variable.
        var: Name,
        /// The attribute.
        attribute: Name,
        /// Comparison.
        op: CmpOp,
        /// Right-hand side.
        value: Expr,
    },
    /// `not condition`.
    Not(Span, Box<Condition>),
    /// `test expr`.
    Test(Span, Expr),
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

// ---------------------------------------------------------------------------------------------
// Lexer
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    Var(String),
    Int(i64),
    Float(f64),
    Str(String),
    Punct(&'static str),
    Eof,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("`{s}`"),
            Tok::Var(s) => format!("`?{s}`"),
            Tok::Int(i) => format!("`{i}`"),
            Tok::Float(x) => format!("`{x}`"),
            Tok::Str(s) => format!("string {s:?}"),
            Tok::Punct(p) => format!("`{p}`"),
            Tok::Eof => "end of file".to_string(),
        }
    }
}

const PUNCTS: &[&str] = &[
    "<-", "==", "!=", "<=", ">=", "(", ")", ",", ":", ".", "=", "<", ">", "+", "-", "*", "/", "%",
    "&", "|", "~",
];

fn lex(src: &str, file: &str, diags: &mut Vec<Diagnostic>) -> Vec<(Tok, Span)> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = 1u32;
    let mut line_start = 0usize;
    // Columns count characters. They are counted on from the previous span of the same line,
    // so that a long line costs linear time.
    let mut last = (0usize, 1u32);
    let mut span_at = |pos: usize, line: u32, line_start: usize| {
        if last.0 < line_start {
            last = (line_start, 1);
        }
        last.1 += src[last.0..pos].chars().count() as u32;
        last.0 = pos;
        Span { line, col: last.1 }
    };
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'\n' {
            i += 1;
            line += 1;
            line_start = i;
            continue;
        }
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if c == b'#' || c == b';' {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let span = span_at(i, line, line_start);
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push((Tok::Ident(src[start..i].to_string()), span));
            continue;
        }
        if c == b'?' {
            let start = i + 1;
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            if i == start {
                diags.push(Diagnostic::new(
                    file,
                    span,
                    "a variable name after `?`",
                    "`?` alone",
                ));
                continue;
            }
            out.push((Tok::Var(src[start..i].to_string()), span));
            continue;
        }
        if c.is_ascii_digit() {
            let start = i;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
            let mut is_float = false;
            if i + 1 < bytes.len() && bytes[i] == b'.' && bytes[i + 1].is_ascii_digit() {
                is_float = true;
                i += 1;
                while i < bytes.len() && bytes[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let save = i;
                i += 1;
                if i < bytes.len() && (bytes[i] == b'+' || bytes[i] == b'-') {
                    i += 1;
                }
                if i < bytes.len() && bytes[i].is_ascii_digit() {
                    is_float = true;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                } else {
                    i = save;
                }
            }
            let text = &src[start..i];
            if is_float {
                // `1e999` reads as infinity, which has no literal to print back as.
                match text.parse::<f64>() {
                    Ok(x) if x.is_finite() => out.push((Tok::Float(x), span)),
                    _ => diags.push(Diagnostic::new(
                        file,
                        span,
                        "a finite number",
                        &format!("`{text}`"),
                    )),
                }
            } else {
                match text.parse::<i64>() {
                    Ok(x) => out.push((Tok::Int(x), span)),
                    Err(_) => diags.push(Diagnostic::new(
                        file,
                        span,
                        "an integer that fits in 64 bits",
                        &format!("`{text}`"),
                    )),
                }
            }
            continue;
        }
        if c == b'"' {
            i += 1;
            let mut s = String::new();
            let mut closed = false;
            while i < bytes.len() {
                let ch = src[i..].chars().next().unwrap_or('\0');
                if ch == '"' {
                    i += 1;
                    closed = true;
                    break;
                }
                if ch == '\n' {
                    break;
                }
                // A backslash escapes the next character, but not the end of the line: a
                // string ends at the line (and the line count must see the newline).
                if ch == '\\' && i + 1 < bytes.len() && bytes[i + 1] != b'\n' {
                    let esc = src[i + 1..].chars().next().unwrap_or('\0');
                    s.push(match esc {
                        'n' => '\n',
                        't' => '\t',
                        other => other,
                    });
                    i += 1 + esc.len_utf8();
                    continue;
                }
                s.push(ch);
                i += ch.len_utf8();
            }
            if !closed {
                diags.push(Diagnostic::new(file, span, "a closing `\"`", "end of line"));
            }
            out.push((Tok::Str(s), span));
            continue;
        }
        if let Some(p) = PUNCTS.iter().find(|p| src[i..].starts_with(**p)) {
            i += p.len();
            out.push((Tok::Punct(p), span));
            continue;
        }
        let ch = src[i..].chars().next().unwrap_or('\0');
        diags.push(Diagnostic::new(
            file,
            span,
            "a token",
            &format!("character {ch:?}"),
        ));
        i += ch.len_utf8().max(1);
    }
    let span = span_at(bytes.len(), line, line_start);
    out.push((Tok::Eof, span));
    out
}

// ---------------------------------------------------------------------------------------------
// Parser
// ---------------------------------------------------------------------------------------------

struct Parser<'a> {
    toks: Vec<(Tok, Span)>,
    pos: usize,
    file: &'a str,
    diags: Vec<Diagnostic>,
    depth: u32,
}

type PResult<T> = Result<T, ()>;

/// What may start an item.
const ITEM_EXPECTED: &str =
    "`rule`, `template`, `function`, `facts`, `class`, `instance` or `operator`";

/// Parses one source file. Always returns a (possibly partial) AST plus diagnostics.
pub fn parse(file: &str, src: &str) -> (SourceFile, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let toks = lex(src, file, &mut diags);
    let mut p = Parser {
        toks,
        pos: 0,
        file,
        diags,
        depth: 0,
    };
    let mut items = Vec::new();
    while !p.at_eof() {
        let start = p.pos;
        match p.item() {
            Ok(item) => items.push(item),
            Err(()) => p.recover(start),
        }
    }
    (SourceFile { items }, p.diags)
}

impl<'a> Parser<'a> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos.min(self.toks.len() - 1)].0
    }

    fn peek_at(&self, n: usize) -> &Tok {
        &self.toks[(self.pos + n).min(self.toks.len() - 1)].0
    }

    fn span(&self) -> Span {
        self.toks[self.pos.min(self.toks.len() - 1)].1
    }

    fn at_eof(&self) -> bool {
        matches!(self.peek(), Tok::Eof)
    }

    fn bump(&mut self) -> (Tok, Span) {
        let t = self.toks[self.pos.min(self.toks.len() - 1)].clone();
        if self.pos < self.toks.len() - 1 {
            self.pos += 1;
        }
        t
    }

    fn error<T>(&mut self, expected: &str) -> PResult<T> {
        let found = self.peek().describe();
        let span = self.span();
        self.diags
            .push(Diagnostic::new(self.file, span, expected, &found));
        Err(())
    }

    fn is_punct(&self, p: &str) -> bool {
        matches!(self.peek(), Tok::Punct(q) if *q == p)
    }

    fn is_kw(&self, kw: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == kw)
    }

    fn at_item_start(&self) -> bool {
        matches!(self.peek(), Tok::Ident(s) if ITEM_KEYWORDS.contains(&s.as_str())) || self.at_eof()
    }

    fn eat_punct(&mut self, p: &str) -> bool {
        if self.is_punct(p) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn expect_punct(&mut self, p: &str) -> PResult<Span> {
        if self.is_punct(p) {
            Ok(self.bump().1)
        } else {
            self.error(&format!("`{p}`"))
        }
    }

    fn expect_kw(&mut self, kw: &str) -> PResult<Span> {
        if self.is_kw(kw) {
            Ok(self.bump().1)
        } else {
            self.error(&format!("`{kw}`"))
        }
    }

    fn ident(&mut self, what: &str) -> PResult<Name> {
        match self.peek().clone() {
            Tok::Ident(s) if !RESERVED.contains(&s.as_str()) => {
                let span = self.bump().1;
                Ok(Name { text: s, span })
            }
            _ => self.error(what),
        }
    }

    fn var(&mut self, what: &str) -> PResult<Name> {
        match self.peek().clone() {
            Tok::Var(s) => {
                let span = self.bump().1;
                Ok(Name { text: s, span })
            }
            _ => self.error(what),
        }
    }

    fn recover(&mut self, start: usize) {
        // Skip at least one token so that recovery always makes progress, but do not skip the
        // keyword of the next item if the error was found there.
        if self.pos == start {
            self.bump();
        }
        while !self.at_item_start() {
            self.bump();
        }
    }

    fn item(&mut self) -> PResult<Item> {
        match self.peek() {
            Tok::Ident(s) => match s.as_str() {
                "rule" => self.rule().map(Item::Rule),
                "template" => self.template().map(Item::Template),
                "function" => self.function().map(Item::Function),
                "facts" => self.facts().map(Item::Facts),
                "class" => self.class().map(Item::Class),
                "instance" => self.instance().map(Item::Instance),
                "operator" => self.operator().map(Item::Operator),
                _ => self.error(ITEM_EXPECTED),
            },
            _ => self.error(ITEM_EXPECTED),
        }
    }

    fn template(&mut self) -> PResult<TemplateDecl> {
        self.bump();
        let name = self.ident("a template name")?;
        self.expect_punct("(")?;
        let mut slots = Vec::new();
        if !self.is_punct(")") {
            loop {
                slots.push(self.ident("a slot name")?);
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        Ok(TemplateDecl { name, slots })
    }

    fn function(&mut self) -> PResult<FunctionDecl> {
        self.bump();
        let name = self.ident("a function name")?;
        self.expect_punct("(")?;
        let mut params = Vec::new();
        if !self.is_punct(")") {
            loop {
                params.push(self.var("a parameter variable such as `?x`")?);
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        self.expect_punct("=")?;
        let body = self.expr()?;
        Ok(FunctionDecl { name, params, body })
    }

    fn rule(&mut self) -> PResult<RuleDecl> {
        self.bump();
        let name = self.ident("a rule name")?;
        let mut kind = RuleKind::General;
        let mut salience = 0;
        loop {
            if self.is_kw("kind") {
                self.bump();
                let k = self
                    .ident("a rule kind (`action`, `parameter`, `classify`, `update`, `general`)");
                let k = match k {
                    Ok(k) => k,
                    Err(()) => return Err(()),
                };
                match RuleKind::from_keyword(&k.text) {
                    Some(x) => kind = x,
                    None => {
                        self.diags.push(Diagnostic::new(
                            self.file,
                            k.span,
                            "a rule kind (`action`, `parameter`, `classify`, `update`, `general`)",
                            &format!("`{}`", k.text),
                        ));
                        return Err(());
                    }
                }
            } else if self.is_kw("salience") {
                self.bump();
                let neg = self.eat_punct("-");
                match self.peek().clone() {
                    Tok::Int(i) => {
                        self.bump();
                        salience = if neg { -i } else { i };
                    }
                    _ => return self.error("an integer salience"),
                }
            } else {
                break;
            }
        }
        self.expect_kw("when")?;
        let mut conditions = Vec::new();
        while !self.is_kw("then") {
            if self.at_item_start() {
                return self.error("a condition or `then`");
            }
            conditions.push(self.condition()?);
            self.eat_punct(",");
        }
        self.bump();
        let mut actions = Vec::new();
        while !self.at_item_start() {
            actions.push(self.action()?);
            self.eat_punct(",");
        }
        Ok(RuleDecl {
            name,
            kind,
            salience,
            conditions,
            actions,
        })
    }

    fn operator(&mut self) -> PResult<OperatorDecl> {
        self.bump();
        let name = self.ident("an operator name")?;
        self.expect_kw("summary")?;
        let summary = match self.peek().clone() {
            Tok::Str(s) => {
                self.bump();
                s
            }
            _ => return self.error("a quoted summary such as `\"put the part away\"`"),
        };
        self.expect_kw("roles")?;
        self.expect_kw("gripped")?;
        let gripped = self.role()?;
        self.eat_punct(",");
        self.expect_kw("target")?;
        let target = self.role()?;
        self.expect_kw("goal")?;
        let mut goal = Vec::new();
        while !self.is_kw("check") && !self.at_item_start() {
            goal.push(self.condition()?);
            self.eat_punct(",");
        }
        let mut checks = Vec::new();
        if self.is_kw("check") {
            self.bump();
            while !self.at_item_start() {
                checks.push(self.expr()?);
                self.eat_punct(",");
            }
        }
        Ok(OperatorDecl {
            name,
            summary,
            gripped,
            target,
            goal,
            checks,
        })
    }

    fn role(&mut self) -> PResult<RoleDecl> {
        let var = self.var("a role variable such as `?g`")?;
        self.expect_kw("isa")?;
        let class = self.ident("a class name")?;
        Ok(RoleDecl { var, class })
    }

    fn term(&mut self, what: &str) -> PResult<Term> {
        match self.peek().clone() {
            Tok::Var(s) => {
                let span = self.bump().1;
                Ok(Term::Var(Name { text: s, span }))
            }
            Tok::Ident(s) if s == "_" => Ok(Term::Any(self.bump().1)),
            Tok::Ident(_) | Tok::Int(_) | Tok::Float(_) | Tok::Str(_) => {
                let span = self.span();
                let lit = self.literal(what)?;
                Ok(Term::Lit(lit, span))
            }
            _ => self.error(what),
        }
    }

    fn literal(&mut self, what: &str) -> PResult<Literal> {
        let neg = if self.is_punct("-") && matches!(self.peek_at(1), Tok::Int(_) | Tok::Float(_)) {
            self.bump();
            true
        } else {
            false
        };
        match self.peek().clone() {
            Tok::Int(i) => {
                self.bump();
                Ok(Literal::Int(if neg { -i } else { i }))
            }
            Tok::Float(x) => {
                self.bump();
                Ok(Literal::Float(if neg { -x } else { x }))
            }
            Tok::Str(s) => {
                self.bump();
                Ok(Literal::Sym(s))
            }
            Tok::Ident(s) if s == "nil" => {
                self.bump();
                Ok(Literal::Nil)
            }
            Tok::Ident(s) if !RESERVED.contains(&s.as_str()) => {
                self.bump();
                Ok(Literal::Sym(s))
            }
            _ => self.error(what),
        }
    }

    fn cmp_op(&mut self) -> Option<CmpOp> {
        let op = match self.peek() {
            Tok::Punct("==") => CmpOp::Eq,
            Tok::Punct("!=") => CmpOp::Ne,
            Tok::Punct("<") => CmpOp::Lt,
            Tok::Punct("<=") => CmpOp::Le,
            Tok::Punct(">") => CmpOp::Gt,
            Tok::Punct(">=") => CmpOp::Ge,
            _ => return None,
        };
        self.bump();
        Some(op)
    }

    fn condition(&mut self) -> PResult<Condition> {
        self.enter()?;
        let r = self.condition_inner();
        self.depth -= 1;
        r
    }

    fn condition_inner(&mut self) -> PResult<Condition> {
        match self.peek().clone() {
            Tok::Ident(s) if s == "not" => {
                let span = self.bump().1;
                let inner = self.condition()?;
                Ok(Condition::Not(span, Box::new(inner)))
            }
            Tok::Ident(s) if s == "test" => {
                let span = self.bump().1;
                Ok(Condition::Test(span, self.expr()?))
            }
            Tok::Ident(s) if s == "operation" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let a = self.term("an operator, variable or `_`")?;
                let b = self.term("a gripped object, variable or `_`")?;
                let c = self.term("a target object, variable or `_`")?;
                Ok(Condition::Operation {
                    span,
                    terms: [a, b, c],
                })
            }
            Tok::Ident(s) if s == "state" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let object = self.term("an object name or variable")?;
                self.expect_punct(".")?;
                let attribute = self.ident("an attribute name")?;
                let Some(op) = self.cmp_op() else {
                    return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                };
                let value = self.expr_no_cmp()?;
                Ok(Condition::State {
                    span,
                    object,
                    attribute,
                    op,
                    value,
                })
            }
            Tok::Ident(s) if s == "sensor" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let name = self.ident("a sensor name")?;
                let Some(op) = self.cmp_op() else {
                    return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                };
                let value = self.expr_no_cmp()?;
                Ok(Condition::Sensor {
                    span,
                    name,
                    op,
                    value,
                })
            }
            Tok::Var(v) => {
                let var = Name {
                    text: v,
                    span: self.bump().1,
                };
                if self.eat_punct("<-") {
                    let template = self.ident("a template name")?;
                    let slots = self.slot_constraints()?;
                    return Ok(Condition::Pattern {
                        binding: Some(var),
                        template,
                        slots,
                    });
                }
                if self.is_kw("isa") {
                    self.bump();
                    let class = self.ident("a class name")?;
                    return Ok(Condition::Isa { var, class });
                }
                if self.eat_punct(".") {
                    let attribute = self.ident("an attribute name")?;
                    let Some(op) = self.cmp_op() else {
                        return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                    };
                    let value = self.expr_no_cmp()?;
                    return Ok(Condition::Attribute {
                        var,
                        attribute,
                        op,
                        value,
                    });
                }
                self.error("`<-`, `isa` or `.` after a variable")
            }
            Tok::Ident(_) if !matches!(self.peek_at(1), Tok::Punct("(")) => {
                self.error("a condition or `then`")
            }
            Tok::Ident(_) => {
                let template = self.ident("a condition")?;
                let slots = self.slot_constraints()?;
                Ok(Condition::Pattern {
                    binding: None,
                    template,
                    slots,
                })
            }
            _ => self.error("a condition"),
        }
    }

    fn slot_constraints(&mut self) -> PResult<Vec<(Name, Constraint)>> {
        self.expect_punct("(")?;
        let mut slots = Vec::new();
        if !self.is_punct(")") {
            loop {
                let slot = self.ident("a slot name")?;
                self.expect_punct(":")?;
                let c = self.constraint()?;
                slots.push((slot, c));
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        Ok(slots)
    }

    fn enter(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > 200 {
            self.depth -= 1;
            return self.error("less deeply nested input");
        }
        Ok(())
    }

    fn constraint(&mut self) -> PResult<Constraint> {
        self.enter()?;
        let r = self.constraint_and();
        self.depth -= 1;
        r
    }

    fn constraint_and(&mut self) -> PResult<Constraint> {
        let mut parts = vec![self.constraint_or()?];
        while self.eat_punct("&") {
            parts.push(self.constraint_or()?);
        }
        Ok(if parts.len() == 1 {
            parts.remove(0)
        } else {
            Constraint::And(parts)
        })
    }

    fn constraint_or(&mut self) -> PResult<Constraint> {
        let mut parts = vec![self.constraint_unit()?];
        while self.eat_punct("|") {
            parts.push(self.constraint_unit()?);
        }
        Ok(if parts.len() == 1 {
            parts.remove(0)
        } else {
            Constraint::Or(parts)
        })
    }

    fn constraint_unit(&mut self) -> PResult<Constraint> {
        if self.eat_punct("~") {
            self.enter()?;
            let inner = self.constraint_unit();
            self.depth -= 1;
            return Ok(Constraint::Not(Box::new(inner?)));
        }
        if let Some(op) = self.cmp_op() {
            return Ok(Constraint::Cmp(op, self.expr_no_cmp()?));
        }
        if self.eat_punct("(") {
            let c = self.constraint()?;
            self.expect_punct(")")?;
            return Ok(c);
        }
        match self.peek().clone() {
            Tok::Var(s) => {
                let span = self.bump().1;
                Ok(Constraint::Var(Name { text: s, span }))
            }
            _ => {
                let span = self.span();
                let lit =
                    self.literal("a slot constraint (variable, constant, `~`, comparison or `(`)")?;
                Ok(Constraint::Lit(lit, span))
            }
        }
    }

    fn action(&mut self) -> PResult<Action> {
        match self.peek().clone() {
            Tok::Ident(s) => match s.as_str() {
                "action" => {
                    self.bump();
                    Ok(Action::Action(self.ident("an action type")?))
                }
                "param" => {
                    self.bump();
                    let name = self.ident("a parameter name")?;
                    self.expect_punct("=")?;
                    Ok(Action::Param(name, self.expr()?))
                }
                "set" => {
                    self.bump();
                    let object = self.term("an object name or variable")?;
                    self.expect_punct(".")?;
                    let attribute = self.ident("an attribute name")?;
                    self.expect_punct("=")?;
                    Ok(Action::Set(object, attribute, self.expr()?))
                }
                "assert" => {
                    self.bump();
                    let template = self.ident("a template name")?;
                    Ok(Action::Assert(template, self.slot_exprs()?))
                }
                "retract" => {
                    self.bump();
                    Ok(Action::Retract(self.var("a fact variable")?))
                }
                "modify" => {
                    self.bump();
                    let var = self.var("a fact variable")?;
                    Ok(Action::Modify(var, self.slot_exprs()?))
                }
                "halt" => Ok(Action::Halt(self.bump().1)),
                _ => self.error(
                    "an action (`action`, `param`, `set`, `assert`, `retract`, `modify`, `halt`)",
                ),
            },
            _ => self.error(
                "an action (`action`, `param`, `set`, `assert`, `retract`, `modify`, `halt`)",
            ),
        }
    }

    fn slot_exprs(&mut self) -> PResult<Vec<(Name, Expr)>> {
        self.expect_punct("(")?;
        let mut slots = Vec::new();
        if !self.is_punct(")") {
            loop {
                let slot = self.ident("a slot name")?;
                self.expect_punct(":")?;
                slots.push((slot, self.expr()?));
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        Ok(slots)
    }

    fn facts(&mut self) -> PResult<FactsDecl> {
        let span = self.bump().1;
        let mut facts = Vec::new();
        while !self.at_item_start() {
            facts.push(self.fact()?);
            self.eat_punct(",");
        }
        Ok(FactsDecl { span, facts })
    }

    fn fact(&mut self) -> PResult<FactDecl> {
        match self.peek().clone() {
            Tok::Ident(s) if s == "state" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                self.bump();
                let object = self.ident("an object name")?;
                self.expect_punct(".")?;
                let attribute = self.ident("an attribute name")?;
                self.expect_punct("=")?;
                Ok(FactDecl::State(object, attribute, self.expr()?))
            }
            Tok::Ident(s) if s == "operation" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let a = self.ident("an operator")?;
                let b = self.ident("a gripped object")?;
                let c = self.ident("a target object")?;
                Ok(FactDecl::Operation(span, [a, b, c]))
            }
            Tok::Ident(s) if s == "sensor" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                self.bump();
                let name = self.ident("a sensor name")?;
                self.expect_punct("=")?;
                Ok(FactDecl::Sensor(name, self.literal("a constant")?))
            }
            Tok::Ident(_) => {
                let template = self.ident("a fact")?;
                self.expect_punct("(")?;
                let mut slots = Vec::new();
                if !self.is_punct(")") {
                    loop {
                        let slot = self.ident("a slot name")?;
                        self.expect_punct(":")?;
                        slots.push((slot, self.literal("a constant")?));
                        if !self.eat_punct(",") {
                            break;
                        }
                    }
                }
                self.expect_punct(")")?;
                Ok(FactDecl::Template(template, slots))
            }
            _ => self.error("a fact"),
        }
    }

    fn attr_list(&mut self) -> PResult<Vec<(Name, Literal)>> {
        self.expect_punct("(")?;
        let mut out = Vec::new();
        if !self.is_punct(")") {
            loop {
                let n = self.ident("an attribute name")?;
                self.expect_punct("=")?;
                out.push((n, self.literal("a constant")?));
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        Ok(out)
    }

    fn class(&mut self) -> PResult<ClassDecl> {
        self.bump();
        let name = self.ident("a class name")?;
        let parent = if self.eat_punct("<") {
            Some(self.ident("a parent class name")?)
        } else {
            None
        };
        let mut attributes = Vec::new();
        let mut positions = Vec::new();
        loop {
            if self.is_kw("attributes") {
                self.bump();
                attributes = self.attr_list()?;
            } else if self.is_kw("positions") {
                self.bump();
                self.expect_punct("(")?;
                if !self.is_punct(")") {
                    loop {
                        positions.push(self.ident("a position name")?);
                        if !self.eat_punct(",") {
                            break;
                        }
                    }
                }
                self.expect_punct(")")?;
            } else {
                break;
            }
        }
        Ok(ClassDecl {
            name,
            parent,
            attributes,
            positions,
        })
    }

    fn instance(&mut self) -> PResult<InstanceDecl> {
        self.bump();
        let name = self.ident("an instance name")?;
        self.expect_punct(":")?;
        let class = self.ident("a class name")?;
        let mut part_of = None;
        let mut attributes = Vec::new();
        loop {
            if self.is_kw("part_of") {
                self.bump();
                part_of = Some(self.ident("an object name")?);
            } else if self.is_kw("attributes") {
                self.bump();
                attributes = self.attr_list()?;
            } else {
                break;
            }
        }
        Ok(InstanceDecl {
            name,
            class,
            part_of,
            attributes,
        })
    }

    // Expressions -------------------------------------------------------------------------

    fn expr(&mut self) -> PResult<Expr> {
        self.enter()?;
        let r = self.expr_inner(0);
        self.depth -= 1;
        r
    }

    /// An expression without top-level comparisons or boolean operators (used after a
    /// comparison operator in conditions).
    fn expr_no_cmp(&mut self) -> PResult<Expr> {
        self.enter()?;
        let r = self.expr_inner(5);
        self.depth -= 1;
        r
    }

    fn peek_binop(&self) -> Option<BinOp> {
        Some(match self.peek() {
            Tok::Punct("+") => BinOp::Add,
            Tok::Punct("-") => BinOp::Sub,
            Tok::Punct("*") => BinOp::Mul,
            Tok::Punct("/") => BinOp::Div,
            Tok::Punct("%") => BinOp::Rem,
            Tok::Punct("==") => BinOp::Cmp(CmpOp::Eq),
            Tok::Punct("!=") => BinOp::Cmp(CmpOp::Ne),
            Tok::Punct("<") => BinOp::Cmp(CmpOp::Lt),
            Tok::Punct("<=") => BinOp::Cmp(CmpOp::Le),
            Tok::Punct(">") => BinOp::Cmp(CmpOp::Gt),
            Tok::Punct(">=") => BinOp::Cmp(CmpOp::Ge),
            Tok::Ident(s) if s == "and" => BinOp::And,
            Tok::Ident(s) if s == "or" => BinOp::Or,
            _ => return None,
        })
    }

    fn expr_inner(&mut self, min_prec: u8) -> PResult<Expr> {
        let mut lhs = self.unary()?;
        // Each operator folded into `lhs` makes the tree one level deeper, so a chain such as
        // `1 + 1 + … + 1` counts against the nesting limit like parentheses do: every later
        // stage (resolver, printer, evaluator) recurses over the tree.
        let mut folded = 0;
        let result = loop {
            let Some(op) = self.peek_binop() else {
                break Ok(lhs);
            };
            let prec = op.precedence();
            if prec < min_prec {
                break Ok(lhs);
            }
            if self.enter().is_err() {
                break Err(());
            }
            folded += 1;
            self.bump();
            let rhs = match self.expr_inner(prec + 1) {
                Ok(rhs) => rhs,
                Err(()) => break Err(()),
            };
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs));
            // Comparisons do not chain.
            if matches!(op, BinOp::Cmp(_)) && matches!(self.peek_binop(), Some(BinOp::Cmp(_))) {
                break self.error("`and`, `or` or `)` (comparisons do not chain)");
            }
        };
        self.depth -= folded;
        result
    }

    fn unary(&mut self) -> PResult<Expr> {
        self.enter()?;
        let r = self.unary_inner();
        self.depth -= 1;
        r
    }

    fn unary_inner(&mut self) -> PResult<Expr> {
        match self.peek().clone() {
            Tok::Punct("-") => {
                let span = self.bump().1;
                match self.peek().clone() {
                    Tok::Int(i) => {
                        self.bump();
                        Ok(Expr::Lit(Literal::Int(-i), span))
                    }
                    Tok::Float(x) => {
                        self.bump();
                        Ok(Expr::Lit(Literal::Float(-x), span))
                    }
                    _ => Ok(Expr::Neg(span, Box::new(self.unary()?))),
                }
            }
            Tok::Ident(s) if s == "not" => {
                let span = self.bump().1;
                Ok(Expr::Not(span, Box::new(self.expr_inner(3)?)))
            }
            Tok::Ident(s) if s == "if" => {
                let span = self.bump().1;
                let c = self.expr()?;
                self.expect_kw("then")?;
                let a = self.expr()?;
                self.expect_kw("else")?;
                let b = self.expr()?;
                Ok(Expr::If(span, Box::new(c), Box::new(a), Box::new(b)))
            }
            Tok::Ident(s) if s == "let" => {
                self.bump();
                let v = self.var("a variable")?;
                self.expect_punct("=")?;
                let a = self.expr()?;
                self.expect_kw("in")?;
                let b = self.expr()?;
                Ok(Expr::Let(v, Box::new(a), Box::new(b)))
            }
            Tok::Punct("(") => {
                self.bump();
                let e = self.expr()?;
                self.expect_punct(")")?;
                Ok(e)
            }
            Tok::Var(v) => {
                let name = Name {
                    text: v,
                    span: self.bump().1,
                };
                if self.is_punct(".") && matches!(self.peek_at(1), Tok::Ident(_)) {
                    self.bump();
                    let attr = self.ident("an attribute name")?;
                    return Ok(Expr::Attr(name, attr));
                }
                Ok(Expr::Var(name))
            }
            Tok::Ident(s)
                if !RESERVED.contains(&s.as_str())
                    && matches!(self.peek_at(1), Tok::Punct("(")) =>
            {
                let name = Name {
                    text: s,
                    span: self.bump().1,
                };
                self.bump();
                let mut args = Vec::new();
                if !self.is_punct(")") {
                    loop {
                        args.push(self.expr()?);
                        if !self.eat_punct(",") {
                            break;
                        }
                    }
                }
                self.expect_punct(")")?;
                Ok(Expr::Call(name, args))
            }
            Tok::Ident(_) | Tok::Int(_) | Tok::Float(_) | Tok::Str(_) => {
                let span = self.span();
                Ok(Expr::Lit(self.literal("an expression")?, span))
            }
            _ => self.error("an expression"),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Printer: AST → canonical text. parse(print(ast)) == ast up to spans.
// ---------------------------------------------------------------------------------------------

/// Prints a source file in canonical form.
pub fn print(file: &SourceFile) -> String {
    let mut out = String::new();
    for (i, item) in file.items.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        print_item(&mut out, item);
    }
    out
}

fn lit(l: &Literal) -> String {
    let mut s = String::new();
    match l {
        Literal::Nil => s.push_str("nil"),
        Literal::Int(i) => s.push_str(&i.to_string()),
        Literal::Float(x) => s.push_str(&format_float(*x)),
        Literal::Sym(name) => {
            let _ = write_symbol(&mut s, name);
        }
    }
    s
}

fn term(t: &Term) -> String {
    match t {
        Term::Var(n) => format!("?{}", n.text),
        Term::Lit(l, _) => lit(l),
        Term::Any(_) => "_".to_string(),
    }
}

fn print_item(out: &mut String, item: &Item) {
    match item {
        Item::Template(t) => {
            let slots: Vec<&str> = t.slots.iter().map(|s| s.text.as_str()).collect();
            out.push_str(&format!("template {}({})\n", t.name.text, slots.join(", ")));
        }
        Item::Function(f) => {
            let params: Vec<String> = f.params.iter().map(|p| format!("?{}", p.text)).collect();
            out.push_str(&format!(
                "function {}({}) =\n  {}\n",
                f.name.text,
                params.join(", "),
                expr(&f.body)
            ));
        }
        Item::Rule(r) => {
            out.push_str(&format!("rule {}", r.name.text));
            if r.kind != RuleKind::General {
                out.push_str(&format!("  kind {}", r.kind.keyword()));
            }
            if r.salience != 0 {
                out.push_str(&format!("  salience {}", r.salience));
            }
            out.push_str("\n  when");
            for (i, c) in r.conditions.iter().enumerate() {
                if i > 0 {
                    out.push_str("\n      ");
                }
                out.push(' ');
                out.push_str(&condition(c));
            }
            out.push_str("\n  then");
            for (i, a) in r.actions.iter().enumerate() {
                if i > 0 {
                    out.push_str("\n      ");
                }
                out.push(' ');
                out.push_str(&action(a));
            }
            out.push('\n');
        }
        Item::Facts(f) => {
            out.push_str("facts\n");
            for fact in &f.facts {
                out.push_str("  ");
                match fact {
                    FactDecl::Template(t, slots) => {
                        let s: Vec<String> = slots
                            .iter()
                            .map(|(n, l)| format!("{}: {}", n.text, lit(l)))
                            .collect();
                        out.push_str(&format!("{}({})", t.text, s.join(", ")));
                    }
                    FactDecl::State(o, a, v) => {
                        out.push_str(&format!("state {}.{} = {}", o.text, a.text, expr(v)))
                    }
                    FactDecl::Operation(_, [a, b, c]) => {
                        out.push_str(&format!("operation {} {} {}", a.text, b.text, c.text))
                    }
                    FactDecl::Sensor(n, v) => {
                        out.push_str(&format!("sensor {} = {}", n.text, lit(v)))
                    }
                }
                out.push('\n');
            }
        }
        Item::Class(c) => {
            out.push_str(&format!("class {}", c.name.text));
            if let Some(p) = &c.parent {
                out.push_str(&format!(" < {}", p.text));
            }
            if !c.attributes.is_empty() {
                out.push_str(&format!(" attributes({})", attrs(&c.attributes)));
            }
            if !c.positions.is_empty() {
                let p: Vec<&str> = c.positions.iter().map(|p| p.text.as_str()).collect();
                out.push_str(&format!(" positions({})", p.join(", ")));
            }
            out.push('\n');
        }
        Item::Instance(i) => {
            out.push_str(&format!("instance {} : {}", i.name.text, i.class.text));
            if let Some(p) = &i.part_of {
                out.push_str(&format!(" part_of {}", p.text));
            }
            if !i.attributes.is_empty() {
                out.push_str(&format!(" attributes({})", attrs(&i.attributes)));
            }
            out.push('\n');
        }
        Item::Operator(o) => print_operator(out, o),
    }
}

fn print_operator(out: &mut String, o: &OperatorDecl) {
    let mut summary = String::new();
    let _ = write_symbol(&mut summary, &o.summary);
    // A summary is always quoted, even one word, so that it reads back as the summary.
    if !summary.starts_with('"') {
        summary = format!("\"{summary}\"");
    }
    out.push_str(&format!(
        "operator {}\n  summary {summary}\n  roles gripped ?{} isa {}, target ?{} isa {}\n  goal",
        o.name.text,
        o.gripped.var.text,
        o.gripped.class.text,
        o.target.var.text,
        o.target.class.text
    ));
    for (i, c) in o.goal.iter().enumerate() {
        if i > 0 {
            out.push_str("\n      ");
        }
        out.push(' ');
        out.push_str(&condition(c));
    }
    if !o.checks.is_empty() {
        let checks: Vec<String> = o.checks.iter().map(expr).collect();
        out.push_str(&format!("\n  check {}", checks.join(", ")));
    }
    out.push('\n');
}

fn attrs(a: &[(Name, Literal)]) -> String {
    let v: Vec<String> = a
        .iter()
        .map(|(n, l)| format!("{} = {}", n.text, lit(l)))
        .collect();
    v.join(", ")
}

pub(crate) fn condition(c: &Condition) -> String {
    match c {
        Condition::Pattern {
            binding,
            template,
            slots,
        } => {
            let mut s = String::new();
            if let Some(b) = binding {
                s.push_str(&format!("?{} <- ", b.text));
            }
            let sl: Vec<String> = slots
                .iter()
                .map(|(n, c)| format!("{}: {}", n.text, constraint(c, 0)))
                .collect();
            s.push_str(&format!("{}({})", template.text, sl.join(", ")));
            s
        }
        Condition::Operation { terms, .. } => {
            format!(
                "operation {} {} {}",
                term(&terms[0]),
                term(&terms[1]),
                term(&terms[2])
            )
        }
        Condition::State {
            object,
            attribute,
            op,
            value,
            ..
        } => {
            format!(
                "state {}.{} {} {}",
                term(object),
                attribute.text,
                op.text(),
                expr_prec(value, 5)
            )
        }
        Condition::Sensor {
            name, op, value, ..
        } => {
            format!("sensor {} {} {}", name.text, op.text(), expr_prec(value, 5))
        }
        Condition::Isa { var, class } => format!("?{} isa {}", var.text, class.text),
        Condition::Attribute {
            var,
            attribute,
            op,
            value,
        } => {
            format!(
                "?{}.{} {} {}",
                var.text,
                attribute.text,
                op.text(),
                expr_prec(value, 5)
            )
        }
        Condition::Not(_, inner) => format!("not {}", condition(inner)),
        Condition::Test(_, e) => format!("test {}", expr(e)),
    }
}

/// Prints a constraint; `level` 0 = inside `&`, 1 = inside `|`, 2 = unit.
fn constraint(c: &Constraint, level: u8) -> String {
    match c {
        Constraint::Var(n) => format!("?{}", n.text),
        Constraint::Lit(l, _) => lit(l),
        Constraint::Not(inner) => format!("~{}", constraint(inner, 2)),
        Constraint::Cmp(op, e) => {
            let s = format!("{} {}", op.text(), expr_prec(e, 5));
            if level >= 1 { format!("({s})") } else { s }
        }
        Constraint::Or(parts) => {
            let v: Vec<String> = parts.iter().map(|p| constraint(p, 2)).collect();
            let s = v.join(" | ");
            if level >= 2 { format!("({s})") } else { s }
        }
        Constraint::And(parts) => {
            let v: Vec<String> = parts.iter().map(|p| constraint(p, 1)).collect();
            let s = v.join(" & ");
            if level >= 1 { format!("({s})") } else { s }
        }
    }
}

fn action(a: &Action) -> String {
    let slots = |s: &[(Name, Expr)]| {
        let v: Vec<String> = s
            .iter()
            .map(|(n, e)| format!("{}: {}", n.text, expr(e)))
            .collect();
        v.join(", ")
    };
    match a {
        Action::Action(n) => format!("action {}", n.text),
        Action::Param(n, e) => format!("param {} = {}", n.text, expr(e)),
        Action::Set(o, at, e) => format!("set {}.{} = {}", term(o), at.text, expr(e)),
        Action::Assert(t, s) => format!("assert {}({})", t.text, slots(s)),
        Action::Retract(v) => format!("retract ?{}", v.text),
        Action::Modify(v, s) => format!("modify ?{}({})", v.text, slots(s)),
        Action::Halt(_) => "halt".to_string(),
    }
}

/// Prints an expression.
pub(crate) fn expr(e: &Expr) -> String {
    expr_prec(e, 0)
}

/// Prints an expression that must bind at least as tightly as `min_prec`.
fn expr_prec(e: &Expr, min_prec: u8) -> String {
    match e {
        Expr::Lit(l, _) => lit(l),
        Expr::Var(n) => format!("?{}", n.text),
        Expr::Attr(v, a) => format!("?{}.{}", v.text, a.text),
        Expr::Call(n, args) => {
            let a: Vec<String> = args.iter().map(expr).collect();
            format!("{}({})", n.text, a.join(", "))
        }
        Expr::Bin(op, a, b) => {
            let p = op.precedence();
            // Comparisons do not chain, so one on the left of another keeps its parentheses.
            let left = if matches!(op, BinOp::Cmp(_)) {
                p + 1
            } else {
                p
            };
            let s = format!(
                "{} {} {}",
                expr_prec(a, left),
                op.text(),
                expr_prec(b, p + 1)
            );
            if p < min_prec { format!("({s})") } else { s }
        }
        // A negated numeric literal is parenthesised so that it does not read back as a
        // negative literal.
        Expr::Neg(_, a) if matches!(**a, Expr::Lit(Literal::Int(_) | Literal::Float(_), _)) => {
            format!("-({})", expr(a))
        }
        Expr::Neg(_, a) => format!("-{}", expr_prec(a, 7)),
        Expr::Not(_, a) => {
            let s = format!("not {}", expr_prec(a, 3));
            if 3 < min_prec { format!("({s})") } else { s }
        }
        Expr::If(_, c, a, b) => {
            let s = format!("if {} then {} else {}", expr(c), expr(a), expr(b));
            if min_prec > 0 { format!("({s})") } else { s }
        }
        Expr::Let(v, a, b) => {
            let s = format!("let ?{} = {} in {}", v.text, expr(a), expr(b));
            if min_prec > 0 { format!("({s})") } else { s }
        }
    }
}
