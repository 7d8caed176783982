//! Predictions: when no rule applies, the action that the most similar learned substrategy
//! would take, with its parameters filled in, and what following that substrategy changes.
//!
//! A learned rule belongs to a **substrategy**: the part of its name before the step number
//! (`grasp_peg` for `grasp_peg_03`, `mate_peg_hole` for `mate_peg_hole_07_params`). To predict,
//! each substrategy's rules are *relaxed* (their operator and class tests dropped, their
//! situation kept) and run on the question's state and operation, the substrategies tried in
//! order of similarity (same operator first, then the fewest class steps between the rules'
//! classes and the objects' classes). The first one whose action rule fires gives the
//! prediction. Following it *lifts* the whole substrategy: its class tests go up to the common
//! superclass of the old and the new objects' classes, and its operator test takes the new
//! operator in; the lifted rules replace the originals when the operator accepts the review.

use wismo_knowledge::{
    Action as RAction, BinOp, CmpOp, Condition, Effect, Expr, Item, Literal, RuleDecl, RuleKind,
    SourceFile, Term, load, print,
};
use wismo_robot::{Operation, World};

use crate::cycle::engine_at;
use crate::frames::frames_from_world;
use crate::learned::{LearnedRule, Library, substrategy_of};
use crate::recorder::canonical;
use crate::state::StateFact;
use crate::taught::{Chosen, Involved, ParamValue};
use crate::text::{name, span};

/// What the workbench would do where no rule applies.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// The predicted action with its parameters, relative to the operation's objects.
    pub chosen: Chosen,
    /// The substrategy it comes from (`grasp_peg`).
    pub substrategy: String,
    /// The learned action rule that would select it.
    pub rule: String,
    /// What following the substrategy changes in its rules.
    pub lift: Lift,
    /// The substrategy's steps from the predicted one on, as its rules order them: what the
    /// operator agrees to by following it.
    pub sequence: Vec<Chosen>,
}

/// How following a substrategy generalises its rules.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Lift {
    /// The operator added to the rules' operator test, if it was not allowed.
    pub operator: Option<String>,
    /// `?g`'s class: from, to (when the gripped object is not of the rules' class).
    pub gripped_class: Option<(String, String)>,
    /// `?t`'s class: from, to.
    pub target_class: Option<(String, String)>,
}

impl Lift {
    /// Whether the rules stay as they are.
    pub fn is_empty(&self) -> bool {
        self.operator.is_none() && self.gripped_class.is_none() && self.target_class.is_none()
    }
}

/// The operator word and the operators the rule's tests allow (`None`: any).
fn operators_of(decl: &RuleDecl) -> (Option<String>, Option<Vec<String>>) {
    let mut word = None;
    let mut var = None;
    for c in &decl.conditions {
        if let Condition::Operation { terms, .. } = c {
            match &terms[0] {
                Term::Lit(Literal::Sym(s), _) => word = Some(s.clone()),
                Term::Var(v) => var = Some(v.text.clone()),
                _ => {}
            }
        }
    }
    let mut allowed: Option<Vec<String>> = None;
    if let Some(v) = &var {
        for c in &decl.conditions {
            if let Condition::Test(_, e) = c
                && let Some(ops) = op_list(e, v)
            {
                allowed = Some(ops);
            }
        }
    }
    (word, allowed)
}

/// `?op == a or ?op == b …` as the list of operators.
fn op_list(e: &Expr, var: &str) -> Option<Vec<String>> {
    match e {
        Expr::Bin(BinOp::Or, a, b) => {
            let mut l = op_list(a, var)?;
            l.extend(op_list(b, var)?);
            Some(l)
        }
        Expr::Bin(BinOp::Cmp(CmpOp::Eq), a, b) => match (a.as_ref(), b.as_ref()) {
            (Expr::Var(v), Expr::Lit(Literal::Sym(s), _)) if v.text == var => Some(vec![s.clone()]),
            _ => None,
        },
        _ => None,
    }
}

