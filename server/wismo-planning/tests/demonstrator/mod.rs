//! The independent teacher: a scripted operator who acts from a demonstration file written as
//! a person demonstrates each substrategy (`tests/demonstrations/*.demo` at the repository
//! root), not from any rule base.

#![allow(dead_code)]

use wismo_planning::{Chosen, Involved, ParamValue, StateFact, StateValue};
use wismo_robot::Operation;

/// One condition of a step's situation: `subject.attribute = value` or `!=`.
#[derive(Clone, Debug)]
struct Look {
    subject: String,
    attribute: String,
    eq: bool,
    value: String,
}

#[derive(Clone, Debug)]
struct Step {
    line: usize,
    situation: Vec<Look>,
    chosen: Chosen,
}

#[derive(Clone, Debug)]
struct Section {
    operators: Vec<String>,
    steps: Vec<Step>,
}

/// The teacher of one demonstration file.
pub struct Demonstrator {
    file: String,
    sections: Vec<Section>,
}

fn role(s: &str) -> Option<Involved> {
    match s {
        "?g" => Some(Involved::Gripped),
        "?t" => Some(Involved::Target),
        _ => None,
    }
}

/// `pre(?g)`, `offset(place(?t), 0, 0, -0.03)`, `?g.grip_force_n`, `2*?g.grip_force_n`, `10`.
fn param(text: &str) -> Result<ParamValue, String> {
    let t = text.replace(' ', "");
    if let Some(inner) = t.strip_prefix("offset(").and_then(|r| r.strip_suffix(')')) {
        let close = inner.find(')').ok_or("offset needs a position")?;
        let ParamValue::Position { kind, of, .. } = param(&inner[..=close])? else {
            return Err(format!("`{text}`: offset of a non-position"));
        };
        let xs: Vec<f64> = inner[close + 1..]
            .trim_start_matches(',')
            .split(',')
            .map(|x| x.parse::<f64>().map_err(|e| format!("`{x}`: {e}")))
            .collect::<Result<_, _>>()?;
        let [x, y, z] = xs[..] else {
            return Err(format!("`{text}`: an offset has three numbers"));
        };
        return Ok(ParamValue::Position {
            kind,
            of,
            offset_m: [x, y, z],
        });
    }
    if let Some((kind, rest)) = t.split_once('(') {
        let who = rest.strip_suffix(')').and_then(role);
        return who
            .map(|of| ParamValue::Position {
                kind: kind.to_owned(),
                of,
                offset_m: [0.0; 3],
            })
            .ok_or_else(|| format!("`{text}`: a position of ?g or ?t"));
    }
    let (factor, attr) = match t.split_once('*') {
        Some((f, a)) => (f.parse::<f64>().map_err(|e| format!("`{f}`: {e}"))?, a),
        None => (1.0, t.as_str()),
    };
    if let Some((who, a)) = attr.split_once('.') {
        let of = role(who).ok_or_else(|| format!("`{text}`: an attribute of ?g or ?t"))?;
        return Ok(ParamValue::Attribute {
            of,
            attribute: a.to_owned(),
            factor,
        });
    }
    t.parse::<f64>()
        .map(ParamValue::Number)
        .map_err(|e| format!("`{text}`: {e}"))
}

/// Splits at commas outside parentheses.
fn split_top(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0;
    let mut cur = String::new();
    for c in s.chars() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur);
    out.into_iter()
        .map(|x| x.trim().to_owned())
        .filter(|x| !x.is_empty())
        .collect()
}

/// `turns=20 max_torque_nm=4` (values may contain spaces inside parentheses).
fn params(s: &str) -> Result<Vec<(String, ParamValue)>, String> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        let (name, after) = rest
            .split_once('=')
            .ok_or_else(|| format!("`{rest}`: parameter=value"))?;
        let mut depth = 0;
        let mut end = after.len();
        for (i, c) in after.char_indices() {
            match c {
                '(' => depth += 1,
                ')' => depth -= 1,
                ' ' if depth == 0 => {
                    end = i;
                    break;
                }
                _ => {}
            }
        }
        out.push((name.trim().to_owned(), param(&after[..end])?));
        rest = after[end..].trim();
    }
    Ok(out)
}

