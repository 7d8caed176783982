//! The recorder's generalisation: a demonstration (the states, the actions shown and their
//! outcomes) becomes class-level rules of the four WISMO kinds.
//!
//! Two recorders are implemented. [`RecorderKind::Relevant`] (the default) keeps what a step
//! depends on and what tells it from its neighbouring steps: per taught step the cheapest
//! literals (`robot.at == pre(?g)`, `gripper.holding == none`, `?g.location != ?t`) that fail
//! in the states of the steps before and after it; the final state needs none, because the
//! goal is checked before any rule. Rules of different decisions that could still both hold
//! are then split on the cheapest attribute in which their situations differ, and kept apart
//! from the learned rules that may fire in the same operation. Exclusions of positions seen
//! later in the demonstration are not kept unless a split needs them, so a rule also holds
//! where the demonstration never went; [`unseen_situations`] lists such situations for the
//! review. Steps that take the gripped object (up to the `get` goal: held at its
//! pre-position) form the substrategy `grasp_<class>`, whose rules test the gripped object's
//! class alone and serve every operator. [`RecorderKind::Naive`] is the paper's recorder: every
//! rule's conditions are a copy of the whole symbolic state, for comparison.

use wismo_knowledge::{
    Action as RAction, CmpOp, Condition, Expr, Item, Literal, RuleDecl, RuleKind, SourceFile, Term,
    parse, print,
};
use wismo_robot::{Operation, World};

use crate::library::{LearnedRule, Provenance};
use crate::operators::GRASP_PREFIX;
use crate::state::{StateFact, StateValue};
use crate::taught::{Involved, ParamValue};
use crate::text::{expr_text, name, num, span};

/// Which recorder generalises demonstrations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecorderKind {
    /// Conditions limited to what the step depends on (the default).
    Relevant,
    /// The paper's recorder: conditions copy the whole symbolic state.
    Naive,
}

impl RecorderKind {
    /// Name in logs.
    pub fn name(self) -> &'static str {
        match self {
            RecorderKind::Relevant => "relevant",
            RecorderKind::Naive => "naive",
        }
    }

    /// The kind of that name.
    pub fn from_name(s: &str) -> Option<RecorderKind> {
        match s {
            "relevant" => Some(RecorderKind::Relevant),
            "naive" => Some(RecorderKind::Naive),
            _ => None,
        }
    }
}

/// One step of a demonstration.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoStep {
    /// The symbolic state before the action.
    pub before: Vec<StateFact>,
    /// The action type.
    pub action: String,
    /// Its parameters, relative to the objects.
    pub params: Vec<(String, ParamValue)>,
    /// The rule that chose it, `None` when the operator taught it.
    pub rule: Option<String>,
    /// How the action ended (`completed`, `stopped_on_contact`, …).
    pub outcome: String,
    /// The classification the rules made.
    pub proposed: Vec<StateFact>,
    /// What the operator set instead or in addition (empty when confirmed as proposed).
    pub corrections: Vec<StateFact>,
}

impl DemoStep {
    /// Whether the operator taught this step.
    pub fn taught(&self) -> bool {
        self.rule.is_none()
    }
}

/// A demonstration: one operation carried out with the operator's help, with every step (the
/// taught ones and those the rules chose) and the final state in which the goal held.
#[derive(Clone, Debug, PartialEq)]
pub struct Demonstration {
    /// Stable id: `<session>/op<index>`.
    pub id: String,
    /// Index of the operation in the plan.
    pub operation_index: usize,
    /// The operation.
    pub op: Operation,
    /// The symbolic state when the operation started.
    pub initial: Vec<StateFact>,
    /// The steps in order.
    pub steps: Vec<DemoStep>,
    /// The state when the goal held.
    pub final_state: Vec<StateFact>,
    /// Who taught it.
    pub operator: String,
}

impl Demonstration {
    /// Number of taught steps.
    pub fn taught_steps(&self) -> usize {
        self.steps.iter().filter(|s| s.taught()).count()
    }
}

/// The class level of a generalisation: the classes the rules constrain `?g` and `?t` to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClassLevel {
    /// Class of `?g`.
    pub gripped: String,
    /// Class of `?t`.
    pub target: String,
}

impl ClassLevel {
    /// The instances' own classes (the default).
    pub fn of_instances(world: &World, op: &Operation) -> Option<ClassLevel> {
        Some(ClassLevel {
            gripped: world.object(&op.gripped)?.class.clone(),
            target: world.object(&op.target)?.class.clone(),
        })
    }
}

fn sym_lit(s: &str) -> Expr {
    Expr::Lit(Literal::Sym(s.to_owned()), span())
}