fn is_op_test(c: &Condition, var: &str) -> bool {
    matches!(c, Condition::Test(_, e) if op_list(e, var).is_some())
}

fn op_test(var: &str, ops: &[String]) -> Condition {
    let eq = |o: &str| {
        Expr::Bin(
            BinOp::Cmp(CmpOp::Eq),
            Box::new(Expr::Var(name(var))),
            Box::new(Expr::Lit(Literal::Sym(o.to_owned()), span())),
        )
    };
    let mut it = ops.iter();
    let first = it.next().map(|o| eq(o)).unwrap_or_else(|| eq("none"));
    let e = it.fold(first, |acc, o| {
        Expr::Bin(BinOp::Or, Box::new(acc), Box::new(eq(o)))
    });
    Condition::Test(span(), e)
}

/// The class a rule tests `?<var>` for.
fn class_of(decl: &RuleDecl, var: &str) -> Option<String> {
    decl.conditions.iter().find_map(|c| match c {
        Condition::Isa { var: v, class } if v.text == var => Some(class.text.clone()),
        _ => None,
    })
}

/// The rule without its operator and class tests: its situation alone.
fn relaxed(decl: &RuleDecl) -> RuleDecl {
    let mut d = decl.clone();
    let var = op_var(&d);
    d.conditions.retain(|c| {
        !matches!(c, Condition::Isa { var: v, .. } if v.text == "g" || v.text == "t")
            && !is_op_test(c, &var)
    });
    for c in &mut d.conditions {
        if let Condition::Operation { terms, .. } = c {
            terms[0] = Term::Var(name(&var));
        }
    }
    d
}

/// The rule's operator variable, `op` unless it names another.
fn op_var(decl: &RuleDecl) -> String {
    decl.conditions
        .iter()
        .find_map(|c| match c {
            Condition::Operation {
                terms: [Term::Var(v), ..],
                ..
            } => Some(v.text.clone()),
            _ => None,
        })
        .unwrap_or_else(|| "op".to_owned())
}

/// The rule lifted: class tests raised, the operator let in.
pub(crate) fn lifted(decl: &RuleDecl, lift: &Lift) -> RuleDecl {
    let mut d = decl.clone();
    for c in &mut d.conditions {
        if let Condition::Isa { var, class } = c {
            let to = match var.text.as_str() {
                "g" => lift.gripped_class.as_ref(),
                "t" => lift.target_class.as_ref(),
                _ => None,
            };
            if let Some((_, to)) = to {
                class.text = to.clone();
            }
        }
    }
    if let Some(new) = &lift.operator {
        let (word, allowed) = operators_of(&d);
        let var = op_var(&d);
        let ops: Option<Vec<String>> = match (word, allowed) {
            (Some(w), _) => Some(vec![w, new.clone()]),
            (None, Some(mut l)) => {
                if !l.contains(new) {
                    l.push(new.clone());
                }
                Some(l)
            }
            // Any operator already.
            (None, None) => None,
        };
        if let Some(ops) = ops {
            d.conditions.retain(|c| !is_op_test(c, &var));
            let mut at = 0;
            for (i, c) in d.conditions.iter_mut().enumerate() {
                if let Condition::Operation { terms, .. } = c {
                    terms[0] = Term::Var(name(&var));
                    at = i + 1;
                }
            }
            d.conditions.insert(at, op_test(&var, &ops));
        }
    }
    canonical(d)
}

/// Class steps between an object's class and a rule's class: none when the object is of the
/// rule's class, else the steps up from both to their common ancestor.
fn class_distance(world: &World, object_class: &str, rule_class: &str) -> usize {
    let a = world.ancestors(object_class);
    if a.contains(&rule_class) {
        return 0;
    }
    let b = world.ancestors(rule_class);
    match a.iter().position(|c| b.contains(c)) {
        Some(i) => i + b.iter().position(|c| *c == a[i]).unwrap_or(b.len()),
        None => a.len() + b.len(),
    }
}

