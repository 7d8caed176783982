//! The recorder's generalisation: a demonstration (the states, the actions shown and their
//! outcomes) becomes class-level rules of the four WISMO kinds.
//!
//! Two recorders are implemented. [`RecorderKind::Relevant`] (the default) keeps only the
//! conditions a step depends on: the dynamic attributes of the robot, the gripper and the two
//! objects of the operation that change during the demonstration, and of those the fewest that
//! tell this step's situation apart from every situation of the same demonstration in which
//! something else was done (or in which the goal held). [`RecorderKind::Naive`] is the paper's
//! recorder: every rule's conditions are a copy of the whole symbolic state, for comparison.

use wismo_knowledge::{
    Action as RAction, CmpOp, Condition, Expr, Item, Literal, Name, RuleDecl, RuleKind, SourceFile,
    Span, Term, parse, print,
};
use wismo_robot::{Operation, World};

use crate::library::{LearnedRule, Provenance};
use crate::state::{StateFact, StateValue};

/// One of the two objects of an operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Involved {
    /// The gripped object (`?g`).
    Gripped,
    /// The target object (`?t`).
    Target,
}

impl Involved {
    /// The rule variable's name (without `?`).
    pub fn var(self) -> &'static str {
        match self {
            Involved::Gripped => "g",
            Involved::Target => "t",
        }
    }

    /// `gripped` or `target`.
    pub fn name(self) -> &'static str {
        match self {
            Involved::Gripped => "gripped",
            Involved::Target => "target",
        }
    }

    /// The object of the operation in this role.
    pub fn of(self, op: &Operation) -> &str {
        match self {
            Involved::Gripped => &op.gripped,
            Involved::Target => &op.target,
        }
    }
}

/// An action parameter as the operator gives it: always relative to the objects of the
/// operation, never a bare coordinate.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// A typed position of an object, optionally offset in its frame: `pre(?g)`,
    /// `offset(place(?t), 0, 0, -0.03)`, a tool correction `tip(?g)`.
    Position {
        /// Position name.
        kind: String,
        /// Whose.
        of: Involved,
        /// Offset in the object's frame, metres.
        offset_m: [f64; 3],
    },
    /// A number taught as such (a force threshold, turns).
    Number(f64),
    /// A static attribute of an object times a factor: `?g.grip_force_n`, `2 * ?g.grip_force_n`.
    Attribute {
        /// Whose.
        of: Involved,
        /// The attribute.
        attribute: String,
        /// The factor (1 for the attribute itself).
        factor: f64,
    },
}

