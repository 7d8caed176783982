//! The agenda as a person reads it: every waiting activation in the order the engine will
//! fire it, with the keys of that order (tier, salience, specificity, recency) and the facts
//! it matched. A read-only view; it changes nothing and costs one pass over the agenda.

use super::{Engine, FactId, NONE, RuleKind, Specificity, Tier};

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
