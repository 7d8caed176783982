//! Partial matches: tokens in one arena with their facts beside them, the hashed left memories
//! they live in, and the left and right activations of join and negative nodes that create and
//! remove them; a token reaching a terminal becomes an activation.

use crate::eval::{self, Env};
use crate::expr::{RExpr, VarLoc};
use crate::resolve::Pred;
use crate::syntax::CmpOp;
use crate::value::Value;

use super::{
    BetaTest, Engine, FactId, FxHasher, MatchEnv, NIL, NONE, NodeKind, Token, key_of, ordered_key,
};

/// One of the two lists a token is threaded on: its parent's children, or the tokens of the
/// fact it matched.
#[derive(Clone, Copy)]
enum Chain {
    Siblings,
    InFact,
}

impl Token {
    /// The next token on `chain`.
    #[inline]
    fn next_on(&mut self, chain: Chain) -> &mut u32 {
        match chain {
            Chain::Siblings => &mut self.next_sib,
            Chain::InFact => &mut self.next_in_fact,
        }
    }

    /// The previous token on `chain`.
    #[inline]
    fn prev_on(&mut self, chain: Chain) -> &mut u32 {
        match chain {
            Chain::Siblings => &mut self.prev_sib,
            Chain::InFact => &mut self.prev_in_fact,
        }
    }
}

/// Threads token `id` on `chain` in front of `head` (the list's first token, or `NONE`); the
/// caller makes `id` the list's first.
#[inline]
fn thread_in_front(tokens: &mut [Token], chain: Chain, id: u32, head: u32) {
    *tokens[id as usize].next_on(chain) = head;
    if head != NONE {
        *tokens[head as usize].prev_on(chain) = id;
    }
}

/// Unthreads the token between `prev` and `next` (either `NONE` at an end) from `chain`; true
/// where it was the list's first, so that the caller makes `next` the first.
#[inline]
fn unthread(tokens: &mut [Token], chain: Chain, prev: u32, next: u32) -> bool {
    if next != NONE {
        *tokens[next as usize].prev_on(chain) = prev;
    }
    if prev != NONE {
        *tokens[prev as usize].next_on(chain) = next;
        false
    } else {
        true
    }
}

impl Engine {
    pub(super) fn new_token(&mut self, parent: u32, fact: u32, node: u32) -> u32 {
        let pos = if node == NONE {
            u16::MAX
        } else {
            self.nodes[node as usize].pos
        };
        let tok = Token {
            parent,
            fact,
            node,
            pos,
            generation: 0,
            alive: true,
            first_child: NONE,
            next_sib: NONE,
            prev_sib: NONE,
            next_in_fact: NONE,
            prev_in_fact: NONE,
            blockers: 0,
            mem_node: NONE,
            mem_bucket: NONE,
            next_in_mem: NONE,
            prev_in_mem: NONE,
            activation: false,
            fired: false,
        };
        let id = if let Some(id) = self.free.pop() {
            let generation = self.tokens[id as usize].generation;
            self.tokens[id as usize] = Token { generation, ..tok };
            id
        } else {
            self.tokens.push(tok);
            self.tok_facts
                .resize(self.tok_facts.len() + self.stride, NONE);
            (self.tokens.len() - 1) as u32
        };
        if pos != u16::MAX {
            let base = id as usize * self.stride;
            let p = pos as usize;
            if p > 0 {
                let pbase = parent as usize * self.stride;
                self.tok_facts.copy_within(pbase..pbase + p, base);
            }
            self.tok_facts[base + p] = fact;
        }
        if parent != NONE {
            let head = self.tokens[parent as usize].first_child;
            thread_in_front(&mut self.tokens, Chain::Siblings, id, head);
            self.tokens[parent as usize].first_child = id;
        }
        if fact != NONE {
            let head = self.facts[fact as usize].tokens;
            thread_in_front(&mut self.tokens, Chain::InFact, id, head);
            self.facts[fact as usize].tokens = id;
        }
        id
    }

    /// The fact matched at condition `cond` by the partial match ending in `tok`.
    #[inline]
    pub(super) fn token_fact(&self, tok: u32, cond: u16) -> u32 {
        if tok == NONE {
            return NONE;
        }
        let pos = self.tokens[tok as usize].pos;
        if pos == u16::MAX || cond > pos {
            return NONE;
        }
        self.tok_facts[tok as usize * self.stride + cond as usize]
    }

