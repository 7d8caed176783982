//! Stages 3–5: compiled match network, working memory, agenda and firing.
//!
//! The network is of the Rete family: facts pass through shared alpha memories (constant
//! tests, dispatched by a hash on one slot) into per-rule chains of join nodes whose left
//! memories and right inputs are hashed on the first equality test between the new fact and
//! earlier bindings; `not` conditions are negative nodes with a blocker count per partial
//! match; `test` conditions are filter nodes. Only the changed fact is propagated, so a cycle
//! costs what the change touches, not rules × facts.
//!
//! Layout, for speed (see the "Rule engine" section of `BENCHMARKS.md`): a partial match
//! (token) lives in one arena with its facts in a flat array beside it, so reading a variable
//! is two loads; left memories are intrusive lists through the tokens, one per hash bucket, in
//! insertion order (O(1) to store or drop a token, no allocation); a negated pattern whose
//! only join test is `slot < ?var` (or `<=`, `>`, `>=`) counts its blockers by binary search
//! in an ordered index of the alpha memory instead of scanning it. None of this changes what
//! is matched or the order in which activations are created.

use std::cmp::Reverse;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;

mod activations;

pub use activations::Activation;

use crate::eval::{self, Env, EvalError};
use crate::expr::{FACT_SLOT, RExpr, VarLoc};
use crate::frames::{AttrValue, Frames};
use crate::resolve::{
    OBJECT, OPERATION, Pred, RAction, RCond, RuleBase, SENSOR, STATE, SlotTest, TemplateId, Tier,
};
use crate::syntax::{CmpOp, RuleKind};
use crate::value::{Sym, Symbols, Value};

/// Identifies a fact in working memory. Ids increase with assertion order (the fact's recency).
pub type FactId = u32;

const NONE: u32 = u32::MAX;

/// An error of the engine.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// No rule of that name.
    #[error("no rule named `{0}`")]
    UnknownRule(String),
    /// No template of that name.
    #[error("no template named `{0}`")]
    UnknownTemplate(String),
    /// A slot that the template does not have.
    #[error("template `{template}` has no slot `{slot}`")]
    UnknownSlot {
        /// Template.
        template: String,
        /// Slot.
        slot: String,
    },
    /// A right-hand side could not be evaluated.
    #[error("rule `{rule}`: {message}")]
    Eval {
        /// Rule.
        rule: String,
        /// What went wrong.
        message: String,
    },
    /// A fact id that is not (or no longer) in working memory.
    #[error("fact f-{0} is not in working memory")]
    NoSuchFact(FactId),
}

/// A right-hand-side effect, produced as a value; the caller performs it (see [`Engine::apply`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// Select the next elementary action type (`action open_gripper`).
    Action {
        /// Action type.
        action: Sym,
    },
    /// An action parameter (`param target = grip(?g)`).
    Param {
        /// Parameter name.
        name: Sym,
        /// Its value.
        value: Value,
    },
    /// A symbolic state update (`set gripper.state = open`).
    Set {
        /// Object.
        object: Value,
        /// Attribute.
        attribute: Sym,
        /// New value.
        value: Value,
    },
    /// Assert a fact.
    Assert {
        /// Template.
        template: TemplateId,
        /// Slot values in template order.
        slots: Vec<Value>,
    },
    /// Retract a fact.
    Retract {
        /// The fact.
        fact: FactId,
    },
    /// Replace some slots of a fact (retract and assert).
    Modify {
        /// The fact.
        fact: FactId,
        /// `(slot index, value)` pairs.
        slots: Vec<(u16, Value)>,
    },
    /// Stop the run.
    Halt,
}

/// One rule firing: the rule, the facts it matched, and the effects its right-hand side produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Firing {
    /// Index of the rule in the rule base.
    pub rule: usize,
    /// Facts matched by the positive conditions, in condition order (`None` for `not`/`test`).
    pub facts: Vec<Option<FactId>>,
    /// Effects, in right-hand-side order.
    pub effects: Vec<Effect>,
}

/// A firing explained: rule, bindings and the facts matched, rendered as text.
#[derive(Clone, Debug, PartialEq)]
pub struct Explanation {
    /// Rule name.
    pub rule: String,
    /// Rule kind.
    pub kind: RuleKind,
    /// Variable bindings, sorted by variable name.
    pub bindings: Vec<(String, String)>,
    /// For each condition: its text and the fact that matched it (if positive).
    pub matched: Vec<(String, Option<String>)>,
    /// Effects as text.
    pub effects: Vec<String>,
}

/// The answer to "why did rule R not fire?".
#[derive(Clone, Debug, PartialEq)]
pub enum WhyNot {
    /// The rule is on the agenda and will fire unless something else changes first.
    OnAgenda {
        /// Number of its activations.
        activations: usize,
    },
    /// Every match of the rule has already fired; refraction keeps it from firing again on the
    /// same facts.
    AlreadyFired {
        /// Number of matches that fired.
        matches: usize,
    },
    /// No complete match: the first condition that failed and the closest partial match.
    Failed {
        /// Index of the first condition no partial match gets past.
        condition: usize,
        /// Its text.
        condition_text: String,
        /// Facts of that condition's template that pass its constant tests.
        candidates: usize,
        /// For a failed `not`: a fact that blocks the closest partial match.
        blocking: Option<String>,
        /// The most recent partial match reaching that condition: bindings and matched facts.
        closest: Vec<(String, String)>,
    },
}

// ---------------------------------------------------------------------------------------------
// Network data
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct FactRec {
    template: TemplateId,
    slots: Box<[Value]>,
    alive: bool,
    /// Head of the intrusive list of tokens that matched this fact.
    tokens: u32,
    /// The next live fact in this fact's duplicate-detection chain (`NONE` at the end).
    dup_next: u32,
}

/// A fast, deterministic hasher for the network's internal `u64` keys (Fx-style).
#[derive(Clone, Copy, Default)]
struct FxHasher(u64);

impl std::hash::Hasher for FxHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u8(&mut self, i: u8) {
        self.write_u64(u64::from(i));
    }
    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    fn write_i64(&mut self, i: i64) {
        self.write_u64(i as u64);
    }
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

type FxBuild = std::hash::BuildHasherDefault<FxHasher>;

/// Combines the hashes of join values into one bucket key. Buckets may collide; every join
/// test is still checked, so a collision costs time, never correctness.
fn key_of<'a>(values: impl Iterator<Item = &'a Value>) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = FxHasher(0);
    for v in values {
        v.hash(&mut h);
    }
    h.finish()
}

/// The duplicate-detection hash of a fact.
fn fact_hash(template: TemplateId, slots: &[Value]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = FxHasher(0);
    template.hash(&mut h);
    for v in slots {
        v.hash(&mut h);
    }
    h.finish()
}

/// The key of a slot value in an ordered index: numbers (as `compare` sees them), not NaN.
fn ordered_key(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| !x.is_nan())
}

/// The total order of ordered-index entries: by number, then by fact.
fn ordered_before(a: (f64, FactId), b: (f64, FactId)) -> bool {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt()
}

#[derive(Clone, Debug, Default)]
struct Buckets<T> {
    /// Bucket for each key; unindexed memories use key 0.
    index: HashMap<u64, u32, FxBuild>,
    lists: Vec<Vec<T>>,
}

impl<T> Buckets<T> {
    fn bucket(&mut self, key: u64) -> u32 {
        if let Some(b) = self.index.get(&key) {
            return *b;
        }
        let b = self.lists.len() as u32;
        self.lists.push(Vec::new());
        self.index.insert(key, b);
        b
    }

    fn find(&self, key: u64) -> Option<u32> {
        self.index.get(&key).copied()
    }
}

/// A node's left memory: its partial matches, hashed on the join key. Each bucket is an
/// intrusive doubly-linked list through the tokens in insertion order, so that storing and
/// removing a partial match is O(1) and allocates nothing.
#[derive(Clone, Debug, Default)]
struct LeftMemory {
    index: HashMap<u64, u32, FxBuild>,
    /// (first, last) token of each bucket, buckets in creation order.
    ends: Vec<(u32, u32)>,
    /// Number of tokens held: a right activation of an empty memory costs one load.
    len: u32,
}

impl LeftMemory {
    fn find(&self, key: u64) -> Option<u32> {
        self.index.get(&key).copied()
    }
}

