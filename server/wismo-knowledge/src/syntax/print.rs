//! The printer: an AST back into rule text that parses to the same AST (parse → print →
//! parse is the identity), used for snapshots and for the rule text the recorder writes.

use crate::text::{format_float, write_symbol};

use super::*;

/// Prints a source file in canonical form.
pub fn print(file: &SourceFile) -> String {
    let mut out = String::new();
    for (i, item) in file.items.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        print_item(&mut out, item);
    }
    out
}

fn lit(l: &Literal) -> String {
    let mut s = String::new();
    match l {
        Literal::Nil => s.push_str("nil"),
        Literal::Int(i) => s.push_str(&i.to_string()),
        Literal::Float(x) => s.push_str(&format_float(*x)),
        Literal::Sym(name) => {
            let _ = write_symbol(&mut s, name);
        }
    }
    s
}

fn term(t: &Term) -> String {
    match t {
        Term::Var(n) => format!("?{}", n.text),
        Term::Lit(l, _) => lit(l),
        Term::Any(_) => "_".to_string(),
    }
}

fn print_item(out: &mut String, item: &Item) {
    match item {
        Item::Template(t) => {
            let slots: Vec<&str> = t.slots.iter().map(|s| s.text.as_str()).collect();
            out.push_str(&format!("template {}({})\n", t.name.text, slots.join(", ")));
        }
        Item::Function(f) => {
            let params: Vec<String> = f.params.iter().map(|p| format!("?{}", p.text)).collect();
            out.push_str(&format!(
                "function {}({}) =\n  {}\n",
                f.name.text,
                params.join(", "),
                expr(&f.body)
            ));
        }
        Item::Rule(r) => {
            out.push_str(&format!("rule {}", r.name.text));
            if r.kind != RuleKind::General {
                out.push_str(&format!("  kind {}", r.kind.keyword()));
            }
            if r.salience != 0 {
                out.push_str(&format!("  salience {}", r.salience));
            }
            out.push_str("\n  when");
            for (i, c) in r.conditions.iter().enumerate() {
                if i > 0 {
                    out.push_str("\n      ");
                }
                out.push(' ');
                out.push_str(&condition(c));
            }
            out.push_str("\n  then");
            for (i, a) in r.actions.iter().enumerate() {
                if i > 0 {
                    out.push_str("\n      ");
                }
                out.push(' ');
                out.push_str(&action(a));
            }
            out.push('\n');
        }
        Item::Facts(f) => {
            out.push_str("facts\n");
            for fact in &f.facts {
                out.push_str("  ");
                match fact {
                    FactDecl::Template(t, slots) => {
                        let s: Vec<String> = slots
                            .iter()
                            .map(|(n, l)| format!("{}: {}", n.text, lit(l)))
                            .collect();
                        out.push_str(&format!("{}({})", t.text, s.join(", ")));
                    }
                    FactDecl::State(o, a, v) => {
                        out.push_str(&format!("state {}.{} = {}", o.text, a.text, expr(v)))
                    }
                    FactDecl::Operation(_, [a, b, c]) => {
                        out.push_str(&format!("operation {} {} {}", a.text, b.text, c.text))
                    }
                    FactDecl::Sensor(n, v) => {
                        out.push_str(&format!("sensor {} = {}", n.text, lit(v)))
                    }
                }
                out.push('\n');
            }
        }
        Item::Class(c) => {
            out.push_str(&format!("class {}", c.name.text));
            if let Some(p) = &c.parent {
                out.push_str(&format!(" < {}", p.text));
            }
            if !c.attributes.is_empty() {
                out.push_str(&format!(" attributes({})", attrs(&c.attributes)));
            }
            if !c.positions.is_empty() {
                let p: Vec<&str> = c.positions.iter().map(|p| p.text.as_str()).collect();
                out.push_str(&format!(" positions({})", p.join(", ")));
            }
            out.push('\n');
        }
        Item::Instance(i) => {
            out.push_str(&format!("instance {} : {}", i.name.text, i.class.text));
            if let Some(p) = &i.part_of {
                out.push_str(&format!(" part_of {}", p.text));
            }
            if !i.attributes.is_empty() {
                out.push_str(&format!(" attributes({})", attrs(&i.attributes)));
            }
            out.push('\n');
        }
        Item::Operator(o) => print_operator(out, o),
    }
}

fn print_operator(out: &mut String, o: &OperatorDecl) {
    let mut summary = String::new();
    let _ = write_symbol(&mut summary, &o.summary);
    // A summary is always quoted, even one word, so that it reads back as the summary.
    if !summary.starts_with('"') {
        summary = format!("\"{summary}\"");
    }
    out.push_str(&format!(
        "operator {}\n  summary {summary}\n  roles gripped ?{} isa {}, target ?{} isa {}\n  goal",
        o.name.text,
        o.gripped.var.text,
        o.gripped.class.text,
        o.target.var.text,
        o.target.class.text
    ));
    for (i, c) in o.goal.iter().enumerate() {
        if i > 0 {
            out.push_str("\n      ");
        }
        out.push(' ');
        out.push_str(&condition(c));
    }
    if !o.checks.is_empty() {
        let checks: Vec<String> = o.checks.iter().map(expr).collect();
        out.push_str(&format!("\n  check {}", checks.join(", ")));
    }
    out.push('\n');
}

