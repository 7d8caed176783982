//! Warnings before an answer runs: what the model says against an action the operator chose
//! (gripping where nothing can be gripped, opening an open gripper, a motion to where the arm
//! is, an unguarded fine motion that would hit something). A warning is not a refusal: the
//! operator may confirm and the action runs as it would have without the check.

/// What a warning is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum WarningKind {
    /// A grip where no object's grip position is at the tool.
    NothingToGrip,
    /// A grip while the gripper holds an object already.
    AlreadyHolding,
    /// Opening a gripper that is open and holds nothing.
    AlreadyOpen,
    /// A motion to where the tool stands.
    AlreadyThere,
    /// An unguarded fine motion whose straight line the exact check finds in contact.
    Collision,
}

impl WarningKind {
    /// The name on the wire (`nothing_to_grip`).
    pub fn name(self) -> &'static str {
        match self {
            WarningKind::NothingToGrip => "nothing_to_grip",
            WarningKind::AlreadyHolding => "already_holding",
            WarningKind::AlreadyOpen => "already_open",
            WarningKind::AlreadyThere => "already_there",
            WarningKind::Collision => "collision",
        }
    }
}

/// One reason to think twice before an action runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    /// What it is about.
    pub kind: WarningKind,
    /// In words, for the person deciding (names the objects, distances in mm).
    pub message: String,
}

impl Warning {
    /// A warning of `kind` in the words `message`.
    pub fn new(kind: WarningKind, message: impl Into<String>) -> Warning {
        Warning {
            kind,
            message: message.into(),
        }
    }
}
