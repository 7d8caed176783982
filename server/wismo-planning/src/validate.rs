//! Validation of what an operator's answer would change in the model: the parameters of a
//! chosen action (against the offers, the object model and physical bounds) and the
//! corrections of a classification (against the objects and attributes the model has).
//!
//! Every refusal names the field as the wire carries it (`params[1].value.number`,
//! `corrections[0].subject`) and why; a refused answer changes nothing.

use wismo_robot::{Operation, World};

use crate::offers::offers_for;
use crate::state::{StateFact, StateValue};
use crate::taught::{Chosen, Offer, ParamValue, TeachError};

/// Physical bounds on taught parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamBounds {
    /// Most grip force, newtons (the gripper's limit, from the robot model).
    pub max_grip_force_n: f64,
    /// Most force threshold of a guarded motion, newtons.
    pub max_guard_force_n: f64,
    /// Most turns of a screw action (either way).
    pub max_turns: f64,
    /// Most torque of a screw action, newton-metres.
    pub max_torque_nm: f64,
    /// Longest offset of a position from the object's, metres.
    pub max_offset_m: f64,
    /// Largest search radius of a locate, metres.
    pub max_locate_radius_m: f64,
}

impl ParamBounds {
    /// The bounds for a world: the grip force limit is its gripper's (the jaws' URDF effort);
    /// a guarded motion stops at most at 150 N (the simulated cell's safety stop); screws turn at
    /// most 100 turns with at most 50 N·m; offsets and search radii stay within half a metre.
    pub fn for_world(world: &World) -> ParamBounds {
        ParamBounds {
            max_grip_force_n: world.robot().gripper().max_force_n,
            max_guard_force_n: 150.0,
            max_turns: 100.0,
            max_torque_nm: 50.0,
            max_offset_m: 0.5,
            max_locate_radius_m: 0.5,
        }
    }
}

fn invalid(field: String, reason: impl Into<String>) -> TeachError {
    TeachError::Invalid {
        field,
        reason: reason.into(),
    }
}

/// A number parameter's physical bound: (lower exclusive, upper inclusive, unit, what), or
/// `None` for parameters that are not numbers.
fn number_bound(name: &str, b: &ParamBounds) -> Option<(f64, f64, &'static str, &'static str)> {
    match name {
        "force_n" => Some((0.0, b.max_grip_force_n, "N", "the gripper's force limit")),
        "force_limit_n" => Some((0.0, b.max_guard_force_n, "N", "the safety stop")),
        "max_torque_nm" => Some((0.0, b.max_torque_nm, "N·m", "the screwdriver's limit")),
        "radius_m" => Some((0.0, b.max_locate_radius_m, "m", "the search range")),
        _ => None,
    }
}

/// Most offset of a taught position along any one axis of the object's frame, metres, whatever
/// [`ParamBounds::max_offset_m`] allows for its length (also the bound of a corrected position).
const MAX_OFFSET_PER_AXIS_M: f64 = 0.5;

