//! Conditions (with their slot constraints), actions and expressions, by precedence
//! climbing.

use super::*;

impl Parser<'_> {
    pub(super) fn condition(&mut self) -> PResult<Condition> {
        self.nested(Self::condition_inner)
    }

    pub(super) fn condition_inner(&mut self) -> PResult<Condition> {
        match self.peek().clone() {
            Tok::Ident(s) if s == "not" => {
                let span = self.bump().1;
                let inner = self.condition()?;
                Ok(Condition::Not(span, Box::new(inner)))
            }
            Tok::Ident(s) if s == "test" => {
                let span = self.bump().1;
                Ok(Condition::Test(span, self.expr()?))
            }
            Tok::Ident(s) if s == "operation" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let a = self.term("an operator, variable or `_`")?;
                let b = self.term("a gripped object, variable or `_`")?;
                let c = self.term("a target object, variable or `_`")?;
                Ok(Condition::Operation {
                    span,
                    terms: [a, b, c],
                })
            }
            Tok::Ident(s) if s == "state" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let object = self.term("an object name or variable")?;
                self.expect_punct(".")?;
                let attribute = self.ident("an attribute name")?;
                let Some(op) = self.cmp_op() else {
                    return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                };
                let value = self.expr_no_cmp()?;
                Ok(Condition::State(StateTest {
                    span,
                    object,
                    attribute,
                    op,
                    value,
                }))
            }
            Tok::Ident(s) if s == "sensor" && !matches!(self.peek_at(1), Tok::Punct("(")) => {
                let span = self.bump().1;
                let name = self.ident("a sensor name")?;
                let Some(op) = self.cmp_op() else {
                    return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                };
                let value = self.expr_no_cmp()?;
                Ok(Condition::Sensor {
                    span,
                    name,
                    op,
                    value,
                })
            }
            Tok::Var(v) => {
                let var = Name {
                    text: v,
                    span: self.bump().1,
                };
                if self.eat_punct("<-") {
                    let template = self.ident("a template name")?;
                    let slots = self.slot_constraints()?;
                    return Ok(Condition::Pattern {
                        binding: Some(var),
                        template,
                        slots,
                    });
                }
                if self.is_kw("isa") {
                    self.bump();
                    let class = self.ident("a class name")?;
                    return Ok(Condition::Isa { var, class });
                }
                if self.eat_punct(".") {
                    let attribute = self.ident("an attribute name")?;
                    let Some(op) = self.cmp_op() else {
                        return self.error("a comparison (`==`, `!=`, `<`, `<=`, `>`, `>=`)");
                    };
                    let value = self.expr_no_cmp()?;
                    return Ok(Condition::Attribute(AttributeTest {
                        var,
                        attribute,
                        op,
                        value,
                    }));
                }
                self.error("`<-`, `isa` or `.` after a variable")
            }
            Tok::Ident(_) if !matches!(self.peek_at(1), Tok::Punct("(")) => {
                self.error("a condition or `then`")
            }
            Tok::Ident(_) => {
                let template = self.ident("a condition")?;
                let slots = self.slot_constraints()?;
                Ok(Condition::Pattern {
                    binding: None,
                    template,
                    slots,
                })
            }
            _ => self.error("a condition"),
        }
    }

    pub(super) fn slot_constraints(&mut self) -> PResult<Vec<(Name, Constraint)>> {
        self.paren_list(|p| p.named("a slot name", ":", Self::constraint))
    }

    pub(super) fn enter(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > 200 {
            self.depth -= 1;
            return self.error("less deeply nested input");
        }
        Ok(())
    }

    pub(super) fn constraint(&mut self) -> PResult<Constraint> {
        self.nested(Self::constraint_and)
    }

    pub(super) fn constraint_and(&mut self) -> PResult<Constraint> {
        self.constraint_chain("&", Self::constraint_or, Constraint::And)
    }

    pub(super) fn constraint_or(&mut self) -> PResult<Constraint> {
        self.constraint_chain("|", Self::constraint_unit, Constraint::Or)
    }

    /// `part (sep part)*`: a part alone, or all of them joined by `join`.
    fn constraint_chain(
        &mut self,
        sep: &str,
        part: fn(&mut Self) -> PResult<Constraint>,
        join: fn(Vec<Constraint>) -> Constraint,
    ) -> PResult<Constraint> {
        let mut parts = vec![part(self)?];
        while self.eat_punct(sep) {
            parts.push(part(self)?);
        }
        Ok(if parts.len() == 1 {
            parts.remove(0)
        } else {
            join(parts)
        })
    }

    pub(super) fn constraint_unit(&mut self) -> PResult<Constraint> {
        if self.eat_punct("~") {
            let inner = self.nested(Self::constraint_unit)?;
            return Ok(Constraint::Not(Box::new(inner)));
        }
        if let Some(op) = self.cmp_op() {
            return Ok(Constraint::Cmp(op, self.expr_no_cmp()?));
        }
        if self.eat_punct("(") {
            let c = self.constraint()?;
            self.expect_punct(")")?;
            return Ok(c);
        }
        match self.peek().clone() {
            Tok::Var(s) => {
                let span = self.bump().1;
                Ok(Constraint::Var(Name { text: s, span }))
            }
            _ => {
                let span = self.span();
                let lit =
                    self.literal("a slot constraint (variable, constant, `~`, comparison or `(`)")?;
                Ok(Constraint::Lit(lit, span))
            }
        }
    }

    pub(super) fn action(&mut self) -> PResult<Action> {
        match self.peek().clone() {
            Tok::Ident(s) => match s.as_str() {
                "action" => {
                    self.bump();
                    Ok(Action::Action(self.ident("an action type")?))
                }
                "param" => {
                    self.bump();
                    let name = self.ident("a parameter name")?;
                    self.expect_punct("=")?;
                    Ok(Action::Param(name, self.expr()?))
                }
                "set" => {
                    self.bump();
                    let object = self.term("an object name or variable")?;
                    self.expect_punct(".")?;
                    let attribute = self.ident("an attribute name")?;
                    self.expect_punct("=")?;
                    Ok(Action::Set(object, attribute, self.expr()?))
                }
                "assert" => {
                    self.bump();
                    let template = self.ident("a template name")?;
                    Ok(Action::Assert(template, self.slot_exprs()?))
                }
                "retract" => {
                    self.bump();
                    Ok(Action::Retract(self.var("a fact variable")?))
                }
                "modify" => {
                    self.bump();
                    let var = self.var("a fact variable")?;
                    Ok(Action::Modify(var, self.slot_exprs()?))
                }
                "halt" => Ok(Action::Halt(self.bump().1)),
                _ => self.error(
                    "an action (`action`, `param`, `set`, `assert`, `retract`, `modify`, `halt`)",
                ),
            },
            _ => self.error(
                "an action (`action`, `param`, `set`, `assert`, `retract`, `modify`, `halt`)",
            ),
        }
    }

    pub(super) fn slot_exprs(&mut self) -> PResult<Vec<(Name, Expr)>> {
        self.paren_list(|p| p.named("a slot name", ":", Self::expr))
    }

    pub(super) fn expr(&mut self) -> PResult<Expr> {
        self.nested(|p| p.expr_inner(0))
    }

    /// An expression without top-level comparisons or boolean operators (used after a
    /// comparison operator in conditions).
    pub(super) fn expr_no_cmp(&mut self) -> PResult<Expr> {
        self.nested(|p| p.expr_inner(5))
    }

    pub(super) fn peek_binop(&self) -> Option<BinOp> {
        Some(match self.peek() {
            Tok::Punct("+") => BinOp::Add,
            Tok::Punct("-") => BinOp::Sub,
            Tok::Punct("*") => BinOp::Mul,
            Tok::Punct("/") => BinOp::Div,
            Tok::Punct("%") => BinOp::Rem,
            Tok::Punct("==") => BinOp::Cmp(CmpOp::Eq),
            Tok::Punct("!=") => BinOp::Cmp(CmpOp::Ne),
            Tok::Punct("<") => BinOp::Cmp(CmpOp::Lt),
            Tok::Punct("<=") => BinOp::Cmp(CmpOp::Le),
            Tok::Punct(">") => BinOp::Cmp(CmpOp::Gt),
            Tok::Punct(">=") => BinOp::Cmp(CmpOp::Ge),
            Tok::Ident(s) if s == "and" => BinOp::And,
            Tok::Ident(s) if s == "or" => BinOp::Or,
            _ => return None,
        })
    }

    pub(super) fn expr_inner(&mut self, min_prec: u8) -> PResult<Expr> {
        let mut lhs = self.unary()?;
        // Each operator folded into `lhs` makes the tree one level deeper, so a chain such as
        // `1 + 1 + … + 1` counts against the nesting limit like parentheses do: every later
        // stage (resolver, printer, evaluator) recurses over the tree.
        let mut folded = 0;
        let result = loop {
            let Some(op) = self.peek_binop() else {
                break Ok(lhs);
            };
            let prec = op.precedence();
            if prec < min_prec {
                break Ok(lhs);
            }
            if self.enter().is_err() {
                break Err(());
            }
            folded += 1;
            self.bump();
            let rhs = match self.expr_inner(prec + 1) {
                Ok(rhs) => rhs,
                Err(()) => break Err(()),
            };
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs));
            // Comparisons do not chain.
            if matches!(op, BinOp::Cmp(_)) && matches!(self.peek_binop(), Some(BinOp::Cmp(_))) {
                break self.error("`and`, `or` or `)` (comparisons do not chain)");
            }
        };
        self.depth -= folded;
        result
    }

    pub(super) fn unary(&mut self) -> PResult<Expr> {
        self.nested(Self::unary_inner)
    }

    pub(super) fn unary_inner(&mut self) -> PResult<Expr> {
        match self.peek().clone() {
            Tok::Punct("-") => {
                let span = self.bump().1;
                match self.peek().clone() {
                    Tok::Int(i) => {
                        self.bump();
                        Ok(Expr::Lit(Literal::Int(-i), span))
                    }
                    Tok::Float(x) => {
                        self.bump();
                        Ok(Expr::Lit(Literal::Float(-x), span))
                    }
                    _ => Ok(Expr::Neg(span, Box::new(self.unary()?))),
                }
            }
            Tok::Ident(s) if s == "not" => {
                let span = self.bump().1;
                Ok(Expr::Not(span, Box::new(self.expr_inner(3)?)))
            }
            Tok::Ident(s) if s == "if" => {
                let span = self.bump().1;
                let c = self.expr()?;
                self.expect_kw("then")?;
                let a = self.expr()?;
                self.expect_kw("else")?;
                let b = self.expr()?;
                Ok(Expr::If(span, Box::new(c), Box::new(a), Box::new(b)))
            }
            Tok::Ident(s) if s == "let" => {
                self.bump();
                let v = self.var("a variable")?;
                self.expect_punct("=")?;
                let a = self.expr()?;
                self.expect_kw("in")?;
                let b = self.expr()?;
                Ok(Expr::Let(v, Box::new(a), Box::new(b)))
            }
            Tok::Punct("(") => {
                self.bump();
                let e = self.expr()?;
                self.expect_punct(")")?;
                Ok(e)
            }
            Tok::Var(v) => {
                let name = Name {
                    text: v,
                    span: self.bump().1,
                };
                if self.is_punct(".") && matches!(self.peek_at(1), Tok::Ident(_)) {
                    self.bump();
                    let attr = self.ident("an attribute name")?;
                    return Ok(Expr::Attr(name, attr));
                }
                Ok(Expr::Var(name))
            }
            Tok::Ident(s)
                if !RESERVED.contains(&s.as_str())
                    && matches!(self.peek_at(1), Tok::Punct("(")) =>
            {
                let name = Name {
                    text: s,
                    span: self.bump().1,
                };
                // The `(` the guard saw opens the arguments.
                let args = self.paren_list(Self::expr)?;
                Ok(Expr::Call(name, args))
            }
            Tok::Ident(_) | Tok::Int(_) | Tok::Float(_) | Tok::Str(_) => {
                let span = self.span();
                Ok(Expr::Lit(self.literal("an expression")?, span))
            }
            _ => self.error("an expression"),
        }
    }
}