fn attrs(a: &[(Name, Literal)]) -> String {
    let v: Vec<String> = a
        .iter()
        .map(|(n, l)| format!("{} = {}", n.text, lit(l)))
        .collect();
    v.join(", ")
}

pub(crate) fn condition(c: &Condition) -> String {
    match c {
        Condition::Pattern {
            binding,
            template,
            slots,
        } => {
            let mut s = String::new();
            if let Some(b) = binding {
                s.push_str(&format!("?{} <- ", b.text));
            }
            let sl: Vec<String> = slots
                .iter()
                .map(|(n, c)| format!("{}: {}", n.text, constraint(c, 0)))
                .collect();
            s.push_str(&format!("{}({})", template.text, sl.join(", ")));
            s
        }
        Condition::Operation { terms, .. } => {
            format!(
                "operation {} {} {}",
                term(&terms[0]),
                term(&terms[1]),
                term(&terms[2])
            )
        }
        Condition::State(t) => format!(
            "state {}.{} {} {}",
            term(&t.object),
            t.attribute.text,
            t.op.text(),
            expr_prec(&t.value, 5)
        ),
        Condition::Sensor {
            name, op, value, ..
        } => {
            format!("sensor {} {} {}", name.text, op.text(), expr_prec(value, 5))
        }
        Condition::Isa { var, class } => format!("?{} isa {}", var.text, class.text),
        Condition::Attribute(a) => format!(
            "?{}.{} {} {}",
            a.var.text,
            a.attribute.text,
            a.op.text(),
            expr_prec(&a.value, 5)
        ),
        Condition::Not(_, inner) => format!("not {}", condition(inner)),
        Condition::Test(_, e) => format!("test {}", expr(e)),
    }
}

/// Prints a constraint; `level` 0 = inside `&`, 1 = inside `|`, 2 = unit.
fn constraint(c: &Constraint, level: u8) -> String {
    match c {
        Constraint::Var(n) => format!("?{}", n.text),
        Constraint::Lit(l, _) => lit(l),
        Constraint::Not(inner) => format!("~{}", constraint(inner, 2)),
        Constraint::Cmp(op, e) => {
            let s = format!("{} {}", op.text(), expr_prec(e, 5));
            if level >= 1 { format!("({s})") } else { s }
        }
        Constraint::Or(parts) => {
            let v: Vec<String> = parts.iter().map(|p| constraint(p, 2)).collect();
            let s = v.join(" | ");
            if level >= 2 { format!("({s})") } else { s }
        }
        Constraint::And(parts) => {
            let v: Vec<String> = parts.iter().map(|p| constraint(p, 1)).collect();
            let s = v.join(" & ");
            if level >= 1 { format!("({s})") } else { s }
        }
    }
}

fn action(a: &Action) -> String {
    let slots = |s: &[(Name, Expr)]| {
        let v: Vec<String> = s
            .iter()
            .map(|(n, e)| format!("{}: {}", n.text, expr(e)))
            .collect();
        v.join(", ")
    };
    match a {
        Action::Action(n) => format!("action {}", n.text),
        Action::Param(n, e) => format!("param {} = {}", n.text, expr(e)),
        Action::Set(o, at, e) => format!("set {}.{} = {}", term(o), at.text, expr(e)),
        Action::Assert(t, s) => format!("assert {}({})", t.text, slots(s)),
        Action::Retract(v) => format!("retract ?{}", v.text),
        Action::Modify(v, s) => format!("modify ?{}({})", v.text, slots(s)),
        Action::Halt(_) => "halt".to_string(),
    }
}

/// Prints an expression.
pub(crate) fn expr(e: &Expr) -> String {
    expr_prec(e, 0)
}

/// Prints an expression that must bind at least as tightly as `min_prec`.
fn expr_prec(e: &Expr, min_prec: u8) -> String {
    match e {
        Expr::Lit(l, _) => lit(l),
        Expr::Var(n) => format!("?{}", n.text),
        Expr::Attr(v, a) => format!("?{}.{}", v.text, a.text),
        Expr::Call(n, args) => {
            let a: Vec<String> = args.iter().map(expr).collect();
            format!("{}({})", n.text, a.join(", "))
        }
        Expr::Bin(op, a, b) => {
            let p = op.precedence();
            // Comparisons do not chain, so one on the left of another keeps its parentheses.
            let left = if matches!(op, BinOp::Cmp(_)) {
                p + 1
            } else {
                p
            };
            let s = format!(
                "{} {} {}",
                expr_prec(a, left),
                op.text(),
                expr_prec(b, p + 1)
            );
            if p < min_prec { format!("({s})") } else { s }
        }
        // A negated numeric literal is parenthesised so that it does not read back as a
        // negative literal.
        Expr::Neg(_, a) if matches!(**a, Expr::Lit(Literal::Int(_) | Literal::Float(_), _)) => {
            format!("-({})", expr(a))
        }
        Expr::Neg(_, a) => format!("-{}", expr_prec(a, 7)),
        Expr::Not(_, a) => {
            let s = format!("not {}", expr_prec(a, 3));
            if 3 < min_prec { format!("({s})") } else { s }
        }
        Expr::If(_, c, a, b) => {
            let s = format!("if {} then {} else {}", expr(c), expr(a), expr(b));
            if min_prec > 0 { format!("({s})") } else { s }
        }
        Expr::Let(v, a, b) => {
            let s = format!("let ?{} = {} in {}", v.text, expr(a), expr(b));
            if min_prec > 0 { format!("({s})") } else { s }
        }
    }
}
