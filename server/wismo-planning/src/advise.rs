//! The most plausible next step of a delivery when no learned substrategy predicts one: the
//! default the instruction dialog leads with, so that a person who agrees answers with one
//! click.
//!
//! An operator whose goal puts the gripped object somewhere (`?g.location == ?t`) is carried
//! out by the paper's handling pattern over the typed positions every handled object has:
//! approach the object's pre-position (gross motion), open, descend to its grip position
//! (fine motion, guarded), grip, retreat to the pre-position, carry it to the target's
//! pre-position, descend guarded a little below the target's place position (the contact stop
//! finds the surface), release, retreat to where the goal wants the arm. What is next follows
//! from the symbolic state alone (`robot.at`, `gripper.state`, `gripper.holding`, the gripped
//! object's `location`); every step is one of the offers, its parameters among their options.
//! Other goals (a screw's `?t.state`) get no suggestion: the dialog then leads with the first
//! offer.

use wismo_knowledge::{Operator, Role, Want};
use wismo_robot::{Operation, World};

use crate::state::{StateFact, StateValue};
use crate::taught::{Chosen, Involved, Offer, ParamValue};

/// The guard of the descent to a grip position, newtons (the offers' force limits hold it).
pub(crate) const APPROACH_GUARD_N: f64 = 10.0;
/// The guard of the descent to a place position, newtons.
pub(crate) const SET_DOWN_GUARD_N: f64 = 15.0;
/// How far below the place position the guarded descent aims, metres: the contact stop
/// finds the surface within it.
pub(crate) const SET_DOWN_BELOW_M: f64 = 0.03;

/// A suggested answer: the choice and why it is the plausible next step.
#[derive(Clone, Debug, PartialEq)]
pub struct Suggestion {
    /// The action with its parameters relative to the operation's objects.
    pub chosen: Chosen,
    /// Why, in words (`the hand is empty and far from probe_1: approach it`).
    pub reason: String,
}

/// What the state says, in the terms of the handling pattern.
struct Situation<'a> {
    op: &'a Operation,
    state: &'a [StateFact],
}

impl Situation<'_> {
    fn value(&self, subject: &str, attribute: &str) -> Option<&StateValue> {
        self.state
            .iter()
            .find(|f| f.subject == subject && f.attribute == attribute)
            .map(|f| &f.value)
    }

    fn symbol(&self, subject: &str, attribute: &str) -> Option<&str> {
        match self.value(subject, attribute)? {
            StateValue::Sym(s) => Some(s),
            _ => None,
        }
    }

    /// Whether the arm stands at `kind` of the object in `role` (offsets aside).
    fn at(&self, kind: &str, role: Involved) -> bool {
        matches!(self.value("robot", "at"),
            Some(StateValue::Pos { kind: k, object, .. }) if k == kind && object == role.of(self.op))
    }
}