#[derive(Clone, Debug)]
struct Alpha {
    template: TemplateId,
    tests: Vec<SlotTest>,
    /// Facts in assertion order.
    all: Vec<FactId>,
    dead: usize,
    /// Hash indexes on a list of slots, shared by the nodes that join on them.
    indexes: Vec<(Vec<u16>, Buckets<FactId>)>,
    /// Ordered indexes on one numeric slot: the live facts whose slot holds a number (not NaN),
    /// sorted by that number. They answer "how many facts have `slot > x`" by binary search,
    /// for negative nodes whose only join test is such a comparison.
    ordered: Vec<(u16, Vec<(f64, FactId)>)>,
    /// Nodes fed by this memory, deepest node of a rule first.
    subscribers: Vec<u32>,
    /// The negative nodes among them, in the same order (visited when a fact leaves).
    neg_subscribers: Vec<u32>,
    text: String,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum NodeKind {
    Positive,
    Negative,
    Test,
}

#[derive(Clone, Debug)]
struct Node {
    rule: u32,
    pos: u16,
    kind: NodeKind,
    alpha: u32,
    /// The hashed equality join: (index into the alpha's indexes, variables giving the left key).
    join: Option<(usize, Vec<VarLoc>)>,
    /// For a negative node whose only test is `slot op ?var` with `<`, `<=`, `>` or `>=`:
    /// (index into the alpha's ordered indexes, the operator, the variable). Blockers are then
    /// counted by binary search instead of a scan of the alpha memory.
    ordered: Option<(usize, CmpOp, VarLoc)>,
    /// Variable-dependent tests on the candidate fact (the hashed one included; it is cheap).
    tests: Vec<BetaTest>,
    test_expr: Option<RExpr>,
    /// Left memory: partial matches from the previous node, hashed on the join key.
    left: LeftMemory,
    terminal: bool,
}

/// A join test compiled for speed: the common forms (a slot equal to, different from or
/// compared with a variable of an earlier condition) read both values in place; the rest go
/// through the general evaluator.
#[derive(Clone, Debug)]
enum BetaTest {
    /// `slot == var`.
    Eq { slot: u16, var: VarLoc },
    /// `slot != var` (`~?var`).
    Ne { slot: u16, var: VarLoc },
    /// `slot op var` with a comparison operator.
    Cmp { op: CmpOp, slot: u16, var: VarLoc },
    /// Any other test.
    General(SlotTest),
}

impl BetaTest {
    /// Compiles a test of the condition at `pos`.
    fn compile(t: &SlotTest, pos: u16) -> BetaTest {
        let earlier = |l: &VarLoc| l.cond < pos && l.slot != FACT_SLOT;
        match &t.pred {
            Pred::Eq(RExpr::Var(l)) if earlier(l) => BetaTest::Eq {
                slot: t.slot,
                var: *l,
            },
            Pred::Not(p) => match &**p {
                Pred::Eq(RExpr::Var(l)) if earlier(l) => BetaTest::Ne {
                    slot: t.slot,
                    var: *l,
                },
                _ => BetaTest::General(t.clone()),
            },
            Pred::Cmp(op, RExpr::Var(l)) if earlier(l) => BetaTest::Cmp {
                op: *op,
                slot: t.slot,
                var: *l,
            },
            _ => BetaTest::General(t.clone()),
        }
    }
}

/// The value of an absent variable or slot.
static NIL: Value = Value::Nil;

#[derive(Clone, Debug)]
struct Token {
    parent: u32,
    fact: u32,
    /// The node that produced this token (`NONE` for a rule's root token).
    node: u32,
    /// Condition index of that node (`u16::MAX` for a root token), kept here for fast lookups.
    pos: u16,
    generation: u32,
    alive: bool,
    first_child: u32,
    next_sib: u32,
    prev_sib: u32,
    next_in_fact: u32,
    prev_in_fact: u32,
    blockers: u32,
    /// The node whose left memory holds the token (`NONE` if none), its bucket there, and
    /// the neighbours in that bucket.
    mem_node: u32,
    mem_bucket: u32,
    next_in_mem: u32,
    prev_in_mem: u32,
    /// True while the token is an activation on the agenda.
    activation: bool,
    fired: bool,
}

struct Static {
    symbols: Symbols,
    templates: Vec<crate::resolve::Template>,
    functions: Vec<crate::resolve::Function>,
    rules: Vec<crate::resolve::Rule>,
    /// Per rule, how specific it is (see [`Specificity`]).
    specificity: Vec<Specificity>,
    attrs: HashMap<(Sym, Sym), Value>,
    subclass: HashSet<(Sym, Sym)>,
}

/// Alpha dispatch of one template: the hashed slot, alphas keyed by its constant, the rest.
type Dispatch = (Option<u16>, HashMap<Value, Vec<u32>>, Vec<u32>);

/// The order of the agenda's groups: tier, then salience, then specificity, highest first
/// (within a group, the newest activation first).
type AgendaKey = (Reverse<Tier>, Reverse<i64>, Reverse<Specificity>);

/// How specific a rule is, for the agenda: first how low its class tests' classes stand in
/// the class hierarchy (the sum over its `isa` conditions of each class's depth, the root
/// class being 1 deep: `?g isa probe` under `part` under `object` is 3), then how many
/// conditions it has. Greater is more specific. Computed once, when the engine is compiled
/// against its frames; a class the frames do not know counts 1 deep.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Specificity {
    /// Sum of the depths of the rule's class-test classes.
    pub class_depth: u32,
    /// Number of conditions.
    pub conditions: u32,
}

/// The inference engine: rules compiled to a match network, working memory and agenda.
pub struct Engine {
    st: Static,
    initial: Vec<(TemplateId, Vec<Value>)>,
    object_facts: Vec<Vec<Value>>,
    facts: Vec<FactRec>,
    /// Duplicate detection: hash of (template, slots) → the newest live fact with that hash;
    /// older ones follow through [`FactRec::dup_next`].
    dup: HashMap<u64, FactId, FxBuild>,
    /// Reused buffer for the alpha memories a fact enters or leaves.
    scratch_alphas: Vec<u32>,
    /// Reused buffer for the left-memory tokens a right activation visits.
    scratch_toks: Vec<u32>,
    /// Reused stack of [`Engine::remove_token`].
    scratch_stack: Vec<u32>,
    state_index: HashMap<(Value, Sym), FactId>,
    alphas: Vec<Alpha>,
    alpha_key: HashMap<(TemplateId, String), u32>,
    /// Per template: the dispatch slot, alphas keyed by that slot's constant, and the rest.
    dispatch: Vec<Dispatch>,
    nodes: Vec<Node>,
    rule_nodes: Vec<(u32, u32)>,
    rule_roots: Vec<u32>,
    tokens: Vec<Token>,
    /// The facts of every token's partial match, `stride` entries per token (conditions
    /// `0..=pos` are meaningful): finding the fact of a condition is one load, not a walk up
    /// the parent chain.
    tok_facts: Vec<u32>,
    /// The most conditions of any rule.
    stride: usize,
    free: Vec<u32>,
    /// The agenda: per tier and salience (highest first), a stack of activations, newest on
    /// top. Activations whose token died stay until popped (checked by generation).
    agenda: BTreeMap<AgendaKey, Vec<(u32, u32)>>,
    agenda_live: usize,
    /// Entries pushed onto the agenda since it was last compacted (dead ones stay in their
    /// stack until popped; see [`Engine::compact_agenda`]).
    agenda_pushed: usize,
    seq: u64,
    fired: u64,
}

struct MatchEnv<'a> {
    eng: &'a Engine,
    tok: u32,
    cand: Option<(u16, FactId)>,
}

impl Env for MatchEnv<'_> {
    fn var(&self, cond: u16, slot: u16) -> Value {
        let fact = match self.cand {
            Some((c, f)) if c == cond => f,
            _ => self.eng.token_fact(self.tok, cond),
        };
        if fact == NONE {
            return Value::Nil;
        }
        if slot == FACT_SLOT {
            return Value::Int(fact as i64);
        }
        self.eng.facts[fact as usize]
            .slots
            .get(slot as usize)
            .cloned()
            .unwrap_or(Value::Nil)
    }

    fn attr(&self, object: &Value, attr: Sym) -> Value {
        match object {
            Value::Sym(o) => self
                .eng
                .st
                .attrs
                .get(&(*o, attr))
                .cloned()
                .unwrap_or(Value::Nil),
            _ => Value::Nil,
        }
    }

    fn function(&self, id: u32) -> Option<(&RExpr, u16)> {
        self.eng
            .st
            .functions
            .get(id as usize)
            .map(|f| (&f.body, f.locals))
    }
}

fn attr_to_value(v: &AttrValue, symbols: &mut Symbols) -> Value {
    match v {
        AttrValue::Int(i) => Value::Int(*i),
        AttrValue::Float(x) => Value::Float(*x),
        AttrValue::Symbol(s) => Value::Sym(symbols.intern(s)),
    }
}

