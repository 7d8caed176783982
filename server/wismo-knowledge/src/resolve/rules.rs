//! Resolving one rule: its conditions (templates, slots, variables bound or tested, class
//! tests), slot constraints, expressions (constants folded) and actions, and the facts of a
//! `facts` block; each problem a diagnostic at its span.

use super::*;

impl Resolver {
    pub(super) fn err(&mut self, file: &str, span: Span, expected: &str, found: &str) {
        self.diags
            .push(Diagnostic::new(file, span, expected, found));
    }

    /// Reports `n` `what` (e.g. "slots in a template") if that is more than `max`, and says
    /// whether it was.
    pub(super) fn too_many(
        &mut self,
        file: &str,
        span: Span,
        what: &str,
        n: usize,
        max: usize,
    ) -> bool {
        if n > max {
            self.err(file, span, &format!("at most {max} {what}"), &n.to_string());
        }
        n > max
    }

    pub(super) fn lit(&mut self, l: &Literal) -> Value {
        match l {
            Literal::Nil => Value::Nil,
            Literal::Int(i) => Value::Int(*i),
            Literal::Float(x) => Value::Float(*x),
            Literal::Sym(s) => Value::Sym(self.symbols.intern(s)),
        }
    }

    pub(super) fn template(&mut self, file: &str, name: &Name) -> Option<TemplateId> {
        match self.template_index.get(&name.text) {
            Some(t) => Some(*t),
            None => {
                self.err(
                    file,
                    name.span,
                    "a declared template",
                    &format!("`{}`", name.text),
                );
                None
            }
        }
    }

    pub(super) fn slot(&mut self, file: &str, template: TemplateId, name: &Name) -> Option<u16> {
        let sym = self.symbols.intern(&name.text);
        let t = &self.templates[template as usize];
        match t.slots.iter().position(|s| *s == sym) {
            Some(i) => Some(i as u16),
            None => {
                let tname = self.symbols.name(t.name).to_string();
                let slots: Vec<&str> = t.slots.iter().map(|s| self.symbols.name(*s)).collect();
                let expected = format!("a slot of `{tname}` ({})", slots.join(", "));
                self.err(file, name.span, &expected, &format!("`{}`", name.text));
                None
            }
        }
    }

    pub(super) fn rule(
        &mut self,
        file: &str,
        rule: &syntax::RuleDecl,
        origin: String,
    ) -> Option<Rule> {
        let n = rule.conditions.len();
        if self.too_many(
            file,
            rule.name.span,
            "conditions in a rule",
            n,
            MAX_CONDITIONS,
        ) {
            return None;
        }
        let before = self.diags.len();
        let mut scope = Scope::default();
        let mut conds = Vec::new();
        let mut cond_text = Vec::new();
        for (i, c) in rule.conditions.iter().enumerate() {
            cond_text.push(syntax::condition(c));
            if let Some(rc) = self.condition(file, c, i as u16, &mut scope, false) {
                conds.push(rc);
            }
        }
        let mut actions = Vec::new();
        for a in &rule.actions {
            if let Some(ra) = self.action(file, rule.kind, a, &mut scope, &conds) {
                actions.push(ra);
            }
        }
        if self.diags.len() != before {
            return None;
        }
        Some(Rule {
            name: rule.name.text.clone(),
            kind: rule.kind,
            tier: Tier::WRITTEN,
            salience: rule.salience,
            conds,
            cond_text,
            actions,
            vars: scope.vars.into_iter().collect(),
            origin,
            classes: rule
                .conditions
                .iter()
                .filter_map(|c| match c {
                    Condition::Isa { class, .. } => Some(class.text.clone()),
                    _ => None,
                })
                .collect(),
        })
    }

    pub(super) fn term_constraint(&mut self, t: &Term) -> Option<Constraint> {
        match t {
            Term::Var(n) => Some(Constraint::Var(n.clone())),
            Term::Lit(l, s) => Some(Constraint::Lit(l.clone(), *s)),
            Term::Any(_) => None,
        }
    }

