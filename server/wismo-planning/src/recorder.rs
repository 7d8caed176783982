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
    Action as RAction, CmpOp, Condition, Expr, Item, Literal, RuleDecl, RuleKind, SourceFile,
    StateTest, Term, parse, print,
};
use wismo_robot::{Operation, World};

use crate::learned::{LearnedRule, Provenance};
use crate::operators::GRASP_PREFIX;
use crate::state::{StateFact, StateValue};
use crate::taught::{Involved, ParamValue};
use crate::text::{expr_text, name, num, span};

mod graph;
mod lits;
mod select;
mod unseen;

pub(crate) use lits::{Lit, canonical, decision_text, rule_lits};
pub(crate) use select::ContextRule;
pub use unseen::Unseen;
pub(crate) use unseen::unseen_situations;

use lits::*;
use select::*;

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
