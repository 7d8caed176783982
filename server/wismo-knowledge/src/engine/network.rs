//! The compiled match network: the engine built from a rule base and frames — alpha memories
//! (constant tests, hashed dispatch on one slot, their hash and ordered indexes) shared between
//! rules, and per rule a chain of join, negative and test nodes ending in a terminal — and its
//! text dump for tests.

use std::cmp::Reverse;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;

use crate::expr::{FACT_SLOT, RExpr};
use crate::frames::Frames;
use crate::resolve::{Pred, RCond, RPattern, RuleBase, SlotTest, TemplateId};
use crate::syntax::CmpOp;
use crate::value::Value;

use super::{
    Alpha, BetaTest, Buckets, Engine, LeftMemory, NONE, Node, NodeKind, Specificity, Static,
    attr_to_value,
};

impl Engine {
    /// Compiles a rule base against a frame model and resets working memory (see [`Engine::reset`]).
    pub fn new(rules: &RuleBase, frames: &Frames) -> Engine {
        let mut symbols = rules.symbols.clone();
        let mut attrs = HashMap::new();
        let mut subclass = HashSet::new();
        for c in frames.classes() {
            let cs = symbols.intern(&c.name);
            for a in frames.ancestors(&c.name) {
                let a = symbols.intern(a);
                subclass.insert((cs, a));
            }
        }
        let mut object_facts = Vec::new();
        for inst in frames.instances() {
            let name = symbols.intern(&inst.name);
            for (k, v) in frames.attributes(&inst.name) {
                let k = symbols.intern(&k);
                let v = attr_to_value(&v, &mut symbols);
                attrs.insert((name, k), v);
            }
            let class = Value::Sym(symbols.intern(&inst.class));
            let part_of = inst
                .part_of
                .as_ref()
                .map_or(Value::Nil, |p| Value::Sym(symbols.intern(p)));
            object_facts.push(vec![Value::Sym(name), class, part_of]);
        }
        let mut eng = Engine {
            st: Static {
                symbols,
                templates: rules.templates.clone(),
                functions: rules.functions.clone(),
                rules: rules.rules.clone(),
                specificity: rules
                    .rules
                    .iter()
                    .map(|r| Specificity {
                        class_depth: r
                            .classes
                            .iter()
                            .map(|c| frames.ancestors(c).count().max(1) as u32)
                            .sum(),
                        conditions: r.cond_text.len() as u32,
                    })
                    .collect(),
                attrs,
                subclass,
            },
            initial: rules.facts.clone(),
            object_facts,
            facts: Vec::new(),
            dup: HashMap::default(),
            scratch_alphas: Vec::new(),
            scratch_toks: Vec::new(),
            scratch_stack: Vec::new(),
            state_index: HashMap::new(),
            alphas: Vec::new(),
            alpha_key: HashMap::new(),
            dispatch: Vec::new(),
            nodes: Vec::new(),
            rule_nodes: Vec::new(),
            rule_roots: Vec::new(),
            tokens: Vec::new(),
            tok_facts: Vec::new(),
            stride: 1,
            free: Vec::new(),
            agenda: BTreeMap::new(),
            agenda_live: 0,
            agenda_pushed: 0,
            seq: 0,
            fired: 0,
        };
        eng.compile();
        eng.reset();
        eng
    }

    /// Compiles a rule base with the frames declared in its own files.
    pub fn from_rule_base(rules: &RuleBase) -> Engine {
        Engine::new(rules, &rules.frames)
    }