impl ParamValue {
    /// The rule expression for this parameter.
    pub fn expr(&self) -> Expr {
        match self {
            ParamValue::Position { kind, of, offset_m } => {
                let p = Expr::Call(name(kind), vec![Expr::Var(name(of.var()))]);
                if *offset_m == [0.0; 3] {
                    p
                } else {
                    let mut args = vec![p];
                    args.extend(offset_m.iter().map(|x| num(*x)));
                    Expr::Call(name("offset"), args)
                }
            }
            ParamValue::Number(x) => num(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => {
                let a = Expr::Attr(name(of.var()), name(attribute));
                if *factor == 1.0 {
                    a
                } else {
                    Expr::Bin(
                        wismo_knowledge::BinOp::Mul,
                        Box::new(num(*factor)),
                        Box::new(a),
                    )
                }
            }
        }
    }

    /// The text of the expression, as in rules (`pre(?g)`).
    pub fn text(&self) -> String {
        expr_text(&self.expr())
    }

    /// The value in the model for the operation `op` (the attribute looked up in the world).
    pub fn resolve(&self, op: &Operation, world: &World) -> Option<StateValue> {
        Some(match self {
            ParamValue::Position { kind, of, offset_m } => StateValue::Pos {
                kind: kind.clone(),
                object: of.of(op).to_owned(),
                offset_m: *offset_m,
            },
            ParamValue::Number(x) => StateValue::Float(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => {
                let v = world.attributes_of(of.of(op)).get(attribute).cloned()?;
                match v {
                    wismo_robot::Value::Number(n) => StateValue::Float(n * factor),
                    _ => return None,
                }
            }
        })
    }
}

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

    fn same_decision(&self, other: &DemoStep) -> bool {
        self.action == other.action && self.params == other.params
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

pub(crate) fn span() -> Span {
    Span::default()
}

pub(crate) fn name(s: &str) -> Name {
    Name {
        text: s.to_owned(),
        span: span(),
    }
}

fn num(x: f64) -> Expr {
    if x < 0.0 {
        Expr::Neg(span(), Box::new(Expr::Lit(Literal::Float(-x), span())))
    } else {
        Expr::Lit(Literal::Float(x), span())
    }
}

fn sym_lit(s: &str) -> Expr {
    Expr::Lit(Literal::Sym(s.to_owned()), span())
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

/// The conditions on one attribute: `== v`, or `!= each of ours` when the value is foreign.
#[derive(Clone, Debug)]
struct Group {
    subject: String,
    attribute: String,
    literals: Vec<(CmpOp, String, Expr)>,
}

impl Group {
    /// Whether some value satisfies both groups' literals.
    fn compatible(&self, other: &Group) -> bool {
        let eq = |g: &Group| {
            g.literals
                .iter()
                .find(|(c, _, _)| *c == CmpOp::Eq)
                .map(|(_, t, _)| t.clone())
        };
        let ne = |g: &Group| -> Vec<String> {
            g.literals
                .iter()
                .filter(|(c, _, _)| *c == CmpOp::Ne)
                .map(|(_, t, _)| t.clone())
                .collect()
        };
        match (eq(self), eq(other)) {
            (Some(x), Some(y)) => x == y,
            (Some(x), None) => !ne(other).contains(&x),
            (None, Some(y)) => !ne(self).contains(&y),
            (None, None) => true,
        }
    }

    fn holds_in(&self, state: &[StateFact], op: &Operation, world: &World) -> bool {
        let Some(f) = state
            .iter()
            .find(|f| f.subject == self.subject && f.attribute == self.attribute)
        else {
            return false;
        };
        let v = gen_value(&f.value, op, world).map(|e| expr_text(&e));
        self.literals.iter().all(|(cmp, text, _)| match cmp {
            CmpOp::Eq => v.as_deref() == Some(text.as_str()),
            _ => v.as_deref() != Some(text.as_str()),
        })
    }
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

fn group_for(
    key: &(String, String),
    state: &[StateFact],
    all: &[&[StateFact]],
    op: &Operation,
    world: &World,
) -> Option<Group> {
    let v = value_of(state, key)?;
    let takes_positions = all
        .iter()
        .any(|s| matches!(value_of(s, key), Some(StateValue::Pos { .. })));
    let sort_mismatch = takes_positions && !matches!(v, StateValue::Pos { .. });
    let literals = match gen_value(v, op, world) {
        Some(e) if !sort_mismatch => vec![(CmpOp::Eq, expr_text(&e), e)],
        _ => {
            // A foreign value: the situation is "none of ours".
            let mut ne: Vec<(CmpOp, String, Expr)> = Vec::new();
            for s in all {
                let ours = value_of(s, key)
                    .filter(|w| !takes_positions || matches!(w, StateValue::Pos { .. }))
                    .filter(|w| *w != v);
                if let Some(e) = ours.and_then(|w| gen_value(w, op, world)) {
                    let t = expr_text(&e);
                    if !ne.iter().any(|(_, x, _)| *x == t) {
                        ne.push((CmpOp::Ne, t, e));
                    }
                }
            }
            if ne.is_empty() {
                return None;
            }
            ne
        }
    };
    Some(Group {
        subject: key.0.clone(),
        attribute: key.1.clone(),
        literals,
    })
}

/// The fewest groups (then the earliest in priority order) that fail in every negative state.
fn minimal(
    groups: &[Group],
    negatives: &[&[StateFact]],
    op: &Operation,
    world: &World,
) -> Vec<Group> {
    let n = groups.len().min(16);
    let rejects_all = |mask: u32| {
        negatives
            .iter()
            .all(|s| (0..n).any(|i| mask & (1 << i) != 0 && !groups[i].holds_in(s, op, world)))
    };
    let mut masks: Vec<u32> = (0..(1u32 << n)).collect();
    // By size, then by the priority of the groups chosen (lexicographic on indices).
    masks.sort_by_key(|m| {
        let idx: Vec<usize> = (0..n).filter(|i| m & (1 << i) != 0).collect();
        (idx.len(), idx)
    });
    let best = masks
        .into_iter()
        .find(|m| rejects_all(*m))
        .unwrap_or((1u32 << n) - 1);
    (0..n)
        .filter(|i| best & (1 << i) != 0)
        .map(|i| groups[i].clone())
        .collect()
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
    let op = &demo.op;
    let mut states: Vec<&[StateFact]> = demo.steps.iter().map(|s| s.before.as_slice()).collect();
    states.push(&demo.final_state);
    let keys = relevant_keys(&states, op);
    let prefix = match kind {
        RecorderKind::Relevant => String::new(),
        RecorderKind::Naive => "naive_".to_owned(),
    };
    let base_name = format!(
        "{prefix}{}_{}_{}",
        op.operator,
        ident(&level.gripped),
        ident(&level.target)
    );
    let head = vec![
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
    // Per step: the candidate group of every relevant attribute, and the fewest that tell the
    // step's situation from those where something else was done.
    let taught: Vec<usize> = (0..demo.steps.len())
        .filter(|i| demo.steps[*i].taught())
        .collect();
    let groups: Vec<Vec<Option<Group>>> = demo
        .steps
        .iter()
        .map(|step| {
            keys.iter()
                .map(|k| group_for(k, &step.before, &states, op, world))
                .collect()
        })
        .collect();
    let mut chosen: Vec<Vec<usize>> = vec![Vec::new(); demo.steps.len()];
    if kind == RecorderKind::Relevant {
        for &i in &taught {
            let step = &demo.steps[i];
            let avail: Vec<usize> = (0..keys.len())
                .filter(|k| groups[i][*k].is_some())
                .collect();
            let gs: Vec<Group> = avail.iter().filter_map(|k| groups[i][*k].clone()).collect();
            let mut negatives: Vec<&[StateFact]> = demo
                .steps
                .iter()
                .filter(|o| !o.same_decision(step))
                .map(|o| o.before.as_slice())
                .collect();
            negatives.push(&demo.final_state);
            let min = minimal(&gs, &negatives, op, world);
            chosen[i] = avail
                .iter()
                .copied()
                .filter(|k| {
                    groups[i][*k].as_ref().is_some_and(|g| {
                        min.iter()
                            .any(|m| m.subject == g.subject && m.attribute == g.attribute)
                    })
                })
                .collect();
        }
        // Rules of different decisions must also be disjoint as rules (the checks compare
        // conditions, not the demonstration): where two would overlap, both get the first
        // attribute on which their situations differ.
        loop {
            let mut changed = false;
            for a in 0..taught.len() {
                for b in (a + 1)..taught.len() {
                    let (i, j) = (taught[a], taught[b]);
                    if demo.steps[i].same_decision(&demo.steps[j]) {
                        continue;
                    }
                    let overlap =
                        chosen[i].iter().filter(|k| chosen[j].contains(k)).all(|k| {
                            match (&groups[i][*k], &groups[j][*k]) {
                                (Some(x), Some(y)) => x.compatible(y),
                                _ => true,
                            }
                        });
                    if !overlap {
                        continue;
                    }
                    let split = (0..keys.len()).find(|k| match (&groups[i][*k], &groups[j][*k]) {
                        (Some(x), Some(y)) => !x.compatible(y),
                        _ => false,
                    });
                    if let Some(k) = split {
                        for s in [i, j] {
                            if !chosen[s].contains(&k) {
                                chosen[s].push(k);
                                chosen[s].sort_unstable();
                                changed = true;
                            }
                        }
                    }
                }
            }
            if !changed {
                break;
            }
        }
    }
    let mut out = Vec::new();
    for (i, step) in demo.steps.iter().enumerate() {
        if !step.taught() {
            continue;
        }
        let situation: Vec<Condition> = match kind {
            RecorderKind::Relevant => chosen[i]
                .iter()
                .filter_map(|k| groups[i][*k].clone())
                .flat_map(|g| {
                    let (s, a) = (g.subject.clone(), g.attribute.clone());
                    g.literals
                        .into_iter()
                        .map(move |(cmp, _, e)| state_cond(&s, &a, cmp, e, op))
                })
                .collect(),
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
        let n = format!("{base_name}_{:02}", i + 1);
        let mut conds = head.clone();
        conds.extend(situation.iter().cloned());
        out.push(LearnedRule::new(
            canonical(RuleDecl {
                name: name(&n),
                kind: RuleKind::Action,
                salience: 10,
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
            if let Some((_, ParamValue::Position { .. })) =
                step.params.iter().find(|(p, _)| p == "target")
            {
                if let Some((_, v)) = step.params.iter().find(|(p, _)| p == "target") {
                    cc.push(state_cond("action", "target", CmpOp::Eq, v.expr(), op));
                }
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
    out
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
        let mut states: Vec<&[StateFact]> =
            self.steps.iter().map(|s| s.before.as_slice()).collect();
        states.push(&self.final_state);
        let keys = relevant_keys(&states, op);
        let label = |s: &[StateFact]| -> String {
            keys.iter()
                .filter_map(|k| {
                    let v = value_of(s, k)?;
                    let subject = match k.0.as_str() {
                        x if x == op.gripped => "?g".to_owned(),
                        x if x == op.target => "?t".to_owned(),
                        x => x.to_owned(),
                    };
                    let value = gen_value(v, op, world)
                        .map(|e| expr_text(&e))
                        .unwrap_or_else(|| "(other)".to_owned());
                    Some(format!("{subject}.{} = {value}", k.1))
                })
                .collect::<Vec<_>>()
                .join("\n")
        };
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
                let by = step.rule.as_deref().unwrap_or("taught");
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
}