/// Prints one rule and parses it back: the canonical form the library stores, so that a
/// learned rule and the same rule read from its file compare equal.
pub(crate) fn canonical(rule: RuleDecl) -> RuleDecl {
    let text = print(&SourceFile {
        items: vec![Item::Rule(rule.clone())],
    });
    let (file, diags) = parse("learned", &text);
    match file.items.into_iter().next() {
        Some(Item::Rule(r)) if diags.is_empty() => r,
        _ => rule,
    }
}

/// A generalised value: the state value with the operation's objects replaced by `?g` / `?t`,
/// or `None` if it refers to another object (a value of this operation's business only in that
/// it is *not* one of ours).
fn gen_value(v: &StateValue, op: &Operation, world: &World) -> Option<Expr> {
    let role = |o: &str| {
        if o == op.gripped {
            Some(Involved::Gripped)
        } else if o == op.target {
            Some(Involved::Target)
        } else {
            None
        }
    };
    match v {
        StateValue::Sym(s) => match role(s) {
            Some(r) => Some(Expr::Var(name(r.var()))),
            None if world.object(s).is_some() => None,
            None => Some(sym_lit(s)),
        },
        StateValue::Int(i) => Some(Expr::Lit(Literal::Int(*i), span())),
        StateValue::Float(x) => Some(num(*x)),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => role(object).map(|r| {
            ParamValue::Position {
                kind: kind.clone(),
                of: r,
                offset_m: *offset_m,
            }
            .expr()
        }),
    }
}

/// A value written literally (the naive recorder): only the operation's objects become variables.
fn literal_value(v: &StateValue, op: &Operation, world: &World) -> Expr {
    match v {
        StateValue::Sym(s) => gen_value(v, op, world).unwrap_or_else(|| sym_lit(s)),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => gen_value(v, op, world).unwrap_or_else(|| {
            let p = Expr::Call(name(kind), vec![sym_lit(object)]);
            if *offset_m == [0.0; 3] {
                p
            } else {
                let mut args = vec![p];
                args.extend(offset_m.iter().map(|x| num(*x)));
                Expr::Call(name("offset"), args)
            }
        }),
        other => gen_value(other, op, world).unwrap_or_else(|| sym_lit("nil")),
    }
}

fn subject_term(subject: &str, op: &Operation) -> Term {
    if subject == op.gripped {
        Term::Var(name("g"))
    } else if subject == op.target {
        Term::Var(name("t"))
    } else {
        Term::Lit(Literal::Sym(subject.to_owned()), span())
    }
}

fn state_cond(
    subject: &str,
    attribute: &str,
    cmp: CmpOp,
    value: Expr,
    op: &Operation,
) -> Condition {
    Condition::State {
        span: span(),
        object: subject_term(subject, op),
        attribute: name(attribute),
        op: cmp,
        value,
    }
}

/// A situation's label in a graph: for each of `keys` (subjects named as in the
/// demonstration's operation `demo`), the value in `state` of the same attribute of the
/// corresponding object of `op`, generalised (`?g`, `?t`, positions relative to them).
fn situation_label(
    keys: &[(String, String)],
    demo: &Operation,
    op: &Operation,
    world: &World,
    state: &[StateFact],
) -> String {
    keys.iter()
        .filter_map(|k| {
            let (subject, here) = match k.0.as_str() {
                x if x == demo.gripped => ("?g".to_owned(), op.gripped.clone()),
                x if x == demo.target => ("?t".to_owned(), op.target.clone()),
                x => (x.to_owned(), x.to_owned()),
            };
            let v = value_of(state, &(here, k.1.clone()))?;
            let value = gen_value(v, op, world)
                .map(|e| expr_text(&e))
                .unwrap_or_else(|| "(other)".to_owned());
            Some(format!("{subject}.{} = {value}", k.1))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn value_of<'a>(state: &'a [StateFact], key: &(String, String)) -> Option<&'a StateValue> {
    state
        .iter()
        .find(|f| f.subject == key.0 && f.attribute == key.1)
        .map(|f| &f.value)
}

/// Priority of attributes when the fewest conditions are chosen: the robot's position first,
/// then the gripper, then the objects' own state.
fn priority(key: &(String, String), op: &Operation) -> (u8, String, String) {
    let p = match key.0.as_str() {
        "robot" => 0,
        "gripper" if key.1 == "holding" => 1,
        "gripper" => 2,
        s if s == op.gripped => 3,
        _ => 4,
    };
    (p, key.0.clone(), key.1.clone())
}

/// The attributes the demonstration's situations differ in, restricted to the robot, the
/// gripper and the operation's two objects, in priority order.
fn relevant_keys(states: &[&[StateFact]], op: &Operation) -> Vec<(String, String)> {
    let subjects = ["robot", "gripper", op.gripped.as_str(), op.target.as_str()];
    let mut keys: Vec<(String, String)> = Vec::new();
    for s in states {
        for f in s.iter() {
            if subjects.contains(&f.subject.as_str()) && !keys.contains(&f.key()) {
                keys.push(f.key());
            }
        }
    }
    keys.retain(|k| {
        let first = value_of(states[0], k);
        states.iter().any(|s| value_of(s, k) != first)
    });
    keys.sort_by_key(|k| priority(k, op));
    keys
}

/// A condition the relevant recorder may put into a rule: `subject.attribute == v` or `!= v`,
/// with the operation's objects written `?g` and `?t`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Lit {
    /// `(subject, attribute)` with the instance names of the operation.
    pub(crate) key: (String, String),
    /// `==` (true) or `!=`.
    pub(crate) eq: bool,
    /// The value as rules print it (`pre(?g)`, `none`).
    pub(crate) text: String,
    expr: Expr,
}

