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
//!
//! This module holds the engine's data (the network's nodes and memories, tokens, the agenda's
//! key) and its public value types; the behaviour is in one child per concept: `network`
//! (compiling rules into the network), `memory` (working memory: facts asserted, retracted,
//! set), `join` (partial matches and the join and negative nodes), `agenda` (activations,
//! conflict resolution, firing, the agenda as listed) and `explain` (firings, effects and
//! `why_not` as text).

use std::cmp::Reverse;
use std::collections::{BTreeMap, HashMap, HashSet};

mod agenda;
mod explain;
mod join;
mod memory;
mod network;

pub use agenda::Activation;

use crate::eval::Env;
use crate::expr::{FACT_SLOT, RExpr, VarLoc};
use crate::frames::AttrValue;
use crate::resolve::{Pred, SlotTest, TemplateId, Tier};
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