    /// Removes a token and everything derived from it.
    pub(super) fn remove_token(&mut self, root: u32) {
        // Unlink the root from its parent's child list; descendants go with it.
        let (parent, prev, next) = {
            let t = &self.tokens[root as usize];
            (t.parent, t.prev_sib, t.next_sib)
        };
        if unthread(&mut self.tokens, Chain::Siblings, prev, next) && parent != NONE {
            self.tokens[parent as usize].first_child = next;
        }
        let mut stack = std::mem::take(&mut self.scratch_stack);
        stack.push(root);
        while let Some(t) = stack.pop() {
            let mut c = self.tokens[t as usize].first_child;
            while c != NONE {
                stack.push(c);
                c = self.tokens[c as usize].next_sib;
            }
            self.unlink_left(t);
            let tok = &self.tokens[t as usize];
            let (fact, pf, nf, act) =
                (tok.fact, tok.prev_in_fact, tok.next_in_fact, tok.activation);
            if fact != NONE && unthread(&mut self.tokens, Chain::InFact, pf, nf) {
                self.facts[fact as usize].tokens = nf;
            }
            if act {
                self.agenda_live -= 1;
            }
            let tok = &mut self.tokens[t as usize];
            tok.alive = false;
            tok.activation = false;
            tok.generation = tok.generation.wrapping_add(1);
            self.free.push(t);
        }
        self.scratch_stack = stack;
    }

    pub(super) fn left_key(&self, node: u32, tok: u32) -> u64 {
        match &self.nodes[node as usize].join {
            Some((_, locs)) => {
                use std::hash::{Hash, Hasher};
                let mut h = FxHasher(0);
                for loc in locs {
                    let f = self.token_fact(tok, loc.cond);
                    if f == NONE {
                        Value::Nil.hash(&mut h);
                    } else {
                        self.facts[f as usize].slots[loc.slot as usize].hash(&mut h);
                    }
                }
                h.finish()
            }
            None => 0,
        }
    }

    pub(super) fn right_key(&self, alpha: u32, idx: usize, fact: FactId) -> u64 {
        let slots = &self.facts[fact as usize].slots;
        key_of(
            self.alphas[alpha as usize].indexes[idx]
                .0
                .iter()
                .map(|s| &slots[*s as usize]),
        )
    }

