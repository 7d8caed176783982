//! A demonstration as a graph of situations and actions (the rules page and the review), and
//! the node a running session's state stands at.

use super::*;

/// A situation's label in a graph: for each of `keys` (subjects named as in the
/// demonstration's operation `demo`), the value in `state` of the same attribute of the
/// corresponding object of `op`, generalised (`?g`, `?t`, positions relative to them).
pub(super) fn situation_label(
    keys: &[(String, String)],
    demo: &Operation,
    op: &Operation,
    world: &World,
    state: &[StateFact],
) -> String {
    keys.iter()
        .filter_map(|k| {
            let (subject, here) = match k.0.as_str() {
                x if x == demo.gripped => ("?g".to_owned(), op.gripped.clone()),
                x if x == demo.target => ("?t".to_owned(), op.target.clone()),
                x => (x.to_owned(), x.to_owned()),
            };
            let v = value_of(state, &(here, k.1.clone()))?;
            let value = gen_value(v, op, world)
                .map(|e| expr_text(&e))
                .unwrap_or_else(|| "(other)".to_owned());
            Some(format!("{subject}.{} = {value}", k.1))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

impl Demonstration {
    /// The substrategy shown as a graph: nodes are the generalised situations (the attributes
    /// the recorder found relevant, objects as `?g`/`?t`), edges the actions between them.
    pub fn graph(&self, world: &World) -> crate::hygiene::Graph {
        let op = &self.op;
        let keys = self.situation_keys();
        let mut states: Vec<&[StateFact]> =
            self.steps.iter().map(|s| s.before.as_slice()).collect();
        states.push(&self.final_state);
        let segs = segments(self);
        let label = |s: &[StateFact]| situation_label(&keys, op, op, world, s);
        let mut g = crate::hygiene::Graph::default();
        let mut prev: Option<String> = None;
        for (i, s) in states.iter().enumerate() {
            let l = if i + 1 == states.len() {
                format!("goal\n{}", label(s))
            } else {
                label(s)
            };
            let id = g.node(l);
            if let (Some(p), Some(step)) = (prev, i.checked_sub(1).map(|k| &self.steps[k])) {
                let params: Vec<String> = step
                    .params
                    .iter()
                    .map(|(n, v)| format!("{n} = {}", v.text()))
                    .collect();
                // The substrategy each step belongs to: a grasp shared with other operators
                // shows as such, taught here or run by its rules.
                let by = match (&step.rule, segs.get(i - 1)) {
                    (Some(r), _) => r.clone(),
                    (None, Some(Segment::Grasp)) => "taught: grasp".to_owned(),
                    (None, _) => format!("taught: {}", op.operator),
                };
                let text = if params.is_empty() {
                    format!("{} [{by}]", step.action)
                } else {
                    format!("{} {} [{by}]", step.action, params.join(", "))
                };
                g.edge(p, id.clone(), text);
            }
            prev = Some(id);
        }
        g
    }

    /// The attributes the situations of the graph are told apart by (the demonstration's
    /// objects named as in its operation).
    pub(super) fn situation_keys(&self) -> Vec<(String, String)> {
        let mut states: Vec<&[StateFact]> =
            self.steps.iter().map(|s| s.before.as_slice()).collect();
        states.push(&self.final_state);
        relevant_keys(&states, &self.op)
    }

    /// Where a running operation `op` of the same operator (on these or other objects of
    /// their classes) stands in the substrategy graph ([`Demonstration::graph`]): the id of the
    /// node whose situation its symbolic state `state` is in, or `None` if it is in none.
    pub fn situation_of(
        &self,
        world: &World,
        op: &Operation,
        state: &[StateFact],
    ) -> Option<String> {
        if op.operator != self.op.operator {
            return None;
        }
        let keys = self.situation_keys();
        let label = situation_label(&keys, &self.op, op, world, state);
        let g = self.graph(world);
        let goal = format!("goal\n{label}");
        g.nodes
            .iter()
            .find(|n| n.label == label)
            .or_else(|| g.nodes.iter().find(|n| n.label == goal))
            .map(|n| n.id.clone())
    }
}