/// Checks the operator's choice against the offers for `op`, the object model and `bounds`:
/// the one check of a taught choice. The action must be offered, its required parameters given
/// once each, every parameter one the action has, of a kind and within bounds (a refusal names
/// the field), and each value one the offer names.
pub(crate) fn check_choice(
    world: &World,
    operator: Option<&wismo_knowledge::Operator>,
    op: &Operation,
    chosen: &Chosen,
    bounds: &ParamBounds,
) -> Result<(), TeachError> {
    let offers = offers_for(world, operator, op);
    let Some(offer) = offers.iter().find(|o| o.action == chosen.action) else {
        return Err(invalid(
            "action".into(),
            format!(
                "unknown action `{}` (offered: {})",
                chosen.action,
                offers
                    .iter()
                    .map(|o| o.action.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    };
    for p in &offer.params {
        if p.required && !chosen.params.iter().any(|(n, _)| *n == p.name) {
            return Err(invalid(
                "params".into(),
                format!("`{}` needs `{}`", offer.action, p.name),
            ));
        }
    }
    for (i, (n, v)) in chosen.params.iter().enumerate() {
        if chosen.params[..i].iter().any(|(m, _)| m == n) {
            return Err(invalid(
                format!("params[{i}].name"),
                format!("`{n}` is given twice"),
            ));
        }
        check_param(world, op, offer, i, n, v, bounds)?;
    }
    // Every field is valid; the values must also be ones the offer names (an attribute at an
    // offered factor) within its per-axis offset. Checked after all fields, so that a field
    // out of its bounds is what a refusal names.
    for (n, v) in &chosen.params {
        let Some(p) = offer.params.iter().find(|p| p.name == *n) else {
            continue;
        };
        let offered = match v {
            ParamValue::Position { offset_m, .. } => {
                offset_m.iter().all(|x| x.abs() <= MAX_OFFSET_PER_AXIS_M)
            }
            ParamValue::Number(_) => true,
            ParamValue::Attribute { .. } => p.options.iter().any(|o| o.value == *v),
        };
        if !offered {
            return Err(TeachError::BadChoice(format!(
                "`{}`: {} is not a valid `{n}`",
                offer.action,
                v.text()
            )));
        }
    }
    Ok(())
}

fn check_param(
    world: &World,
    op: &Operation,
    offer: &Offer,
    i: usize,
    n: &str,
    v: &ParamValue,
    bounds: &ParamBounds,
) -> Result<(), TeachError> {
    let at = |rest: &str| format!("params[{i}].value.{rest}");
    let Some(p) = offer.params.iter().find(|p| p.name == n) else {
        return Err(invalid(
            format!("params[{i}].name"),
            format!("`{}` has no parameter `{n}`", offer.action),
        ));
    };
    let in_bounds = |x: f64, field: String| -> Result<(), TeachError> {
        if !x.is_finite() {
            return Err(invalid(field, format!("`{n}` must be a finite number")));
        }
        if n == "turns" {
            if x == 0.0 || x.abs() > bounds.max_turns {
                return Err(invalid(
                    field,
                    format!(
                        "`turns` must be non-zero (negative unscrews) and at most {} either way, \
                         found {x}",
                        bounds.max_turns
                    ),
                ));
            }
            return Ok(());
        }
        if let Some((lo, hi, unit, what)) = number_bound(n, bounds)
            && (x <= lo || x > hi)
        {
            return Err(invalid(
                field,
                format!("`{n}` must be > {lo} {unit} and at most {hi} {unit} ({what}), found {x}"),
            ));
        }
        Ok(())
    };
    match v {
        ParamValue::Position { kind, of, offset_m } => {
            if !p
                .options
                .iter()
                .any(|o| matches!(&o.value, ParamValue::Position { .. }))
            {
                return Err(invalid(
                    format!("params[{i}].value"),
                    format!("`{n}` is not a position"),
                ));
            }
            let object = of.of(op);
            if world.object(object).is_none() {
                return Err(invalid(
                    at("position.of"),
                    format!("no object `{object}` in the world"),
                ));
            }
            let offered = p.options.iter().any(|o| {
                matches!(&o.value, ParamValue::Position { kind: k, of: r, .. } if k == kind && r == of)
            });
            if !offered {
                let known: Vec<String> = p
                    .options
                    .iter()
                    .filter_map(|o| match &o.value {
                        ParamValue::Position { .. } => Some(o.text.clone()),
                        _ => None,
                    })
                    .collect();
                return Err(invalid(
                    at("position.kind"),
                    format!(
                        "`{object}` has no position `{kind}` usable as `{n}` (offered: {})",
                        known.join(", ")
                    ),
                ));
            }
            for (k, x) in offset_m.iter().enumerate() {
                if !x.is_finite() {
                    return Err(invalid(
                        at(&format!("position.offset_m[{k}]")),
                        "offsets must be finite",
                    ));
                }
            }
            let len = offset_m.iter().map(|x| x * x).sum::<f64>().sqrt();
            if *offset_m != [0.0; 3] && !p.offset_allowed {
                return Err(invalid(
                    at("position.offset_m"),
                    format!("`{n}` of `{}` takes no offset", offer.action),
                ));
            }
            if len > bounds.max_offset_m {
                return Err(invalid(
                    at("position.offset_m"),
                    format!(
                        "the offset must be at most {:.0} mm long; you entered one {:.0} mm long",
                        bounds.max_offset_m * 1000.0,
                        len * 1000.0
                    ),
                ));
            }
        }
        ParamValue::Number(x) => {
            if !p.number_allowed {
                return Err(invalid(
                    at("number"),
                    format!("`{n}` is not a plain number"),
                ));
            }
            in_bounds(*x, at("number"))?;
        }
        ParamValue::Attribute {
            of,
            attribute,
            factor,
        } => {
            let object = of.of(op);
            if !p.options.iter().any(|o| {
                matches!(&o.value, ParamValue::Attribute { of: r, attribute: a, .. } if r == of && a == attribute)
            }) {
                return Err(invalid(
                    at("attribute.attribute"),
                    format!("`{object}` has no number attribute `{attribute}` usable as `{n}`"),
                ));
            }
            if !factor.is_finite() || *factor <= 0.0 {
                return Err(invalid(
                    at("attribute.factor"),
                    format!("the factor must be a positive finite number, found {factor}"),
                ));
            }
            let Some(value) = v.resolve(op, world).and_then(|s| s.as_f64()) else {
                return Err(invalid(
                    at("attribute.attribute"),
                    format!("`{object}.{attribute}` is not a number"),
                ));
            };
            in_bounds(value, at("attribute.factor"))?;
        }
    }
    Ok(())
}

/// The attributes rules of the base set (`set ?x.attribute = …`), by name.
pub(crate) fn rule_attributes(rules: &[wismo_knowledge::RuleDecl]) -> Vec<String> {
    let mut out: Vec<String> = rules
        .iter()
        .flat_map(|r| &r.actions)
        .filter_map(|a| match a {
            wismo_knowledge::Action::Set(_, attribute, _) => Some(attribute.text.clone()),
            _ => None,
        })
        .collect();
    out.sort();
    out.dedup();
    out
}

/// Checks corrections of a classification: each names an object of the world or a subject of
/// the symbolic state, an attribute that subject has (in the state, as a static attribute, or
/// as an attribute the rules set), and a value of the attribute's kind.
pub(crate) fn check_corrections(
    world: &World,
    state: &[StateFact],
    rule_attributes: &[String],
    corrections: &[StateFact],
) -> Result<(), TeachError> {
    for (i, c) in corrections.iter().enumerate() {
        let field = |rest: &str| format!("corrections[{i}].{rest}");
        let in_state = state.iter().any(|f| f.subject == c.subject);
        if world.object(&c.subject).is_none() && !in_state {
            return Err(invalid(
                field("subject"),
                format!("no object `{}` in the model", c.subject),
            ));
        }
        let current = state
            .iter()
            .find(|f| f.subject == c.subject && f.attribute == c.attribute);
        let known = current.is_some()
            || world.attributes_of(&c.subject).contains_key(&c.attribute)
            || rule_attributes.contains(&c.attribute);
        if !known {
            return Err(invalid(
                field("attribute"),
                format!("`{}` has no attribute `{}`", c.subject, c.attribute),
            ));
        }
        if c.subject == "action" {
            return Err(invalid(
                field("subject"),
                "the cycle's own `action` facts cannot be corrected",
            ));
        }
        check_value(world, &c.value, current.map(|f| &f.value), &field("value"))?;
    }
    Ok(())
}

fn check_value(
    world: &World,
    v: &StateValue,
    current: Option<&StateValue>,
    field: &str,
) -> Result<(), TeachError> {
    let kind = |v: &StateValue| match v {
        StateValue::Sym(_) => "a symbol",
        StateValue::Int(_) | StateValue::Float(_) => "a number",
        StateValue::Pos { .. } => "a position",
    };
    if let Some(cur) = current
        && kind(cur) != kind(v)
    {
        return Err(invalid(
            field.to_owned(),
            format!(
                "the attribute holds {} ({cur}), found {} ({v})",
                kind(cur),
                kind(v)
            ),
        ));
    }
    match v {
        StateValue::Float(x) if !x.is_finite() => {
            Err(invalid(field.to_owned(), "numbers must be finite"))
        }
        StateValue::Sym(s) if s.is_empty() => {
            Err(invalid(field.to_owned(), "a symbol cannot be empty"))
        }
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => {
            if world.object(object).is_none() {
                return Err(invalid(
                    field.to_owned(),
                    format!("no object `{object}` in the world"),
                ));
            }
            if !world.positions_of(object).contains_key(kind) {
                return Err(invalid(
                    field.to_owned(),
                    format!("`{object}` has no position `{kind}`"),
                ));
            }
            if !offset_m
                .iter()
                .all(|x| x.is_finite() && x.abs() <= MAX_OFFSET_PER_AXIS_M)
            {
                return Err(invalid(
                    field.to_owned(),
                    format!(
                        "a position's offset must be finite and at most {:.0} mm along each axis",
                        MAX_OFFSET_PER_AXIS_M * 1000.0
                    ),
                ));
            }
            Ok(())
        }
        _ => Ok(()),
    }
}
