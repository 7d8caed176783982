//! The actions offered when the workbench asks: every elementary action with its parameters
//! relative to the operation's objects, those that fit the operation first.
//!
//! What fits follows the operator's goal and the objects' classes: a screw is offered where
//! the goal asks for a change of the target's state and the gripped object carries a tool
//! correction (a screwdriver); the tool parameter only for such an object; closing the jaws
//! without force control and the sensor functions are kept under "more", as is anything that
//! does not fit. Every action stays available: the check of a choice (`validate::check_choice`)
//! accepts any of them.

use wismo_knowledge::{Operator, Role};
use wismo_robot::{Operation, PositionKind, World};

use crate::taught::{Involved, Offer, ParamOffer, ParamOption, ParamValue};

const FORCE_LIMITS_N: [f64; 4] = [5.0, 10.0, 15.0, 20.0];

fn position_options(world: &World, op: &Operation, pre_only: bool, tool: bool) -> Vec<ParamOption> {
    let mut out = Vec::new();
    for role in [Involved::Gripped, Involved::Target] {
        let object = role.of(op);
        for (kind, spec) in world.positions_of(object) {
            let is_tool = spec.kind == PositionKind::ToolCorrection;
            if is_tool != tool || (pre_only && !kind.starts_with("pre")) {
                continue;
            }
            let value = ParamValue::Position {
                kind: kind.clone(),
                of: role,
                offset_m: [0.0; 3],
            };
            out.push(ParamOption {
                text: value.text(),
                resolved: format!("{kind}({object})"),
                value,
            });
        }
    }
    out
}

fn attribute_options(
    world: &World,
    op: &Operation,
    suffix: &str,
    factors: &[f64],
) -> Vec<ParamOption> {
    let mut out = Vec::new();
    for role in [Involved::Gripped, Involved::Target] {
        let object = role.of(op);
        for (a, v) in world.attributes_of(object) {
            let wismo_robot::Value::Number(n) = v else {
                continue;
            };
            if !a.ends_with(suffix) {
                continue;
            }
            for f in factors {
                let value = ParamValue::Attribute {
                    of: role,
                    attribute: a.clone(),
                    factor: *f,
                };
                out.push(ParamOption {
                    text: value.text(),
                    resolved: crate::state::number_text(n * f),
                    value,
                });
            }
        }
    }
    out
}

fn numbers(xs: &[f64]) -> Vec<ParamOption> {
    xs.iter()
        .map(|x| {
            let value = ParamValue::Number(*x);
            ParamOption {
                text: value.text(),
                resolved: crate::state::number_text(*x),
                value,
            }
        })
        .collect()
}

/// The actions offered for an operation, parameters relative to its objects.
fn all_offers(world: &World, op: &Operation) -> Vec<Offer> {
    let p = |name: &str,
             required: bool,
             options: Vec<ParamOption>,
             offset_allowed: bool,
             number_allowed: bool| ParamOffer {
        name: name.to_owned(),
        required,
        options,
        offset_allowed,
        number_allowed,
    };
    let mut force = numbers(&FORCE_LIMITS_N);
    force.extend(attribute_options(world, op, "force_limit_n", &[1.0]));
    let mut grip = attribute_options(world, op, "grip_force_n", &[1.0, 2.0]);
    grip.extend(numbers(&[10.0, 20.0]));
    let mut torque = attribute_options(world, op, "torque_nm", &[1.0]);
    torque.extend(numbers(&[4.0]));
    let tools = position_options(world, op, false, true);
    let mut fine = vec![
        p(
            "target",
            true,
            position_options(world, op, false, false),
            true,
            false,
        ),
        p("force_limit_n", false, force, false, true),
    ];
    if !tools.is_empty() {
        fine.push(p("tool", false, tools.clone(), false, false));
    }
    let mut gross = vec![p(
        "target",
        true,
        position_options(world, op, true, false),
        true,
        false,
    )];
    if !tools.is_empty() {
        gross.push(p("tool", false, tools, false, false));
    }
    let o = |action: &str, summary: &str, params: Vec<ParamOffer>| Offer {
        action: action.to_owned(),
        summary: summary.to_owned(),
        params,
        more: false,
    };
    vec![
        o(
            "gross_motion",
            "move between pre-positions, collision-free through the path planner",
            gross,
        ),
        o(
            "fine_motion",
            "move straight (pre-position ↔ grip or place position), optionally stopped by force",
            fine,
        ),
        o(
            "open_gripper",
            "open the jaws (releases what is held)",
            vec![],
        ),
        o(
            "close_gripper",
            "close the jaws without force control",
            vec![],
        ),
        o(
            "grip",
            "close the jaws on the object with a grip force",
            vec![p("force_n", true, grip, false, true)],
        ),
        o(
            "screw",
            "drive the screw with the held screwdriver",
            vec![
                p("turns", true, numbers(&[20.0, -20.0]), false, true),
                p("max_torque_nm", true, torque, false, true),
            ],
        ),
        o("sense_force", "read the wrist force/torque sensor", vec![]),
        o(
            "sense_presence",
            "check whether an object is between the jaws",
            vec![],
        ),
        o(
            "locate",
            "measure where the object actually stands (search about one of its positions) and \
             correct the model of its pose",
            vec![
                p(
                    "target",
                    true,
                    position_options(world, op, false, false),
                    false,
                    false,
                ),
                p("radius_m", false, numbers(&[0.05, 0.1]), false, true),
            ],
        ),
    ]
}

/// Whether the gripped object carries a tool correction (it is a tool with a tip).
fn is_tool(world: &World, op: &Operation) -> bool {
    world
        .positions_of(&op.gripped)
        .values()
        .any(|p| p.kind == PositionKind::ToolCorrection)
}

/// Whether the operator's goal asks for a change of the target's own state (`screwed`).
fn goal_changes_target(operator: Option<&Operator>) -> bool {
    operator.is_some_and(|o| {
        o.goal
            .iter()
            .any(|g| g.subject == Role::Target && g.attribute == "state")
    })
}

/// The actions offered for an operation of `operator` (its declaration): those that fit its
/// goal and its objects' classes first, the rest after them with `more` set.
pub(crate) fn offers_for(world: &World, operator: Option<&Operator>, op: &Operation) -> Vec<Offer> {
    let tool = is_tool(world, op);
    let screwing = tool && goal_changes_target(operator);
    let mut fit = Vec::new();
    let mut more = Vec::new();
    for mut o in all_offers(world, op) {
        let fits = match o.action.as_str() {
            "screw" => screwing,
            // Locating a displaced object is a recovery, not a usual step.
            "close_gripper" | "sense_force" | "sense_presence" | "locate" => false,
            _ => true,
        };
        if !tool {
            o.params.retain(|p| p.name != "tool");
        }
        if fits {
            fit.push(o);
        } else {
            o.more = true;
            more.push(o);
        }
    }
    fit.extend(more);
    fit
}
