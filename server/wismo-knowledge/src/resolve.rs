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

mod rules;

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
    Pattern(RPattern),
    Test(RExpr),
}

/// A resolved pattern: facts of a template, with the tests on their slots.
#[derive(Clone, Debug)]
pub(crate) struct RPattern {
    pub(crate) template: TemplateId,
    pub(crate) negated: bool,
    /// Tests that read only constants (alpha network).
    pub(crate) alpha: Vec<SlotTest>,
    /// Tests that read variables (join network).
    pub(crate) beta: Vec<SlotTest>,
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
                    RCond::Pattern(p) => {
                        let _ = writeln!(
                            out,
                            "  {i}: {}{} alpha={} beta={}  # {}",
                            if p.negated { "not " } else { "" },
                            self.symbols.name(self.templates[p.template as usize].name),
                            p.alpha.len(),
                            p.beta.len(),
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