impl Lit {
    fn new(key: &(String, String), eq: bool, expr: Expr) -> Lit {
        Lit {
            key: key.clone(),
            eq,
            text: expr_text(&expr),
            expr,
        }
    }

    /// Whether the literal holds in `state` (a missing attribute satisfies nothing).
    pub(crate) fn holds_in(&self, state: &[StateFact], op: &Operation, world: &World) -> bool {
        let Some(v) = value_of(state, &self.key) else {
            return false;
        };
        let t = gen_value(v, op, world).map(|e| expr_text(&e));
        (t.as_deref() == Some(self.text.as_str())) == self.eq
    }

    /// Whether some value satisfies both literals (on the same key).
    fn compatible(&self, other: &Lit) -> bool {
        match (self.eq, other.eq) {
            (true, true) => self.text == other.text,
            (false, false) => true,
            _ => self.text != other.text,
        }
    }

    fn condition(&self, op: &Operation) -> Condition {
        let cmp = if self.eq { CmpOp::Eq } else { CmpOp::Ne };
        state_cond(&self.key.0, &self.key.1, cmp, self.expr.clone(), op)
    }
}

fn role_text(subject: &str, op: &Operation) -> String {
    if subject == op.gripped {
        "?g".to_owned()
    } else if subject == op.target {
        "?t".to_owned()
    } else {
        subject.to_owned()
    }
}

/// Whether two rules' literals can hold at once: on every attribute both constrain, every
/// pair of literals is compatible.
pub(crate) fn overlap(a: &[Lit], b: &[Lit]) -> bool {
    a.iter()
        .all(|x| b.iter().filter(|y| y.key == x.key).all(|y| x.compatible(y)))
}

/// The part of a demonstration a step belongs to. A demonstration whose gripped object is not
/// held at the start begins with taking it (the `get` operator's goal: held at its
/// pre-position); those steps form the substrategy `grasp`, which depends on the gripped
/// object alone and is shared by every operator. The rest is the operator's own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Segment {
    /// Taking the gripped object.
    Grasp,
    /// The operator's own steps.
    Operation,
}

fn holds_gripped(state: &[StateFact], op: &Operation) -> bool {
    state.iter().any(|f| {
        f.subject == "gripper"
            && f.attribute == "holding"
            && f.value == StateValue::sym(&op.gripped)
    })
}

fn at_pre_of_gripped(state: &[StateFact], op: &Operation) -> bool {
    state.iter().any(|f| {
        f.subject == "robot"
            && f.attribute == "at"
            && matches!(&f.value, StateValue::Pos { kind, object, offset_m }
                if kind == "pre" && object == &op.gripped && *offset_m == [0.0; 3])
    })
}

/// The segment of every step of `demo`.
pub(crate) fn segments(demo: &Demonstration) -> Vec<Segment> {
    let op = &demo.op;
    let n = demo.steps.len();
    let start = demo
        .steps
        .first()
        .map(|s| s.before.as_slice())
        .unwrap_or(&demo.final_state);
    if holds_gripped(start, op) {
        return vec![Segment::Operation; n];
    }
    let state = |j: usize| -> &[StateFact] {
        if j < n {
            &demo.steps[j].before
        } else {
            &demo.final_state
        }
    };
    let end = (1..=n).find(|j| holds_gripped(state(*j), op) && at_pre_of_gripped(state(*j), op));
    match end {
        Some(k) => (0..n)
            .map(|i| {
                if i < k {
                    Segment::Grasp
                } else {
                    Segment::Operation
                }
            })
            .collect(),
        None => vec![Segment::Operation; n],
    }
}

