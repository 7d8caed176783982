//! Stage 2: syntax → resolved rule base (templates, slots and variables resolved to indices).
//!
//! Every problem becomes a [`Diagnostic`]; a rule with an error is dropped, the others are kept.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;

use crate::diag::{Diagnostic, Span};
use crate::eval::eval_const;
use crate::expr::{Builtin, FACT_SLOT, RExpr, VarLoc};
use crate::frames::{AttrValue, Frames};
use crate::operator::Operator;
use crate::syntax::{
    self, Action, BinOp, CmpOp, Condition, Constraint, Expr, FactDecl, Item, Literal, Name,
    RuleKind, Term,
};
use crate::value::{Sym, Symbols, Value};

/// Index of a template.
pub type TemplateId = u32;

/// The most slots a template may have, and the most parameters a function may have: indices
/// are `u16` (with [`FACT_SLOT`] reserved), and no rule base comes near.
const MAX_SLOTS: usize = 1024;

/// The most conditions a rule may have. The match network activates a rule's nodes one from
/// the other, one stack frame each, so this bounds the stack a rule needs.
const MAX_CONDITIONS: usize = 512;

/// A predicate on one slot value.
#[derive(Clone, Debug)]
pub(crate) enum Pred {
    Eq(RExpr),
    Cmp(CmpOp, RExpr),
    Not(Box<Pred>),
    Or(Vec<Pred>),
    And(Vec<Pred>),
    /// The slot holds a class name that is, or inherits from, this class.
    IsA(Sym),
}

impl Pred {
    fn is_const(&self) -> bool {
        match self {
            Pred::Eq(e) | Pred::Cmp(_, e) => e.is_const(),
            Pred::Not(p) => p.is_const(),
            Pred::Or(ps) | Pred::And(ps) => ps.iter().all(Pred::is_const),
            Pred::IsA(_) => true,
        }
    }
}

/// A test on one slot of the candidate fact.
#[derive(Clone, Debug)]
pub(crate) struct SlotTest {
    pub slot: u16,
    pub pred: Pred,
}

/// A resolved condition.
#[derive(Clone, Debug)]
pub(crate) enum RCond {
    Pattern {
        template: TemplateId,
        negated: bool,
        /// Tests that read only constants (alpha network).
        alpha: Vec<SlotTest>,
        /// Tests that read variables (join network).
        beta: Vec<SlotTest>,
    },
    Test(RExpr),
}

/// A resolved action.
#[derive(Clone, Debug)]
pub(crate) enum RAction {
    Action(Sym),
    Param(Sym, RExpr),
    Set(RExpr, Sym, RExpr),
    Assert(TemplateId, Vec<(u16, RExpr)>),
    Retract(u16),
    Modify(u16, Vec<(u16, RExpr)>),
    Halt,
}

/// Where a rule comes from, as conflict resolution ranks it: every activation of a higher
/// tier fires before any activation of a lower one, whatever their salience. Set by the loader
/// per source file ([`load_tiered`]); [`load`] puts every rule in [`Tier::WRITTEN`].
///
/// WISMO uses two tiers: rules learned by demonstration ([`Tier::LEARNED`]) before the
/// hand-written ones, so that what an operator taught for a class wins where both apply.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Tier(pub u8);

impl Tier {
    /// Hand-written rule files (and every rule loaded with [`load`]).
    pub const WRITTEN: Tier = Tier(0);
    /// Rules learned by demonstration.
    pub const LEARNED: Tier = Tier(1);
}

/// A resolved rule.
#[derive(Clone, Debug)]
pub(crate) struct Rule {
    pub name: String,
    pub kind: RuleKind,
    pub tier: Tier,
    pub salience: i64,
    pub conds: Vec<RCond>,
    /// Printed conditions, for explanations.
    pub cond_text: Vec<String>,
    pub actions: Vec<RAction>,
    /// Variables visible on the right-hand side, sorted by name, with their locations.
    pub vars: Vec<(String, VarLoc)>,
    /// `file:line` of the rule.
    pub origin: String,
    /// The classes of its class tests (`?g isa probe`, outside `not`), in condition order: the
    /// engine ranks rules lower in the hierarchy as more specific.
    pub classes: Vec<String>,
}

/// A resolved template.
#[derive(Clone, Debug)]
pub(crate) struct Template {
    pub name: Sym,
    pub slots: Vec<Sym>,
}

/// A resolved function.
#[derive(Clone, Debug)]
pub(crate) struct Function {
    pub body: RExpr,
    pub locals: u16,
}

