//! The agenda: activations grouped by tier, salience and specificity, newest first within a
//! group (CLIPS's depth strategy); firing the next activation (of some rule kinds, or past some
//! rules), and the agenda as a person reads it — every waiting activation in firing order, with
//! the keys of that order and the facts it matched.

use std::cmp::Reverse;

use crate::eval::{self, EvalError};
use crate::expr::RExpr;
use crate::resolve::{RAction, Tier};
use crate::syntax::RuleKind;
use crate::value::Value;

use super::{Effect, Engine, EngineError, FactId, Firing, MatchEnv, NONE, Specificity};

/// One waiting activation of the agenda.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Activation {
    /// Index of the rule in the rule base (as in [`super::Firing::rule`]).
    pub rule: usize,
    /// The rule's name.
    pub name: String,
    /// The rule's kind.
    pub kind: RuleKind,
    /// The rule's tier (learned above hand-written).
    pub tier: Tier,
    /// The rule's salience.
    pub salience: i64,
    /// How specific the rule is.
    pub specificity: Specificity,
    /// Among activations of equal tier, salience and specificity, the rank by age: 0 is the
    /// most recently created, which fires first (CLIPS's *depth* strategy).
    pub recency: usize,
    /// The facts matched by the positive conditions, in condition order (`None` for
    /// `not`/`test` conditions), as in [`super::Firing::facts`]: with the rule, the
    /// activation's identity.
    pub facts: Vec<Option<FactId>>,
}

impl Engine {
    pub(super) fn add_activation(&mut self, rule: u32, tok: u32) {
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

    /// Number of activations on the agenda.
    pub fn agenda_len(&self) -> usize {
        self.agenda_live
    }

    /// Drops the dead entries of the agenda (activations whose token died or fired). The
    /// phases of the cycle fire past dead entries without popping them, so without this the
    /// stacks grow with every retraction and every reader of the whole agenda (the agenda
    /// view) pays for them. Keeps the order of the live ones; amortised O(1) per activation.
    pub(super) fn compact_agenda(&mut self) {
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

    pub(super) fn is_activation(&self, entry: &(u32, u32)) -> bool {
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

    pub(super) fn token_rule(&self, tok: u32) -> u32 {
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

    pub(super) fn fire_entry(&mut self, tok: u32) -> Result<Option<Firing>, EngineError> {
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

    pub(super) fn token_recency(&self, mut tok: u32) -> u32 {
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

    /// Every waiting activation, in firing order: what [`Engine::fire_next`] would fire, one
    /// after another, if nothing changed working memory in between.
    pub fn activations(&self) -> Vec<Activation> {
        let mut out = Vec::with_capacity(self.agenda_live);
        for stack in self.agenda.values() {
            let live = stack.iter().rev().filter(|e| self.is_activation(e));
            for (recency, e) in live.enumerate() {
                let rule = self.token_rule(e.0) as usize;
                let r = &self.st.rules[rule];
                let facts = (0..r.conds.len() as u16)
                    .map(|c| {
                        let f = self.token_fact(e.0, c);
                        (f != NONE).then_some(f)
                    })
                    .collect();
                out.push(Activation {
                    rule,
                    name: r.name.clone(),
                    kind: r.kind,
                    tier: r.tier,
                    salience: r.salience,
                    specificity: self.st.specificity[rule],
                    recency,
                    facts,
                });
            }
        }
        out
    }

    /// The rule (by index) whose activation [`Engine::fire_next_of_except`] would fire next
    /// for these kinds and held-back rules, without firing it: one look down the agenda, as
    /// the firing itself takes.
    pub fn next_rule_of_except(
        &self,
        kinds: &[RuleKind],
        held_back: &dyn Fn(usize) -> bool,
    ) -> Option<usize> {
        for stack in self.agenda.values() {
            for e in stack.iter().rev() {
                let rule = self.token_rule(e.0) as usize;
                if self.is_activation(e)
                    && kinds.contains(&self.st.rules[rule].kind)
                    && !held_back(rule)
                {
                    return Some(rule);
                }
            }
        }
        None
    }
}