/// The most specific class both `a` and `b` belong to (their nearest common ancestor), if
/// they share one.
pub(crate) fn nearest_common_ancestor<'w>(world: &'w World, a: &str, b: &str) -> Option<&'w str> {
    let bb = world.ancestors(b);
    world.ancestors(a).into_iter().find(|c| bb.contains(c))
}

/// The class a rule's test of `class` is lifted to so that it also holds for an object of
/// class `own`: their nearest common ancestor (the root if nothing lower), or `class` itself
/// where they share none.
fn covering_class(world: &World, own: &str, class: &str) -> String {
    nearest_common_ancestor(world, own, class)
        .unwrap_or(class)
        .to_owned()
}

/// A parameter expression of a learned rule as the dialog states it.
pub(crate) fn param_of(e: &Expr) -> Option<ParamValue> {
    let role = |e: &Expr| match e {
        Expr::Var(v) if v.text == "g" => Some(Involved::Gripped),
        Expr::Var(v) if v.text == "t" => Some(Involved::Target),
        _ => None,
    };
    let number = |e: &Expr| match e {
        Expr::Lit(Literal::Float(x), _) => Some(*x),
        Expr::Lit(Literal::Int(i), _) => Some(*i as f64),
        Expr::Neg(_, a) => match a.as_ref() {
            Expr::Lit(Literal::Float(x), _) => Some(-*x),
            Expr::Lit(Literal::Int(i), _) => Some(-(*i as f64)),
            _ => None,
        },
        _ => None,
    };
    match e {
        Expr::Call(f, args) if f.text == "offset" && args.len() == 4 => {
            let ParamValue::Position { kind, of, .. } = param_of(&args[0])? else {
                return None;
            };
            Some(ParamValue::Position {
                kind,
                of,
                offset_m: [number(&args[1])?, number(&args[2])?, number(&args[3])?],
            })
        }
        Expr::Call(f, args) if args.len() == 1 => Some(ParamValue::Position {
            kind: f.text.clone(),
            of: role(&args[0])?,
            offset_m: [0.0; 3],
        }),
        Expr::Attr(v, a) => Some(ParamValue::Attribute {
            of: role(&Expr::Var(v.clone()))?,
            attribute: a.text.clone(),
            factor: 1.0,
        }),
        Expr::Bin(BinOp::Mul, k, a) => match (number(k), param_of(a)?) {
            (Some(f), ParamValue::Attribute { of, attribute, .. }) => Some(ParamValue::Attribute {
                of,
                attribute,
                factor: f,
            }),
            _ => None,
        },
        other => number(other).map(ParamValue::Number),
    }
}

fn params_of(decl: &RuleDecl) -> Vec<(String, ParamValue)> {
    decl.actions
        .iter()
        .filter_map(|a| match a {
            RAction::Param(n, e) => Some((n.text.clone(), param_of(e)?)),
            _ => None,
        })
        .collect()
}

fn action_of(decl: &RuleDecl) -> Option<String> {
    decl.actions.iter().find_map(|a| match a {
        RAction::Action(n) => Some(n.text.clone()),
        _ => None,
    })
}

/// The learned substrategies, each with its rules, in the library's order.
pub(crate) fn substrategies(library: &Library) -> Vec<(String, Vec<&LearnedRule>)> {
    let mut out: Vec<(String, Vec<&LearnedRule>)> = Vec::new();
    for r in library.rules() {
        let s = substrategy_of(r.name());
        match out.iter_mut().find(|(n, _)| *n == s) {
            Some((_, v)) => v.push(r),
            None => out.push((s, vec![r])),
        }
    }
    out
}

/// What following substrategy `rules` changes for `op`.
fn lift_for(world: &World, op: &Operation, rules: &[&LearnedRule]) -> Lift {
    let mut lift = Lift::default();
    let Some(first) = rules.iter().find(|r| r.decl.kind == RuleKind::Action) else {
        return lift;
    };
    let (word, allowed) = operators_of(&first.decl);
    let admitted = match (&word, &allowed) {
        (Some(w), _) => *w == op.operator,
        (None, Some(l)) => l.contains(&op.operator),
        (None, None) => true,
    };
    if !admitted {
        lift.operator = Some(op.operator.clone());
    }
    for (var, object, slot) in [
        ("g", &op.gripped, &mut lift.gripped_class),
        ("t", &op.target, &mut lift.target_class),
    ] {
        if let Some(class) = class_of(&first.decl, var)
            && !world.is_a(object, &class)
        {
            let own = world
                .object(object)
                .map(|o| o.class.clone())
                .unwrap_or_default();
            *slot = Some((class.clone(), covering_class(world, &own, &class)));
        }
    }
    lift
}