/// Names of the built-in templates through which WISMO's vocabulary is matched.
pub(crate) const OBJECT: TemplateId = 0;
pub(crate) const STATE: TemplateId = 1;
pub(crate) const OPERATION: TemplateId = 2;
pub(crate) const SENSOR: TemplateId = 3;

/// A loaded, resolved rule base: templates, functions, rules, initial facts and any frames
/// declared in the files. Build an [`crate::Engine`] from it.
#[derive(Clone, Debug)]
pub struct RuleBase {
    pub(crate) symbols: Symbols,
    pub(crate) templates: Vec<Template>,
    pub(crate) functions: Vec<Function>,
    pub(crate) rules: Vec<Rule>,
    pub(crate) facts: Vec<(TemplateId, Vec<Value>)>,
    pub(crate) frames: Frames,
    pub(crate) operators: Vec<Operator>,
}

/// The result of loading rule files: the rule base (with every rule that resolved) plus all
/// diagnostics, in file order.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The rule base.
    pub rules: RuleBase,
    /// Every error found, in file order.
    pub diagnostics: Vec<Diagnostic>,
}

impl RuleBase {
    /// Names of the rules, in definition order.
    pub fn rule_names(&self) -> impl Iterator<Item = &str> {
        self.rules.iter().map(|r| r.name.as_str())
    }

    /// The tier of the rule of that name.
    pub fn tier_of(&self, rule: &str) -> Option<Tier> {
        self.rules.iter().find(|r| r.name == rule).map(|r| r.tier)
    }

    /// Number of rules.
    pub fn len(&self) -> usize {
        self.rules.len()
    }

    /// True if there are no rules.
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// The operators declared in the loaded files, in file and declaration order.
    pub fn operators(&self) -> &[Operator] {
        &self.operators
    }

    /// Frames declared with `class`/`instance` in the loaded files.
    pub fn frames(&self) -> &Frames {
        &self.frames
    }

    /// A deterministic text dump of the resolved rule base, for snapshot tests.
    pub fn dump(&self) -> String {
        let mut out = String::new();
        for t in &self.templates {
            let slots: Vec<&str> = t.slots.iter().map(|s| self.symbols.name(*s)).collect();
            let _ = writeln!(
                out,
                "template {}({})",
                self.symbols.name(t.name),
                slots.join(", ")
            );
        }
        for r in &self.rules {
            let _ = writeln!(
                out,
                "rule {} kind={} salience={} @{}",
                r.name,
                r.kind.keyword(),
                r.salience,
                r.origin
            );
            for (i, c) in r.conds.iter().enumerate() {
                match c {
                    RCond::Pattern {
                        template,
                        negated,
                        alpha,
                        beta,
                    } => {
                        let _ = writeln!(
                            out,
                            "  {i}: {}{} alpha={} beta={}  # {}",
                            if *negated { "not " } else { "" },
                            self.symbols.name(self.templates[*template as usize].name),
                            alpha.len(),
                            beta.len(),
                            r.cond_text[i]
                        );
                    }
                    RCond::Test(_) => {
                        let _ = writeln!(out, "  {i}: test  # {}", r.cond_text[i]);
                    }
                }
            }
            let vars: Vec<String> = r
                .vars
                .iter()
                .map(|(n, l)| {
                    if l.slot == FACT_SLOT {
                        format!("?{n}=fact@{}", l.cond)
                    } else {
                        format!("?{n}=@{}.{}", l.cond, l.slot)
                    }
                })
                .collect();
            let _ = writeln!(out, "  vars: {}", vars.join(" "));
            let _ = writeln!(out, "  actions: {}", r.actions.len());
        }
        out
    }
}

struct Resolver {
    symbols: Symbols,
    templates: Vec<Template>,
    template_index: HashMap<String, TemplateId>,
    function_index: HashMap<String, (u32, usize)>,
    functions: Vec<Option<Function>>,
    diags: Vec<Diagnostic>,
}

/// Scope of variables while resolving one rule or function.
#[derive(Default, Clone)]
struct Scope {
    vars: BTreeMap<String, VarLoc>,
    locals: Vec<String>,
    max_locals: u16,
}

/// Loads rule files given as `(file name, text)` pairs. Never fails: errors are diagnostics.
/// Every rule is in [`Tier::WRITTEN`].
pub fn load(sources: &[(&str, &str)]) -> Loaded {
    let tiered: Vec<(&str, &str, Tier)> = sources
        .iter()
        .map(|(f, t)| (*f, *t, Tier::WRITTEN))
        .collect();
    load_tiered(&tiered)
}

