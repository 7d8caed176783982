//! What clients send to start and drive a session: the plan request, every command's body,
//! a fault to arm, and commands on an event stream.

use serde::{Deserialize, Serialize};

use super::{OperationDto, ParamValueDto, ProposalDto, SessionDto, WarningsDto};

/// A command sent on an event stream.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMessage {
    /// The command (`run`, `step`, `pause`, `choose`, …) with its fields.
    pub command: String,
    /// Who sends it.
    #[serde(default)]
    pub operator: Option<String>,
    /// A tag the reply carries back.
    #[serde(default)]
    pub request: Option<String>,
}

/// `caps` of a plan request.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CapsDto {
    /// Rule firings allowed in one phase of one step, 1–10 000.
    pub firings_per_phase: Option<usize>,
    /// Elementary actions allowed for one operation, 1–1 000.
    pub actions_per_operation: Option<usize>,
}

/// `POST /api/plans` (JSON form).
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanRequest {
    /// The world to run in: any world of `GET /api/worlds` (shipped or the user's); default
    /// the server's (`--world`). Sessions on different worlds run side by side.
    #[serde(default)]
    pub world: Option<String>,
    /// The operations of a new session.
    #[serde(default)]
    pub operations: Option<Vec<OperationDto>>,
    /// Or the name of an interrupted session to resume.
    #[serde(default)]
    pub resume: Option<String>,
    /// Start running at once, or wait for `step`/`run`.
    #[serde(default)]
    pub run: Option<bool>,
    /// An operator who takes control at once.
    #[serde(default)]
    pub operator: Option<String>,
    /// The rule set (default: the whole library; teaching: classification + learned).
    #[serde(default)]
    pub rules: Option<Vec<String>>,
    /// Bounds on the rule engine and the cycle.
    #[serde(default)]
    pub caps: Option<CapsDto>,
    /// `relevant` (default) or `naive`.
    #[serde(default)]
    pub recorder: Option<String>,
}

/// The query of a text-form plan.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PlanQuery {
    /// Start running at once, or wait for `step`/`run` (text form only).
    pub run: Option<bool>,
    /// An operator who takes control at once (text form only).
    pub operator: Option<String>,
    /// Comma-separated rule set names.
    pub rules: Option<String>,
    /// The world to run in (text form only; see the JSON form's `world`).
    pub world: Option<String>,
}

/// A parameter of a `choose`: its name and value, as the offer lists them.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NamedParam {
    /// The parameter's name (an offer's `params[].name`).
    pub name: String,
    /// Its value (one of the offer's `params[].options[].value`, or one of your own).
    pub value: ParamValueDto,
}

/// A corrected fact of a `confirm`.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CorrectionWire {
    /// An object, `robot` or `gripper`.
    pub subject: String,
    /// The attribute.
    pub attribute: String,
    /// The value as the operator types it: a number, a position `kind(object)` or a symbol.
    pub value: String,
}

/// The body of every command: who takes part, and the command's own fields.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CommandBody {
    /// Who sends the command; the session's controller must (a `control` makes them it).
    #[serde(default)]
    pub operator: Option<String>,
    /// `choose`, `check`: the offered action (an offer's `action`).
    #[serde(default)]
    pub action: Option<String>,
    /// `choose`, `check`: the action's parameters.
    #[serde(default)]
    pub params: Vec<NamedParam>,
    /// `choose`: an outcome that gives what the action was meant to achieve is confirmed at
    /// once, and the session goes on (default `false`: it waits for `confirm`).
    #[serde(default)]
    pub go_on: bool,
    /// `confirm`: facts the classification got wrong.
    #[serde(default)]
    pub corrections: Vec<CorrectionWire>,
    /// `preview`, `accept`: the class the gripped object's rules are generalised to.
    #[serde(default)]
    pub gripped_class: Option<String>,
    /// `preview`, `accept`: the class the target object's rules are generalised to.
    #[serde(default)]
    pub target_class: Option<String>,
    /// `accept`: learned rules that conflict with the new ones are replaced (else 409).
    #[serde(default)]
    pub replace_learned: bool,
    /// `accept`: merge the new rules with equal learned ones (default `true`).
    #[serde(default = "yes")]
    pub merge: bool,
}

/// `POST /api/sessions/{id}/faults`: a fault armed for the next matching action.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FaultBody {
    /// Who sends the command (the controller, if the session has one).
    #[serde(default)]
    pub operator: Option<String>,
    /// `slip`, `missing`, `displaced` or `obstacle`.
    pub kind: String,
    /// The object (for an obstacle: the new box's name).
    pub object: String,
    /// A displacement, world frame, metres.
    #[serde(default)]
    pub offset_m: Option<[f64; 3]>,
    /// An obstacle's centre, world frame, metres.
    #[serde(default)]
    pub position_m: Option<[f64; 3]>,
    /// An obstacle's edge lengths, metres.
    #[serde(default)]
    pub size_m: Option<[f64; 3]>,
}

/// The commands of `POST /api/sessions/{id}/{command}`, as the API document lists them (the
/// handler matches the path segment; a test checks both name the same commands).
#[derive(utoipa::ToSchema)]
#[schema(rename_all = "lowercase")]
#[allow(dead_code)] // Described, never constructed.
pub enum SessionCommand {
    /// Take control (the operator becomes the controller).
    Control,
    /// Give control back.
    Release,
    /// Run on (after answers too).
    Run,
    /// One action, then pause.
    Step,
    /// Pause after the current action.
    Pause,
    /// Stop the session for good.
    Abort,
    /// Answer the open question with an action and its parameters.
    Choose,
    /// What the model says against a choice before it runs (changes nothing): `warnings`.
    Check,
    /// Confirm (or correct) the classified outcome of the taught action.
    Confirm,
    /// Undo the last taught step (the arm moves back).
    Undo,
    /// Preview the rules the demonstration would give, generalised to classes.
    Preview,
    /// Accept the proposed rules into the learned library.
    Accept,
    /// Reject the proposal.
    Reject,
    /// Follow the learned substrategy's prediction.
    Follow,
    /// Arm a fault in the session's cell.
    Faults,
}

/// The body of `POST /api/sessions/{id}/{command}` as the API document describes it: a fault
/// for `faults`, the command's fields for every other command.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
#[allow(dead_code)] // Described, never constructed: the handler parses the one it expects.
pub enum CommandRequest {
    /// Every command but `faults`.
    Command(CommandBody),
    /// `faults`.
    Fault(FaultBody),
}

/// The answer of `POST /api/sessions/{id}/{command}` with status 200.
#[derive(Serialize, utoipa::ToSchema)]
#[serde(untagged)]
#[allow(dead_code)] // Described, never constructed: the handler answers one or the other.
#[allow(clippy::large_enum_variant)] // Never constructed: its size costs nothing.
pub enum CommandReply {
    /// The session document (`events` included).
    Session(SessionDto),
    /// `preview`: the rules the demonstration would give.
    Proposal(ProposalDto),
    /// `check`: what speaks against the choice.
    Warnings(WarningsDto),
}

fn yes() -> bool {
    true
}
