//! Explanations: a firing's rule, bindings and matched facts as text, an effect as text, and
//! `why_not`, which tells the first condition of a rule no partial match gets past.

use crate::expr::FACT_SLOT;

use super::{Effect, Engine, EngineError, Explanation, FactId, Firing, NONE, NodeKind, WhyNot};

impl Engine {
    /// Name of a rule by index.
    pub fn rule_name(&self, rule: usize) -> &str {
        self.st.rules.get(rule).map_or("?", |r| r.name.as_str())
    }

    pub(super) fn rule_index(&self, name: &str) -> Result<usize, EngineError> {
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

    pub(super) fn bindings_of(
        &self,
        rule: usize,
        facts: &[Option<FactId>],
    ) -> Vec<(String, String)> {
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
}
