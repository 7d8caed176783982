//! The strategy & planning level: operators and their goals, the planning-acting-perception cycle, instruction mode and the recorder.
//!
//! # Concepts
//!
//! - **Operation** (`put, probe_1, freezer`) and **operation plan**: parsed from the paper's text
//!   form ([`parse_plan_text`]) or given as values, and checked against the world before anything
//!   runs ([`check_plan`]): operator known, objects known, their classes fitting the operator.
//! - **Operators** ([`OPERATORS`]): each states declaratively the classes of its objects and the
//!   symbolic goal that holds when it is done (`put ?g ?t`: `?g.location == ?t`,
//!   `gripper.holding == none`, `robot.at == pre(?t)`).
//! - **The cycle** ([`Session`]): per elementary action, rules of kind `action` select the action
//!   type, rules of kind `parameter` compute its parameters (positions relative to objects such
//!   as `pre(?g)`, resolved through the world model), the action level executes it, the sensor
//!   batch becomes `sensor` facts, and rules of kind `classify` and `update` change the symbolic
//!   state. When no action rule applies the session asks ([`Status::NeedsInstruction`]) with the
//!   operation, the state and why each rule failed.
//! - **Instruction** ([`InstructionSession`]): the operator answers the questions; each leads
//!   with a [`Prediction`] from the most similar learned substrategy, which the operator may
//!   follow. The recorder turns a demonstration into class-level rules per substrategy (a
//!   `grasp_<class>` shared by every operator, the operator's own steps), checked against the
//!   rule base before they are accepted.
//!
//! # Invariants
//!
//! - API boundary: the cycle talks to the action level through [`wismo_cell::ActionLevel`] only.
//! - Deterministic: the same world, plan and rules give the same actions and events.
//! - Runaway rules end at a cap ([`Caps`]) with an error naming the rules involved.

mod cycle;
mod frames;
mod hygiene;
mod library;
mod log;
mod offers;
mod operators;
mod oracle;
mod plan;
mod predict;
mod recorder;
mod state;
mod teach;

pub use cycle::{
    Caps, Event, ExecutedStep, Question, RuleStats, Session, SessionError, Snapshot, Status,
};
pub use frames::{attr_value, frames_from_world};
pub use hygiene::Existing;
pub use hygiene::{Finding, FindingKind, Graph, GraphEdge, GraphNode, check_rules};
pub use library::{LearnedRule, Library, LibraryError, Provenance};
pub use log::{LogDecodeError, LogTail, Record, decode_log, encode_record};
pub use operators::{
    Goal, OPERATORS, OperationError, Operator, Role, Want, check_operation, operator,
};
pub use oracle::{OracleError, RuleOracle};
pub use plan::{PlanLineError, check_plan, parse_plan_text};
pub use predict::{Lift, Prediction, substrategy_of};
pub use recorder::{ClassLevel, DemoStep, Demonstration, RecorderKind, Unseen, generalise};
pub use state::{StateFact, StateValue};
pub use teach::{
    AcceptReport, Acceptance, Answers, Chosen, ConflictPolicy, Correction, InstructionSession,
    Involved, Offer, Outcome, ParamOffer, ParamOption, ParamValue, Proposal, TeachError,
    TeachState,
};
