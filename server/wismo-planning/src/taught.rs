//! What instruction is about, as values: the operation's objects and the action parameters an
//! operator gives relative to them, the actions offered, the choice made, and why a call is
//! refused. The modules that offer, check, predict, record and log answers share these; the
//! instruction session sits on top of them.

use wismo_action::FaultError;
use wismo_knowledge::{Diagnostic, Expr};
use wismo_robot::{Operation, World};

use crate::cycle::SessionError;
use crate::hygiene::Finding;
use crate::state::StateValue;
use crate::text::{expr_text, name, num};

/// One of the two objects of an operation (`gripped` or `target` in the instruction log).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Involved {
    /// The gripped object (`?g`).
    Gripped,
    /// The target object (`?t`).
    Target,
}

impl Involved {
    /// The rule variable's name (without `?`).
    pub fn var(self) -> &'static str {
        match self {
            Involved::Gripped => "g",
            Involved::Target => "t",
        }
    }

    /// `gripped` or `target`.
    pub fn name(self) -> &'static str {
        match self {
            Involved::Gripped => "gripped",
            Involved::Target => "target",
        }
    }

    /// The object of the operation in this role.
    pub fn of(self, op: &Operation) -> &str {
        match self {
            Involved::Gripped => &op.gripped,
            Involved::Target => &op.target,
        }
    }
}

/// An action parameter as the operator gives it: always relative to the objects of the
/// operation, never a bare coordinate (in the instruction log: `{"position": {"kind", "of",
/// "offset_m"}}`, `{"number": …}` or `{"attribute": {"of", "attribute", "factor"}}`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum ParamValue {
    /// A typed position of an object, optionally offset in its frame: `pre(?g)`,
    /// `offset(place(?t), 0, 0, -0.03)`, a tool correction `tip(?g)`.
    Position {
        /// Position name.
        kind: String,
        /// Whose: `gripped` or `target`.
        #[cfg_attr(feature = "schema", schema(value_type = String))]
        of: Involved,
        /// Offset in the object's frame, metres.
        offset_m: [f64; 3],
    },
    /// A number taught as such (a force threshold, turns).
    Number(f64),
    /// A static attribute of an object times a factor: `?g.grip_force_n`, `2 * ?g.grip_force_n`.
    Attribute {
        /// Whose: `gripped` or `target`.
        #[cfg_attr(feature = "schema", schema(value_type = String))]
        of: Involved,
        /// The attribute.
        attribute: String,
        /// The factor (1 for the attribute itself).
        factor: f64,
    },
}

impl ParamValue {
    /// The rule expression for this parameter.
    pub fn expr(&self) -> Expr {
        match self {
            ParamValue::Position { kind, of, offset_m } => {
                let p = Expr::Call(name(kind), vec![Expr::Var(name(of.var()))]);
                if *offset_m == [0.0; 3] {
                    p
                } else {
                    let mut args = vec![p];
                    args.extend(offset_m.iter().map(|x| num(*x)));
                    Expr::Call(name("offset"), args)
                }
            }
            ParamValue::Number(x) => num(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => {
                let a = Expr::Attr(name(of.var()), name(attribute));
                if *factor == 1.0 {
                    a
                } else {
                    Expr::Bin(
                        wismo_knowledge::BinOp::Mul,
                        Box::new(num(*factor)),
                        Box::new(a),
                    )
                }
            }
        }
    }

    /// The text of the expression, as in rules (`pre(?g)`).
    pub fn text(&self) -> String {
        expr_text(&self.expr())
    }

    /// The value in the model for the operation `op` (the attribute looked up in the world).
    pub fn resolve(&self, op: &Operation, world: &World) -> Option<StateValue> {
        Some(match self {
            ParamValue::Position { kind, of, offset_m } => StateValue::Pos {
                kind: kind.clone(),
                object: of.of(op).to_owned(),
                offset_m: *offset_m,
            },
            ParamValue::Number(x) => StateValue::Float(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => {
                let v = world.attributes_of(of.of(op)).get(attribute).cloned()?;
                match v {
                    wismo_robot::Value::Number(n) => StateValue::Float(n * factor),
                    _ => return None,
                }
            }
        })
    }
}

/// One choice for a parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamOption {
    /// The value.
    pub value: ParamValue,
    /// As rules write it (`pre(?g)`).
    pub text: String,
    /// What it is for this operation (`pre(probe_1)`, `20.0`).
    pub resolved: String,
}

/// A parameter of an offered action.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamOffer {
    /// Parameter name (`target`, `force_limit_n`, …).
    pub name: String,
    /// Whether the action needs it.
    pub required: bool,
    /// The choices, the usual one first.
    pub options: Vec<ParamOption>,
    /// Whether a position may be offset (in the object's frame).
    pub offset_allowed: bool,
    /// Whether a plain number may be given instead.
    pub number_allowed: bool,
}

/// An elementary action the operator may choose, with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Offer {
    /// Action type (`gross_motion`).
    pub action: String,
    /// What it does.
    pub summary: String,
    /// Its parameters.
    pub params: Vec<ParamOffer>,
    /// Listed under "more": it does not fit the operation's goal or objects (still allowed).
    pub more: bool,
}

/// The operator's choice: an action type and its parameters relative to the objects.
#[derive(Clone, Debug, PartialEq)]
pub struct Chosen {
    /// Action type.
    pub action: String,
    /// Parameters.
    pub params: Vec<(String, ParamValue)>,
}

/// Why an instruction call was refused.
#[derive(Debug, thiserror::Error)]
pub enum TeachError {
    /// Someone else controls the arm (or nobody has taken control).
    #[error("the arm is controlled by {}", controller.as_deref().unwrap_or("nobody: take control first"))]
    NotController {
        /// The controller.
        controller: Option<String>,
    },
    /// The call does not fit the state.
    #[error("cannot {call} while {state}")]
    WrongState {
        /// The call.
        call: &'static str,
        /// The state's name.
        state: &'static str,
    },
    /// The choice is not one of the offers, or a parameter is wrong.
    #[error("{0}")]
    BadChoice(String),
    /// A field of an answer is refused (a parameter out of bounds, a correction of an object
    /// or attribute the model does not have); nothing changed.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field, as the wire names it (`params[1].value.number`, `corrections[0].subject`).
        field: String,
        /// Why.
        reason: String,
    },
    /// A fault could not be armed.
    #[error(transparent)]
    Fault(#[from] FaultError),
    /// The action could not be executed.
    #[error("the action could not be executed: {0}")]
    Execution(String),
    /// The class level is not a superclass of the instance's class.
    #[error("`{class}` is not `{object}`'s class or a superclass of it")]
    BadClass {
        /// The object.
        object: String,
        /// The class given.
        class: String,
    },
    /// The learned rules conflict with the rule base.
    #[error("the learned rules conflict with the rule base:\n{}", .0.iter().map(|f| f.to_string()).collect::<Vec<_>>().join("\n"))]
    Conflicts(Vec<Finding>),
    /// The rule base with the learned rules did not load.
    #[error("the rule base does not load: {}", .0.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("; "))]
    Rules(Vec<Diagnostic>),
    /// Nothing taught to undo in this operation.
    #[error("nothing taught to undo in this operation")]
    NothingToUndo,
    /// A log could not be replayed.
    #[error("resume: {0}")]
    Resume(String),
    /// Setting up the session.
    #[error(transparent)]
    Session(#[from] SessionError),
}