/// How much a literal costs in a rule (lower is preferred): the robot's position first, then
/// what the gripper holds, the objects' own state, and last the jaws' state (which every
/// gripper step changes, so that it mostly echoes the order of a demonstration). An exclusion
/// costs more than an equality, and a grasp (which depends on the gripped object alone) pays
/// for the target's state and positions.
fn rank(l: &Lit, seg: Segment, op: &Operation) -> u32 {
    let p = match l.key.0.as_str() {
        "robot" => 0,
        "gripper" if l.key.1 == "holding" => 1,
        s if s == op.gripped => 2,
        s if s == op.target => 3,
        _ => 4,
    };
    let mut r = p + if l.eq { 0 } else { 3 };
    if seg == Segment::Grasp
        && (l.key.0 == op.target || (l.key.0 == "robot" && l.text.contains("?t")))
    {
        r += 10;
    }
    r
}

/// The own value of `key` in `state` as a rule expression, unless it is foreign (another
/// object, or a symbol where the attribute elsewhere takes positions).
fn own_expr(
    state: &[StateFact],
    key: &(String, String),
    takes_positions: bool,
    op: &Operation,
    world: &World,
) -> Option<Expr> {
    let v = value_of(state, key)?;
    if takes_positions && !matches!(v, StateValue::Pos { .. }) {
        return None;
    }
    gen_value(v, op, world)
}

/// Every literal that holds in `states[i]` on the relevant keys: its own value, and the
/// exclusion of each other value the demonstration shows.
fn candidates(
    state: &[StateFact],
    all: &[&[StateFact]],
    keys: &[(String, String)],
    op: &Operation,
    world: &World,
) -> Vec<Lit> {
    let mut out: Vec<Lit> = Vec::new();
    for k in keys {
        let Some(v) = value_of(state, k) else {
            continue;
        };
        let takes_positions = all
            .iter()
            .any(|s| matches!(value_of(s, k), Some(StateValue::Pos { .. })));
        let own = own_expr(state, k, takes_positions, op, world);
        let own_text = own.as_ref().map(expr_text);
        if let Some(e) = own {
            out.push(Lit::new(k, true, e));
        }
        for s in all {
            let Some(w) = value_of(s, k) else { continue };
            if w == v || (takes_positions && !matches!(w, StateValue::Pos { .. })) {
                continue;
            }
            let Some(e) = gen_value(w, op, world) else {
                continue;
            };
            let l = Lit::new(k, false, e);
            if Some(&l.text) != own_text.as_ref()
                && !out
                    .iter()
                    .any(|x| !x.eq && x.key == l.key && x.text == l.text)
            {
                out.push(l);
            }
        }
    }
    out
}

/// The cheapest set of at most three candidate literals that fails in every negative state.
fn cover(
    cands: &[Lit],
    negatives: &[&[StateFact]],
    seg: Segment,
    op: &Operation,
    world: &World,
) -> Vec<Lit> {
    if negatives.is_empty() {
        return Vec::new();
    }
    let useful: Vec<usize> = (0..cands.len())
        .filter(|i| negatives.iter().any(|s| !cands[*i].holds_in(s, op, world)))
        .take(16)
        .collect();
    let rejects = |set: &[usize]| {
        negatives
            .iter()
            .all(|s| set.iter().any(|i| !cands[*i].holds_in(s, op, world)))
    };
    let cost = |set: &[usize]| set.iter().map(|i| rank(&cands[*i], seg, op)).sum::<u32>();
    let mut best: Option<(usize, u32, Vec<usize>)> = None;
    let n = useful.len();
    let mut consider = |set: Vec<usize>| {
        if !rejects(&set) {
            return;
        }
        let key = (set.len(), cost(&set), set.clone());
        if best
            .as_ref()
            .is_none_or(|b| (key.0, key.1, &key.2) < (b.0, b.1, &b.2))
        {
            best = Some(key);
        }
    };
    for a in 0..n {
        consider(vec![useful[a]]);
        for b in (a + 1)..n {
            consider(vec![useful[a], useful[b]]);
            for c in (b + 1)..n {
                consider(vec![useful[a], useful[b], useful[c]]);
            }
        }
    }
    match best {
        Some((_, _, set)) => set.into_iter().map(|i| cands[i].clone()).collect(),
        // No three literals tell the step apart: every candidate that helps.
        None => useful.into_iter().map(|i| cands[i].clone()).collect(),
    }
}

/// The literal pair that makes two rules disjoint on `key`, from their situations.
fn split_on(
    key: &(String, String),
    si: &[StateFact],
    sj: &[StateFact],
    all: &[&[StateFact]],
    op: &Operation,
    world: &World,
) -> Option<(Lit, Lit)> {
    let takes_positions = all
        .iter()
        .any(|s| matches!(value_of(s, key), Some(StateValue::Pos { .. })));
    let a = own_expr(si, key, takes_positions, op, world);
    let b = own_expr(sj, key, takes_positions, op, world);
    match (a, b) {
        (Some(a), Some(b)) if expr_text(&a) != expr_text(&b) => {
            Some((Lit::new(key, true, a), Lit::new(key, true, b)))
        }
        (None, Some(b)) if value_of(si, key).is_some() => {
            Some((Lit::new(key, false, b.clone()), Lit::new(key, true, b)))
        }
        (Some(a), None) if value_of(sj, key).is_some() => {
            Some((Lit::new(key, true, a.clone()), Lit::new(key, false, a)))
        }
        _ => None,
    }
}

