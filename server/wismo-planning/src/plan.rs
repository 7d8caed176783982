//! Operation plans: the paper's text form (`put, probe_1, freezer`, one per line) and checking a
//! plan against a world before anything is executed.

use std::collections::BTreeMap;

use wismo_robot::{Operation, World};

use crate::containers::{Fill, puts_into_target, takes_gripped};
use crate::operators::{OperationError, Operators, check_operation, room_checks};

/// A problem with one line of a plan.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {reason}")]
pub struct PlanLineError {
    /// 1-based line (or operation index + 1 for plans not given as text).
    pub line: usize,
    /// The line's text, as given.
    pub text: String,
    /// What is wrong.
    pub reason: String,
}

/// Parses the text form: one `operator, gripped, target` per line; blank lines and lines
/// starting with `#` are skipped. Every bad line is reported, not just the first.
pub fn parse_plan_text(text: &str) -> Result<Vec<(usize, Operation)>, Vec<PlanLineError>> {
    let mut ops = Vec::new();
    let mut errors = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.split(',').map(str::trim).collect();
        let valid = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        };
        if parts.len() != 3 || !parts.iter().all(|p| valid(p)) {
            errors.push(PlanLineError {
                line: i + 1,
                text: raw.to_owned(),
                reason: format!(
                    "expected `operator, gripped, target` (three names separated by commas), found `{line}`"
                ),
            });
            continue;
        }
        ops.push((
            i + 1,
            Operation {
                operator: parts[0].into(),
                gripped: parts[1].into(),
                target: parts[2].into(),
            },
        ));
    }
    if errors.is_empty() {
        Ok(ops)
    } else {
        Err(errors)
    }
}

/// Checks every operation of a plan against the world; `lines` are the source lines (or
/// indices + 1). Returns every problem: operators, objects and classes first; when those fit,
/// that no operation puts an object into a container that is full by then (from the initial
/// state, following the plan's operations).
pub fn check_plan(
    world: &World,
    operators: &Operators,
    ops: &[(usize, Operation)],
) -> Result<(), Vec<PlanLineError>> {
    let errors: Vec<PlanLineError> = ops
        .iter()
        .filter_map(|(line, op)| {
            check_operation(world, operators, &op.operator, &op.gripped, &op.target)
                .err()
                .map(|e: OperationError| PlanLineError {
                    line: *line,
                    text: format!("{}, {}, {}", op.operator, op.gripped, op.target),
                    reason: e.to_string(),
                })
        })
        .collect();
    if ops.is_empty() {
        return Err(vec![PlanLineError {
            line: 0,
            text: String::new(),
            reason: "the plan has no operations".into(),
        }]);
    }
    let mut errors = errors;
    if errors.is_empty() {
        // Containers that fill up: only a plan whose operations fit is simulated.
        errors = plan_problems(world, operators, ops);
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors)
    }
}

/// Checks a plan's operations against the containers' places, starting from the world's
/// initial state: an operation whose operator checks for room (`check room(?t, ?g)`) and would
/// put an object into a full container is an error naming the container, its capacity and
/// what it holds by then.
fn plan_problems(
    world: &World,
    operators: &Operators,
    ops: &[(usize, Operation)],
) -> Vec<PlanLineError> {
    let state = world.initial_state();
    let attr = |subject: &str, attribute: &str| state.get(subject).and_then(|a| a.get(attribute));
    let held = match attr("gripper", "holding") {
        Some(wismo_robot::Value::Symbol(s)) => Some(s.clone()),
        _ => None,
    };
    let no_poses = BTreeMap::new();
    let mut fill = Fill::new(
        world,
        |o| match attr(o, "location") {
            Some(wismo_robot::Value::Symbol(s)) => Some(s.clone()),
            _ => None,
        },
        // The world loader checked that `contents` counts the objects located there.
        |_| None,
        held.as_deref(),
        &no_poses,
    );
    // Which plan line put each object where it is.
    let mut put_by: BTreeMap<String, usize> = BTreeMap::new();
    let mut errors = Vec::new();
    for (line, op) in ops {
        let Some(operator) = operators.get(&op.operator) else {
            continue;
        };
        let full = room_checks(operator, op).find_map(|(c, o)| fill.room(c, o).err());
        if let Some(full) = full {
            let lines: Vec<String> = full
                .holds
                .iter()
                .filter_map(|o| put_by.get(o).map(|l| l.to_string()))
                .collect();
            let by = match lines.len() {
                0 => String::new(),
                1 => format!(" (line {} put it there)", lines[0]),
                _ => format!(" (lines {} put them there)", lines.join(", ")),
            };
            errors.push(PlanLineError {
                line: *line,
                text: format!("{}, {}, {}", op.operator, op.gripped, op.target),
                reason: format!("{full}{by}"),
            });
            continue;
        }
        if puts_into_target(operator) {
            fill.put(&op.gripped, &op.target);
            put_by.insert(op.gripped.clone(), *line);
        } else if takes_gripped(operator) {
            fill.take(&op.gripped);
            put_by.remove(&op.gripped);
        }
    }
    errors
}
