//! The strategy & planning level: operators and their goals, the planning-acting-perception cycle, instruction mode and the recorder.
//!
//! # Concepts
//!
//! - **Operation** (`put, probe_1, freezer`) and **operation plan**: parsed from the paper's text
//!   form ([`parse_plan_text`]) or given as values, and checked against the world before anything
//!   runs ([`check_plan`]): operator known, objects known, their classes fitting the operator,
//!   and no operation putting an object into a container that is full by then.
//! - **Operators** ([`Operators`]): declared in the rule language (`rules/operators/*.rules`,
//!   resolved by `wismo-knowledge`), each states the classes of its objects, the symbolic goal
//!   that holds when it is done (`put ?g ?t`: `?g.location == ?t`, `gripper.holding == none`,
//!   `robot.at == pre(?t)`) and the checks before it starts (`room(?t, ?g)`: the container has
//!   a free place). This crate knows no operator by name; an unknown one is refused naming
//!   the declared ones.
//! - **The cycle** ([`Session`]): per elementary action, rules of kind `action` select the action
//!   type, rules of kind `parameter` compute its parameters (positions relative to objects such
//!   as `pre(?g)`, resolved through the world model), the action level executes it, the sensor
//!   batch becomes `sensor` facts, and rules of kind `classify` and `update` change the symbolic
//!   state. When no action rule applies the session asks ([`Status::NeedsInstruction`]) with the
//!   operation, the state, why each rule failed, the last action's [`wismo_action::Failure`] and
//!   the [`Deviation`]s the classification found (an object missing, with where it was
//!   expected; an approach stopped on contact; two slips in a row). Every executed action is in
//!   the run report ([`Session::report`]) with the rule or operator that chose it.
//! - **Containers that fill up** ([`ContainerFull`]): `place(?t)` and `pre(?t)` of a container
//!   resolve to the place of the gripped object if the container holds it, else to its first
//!   free place; what it holds is the symbolic state (`location`, and the rules' `contents`
//!   count), which place each object stands in the model's poses. A put into a full container
//!   is refused before anything moves: by [`check_plan`], and by the session at run time.
//! - **Instruction mode** ([`InstructionSession`]): the same cycle with the operator in the loop.
//!   Nobody controlling it, anyone may drive it (run, step, pause, abort, arm a fault); teaching
//!   needs control. Faults armed through it ([`InstructionSession::arm_fault`]) are logged and
//!   re-armed at the same action on resume. Answers are validated before they change anything
//!   ([`ParamBounds`], [`TeachError::Invalid`] naming the field).
//! - **Learned rules win**: the learned library is loaded in the knowledge engine's higher tier
//!   ([`wismo_knowledge::Tier::LEARNED`]): where a learned and a hand-written rule both apply the
//!   learned one fires first, and within one classification a hand-written rule does not undo
//!   what a learned one set. [`overridden_rules`] tells which hand-written rules a learned rule
//!   overrides. The [`Library`] is managed by values ([`LibraryChange`]).
//! - **Instruction** ([`InstructionSession`]): the operator answers the questions; each leads
//!   with a [`Prediction`] from the most similar learned substrategy, which the operator may
//!   follow. The recorder turns a demonstration into class-level rules per substrategy (a
//!   `grasp_<class>` shared by every operator, the operator's own steps), checked against the
//!   rule base before they are accepted.
//!
//! # Invariants
//!
//! - API boundary: the cycle talks to the action level through [`wismo_action::ActionLevel`] only.
//! - Deterministic: the same world, plan and rules give the same actions and events.
//! - Runaway rules end at a cap ([`Caps`]) with an error naming the rules involved.

mod advise;
mod containers;
mod cycle;
mod frames;
mod hygiene;
mod learned;
mod log;
mod offers;
mod operators;
mod oracle;
mod overrides;
mod plan;
mod predict;
mod recorder;
mod state;
mod taught;
mod teach;
mod text;
mod validate;
mod warning;

pub use advise::Suggestion;
pub use containers::ContainerFull;
pub use cycle::{
    ACTION_TYPES, AgendaEntry, AgendaView, BreakHit, Breakpoint, Caps, ChosenBy, Deviation,
    DeviationKind, Event, ExecutedStep, FailedAt, Phase, Question, ReportEntry, RuleStats, Session,
    SessionError, Snapshot, Status,
};
pub use frames::{attr_value, frames_from_world};
pub use hygiene::Existing;
pub use hygiene::{Finding, FindingKind, Graph, GraphEdge, GraphNode, check_rules};
pub use learned::{
    AcceptEntry, HISTORY_FILE, LearnedRule, Library, LibraryChange, LibraryError, Provenance,
    substrategy_of,
};
pub use log::{
    LogDecodeError, LogTail, Record, decode_log, encode_record, record_json, rule_set_of,
};
pub use operators::{OperationError, Operators, check_operation};
pub use oracle::{OracleError, RuleOracle};
pub use overrides::overridden_rules;
pub use plan::{PlanLineError, check_plan, parse_plan_text};
pub use predict::{Lift, Prediction};
pub use recorder::{ClassLevel, DemoStep, Demonstration, RecorderKind, Unseen, generalise};
pub use state::{StateFact, StateValue};
pub use taught::{Chosen, Involved, Offer, ParamOffer, ParamOption, ParamValue, TeachError};
pub use teach::{
    AcceptReport, Acceptance, Answers, Caller, ConflictPolicy, Correction, InstructionSession,
    Outcome, Proposal, TeachState,
};
pub use validate::ParamBounds;
pub use warning::{Warning, WarningKind};
pub use wismo_knowledge::{Check, Goal, Operator, Role, Want};
