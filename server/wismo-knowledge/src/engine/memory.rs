//! Working memory: asserting and retracting facts (duplicates detected by hash, facts entering
//! and leaving the alpha memories they match), the state, operation and sensor facts the cycle
//! sets, the facts as text, and the effects of a right-hand side performed.

use std::fmt::Write as _;

use crate::eval;
use crate::resolve::{OBJECT, OPERATION, SENSOR, STATE, TemplateId};
use crate::syntax::CmpOp;
use crate::value::{Sym, Symbols, Value};

use super::{
    Alpha, Buckets, Effect, Engine, EngineError, FactId, FactRec, LeftMemory, MatchEnv, NONE,
    fact_hash, key_of, ordered_before, ordered_key,
};

impl Engine {
    /// Clears working memory and the agenda, then asserts one `object` fact per frame instance
    /// and the `facts` blocks of the rule files, in that order.
    pub fn reset(&mut self) {
        self.facts.clear();
        self.dup.clear();
        self.state_index.clear();
        for a in &mut self.alphas {
            a.all.clear();
            a.dead = 0;
            for (_, b) in &mut a.indexes {
                *b = Buckets::default();
            }
            for (_, o) in &mut a.ordered {
                o.clear();
            }
        }
        for n in &mut self.nodes {
            n.left = LeftMemory::default();
        }
        self.tokens.clear();
        self.tok_facts.clear();
        self.free.clear();
        self.agenda.clear();
        self.agenda_live = 0;
        self.agenda_pushed = 0;
        self.seq = 0;
        self.fired = 0;
        self.rule_roots.clear();
        for ri in 0..self.st.rules.len() {
            let root = self.new_token(NONE, NONE, NONE);
            self.rule_roots.push(root);
            let (first, last) = self.rule_nodes[ri];
            if first == last {
                self.add_activation(ri as u32, root);
            } else {
                let key = self.insert_left(first, root);
                self.left_activate(first, root, key);
            }
        }
        for slots in std::mem::take(&mut self.object_facts).iter() {
            self.assert_values(OBJECT, slots.clone());
            self.object_facts.push(slots.clone());
        }
        for (t, slots) in self.initial.clone() {
            self.assert_values(t, slots);
        }
    }

    // -----------------------------------------------------------------------------------------
    // Tokens
    // -----------------------------------------------------------------------------------------

    pub(super) fn alpha_matches(&self, alpha: &Alpha, slots: &[Value]) -> bool {
        let env = MatchEnv {
            eng: self,
            tok: NONE,
            cand: None,
        };
        alpha
            .tests
            .iter()
            .all(|t| self.pred_holds(&t.pred, &slots[t.slot as usize], &env))
    }

    /// The alpha memories a fact passes, ascending, into `out` (cleared first).
    pub(super) fn matching_alphas(
        &self,
        template: TemplateId,
        slots: &[Value],
        out: &mut Vec<u32>,
    ) {
        out.clear();
        let Some((slot, keyed, rest)) = self.dispatch.get(template as usize) else {
            return;
        };
        if let Some(s) = slot
            && let Some(list) = keyed.get(&slots[*s as usize])
        {
            out.extend(
                list.iter()
                    .copied()
                    .filter(|a| self.alpha_matches(&self.alphas[*a as usize], slots)),
            );
        }
        out.extend(
            rest.iter()
                .copied()
                .filter(|a| self.alpha_matches(&self.alphas[*a as usize], slots)),
        );
        out.sort_unstable();
    }

    // -----------------------------------------------------------------------------------------
    // Working memory
    // -----------------------------------------------------------------------------------------

    /// The live fact with this template and these slots, if any (`hash` from [`fact_hash`]).
    pub(super) fn find_dup(
        &self,
        hash: u64,
        template: TemplateId,
        slots: &[Value],
    ) -> Option<FactId> {
        let mut f = self.dup.get(&hash).copied().unwrap_or(NONE);
        while f != NONE {
            let r = &self.facts[f as usize];
            if r.template == template && *r.slots == *slots {
                return Some(f);
            }
            f = r.dup_next;
        }
        None
    }

    pub(super) fn assert_values(
        &mut self,
        template: TemplateId,
        slots: Vec<Value>,
    ) -> Option<FactId> {
        let slots: Box<[Value]> = slots.into_boxed_slice();
        let hash = fact_hash(template, &slots);
        if self.find_dup(hash, template, &slots).is_some() {
            // As in CLIPS, asserting a duplicate fact does nothing.
            return None;
        }
        let id = self.facts.len() as FactId;
        let dup_next = self.dup.insert(hash, id).unwrap_or(NONE);
        if template == STATE
            && let Value::Sym(attr) = slots[1]
        {
            self.state_index.insert((slots[0].clone(), attr), id);
        }
        let mut alphas = std::mem::take(&mut self.scratch_alphas);
        self.matching_alphas(template, &slots, &mut alphas);
        self.facts.push(FactRec {
            template,
            slots,
            alive: true,
            tokens: NONE,
            dup_next,
        });
        let slots = &self.facts[id as usize].slots;
        for &a in &alphas {
            let alpha = &mut self.alphas[a as usize];
            alpha.all.push(id);
            for (ss, b) in &mut alpha.indexes {
                let bucket = b.bucket(key_of(ss.iter().map(|s| &slots[*s as usize])));
                b.lists[bucket as usize].push(id);
            }
            for (s, o) in &mut alpha.ordered {
                if let Some(x) = ordered_key(&slots[*s as usize]) {
                    let p = o.partition_point(|e| ordered_before(*e, (x, id)));
                    o.insert(p, (x, id));
                }
            }
        }
        for &a in &alphas {
            // Subscribers never change after compilation: index instead of cloning the list.
            for i in 0..self.alphas[a as usize].subscribers.len() {
                let node = self.alphas[a as usize].subscribers[i];
                self.right_assert(node, id);
            }
        }
        self.scratch_alphas = alphas;
        Some(id)
    }

