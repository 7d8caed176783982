//! The wire form of sessions: the operations, the session document and its parts (answers,
//! the run report, faults), the list of sessions. One codec (with `events`, `question` and
//! `proposal`), used by the live event stream, the snapshots, the
//! command replies and the replay of an instruction log.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use wismo_cell::{ArmedFault, FaultKind, FaultRecord, FaultState};
use wismo_planning::{Answers, ChosenBy, ReportEntry, StateFact};
use wismo_robot::Operation;

use super::*;

/// One operation on the wire.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct OperationDto {
    /// What is to be done.
    pub operator: String,
    /// The gripped object.
    pub gripped: String,
    /// The target object.
    pub target: String,
}

impl OperationDto {
    /// The wire form of an operation.
    pub fn from_op(o: &Operation) -> OperationDto {
        OperationDto {
            operator: o.operator.clone(),
            gripped: o.gripped.clone(),
            target: o.target.clone(),
        }
    }

    /// The operation it names.
    pub fn to_op(&self) -> Operation {
        Operation {
            operator: self.operator.clone(),
            gripped: self.gripped.clone(),
            target: self.target.clone(),
        }
    }
}

/// Operations as the plan checker takes them: each with its 1-based line.
pub fn numbered(ops: &[OperationDto]) -> Vec<(usize, Operation)> {
    ops.iter()
        .enumerate()
        .map(|(i, o)| (i + 1, o.to_op()))
        .collect()
}

/// Simulated time between two `progress` events of one action at least, seconds: ten per
/// simulated second at most, whatever the control rate (100 Hz) or the pace.
pub const PROGRESS_PERIOD_S: f64 = 0.1;

/// A state fact on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct StateFactDto {
    /// Subject (`probe_1`, `robot`).
    pub subject: String,
    /// Attribute (`location`).
    pub attribute: String,
    /// Value as rules write it.
    pub value: String,
}

impl StateFactDto {
    /// The wire form of a state fact.
    pub fn from_fact(f: &StateFact) -> StateFactDto {
        StateFactDto {
            subject: f.subject.clone(),
            attribute: f.attribute.clone(),
            value: f.value.to_string(),
        }
    }
}

/// Operator answers so far.
#[derive(Clone, Copy, Debug, Serialize, utoipa::ToSchema)]
pub struct AnswersDto {
    /// Actions chosen.
    pub choices: usize,
    /// Classifications confirmed.
    pub confirmations: usize,
    /// Classifications corrected.
    pub corrections: usize,
    /// Proposals reviewed.
    pub reviews: usize,
    /// Steps undone.
    pub undos: usize,
    /// Predictions followed.
    pub predicted: usize,
    /// Outcomes as meant, confirmed by going on (not answers).
    pub continued: usize,
    /// All answers.
    pub total: usize,
}

impl AnswersDto {
    /// The wire form of the answer counts.
    pub fn from_answers(a: Answers) -> AnswersDto {
        AnswersDto {
            choices: a.choices,
            confirmations: a.confirmations,
            corrections: a.corrections,
            reviews: a.reviews,
            undos: a.undos,
            predicted: a.predicted,
            continued: a.continued,
            total: a.total(),
        }
    }
}

/// What the last accept did.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct AcceptReportDto {
    /// Rules added.
    pub installed: Vec<String>,
    /// New rules not added (new, existing).
    pub redundant: Vec<(String, String)>,
    /// Learned rules replaced (existing, new).
    pub replaced: Vec<(String, String)>,
    /// Learned rules merged (existing, new, class).
    pub merged: Vec<(String, String, String)>,
    /// The learned rule files the added rules were saved in (one per substrategy), as paths
    /// on the server; `POST /api/rules/undo-accept` takes the accept back.
    pub files: Vec<String>,
}

/// One executed action of the run report.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ReportedActionDto {
    /// Operation index.
    pub operation: usize,
    /// The action.
    pub action: ActionDto,
    /// Who chose it.
    pub chosen_by: ChosenByDto,
    /// How it ended.
    pub state: &'static str,
    /// Why it failed, if it did.
    pub failure: Option<FailureDto>,
}

