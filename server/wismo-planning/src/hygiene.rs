//! Rule-base hygiene: before a learned rule is accepted it is compared with the rule base for
//! conflict (the same situation, a different action), redundancy (an equivalent rule exists),
//! subsumption (one rule is a special case of the other) and merge candidates (equal but for
//! the class of one object); and a substrategy is shown as a graph of states and actions.
//!
//! The comparison works on a normal form of a rule's left-hand side: the operator, the class
//! of `?g` and `?t`, and per `state`/`sensor` attribute either `== v` or a set of `!= v`.
//! Conditions outside that form (`not`, patterns, tests other than on the operator) make the
//! rule *open*: it may overlap anything, so a conflict with it is reported as possible, and it
//! never takes part in subsumption or merging.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use wismo_knowledge::{
    Action as RAction, BinOp, CmpOp, Condition, Expr, Literal, RuleDecl, RuleKind, Term,
};

use crate::text::{expr_text, operation_roles, rule_text};

/// What a check found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum FindingKind {
    /// The same situation can select a different action (or parameter value, or state value).
    Conflict,
    /// Like `Conflict`, but one rule has conditions the check cannot compare: it may overlap.
    PossibleConflict,
    /// An equivalent rule exists: the new one is not needed.
    Redundant,
    /// The existing rule is more general and does the same: the new one is not needed.
    Subsumed,
    /// The new rule is more general and does the same: it replaces the existing one.
    Subsumes,
    /// Equal but for the class of one object: both can become one rule at a common superclass.
    Mergeable,
    /// A learned classification that overrides a hand-written one in the same situation.
    Overrides,
}

impl FindingKind {
    /// Name for the workbench.
    pub fn name(self) -> &'static str {
        match self {
            FindingKind::Conflict => "conflict",
            FindingKind::PossibleConflict => "possible_conflict",
            FindingKind::Redundant => "redundant",
            FindingKind::Subsumed => "subsumed",
            FindingKind::Subsumes => "subsumes",
            FindingKind::Mergeable => "mergeable",
            FindingKind::Overrides => "overrides",
        }
    }
}

/// One finding about a new rule and a rule already in the rule base (or another new rule).
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// What was found.
    pub kind: FindingKind,
    /// The new rule.
    pub new_rule: String,
    /// The other rule.
    pub existing_rule: String,
    /// The new rule's text.
    pub new_text: String,
    /// The other rule's text.
    pub existing_text: String,
    /// Whether the other rule is a learned one (else hand-written, or another new rule).
    pub existing_learned: bool,
    /// For `Mergeable`: the class both become; otherwise empty.
    pub merged_class: Option<(String, String)>,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: new rule `{}` and `{}`",
            self.kind.name(),
            self.new_rule,
            self.existing_rule
        )?;
        writeln!(f, "--- new")?;
        write!(f, "{}", self.new_text)?;
        writeln!(f, "--- existing")?;
        write!(f, "{}", self.existing_text)
    }
}

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Lit {
    Eq(String),
    Ne(BTreeSet<String>),
}

#[derive(Clone, Debug)]
struct Situation {
    kind: RuleKind,
    operator: Option<String>,
    op_allowed: Option<BTreeSet<String>>,
    op_excluded: BTreeSet<String>,
    classes: [Option<String>; 2],
    facts: BTreeMap<(String, String), Lit>,
    open: bool,
    effects: BTreeMap<String, String>,
}

/// Renames `?x` to `?g`/`?t` by the roles the operation condition gives.
fn rename(text: &str, roles: &BTreeMap<String, &'static str>) -> (String, bool) {
    let mut out = String::new();
    let mut unknown = false;
    let mut chars = text.char_indices().peekable();
    while let Some((_, c)) = chars.next() {
        if c == '?' {
            let mut v = String::new();
            while let Some((_, d)) = chars.peek() {
                if d.is_ascii_alphanumeric() || *d == '_' {
                    v.push(*d);
                    chars.next();
                } else {
                    break;
                }
            }
            match roles.get(&v) {
                Some(r) => {
                    out.push('?');
                    out.push_str(r);
                }
                None => {
                    unknown = true;
                    out.push('?');
                    out.push_str(&v);
                }
            }
        } else {
            out.push(c);
        }
    }
    (out, unknown)
}