    pub(super) fn retract_id(&mut self, id: FactId) -> Result<(), EngineError> {
        let Some(f) = self.facts.get(id as usize) else {
            return Err(EngineError::NoSuchFact(id));
        };
        if !f.alive {
            return Err(EngineError::NoSuchFact(id));
        }
        let template = f.template;
        // Take the slots out while the indexes are updated (no clone); they go back before
        // any join test can read them.
        let slots = std::mem::take(&mut self.facts[id as usize].slots);
        let hash = fact_hash(template, &slots);
        // Unlink the fact from its duplicate-detection chain.
        let next = self.facts[id as usize].dup_next;
        match self.dup.get(&hash).copied() {
            Some(head) if head == id => {
                if next == NONE {
                    self.dup.remove(&hash);
                } else {
                    self.dup.insert(hash, next);
                }
            }
            Some(mut f) => {
                while f != NONE {
                    let n = self.facts[f as usize].dup_next;
                    if n == id {
                        self.facts[f as usize].dup_next = next;
                        break;
                    }
                    f = n;
                }
            }
            None => {}
        }
        if template == STATE
            && let Value::Sym(attr) = slots[1]
            && self.state_index.get(&(slots[0].clone(), attr)) == Some(&id)
        {
            self.state_index.remove(&(slots[0].clone(), attr));
        }
        self.facts[id as usize].alive = false;
        let mut alphas = std::mem::take(&mut self.scratch_alphas);
        self.matching_alphas(template, &slots, &mut alphas);
        for &a in &alphas {
            let alpha = &mut self.alphas[a as usize];
            alpha.dead += 1;
            for (ss, b) in &mut alpha.indexes {
                if let Some(bucket) = b.find(key_of(ss.iter().map(|s| &slots[*s as usize]))) {
                    let list = &mut b.lists[bucket as usize];
                    if let Some(p) = list.iter().position(|x| *x == id) {
                        list.remove(p);
                    }
                }
            }
            for (s, o) in &mut alpha.ordered {
                if let Some(x) = ordered_key(&slots[*s as usize]) {
                    let p = o.partition_point(|e| ordered_before(*e, (x, id)));
                    if o.get(p).is_some_and(|e| e.1 == id) {
                        o.remove(p);
                    }
                }
            }
            if alpha.dead * 2 > alpha.all.len() {
                let facts = &self.facts;
                alpha.all.retain(|f| facts[*f as usize].alive);
                alpha.dead = 0;
            }
        }
        self.facts[id as usize].slots = slots;
        // Remove every partial match that used the fact.
        while self.facts[id as usize].tokens != NONE {
            let t = self.facts[id as usize].tokens;
            self.remove_token(t);
        }
        // Unblock partial matches of negative nodes.
        for &a in &alphas {
            for i in 0..self.alphas[a as usize].neg_subscribers.len() {
                let node = self.alphas[a as usize].neg_subscribers[i];
                self.right_retract_negative(node, id);
            }
        }
        self.scratch_alphas = alphas;
        Ok(())
    }

    // -----------------------------------------------------------------------------------------
    // Public working-memory API
    // -----------------------------------------------------------------------------------------

    /// Interns a symbol and returns it as a value.
    pub fn sym(&mut self, name: &str) -> Value {
        Value::Sym(self.st.symbols.intern(name))
    }

    /// The symbol table (to render values).
    pub fn symbols(&self) -> &Symbols {
        &self.st.symbols
    }

    /// Asserts a fact of a template with named slots; unnamed slots are `nil`. Returns `None`
    /// if an identical fact is already in working memory.
    pub fn assert_fact(
        &mut self,
        template: &str,
        slots: &[(&str, Value)],
    ) -> Result<Option<FactId>, EngineError> {
        let tsym = self
            .st
            .symbols
            .get(template)
            .ok_or_else(|| EngineError::UnknownTemplate(template.to_string()))?;
        let tid = self
            .st
            .templates
            .iter()
            .position(|t| t.name == tsym)
            .ok_or_else(|| EngineError::UnknownTemplate(template.to_string()))?;
        let t = &self.st.templates[tid];
        let mut values = vec![Value::Nil; t.slots.len()];
        for (name, v) in slots {
            let pos = self
                .st
                .symbols
                .get(name)
                .and_then(|s| t.slots.iter().position(|x| *x == s))
                .ok_or_else(|| EngineError::UnknownSlot {
                    template: template.to_string(),
                    slot: name.to_string(),
                })?;
            values[pos] = v.clone();
        }
        Ok(self.assert_values(tid as TemplateId, values))
    }