    /// Stores a token in a node's left memory; returns its join key (for the left activation).
    pub(super) fn insert_left(&mut self, node: u32, tok: u32) -> u64 {
        let key = self.left_key(node, tok);
        let left = &mut self.nodes[node as usize].left;
        let b = match left.index.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => *e.get(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let b = left.ends.len() as u32;
                left.ends.push((NONE, NONE));
                *e.insert(b)
            }
        };
        let last = left.ends[b as usize].1;
        if last == NONE {
            left.ends[b as usize].0 = tok;
        } else {
            self.tokens[last as usize].next_in_mem = tok;
        }
        left.ends[b as usize].1 = tok;
        left.len += 1;
        let t = &mut self.tokens[tok as usize];
        t.mem_node = node;
        t.mem_bucket = b;
        t.prev_in_mem = last;
        t.next_in_mem = NONE;
        key
    }

    /// Unlinks a token from the left memory that holds it, if any.
    pub(super) fn unlink_left(&mut self, tok: u32) {
        let t = &self.tokens[tok as usize];
        let (node, b, prev, next) = (t.mem_node, t.mem_bucket, t.prev_in_mem, t.next_in_mem);
        if node == NONE {
            return;
        }
        let left = &mut self.nodes[node as usize].left;
        left.len -= 1;
        let ends = &mut left.ends[b as usize];
        if prev == NONE {
            ends.0 = next;
        } else {
            self.tokens[prev as usize].next_in_mem = next;
        }
        if next == NONE {
            ends.1 = prev;
        } else {
            self.tokens[next as usize].prev_in_mem = prev;
        }
        self.tokens[tok as usize].mem_node = NONE;
    }

    /// Passes a new token produced by `node` on: to the agenda or to the next node.
    pub(super) fn emit(&mut self, node: u32, tok: u32) {
        let n = &self.nodes[node as usize];
        if n.terminal {
            let rule = n.rule;
            self.add_activation(rule, tok);
        } else {
            let key = self.insert_left(node + 1, tok);
            self.left_activate(node + 1, tok, key);
        }
    }

    /// The value of variable `var` in the partial match ending in `tok` (`nil` if absent).
    #[inline]
    pub(super) fn var_value(&self, tok: u32, var: VarLoc) -> &Value {
        let f = self.token_fact(tok, var.cond);
        if f == NONE {
            return &NIL;
        }
        self.facts[f as usize]
            .slots
            .get(var.slot as usize)
            .unwrap_or(&NIL)
    }

    pub(super) fn tests_pass(&self, node: u32, tok: u32, fact: FactId) -> bool {
        let n = &self.nodes[node as usize];
        let slots = &self.facts[fact as usize].slots;
        n.tests.iter().all(|t| match t {
            BetaTest::Eq { slot, var } => slots[*slot as usize] == *self.var_value(tok, *var),
            BetaTest::Ne { slot, var } => slots[*slot as usize] != *self.var_value(tok, *var),
            BetaTest::Cmp { op, slot, var } => {
                eval::compare(*op, &slots[*slot as usize], self.var_value(tok, *var))
            }
            BetaTest::General(t) => {
                let env = MatchEnv {
                    eng: self,
                    tok,
                    cand: Some((n.pos, fact)),
                };
                self.pred_holds(&t.pred, &slots[t.slot as usize], &env)
            }
        })
    }

    pub(super) fn pred_holds(&self, p: &Pred, v: &Value, env: &dyn Env) -> bool {
        match p {
            Pred::Eq(e) => match e {
                RExpr::Lit(c) => c == v,
                RExpr::Var(l) => env.var(l.cond, l.slot) == *v,
                _ => eval::eval(e, env, &mut Vec::new(), 0).is_ok_and(|x| x == *v),
            },
            Pred::Cmp(op, RExpr::Var(l)) => eval::compare(*op, v, &env.var(l.cond, l.slot)),
            Pred::Cmp(op, RExpr::Lit(c)) => eval::compare(*op, v, c),
            Pred::Cmp(op, e) => {
                eval::eval(e, env, &mut Vec::new(), 0).is_ok_and(|x| eval::compare(*op, v, &x))
            }
            Pred::Not(p) => !self.pred_holds(p, v, env),
            Pred::Or(ps) => ps.iter().any(|p| self.pred_holds(p, v, env)),
            Pred::And(ps) => ps.iter().all(|p| self.pred_holds(p, v, env)),
            Pred::IsA(class) => {
                matches!(v, Value::Sym(c) if self.st.subclass.contains(&(*c, *class)))
            }
        }
    }

    /// Candidate facts for a token at a node: the hashed bucket or the whole alpha memory.
    pub(super) fn candidates(&self, node: u32, key: u64) -> Option<(u32, Option<(usize, u32)>)> {
        let n = &self.nodes[node as usize];
        match &n.join {
            Some((idx, _)) => {
                let idx = *idx;
                let b = self.alphas[n.alpha as usize].indexes[idx].1.find(key)?;
                Some((n.alpha, Some((idx, b))))
            }
            None => Some((n.alpha, None)),
        }
    }

    pub(super) fn candidate_at(
        &self,
        alpha: u32,
        bucket: Option<(usize, u32)>,
        k: usize,
    ) -> Option<FactId> {
        let a = &self.alphas[alpha as usize];
        match bucket {
            Some((idx, b)) => a.indexes[idx].1.lists[b as usize].get(k).copied(),
            None => a.all.get(k).copied(),
        }
    }

    pub(super) fn left_activate(&mut self, node: u32, tok: u32, key: u64) {
        let kind = self.nodes[node as usize].kind;
        match kind {
            NodeKind::Test => {
                let pass = {
                    let env = MatchEnv {
                        eng: self,
                        tok,
                        cand: None,
                    };
                    let e = self.nodes[node as usize].test_expr.as_ref();
                    e.is_some_and(|e| {
                        eval::eval(e, &env, &mut Vec::new(), 0).is_ok_and(|v| eval::truthy(&v))
                    })
                };
                if pass {
                    let child = self.new_token(tok, NONE, node);
                    self.emit(node, child);
                }
            }
            NodeKind::Positive => {
                let Some((alpha, bucket)) = self.candidates(node, key) else {
                    return;
                };
                let mut k = 0;
                while let Some(f) = self.candidate_at(alpha, bucket, k) {
                    k += 1;
                    if !self.facts[f as usize].alive || !self.tests_pass(node, tok, f) {
                        continue;
                    }
                    let child = self.new_token(tok, f, node);
                    self.emit(node, child);
                    if !self.tokens[tok as usize].alive {
                        return;
                    }
                }
            }
            NodeKind::Negative => {
                let mut count = 0;
                if let Some((idx, op, var)) = self.nodes[node as usize].ordered {
                    let alpha = self.nodes[node as usize].alpha;
                    count = self.count_ordered(alpha, idx, op, self.var_value(tok, var));
                } else if let Some((alpha, bucket)) = self.candidates(node, key) {
                    let mut k = 0;
                    while let Some(f) = self.candidate_at(alpha, bucket, k) {
                        k += 1;
                        if self.facts[f as usize].alive && self.tests_pass(node, tok, f) {
                            count += 1;
                        }
                    }
                }
                self.tokens[tok as usize].blockers = count;
                if count == 0 {
                    let child = self.new_token(tok, NONE, node);
                    self.emit(node, child);
                }
            }
        }
    }

    /// Number of live facts of an alpha memory whose ordered slot `v` satisfies `v op x`
    /// (as [`eval::compare`] decides it: numbers only).
    pub(super) fn count_ordered(&self, alpha: u32, idx: usize, op: CmpOp, x: &Value) -> u32 {
        let Some(x) = ordered_key(x) else {
            return 0;
        };
        let o = &self.alphas[alpha as usize].ordered[idx].1;
        let n = match op {
            CmpOp::Gt => o.len() - o.partition_point(|e| e.0 <= x),
            CmpOp::Ge => o.len() - o.partition_point(|e| e.0 < x),
            CmpOp::Lt => o.partition_point(|e| e.0 < x),
            CmpOp::Le => o.partition_point(|e| e.0 <= x),
            CmpOp::Eq | CmpOp::Ne => 0,
        };
        n as u32
    }

    /// The tokens of a node's left memory bucket matching the key of `fact`, in insertion
    /// order, into `out` (cleared first).
    pub(super) fn left_tokens_for(&self, node: u32, fact: FactId, out: &mut Vec<u32>) {
        out.clear();
        let n = &self.nodes[node as usize];
        let key = match &n.join {
            Some((idx, _)) => self.right_key(n.alpha, *idx, fact),
            None => 0,
        };
        let Some(b) = n.left.find(key) else {
            return;
        };
        let mut t = n.left.ends[b as usize].0;
        while t != NONE {
            out.push(t);
            t = self.tokens[t as usize].next_in_mem;
        }
    }

    pub(super) fn right_assert(&mut self, node: u32, fact: FactId) {
        if self.nodes[node as usize].left.len == 0 {
            return;
        }
        let kind = self.nodes[node as usize].kind;
        let mut toks = std::mem::take(&mut self.scratch_toks);
        self.left_tokens_for(node, fact, &mut toks);
        for &tok in &toks {
            if !self.tokens[tok as usize].alive || !self.tests_pass(node, tok, fact) {
                continue;
            }
            match kind {
                NodeKind::Positive => {
                    let child = self.new_token(tok, fact, node);
                    self.emit(node, child);
                }
                NodeKind::Negative => {
                    self.tokens[tok as usize].blockers += 1;
                    if self.tokens[tok as usize].blockers == 1 {
                        // Remove the pass-through child (and all derived from it).
                        let mut c = self.tokens[tok as usize].first_child;
                        while c != NONE {
                            let next = self.tokens[c as usize].next_sib;
                            if self.tokens[c as usize].node == node {
                                self.remove_token(c);
                            }
                            c = next;
                        }
                    }
                }
                NodeKind::Test => {}
            }
        }
        self.scratch_toks = toks;
    }

    pub(super) fn right_retract_negative(&mut self, node: u32, fact: FactId) {
        if self.nodes[node as usize].left.len == 0 {
            return;
        }
        let mut toks = std::mem::take(&mut self.scratch_toks);
        self.left_tokens_for(node, fact, &mut toks);
        for &tok in &toks {
            if !self.tokens[tok as usize].alive || !self.tests_pass(node, tok, fact) {
                continue;
            }
            let t = &mut self.tokens[tok as usize];
            t.blockers = t.blockers.saturating_sub(1);
            if t.blockers == 0 {
                let child = self.new_token(tok, NONE, node);
                self.emit(node, child);
            }
        }
        self.scratch_toks = toks;
    }

    /// The tokens of a node's left memory: buckets in creation order, each in insertion order.
    pub(super) fn left_memory(&self, node: u32) -> impl Iterator<Item = u32> + '_ {
        self.nodes[node as usize]
            .left
            .ends
            .iter()
            .flat_map(move |&(first, _)| {
                std::iter::successors((first != NONE).then_some(first), move |t| {
                    let n = self.tokens[*t as usize].next_in_mem;
                    (n != NONE).then_some(n)
                })
            })
    }
}
