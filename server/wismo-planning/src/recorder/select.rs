//! Which literals each taught step's rule keeps: the demonstration cut into segments (the
//! grasp substrategy and the operation's own), per step the cheapest literals that fail in
//! the neighbouring steps' states, and the splits between rules that could both hold.

use super::*;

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

pub(super) fn holds_gripped(state: &[StateFact], op: &Operation) -> bool {
    state.iter().any(|f| {
        f.subject == "gripper"
            && f.attribute == "holding"
            && f.value == StateValue::sym(&op.gripped)
    })
}

pub(super) fn at_pre_of_gripped(state: &[StateFact], op: &Operation) -> bool {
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
pub(super) fn rank(l: &Lit, seg: Segment, op: &Operation) -> u32 {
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
pub(super) fn own_expr(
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
pub(super) fn candidates(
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
pub(super) fn cover(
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
pub(super) fn split_on(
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

/// The conditions the relevant recorder chooses for each taught step: per step the cheapest
/// literals that tell its situation from its neighbouring steps (the final state needs no
/// telling apart: the goal is checked before any rule), then, for every two rules of
/// different decisions that could still both hold, the cheapest attribute on which they
/// differ; and against the learned rules `context` that may fire in the same operation, a
/// literal that excludes each of them.
pub(super) fn relevant_literals(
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
