//! The situations a learned rule would fire in that the demonstration never showed, for the
//! review.

use super::*;

/// A situation a rule would fire in that the demonstration never showed: a combination of the
/// values the demonstration gave its relevant attributes, not the goal, in which the rule's
/// literals hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Unseen {
    /// The rule.
    pub rule: String,
    /// The situation, `robot.at = pre(?t), gripper.holding = none, …`.
    pub situation: String,
}

/// At most `per_rule` unseen situations of each action rule (see [`Unseen`]).
pub(crate) fn unseen_situations(
    demo: &Demonstration,
    world: &World,
    rules: &[(String, Vec<Lit>)],
    goal: &dyn Fn(&[StateFact]) -> bool,
    per_rule: usize,
) -> Vec<Unseen> {
    let op = &demo.op;
    let mut states: Vec<&[StateFact]> = demo.steps.iter().map(|s| s.before.as_slice()).collect();
    states.push(&demo.final_state);
    let keys = relevant_keys(&states, op);
    // The values each key takes, in order of appearance.
    let mut values: Vec<Vec<StateValue>> = Vec::new();
    for k in &keys {
        let mut vs: Vec<StateValue> = Vec::new();
        for s in &states {
            if let Some(v) = value_of(s, k)
                && !vs.contains(v)
            {
                vs.push(v.clone());
            }
        }
        values.push(vs);
    }
    let shown: Vec<Vec<Option<&StateValue>>> = states
        .iter()
        .map(|s| keys.iter().map(|k| value_of(s, k)).collect())
        .collect();
    let total: usize = values.iter().map(Vec::len).product();
    let mut out = Vec::new();
    for (name, lits) in rules {
        let mut found = 0;
        for idx in 0..total.min(4096) {
            let mut rest = idx;
            let combo: Vec<&StateValue> = values
                .iter()
                .map(|vs| {
                    let v = &vs[rest % vs.len()];
                    rest /= vs.len();
                    v
                })
                .collect();
            if shown
                .iter()
                .any(|s| s.iter().zip(&combo).all(|(a, b)| *a == Some(*b)))
            {
                continue;
            }
            // The situation: the first state with these values put in.
            let mut state: Vec<StateFact> = states[0].to_vec();
            for (k, v) in keys.iter().zip(&combo) {
                match state
                    .iter_mut()
                    .find(|f| f.subject == k.0 && f.attribute == k.1)
                {
                    Some(f) => f.value = (*v).clone(),
                    None => state.push(StateFact::new(&k.0, &k.1, (*v).clone())),
                }
            }
            if goal(&state) || !lits.iter().all(|l| l.holds_in(&state, op, world)) {
                continue;
            }
            let text = keys
                .iter()
                .zip(&combo)
                .map(|(k, v)| {
                    let value = gen_value(v, op, world)
                        .map(|e| expr_text(&e))
                        .unwrap_or_else(|| "(another object)".to_owned());
                    format!("{}.{} = {value}", role_text(&k.0, op), k.1)
                })
                .collect::<Vec<_>>()
                .join(", ");
            out.push(Unseen {
                rule: name.clone(),
                situation: text,
            });
            found += 1;
            if found >= per_rule {
                break;
            }
        }
    }
    out
}