impl Engine {
    /// Compiles a rule base against a frame model and resets working memory (see [`Engine::reset`]).
    pub fn new(rules: &RuleBase, frames: &Frames) -> Engine {
        let mut symbols = rules.symbols.clone();
        let mut attrs = HashMap::new();
        let mut subclass = HashSet::new();
        for c in frames.classes() {
            let cs = symbols.intern(&c.name);
            for a in frames.ancestors(&c.name) {
                let a = symbols.intern(a);
                subclass.insert((cs, a));
            }
        }
        let mut object_facts = Vec::new();
        for inst in frames.instances() {
            let name = symbols.intern(&inst.name);
            for (k, v) in frames.attributes(&inst.name) {
                let k = symbols.intern(&k);
                let v = attr_to_value(&v, &mut symbols);
                attrs.insert((name, k), v);
            }
            let class = Value::Sym(symbols.intern(&inst.class));
            let part_of = inst
                .part_of
                .as_ref()
                .map_or(Value::Nil, |p| Value::Sym(symbols.intern(p)));
            object_facts.push(vec![Value::Sym(name), class, part_of]);
        }
        let mut eng = Engine {
            st: Static {
                symbols,
                templates: rules.templates.clone(),
                functions: rules.functions.clone(),
                rules: rules.rules.clone(),
                specificity: rules
                    .rules
                    .iter()
                    .map(|r| Specificity {
                        class_depth: r
                            .classes
                            .iter()
                            .map(|c| frames.ancestors(c).count().max(1) as u32)
                            .sum(),
                        conditions: r.cond_text.len() as u32,
                    })
                    .collect(),
                attrs,
                subclass,
            },
            initial: rules.facts.clone(),
            object_facts,
            facts: Vec::new(),
            dup: HashMap::default(),
            scratch_alphas: Vec::new(),
            scratch_toks: Vec::new(),
            scratch_stack: Vec::new(),
            state_index: HashMap::new(),
            alphas: Vec::new(),
            alpha_key: HashMap::new(),
            dispatch: Vec::new(),
            nodes: Vec::new(),
            rule_nodes: Vec::new(),
            rule_roots: Vec::new(),
            tokens: Vec::new(),
            tok_facts: Vec::new(),
            stride: 1,
            free: Vec::new(),
            agenda: BTreeMap::new(),
            agenda_live: 0,
            agenda_pushed: 0,
            seq: 0,
            fired: 0,
        };
        eng.compile();
        eng.reset();
        eng
    }

    /// Compiles a rule base with the frames declared in its own files.
    pub fn from_rule_base(rules: &RuleBase) -> Engine {
        Engine::new(rules, &rules.frames)
    }

    fn compile(&mut self) {
        let rules = std::mem::take(&mut self.st.rules);
        self.stride = rules
            .iter()
            .map(|r| r.conds.len())
            .max()
            .unwrap_or(0)
            .max(1);
        for (ri, rule) in rules.iter().enumerate() {
            let first = self.nodes.len() as u32;
            for (pos, cond) in rule.conds.iter().enumerate() {
                let terminal = pos + 1 == rule.conds.len();
                let node = match cond {
                    RCond::Pattern {
                        template,
                        negated,
                        alpha,
                        beta,
                    } => {
                        let a = self.alpha_for(*template, alpha, &rule.cond_text[pos]);
                        // The hashed join: every equality test against an earlier condition.
                        let mut slots = Vec::new();
                        let mut locs = Vec::new();
                        for t in beta {
                            if let Pred::Eq(RExpr::Var(loc)) = &t.pred
                                && (loc.cond as usize) < pos
                                && loc.slot != FACT_SLOT
                            {
                                slots.push(t.slot);
                                locs.push(*loc);
                            }
                        }
                        let join = if slots.is_empty() {
                            None
                        } else {
                            Some((self.alpha_index(a, slots), locs))
                        };
                        let tests: Vec<BetaTest> = beta
                            .iter()
                            .map(|t| BetaTest::compile(t, pos as u16))
                            .collect();
                        let ordered = match tests.as_slice() {
                            [BetaTest::Cmp { op, slot, var }]
                                if *negated
                                    && join.is_none()
                                    && matches!(
                                        op,
                                        CmpOp::Lt | CmpOp::Le | CmpOp::Gt | CmpOp::Ge
                                    ) =>
                            {
                                Some((self.alpha_ordered(a, *slot), *op, *var))
                            }
                            _ => None,
                        };
                        Node {
                            rule: ri as u32,
                            pos: pos as u16,
                            kind: if *negated {
                                NodeKind::Negative
                            } else {
                                NodeKind::Positive
                            },
                            alpha: a,
                            join,
                            ordered,
                            tests,
                            test_expr: None,
                            left: LeftMemory::default(),
                            terminal,
                        }
                    }
                    RCond::Test(e) => Node {
                        rule: ri as u32,
                        pos: pos as u16,
                        kind: NodeKind::Test,
                        alpha: NONE,
                        join: None,
                        ordered: None,
                        tests: Vec::new(),
                        test_expr: Some(e.clone()),
                        left: LeftMemory::default(),
                        terminal,
                    },
                };
                let id = self.nodes.len() as u32;
                if node.alpha != NONE {
                    self.alphas[node.alpha as usize].subscribers.push(id);
                }
                self.nodes.push(node);
            }
            self.rule_nodes.push((first, self.nodes.len() as u32));
        }
        // Deepest node of a rule first, so that a fact joining with itself at two conditions
        // of one rule produces each combination exactly once; rules in definition order.
        for a in &mut self.alphas {
            let nodes = &self.nodes;
            a.subscribers.sort_by_key(|n| {
                (
                    Reverse(nodes[*n as usize].rule),
                    Reverse(nodes[*n as usize].pos),
                )
            });
            a.neg_subscribers = a
                .subscribers
                .iter()
                .copied()
                .filter(|n| nodes[*n as usize].kind == NodeKind::Negative)
                .collect();
        }
        // Alpha dispatch: per template, hash on the slot most alphas test for equality.
        self.dispatch = vec![(None, HashMap::new(), Vec::new()); self.st.templates.len()];
        for t in 0..self.st.templates.len() {
            let mut counts: BTreeMap<u16, usize> = BTreeMap::new();
            for a in self.alphas.iter().filter(|a| a.template as usize == t) {
                for test in &a.tests {
                    if let Pred::Eq(RExpr::Lit(_)) = test.pred {
                        *counts.entry(test.slot).or_default() += 1;
                    }
                }
            }
            let slot = counts
                .iter()
                .max_by_key(|(s, c)| (**c, Reverse(**s)))
                .map(|(s, _)| *s);
            let mut keyed: HashMap<Value, Vec<u32>> = HashMap::new();
            let mut rest = Vec::new();
            for (ai, a) in self
                .alphas
                .iter()
                .enumerate()
                .filter(|(_, a)| a.template as usize == t)
            {
                let key = a.tests.iter().find_map(|test| match &test.pred {
                    Pred::Eq(RExpr::Lit(v)) if Some(test.slot) == slot => Some(v.clone()),
                    _ => None,
                });
                match key {
                    Some(k) => keyed.entry(k).or_default().push(ai as u32),
                    None => rest.push(ai as u32),
                }
            }
            self.dispatch[t] = (slot, keyed, rest);
        }
        self.st.rules = rules;
    }

    fn alpha_for(&mut self, template: TemplateId, tests: &[SlotTest], text: &str) -> u32 {
        let key = (template, format!("{tests:?}"));
        if let Some(a) = self.alpha_key.get(&key) {
            return *a;
        }
        let id = self.alphas.len() as u32;
        let tname = self
            .st
            .symbols
            .name(self.st.templates[template as usize].name)
            .to_string();
        self.alphas.push(Alpha {
            template,
            tests: tests.to_vec(),
            all: Vec::new(),
            dead: 0,
            indexes: Vec::new(),
            ordered: Vec::new(),
            subscribers: Vec::new(),
            neg_subscribers: Vec::new(),
            text: format!(
                "{tname} [{} constant test(s)] first used by: {text}",
                tests.len()
            ),
        });
        self.alpha_key.insert(key, id);
        id
    }

    fn alpha_index(&mut self, alpha: u32, slots: Vec<u16>) -> usize {
        let a = &mut self.alphas[alpha as usize];
        if let Some(i) = a.indexes.iter().position(|(s, _)| *s == slots) {
            return i;
        }
        a.indexes.push((slots, Buckets::default()));
        a.indexes.len() - 1
    }

    fn alpha_ordered(&mut self, alpha: u32, slot: u16) -> usize {
        let a = &mut self.alphas[alpha as usize];
        if let Some(i) = a.ordered.iter().position(|(s, _)| *s == slot) {
            return i;
        }
        a.ordered.push((slot, Vec::new()));
        a.ordered.len() - 1
    }

    /// Clears working memory and the agenda, then asserts one `object` fact per frame instance
    /// and the `facts` blocks of the rule files, in that order.
    pub fn reset(&mut self) {
        self.facts.clear();
        self.dup.clear();
        self.state_index.clear();
        for a in &mut self.alphas {
            a.all.clear();
            a.dead = 0;
            for (_, b) in &mut a.indexes {
                *b = Buckets::default();
            }
            for (_, o) in &mut a.ordered {
                o.clear();
            }
        }
        for n in &mut self.nodes {
            n.left = LeftMemory::default();
        }
        self.tokens.clear();
        self.tok_facts.clear();
        self.free.clear();
        self.agenda.clear();
        self.agenda_live = 0;
        self.agenda_pushed = 0;
        self.seq = 0;
        self.fired = 0;
        self.rule_roots.clear();
        for ri in 0..self.st.rules.len() {
            let root = self.new_token(NONE, NONE, NONE);
            self.rule_roots.push(root);
            let (first, last) = self.rule_nodes[ri];
            if first == last {
                self.add_activation(ri as u32, root);
            } else {
                let key = self.insert_left(first, root);
                self.left_activate(first, root, key);
            }
        }
        for slots in std::mem::take(&mut self.object_facts).iter() {
            self.assert_values(OBJECT, slots.clone());
            self.object_facts.push(slots.clone());
        }
        for (t, slots) in self.initial.clone() {
            self.assert_values(t, slots);
        }
    }