/// A learned rule of the library that may fire in the operation being generalised, as the
/// relevant recorder sees it: its state literals and its decision.
#[derive(Clone, Debug)]
pub(crate) struct ContextRule {
    /// Its literals.
    pub(crate) lits: Vec<Lit>,
    /// Action type and parameter texts.
    pub(crate) decision: String,
}

/// The decision of a step as text: the action and its parameters.
pub(crate) fn decision_text(action: &str, params: &[(String, ParamValue)]) -> String {
    let p: Vec<String> = params
        .iter()
        .map(|(n, v)| format!("{n} = {}", v.text()))
        .collect();
    format!("{action} {}", p.join(", "))
}

/// The literals of a rule's `state` conditions on the operation's subjects, or `None` when the
/// rule has conditions of another form the recorder cannot compare.
pub(crate) fn rule_lits(decl: &RuleDecl, op: &Operation) -> Vec<Lit> {
    let mut out = Vec::new();
    for c in &decl.conditions {
        if let Condition::State {
            object,
            attribute,
            op: cmp,
            value,
            ..
        } = c
        {
            let subject = match object {
                Term::Var(v) if v.text == "g" => op.gripped.clone(),
                Term::Var(v) if v.text == "t" => op.target.clone(),
                Term::Lit(Literal::Sym(s), _) => s.clone(),
                _ => continue,
            };
            if subject == "action" {
                continue;
            }
            let eq = match cmp {
                CmpOp::Eq => true,
                CmpOp::Ne => false,
                _ => continue,
            };
            out.push(Lit::new(
                &(subject, attribute.text.clone()),
                eq,
                value.clone(),
            ));
        }
    }
    out
}