fn op_test(e: &Expr, op_var: &str, s: &mut Situation) -> bool {
    match e {
        Expr::Bin(BinOp::And, a, b) => op_test(a, op_var, s) && op_test(b, op_var, s),
        Expr::Bin(BinOp::Cmp(cmp), a, b) => {
            let (Expr::Var(v), Expr::Lit(Literal::Sym(x), _)) = (a.as_ref(), b.as_ref()) else {
                return false;
            };
            if v.text != op_var {
                return false;
            }
            match cmp {
                CmpOp::Ne => {
                    s.op_excluded.insert(x.clone());
                    true
                }
                CmpOp::Eq => {
                    s.op_allowed
                        .get_or_insert_with(BTreeSet::new)
                        .insert(x.clone());
                    true
                }
                _ => false,
            }
        }
        Expr::Bin(BinOp::Or, a, b) => {
            // Only `?op == a or ?op == b`.
            let mut t = s.clone();
            t.op_allowed = Some(BTreeSet::new());
            let ok = op_test(a, op_var, &mut t) && op_test(b, op_var, &mut t);
            if ok && t.op_excluded == s.op_excluded {
                let allowed = t.op_allowed.unwrap_or_default();
                s.op_allowed = Some(match &s.op_allowed {
                    Some(prev) => prev.intersection(&allowed).cloned().collect(),
                    None => allowed,
                });
            }
            ok && t.op_excluded == s.op_excluded
        }
        _ => false,
    }
}

fn situation(r: &RuleDecl) -> Situation {
    let operation = operation_roles(r);
    let roles = operation.roles;
    let op_var = operation.operator_var.unwrap_or_default();
    let mut s = Situation {
        kind: r.kind,
        operator: operation.operator,
        op_allowed: None,
        op_excluded: BTreeSet::new(),
        classes: [None, None],
        facts: BTreeMap::new(),
        open: !operation.has_operation,
        effects: BTreeMap::new(),
    };
    for c in &r.conditions {
        match c {
            Condition::Operation { .. } => {}
            Condition::Isa { var, class } => match roles.get(&var.text) {
                Some(&"g") => s.classes[0] = Some(class.text.clone()),
                Some(_) => s.classes[1] = Some(class.text.clone()),
                None => s.open = true,
            },
            Condition::State(t) => {
                let subject = match &t.object {
                    Term::Var(v) => match roles.get(&v.text) {
                        Some(r) => format!("?{r}"),
                        None => {
                            s.open = true;
                            continue;
                        }
                    },
                    Term::Lit(Literal::Sym(x), _) => x.clone(),
                    _ => {
                        s.open = true;
                        continue;
                    }
                };
                add_fact(
                    &mut s,
                    (subject, t.attribute.text.clone()),
                    t.op,
                    &t.value,
                    &roles,
                );
            }
            Condition::Sensor {
                name, op, value, ..
            } => add_fact(
                &mut s,
                ("sensor".into(), name.text.clone()),
                *op,
                value,
                &roles,
            ),
            Condition::Test(_, e) if !op_var.is_empty() => {
                let mut t = s.clone();
                if op_test(e, &op_var, &mut t) {
                    s = t;
                } else {
                    s.open = true;
                }
            }
            _ => s.open = true,
        }
    }
    for a in &r.actions {
        let (key, value) = match a {
            RAction::Action(n) => ("action".to_owned(), n.text.clone()),
            RAction::Param(n, e) => (format!("param {}", n.text), rename(&expr_text(e), &roles).0),
            RAction::Set(t, attr, e) => {
                let subject = match t {
                    Term::Var(v) => format!("?{}", roles.get(&v.text).copied().unwrap_or("?")),
                    Term::Lit(l, _) => match l {
                        Literal::Sym(x) => x.clone(),
                        _ => "?".into(),
                    },
                    Term::Any(_) => "_".into(),
                };
                (
                    format!("set {subject}.{}", attr.text),
                    rename(&expr_text(e), &roles).0,
                )
            }
            other => (format!("{other:?}"), String::new()),
        };
        s.effects.insert(key, value);
    }
    s
}

fn add_fact(
    s: &mut Situation,
    key: (String, String),
    op: CmpOp,
    value: &Expr,
    roles: &BTreeMap<String, &'static str>,
) {
    let (text, unknown) = rename(&expr_text(value), roles);
    if unknown {
        s.open = true;
        return;
    }
    match op {
        CmpOp::Eq => {
            if let Some(Lit::Eq(prev)) = s.facts.get(&key)
                && *prev != text
            {
                // Unsatisfiable; keep it as it is (it never fires).
                s.open = true;
            }
            s.facts.insert(key, Lit::Eq(text));
        }
        CmpOp::Ne => match s
            .facts
            .entry(key)
            .or_insert_with(|| Lit::Ne(BTreeSet::new()))
        {
            Lit::Ne(set) => {
                set.insert(text);
            }
            Lit::Eq(_) => {}
        },
        _ => s.open = true,
    }
}