/// The similarity of a substrategy to the operation: lower is closer.
fn distance(world: &World, op: &Operation, rules: &[&LearnedRule]) -> (usize, usize) {
    let Some(first) = rules.first() else {
        return (usize::MAX, usize::MAX);
    };
    let (word, allowed) = operators_of(&first.decl);
    let same_op = match (&word, &allowed) {
        (Some(w), _) => *w == op.operator,
        (None, Some(l)) => l.contains(&op.operator),
        (None, None) => true,
    };
    let class = |var: &str, object: &str| {
        let own = world
            .object(object)
            .map(|o| o.class.clone())
            .unwrap_or_default();
        class_of(&first.decl, var).map_or(0, |c| class_distance(world, &own, &c))
    };
    (
        usize::from(!same_op),
        class("g", &op.gripped) + class("t", &op.target),
    )
}

/// One substrategy, relaxed and compiled for predictions.
struct Unit {
    sub: String,
    rules: Vec<LearnedRule>,
    decls: Vec<RuleDecl>,
    base: wismo_knowledge::RuleBase,
}

/// The learned substrategies of a library, relaxed and compiled once (until the rules
/// change), for the predictions of every question.
pub(crate) struct Predictor {
    frames: wismo_knowledge::Frames,
    units: Vec<Unit>,
}

impl Predictor {
    /// The predictor for `library` in `world` (`None` if the world's frames do not build).
    pub(crate) fn new(world: &World, library: &Library) -> Option<Predictor> {
        let frames = frames_from_world(world).ok()?;
        let mut units = Vec::new();
        for (sub, rules) in substrategies(library) {
            if !rules.iter().any(|r| r.decl.kind == RuleKind::Action) {
                continue;
            }
            let decls: Vec<RuleDecl> = rules
                .iter()
                .filter(|r| matches!(r.decl.kind, RuleKind::Action | RuleKind::Parameter))
                .map(|r| relaxed(&r.decl))
                .collect();
            let text = print(&SourceFile {
                items: decls.iter().cloned().map(Item::Rule).collect(),
            });
            let loaded = load(&[("predict", text.as_str())]);
            if !loaded.diagnostics.is_empty() {
                continue;
            }
            units.push(Unit {
                sub,
                rules: rules.into_iter().cloned().collect(),
                decls,
                base: loaded.rules,
            });
        }
        Some(Predictor { frames, units })
    }

    /// The prediction for a question about `op` in `state`, or `None` when no substrategy's
    /// situation matches.
    pub(crate) fn predict(
        &self,
        world: &World,
        op: &Operation,
        state: &[StateFact],
    ) -> Option<Prediction> {
        let mut order: Vec<(usize, (usize, usize))> = self
            .units
            .iter()
            .enumerate()
            .map(|(i, u)| {
                let refs: Vec<&LearnedRule> = u.rules.iter().collect();
                (i, distance(world, op, &refs))
            })
            .collect();
        // A stable sort keeps the library's order among equally similar substrategies.
        order.sort_by_key(|(_, d)| *d);
        order
            .into_iter()
            .find_map(|(i, _)| self.try_unit(&self.units[i], world, op, state))
    }