    // -----------------------------------------------------------------------------------------
    // Tokens
    // -----------------------------------------------------------------------------------------

    fn new_token(&mut self, parent: u32, fact: u32, node: u32) -> u32 {
        let pos = if node == NONE {
            u16::MAX
        } else {
            self.nodes[node as usize].pos
        };
        let tok = Token {
            parent,
            fact,
            node,
            pos,
            generation: 0,
            alive: true,
            first_child: NONE,
            next_sib: NONE,
            prev_sib: NONE,
            next_in_fact: NONE,
            prev_in_fact: NONE,
            blockers: 0,
            mem_node: NONE,
            mem_bucket: NONE,
            next_in_mem: NONE,
            prev_in_mem: NONE,
            activation: false,
            fired: false,
        };
        let id = if let Some(id) = self.free.pop() {
            let generation = self.tokens[id as usize].generation;
            self.tokens[id as usize] = Token { generation, ..tok };
            id
        } else {
            self.tokens.push(tok);
            self.tok_facts
                .resize(self.tok_facts.len() + self.stride, NONE);
            (self.tokens.len() - 1) as u32
        };
        if pos != u16::MAX {
            let base = id as usize * self.stride;
            let p = pos as usize;
            if p > 0 {
                let pbase = parent as usize * self.stride;
                self.tok_facts.copy_within(pbase..pbase + p, base);
            }
            self.tok_facts[base + p] = fact;
        }
        if parent != NONE {
            let head = self.tokens[parent as usize].first_child;
            self.tokens[id as usize].next_sib = head;
            if head != NONE {
                self.tokens[head as usize].prev_sib = id;
            }
            self.tokens[parent as usize].first_child = id;
        }
        if fact != NONE {
            let head = self.facts[fact as usize].tokens;
            self.tokens[id as usize].next_in_fact = head;
            if head != NONE {
                self.tokens[head as usize].prev_in_fact = id;
            }
            self.facts[fact as usize].tokens = id;
        }
        id
    }

    /// The fact matched at condition `cond` by the partial match ending in `tok`.
    #[inline]
    fn token_fact(&self, tok: u32, cond: u16) -> u32 {
        if tok == NONE {
            return NONE;
        }
        let pos = self.tokens[tok as usize].pos;
        if pos == u16::MAX || cond > pos {
            return NONE;
        }
        self.tok_facts[tok as usize * self.stride + cond as usize]
    }

    /// Removes a token and everything derived from it.
    fn remove_token(&mut self, root: u32) {
        // Unlink the root from its parent's child list; descendants go with it.
        let (parent, prev, next) = {
            let t = &self.tokens[root as usize];
            (t.parent, t.prev_sib, t.next_sib)
        };
        if prev != NONE {
            self.tokens[prev as usize].next_sib = next;
        } else if parent != NONE {
            self.tokens[parent as usize].first_child = next;
        }
        if next != NONE {
            self.tokens[next as usize].prev_sib = prev;
        }
        let mut stack = std::mem::take(&mut self.scratch_stack);
        stack.push(root);
        while let Some(t) = stack.pop() {
            let mut c = self.tokens[t as usize].first_child;
            while c != NONE {
                stack.push(c);
                c = self.tokens[c as usize].next_sib;
            }
            self.unlink_left(t);
            let tok = &self.tokens[t as usize];
            let (fact, pf, nf, act) =
                (tok.fact, tok.prev_in_fact, tok.next_in_fact, tok.activation);
            if fact != NONE {
                if pf != NONE {
                    self.tokens[pf as usize].next_in_fact = nf;
                } else {
                    self.facts[fact as usize].tokens = nf;
                }
                if nf != NONE {
                    self.tokens[nf as usize].prev_in_fact = pf;
                }
            }
            if act {
                self.agenda_live -= 1;
            }
            let tok = &mut self.tokens[t as usize];
            tok.alive = false;
            tok.activation = false;
            tok.generation = tok.generation.wrapping_add(1);
            self.free.push(t);
        }
        self.scratch_stack = stack;
    }

    fn left_key(&self, node: u32, tok: u32) -> u64 {
        match &self.nodes[node as usize].join {
            Some((_, locs)) => {
                use std::hash::{Hash, Hasher};
                let mut h = FxHasher(0);
                for loc in locs {
                    let f = self.token_fact(tok, loc.cond);
                    if f == NONE {
                        Value::Nil.hash(&mut h);
                    } else {
                        self.facts[f as usize].slots[loc.slot as usize].hash(&mut h);
                    }
                }
                h.finish()
            }
            None => 0,
        }
    }

    fn right_key(&self, alpha: u32, idx: usize, fact: FactId) -> u64 {
        let slots = &self.facts[fact as usize].slots;
        key_of(
            self.alphas[alpha as usize].indexes[idx]
                .0
                .iter()
                .map(|s| &slots[*s as usize]),
        )
    }