/// Loads rule files given as `(file name, text, tier)`: like [`load`], with each file's rules
/// in the tier given (see [`Tier`]).
pub fn load_tiered(sources: &[(&str, &str, Tier)]) -> Loaded {
    let mut parsed = Vec::new();
    let mut diags = Vec::new();
    for (file, text, tier) in sources {
        let (ast, d) = syntax::parse(file, text);
        diags.extend(d);
        parsed.push((*file, ast, *tier));
    }
    let mut symbols = Symbols::default();
    // `false` and `true` get the first two symbols so that truth tests are cheap.
    symbols.intern("false");
    symbols.intern("true");
    let mut r = Resolver {
        symbols,
        templates: Vec::new(),
        template_index: HashMap::new(),
        function_index: HashMap::new(),
        functions: Vec::new(),
        diags: Vec::new(),
    };
    for (name, slots) in [
        ("object", &["name", "class", "part_of"][..]),
        ("state", &["object", "attribute", "value"][..]),
        ("operation", &["operator", "gripped", "target"][..]),
        ("sensor", &["name", "value"][..]),
    ] {
        let t = Template {
            name: r.symbols.intern(name),
            slots: slots.iter().map(|s| r.symbols.intern(s)).collect(),
        };
        r.template_index
            .insert(name.to_string(), r.templates.len() as TemplateId);
        r.templates.push(t);
    }
    // Pass 1: templates and function signatures, so that order in the files does not matter.
    for (file, ast, _) in &parsed {
        for item in &ast.items {
            match item {
                Item::Template(t) => {
                    if r.template_index.contains_key(&t.name.text) {
                        r.err(
                            file,
                            t.name.span,
                            "a new template name",
                            &format!("`{}`, already defined", t.name.text),
                        );
                        continue;
                    }
                    if r.too_many(
                        file,
                        t.name.span,
                        "slots in a template",
                        t.slots.len(),
                        MAX_SLOTS,
                    ) {
                        continue;
                    }
                    let mut slots = Vec::new();
                    for s in &t.slots {
                        let sym = r.symbols.intern(&s.text);
                        if slots.contains(&sym) {
                            r.err(
                                file,
                                s.span,
                                "a new slot name",
                                &format!("`{}`, already in this template", s.text),
                            );
                        }
                        slots.push(sym);
                    }
                    let id = r.templates.len() as TemplateId;
                    r.templates.push(Template {
                        name: r.symbols.intern(&t.name.text),
                        slots,
                    });
                    r.template_index.insert(t.name.text.clone(), id);
                }
                Item::Function(f) => {
                    if r.function_index.contains_key(&f.name.text)
                        || Builtin::lookup(&f.name.text).is_some()
                    {
                        r.err(
                            file,
                            f.name.span,
                            "a new function name",
                            &format!("`{}`, already defined", f.name.text),
                        );
                        continue;
                    }
                    let n = f.params.len();
                    if r.too_many(file, f.name.span, "parameters of a function", n, MAX_SLOTS) {
                        continue;
                    }
                    let id = r.functions.len() as u32;
                    r.functions.push(None);
                    r.function_index
                        .insert(f.name.text.clone(), (id, f.params.len()));
                }
                _ => {}
            }
        }
    }
    // Pass 2: function bodies, rules, facts, frames.
    let mut rules: Vec<Rule> = Vec::new();
    let mut rule_names: HashMap<String, String> = HashMap::new();
    let mut facts = Vec::new();
    let mut frames = Frames::new();
    let mut operators: Vec<Operator> = Vec::new();
    let mut operator_names: HashMap<String, String> = HashMap::new();
    for (file, ast, tier) in &parsed {
        for item in &ast.items {
            match item {
                Item::Function(f) => {
                    let Some((id, _)) = r.function_index.get(&f.name.text).copied() else {
                        continue;
                    };
                    if r.functions[id as usize].is_some() {
                        continue;
                    }
                    let mut scope = Scope::default();
                    for p in &f.params {
                        scope.locals.push(p.text.clone());
                    }
                    scope.max_locals = scope.locals.len() as u16;
                    let before = r.diags.len();
                    let body = r.expr(file, &f.body, &mut scope, None);
                    if r.diags.len() == before {
                        r.functions[id as usize] = Some(Function {
                            body,
                            locals: scope.max_locals,
                        });
                    }
                }
                Item::Rule(rule) => {
                    if let Some(prev) = rule_names.get(&rule.name.text) {
                        r.err(
                            file,
                            rule.name.span,
                            "a new rule name",
                            &format!("`{}`, already defined at {prev}", rule.name.text),
                        );
                        continue;
                    }
                    let origin = format!("{file}:{}", rule.name.span.line);
                    rule_names.insert(rule.name.text.clone(), origin.clone());
                    if let Some(mut res) = r.rule(file, rule, origin) {
                        res.tier = *tier;
                        rules.push(res);
                    }
                }
                Item::Facts(block) => {
                    for f in &block.facts {
                        if let Some(fact) = r.fact(file, f) {
                            facts.push(fact);
                        }
                    }
                }
                Item::Class(c) => {
                    let attrs: Vec<(&str, AttrValue)> = c
                        .attributes
                        .iter()
                        .map(|(n, l)| (n.text.as_str(), attr_value(l)))
                        .collect();
                    let positions: Vec<&str> =
                        c.positions.iter().map(|p| p.text.as_str()).collect();
                    if let Err(e) = frames.add_class(
                        &c.name.text,
                        c.parent.as_ref().map(|p| p.text.as_str()),
                        &attrs,
                        &positions,
                    ) {
                        r.err(file, c.name.span, "a valid class", &e.to_string());
                    }
                }
                Item::Instance(i) => {
                    let attrs: Vec<(&str, AttrValue)> = i
                        .attributes
                        .iter()
                        .map(|(n, l)| (n.text.as_str(), attr_value(l)))
                        .collect();
                    if let Err(e) = frames.add_instance(
                        &i.name.text,
                        &i.class.text,
                        &attrs,
                        i.part_of.as_ref().map(|p| p.text.as_str()),
                    ) {
                        r.err(file, i.name.span, "a valid instance", &e.to_string());
                    }
                }
                Item::Operator(o) => {
                    if let Some(prev) = operator_names.get(&o.name.text) {
                        r.err(
                            file,
                            o.name.span,
                            "a new operator name",
                            &format!("`{}`, already declared at {prev}", o.name.text),
                        );
                        continue;
                    }
                    operator_names
                        .insert(o.name.text.clone(), format!("{file}:{}", o.name.span.line));
                    match crate::operator::resolve(file, o) {
                        Ok(op) => operators.push(op),
                        Err(d) => r.diags.extend(d),
                    }
                }
                Item::Template(_) => {}
            }
        }
    }
    diags.extend(r.diags);
    diags.sort_by_key(|d| (d.file.clone(), d.line, d.col));
    let functions = r
        .functions
        .into_iter()
        .map(|f| {
            f.unwrap_or(Function {
                body: RExpr::Lit(Value::Nil),
                locals: 0,
            })
        })
        .collect();
    Loaded {
        rules: RuleBase {
            symbols: r.symbols,
            templates: r.templates,
            functions,
            rules,
            facts,
            frames,
            operators,
        },
        diagnostics: diags,
    }
}