fn lit_compatible(a: &Lit, b: &Lit) -> bool {
    match (a, b) {
        (Lit::Eq(x), Lit::Eq(y)) => x == y,
        (Lit::Eq(x), Lit::Ne(s)) | (Lit::Ne(s), Lit::Eq(x)) => !s.contains(x),
        (Lit::Ne(_), Lit::Ne(_)) => true,
    }
}

/// Whether `specific` implies `general`.
fn lit_implies(specific: &Lit, general: &Lit) -> bool {
    match (specific, general) {
        (Lit::Eq(x), Lit::Eq(y)) => x == y,
        (Lit::Eq(x), Lit::Ne(s)) => !s.contains(x),
        (Lit::Ne(a), Lit::Ne(b)) => b.is_subset(a),
        (Lit::Ne(_), Lit::Eq(_)) => false,
    }
}

fn operator_compatible(a: &Situation, b: &Situation) -> bool {
    let allows = |s: &Situation, op: &str| {
        !s.op_excluded.contains(op) && s.op_allowed.as_ref().is_none_or(|set| set.contains(op))
    };
    match (&a.operator, &b.operator) {
        (Some(x), Some(y)) => x == y,
        (Some(x), None) => allows(b, x),
        (None, Some(y)) => allows(a, y),
        (None, None) => true,
    }
}

struct Ctx<'a> {
    is_subclass: &'a dyn Fn(&str, &str) -> bool,
}

impl Ctx<'_> {
    fn classes_compatible(&self, a: &Situation, b: &Situation) -> bool {
        (0..2).all(|i| match (&a.classes[i], &b.classes[i]) {
            (Some(x), Some(y)) => (self.is_subclass)(x, y) || (self.is_subclass)(y, x),
            _ => true,
        })
    }

    fn overlaps(&self, a: &Situation, b: &Situation) -> bool {
        operator_compatible(a, b)
            && self.classes_compatible(a, b)
            && a.facts
                .iter()
                .all(|(k, la)| b.facts.get(k).is_none_or(|lb| lit_compatible(la, lb)))
    }

    /// `general` matches every situation `specific` matches.
    fn subsumes(&self, general: &Situation, specific: &Situation) -> bool {
        if general.open || specific.open || general.kind != specific.kind {
            return false;
        }
        let op_ok = match (&general.operator, &specific.operator) {
            (None, _) => general.op_excluded.is_empty() && general.op_allowed.is_none(),
            (Some(x), Some(y)) => x == y,
            (Some(_), None) => false,
        };
        op_ok
            && (0..2).all(|i| match (&general.classes[i], &specific.classes[i]) {
                (None, _) => true,
                (Some(g), Some(s)) => (self.is_subclass)(s, g),
                (Some(_), None) => false,
            })
            && general
                .facts
                .iter()
                .all(|(k, lg)| specific.facts.get(k).is_some_and(|ls| lit_implies(ls, lg)))
    }
}

/// Whether two effect maps disagree on something both set.
fn effects_differ(a: &Situation, b: &Situation) -> bool {
    if a.kind == RuleKind::Action {
        return a.effects != b.effects;
    }
    a.effects
        .iter()
        .any(|(k, v)| b.effects.get(k).is_some_and(|w| w != v))
}

/// A rule already in the rule base, for [`check_rules`].
pub struct Existing<'a> {
    /// The rule.
    pub decl: &'a RuleDecl,
    /// Whether it is a learned rule (else hand-written).
    pub learned: bool,
}