    pub(super) fn compile(&mut self) {
        let rules = std::mem::take(&mut self.st.rules);
        self.stride = rules
            .iter()
            .map(|r| r.conds.len())
            .max()
            .unwrap_or(0)
            .max(1);
        for (ri, rule) in rules.iter().enumerate() {
            let first = self.nodes.len() as u32;
            for (pos, cond) in rule.conds.iter().enumerate() {
                let terminal = pos + 1 == rule.conds.len();
                let node = match cond {
                    RCond::Pattern(RPattern {
                        template,
                        negated,
                        alpha,
                        beta,
                    }) => {
                        let a = self.alpha_for(*template, alpha, &rule.cond_text[pos]);
                        // The hashed join: every equality test against an earlier condition.
                        let mut slots = Vec::new();
                        let mut locs = Vec::new();
                        for t in beta {
                            if let Pred::Eq(RExpr::Var(loc)) = &t.pred
                                && (loc.cond as usize) < pos
                                && loc.slot != FACT_SLOT
                            {
                                slots.push(t.slot);
                                locs.push(*loc);
                            }
                        }
                        let join = if slots.is_empty() {
                            None
                        } else {
                            Some((self.alpha_index(a, slots), locs))
                        };
                        let tests: Vec<BetaTest> = beta
                            .iter()
                            .map(|t| BetaTest::compile(t, pos as u16))
                            .collect();
                        let ordered = match tests.as_slice() {
                            [BetaTest::Cmp { op, slot, var }]
                                if *negated
                                    && join.is_none()
                                    && matches!(
                                        op,
                                        CmpOp::Lt | CmpOp::Le | CmpOp::Gt | CmpOp::Ge
                                    ) =>
                            {
                                Some((self.alpha_ordered(a, *slot), *op, *var))
                            }
                            _ => None,
                        };
                        Node {
                            rule: ri as u32,
                            pos: pos as u16,
                            kind: if *negated {
                                NodeKind::Negative
                            } else {
                                NodeKind::Positive
                            },
                            alpha: a,
                            join,
                            ordered,
                            tests,
                            test_expr: None,
                            left: LeftMemory::default(),
                            terminal,
                        }
                    }
                    RCond::Test(e) => Node {
                        rule: ri as u32,
                        pos: pos as u16,
                        kind: NodeKind::Test,
                        alpha: NONE,
                        join: None,
                        ordered: None,
                        tests: Vec::new(),
                        test_expr: Some(e.clone()),
                        left: LeftMemory::default(),
                        terminal,
                    },
                };
                let id = self.nodes.len() as u32;
                if node.alpha != NONE {
                    self.alphas[node.alpha as usize].subscribers.push(id);
                }
                self.nodes.push(node);
            }
            self.rule_nodes.push((first, self.nodes.len() as u32));
        }
        // Deepest node of a rule first, so that a fact joining with itself at two conditions
        // of one rule produces each combination exactly once; rules in definition order.
        for a in &mut self.alphas {
            let nodes = &self.nodes;
            a.subscribers.sort_by_key(|n| {
                (
                    Reverse(nodes[*n as usize].rule),
                    Reverse(nodes[*n as usize].pos),
                )
            });
            a.neg_subscribers = a
                .subscribers
                .iter()
                .copied()
                .filter(|n| nodes[*n as usize].kind == NodeKind::Negative)
                .collect();
        }
        // Alpha dispatch: per template, hash on the slot most alphas test for equality.
        self.dispatch = vec![(None, HashMap::new(), Vec::new()); self.st.templates.len()];
        for t in 0..self.st.templates.len() {
            let mut counts: BTreeMap<u16, usize> = BTreeMap::new();
            for a in self.alphas.iter().filter(|a| a.template as usize == t) {
                for test in &a.tests {
                    if let Pred::Eq(RExpr::Lit(_)) = test.pred {
                        *counts.entry(test.slot).or_default() += 1;
                    }
                }
            }
            let slot = counts
                .iter()
                .max_by_key(|(s, c)| (**c, Reverse(**s)))
                .map(|(s, _)| *s);
            let mut keyed: HashMap<Value, Vec<u32>> = HashMap::new();
            let mut rest = Vec::new();
            for (ai, a) in self
                .alphas
                .iter()
                .enumerate()
                .filter(|(_, a)| a.template as usize == t)
            {
                let key = a.tests.iter().find_map(|test| match &test.pred {
                    Pred::Eq(RExpr::Lit(v)) if Some(test.slot) == slot => Some(v.clone()),
                    _ => None,
                });
                match key {
                    Some(k) => keyed.entry(k).or_default().push(ai as u32),
                    None => rest.push(ai as u32),
                }
            }
            self.dispatch[t] = (slot, keyed, rest);
        }
        self.st.rules = rules;
    }