fn attr_value(l: &Literal) -> AttrValue {
    match l {
        Literal::Nil => AttrValue::Symbol("nil".to_string()),
        Literal::Int(i) => AttrValue::Int(*i),
        Literal::Float(x) => AttrValue::Float(*x),
        Literal::Sym(s) => AttrValue::Symbol(s.clone()),
    }
}

impl Resolver {
    fn err(&mut self, file: &str, span: Span, expected: &str, found: &str) {
        self.diags
            .push(Diagnostic::new(file, span, expected, found));
    }

    /// Reports `n` `what` (e.g. "slots in a template") if that is more than `max`, and says
    /// whether it was.
    fn too_many(&mut self, file: &str, span: Span, what: &str, n: usize, max: usize) -> bool {
        if n > max {
            self.err(file, span, &format!("at most {max} {what}"), &n.to_string());
        }
        n > max
    }

    fn lit(&mut self, l: &Literal) -> Value {
        match l {
            Literal::Nil => Value::Nil,
            Literal::Int(i) => Value::Int(*i),
            Literal::Float(x) => Value::Float(*x),
            Literal::Sym(s) => Value::Sym(self.symbols.intern(s)),
        }
    }

    fn template(&mut self, file: &str, name: &Name) -> Option<TemplateId> {
        match self.template_index.get(&name.text) {
            Some(t) => Some(*t),
            None => {
                self.err(
                    file,
                    name.span,
                    "a declared template",
                    &format!("`{}`", name.text),
                );
                None
            }
        }
    }