    /// Retracts a fact.
    pub fn retract(&mut self, fact: FactId) -> Result<(), EngineError> {
        self.retract_id(fact)
    }

    /// Sets the symbolic state `object.attribute = value`, replacing the previous value.
    pub fn set_state(&mut self, object: &str, attribute: &str, value: Value) {
        let o = self.sym(object);
        let a = self.st.symbols.intern(attribute);
        self.set_state_sym(o, a, value);
    }

    pub(super) fn set_state_sym(&mut self, object: Value, attribute: Sym, value: Value) {
        if let Some(old) = self.state_index.get(&(object.clone(), attribute)).copied() {
            if self.facts[old as usize].slots[2] == value {
                return;
            }
            let _ = self.retract_id(old);
        }
        self.assert_values(STATE, vec![object, Value::Sym(attribute), value]);
    }

    /// The current value of `object.attribute`.
    pub fn state(&self, object: &str, attribute: &str) -> Option<&Value> {
        let o = Value::Sym(self.st.symbols.get(object)?);
        let a = self.st.symbols.get(attribute)?;
        let id = self.state_index.get(&(o, a))?;
        Some(&self.facts[*id as usize].slots[2])
    }

    /// Replaces the current operation (operator, gripped object, target object).
    pub fn set_operation(&mut self, operator: &str, gripped: &str, target: &str) {
        self.retract_all(OPERATION);
        let v = vec![self.sym(operator), self.sym(gripped), self.sym(target)];
        self.assert_values(OPERATION, v);
    }

    /// Replaces the sensor batch with new readings.
    pub fn set_sensors(&mut self, readings: &[(&str, Value)]) {
        self.retract_all(SENSOR);
        for (name, v) in readings {
            let n = self.sym(name);
            self.assert_values(SENSOR, vec![n, v.clone()]);
        }
    }

    pub(super) fn retract_all(&mut self, template: TemplateId) {
        let ids: Vec<FactId> = self
            .facts
            .iter()
            .enumerate()
            .filter(|(_, f)| f.alive && f.template == template)
            .map(|(i, _)| i as FactId)
            .collect();
        for id in ids {
            let _ = self.retract_id(id);
        }
    }

    /// Live facts in assertion order.
    pub fn facts(&self) -> impl Iterator<Item = FactId> + '_ {
        self.facts
            .iter()
            .enumerate()
            .filter(|(_, f)| f.alive)
            .map(|(i, _)| i as FactId)
    }

    /// Renders a fact as `template(slot: value, …)`.
    pub fn fact_text(&self, fact: FactId) -> String {
        let Some(f) = self.facts.get(fact as usize) else {
            return format!("f-{fact}?");
        };
        let t = &self.st.templates[f.template as usize];
        let mut s = format!("{}(", self.st.symbols.name(t.name));
        let mut first = true;
        for (slot, v) in t.slots.iter().zip(f.slots.iter()) {
            if v.is_nil() {
                continue;
            }
            if !first {
                s.push_str(", ");
            }
            first = false;
            let _ = write!(
                s,
                "{}: {}",
                self.st.symbols.name(*slot),
                v.display(&self.st.symbols)
            );
        }
        s.push(')');
        s
    }

    // -----------------------------------------------------------------------------------------
    // Agenda and firing
    // -----------------------------------------------------------------------------------------

    /// Performs a working-memory effect: `Assert`, `Retract`, `Modify` and `Set` (which replaces
    /// the `state` fact of the object and attribute). `Action`, `Param` and `Halt` are for the
    /// caller and do nothing here. Returns the asserted fact, if any.
    pub fn apply(&mut self, effect: &Effect) -> Result<Option<FactId>, EngineError> {
        match effect {
            Effect::Assert { template, slots } => Ok(self.assert_values(*template, slots.clone())),
            Effect::Retract { fact } => self.retract_id(*fact).map(|_| None),
            Effect::Modify { fact, slots } => {
                let Some(f) = self.facts.get(*fact as usize).filter(|f| f.alive) else {
                    return Err(EngineError::NoSuchFact(*fact));
                };
                let template = f.template;
                let mut values = f.slots.to_vec();
                for (s, v) in slots {
                    values[*s as usize] = v.clone();
                }
                self.retract_id(*fact)?;
                Ok(self.assert_values(template, values))
            }
            Effect::Set {
                object,
                attribute,
                value,
            } => {
                self.set_state_sym(object.clone(), *attribute, value.clone());
                Ok(None)
            }
            Effect::Action { .. } | Effect::Param { .. } | Effect::Halt => Ok(None),
        }
    }

    // -----------------------------------------------------------------------------------------
    // Explanations
    // -----------------------------------------------------------------------------------------

    /// Compares two values like the rule language's comparison operators.
    pub fn compare(op: CmpOp, a: &Value, b: &Value) -> bool {
        eval::compare(op, a, b)
    }
}