/// The conditions the relevant recorder chooses for each taught step: per step the cheapest
/// literals that tell its situation from its neighbouring steps (the final state needs no
/// telling apart: the goal is checked before any rule), then, for every two rules of
/// different decisions that could still both hold, the cheapest attribute on which they
/// differ; and against the learned rules `context` that may fire in the same operation, a
/// literal that excludes each of them.
fn relevant_literals(
    demo: &Demonstration,
    world: &World,
    states: &[&[StateFact]],
    keys: &[(String, String)],
    segs: &[Segment],
    context: &[ContextRule],
) -> Vec<Vec<Lit>> {
    let op = &demo.op;
    let n = demo.steps.len();
    let decision: Vec<String> = demo
        .steps
        .iter()
        .map(|s| decision_text(&s.action, &s.params))
        .collect();
    let taught: Vec<usize> = (0..n).filter(|i| demo.steps[*i].taught()).collect();
    let mut chosen: Vec<Vec<Lit>> = vec![Vec::new(); n];
    for &i in &taught {
        let cands = candidates(&demo.steps[i].before, states, keys, op, world);
        let negatives: Vec<&[StateFact]> = [i.checked_sub(1), Some(i + 1)]
            .into_iter()
            .flatten()
            .filter(|j| *j < n && decision[*j] != decision[i])
            .map(|j| demo.steps[j].before.as_slice())
            .collect();
        chosen[i] = cover(&cands, &negatives, segs[i], op, world);
        // A grasp serves every operator: what the hand holds is what it depends on (a rule
        // for taking the object must not fire when the object, or another, is held).
        if segs[i] == Segment::Grasp {
            let holding = ("gripper".to_owned(), "holding".to_owned());
            if let Some(l) = cands.iter().find(|l| l.key == holding && l.eq)
                && !chosen[i].iter().any(|x| x.key == holding && x.eq)
            {
                chosen[i].push(l.clone());
            }
        }
    }
    let has = |set: &[Lit], l: &Lit| {
        set.iter()
            .any(|x| x.key == l.key && x.eq == l.eq && x.text == l.text)
    };
    for _round in 0..8 {
        let mut changed = false;
        for a in 0..taught.len() {
            for b in (a + 1)..taught.len() {
                let (i, j) = (taught[a], taught[b]);
                if decision[i] == decision[j] || !overlap(&chosen[i], &chosen[j]) {
                    continue;
                }
                let (si, sj) = (&demo.steps[i].before, &demo.steps[j].before);
                let best = keys
                    .iter()
                    .filter_map(|k| split_on(k, si, sj, states, op, world))
                    .map(|(li, lj)| {
                        let c = |set: &[Lit], l: &Lit, seg| {
                            if has(set, l) { 0 } else { rank(l, seg, op) + 1 }
                        };
                        let cost = c(&chosen[i], &li, segs[i]) + c(&chosen[j], &lj, segs[j]);
                        (cost, li, lj)
                    })
                    .min_by_key(|(c, _, _)| *c);
                if let Some((_, li, lj)) = best {
                    for (s, l) in [(i, li), (j, lj)] {
                        if !has(&chosen[s], &l) {
                            chosen[s].push(l);
                            changed = true;
                        }
                    }
                }
            }
        }
        for &i in &taught {
            let si = &demo.steps[i].before;
            for e in context {
                if e.decision == decision[i] || !overlap(&chosen[i], &e.lits) {
                    continue;
                }
                let best = e
                    .lits
                    .iter()
                    .filter_map(|x| {
                        let takes_positions = states
                            .iter()
                            .any(|s| matches!(value_of(s, &x.key), Some(StateValue::Pos { .. })));
                        let own = own_expr(si, &x.key, takes_positions, op, world)?;
                        let l = Lit::new(&x.key, true, own);
                        (!l.compatible(x)).then_some(l)
                    })
                    .chain(e.lits.iter().filter(|x| x.eq).filter_map(|x| {
                        let l = Lit {
                            eq: false,
                            ..x.clone()
                        };
                        l.holds_in(si, op, world).then_some(l)
                    }))
                    .min_by_key(|l| rank(l, segs[i], op));
                if let Some(l) = best
                    && !has(&chosen[i], &l)
                {
                    chosen[i].push(l);
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    for c in &mut chosen {
        c.sort_by(|a, b| {
            priority(&a.key, op)
                .cmp(&priority(&b.key, op))
                .then(b.eq.cmp(&a.eq))
                .then(a.text.cmp(&b.text))
        });
    }
    chosen
}

/// A situation a rule would fire in that the demonstration never showed: a combination of the
/// values the demonstration gave its relevant attributes, not the goal, in which the rule's
/// literals hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Unseen {
    /// The rule.
    pub rule: String,
    /// The situation, `robot.at = pre(?t), gripper.holding = none, …`.
    pub situation: String,
}

/// At most `per_rule` unseen situations of each action rule (see [`Unseen`]).
pub(crate) fn unseen_situations(
    demo: &Demonstration,
    world: &World,
    rules: &[(String, Vec<Lit>)],
    goal: &dyn Fn(&[StateFact]) -> bool,
    per_rule: usize,
) -> Vec<Unseen> {
    let op = &demo.op;
    let mut states: Vec<&[StateFact]> = demo.steps.iter().map(|s| s.before.as_slice()).collect();
    states.push(&demo.final_state);
    let keys = relevant_keys(&states, op);
    // The values each key takes, in order of appearance.
    let mut values: Vec<Vec<StateValue>> = Vec::new();
    for k in &keys {
        let mut vs: Vec<StateValue> = Vec::new();
        for s in &states {
            if let Some(v) = value_of(s, k)
                && !vs.contains(v)
            {
                vs.push(v.clone());
            }
        }
        values.push(vs);
    }
    let shown: Vec<Vec<Option<&StateValue>>> = states
        .iter()
        .map(|s| keys.iter().map(|k| value_of(s, k)).collect())
        .collect();
    let total: usize = values.iter().map(Vec::len).product();
    let mut out = Vec::new();
    for (name, lits) in rules {
        let mut found = 0;
        for idx in 0..total.min(4096) {
            let mut rest = idx;
            let combo: Vec<&StateValue> = values
                .iter()
                .map(|vs| {
                    let v = &vs[rest % vs.len()];
                    rest /= vs.len();
                    v
                })
                .collect();
            if shown
                .iter()
                .any(|s| s.iter().zip(&combo).all(|(a, b)| *a == Some(*b)))
            {
                continue;
            }
            // The situation: the first state with these values put in.
            let mut state: Vec<StateFact> = states[0].to_vec();
            for (k, v) in keys.iter().zip(&combo) {
                match state
                    .iter_mut()
                    .find(|f| f.subject == k.0 && f.attribute == k.1)
                {
                    Some(f) => f.value = (*v).clone(),
                    None => state.push(StateFact::new(&k.0, &k.1, (*v).clone())),
                }
            }
            if goal(&state) || !lits.iter().all(|l| l.holds_in(&state, op, world)) {
                continue;
            }
            let text = keys
                .iter()
                .zip(&combo)
                .map(|(k, v)| {
                    let value = gen_value(v, op, world)
                        .map(|e| expr_text(&e))
                        .unwrap_or_else(|| "(another object)".to_owned());
                    format!("{}.{} = {value}", role_text(&k.0, op), k.1)
                })
                .collect::<Vec<_>>()
                .join(", ");
            out.push(Unseen {
                rule: name.clone(),
                situation: text,
            });
            found += 1;
            if found >= per_rule {
                break;
            }
        }
    }
    out
}

/// The generalised rules of a demonstration with the literals each action rule tests (for
/// the unseen-situation check).
pub(crate) struct Generalised {
    /// The rules.
    pub(crate) rules: Vec<LearnedRule>,
    /// Per action rule: name and literals.
    pub(crate) lits: Vec<(String, Vec<Lit>)>,
}

/// Generalises the taught steps of a demonstration into rules: per taught step an `action`
/// rule, a `parameter` rule when the action has parameters, and a `classify` rule when the
/// operator corrected the classification. Deterministic: the same demonstration gives the same
/// rules.
pub fn generalise(
    demo: &Demonstration,
    world: &World,
    level: &ClassLevel,
    kind: RecorderKind,
    at: &str,
) -> Vec<LearnedRule> {
    generalise_in(demo, world, level, kind, at, &[]).rules
}

/// [`generalise`] with the learned rules that may fire in the same operation.
pub(crate) fn generalise_in(
    demo: &Demonstration,
    world: &World,
    level: &ClassLevel,
    kind: RecorderKind,
    at: &str,
    context: &[ContextRule],
) -> Generalised {
    let op = &demo.op;
    let mut states: Vec<&[StateFact]> = demo.steps.iter().map(|s| s.before.as_slice()).collect();
    states.push(&demo.final_state);
    let keys = relevant_keys(&states, op);
    let segs = match kind {
        RecorderKind::Relevant => segments(demo),
        RecorderKind::Naive => vec![Segment::Operation; demo.steps.len()],
    };
    let prefix = match kind {
        RecorderKind::Relevant => String::new(),
        RecorderKind::Naive => "naive_".to_owned(),
    };
    let op_name = format!(
        "{prefix}{}_{}_{}",
        op.operator,
        ident(&level.gripped),
        ident(&level.target)
    );
    let grasp_name = format!("{GRASP_PREFIX}{}", ident(&level.gripped));
    let op_head = vec![
        Condition::Operation {
            span: span(),
            terms: [
                Term::Lit(Literal::Sym(op.operator.clone()), span()),
                Term::Var(name("g")),
                Term::Var(name("t")),
            ],
        },
        Condition::Isa {
            var: name("g"),
            class: name(&level.gripped),
        },
        Condition::Isa {
            var: name("t"),
            class: name(&level.target),
        },
    ];
    // A grasp serves every operator and depends on the gripped object's class alone.
    let grasp_head = vec![
        Condition::Operation {
            span: span(),
            terms: [
                Term::Var(name("op")),
                Term::Var(name("g")),
                Term::Var(name("t")),
            ],
        },
        Condition::Isa {
            var: name("g"),
            class: name(&level.gripped),
        },
    ];
    let chosen = match kind {
        RecorderKind::Relevant => relevant_literals(demo, world, &states, &keys, &segs, context),
        RecorderKind::Naive => vec![Vec::new(); demo.steps.len()],
    };
    let mut out = Vec::new();
    let mut lits = Vec::new();
    for (i, step) in demo.steps.iter().enumerate() {
        if !step.taught() {
            continue;
        }
        let situation: Vec<Condition> = match kind {
            RecorderKind::Relevant => chosen[i].iter().map(|l| l.condition(op)).collect(),
            RecorderKind::Naive => step
                .before
                .iter()
                .map(|f| {
                    state_cond(
                        &f.subject,
                        &f.attribute,
                        CmpOp::Eq,
                        literal_value(&f.value, op, world),
                        op,
                    )
                })
                .collect(),
        };
        let provenance = Provenance {
            demonstration: demo.id.clone(),
            operation: format!("{}, {}, {}", op.operator, op.gripped, op.target),
            step: i + 1,
            operator: demo.operator.clone(),
            at: at.to_owned(),
        };
        let (base_name, head) = match segs[i] {
            Segment::Grasp => (&grasp_name, &grasp_head),
            Segment::Operation => (&op_name, &op_head),
        };
        let n = format!("{base_name}_{:02}", i + 1);
        lits.push((n.clone(), chosen[i].clone()));
        let mut conds = head.clone();
        conds.extend(situation.iter().cloned());
        // A grasp serves every operator, so an operator's own steps go first where both
        // apply.
        let salience = match segs[i] {
            Segment::Grasp => 5,
            Segment::Operation => 10,
        };
        out.push(LearnedRule::new(
            canonical(RuleDecl {
                name: name(&n),
                kind: RuleKind::Action,
                salience,
                conditions: conds.clone(),
                actions: vec![RAction::Action(name(&step.action))],
            }),
            provenance.clone(),
        ));
        let action_is = state_cond("action", "type", CmpOp::Eq, sym_lit(&step.action), op);
        if !step.params.is_empty() {
            let mut pc = conds.clone();
            pc.push(action_is.clone());
            out.push(LearnedRule::new(
                canonical(RuleDecl {
                    name: name(&format!("{n}_params")),
                    kind: RuleKind::Parameter,
                    salience: 10,
                    conditions: pc,
                    actions: step
                        .params
                        .iter()
                        .map(|(p, v)| RAction::Param(name(p), v.expr()))
                        .collect(),
                }),
                provenance.clone(),
            ));
        }
        if !step.corrections.is_empty() {
            let mut cc = head.clone();
            cc.push(action_is);
            if let Some((_, v @ ParamValue::Position { .. })) =
                step.params.iter().find(|(p, _)| p == "target")
            {
                cc.push(state_cond("action", "target", CmpOp::Eq, v.expr(), op));
            }
            cc.push(Condition::Sensor {
                span: span(),
                name: name("action_state"),
                op: CmpOp::Eq,
                value: sym_lit(&step.outcome),
            });
            let object_model = step
                .corrections
                .iter()
                .all(|f| f.subject == op.gripped || f.subject == op.target);
            out.push(LearnedRule::new(
                canonical(RuleDecl {
                    name: name(&format!("{n}_classify")),
                    kind: if object_model {
                        RuleKind::Update
                    } else {
                        RuleKind::Classify
                    },
                    // After the shipped classification, so that the operator's word wins.
                    salience: -10,
                    conditions: cc,
                    actions: step
                        .corrections
                        .iter()
                        .map(|f| {
                            RAction::Set(
                                subject_term(&f.subject, op),
                                name(&f.attribute),
                                literal_value(&f.value, op, world),
                            )
                        })
                        .collect(),
                }),
                provenance.clone(),
            ));
        }
    }
    Generalised { rules: out, lits }
}

/// A class name as part of a rule name.
fn ident(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

impl Demonstration {
    /// The substrategy shown as a graph: nodes are the generalised situations (the attributes
    /// the recorder found relevant, objects as `?g`/`?t`), edges the actions between them.
    pub fn graph(&self, world: &World) -> crate::hygiene::Graph {
        let op = &self.op;
        let keys = self.situation_keys();
        let mut states: Vec<&[StateFact]> =
            self.steps.iter().map(|s| s.before.as_slice()).collect();
        states.push(&self.final_state);
        let segs = segments(self);
        let label = |s: &[StateFact]| situation_label(&keys, op, op, world, s);
        let mut g = crate::hygiene::Graph::default();
        let mut prev: Option<String> = None;
        for (i, s) in states.iter().enumerate() {
            let l = if i + 1 == states.len() {
                format!("goal\n{}", label(s))
            } else {
                label(s)
            };
            let id = g.node(l);
            if let (Some(p), Some(step)) = (prev, i.checked_sub(1).map(|k| &self.steps[k])) {
                let params: Vec<String> = step
                    .params
                    .iter()
                    .map(|(n, v)| format!("{n} = {}", v.text()))
                    .collect();
                // The substrategy each step belongs to: a grasp shared with other operators
                // shows as such, taught here or run by its rules.
                let by = match (&step.rule, segs.get(i - 1)) {
                    (Some(r), _) => r.clone(),
                    (None, Some(Segment::Grasp)) => "taught: grasp".to_owned(),
                    (None, _) => format!("taught: {}", op.operator),
                };
                let text = if params.is_empty() {
                    format!("{} [{by}]", step.action)
                } else {
                    format!("{} {} [{by}]", step.action, params.join(", "))
                };
                g.edge(p, id.clone(), text);
            }
            prev = Some(id);
        }
        g
    }

    /// The attributes the situations of the graph are told apart by (the demonstration's
    /// objects named as in its operation).
    fn situation_keys(&self) -> Vec<(String, String)> {
        let mut states: Vec<&[StateFact]> =
            self.steps.iter().map(|s| s.before.as_slice()).collect();
        states.push(&self.final_state);
        relevant_keys(&states, &self.op)
    }

    /// Where a running operation `op` of the same operator (on these or other objects of
    /// their classes) stands in the substrategy graph ([`Demonstration::graph`]): the id of the
    /// node whose situation its symbolic state `state` is in, or `None` if it is in none.
    pub fn situation_of(
        &self,
        world: &World,
        op: &Operation,
        state: &[StateFact],
    ) -> Option<String> {
        if op.operator != self.op.operator {
            return None;
        }
        let keys = self.situation_keys();
        let label = situation_label(&keys, &self.op, op, world, state);
        let g = self.graph(world);
        let goal = format!("goal\n{label}");
        g.nodes
            .iter()
            .find(|n| n.label == label)
            .or_else(|| g.nodes.iter().find(|n| n.label == goal))
            .map(|n| n.id.clone())
    }
}