    fn slot(&mut self, file: &str, template: TemplateId, name: &Name) -> Option<u16> {
        let sym = self.symbols.intern(&name.text);
        let t = &self.templates[template as usize];
        match t.slots.iter().position(|s| *s == sym) {
            Some(i) => Some(i as u16),
            None => {
                let tname = self.symbols.name(t.name).to_string();
                let slots: Vec<&str> = t.slots.iter().map(|s| self.symbols.name(*s)).collect();
                let expected = format!("a slot of `{tname}` ({})", slots.join(", "));
                self.err(file, name.span, &expected, &format!("`{}`", name.text));
                None
            }
        }
    }

    fn rule(&mut self, file: &str, rule: &syntax::RuleDecl, origin: String) -> Option<Rule> {
        let n = rule.conditions.len();
        if self.too_many(
            file,
            rule.name.span,
            "conditions in a rule",
            n,
            MAX_CONDITIONS,
        ) {
            return None;
        }
        let before = self.diags.len();
        let mut scope = Scope::default();
        let mut conds = Vec::new();
        let mut cond_text = Vec::new();
        for (i, c) in rule.conditions.iter().enumerate() {
            cond_text.push(syntax::condition(c));
            if let Some(rc) = self.condition(file, c, i as u16, &mut scope, false) {
                conds.push(rc);
            }
        }
        let mut actions = Vec::new();
        for a in &rule.actions {
            if let Some(ra) = self.action(file, rule.kind, a, &mut scope, &conds) {
                actions.push(ra);
            }
        }
        if self.diags.len() != before {
            return None;
        }
        Some(Rule {
            name: rule.name.text.clone(),
            kind: rule.kind,
            tier: Tier::WRITTEN,
            salience: rule.salience,
            conds,
            cond_text,
            actions,
            vars: scope.vars.into_iter().collect(),
            origin,
            classes: rule
                .conditions
                .iter()
                .filter_map(|c| match c {
                    Condition::Isa { class, .. } => Some(class.text.clone()),
                    _ => None,
                })
                .collect(),
        })
    }

    fn term_constraint(&mut self, t: &Term) -> Option<Constraint> {
        match t {
            Term::Var(n) => Some(Constraint::Var(n.clone())),
            Term::Lit(l, s) => Some(Constraint::Lit(l.clone(), *s)),
            Term::Any(_) => None,
        }
    }

    fn cmp_constraint(op: CmpOp, value: &Expr) -> Constraint {
        match (op, value) {
            (CmpOp::Eq, Expr::Var(n)) => Constraint::Var(n.clone()),
            (CmpOp::Eq, Expr::Lit(l, s)) => Constraint::Lit(l.clone(), *s),
            (CmpOp::Ne, Expr::Lit(l, s)) => {
                Constraint::Not(Box::new(Constraint::Lit(l.clone(), *s)))
            }
            _ => Constraint::Cmp(op, value.clone()),
        }
    }

