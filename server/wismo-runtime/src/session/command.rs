//! What a session is asked to do and what it answers: the start request, the commands (drive,
//! teach, inspect, debug) and their replies, and the filter of the firings a debugger watches.

use super::*;

/// The simulated arm's current configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmPose {
    /// The six arm joint angles, radians.
    pub joints: Joints,
    /// Gripper opening, metres.
    pub gripper_width_m: f64,
}

/// What starts a session.
pub struct StartRequest {
    /// The plan, each operation with its 1-based line.
    pub operations: Vec<(usize, Operation)>,
    /// The rule set by name (`None`: the whole library).
    pub rules: Option<Vec<String>>,
    /// An operator who takes control at once.
    pub operator: Option<String>,
    /// Start running autonomously (else paused).
    pub run: bool,
    /// Bounds on the rule engine and the cycle.
    pub caps: Caps,
    /// The recorder that generalises demonstrations.
    pub recorder: RecorderKind,
    /// The world to run in, if not the server's.
    pub world: Option<OtherWorld>,
}

/// A command to a session.
#[derive(Clone, Debug)]
pub enum Command {
    /// Take control of the arm.
    Control,
    /// Give control back.
    Release,
    /// Run on until a question, a review or the end.
    Run,
    /// One action.
    Step,
    /// Stop running on.
    Pause,
    /// Stop for good.
    Abort,
    /// Teach the next action; with `go_on`, an outcome that gives what the action was meant
    /// to achieve is confirmed at once (the session goes on as after `confirm`).
    Choose {
        /// The action and its parameters.
        chosen: Chosen,
        /// Confirm an outcome as meant without waiting for `confirm`.
        go_on: bool,
    },
    /// What the model says against a choice before it runs (changes nothing).
    Check(Chosen),
    /// Confirm (or correct) the taught action's classification.
    Confirm(Vec<StateFact>),
    /// Undo the last taught step.
    Undo,
    /// Preview the proposal at other class levels (changes nothing).
    Preview(Option<String>, Option<String>),
    /// Accept the proposal.
    Accept(Acceptance),
    /// Reject the proposal.
    Reject,
    /// Follow the question's prediction: the learned substrategy runs on from here.
    Follow,
    /// Arm a fault in the cell for its next matching action.
    Fault(wismo_cell::ArmedFault),
    /// Replace the breakpoints (in the order given, for the field of a refusal).
    Breakpoints(Vec<wismo_planning::Breakpoint>),
    /// Read the agenda (changes nothing).
    Agenda,
    /// Read the firing log through a filter (changes nothing).
    Firings(FiringFilter),
    /// Where the session stands in a demonstration's substrategy graph (changes nothing).
    Situation(Arc<wismo_planning::Demonstration>),
}

/// Which firings `GET /api/sessions/{id}/firings` returns.
#[derive(Clone, Debug, Default)]
pub struct FiringFilter {
    /// Only these rules (empty: every rule).
    pub rules: Vec<String>,
    /// Only rules of these kinds (empty: every kind).
    pub kinds: Vec<String>,
    /// Only firings with a variable bound to this object.
    pub object: Option<String>,
    /// Only firings in this operation.
    pub operation: Option<usize>,
    /// At most this many, the newest.
    pub limit: usize,
}

impl FiringFilter {
    fn passes(&self, operation: usize, x: &wismo_knowledge::Explanation) -> bool {
        (self.rules.is_empty() || self.rules.contains(&x.rule))
            && (self.kinds.is_empty() || self.kinds.iter().any(|k| k == x.kind.keyword()))
            && self
                .object
                .as_ref()
                .is_none_or(|o| x.bindings.iter().any(|(_, v)| v == o))
            && self.operation.is_none_or(|i| i == operation)
    }

    /// The firings among `events` that pass, numbered among all firings, the newest `limit`.
    pub fn apply(&self, events: &[wismo_planning::Event]) -> crate::wire::FiringsDto {
        let mut operation = 0;
        let mut total = 0;
        let mut firings = Vec::new();
        for e in events {
            match e {
                wismo_planning::Event::OperationStarted { index, .. } => operation = *index,
                wismo_planning::Event::RuleFired(x) => {
                    if self.passes(operation, x) {
                        firings.push(crate::wire::FiringDto::from_explanation(
                            total, operation, x,
                        ));
                    }
                    total += 1;
                }
                _ => {}
            }
        }
        let skip = firings.len().saturating_sub(self.limit);
        crate::wire::FiringsDto {
            total,
            firings: firings.split_off(skip),
        }
    }
}

impl Command {
    /// The command's name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Control => "control",
            Command::Release => "release",
            Command::Run => "run",
            Command::Step => "step",
            Command::Pause => "pause",
            Command::Abort => "abort",
            Command::Choose { .. } => "choose",
            Command::Check(_) => "check",
            Command::Confirm(_) => "confirm",
            Command::Undo => "undo",
            Command::Preview(..) => "preview",
            Command::Accept(_) => "accept",
            Command::Reject => "reject",
            Command::Follow => "follow",
            Command::Fault(_) => "faults",
            Command::Breakpoints(_) => "breakpoints",
            Command::Agenda => "agenda",
            Command::Firings(_) => "firings",
            Command::Situation(_) => "situation",
        }
    }
}

/// What a command answers.
#[derive(Debug)]
pub enum Reply {
    /// The session document after the command.
    Session(Arc<SessionDto>),
    /// A preview of the proposal.
    Proposal(Box<ProposalDto>),
    /// The fault armed.
    Fault(crate::wire::FaultDto),
    /// The agenda.
    Agenda(Box<crate::wire::AgendaDto>),
    /// The firing log, filtered.
    Firings(crate::wire::FiringsDto),
    /// The node of a substrategy graph the session stands in (`None`: in none of them), and
    /// the operation it stands in.
    Situation(Option<String>, usize),
    /// What speaks against a choice (`check`).
    Warnings(Vec<crate::wire::WarningDto>),
}