    fn try_unit(
        &self,
        unit: &Unit,
        world: &World,
        op: &Operation,
        state: &[StateFact],
    ) -> Option<Prediction> {
        let (sub, decls, frames) = (&unit.sub, &unit.decls, &self.frames);
        let rules: Vec<&LearnedRule> = unit.rules.iter().collect();
        let mut e = engine_at(&unit.base, frames, op, state);
        let Ok(Some(fired)) = e.fire_next_of(&[RuleKind::Action]) else {
            return None;
        };
        let rule = e.rule_name(fired.rule).to_owned();
        let Some(Effect::Action { action }) = fired.effects.first() else {
            return None;
        };
        let action = e.symbols().name(*action).to_owned();
        let t = e.sym(&action);
        e.set_state("action", "type", t);
        let mut params: Vec<(String, ParamValue)> = Vec::new();
        while let Ok(Some(f)) = e.fire_next_of(&[RuleKind::Parameter]) {
            let pname = e.rule_name(f.rule).to_owned();
            let Some(decl) = decls.iter().find(|d| d.name.text == pname) else {
                continue;
            };
            for (n, v) in params_of(decl) {
                if !params.iter().any(|(m, _)| *m == n) {
                    params.push((n, v));
                }
            }
        }
        // The sequence: the substrategy's action rules in step order from the predicted one.
        let mut actions: Vec<&LearnedRule> = rules
            .iter()
            .copied()
            .filter(|r| r.decl.kind == RuleKind::Action)
            .collect();
        actions.sort_by(|a, b| a.name().cmp(b.name()));
        let from = actions.iter().position(|r| r.name() == rule).unwrap_or(0);
        let sequence = actions[from..]
            .iter()
            .filter_map(|r| {
                let action = action_of(&r.decl)?;
                let params = rules
                    .iter()
                    .find(|p| p.name() == format!("{}_params", r.name()))
                    .map(|p| params_of(&p.decl))
                    .unwrap_or_default();
                Some(Chosen { action, params })
            })
            .collect();
        Some(Prediction {
            chosen: Chosen { action, params },
            substrategy: sub.clone(),
            rule,
            lift: lift_for(world, op, &rules),
            sequence,
        })
    }
}

/// The substrategy's rules lifted for `op` (see [`Prediction::lift`]).
pub(crate) fn lifted_substrategy(library: &Library, sub: &str, lift: &Lift) -> Vec<LearnedRule> {
    library
        .rules()
        .iter()
        .filter(|r| substrategy_of(r.name()) == sub)
        .map(|r| LearnedRule {
            decl: lifted(&r.decl, lift),
            provenance: r.provenance.clone(),
            enabled: r.enabled,
        })
        .collect()
}

/// Whether `decl` may fire in operation `op` (operator and classes; the situation aside).
pub(crate) fn admits(world: &World, decl: &RuleDecl, op: &Operation) -> bool {
    let (word, allowed) = operators_of(decl);
    let op_ok = match (&word, &allowed) {
        (Some(w), _) => *w == op.operator,
        (None, Some(l)) => l.contains(&op.operator),
        (None, None) => true,
    };
    op_ok
        && ["g", "t"].iter().all(|v| {
            class_of(decl, v).is_none_or(|c| {
                let object = if *v == "g" { &op.gripped } else { &op.target };
                world.is_a(object, &c)
            })
        })
}

/// Whether the goal of `op`'s operator (its declaration) holds in `state`.
pub(crate) fn goal_holds_in(
    operator: Option<&wismo_knowledge::Operator>,
    op: &Operation,
    state: &[StateFact],
) -> bool {
    use wismo_knowledge::Want;
    let Some(o) = operator else {
        return false;
    };
    let name_of = |r| crate::operators::role_name(op, r);
    o.goal.iter().all(|g| {
        let Some(f) = state
            .iter()
            .find(|f| f.subject == name_of(&g.subject) && f.attribute == g.attribute)
        else {
            return false;
        };
        match &g.value {
            Want::Symbol(s) => f.value == crate::state::StateValue::sym(s),
            Want::Object(r) => f.value == crate::state::StateValue::sym(name_of(r)),
            Want::Position(kind, r) => {
                f.value
                    == crate::state::StateValue::Pos {
                        kind: kind.to_owned(),
                        object: name_of(r).to_owned(),
                        offset_m: [0.0; 3],
                    }
            }
        }
    })
}