impl Demonstrator {
    /// Reads a demonstration file.
    pub fn parse(file: &str, text: &str) -> Result<Demonstrator, String> {
        let mut sections: Vec<Section> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = |m: String| format!("{file}:{}: {m}", i + 1);
            if let Some(ops) = line.strip_prefix("for ").and_then(|l| l.strip_suffix(':')) {
                sections.push(Section {
                    operators: ops.split_whitespace().map(str::to_owned).collect(),
                    steps: Vec::new(),
                });
                continue;
            }
            let (situation, action) = line
                .split_once("=>")
                .ok_or_else(|| at("a step is `SITUATION => ACTION PARAMETERS`".into()))?;
            let mut looks = Vec::new();
            for cond in split_top(situation) {
                let (lhs, eq, value) = if let Some((l, v)) = cond.split_once("!=") {
                    (l, false, v)
                } else if let Some((l, v)) = cond.split_once('=') {
                    (l, true, v)
                } else {
                    return Err(at(format!("`{cond}`: subject.attribute = value")));
                };
                let (subject, attribute) = lhs
                    .trim()
                    .split_once('.')
                    .ok_or_else(|| at(format!("`{lhs}`: subject.attribute")))?;
                looks.push(Look {
                    subject: subject.to_owned(),
                    attribute: attribute.to_owned(),
                    eq,
                    value: value.trim().replace(' ', ""),
                });
            }
            let action = action.trim();
            let (name, ps) = action.split_once(' ').unwrap_or((action, ""));
            let chosen = Chosen {
                action: name.to_owned(),
                params: params(ps).map_err(at)?,
            };
            let section = sections
                .last_mut()
                .ok_or_else(|| at("a step before any `for …:`".into()))?;
            section.steps.push(Step {
                line: i + 1,
                situation: looks,
                chosen,
            });
        }
        Ok(Demonstrator {
            file: file.to_owned(),
            sections,
        })
    }

    fn section(&self, op: &Operation) -> Option<&Section> {
        self.sections
            .iter()
            .find(|s| s.operators.contains(&op.operator))
    }

    fn holds(look: &Look, op: &Operation, state: &[StateFact]) -> bool {
        let subject = match look.subject.as_str() {
            "?g" => op.gripped.as_str(),
            "?t" => op.target.as_str(),
            s => s,
        };
        let Some(f) = state
            .iter()
            .find(|f| f.subject == subject && f.attribute == look.attribute)
        else {
            return !look.eq;
        };
        let want: StateValue = match param(&look.value) {
            Ok(ParamValue::Position { kind, of, offset_m }) => StateValue::Pos {
                kind,
                object: of.of(op).to_owned(),
                offset_m,
            },
            _ => match look.value.as_str() {
                "?g" => StateValue::sym(&op.gripped),
                "?t" => StateValue::sym(&op.target),
                v => StateValue::sym(v),
            },
        };
        (f.value == want) == look.eq
    }

    /// What the person does in `state` of `op`, with the file line it comes from.
    pub fn step(&self, op: &Operation, state: &[StateFact]) -> Option<(usize, Chosen)> {
        self.section(op)?
            .steps
            .iter()
            .find(|s| s.situation.iter().all(|l| Self::holds(l, op, state)))
            .map(|s| (s.line, s.chosen.clone()))
    }

    /// What the person does in `state`, or a panic naming the situation.
    pub fn answer(&self, op: &Operation, state: &[StateFact]) -> Chosen {
        match self.step(op, state) {
            Some((_, c)) => c,
            None => panic!(
                "{}: no step of `{}` fits {:?}",
                self.file, op.operator, state
            ),
        }
    }

    /// Whether the person agrees to follow a predicted substrategy: its next action is theirs,
    /// and every step of it is one they demonstrate for this operator.
    pub fn agrees(
        &self,
        op: &Operation,
        state: &[StateFact],
        next: &Chosen,
        sequence: &[Chosen],
    ) -> bool {
        let Some(section) = self.section(op) else {
            return false;
        };
        let same = |a: &Chosen, b: &Chosen| {
            a.action == b.action
                && a.params.len() == b.params.len()
                && a.params.iter().all(|p| b.params.contains(p))
        };
        self.step(op, state)
            .is_some_and(|(_, mine)| same(&mine, next))
            && sequence
                .iter()
                .all(|c| section.steps.iter().any(|s| same(&s.chosen, c)))
    }

    /// Whether a step taken (by the rules or taught) is the one the person would take there;
    /// parameters are compared by their values in `world` (a rule's `?g.grip_force_n` is
    /// recorded as the number it gave).
    pub fn would_do(
        &self,
        world: &wismo_robot::World,
        op: &Operation,
        state: &[StateFact],
        action: &str,
        params: &[(String, ParamValue)],
    ) -> bool {
        let value = |p: &ParamValue| p.resolve(op, world);
        self.step(op, state).is_some_and(|(_, mine)| {
            mine.action == action
                && mine.params.len() == params.len()
                && mine.params.iter().all(|(n, v)| {
                    params
                        .iter()
                        .any(|(m, w)| m == n && value(v).is_some() && value(v) == value(w))
                })
        })
    }
}