    pub(super) fn cmp_constraint(op: CmpOp, value: &Expr) -> Constraint {
        match (op, value) {
            (CmpOp::Eq, Expr::Var(n)) => Constraint::Var(n.clone()),
            (CmpOp::Eq, Expr::Lit(l, s)) => Constraint::Lit(l.clone(), *s),
            (CmpOp::Ne, Expr::Lit(l, s)) => {
                Constraint::Not(Box::new(Constraint::Lit(l.clone(), *s)))
            }
            _ => Constraint::Cmp(op, value.clone()),
        }
    }

    pub(super) fn condition(
        &mut self,
        file: &str,
        c: &Condition,
        idx: u16,
        scope: &mut Scope,
        negated: bool,
    ) -> Option<RCond> {
        let (template, slots): (TemplateId, Vec<(u16, Constraint)>) = match c {
            Condition::Not(span, inner) => {
                if negated || matches!(**inner, Condition::Test(..) | Condition::Attribute(_)) {
                    self.err(
                        file,
                        *span,
                        "`not` followed by a pattern",
                        "a nested `not` or a test",
                    );
                    return None;
                }
                // Variables first bound inside `not` are local to it.
                let saved = scope.vars.clone();
                let r = self.condition(file, inner, idx, scope, true);
                scope.vars = saved;
                return r;
            }
            Condition::Test(_, e) => {
                return Some(RCond::Test(self.expr(file, e, scope, Some(idx))));
            }
            Condition::Attribute(a) => {
                let e = Expr::Bin(
                    BinOp::Cmp(a.op),
                    Box::new(Expr::Attr(a.var.clone(), a.attribute.clone())),
                    Box::new(a.value.clone()),
                );
                return Some(RCond::Test(self.expr(file, &e, scope, Some(idx))));
            }
            Condition::Pattern {
                binding,
                template,
                slots,
            } => {
                let t = self.template(file, template)?;
                if let Some(b) = binding {
                    if negated {
                        self.err(
                            file,
                            b.span,
                            "a pattern without a fact variable inside `not`",
                            &format!("`?{}`", b.text),
                        );
                    } else if scope.vars.contains_key(&b.text) {
                        self.err(
                            file,
                            b.span,
                            "a new fact variable",
                            &format!("`?{}`, already bound", b.text),
                        );
                    } else {
                        scope.vars.insert(
                            b.text.clone(),
                            VarLoc {
                                cond: idx,
                                slot: FACT_SLOT,
                            },
                        );
                    }
                }
                let mut out = Vec::new();
                for (n, c) in slots {
                    let s = self.slot(file, t, n)?;
                    out.push((s, c.clone()));
                }
                (t, out)
            }
            Condition::Operation { terms, .. } => {
                let mut out = Vec::new();
                for (i, t) in terms.iter().enumerate() {
                    if let Some(c) = self.term_constraint(t) {
                        out.push((i as u16, c));
                    }
                }
                (OPERATION, out)
            }
            Condition::State(t) => {
                let mut out = Vec::new();
                if let Some(c) = self.term_constraint(&t.object) {
                    out.push((0, c));
                }
                out.push((
                    1,
                    Constraint::Lit(Literal::Sym(t.attribute.text.clone()), t.attribute.span),
                ));
                out.push((2, Self::cmp_constraint(t.op, &t.value)));
                (STATE, out)
            }
            Condition::Sensor {
                name, op, value, ..
            } => {
                let out = vec![
                    (
                        0,
                        Constraint::Lit(Literal::Sym(name.text.clone()), name.span),
                    ),
                    (1, Self::cmp_constraint(*op, value)),
                ];
                (SENSOR, out)
            }
            Condition::Isa { var, class } => {
                let sym = self.symbols.intern(&class.text);
                let mut alpha = vec![SlotTest {
                    slot: 1,
                    pred: Pred::IsA(sym),
                }];
                let mut beta = Vec::new();
                self.bind_or_test(file, var, 0, idx, scope, &mut alpha, &mut beta, negated);
                return Some(RCond::Pattern(RPattern {
                    template: OBJECT,
                    negated,
                    alpha,
                    beta,
                }));
            }
        };
        let mut alpha = Vec::new();
        let mut beta = Vec::new();
        for (slot, c) in &slots {
            self.slot_constraint(file, c, *slot, idx, scope, &mut alpha, &mut beta, negated);
        }
        Some(RCond::Pattern(RPattern {
            template,
            negated,
            alpha,
            beta,
        }))
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn bind_or_test(
        &mut self,
        _file: &str,
        var: &Name,
        slot: u16,
        idx: u16,
        scope: &mut Scope,
        _alpha: &mut Vec<SlotTest>,
        beta: &mut Vec<SlotTest>,
        _negated: bool,
    ) {
        match scope.vars.get(&var.text) {
            Some(loc) if loc.slot == FACT_SLOT => {
                beta.push(SlotTest {
                    slot,
                    pred: Pred::Eq(RExpr::Var(*loc)),
                });
            }
            Some(loc) => beta.push(SlotTest {
                slot,
                pred: Pred::Eq(RExpr::Var(*loc)),
            }),
            None => {
                scope
                    .vars
                    .insert(var.text.clone(), VarLoc { cond: idx, slot });
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn slot_constraint(
        &mut self,
        file: &str,
        c: &Constraint,
        slot: u16,
        idx: u16,
        scope: &mut Scope,
        alpha: &mut Vec<SlotTest>,
        beta: &mut Vec<SlotTest>,
        negated: bool,
    ) {
        match c {
            Constraint::Var(v) => {
                self.bind_or_test(file, v, slot, idx, scope, alpha, beta, negated)
            }
            Constraint::And(parts) => {
                for p in parts {
                    self.slot_constraint(file, p, slot, idx, scope, alpha, beta, negated);
                }
            }
            other => {
                let pred = self.pred(file, other, scope, idx);
                let test = SlotTest { slot, pred };
                if test.pred.is_const() {
                    alpha.push(test)
                } else {
                    beta.push(test)
                }
            }
        }
    }

    pub(super) fn pred(&mut self, file: &str, c: &Constraint, scope: &mut Scope, idx: u16) -> Pred {
        match c {
            Constraint::Var(v) => match scope.vars.get(&v.text) {
                Some(loc) => Pred::Eq(RExpr::Var(*loc)),
                None => {
                    self.err(
                        file,
                        v.span,
                        "a variable bound earlier (variables cannot be bound inside `~` or `|`)",
                        &format!("unbound `?{}`", v.text),
                    );
                    Pred::Eq(RExpr::Lit(Value::Nil))
                }
            },
            Constraint::Lit(l, _) => Pred::Eq(RExpr::Lit(self.lit(l))),
            Constraint::Not(inner) => Pred::Not(Box::new(self.pred(file, inner, scope, idx))),
            Constraint::Cmp(op, e) => Pred::Cmp(*op, self.expr(file, e, scope, Some(idx))),
            Constraint::Or(ps) => {
                Pred::Or(ps.iter().map(|p| self.pred(file, p, scope, idx)).collect())
            }
            Constraint::And(ps) => {
                Pred::And(ps.iter().map(|p| self.pred(file, p, scope, idx)).collect())
            }
        }
    }

    /// Reports a call of `callee` with `given` arguments where it takes `arity`.
    fn check_arity(&mut self, file: &str, callee: &Name, arity: usize, given: usize) {
        if arity != given {
            self.err(
                file,
                callee.span,
                &format!("{arity} argument(s) to `{}`", callee.text),
                &given.to_string(),
            );
        }
    }

    /// Resolves an expression. `cond` is the index of the condition being resolved (variables
    /// bound by it are visible: they read the candidate fact), or `None` on the right-hand side.
    #[allow(clippy::only_used_in_recursion)]
    pub(super) fn expr(
        &mut self,
        file: &str,
        e: &Expr,
        scope: &mut Scope,
        cond: Option<u16>,
    ) -> RExpr {
        match e {
            Expr::Lit(l, _) => RExpr::Lit(self.lit(l)),
            Expr::Var(n) => self.var_expr(file, n, scope),
            Expr::Attr(v, a) => {
                let obj = self.var_expr(file, v, scope);
                RExpr::Attr(Box::new(obj), self.symbols.intern(&a.text))
            }
            Expr::Call(n, args) => {
                let rargs: Vec<RExpr> = args
                    .iter()
                    .map(|a| self.expr(file, a, scope, cond))
                    .collect();
                if let Some((b, arity)) = Builtin::lookup(&n.text) {
                    self.check_arity(file, n, arity, rargs.len());
                    return RExpr::Builtin(b, rargs);
                }
                if let Some((id, arity)) = self.function_index.get(&n.text).copied() {
                    self.check_arity(file, n, arity, rargs.len());
                    return RExpr::User(id, rargs);
                }
                if rargs.len() == 1 {
                    // An unknown one-argument call is a symbolic position such as `pre(?g)`.
                    let kind = self.symbols.intern(&n.text);
                    let mut it = rargs.into_iter();
                    return RExpr::Pos(kind, Box::new(it.next().unwrap_or(RExpr::Lit(Value::Nil))));
                }
                self.err(
                    file,
                    n.span,
                    "a built-in, a declared function or a position `name(?object)`",
                    &format!("`{}`", n.text),
                );
                RExpr::Lit(Value::Nil)
            }
            Expr::Bin(op, a, b) => {
                let a = self.expr(file, a, scope, cond);
                let b = self.expr(file, b, scope, cond);
                RExpr::Bin(*op, Box::new(a), Box::new(b))
            }
            Expr::Neg(_, a) => RExpr::Neg(Box::new(self.expr(file, a, scope, cond))),
            Expr::Not(_, a) => RExpr::Not(Box::new(self.expr(file, a, scope, cond))),
            Expr::If(_, c, a, b) => {
                let c = self.expr(file, c, scope, cond);
                let a = self.expr(file, a, scope, cond);
                let b = self.expr(file, b, scope, cond);
                RExpr::If(Box::new(c), Box::new(a), Box::new(b))
            }
            Expr::Let(v, a, b) => {
                let a = self.expr(file, a, scope, cond);
                let slot = scope.locals.len() as u16;
                scope.locals.push(v.text.clone());
                scope.max_locals = scope.max_locals.max(scope.locals.len() as u16);
                let b = self.expr(file, b, scope, cond);
                scope.locals.pop();
                RExpr::Let(slot, Box::new(a), Box::new(b))
            }
        }
    }

    pub(super) fn var_expr(&mut self, file: &str, n: &Name, scope: &Scope) -> RExpr {
        if let Some(i) = scope.locals.iter().rposition(|l| *l == n.text) {
            return RExpr::Local(i as u16);
        }
        match scope.vars.get(&n.text) {
            Some(loc) => RExpr::Var(*loc),
            None => {
                self.err(
                    file,
                    n.span,
                    "a variable bound by an earlier condition",
                    &format!("unbound `?{}`", n.text),
                );
                RExpr::Lit(Value::Nil)
            }
        }
    }

    pub(super) fn fact_var(&mut self, file: &str, n: &Name, scope: &Scope) -> Option<u16> {
        match scope.vars.get(&n.text) {
            Some(loc) if loc.slot == FACT_SLOT => Some(loc.cond),
            _ => {
                self.err(
                    file,
                    n.span,
                    "a fact variable bound with `?f <- pattern`",
                    &format!("`?{}`", n.text),
                );
                None
            }
        }
    }

    pub(super) fn action(
        &mut self,
        file: &str,
        kind: RuleKind,
        a: &Action,
        scope: &mut Scope,
        conds: &[RCond],
    ) -> Option<RAction> {
        Some(match a {
            Action::Action(n) => {
                if kind != RuleKind::Action {
                    self.err(
                        file,
                        n.span,
                        "`action` only in rules of kind action",
                        &format!("a rule of kind {}", kind.keyword()),
                    );
                    return None;
                }
                RAction::Action(self.symbols.intern(&n.text))
            }
            Action::Param(n, e) => {
                if kind != RuleKind::Parameter {
                    self.err(
                        file,
                        n.span,
                        "`param` only in rules of kind parameter",
                        &format!("a rule of kind {}", kind.keyword()),
                    );
                    return None;
                }
                let e = self.expr(file, e, scope, None);
                RAction::Param(self.symbols.intern(&n.text), e)
            }
            Action::Set(o, attr, e) => {
                let obj = match o {
                    Term::Var(n) => self.var_expr(file, n, scope),
                    Term::Lit(l, _) => RExpr::Lit(self.lit(l)),
                    Term::Any(s) => {
                        self.err(file, *s, "an object name or variable", "`_`");
                        return None;
                    }
                };
                let e = self.expr(file, e, scope, None);
                RAction::Set(obj, self.symbols.intern(&attr.text), e)
            }
            Action::Assert(t, slots) => {
                let tid = self.template(file, t)?;
                let mut out = Vec::new();
                for (n, e) in slots {
                    let s = self.slot(file, tid, n)?;
                    out.push((s, self.expr(file, e, scope, None)));
                }
                RAction::Assert(tid, out)
            }
            Action::Retract(v) => RAction::Retract(self.fact_var(file, v, scope)?),
            Action::Modify(v, slots) => {
                let cond = self.fact_var(file, v, scope)?;
                // The slots are those of the template of the pattern the variable is bound to.
                let Some(RCond::Pattern(RPattern { template, .. })) = conds.get(cond as usize)
                else {
                    return None;
                };
                let template = *template;
                let mut out = Vec::new();
                for (n, e) in slots {
                    let s = self.slot(file, template, n)?;
                    out.push((s, self.expr(file, e, scope, None)));
                }
                RAction::Modify(cond, out)
            }
            Action::Halt(_) => RAction::Halt,
        })
    }

    pub(super) fn fact(&mut self, file: &str, f: &FactDecl) -> Option<(TemplateId, Vec<Value>)> {
        let mut empty_scope = Scope::default();
        match f {
            FactDecl::Template(t, slots) => {
                let tid = self.template(file, t)?;
                let mut values = vec![Value::Nil; self.templates[tid as usize].slots.len()];
                for (n, l) in slots {
                    let s = self.slot(file, tid, n)?;
                    values[s as usize] = self.lit(l);
                }
                Some((tid, values))
            }
            FactDecl::State(o, a, e) => {
                let v = self.expr(file, e, &mut empty_scope, None);
                let v = match eval_const(&v, &self.symbols) {
                    Some(v) => v,
                    None => {
                        self.err(
                            file,
                            e.span(),
                            "a constant or a position such as `pre(probe_1)`",
                            "an expression",
                        );
                        return None;
                    }
                };
                Some((
                    STATE,
                    vec![
                        Value::Sym(self.symbols.intern(&o.text)),
                        Value::Sym(self.symbols.intern(&a.text)),
                        v,
                    ],
                ))
            }
            FactDecl::Operation(_, [a, b, c]) => Some((
                OPERATION,
                vec![
                    Value::Sym(self.symbols.intern(&a.text)),
                    Value::Sym(self.symbols.intern(&b.text)),
                    Value::Sym(self.symbols.intern(&c.text)),
                ],
            )),
            FactDecl::Sensor(n, l) => Some((
                SENSOR,
                vec![Value::Sym(self.symbols.intern(&n.text)), self.lit(l)],
            )),
        }
    }
}