    /// Stores a token in a node's left memory; returns its join key (for the left activation).
    fn insert_left(&mut self, node: u32, tok: u32) -> u64 {
        let key = self.left_key(node, tok);
        let left = &mut self.nodes[node as usize].left;
        let b = match left.index.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => *e.get(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let b = left.ends.len() as u32;
                left.ends.push((NONE, NONE));
                *e.insert(b)
            }
        };
        let last = left.ends[b as usize].1;
        if last == NONE {
            left.ends[b as usize].0 = tok;
        } else {
            self.tokens[last as usize].next_in_mem = tok;
        }
        left.ends[b as usize].1 = tok;
        left.len += 1;
        let t = &mut self.tokens[tok as usize];
        t.mem_node = node;
        t.mem_bucket = b;
        t.prev_in_mem = last;
        t.next_in_mem = NONE;
        key
    }

    /// Unlinks a token from the left memory that holds it, if any.
    fn unlink_left(&mut self, tok: u32) {
        let t = &self.tokens[tok as usize];
        let (node, b, prev, next) = (t.mem_node, t.mem_bucket, t.prev_in_mem, t.next_in_mem);
        if node == NONE {
            return;
        }
        let left = &mut self.nodes[node as usize].left;
        left.len -= 1;
        let ends = &mut left.ends[b as usize];
        if prev == NONE {
            ends.0 = next;
        } else {
            self.tokens[prev as usize].next_in_mem = next;
        }
        if next == NONE {
            ends.1 = prev;
        } else {
            self.tokens[next as usize].prev_in_mem = prev;
        }
        self.tokens[tok as usize].mem_node = NONE;
    }

    fn add_activation(&mut self, rule: u32, tok: u32) {
        self.seq += 1;
        let r = &self.st.rules[rule as usize];
        let key = (
            Reverse(r.tier),
            Reverse(r.salience),
            Reverse(self.st.specificity[rule as usize]),
        );
        let generation = self.tokens[tok as usize].generation;
        self.agenda.entry(key).or_default().push((tok, generation));
        self.agenda_live += 1;
        self.agenda_pushed += 1;
        self.tokens[tok as usize].activation = true;
        if self.agenda_pushed >= 2 * self.agenda_live + 1024 {
            self.compact_agenda();
        }
    }

    /// Passes a new token produced by `node` on: to the agenda or to the next node.
    fn emit(&mut self, node: u32, tok: u32) {
        let n = &self.nodes[node as usize];
        if n.terminal {
            let rule = n.rule;
            self.add_activation(rule, tok);
        } else {
            let key = self.insert_left(node + 1, tok);
            self.left_activate(node + 1, tok, key);
        }
    }

    /// The value of variable `var` in the partial match ending in `tok` (`nil` if absent).
    #[inline]
    fn var_value(&self, tok: u32, var: VarLoc) -> &Value {
        let f = self.token_fact(tok, var.cond);
        if f == NONE {
            return &NIL;
        }
        self.facts[f as usize]
            .slots
            .get(var.slot as usize)
            .unwrap_or(&NIL)
    }

    fn tests_pass(&self, node: u32, tok: u32, fact: FactId) -> bool {
        let n = &self.nodes[node as usize];
        let slots = &self.facts[fact as usize].slots;
        n.tests.iter().all(|t| match t {
            BetaTest::Eq { slot, var } => slots[*slot as usize] == *self.var_value(tok, *var),
            BetaTest::Ne { slot, var } => slots[*slot as usize] != *self.var_value(tok, *var),
            BetaTest::Cmp { op, slot, var } => {
                eval::compare(*op, &slots[*slot as usize], self.var_value(tok, *var))
            }
            BetaTest::General(t) => {
                let env = MatchEnv {
                    eng: self,
                    tok,
                    cand: Some((n.pos, fact)),
                };
                self.pred_holds(&t.pred, &slots[t.slot as usize], &env)
            }
        })
    }

    fn pred_holds(&self, p: &Pred, v: &Value, env: &dyn Env) -> bool {
        match p {
            Pred::Eq(e) => match e {
                RExpr::Lit(c) => c == v,
                RExpr::Var(l) => env.var(l.cond, l.slot) == *v,
                _ => eval::eval(e, env, &mut Vec::new(), 0).is_ok_and(|x| x == *v),
            },
            Pred::Cmp(op, RExpr::Var(l)) => eval::compare(*op, v, &env.var(l.cond, l.slot)),
            Pred::Cmp(op, RExpr::Lit(c)) => eval::compare(*op, v, c),
            Pred::Cmp(op, e) => {
                eval::eval(e, env, &mut Vec::new(), 0).is_ok_and(|x| eval::compare(*op, v, &x))
            }
            Pred::Not(p) => !self.pred_holds(p, v, env),
            Pred::Or(ps) => ps.iter().any(|p| self.pred_holds(p, v, env)),
            Pred::And(ps) => ps.iter().all(|p| self.pred_holds(p, v, env)),
            Pred::IsA(class) => {
                matches!(v, Value::Sym(c) if self.st.subclass.contains(&(*c, *class)))
            }
        }
    }

    /// Candidate facts for a token at a node: the hashed bucket or the whole alpha memory.
    fn candidates(&self, node: u32, key: u64) -> Option<(u32, Option<(usize, u32)>)> {
        let n = &self.nodes[node as usize];
        match &n.join {
            Some((idx, _)) => {
                let idx = *idx;
                let b = self.alphas[n.alpha as usize].indexes[idx].1.find(key)?;
                Some((n.alpha, Some((idx, b))))
            }
            None => Some((n.alpha, None)),
        }
    }

    fn candidate_at(&self, alpha: u32, bucket: Option<(usize, u32)>, k: usize) -> Option<FactId> {
        let a = &self.alphas[alpha as usize];
        match bucket {
            Some((idx, b)) => a.indexes[idx].1.lists[b as usize].get(k).copied(),
            None => a.all.get(k).copied(),
        }
    }

    fn left_activate(&mut self, node: u32, tok: u32, key: u64) {
        let kind = self.nodes[node as usize].kind;
        match kind {
            NodeKind::Test => {
                let pass = {
                    let env = MatchEnv {
                        eng: self,
                        tok,
                        cand: None,
                    };
                    let e = self.nodes[node as usize].test_expr.as_ref();
                    e.is_some_and(|e| {
                        eval::eval(e, &env, &mut Vec::new(), 0).is_ok_and(|v| eval::truthy(&v))
                    })
                };
                if pass {
                    let child = self.new_token(tok, NONE, node);
                    self.emit(node, child);
                }
            }
            NodeKind::Positive => {
                let Some((alpha, bucket)) = self.candidates(node, key) else {
                    return;
                };
                let mut k = 0;
                while let Some(f) = self.candidate_at(alpha, bucket, k) {
                    k += 1;
                    if !self.facts[f as usize].alive || !self.tests_pass(node, tok, f) {
                        continue;
                    }
                    let child = self.new_token(tok, f, node);
                    self.emit(node, child);
                    if !self.tokens[tok as usize].alive {
                        return;
                    }
                }
            }
            NodeKind::Negative => {
                let mut count = 0;
                if let Some((idx, op, var)) = self.nodes[node as usize].ordered {
                    let alpha = self.nodes[node as usize].alpha;
                    count = self.count_ordered(alpha, idx, op, self.var_value(tok, var));
                } else if let Some((alpha, bucket)) = self.candidates(node, key) {
                    let mut k = 0;
                    while let Some(f) = self.candidate_at(alpha, bucket, k) {
                        k += 1;
                        if self.facts[f as usize].alive && self.tests_pass(node, tok, f) {
                            count += 1;
                        }
                    }
                }
                self.tokens[tok as usize].blockers = count;
                if count == 0 {
                    let child = self.new_token(tok, NONE, node);
                    self.emit(node, child);
                }
            }
        }
    }

    /// Number of live facts of an alpha memory whose ordered slot `v` satisfies `v op x`
    /// (as [`eval::compare`] decides it: numbers only).
    fn count_ordered(&self, alpha: u32, idx: usize, op: CmpOp, x: &Value) -> u32 {
        let Some(x) = ordered_key(x) else {
            return 0;
        };
        let o = &self.alphas[alpha as usize].ordered[idx].1;
        let n = match op {
            CmpOp::Gt => o.len() - o.partition_point(|e| e.0 <= x),
            CmpOp::Ge => o.len() - o.partition_point(|e| e.0 < x),
            CmpOp::Lt => o.partition_point(|e| e.0 < x),
            CmpOp::Le => o.partition_point(|e| e.0 <= x),
            CmpOp::Eq | CmpOp::Ne => 0,
        };
        n as u32
    }

    /// The tokens of a node's left memory bucket matching the key of `fact`, in insertion
    /// order, into `out` (cleared first).
    fn left_tokens_for(&self, node: u32, fact: FactId, out: &mut Vec<u32>) {
        out.clear();
        let n = &self.nodes[node as usize];
        let key = match &n.join {
            Some((idx, _)) => self.right_key(n.alpha, *idx, fact),
            None => 0,
        };
        let Some(b) = n.left.find(key) else {
            return;
        };
        let mut t = n.left.ends[b as usize].0;
        while t != NONE {
            out.push(t);
            t = self.tokens[t as usize].next_in_mem;
        }
    }

    fn right_assert(&mut self, node: u32, fact: FactId) {
        if self.nodes[node as usize].left.len == 0 {
            return;
        }
        let kind = self.nodes[node as usize].kind;
        let mut toks = std::mem::take(&mut self.scratch_toks);
        self.left_tokens_for(node, fact, &mut toks);
        for &tok in &toks {
            if !self.tokens[tok as usize].alive || !self.tests_pass(node, tok, fact) {
                continue;
            }
            match kind {
                NodeKind::Positive => {
                    let child = self.new_token(tok, fact, node);
                    self.emit(node, child);
                }
                NodeKind::Negative => {
                    self.tokens[tok as usize].blockers += 1;
                    if self.tokens[tok as usize].blockers == 1 {
                        // Remove the pass-through child (and all derived from it).
                        let mut c = self.tokens[tok as usize].first_child;
                        while c != NONE {
                            let next = self.tokens[c as usize].next_sib;
                            if self.tokens[c as usize].node == node {
                                self.remove_token(c);
                            }
                            c = next;
                        }
                    }
                }
                NodeKind::Test => {}
            }
        }
        self.scratch_toks = toks;
    }

    fn right_retract_negative(&mut self, node: u32, fact: FactId) {
        if self.nodes[node as usize].left.len == 0 {
            return;
        }
        let mut toks = std::mem::take(&mut self.scratch_toks);
        self.left_tokens_for(node, fact, &mut toks);
        for &tok in &toks {
            if !self.tokens[tok as usize].alive || !self.tests_pass(node, tok, fact) {
                continue;
            }
            let t = &mut self.tokens[tok as usize];
            t.blockers = t.blockers.saturating_sub(1);
            if t.blockers == 0 {
                let child = self.new_token(tok, NONE, node);
                self.emit(node, child);
            }
        }
        self.scratch_toks = toks;
    }

    fn alpha_matches(&self, alpha: &Alpha, slots: &[Value]) -> bool {
        let env = MatchEnv {
            eng: self,
            tok: NONE,
            cand: None,
        };
        alpha
            .tests
            .iter()
            .all(|t| self.pred_holds(&t.pred, &slots[t.slot as usize], &env))
    }

    /// The alpha memories a fact passes, ascending, into `out` (cleared first).
    fn matching_alphas(&self, template: TemplateId, slots: &[Value], out: &mut Vec<u32>) {
        out.clear();
        let Some((slot, keyed, rest)) = self.dispatch.get(template as usize) else {
            return;
        };
        if let Some(s) = slot
            && let Some(list) = keyed.get(&slots[*s as usize])
        {
            out.extend(
                list.iter()
                    .copied()
                    .filter(|a| self.alpha_matches(&self.alphas[*a as usize], slots)),
            );
        }
        out.extend(
            rest.iter()
                .copied()
                .filter(|a| self.alpha_matches(&self.alphas[*a as usize], slots)),
        );
        out.sort_unstable();
    }

    // -----------------------------------------------------------------------------------------
    // Working memory
    // -----------------------------------------------------------------------------------------

    /// The live fact with this template and these slots, if any (`hash` from [`fact_hash`]).
    fn find_dup(&self, hash: u64, template: TemplateId, slots: &[Value]) -> Option<FactId> {
        let mut f = self.dup.get(&hash).copied().unwrap_or(NONE);
        while f != NONE {
            let r = &self.facts[f as usize];
            if r.template == template && *r.slots == *slots {
                return Some(f);
            }
            f = r.dup_next;
        }
        None
    }

    fn assert_values(&mut self, template: TemplateId, slots: Vec<Value>) -> Option<FactId> {
        let slots: Box<[Value]> = slots.into_boxed_slice();
        let hash = fact_hash(template, &slots);
        if self.find_dup(hash, template, &slots).is_some() {
            // As in CLIPS, asserting a duplicate fact does nothing.
            return None;
        }
        let id = self.facts.len() as FactId;
        let dup_next = self.dup.insert(hash, id).unwrap_or(NONE);
        if template == STATE
            && let Value::Sym(attr) = slots[1]
        {
            self.state_index.insert((slots[0].clone(), attr), id);
        }
        let mut alphas = std::mem::take(&mut self.scratch_alphas);
        self.matching_alphas(template, &slots, &mut alphas);
        self.facts.push(FactRec {
            template,
            slots,
            alive: true,
            tokens: NONE,
            dup_next,
        });
        let slots = &self.facts[id as usize].slots;
        for &a in &alphas {
            let alpha = &mut self.alphas[a as usize];
            alpha.all.push(id);
            for (ss, b) in &mut alpha.indexes {
                let bucket = b.bucket(key_of(ss.iter().map(|s| &slots[*s as usize])));
                b.lists[bucket as usize].push(id);
            }
            for (s, o) in &mut alpha.ordered {
                if let Some(x) = ordered_key(&slots[*s as usize]) {
                    let p = o.partition_point(|e| ordered_before(*e, (x, id)));
                    o.insert(p, (x, id));
                }
            }
        }
        for &a in &alphas {
            // Subscribers never change after compilation: index instead of cloning the list.
            for i in 0..self.alphas[a as usize].subscribers.len() {
                let node = self.alphas[a as usize].subscribers[i];
                self.right_assert(node, id);
            }
        }
        self.scratch_alphas = alphas;
        Some(id)
    }

    fn retract_id(&mut self, id: FactId) -> Result<(), EngineError> {
        let Some(f) = self.facts.get(id as usize) else {
            return Err(EngineError::NoSuchFact(id));
        };
        if !f.alive {
            return Err(EngineError::NoSuchFact(id));
        }
        let template = f.template;
        // Take the slots out while the indexes are updated (no clone); they go back before
        // any join test can read them.
        let slots = std::mem::take(&mut self.facts[id as usize].slots);
        let hash = fact_hash(template, &slots);
        // Unlink the fact from its duplicate-detection chain.
        let next = self.facts[id as usize].dup_next;
        match self.dup.get(&hash).copied() {
            Some(head) if head == id => {
                if next == NONE {
                    self.dup.remove(&hash);
                } else {
                    self.dup.insert(hash, next);
                }
            }
            Some(mut f) => {
                while f != NONE {
                    let n = self.facts[f as usize].dup_next;
                    if n == id {
                        self.facts[f as usize].dup_next = next;
                        break;
                    }
                    f = n;
                }
            }
            None => {}
        }
        if template == STATE
            && let Value::Sym(attr) = slots[1]
            && self.state_index.get(&(slots[0].clone(), attr)) == Some(&id)
        {
            self.state_index.remove(&(slots[0].clone(), attr));
        }
        self.facts[id as usize].alive = false;
        let mut alphas = std::mem::take(&mut self.scratch_alphas);
        self.matching_alphas(template, &slots, &mut alphas);
        for &a in &alphas {
            let alpha = &mut self.alphas[a as usize];
            alpha.dead += 1;
            for (ss, b) in &mut alpha.indexes {
                if let Some(bucket) = b.find(key_of(ss.iter().map(|s| &slots[*s as usize]))) {
                    let list = &mut b.lists[bucket as usize];
                    if let Some(p) = list.iter().position(|x| *x == id) {
                        list.remove(p);
                    }
                }
            }
            for (s, o) in &mut alpha.ordered {
                if let Some(x) = ordered_key(&slots[*s as usize]) {
                    let p = o.partition_point(|e| ordered_before(*e, (x, id)));
                    if o.get(p).is_some_and(|e| e.1 == id) {
                        o.remove(p);
                    }
                }
            }
            if alpha.dead * 2 > alpha.all.len() {
                let facts = &self.facts;
                alpha.all.retain(|f| facts[*f as usize].alive);
                alpha.dead = 0;
            }
        }
        self.facts[id as usize].slots = slots;
        // Remove every partial match that used the fact.
        while self.facts[id as usize].tokens != NONE {
            let t = self.facts[id as usize].tokens;
            self.remove_token(t);
        }
        // Unblock partial matches of negative nodes.
        for &a in &alphas {
            for i in 0..self.alphas[a as usize].neg_subscribers.len() {
                let node = self.alphas[a as usize].neg_subscribers[i];
                self.right_retract_negative(node, id);
            }
        }
        self.scratch_alphas = alphas;
        Ok(())
    }

    // -----------------------------------------------------------------------------------------
    // Public working-memory API
    // -----------------------------------------------------------------------------------------

    /// Interns a symbol and returns it as a value.
    pub fn sym(&mut self, name: &str) -> Value {
        Value::Sym(self.st.symbols.intern(name))
    }

    /// The symbol table (to render values).
    pub fn symbols(&self) -> &Symbols {
        &self.st.symbols
    }

    /// Asserts a fact of a template with named slots; unnamed slots are `nil`. Returns `None`
    /// if an identical fact is already in working memory.
    pub fn assert_fact(
        &mut self,
        template: &str,
        slots: &[(&str, Value)],
    ) -> Result<Option<FactId>, EngineError> {
        let tsym = self
            .st
            .symbols
            .get(template)
            .ok_or_else(|| EngineError::UnknownTemplate(template.to_string()))?;
        let tid = self
            .st
            .templates
            .iter()
            .position(|t| t.name == tsym)
            .ok_or_else(|| EngineError::UnknownTemplate(template.to_string()))?;
        let t = &self.st.templates[tid];
        let mut values = vec![Value::Nil; t.slots.len()];
        for (name, v) in slots {
            let pos = self
                .st
                .symbols
                .get(name)
                .and_then(|s| t.slots.iter().position(|x| *x == s))
                .ok_or_else(|| EngineError::UnknownSlot {
                    template: template.to_string(),
                    slot: name.to_string(),
                })?;
            values[pos] = v.clone();
        }
        Ok(self.assert_values(tid as TemplateId, values))
    }

    /// Retracts a fact.
    pub fn retract(&mut self, fact: FactId) -> Result<(), EngineError> {
        self.retract_id(fact)
    }

    /// Sets the symbolic state `object.attribute = value`, replacing the previous value.
    pub fn set_state(&mut self, object: &str, attribute: &str, value: Value) {
        let o = self.sym(object);
        let a = self.st.symbols.intern(attribute);
        self.set_state_sym(o, a, value);
    }

    fn set_state_sym(&mut self, object: Value, attribute: Sym, value: Value) {
        if let Some(old) = self.state_index.get(&(object.clone(), attribute)).copied() {
            if self.facts[old as usize].slots[2] == value {
                return;
            }
            let _ = self.retract_id(old);
        }
        self.assert_values(STATE, vec![object, Value::Sym(attribute), value]);
    }

    /// The current value of `object.attribute`.
    pub fn state(&self, object: &str, attribute: &str) -> Option<&Value> {
        let o = Value::Sym(self.st.symbols.get(object)?);
        let a = self.st.symbols.get(attribute)?;
        let id = self.state_index.get(&(o, a))?;
        Some(&self.facts[*id as usize].slots[2])
    }

    /// Replaces the current operation (operator, gripped object, target object).
    pub fn set_operation(&mut self, operator: &str, gripped: &str, target: &str) {
        self.retract_all(OPERATION);
        let v = vec![self.sym(operator), self.sym(gripped), self.sym(target)];
        self.assert_values(OPERATION, v);
    }

    /// Replaces the sensor batch with new readings.
    pub fn set_sensors(&mut self, readings: &[(&str, Value)]) {
        self.retract_all(SENSOR);
        for (name, v) in readings {
            let n = self.sym(name);
            self.assert_values(SENSOR, vec![n, v.clone()]);
        }
    }

    fn retract_all(&mut self, template: TemplateId) {
        let ids: Vec<FactId> = self
            .facts
            .iter()
            .enumerate()
            .filter(|(_, f)| f.alive && f.template == template)
            .map(|(i, _)| i as FactId)
            .collect();
        for id in ids {
            let _ = self.retract_id(id);
        }
    }

    /// Live facts in assertion order.
    pub fn facts(&self) -> impl Iterator<Item = FactId> + '_ {
        self.facts
            .iter()
            .enumerate()
            .filter(|(_, f)| f.alive)
            .map(|(i, _)| i as FactId)
    }

    /// Renders a fact as `template(slot: value, …)`.
    pub fn fact_text(&self, fact: FactId) -> String {
        let Some(f) = self.facts.get(fact as usize) else {
            return format!("f-{fact}?");
        };
        let t = &self.st.templates[f.template as usize];
        let mut s = format!("{}(", self.st.symbols.name(t.name));
        let mut first = true;
        for (slot, v) in t.slots.iter().zip(f.slots.iter()) {
            if v.is_nil() {
                continue;
            }
            if !first {
                s.push_str(", ");
            }
            first = false;
            let _ = write!(
                s,
                "{}: {}",
                self.st.symbols.name(*slot),
                v.display(&self.st.symbols)
            );
        }
        s.push(')');
        s
    }

    // -----------------------------------------------------------------------------------------
    // Agenda and firing
    // -----------------------------------------------------------------------------------------

    /// Number of activations on the agenda.
    pub fn agenda_len(&self) -> usize {
        self.agenda_live
    }

    /// Drops the dead entries of the agenda (activations whose token died or fired). The
    /// phases of the cycle fire past dead entries without popping them, so without this the
    /// stacks grow with every retraction and every reader of the whole agenda (the agenda
    /// view) pays for them. Keeps the order of the live ones; amortised O(1) per activation.
    fn compact_agenda(&mut self) {
        let tokens = &self.tokens;
        for stack in self.agenda.values_mut() {
            stack.retain(|e| {
                let t = &tokens[e.0 as usize];
                t.generation == e.1 && t.alive && t.activation
            });
        }
        self.agenda.retain(|_, stack| !stack.is_empty());
        self.agenda_pushed = self.agenda_live;
    }

    fn is_activation(&self, entry: &(u32, u32)) -> bool {
        let t = &self.tokens[entry.0 as usize];
        t.generation == entry.1 && t.alive && t.activation
    }

    /// How specific a rule is (by index in the rule base, as in [`Firing::rule`]), as the
    /// agenda ranks it.
    pub fn rule_specificity(&self, rule: usize) -> Option<Specificity> {
        self.st.specificity.get(rule).copied()
    }

    /// The agenda in firing order: rule names with salience.
    pub fn agenda(&self) -> Vec<(String, i64)> {
        let mut out = Vec::new();
        for (s, stack) in &self.agenda {
            for e in stack.iter().rev().filter(|e| self.is_activation(e)) {
                out.push((
                    self.st.rules[self.token_rule(e.0) as usize].name.clone(),
                    s.1.0,
                ));
            }
        }
        out
    }

    fn token_rule(&self, tok: u32) -> u32 {
        let node = self.tokens[tok as usize].node;
        if node == NONE {
            self.rule_roots
                .iter()
                .position(|r| *r == tok)
                .map_or(0, |p| p as u32)
        } else {
            self.nodes[node as usize].rule
        }
    }

    /// Number of rules fired since the last reset.
    pub fn fired(&self) -> u64 {
        self.fired
    }

    /// Selects the top activation (tier, salience, specificity, then most recent first), fires
    /// it and returns the
    /// firing with its effects. The effects are *not* performed: see [`Engine::apply`].
    /// Returns `None` when the agenda is empty.
    pub fn fire_next(&mut self) -> Result<Option<Firing>, EngineError> {
        let mut found = None;
        while let Some(mut group) = self.agenda.first_entry() {
            let stack = group.get_mut();
            while let Some(e) = stack.pop() {
                let t = &self.tokens[e.0 as usize];
                if t.generation == e.1 && t.alive && t.activation {
                    found = Some(e.0);
                    break;
                }
            }
            if found.is_some() {
                break;
            }
            group.remove();
        }
        let Some(tok) = found else { return Ok(None) };
        self.fire_entry(tok)
    }

    /// Like [`Engine::fire_next`], but only activations of rules of the given kinds compete: the
    /// S&P cycle runs its phases (select, parameters, classify/update) this way, leaving the
    /// other kinds' activations on the agenda in their order.
    pub fn fire_next_of(&mut self, kinds: &[RuleKind]) -> Result<Option<Firing>, EngineError> {
        self.fire_next_of_except(kinds, &|_| false)
    }

    /// Like [`Engine::fire_next_of`], passing over the activations of the rules `held_back`
    /// names (by index in the rule base, as in [`Firing::rule`]): they stay on the agenda.
    pub fn fire_next_of_except(
        &mut self,
        kinds: &[RuleKind],
        held_back: &dyn Fn(usize) -> bool,
    ) -> Result<Option<Firing>, EngineError> {
        let mut found = None;
        'groups: for (s, stack) in &self.agenda {
            for (i, e) in stack.iter().enumerate().rev() {
                let rule = self.token_rule(e.0) as usize;
                if self.is_activation(e)
                    && kinds.contains(&self.st.rules[rule].kind)
                    && !held_back(rule)
                {
                    found = Some((*s, i, e.0));
                    break 'groups;
                }
            }
        }
        let Some((s, i, tok)) = found else {
            return Ok(None);
        };
        if let Some(stack) = self.agenda.get_mut(&s) {
            stack.remove(i);
        }
        self.fire_entry(tok)
    }

    /// The tier of a rule (by index in the rule base, as in [`Firing::rule`]).
    pub fn rule_tier(&self, rule: usize) -> Option<Tier> {
        self.st.rules.get(rule).map(|r| r.tier)
    }

    /// How many rules the rule base has (their indices are `0..rule_count()`).
    pub fn rule_count(&self) -> usize {
        self.st.rules.len()
    }

    /// Names of the rules of one kind, in definition order.
    pub fn rule_names_of(&self, kind: RuleKind) -> Vec<String> {
        self.st
            .rules
            .iter()
            .filter(|r| r.kind == kind)
            .map(|r| r.name.clone())
            .collect()
    }

    fn fire_entry(&mut self, tok: u32) -> Result<Option<Firing>, EngineError> {
        self.agenda_live -= 1;
        let t = &mut self.tokens[tok as usize];
        t.activation = false;
        t.fired = true;
        self.fired += 1;
        let rule = self.token_rule(tok) as usize;
        let ncond = self.st.rules[rule].conds.len();
        let facts: Vec<Option<FactId>> = (0..ncond as u16)
            .map(|c| {
                let f = self.token_fact(tok, c);
                (f != NONE).then_some(f)
            })
            .collect();
        let mut effects = Vec::with_capacity(self.st.rules[rule].actions.len());
        let env = MatchEnv {
            eng: self,
            tok,
            cand: None,
        };
        let ev = |e: &RExpr| {
            eval::eval(e, &env, &mut Vec::new(), 0).map_err(|EvalError(m)| EngineError::Eval {
                rule: self.st.rules[rule].name.clone(),
                message: m,
            })
        };
        for a in &self.st.rules[rule].actions {
            effects.push(match a {
                RAction::Action(s) => Effect::Action { action: *s },
                RAction::Param(n, e) => Effect::Param {
                    name: *n,
                    value: ev(e)?,
                },
                RAction::Set(o, a, e) => Effect::Set {
                    object: ev(o)?,
                    attribute: *a,
                    value: ev(e)?,
                },
                RAction::Assert(t, slots) => {
                    let mut values = vec![Value::Nil; self.st.templates[*t as usize].slots.len()];
                    for (s, e) in slots {
                        values[*s as usize] = ev(e)?;
                    }
                    Effect::Assert {
                        template: *t,
                        slots: values,
                    }
                }
                RAction::Retract(c) => Effect::Retract {
                    fact: facts[*c as usize].unwrap_or(NONE),
                },
                RAction::Modify(c, slots) => {
                    let mut out = Vec::with_capacity(slots.len());
                    for (s, e) in slots {
                        out.push((*s, ev(e)?));
                    }
                    Effect::Modify {
                        fact: facts[*c as usize].unwrap_or(NONE),
                        slots: out,
                    }
                }
                RAction::Halt => Effect::Halt,
            });
        }
        Ok(Some(Firing {
            rule,
            facts,
            effects,
        }))
    }

    /// Performs a working-memory effect: `Assert`, `Retract`, `Modify` and `Set` (which replaces
    /// the `state` fact of the object and attribute). `Action`, `Param` and `Halt` are for the
    /// caller and do nothing here. Returns the asserted fact, if any.
    pub fn apply(&mut self, effect: &Effect) -> Result<Option<FactId>, EngineError> {
        match effect {
            Effect::Assert { template, slots } => Ok(self.assert_values(*template, slots.clone())),
            Effect::Retract { fact } => self.retract_id(*fact).map(|_| None),
            Effect::Modify { fact, slots } => {
                let Some(f) = self.facts.get(*fact as usize).filter(|f| f.alive) else {
                    return Err(EngineError::NoSuchFact(*fact));
                };
                let template = f.template;
                let mut values = f.slots.to_vec();
                for (s, v) in slots {
                    values[*s as usize] = v.clone();
                }
                self.retract_id(*fact)?;
                Ok(self.assert_values(template, values))
            }
            Effect::Set {
                object,
                attribute,
                value,
            } => {
                self.set_state_sym(object.clone(), *attribute, value.clone());
                Ok(None)
            }
            Effect::Action { .. } | Effect::Param { .. } | Effect::Halt => Ok(None),
        }
    }

    // -----------------------------------------------------------------------------------------
    // Explanations
    // -----------------------------------------------------------------------------------------

    /// Name of a rule by index.
    pub fn rule_name(&self, rule: usize) -> &str {
        self.st.rules.get(rule).map_or("?", |r| r.name.as_str())
    }

    fn rule_index(&self, name: &str) -> Result<usize, EngineError> {
        self.st
            .rules
            .iter()
            .position(|r| r.name == name)
            .ok_or_else(|| EngineError::UnknownRule(name.to_string()))
    }

    /// Renders an effect as text.
    pub fn effect_text(&self, e: &Effect) -> String {
        let sy = &self.st.symbols;
        match e {
            Effect::Action { action } => format!("action {}", sy.name(*action)),
            Effect::Param { name, value } => {
                format!("param {} = {}", sy.name(*name), value.display(sy))
            }
            Effect::Set {
                object,
                attribute,
                value,
            } => {
                format!(
                    "set {}.{} = {}",
                    object.display(sy),
                    sy.name(*attribute),
                    value.display(sy)
                )
            }
            Effect::Assert { template, slots } => {
                let t = &self.st.templates[*template as usize];
                let parts: Vec<String> = t
                    .slots
                    .iter()
                    .zip(slots)
                    .filter(|(_, v)| !v.is_nil())
                    .map(|(s, v)| format!("{}: {}", sy.name(*s), v.display(sy)))
                    .collect();
                format!("assert {}({})", sy.name(t.name), parts.join(", "))
            }
            Effect::Retract { fact } => format!("retract f-{fact}"),
            Effect::Modify { fact, slots } => {
                let template = self
                    .facts
                    .get(*fact as usize)
                    .map(|f| f.template)
                    .unwrap_or(0);
                let t = &self.st.templates[template as usize];
                let parts: Vec<String> = slots
                    .iter()
                    .map(|(s, v)| {
                        let name = t.slots.get(*s as usize).map_or("?", |x| sy.name(*x));
                        format!("{name}: {}", v.display(sy))
                    })
                    .collect();
                format!("modify f-{fact}({})", parts.join(", "))
            }
            Effect::Halt => "halt".to_string(),
        }
    }

    fn bindings_of(&self, rule: usize, facts: &[Option<FactId>]) -> Vec<(String, String)> {
        let r = &self.st.rules[rule];
        r.vars
            .iter()
            .filter_map(|(name, loc)| {
                let f = facts.get(loc.cond as usize).copied().flatten()?;
                let text = if loc.slot == FACT_SLOT {
                    format!("f-{f}")
                } else {
                    self.facts[f as usize].slots[loc.slot as usize]
                        .display(&self.st.symbols)
                        .to_string()
                };
                Some((format!("?{name}"), text))
            })
            .collect()
    }

    /// Explains a firing: rule, bindings, the fact matched by each condition, and effects.
    pub fn explain(&self, firing: &Firing) -> Explanation {
        let r = &self.st.rules[firing.rule];
        Explanation {
            rule: r.name.clone(),
            kind: r.kind,
            bindings: self.bindings_of(firing.rule, &firing.facts),
            matched: r
                .cond_text
                .iter()
                .zip(&firing.facts)
                .map(|(c, f)| (c.clone(), f.map(|f| format!("f-{f} {}", self.fact_text(f)))))
                .collect(),
            effects: firing.effects.iter().map(|e| self.effect_text(e)).collect(),
        }
    }

    /// Why has rule `name` not fired (or not fired again)? Names the first condition no partial
    /// match gets past and the closest (most recent) partial match.
    pub fn why_not(&self, name: &str) -> Result<WhyNot, EngineError> {
        let rule = self.rule_index(name)?;
        let (first, last) = self.rule_nodes[rule];
        let root = self.rule_roots[rule];
        // Complete matches are the tokens produced by the last node (or the root).
        let mut complete: Vec<u32> = Vec::new();
        if first == last {
            complete.push(root);
        } else {
            let lastn = last - 1;
            for t in self.left_memory(lastn) {
                {
                    let mut c = self.tokens[t as usize].first_child;
                    while c != NONE {
                        if self.tokens[c as usize].node == lastn {
                            complete.push(c);
                        }
                        c = self.tokens[c as usize].next_sib;
                    }
                }
            }
        }
        let on_agenda = complete
            .iter()
            .filter(|t| self.tokens[**t as usize].activation)
            .count();
        if on_agenda > 0 {
            return Ok(WhyNot::OnAgenda {
                activations: on_agenda,
            });
        }
        if !complete.is_empty() {
            return Ok(WhyNot::AlreadyFired {
                matches: complete.len(),
            });
        }
        // The deepest node with a non-empty left memory is where every partial match stops.
        let mut deepest = first;
        let mut best: Option<u32> = None;
        for n in first..last {
            let newest = self.left_memory(n).max_by_key(|t| self.token_recency(*t));
            if let Some(t) = newest {
                deepest = n;
                best = Some(t);
            }
        }
        let node = &self.nodes[deepest as usize];
        let cond = node.pos as usize;
        let r = &self.st.rules[rule];
        let candidates = if node.alpha == NONE {
            0
        } else {
            self.alphas[node.alpha as usize]
                .all
                .iter()
                .filter(|f| self.facts[**f as usize].alive)
                .count()
        };
        let mut blocking = None;
        let mut closest = Vec::new();
        if let Some(tok) = best {
            let facts: Vec<Option<FactId>> = (0..r.conds.len() as u16)
                .map(|c| {
                    let f = self.token_fact(tok, c);
                    (f != NONE).then_some(f)
                })
                .collect();
            closest = self.bindings_of(rule, &facts);
            for (i, f) in facts.iter().enumerate() {
                if let Some(f) = f {
                    closest.push((
                        format!("#{i} {}", r.cond_text[i]),
                        format!("f-{f} {}", self.fact_text(*f)),
                    ));
                }
            }
            if node.kind == NodeKind::Negative {
                blocking = self.alphas[node.alpha as usize]
                    .all
                    .iter()
                    .copied()
                    .find(|f| self.facts[*f as usize].alive && self.tests_pass(deepest, tok, *f))
                    .map(|f| format!("f-{f} {}", self.fact_text(f)));
            }
        }
        Ok(WhyNot::Failed {
            condition: cond,
            condition_text: r.cond_text[cond].clone(),
            candidates,
            blocking,
            closest,
        })
    }

    /// The tokens of a node's left memory: buckets in creation order, each in insertion order.
    fn left_memory(&self, node: u32) -> impl Iterator<Item = u32> + '_ {
        self.nodes[node as usize]
            .left
            .ends
            .iter()
            .flat_map(move |&(first, _)| {
                std::iter::successors((first != NONE).then_some(first), move |t| {
                    let n = self.tokens[*t as usize].next_in_mem;
                    (n != NONE).then_some(n)
                })
            })
    }

    fn token_recency(&self, mut tok: u32) -> u32 {
        let mut best = 0;
        while tok != NONE {
            let t = &self.tokens[tok as usize];
            if t.fact != NONE {
                best = best.max(t.fact + 1);
            }
            tok = t.parent;
        }
        best
    }

    /// A deterministic text dump of the compiled network, for snapshot tests.
    pub fn network_dump(&self) -> String {
        let mut out = String::new();
        for (i, a) in self.alphas.iter().enumerate() {
            let idx: Vec<String> = a
                .indexes
                .iter()
                .map(|(ss, _)| {
                    let names: Vec<&str> = ss
                        .iter()
                        .map(|s| {
                            self.st
                                .symbols
                                .name(self.st.templates[a.template as usize].slots[*s as usize])
                        })
                        .collect();
                    format!("({})", names.join(" "))
                })
                .collect();
            let _ = writeln!(
                out,
                "alpha {i}: {} hashed on [{}] -> nodes {:?}",
                a.text,
                idx.join(", "),
                a.subscribers
            );
        }
        for (ri, r) in self.st.rules.iter().enumerate() {
            let _ = writeln!(out, "rule {} (salience {})", r.name, r.salience);
            let (first, last) = self.rule_nodes[ri];
            for n in first..last {
                let node = &self.nodes[n as usize];
                let kind = match node.kind {
                    NodeKind::Positive => "join",
                    NodeKind::Negative => "not",
                    NodeKind::Test => "test",
                };
                let join = match &node.join {
                    Some((_, locs)) => {
                        let l: Vec<String> = locs
                            .iter()
                            .map(|l| format!("@{}.{}", l.cond, l.slot))
                            .collect();
                        format!(" hash on {}", l.join(" "))
                    }
                    None => String::new(),
                };
                let alpha = if node.alpha == NONE {
                    String::new()
                } else {
                    format!(" alpha {}", node.alpha)
                };
                let _ = writeln!(
                    out,
                    "  node {n}: {kind}{alpha}{join} tests={}{}",
                    node.tests.len(),
                    if node.terminal { " -> agenda" } else { "" }
                );
            }
        }
        out
    }

    /// Compares two values like the rule language's comparison operators.
    pub fn compare(op: CmpOp, a: &Value, b: &Value) -> bool {
        eval::compare(op, a, b)
    }
}
