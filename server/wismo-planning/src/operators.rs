//! Operators: what each task-level command means, stated declaratively as the classes its
//! objects must have and the symbolic goal that holds when it is done.

use wismo_robot::World;

/// Who a goal condition talks about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The operation's gripped object.
    Gripped,
    /// The operation's target object.
    Target,
    /// A fixed subject of the symbolic state (`robot`, `gripper`).
    Subject(&'static str),
}

/// The value a goal condition wants.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Want {
    /// A symbol.
    Symbol(&'static str),
    /// The name of the gripped or target object.
    Object(Role),
    /// A typed position of the gripped or target object, e.g. `pre(?t)`.
    Position(&'static str, Role),
}

/// One conjunct of a goal: `subject.attribute == value`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Goal {
    /// Whose attribute.
    pub subject: Role,
    /// Which attribute.
    pub attribute: &'static str,
    /// The value it must have.
    pub value: Want,
}

/// An operator: its name, the classes of its objects, and its goal (a conjunction).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Operator {
    /// The operator word of the operation (`put`).
    pub name: &'static str,
    /// What it does, for the workbench's lists.
    pub summary: &'static str,
    /// Class the gripped object must belong to (inheritance honoured).
    pub gripped_class: &'static str,
    /// Class the target object must belong to.
    pub target_class: &'static str,
    /// The goal.
    pub goal: &'static [Goal],
}

use Role::{Gripped, Subject, Target};

/// The name of the shared substrategy that takes an operation's gripped object begins so
/// (`grasp_<class>`, written by the recorder), and so do its rules' names.
pub(crate) const GRASP_PREFIX: &str = "grasp_";
use Want::{Object, Position, Symbol};

const fn g(subject: Role, attribute: &'static str, value: Want) -> Goal {
    Goal {
        subject,
        attribute,
        value,
    }
}

/// Gripper empty, arm at the target's pre-position: the safe end of every placing operator.
const RELEASED_AT_TARGET: [Goal; 2] = [
    g(Subject("gripper"), "holding", Symbol("none")),
    g(Subject("robot"), "at", Position("pre", Target)),
];

/// The operators the workbench knows.
pub const OPERATORS: &[Operator] = &[
    Operator {
        name: "get",
        summary: "take the gripped object and hold it at its pre-position",
        gripped_class: "part",
        target_class: "object",
        goal: &[
            g(Subject("gripper"), "holding", Object(Gripped)),
            g(Subject("robot"), "at", Position("pre", Gripped)),
        ],
    },
    Operator {
        name: "put",
        summary: "put the gripped object into a container",
        gripped_class: "part",
        target_class: "container",
        goal: &[
            g(Gripped, "location", Object(Target)),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "place",
        summary: "place the gripped object at the target",
        gripped_class: "part",
        target_class: "object",
        goal: &[
            g(Gripped, "location", Object(Target)),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "insert",
        summary: "insert the gripped object into the target's port",
        gripped_class: "part",
        target_class: "object",
        goal: &[
            g(Gripped, "location", Object(Target)),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "mate",
        summary: "peg-in-hole: mate the gripped peg into the target hole",
        gripped_class: "peg",
        target_class: "hole",
        goal: &[
            g(Gripped, "location", Object(Target)),
            g(Target, "state", Symbol("filled")),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "remove",
        summary: "take the gripped object out of where it is and place it at the target",
        gripped_class: "part",
        target_class: "object",
        goal: &[
            g(Gripped, "location", Object(Target)),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "pick_tool",
        summary: "take the tool from its holder",
        gripped_class: "tool",
        target_class: "holder",
        goal: &[
            g(Subject("gripper"), "holding", Object(Gripped)),
            g(Subject("robot"), "at", Position("pre", Target)),
        ],
    },
    Operator {
        name: "return_tool",
        summary: "return the held tool to its holder",
        gripped_class: "tool",
        target_class: "holder",
        goal: &[
            g(Gripped, "location", Object(Target)),
            RELEASED_AT_TARGET[0],
            RELEASED_AT_TARGET[1],
        ],
    },
    Operator {
        name: "screw",
        summary: "drive the screw standing in the target thread with the held screwdriver",
        gripped_class: "tool",
        target_class: "thread",
        goal: &[
            g(Target, "state", Symbol("screwed")),
            g(Subject("gripper"), "holding", Object(Gripped)),
            g(Subject("robot"), "at", Position("pre", Target)),
        ],
    },
    Operator {
        name: "unscrew",
        summary: "loosen the screw in the target thread with the held screwdriver",
        gripped_class: "tool",
        target_class: "thread",
        goal: &[
            g(Target, "state", Symbol("loose")),
            g(Subject("gripper"), "holding", Object(Gripped)),
            g(Subject("robot"), "at", Position("pre", Target)),
        ],
    },
];

/// The operator of that name.
pub fn operator(name: &str) -> Option<&'static Operator> {
    OPERATORS.iter().find(|o| o.name == name)
}

/// Why an operation cannot be executed in a world, checked before execution.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OperationError {
    /// No such operator.
    #[error("unknown operator `{operator}` (known: {known})")]
    UnknownOperator {
        /// The word given.
        operator: String,
        /// The known operators.
        known: String,
    },
    /// No such object in the world.
    #[error("unknown {role} object `{object}`")]
    UnknownObject {
        /// `gripped` or `target`.
        role: &'static str,
        /// The name given.
        object: String,
    },
    /// The object's class does not fit the operator.
    #[error(
        "`{operator}` needs a {role} object of class `{class}`, but `{object}` is a `{actual}`"
    )]
    ClassMismatch {
        /// The operator.
        operator: String,
        /// `gripped` or `target`.
        role: &'static str,
        /// The class needed.
        class: &'static str,
        /// The object.
        object: String,
        /// Its class.
        actual: String,
    },
}

/// Checks an operation against the world: operator known, objects known, classes fitting.
pub fn check_operation(
    world: &World,
    operator: &str,
    gripped: &str,
    target: &str,
) -> Result<&'static Operator, OperationError> {
    let op =
        crate::operators::operator(operator).ok_or_else(|| OperationError::UnknownOperator {
            operator: operator.to_owned(),
            known: OPERATORS
                .iter()
                .map(|o| o.name)
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    for (role, object, class) in [
        ("gripped", gripped, op.gripped_class),
        ("target", target, op.target_class),
    ] {
        let Some(o) = world.object(object) else {
            return Err(OperationError::UnknownObject {
                role,
                object: object.to_owned(),
            });
        };
        if !world.is_a(object, class) {
            return Err(OperationError::ClassMismatch {
                operator: operator.to_owned(),
                role,
                class,
                object: object.to_owned(),
                actual: o.class.clone(),
            });
        }
    }
    Ok(op)
}