impl ReportedActionDto {
    /// The wire form of a run report's entry.
    pub fn from_entry(e: &ReportEntry) -> ReportedActionDto {
        ReportedActionDto {
            operation: e.operation,
            action: ActionDto::from_action(&e.action),
            chosen_by: match &e.chosen_by {
                ChosenBy::Rule(r) => ChosenByDto::Rule(r.clone()),
                ChosenBy::Operator(o) => ChosenByDto::Operator(o.clone()),
                ChosenBy::Undo(o) => ChosenByDto::Undo(o.clone()),
            },
            state: e.state,
            failure: e
                .failure
                .as_ref()
                .map(|f| FailureDto::from_failure(e.state, f)),
        }
    }
}

/// A fault armed in a session's cell.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FaultDto {
    /// Its number in the session.
    pub id: u64,
    /// `slip`, `missing`, `displaced` or `obstacle`.
    pub kind: &'static str,
    /// The object it concerns (for an obstacle, the box's name).
    pub object: String,
    /// A displacement, world frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<[f64; 3]>,
    /// An obstacle's centre, world frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre_m: Option<[f64; 3]>,
    /// An obstacle's edge lengths, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f64; 3]>,
    /// `armed` or `triggered`.
    pub state: &'static str,
    /// When it took effect, simulated seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triggered_at_s: Option<f64>,
    /// The action it took effect in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triggered_by: Option<&'static str>,
}

impl FaultDto {
    /// The wire form of an armed fault.
    pub fn from_record(r: &FaultRecord) -> FaultDto {
        let ArmedFault { object, kind } = &r.fault;
        let (offset_m, centre_m, size_m) = match kind {
            FaultKind::Displaced { offset_m } => (Some((*offset_m).into()), None, None),
            FaultKind::Obstacle { centre_m, size_m } => {
                (None, Some(centre_m.coords.into()), Some((*size_m).into()))
            }
            _ => (None, None, None),
        };
        let (state, triggered_at_s, triggered_by) = match &r.state {
            FaultState::Armed => ("armed", None, None),
            FaultState::Triggered { time_s, action } => ("triggered", Some(*time_s), Some(*action)),
        };
        FaultDto {
            id: r.id,
            kind: kind.name(),
            object: object.clone(),
            offset_m,
            centre_m,
            size_m,
            state,
            triggered_at_s,
            triggered_by,
        }
    }
}

/// The session document: `GET /api/sessions/{id}`, the `snapshot` messages of the event
/// stream, and the reply to every command.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionDto {
    /// Always `snapshot`.
    pub kind: &'static str,
    /// Snapshot number: clients keep the highest they have seen.
    pub version: u64,
    /// The session's number in this server.
    pub session: u64,
    /// Its name (its instruction log's and recording's stem).
    pub name: String,
    /// The world it runs in (`GET /api/worlds`).
    pub world: String,
    /// `running`, `paused`, `needs_instruction`, `confirming`, `reviewing`, `completed`,
    /// `failed` or `aborted` — what the session is really doing.
    pub state: &'static str,
    /// Who controls the arm (none: anyone may drive it, nobody answers questions).
    pub controller: Option<String>,
    /// How the session was last driven: `run` goes on after an answer, `step` pauses.
    pub driving: &'static str,
    /// The rule set it runs on.
    pub rules: Vec<String>,
    /// The plan.
    pub plan: Vec<OperationDto>,
    /// The current operation's index (the plan's length when done).
    pub operation_index: usize,
    /// The current operation.
    pub current_operation: Option<OperationDto>,
    /// Operations whose goal was reached.
    pub operations_completed: usize,
    /// Why it stopped or waits.
    pub reason: Option<String>,
    /// The operation a failed or aborted session stopped in.
    pub failed_operation: Option<usize>,
    /// The last failed action's cause.
    pub failure: Option<FailureDto>,
    /// Questions asked so far.
    pub questions: usize,
    /// Operator answers so far.
    pub answers: AnswersDto,
    /// The open question.
    pub question: Option<QuestionDto>,
    /// The outcome awaiting confirmation.
    pub outcome: Option<OutcomeDto>,
    /// The proposal awaiting review.
    pub proposal: Option<ProposalDto>,
    /// What the last accept did.
    pub last_accept: Option<AcceptReportDto>,
    /// Faults armed in the cell.
    pub faults: Vec<FaultDto>,
    /// The symbolic state.
    pub symbolic_state: BTreeMap<String, String>,
    /// The last sensor batch.
    pub batch: Option<BatchDto>,
    /// Actions executed.
    pub actions: usize,
    /// Simulated time, seconds.
    pub simulated_s: f64,
    /// Every executed action in order, with who chose it.
    pub report: Vec<ReportedActionDto>,
    /// The learned rules this session knows (as rule text).
    pub library: String,
    /// Every event so far (in `GET /api/sessions/{id}` and command replies), as the event
    /// stream sent it: kept as JSON text, so that a long session's document costs its length.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<EventDto>>)]
    pub events: Option<Vec<Arc<RawValue>>>,
    /// The instruction log's records so far, as the log holds them (with `events`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<wismo_planning::Record>>)]
    pub records: Option<Vec<Arc<RawValue>>>,
    /// The action under way, while one executes (in `GET /api/sessions/{id}` and the first
    /// snapshot of the event stream; the stream's own snapshots come between actions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub progress: Option<ProgressDto>,
    /// The breakpoints set (`PUT /api/sessions/{id}/breakpoints`), sorted.
    pub breakpoints: Vec<crate::wire::BreakpointDto>,
    /// The breakpoint the session is paused at, if one paused it.
    pub breakpoint: Option<crate::wire::BreakHitDto>,
}