    fn condition(
        &mut self,
        file: &str,
        c: &Condition,
        idx: u16,
        scope: &mut Scope,
        negated: bool,
    ) -> Option<RCond> {
        let (template, slots): (TemplateId, Vec<(u16, Constraint)>) = match c {
            Condition::Not(span, inner) => {
                if negated || matches!(**inner, Condition::Test(..) | Condition::Attribute { .. }) {
                    self.err(
                        file,
                        *span,
                        "`not` followed by a pattern",
                        "a nested `not` or a test",
                    );
                    return None;
                }
                // Variables first bound inside `not` are local to it.
                let saved = scope.vars.clone();
                let r = self.condition(file, inner, idx, scope, true);
                scope.vars = saved;
                return r;
            }
            Condition::Test(_, e) => {
                return Some(RCond::Test(self.expr(file, e, scope, Some(idx))));
            }
            Condition::Attribute {
                var,
                attribute,
                op,
                value,
            } => {
                let e = Expr::Bin(
                    BinOp::Cmp(*op),
                    Box::new(Expr::Attr(var.clone(), attribute.clone())),
                    Box::new(value.clone()),
                );
                return Some(RCond::Test(self.expr(file, &e, scope, Some(idx))));
            }
            Condition::Pattern {
                binding,
                template,
                slots,
            } => {
                let t = self.template(file, template)?;
                if let Some(b) = binding {
                    if negated {
                        self.err(
                            file,
                            b.span,
                            "a pattern without a fact variable inside `not`",
                            &format!("`?{}`", b.text),
                        );
                    } else if scope.vars.contains_key(&b.text) {
                        self.err(
                            file,
                            b.span,
                            "a new fact variable",
                            &format!("`?{}`, already bound", b.text),
                        );
                    } else {
                        scope.vars.insert(
                            b.text.clone(),
                            VarLoc {
                                cond: idx,
                                slot: FACT_SLOT,
                            },
                        );
                    }
                }
                let mut out = Vec::new();
                for (n, c) in slots {
                    let s = self.slot(file, t, n)?;
                    out.push((s, c.clone()));
                }
                (t, out)
            }
            Condition::Operation { terms, .. } => {
                let mut out = Vec::new();
                for (i, t) in terms.iter().enumerate() {
                    if let Some(c) = self.term_constraint(t) {
                        out.push((i as u16, c));
                    }
                }
                (OPERATION, out)
            }
            Condition::State {
                object,
                attribute,
                op,
                value,
                ..
            } => {
                let mut out = Vec::new();
                if let Some(c) = self.term_constraint(object) {
                    out.push((0, c));
                }
                out.push((
                    1,
                    Constraint::Lit(Literal::Sym(attribute.text.clone()), attribute.span),
                ));
                out.push((2, Self::cmp_constraint(*op, value)));
                (STATE, out)
            }
            Condition::Sensor {
                name, op, value, ..
            } => {
                let out = vec![
                    (
                        0,
                        Constraint::Lit(Literal::Sym(name.text.clone()), name.span),
                    ),
                    (1, Self::cmp_constraint(*op, value)),
                ];
                (SENSOR, out)
            }
            Condition::Isa { var, class } => {
                let sym = self.symbols.intern(&class.text);
                let mut alpha = vec![SlotTest {
                    slot: 1,
                    pred: Pred::IsA(sym),
                }];
                let mut beta = Vec::new();
                self.bind_or_test(file, var, 0, idx, scope, &mut alpha, &mut beta, negated);
                return Some(RCond::Pattern {
                    template: OBJECT,
                    negated,
                    alpha,
                    beta,
                });
            }
        };
        let mut alpha = Vec::new();
        let mut beta = Vec::new();
        for (slot, c) in &slots {
            self.slot_constraint(file, c, *slot, idx, scope, &mut alpha, &mut beta, negated);
        }
        Some(RCond::Pattern {
            template,
            negated,
            alpha,
            beta,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn bind_or_test(
        &mut self,
        _file: &str,
        var: &Name,
        slot: u16,
        idx: u16,
        scope: &mut Scope,
        _alpha: &mut Vec<SlotTest>,
        beta: &mut Vec<SlotTest>,
        _negated: bool,
    ) {
        match scope.vars.get(&var.text) {
            Some(loc) if loc.slot == FACT_SLOT => {
                beta.push(SlotTest {
                    slot,
                    pred: Pred::Eq(RExpr::Var(*loc)),
                });
            }
            Some(loc) => beta.push(SlotTest {
                slot,
                pred: Pred::Eq(RExpr::Var(*loc)),
            }),
            None => {
                scope
                    .vars
                    .insert(var.text.clone(), VarLoc { cond: idx, slot });
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn slot_constraint(
        &mut self,
        file: &str,
        c: &Constraint,
        slot: u16,
        idx: u16,
        scope: &mut Scope,
        alpha: &mut Vec<SlotTest>,
        beta: &mut Vec<SlotTest>,
        negated: bool,
    ) {
        match c {
            Constraint::Var(v) => {
                self.bind_or_test(file, v, slot, idx, scope, alpha, beta, negated)
            }
            Constraint::And(parts) => {
                for p in parts {
                    self.slot_constraint(file, p, slot, idx, scope, alpha, beta, negated);
                }
            }
            other => {
                let pred = self.pred(file, other, scope, idx);
                let test = SlotTest { slot, pred };
                if test.pred.is_const() {
                    alpha.push(test)
                } else {
                    beta.push(test)
                }
            }
        }
    }

    fn pred(&mut self, file: &str, c: &Constraint, scope: &mut Scope, idx: u16) -> Pred {
        match c {
            Constraint::Var(v) => match scope.vars.get(&v.text) {
                Some(loc) => Pred::Eq(RExpr::Var(*loc)),
                None => {
                    self.err(
                        file,
                        v.span,
                        "a variable bound earlier (variables cannot be bound inside `~` or `|`)",
                        &format!("unbound `?{}`", v.text),
                    );
                    Pred::Eq(RExpr::Lit(Value::Nil))
                }
            },
            Constraint::Lit(l, _) => Pred::Eq(RExpr::Lit(self.lit(l))),
            Constraint::Not(inner) => Pred::Not(Box::new(self.pred(file, inner, scope, idx))),
            Constraint::Cmp(op, e) => Pred::Cmp(*op, self.expr(file, e, scope, Some(idx))),
            Constraint::Or(ps) => {
                Pred::Or(ps.iter().map(|p| self.pred(file, p, scope, idx)).collect())
            }
            Constraint::And(ps) => {
                Pred::And(ps.iter().map(|p| self.pred(file, p, scope, idx)).collect())
            }
        }
    }

    /// Resolves an expression. `cond` is the index of the condition being resolved (variables
    /// bound by it are visible: they read the candidate fact), or `None` on the right-hand side.
    #[allow(clippy::only_used_in_recursion)]
    fn expr(&mut self, file: &str, e: &Expr, scope: &mut Scope, cond: Option<u16>) -> RExpr {
        match e {
            Expr::Lit(l, _) => RExpr::Lit(self.lit(l)),
            Expr::Var(n) => self.var_expr(file, n, scope),
            Expr::Attr(v, a) => {
                let obj = self.var_expr(file, v, scope);
                RExpr::Attr(Box::new(obj), self.symbols.intern(&a.text))
            }
            Expr::Call(n, args) => {
                let rargs: Vec<RExpr> = args
                    .iter()
                    .map(|a| self.expr(file, a, scope, cond))
                    .collect();
                if let Some((b, arity)) = Builtin::lookup(&n.text) {
                    if arity != rargs.len() {
                        self.err(
                            file,
                            n.span,
                            &format!("{arity} argument(s) to `{}`", n.text),
                            &rargs.len().to_string(),
                        );
                    }
                    return RExpr::Builtin(b, rargs);
                }
                if let Some((id, arity)) = self.function_index.get(&n.text).copied() {
                    if arity != rargs.len() {
                        self.err(
                            file,
                            n.span,
                            &format!("{arity} argument(s) to `{}`", n.text),
                            &rargs.len().to_string(),
                        );
                    }
                    return RExpr::User(id, rargs);
                }
                if rargs.len() == 1 {
                    // An unknown one-argument call is a symbolic position such as `pre(?g)`.
                    let kind = self.symbols.intern(&n.text);
                    let mut it = rargs.into_iter();
                    return RExpr::Pos(kind, Box::new(it.next().unwrap_or(RExpr::Lit(Value::Nil))));
                }
                self.err(
                    file,
                    n.span,
                    "a built-in, a declared function or a position `name(?object)`",
                    &format!("`{}`", n.text),
                );
                RExpr::Lit(Value::Nil)
            }
            Expr::Bin(op, a, b) => {
                let a = self.expr(file, a, scope, cond);
                let b = self.expr(file, b, scope, cond);
                RExpr::Bin(*op, Box::new(a), Box::new(b))
            }
            Expr::Neg(_, a) => RExpr::Neg(Box::new(self.expr(file, a, scope, cond))),
            Expr::Not(_, a) => RExpr::Not(Box::new(self.expr(file, a, scope, cond))),
            Expr::If(_, c, a, b) => {
                let c = self.expr(file, c, scope, cond);
                let a = self.expr(file, a, scope, cond);
                let b = self.expr(file, b, scope, cond);
                RExpr::If(Box::new(c), Box::new(a), Box::new(b))
            }
            Expr::Let(v, a, b) => {
                let a = self.expr(file, a, scope, cond);
                let slot = scope.locals.len() as u16;
                scope.locals.push(v.text.clone());
                scope.max_locals = scope.max_locals.max(scope.locals.len() as u16);
                let b = self.expr(file, b, scope, cond);
                scope.locals.pop();
                RExpr::Let(slot, Box::new(a), Box::new(b))
            }
        }
    }

    fn var_expr(&mut self, file: &str, n: &Name, scope: &Scope) -> RExpr {
        if let Some(i) = scope.locals.iter().rposition(|l| *l == n.text) {
            return RExpr::Local(i as u16);
        }
        match scope.vars.get(&n.text) {
            Some(loc) => RExpr::Var(*loc),
            None => {
                self.err(
                    file,
                    n.span,
                    "a variable bound by an earlier condition",
                    &format!("unbound `?{}`", n.text),
                );
                RExpr::Lit(Value::Nil)
            }
        }
    }

    fn fact_var(&mut self, file: &str, n: &Name, scope: &Scope) -> Option<u16> {
        match scope.vars.get(&n.text) {
            Some(loc) if loc.slot == FACT_SLOT => Some(loc.cond),
            _ => {
                self.err(
                    file,
                    n.span,
                    "a fact variable bound with `?f <- pattern`",
                    &format!("`?{}`", n.text),
                );
                None
            }
        }
    }

    fn action(
        &mut self,
        file: &str,
        kind: RuleKind,
        a: &Action,
        scope: &mut Scope,
        conds: &[RCond],
    ) -> Option<RAction> {
        Some(match a {
            Action::Action(n) => {
                if kind != RuleKind::Action {
                    self.err(
                        file,
                        n.span,
                        "`action` only in rules of kind action",
                        &format!("a rule of kind {}", kind.keyword()),
                    );
                    return None;
                }
                RAction::Action(self.symbols.intern(&n.text))
            }
            Action::Param(n, e) => {
                if kind != RuleKind::Parameter {
                    self.err(
                        file,
                        n.span,
                        "`param` only in rules of kind parameter",
                        &format!("a rule of kind {}", kind.keyword()),
                    );
                    return None;
                }
                let e = self.expr(file, e, scope, None);
                RAction::Param(self.symbols.intern(&n.text), e)
            }
            Action::Set(o, attr, e) => {
                let obj = match o {
                    Term::Var(n) => self.var_expr(file, n, scope),
                    Term::Lit(l, _) => RExpr::Lit(self.lit(l)),
                    Term::Any(s) => {
                        self.err(file, *s, "an object name or variable", "`_`");
                        return None;
                    }
                };
                let e = self.expr(file, e, scope, None);
                RAction::Set(obj, self.symbols.intern(&attr.text), e)
            }
            Action::Assert(t, slots) => {
                let tid = self.template(file, t)?;
                let mut out = Vec::new();
                for (n, e) in slots {
                    let s = self.slot(file, tid, n)?;
                    out.push((s, self.expr(file, e, scope, None)));
                }
                RAction::Assert(tid, out)
            }
            Action::Retract(v) => RAction::Retract(self.fact_var(file, v, scope)?),
            Action::Modify(v, slots) => {
                let cond = self.fact_var(file, v, scope)?;
                // The slots are those of the template of the pattern the variable is bound to.
                let Some(RCond::Pattern { template, .. }) = conds.get(cond as usize) else {
                    return None;
                };
                let template = *template;
                let mut out = Vec::new();
                for (n, e) in slots {
                    let s = self.slot(file, template, n)?;
                    out.push((s, self.expr(file, e, scope, None)));
                }
                RAction::Modify(cond, out)
            }
            Action::Halt(_) => RAction::Halt,
        })
    }

    fn fact(&mut self, file: &str, f: &FactDecl) -> Option<(TemplateId, Vec<Value>)> {
        let mut empty_scope = Scope::default();
        match f {
            FactDecl::Template(t, slots) => {
                let tid = self.template(file, t)?;
                let mut values = vec![Value::Nil; self.templates[tid as usize].slots.len()];
                for (n, l) in slots {
                    let s = self.slot(file, tid, n)?;
                    values[s as usize] = self.lit(l);
                }
                Some((tid, values))
            }
            FactDecl::State(o, a, e) => {
                let v = self.expr(file, e, &mut empty_scope, None);
                let v = match eval_const(&v, &self.symbols) {
                    Some(v) => v,
                    None => {
                        self.err(
                            file,
                            e.span(),
                            "a constant or a position such as `pre(probe_1)`",
                            "an expression",
                        );
                        return None;
                    }
                };
                Some((
                    STATE,
                    vec![
                        Value::Sym(self.symbols.intern(&o.text)),
                        Value::Sym(self.symbols.intern(&a.text)),
                        v,
                    ],
                ))
            }
            FactDecl::Operation(_, [a, b, c]) => Some((
                OPERATION,
                vec![
                    Value::Sym(self.symbols.intern(&a.text)),
                    Value::Sym(self.symbols.intern(&b.text)),
                    Value::Sym(self.symbols.intern(&c.text)),
                ],
            )),
            FactDecl::Sensor(n, l) => Some((
                SENSOR,
                vec![Value::Sym(self.symbols.intern(&n.text)), self.lit(l)],
            )),
        }
    }
}