    pub(super) fn alpha_for(
        &mut self,
        template: TemplateId,
        tests: &[SlotTest],
        text: &str,
    ) -> u32 {
        let key = (template, format!("{tests:?}"));
        if let Some(a) = self.alpha_key.get(&key) {
            return *a;
        }
        let id = self.alphas.len() as u32;
        let tname = self
            .st
            .symbols
            .name(self.st.templates[template as usize].name)
            .to_string();
        self.alphas.push(Alpha {
            template,
            tests: tests.to_vec(),
            all: Vec::new(),
            dead: 0,
            indexes: Vec::new(),
            ordered: Vec::new(),
            subscribers: Vec::new(),
            neg_subscribers: Vec::new(),
            text: format!(
                "{tname} [{} constant test(s)] first used by: {text}",
                tests.len()
            ),
        });
        self.alpha_key.insert(key, id);
        id
    }

    pub(super) fn alpha_index(&mut self, alpha: u32, slots: Vec<u16>) -> usize {
        let a = &mut self.alphas[alpha as usize];
        if let Some(i) = a.indexes.iter().position(|(s, _)| *s == slots) {
            return i;
        }
        a.indexes.push((slots, Buckets::default()));
        a.indexes.len() - 1
    }

    pub(super) fn alpha_ordered(&mut self, alpha: u32, slot: u16) -> usize {
        let a = &mut self.alphas[alpha as usize];
        if let Some(i) = a.ordered.iter().position(|(s, _)| *s == slot) {
            return i;
        }
        a.ordered.push((slot, Vec::new()));
        a.ordered.len() - 1
    }

    /// A deterministic text dump of the compiled network, for snapshot tests.
    pub fn network_dump(&self) -> String {
        let mut out = String::new();
        for (i, a) in self.alphas.iter().enumerate() {
            let idx: Vec<String> = a
                .indexes
                .iter()
                .map(|(ss, _)| {
                    let names: Vec<&str> = ss
                        .iter()
                        .map(|s| {
                            self.st
                                .symbols
                                .name(self.st.templates[a.template as usize].slots[*s as usize])
                        })
                        .collect();
                    format!("({})", names.join(" "))
                })
                .collect();
            let _ = writeln!(
                out,
                "alpha {i}: {} hashed on [{}] -> nodes {:?}",
                a.text,
                idx.join(", "),
                a.subscribers
            );
        }
        for (ri, r) in self.st.rules.iter().enumerate() {
            let _ = writeln!(out, "rule {} (salience {})", r.name, r.salience);
            let (first, last) = self.rule_nodes[ri];
            for n in first..last {
                let node = &self.nodes[n as usize];
                let kind = match node.kind {
                    NodeKind::Positive => "join",
                    NodeKind::Negative => "not",
                    NodeKind::Test => "test",
                };
                let join = match &node.join {
                    Some((_, locs)) => {
                        let l: Vec<String> = locs
                            .iter()
                            .map(|l| format!("@{}.{}", l.cond, l.slot))
                            .collect();
                        format!(" hash on {}", l.join(" "))
                    }
                    None => String::new(),
                };
                let alpha = if node.alpha == NONE {
                    String::new()
                } else {
                    format!(" alpha {}", node.alpha)
                };
                let _ = writeln!(
                    out,
                    "  node {n}: {kind}{alpha}{join} tests={}{}",
                    node.tests.len(),
                    if node.terminal { " -> agenda" } else { "" }
                );
            }
        }
        out
    }
}