/// The answer to `POST /api/plans`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct CreatedDto {
    /// The session's number.
    pub session: u64,
    /// Its name.
    pub name: String,
    /// Its state.
    pub state: &'static str,
    /// Number of operations.
    pub operations: usize,
    /// Where to read it.
    pub url: String,
    /// Where its events stream (WebSocket).
    pub events_url: String,
    /// The session document.
    pub snapshot: SessionDto,
}

/// A session in the list.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionSummaryDto {
    /// Number.
    pub session: u64,
    /// Name.
    pub name: String,
    /// State.
    pub state: &'static str,
    /// Controller.
    pub controller: Option<String>,
    /// Current operation index.
    pub operation_index: usize,
    /// Number of operations.
    pub operations: usize,
    /// The current operation.
    pub current_operation: Option<OperationDto>,
    /// The plan, one line per operation (`put, probe_1, freezer`), finished or not.
    pub plan: Vec<String>,
    /// Rule set.
    pub rules: Vec<String>,
}

/// An interrupted session that can be resumed from its log.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct InterruptedDto {
    /// Its name.
    pub name: String,
    /// Its world.
    pub world: String,
    /// Its plan, one line per operation.
    pub plan: Vec<String>,
}

/// `GET /api/sessions`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionListDto {
    /// The sessions of this server.
    pub sessions: Vec<SessionSummaryDto>,
    /// Interrupted sessions of the recordings folder.
    pub interrupted: Vec<InterruptedDto>,
}

/// The session document as JSON text: the one serialiser of [`SessionDto`], for the document
/// route, the command replies and the event stream's snapshots alike.
pub fn document_text(doc: &SessionDto) -> String {
    serde_json::to_string(doc).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
}

/// A value's JSON text, to be written as it is inside documents (an event in the session
/// document): serialised once, never parsed again.
pub fn raw_json<T: Serialize + ?Sized>(value: &T) -> Arc<RawValue> {
    serde_json::value::to_raw_value(value)
        .or_else(|e| {
            serde_json::value::to_raw_value(&serde_json::json!({ "error": e.to_string() }))
        })
        .map_or_else(|_| RawValue::NULL.to_owned().into(), Arc::from)
}

/// A record of the instruction log as the log holds it (sorted keys), for the session
/// document.
pub fn record_json(record: &wismo_planning::Record) -> Arc<RawValue> {
    RawValue::from_string(wismo_planning::record_json(record))
        .map_or_else(|_| RawValue::NULL.to_owned().into(), Arc::from)
}