/// Checks new rules against existing ones and against each other. `is_subclass(c, a)` says
/// whether class `c` is `a` or one of its subclasses; `common(c1, c2)` names the most specific
/// common superclass that may be used for a merge (none: do not merge). Findings are sorted:
/// by new rule (in the order given), then kind, then the other rule's name.
pub fn check_rules(
    new: &[&RuleDecl],
    existing: &[Existing<'_>],
    is_subclass: &dyn Fn(&str, &str) -> bool,
    common: &dyn Fn(&str, &str) -> Option<String>,
) -> Vec<Finding> {
    let ctx = Ctx { is_subclass };
    let new_s: Vec<Situation> = new.iter().map(|r| situation(r)).collect();
    let mut out = Vec::new();
    for (i, (n, ns)) in new.iter().zip(&new_s).enumerate() {
        let mut found = Vec::new();
        let others = existing.iter().map(|e| (e.decl, e.learned, false)).chain(
            new.iter()
                .enumerate()
                .filter(|(j, _)| *j > i)
                .map(|(_, d)| (*d, true, true)),
        );
        for (e, learned, is_new) in others {
            if e.name.text == n.name.text && !is_new {
                continue;
            }
            let es = situation(e);
            if es.kind != ns.kind {
                continue;
            }
            let finding = |kind: FindingKind, merged_class: Option<(String, String)>| Finding {
                kind,
                new_rule: n.name.text.clone(),
                existing_rule: e.name.text.clone(),
                new_text: rule_text(n),
                existing_text: rule_text(e),
                existing_learned: learned,
                merged_class,
            };
            let same_effects = ns.effects == es.effects;
            if same_effects && ctx.subsumes(&es, ns) && ctx.subsumes(ns, &es) {
                found.push(finding(FindingKind::Redundant, None));
            } else if same_effects && ctx.subsumes(&es, ns) {
                found.push(finding(FindingKind::Subsumed, None));
            } else if same_effects && ctx.subsumes(ns, &es) {
                found.push(finding(FindingKind::Subsumes, None));
            } else if ctx.overlaps(ns, &es)
                && effects_differ(ns, &es)
                && !(ns.kind == RuleKind::Action && n.salience != e.salience)
            {
                // Action rules of different salience are ordered, not in conflict: where both
                // apply, the higher one is selected (an operator's own steps before a grasp
                // shared by every operator).
                let kind = if matches!(ns.kind, RuleKind::Classify | RuleKind::Update) && !learned {
                    FindingKind::Overrides
                } else if ns.open || es.open {
                    FindingKind::PossibleConflict
                } else {
                    FindingKind::Conflict
                };
                found.push(finding(kind, None));
            } else if same_effects
                && !ns.open
                && !es.open
                && learned
                && ns.operator == es.operator
                && ns.facts == es.facts
            {
                // Equal but for one class.
                let diff: Vec<usize> = (0..2)
                    .filter(|k| ns.classes[*k] != es.classes[*k])
                    .collect();
                if let [k] = diff[..]
                    && let (Some(a), Some(b)) = (&ns.classes[k], &es.classes[k])
                    && let Some(c) = common(a, b)
                {
                    let role = if k == 0 { "g" } else { "t" };
                    found.push(finding(FindingKind::Mergeable, Some((role.into(), c))));
                }
            }
        }
        found.sort_by(|a, b| {
            a.kind
                .cmp(&b.kind)
                .then_with(|| a.existing_rule.cmp(&b.existing_rule))
        });
        out.extend(found);
    }
    out
}

/// A node of a substrategy graph: a situation (the generalised state).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GraphNode {
    /// Stable id (`s0`, `s1`, …, in order of first visit).
    pub id: String,
    /// The situation, one `subject.attribute = value` per line; `goal` for the goal.
    pub label: String,
}

/// An edge: the action taken in a situation and where it led.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GraphEdge {
    /// From node id.
    pub from: String,
    /// To node id.
    pub to: String,
    /// The action with its parameters, and the rule that chose it (or `taught`).
    pub label: String,
}

/// A substrategy as a graph of situations and actions.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Graph {
    /// Nodes in order of first visit.
    pub nodes: Vec<GraphNode>,
    /// Edges in order of execution (repeated transitions appear once).
    pub edges: Vec<GraphEdge>,
}

impl Graph {
    /// Graphviz DOT text.
    pub fn dot(&self, title: &str) -> String {
        let esc = |s: &str| {
            s.replace('\\', "\\\\")
                .replace('"', "\\\"")
                .replace('\n', "\\n")
        };
        let mut out = format!(
            "digraph \"{}\" {{\n  rankdir=TB;\n  node [shape=box, fontname=\"monospace\"];\n",
            esc(title)
        );
        for n in &self.nodes {
            let _ = writeln!(out, "  {} [label=\"{}\"];", n.id, esc(&n.label));
        }
        for e in &self.edges {
            let _ = writeln!(
                out,
                "  {} -> {} [label=\"{}\"];",
                e.from,
                e.to,
                esc(&e.label)
            );
        }
        out.push_str("}\n");
        out
    }

    pub(crate) fn node(&mut self, label: String) -> String {
        if let Some(n) = self.nodes.iter().find(|n| n.label == label) {
            return n.id.clone();
        }
        let id = format!("s{}", self.nodes.len());
        self.nodes.push(GraphNode {
            id: id.clone(),
            label,
        });
        id
    }

    pub(crate) fn edge(&mut self, from: String, to: String, label: String) {
        let e = GraphEdge { from, to, label };
        if !self.edges.contains(&e) {
            self.edges.push(e);
        }
    }
}
