//! What the teaching tests share: a scripted operator that answers over the REST API as the
//! hand-written rules (`rules/handling/`) would.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)] // Each test uses a part.

use std::sync::Arc;

use serde_json::{Value, json};
use wismo_planning::{Chosen, Involved, ParamValue, RuleOracle, StateFact, StateValue};
use wismo_robot::{Operation, World};
use wismo_tests::repo_root;

/// The operator who answers as all of `rules/handling/` would.
pub fn oracle(world: &Arc<World>) -> RuleOracle {
    let files = ["classify.rules", "pick.rules", "place.rules", "tools.rules"];
    let texts: Vec<(String, String)> = files
        .iter()
        .map(|f| {
            let path = repo_root().join("rules/handling").join(f);
            (f.to_string(), std::fs::read_to_string(path).unwrap())
        })
        .collect();
    RuleOracle::new(world.clone(), &texts).unwrap()
}

/// A value of the snapshot's `symbolic_state` as the session holds it.
pub fn state_value(text: &str) -> StateValue {
    if let Ok(i) = text.parse::<i64>() {
        return StateValue::Int(i);
    }
    if let Ok(x) = text.parse::<f64>() {
        return StateValue::Float(x);
    }
    assert!(
        !text.starts_with("offset("),
        "an offset position in the state: {text}"
    );
    match text.strip_suffix(')').and_then(|t| t.split_once('(')) {
        Some((kind, object)) => StateValue::pos(kind, object),
        None => StateValue::sym(text),
    }
}

/// The question of a snapshot as the oracle reads it: the operation and the state.
pub fn question(doc: &Value) -> (Operation, Vec<StateFact>) {
    let op = &doc["question"]["op"];
    let op = Operation {
        operator: op["operator"].as_str().unwrap().to_owned(),
        gripped: op["gripped"].as_str().unwrap().to_owned(),
        target: op["target"].as_str().unwrap().to_owned(),
    };
    let state = doc["symbolic_state"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(key, v)| {
            let (subject, attribute) = key.split_once('.').unwrap();
            StateFact::new(subject, attribute, state_value(v.as_str().unwrap()))
        })
        .collect();
    (op, state)
}

/// A choice as the page sends it with `choose`.
pub fn choice_json(c: &Chosen) -> Value {
    let role = |i: &Involved| match i {
        Involved::Gripped => "gripped",
        Involved::Target => "target",
    };
    let params: Vec<Value> = c
        .params
        .iter()
        .map(|(name, p)| {
            let value = match p {
                ParamValue::Position { kind, of, offset_m } => {
                    json!({ "position": { "kind": kind, "of": role(of), "offset_m": offset_m } })
                }
                ParamValue::Number(x) => json!({ "number": x }),
                ParamValue::Attribute {
                    of,
                    attribute,
                    factor,
                } => json!({ "attribute": { "of": role(of), "attribute": attribute, "factor": factor } }),
            };
            json!({ "name": name, "value": value })
        })
        .collect();
    json!({ "action": c.action, "params": params })
}
