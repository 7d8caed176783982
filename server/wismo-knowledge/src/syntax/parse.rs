//! The parser: tokens into items — templates, functions, rules, operators, facts, classes
//! and instances — recovering at the next top-level keyword after an error. Conditions,
//! constraints, actions and expressions are parsed in the child `conditions`.

mod conditions;

use crate::diag::{Diagnostic, Span};

use super::lex::{Tok, lex};
use super::*;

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

/// The rules declared in `(file, text)` sources, in order (what parses of each; diagnostics
/// are the loader's to report).
pub fn parse_rules<'a>(sources: impl IntoIterator<Item = (&'a str, &'a str)>) -> Vec<RuleDecl> {
    sources
        .into_iter()
        .flat_map(|(file, text)| parse(file, text).0.items)
        .filter_map(|i| match i {
            Item::Rule(r) => Some(r),
            _ => None,
        })
        .collect()
}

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
    pub(super) fn peek(&self) -> &Tok {
        &self.toks[self.pos.min(self.toks.len() - 1)].0
    }

    pub(super) fn peek_at(&self, n: usize) -> &Tok {
        &self.toks[(self.pos + n).min(self.toks.len() - 1)].0
    }

    pub(super) fn span(&self) -> Span {
        self.toks[self.pos.min(self.toks.len() - 1)].1
    }

    pub(super) fn at_eof(&self) -> bool {
        matches!(self.peek(), Tok::Eof)
    }

    pub(super) fn bump(&mut self) -> (Tok, Span) {
        let t = self.toks[self.pos.min(self.toks.len() - 1)].clone();
        if self.pos < self.toks.len() - 1 {
            self.pos += 1;
        }
        t
    }

    pub(super) fn error<T>(&mut self, expected: &str) -> PResult<T> {
        let found = self.peek().describe();
        let span = self.span();
        self.diags
            .push(Diagnostic::new(self.file, span, expected, &found));
        Err(())
    }

    pub(super) fn is_punct(&self, p: &str) -> bool {
        matches!(self.peek(), Tok::Punct(q) if *q == p)
    }

    pub(super) fn is_kw(&self, kw: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == kw)
    }

    pub(super) fn at_item_start(&self) -> bool {
        matches!(self.peek(), Tok::Ident(s) if ITEM_KEYWORDS.contains(&s.as_str())) || self.at_eof()
    }

    pub(super) fn eat_punct(&mut self, p: &str) -> bool {
        if self.is_punct(p) {
            self.bump();
            true
        } else {
            false
        }
    }

    pub(super) fn expect_punct(&mut self, p: &str) -> PResult<Span> {
        if self.is_punct(p) {
            Ok(self.bump().1)
        } else {
            self.error(&format!("`{p}`"))
        }
    }

    pub(super) fn expect_kw(&mut self, kw: &str) -> PResult<Span> {
        if self.is_kw(kw) {
            Ok(self.bump().1)
        } else {
            self.error(&format!("`{kw}`"))
        }
    }

    /// A parenthesised list `( item, … )`, possibly empty, each item read by `item`.
    pub(super) fn paren_list<T>(
        &mut self,
        mut item: impl FnMut(&mut Self) -> PResult<T>,
    ) -> PResult<Vec<T>> {
        self.expect_punct("(")?;
        let mut items = Vec::new();
        if !self.is_punct(")") {
            loop {
                items.push(item(self)?);
                if !self.eat_punct(",") {
                    break;
                }
            }
        }
        self.expect_punct(")")?;
        Ok(items)
    }

    /// `name sep value`: a name (`what` when it is missing), the punctuation `sep`, and the
    /// value `value` reads.
    pub(super) fn named<T>(
        &mut self,
        what: &str,
        sep: &str,
        value: impl FnOnce(&mut Self) -> PResult<T>,
    ) -> PResult<(Name, T)> {
        let name = self.ident(what)?;
        self.expect_punct(sep)?;
        Ok((name, value(self)?))
    }

    /// What `f` reads one nesting level deeper; refused past the nesting limit, so that the
    /// later stages, which recurse over the tree, never overflow the stack.
    pub(super) fn nested<T>(&mut self, f: impl FnOnce(&mut Self) -> PResult<T>) -> PResult<T> {
        self.enter()?;
        let r = f(self);
        self.depth -= 1;
        r
    }

    pub(super) fn ident(&mut self, what: &str) -> PResult<Name> {
        match self.peek().clone() {
            Tok::Ident(s) if !RESERVED.contains(&s.as_str()) => {
                let span = self.bump().1;
                Ok(Name { text: s, span })
            }
            _ => self.error(what),
        }
    }

    pub(super) fn var(&mut self, what: &str) -> PResult<Name> {
        match self.peek().clone() {
            Tok::Var(s) => {
                let span = self.bump().1;
                Ok(Name { text: s, span })
            }
            _ => self.error(what),
        }
    }

    pub(super) fn recover(&mut self, start: usize) {
        // Skip at least one token so that recovery always makes progress, but do not skip the
        // keyword of the next item if the error was found there.
        if self.pos == start {
            self.bump();
        }
        while !self.at_item_start() {
            self.bump();
        }
    }

    pub(super) fn item(&mut self) -> PResult<Item> {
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

    pub(super) fn template(&mut self) -> PResult<TemplateDecl> {
        self.bump();
        let name = self.ident("a template name")?;
        let slots = self.paren_list(|p| p.ident("a slot name"))?;
        Ok(TemplateDecl { name, slots })
    }

    pub(super) fn function(&mut self) -> PResult<FunctionDecl> {
        self.bump();
        let name = self.ident("a function name")?;
        let params = self.paren_list(|p| p.var("a parameter variable such as `?x`"))?;
        self.expect_punct("=")?;
        let body = self.expr()?;
        Ok(FunctionDecl { name, params, body })
    }

    pub(super) fn rule(&mut self) -> PResult<RuleDecl> {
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

    pub(super) fn operator(&mut self) -> PResult<OperatorDecl> {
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

    pub(super) fn role(&mut self) -> PResult<RoleDecl> {
        let var = self.var("a role variable such as `?g`")?;
        self.expect_kw("isa")?;
        let class = self.ident("a class name")?;
        Ok(RoleDecl { var, class })
    }

    pub(super) fn term(&mut self, what: &str) -> PResult<Term> {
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

    pub(super) fn literal(&mut self, what: &str) -> PResult<Literal> {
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

    pub(super) fn cmp_op(&mut self) -> Option<CmpOp> {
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

    pub(super) fn facts(&mut self) -> PResult<FactsDecl> {
        let span = self.bump().1;
        let mut facts = Vec::new();
        while !self.at_item_start() {
            facts.push(self.fact()?);
            self.eat_punct(",");
        }
        Ok(FactsDecl { span, facts })
    }

    pub(super) fn fact(&mut self) -> PResult<FactDecl> {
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
                let slots =
                    self.paren_list(|p| p.named("a slot name", ":", |p| p.literal("a constant")))?;
                Ok(FactDecl::Template(template, slots))
            }
            _ => self.error("a fact"),
        }
    }

    pub(super) fn attr_list(&mut self) -> PResult<Vec<(Name, Literal)>> {
        self.paren_list(|p| p.named("an attribute name", "=", |p| p.literal("a constant")))
    }

    pub(super) fn class(&mut self) -> PResult<ClassDecl> {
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
                positions.extend(self.paren_list(|p| p.ident("a position name"))?);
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

    pub(super) fn instance(&mut self) -> PResult<InstanceDecl> {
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
}