/// The plausible next step of `op` (of `operator`) in `state`, among `offers`; `None` when
/// the goal is no delivery, the objects lack the positions, or the state fits no step.
pub(crate) fn plausible_next(
    world: &World,
    operator: Option<&Operator>,
    op: &Operation,
    state: &[StateFact],
    offers: &[Offer],
) -> Option<Suggestion> {
    let operator = operator?;
    let delivery = operator.goal.iter().any(|g| {
        g.subject == Role::Gripped
            && g.attribute == "location"
            && g.value == Want::Object(Role::Target)
    });
    if !delivery {
        return None;
    }
    // Where the goal wants the arm at the end (the target's pre-position unless it says).
    let retreat = operator
        .goal
        .iter()
        .find_map(|g| match (&g.subject, g.attribute.as_str(), &g.value) {
            (Role::Subject(s), "at", Want::Position(kind, role)) if s == "robot" => {
                Some((kind.clone(), involved(role)?))
            }
            _ => None,
        })
        .unwrap_or(("pre".to_owned(), Involved::Target));
    let has = |kind: &str, role: Involved| world.positions_of(role.of(op)).contains_key(kind);
    for (kind, role) in [
        ("pre", Involved::Gripped),
        ("grip", Involved::Gripped),
        ("pre", Involved::Target),
        ("place", Involved::Target),
    ] {
        if !has(kind, role) {
            return None;
        }
    }
    let s = Situation { op, state };
    let g = &op.gripped;
    let t = &op.target;
    let holding = s.symbol("gripper", "holding").unwrap_or("none");
    let open = s.symbol("gripper", "state") == Some("open");
    let delivered = s.symbol(g, "location") == Some(t.as_str());
    let pos = |kind: &str, role: Involved| ParamValue::Position {
        kind: kind.to_owned(),
        of: role,
        offset_m: [0.0; 3],
    };
    let guard = |n: f64| ("force_limit_n".to_owned(), ParamValue::Number(n));
    let target = |v: ParamValue| ("target".to_owned(), v);
    let (action, params, reason): (&str, Vec<(String, ParamValue)>, String) = if holding == "none"
        && !delivered
    {
        if s.at("grip", Involved::Gripped) && open {
            let force = grip_force(offers)?;
            (
                "grip",
                vec![("force_n".to_owned(), force)],
                format!("the open jaws are at {g}'s grip position: grip it"),
            )
        } else if s.at("grip", Involved::Gripped) {
            (
                "open_gripper",
                vec![],
                format!(
                    "the jaws are closed at {g}'s grip position with nothing in them: open them"
                ),
            )
        } else if s.at("pre", Involved::Gripped) && !open {
            (
                "open_gripper",
                vec![],
                format!("the arm is above {g} with the jaws closed: open them before going down"),
            )
        } else if s.at("pre", Involved::Gripped) {
            (
                "fine_motion",
                vec![
                    target(pos("grip", Involved::Gripped)),
                    guard(APPROACH_GUARD_N),
                ],
                format!(
                    "the open jaws are above {g}: go down to its grip position, stopped by \
                     force at {APPROACH_GUARD_N} N should something be in the way"
                ),
            )
        } else {
            (
                "gross_motion",
                vec![target(pos("pre", Involved::Gripped))],
                format!("the hand is empty and away from {g}: approach its pre-position"),
            )
        }
    } else if holding == g.as_str() {
        if s.at("grip", Involved::Gripped) {
            (
                "fine_motion",
                vec![target(pos("pre", Involved::Gripped))],
                format!("{g} is in the jaws: lift it back to its pre-position"),
            )
        } else if s.at("pre", Involved::Target) {
            (
                "fine_motion",
                vec![
                    target(ParamValue::Position {
                        kind: "place".to_owned(),
                        of: Involved::Target,
                        offset_m: [0.0, 0.0, -SET_DOWN_BELOW_M],
                    }),
                    guard(SET_DOWN_GUARD_N),
                ],
                format!(
                    "{g} is above {t}: set it down, aiming {:.0} mm below the place position and \
                     stopped by the contact at {SET_DOWN_GUARD_N} N",
                    SET_DOWN_BELOW_M * 1000.0
                ),
            )
        } else if s.at("place", Involved::Target) {
            (
                "open_gripper",
                vec![],
                format!("{g} stands at its place in {t}: release it"),
            )
        } else {
            (
                "gross_motion",
                vec![target(pos("pre", Involved::Target))],
                format!("{g} is in the hand: carry it to {t}'s pre-position"),
            )
        }
    } else if holding == "none" && delivered {
        let (kind, role) = &retreat;
        if s.at(kind, *role) {
            return None;
        }
        let motion = if s.at("place", Involved::Target) {
            "fine_motion"
        } else {
            "gross_motion"
        };
        (
            motion,
            vec![target(pos(kind, *role))],
            format!("{g} is released in {t}: retreat to {kind}({})", role.of(op)),
        )
    } else {
        return None;
    };
    let chosen = Chosen {
        action: action.to_owned(),
        params,
    };
    offered(&chosen, offers).then_some(Suggestion { chosen, reason })
}

fn involved(role: &Role) -> Option<Involved> {
    match role {
        Role::Gripped => Some(Involved::Gripped),
        Role::Target => Some(Involved::Target),
        Role::Subject(_) => None,
    }
}

/// The grip force the grip offer lists first (the gripped object's own, where it has one).
fn grip_force(offers: &[Offer]) -> Option<ParamValue> {
    offers
        .iter()
        .find(|o| o.action == "grip")?
        .params
        .iter()
        .find(|p| p.name == "force_n")?
        .options
        .first()
        .map(|o| o.value.clone())
}

/// Whether `chosen` is an offered action whose every parameter is offered: a position among
/// the options (offset where the parameter allows one), a number where numbers are allowed or
/// listed.
fn offered(chosen: &Chosen, offers: &[Offer]) -> bool {
    let Some(offer) = offers.iter().find(|o| o.action == chosen.action) else {
        return false;
    };
    chosen.params.iter().all(|(name, v)| {
        let Some(p) = offer.params.iter().find(|p| &p.name == name) else {
            return false;
        };
        match v {
            ParamValue::Position { kind, of, offset_m } => {
                (*offset_m == [0.0; 3] || p.offset_allowed)
                    && p.options.iter().any(|o| {
                        matches!(&o.value, ParamValue::Position { kind: k, of: w, .. } if k == kind && w == of)
                    })
            }
            ParamValue::Number(_) => {
                p.number_allowed || p.options.iter().any(|o| o.value == *v)
            }
            ParamValue::Attribute { .. } => p.options.iter().any(|o| o.value == *v),
        }
    })
}
