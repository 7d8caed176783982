//! The thread that owns one session: it drives the cycle, answers commands between actions,
//! makes every step durable before acknowledging it, and publishes events and snapshots.

use std::collections::BTreeMap;
use std::sync::{Arc, PoisonError, mpsc};
use std::time::{Duration, Instant};

use wismo_cell::ActionLevel as _;
use wismo_planning::{Event, InstructionSession, Status, TeachError, TeachState};

use super::gate::StartState;
use super::{Command, Job, RecordedCell, Reply, Shared, StreamItem};
use crate::error::AppError;
use crate::library::{Change, RuleLibrary, RuleSet};
use crate::persist::InstructionLog;
use crate::store::Store;
use crate::wire::{
    AcceptReportDto, AnswersDto, BatchDto, ChosenDto, DeviationDto, EventBody, FailureDto,
    FaultDto, OfferDto, OperationDto, OutcomeDto, PredictionDto, ProposalDto, QuestionDto,
    ReportedActionDto, SessionDto, SuggestionDto, event_body, failure_of,
};

/// While running on, snapshots at most this often (the last one always).
const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// How the session was last driven. After an answer (confirm, accept, reject) a session that
/// was running goes on to the next question, review or end; one that was stepping pauses.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Driving {
    Run,
    Step,
}

impl Driving {
    fn name(self) -> &'static str {
        match self {
            Driving::Run => "run",
            Driving::Step => "step",
        }
    }
}

/// What a worker is made of.
pub(super) struct Parts {
    pub id: u64,
    pub name: String,
    pub session: InstructionSession<RecordedCell>,
    pub log: InstructionLog,
    pub rules: RuleSet,
    pub library: Arc<RuleLibrary>,
    pub library_version: u64,
    pub store: Arc<Store>,
    pub shared: Arc<Shared>,
    pub questions: usize,
    pub run: bool,
}

pub(super) struct Worker {
    id: u64,
    name: String,
    session: InstructionSession<RecordedCell>,
    log: InstructionLog,
    rules: RuleSet,
    library: Arc<RuleLibrary>,
    library_version: u64,
    store: Arc<Store>,
    shared: Arc<Shared>,
    driving: Driving,
    /// Cycle events already published.
    published: usize,
    /// Whether the recording has the initial symbolic state yet.
    state_logged: bool,
    version: u64,
    questions: usize,
    last_batch: Option<BatchDto>,
    last_failure: Option<FailureDto>,
    last_accept: Option<AcceptReportDto>,
    /// The state the last `status` event announced.
    announced: Option<&'static str>,
    /// A step ended: announce the state even if it did not change.
    step_ended: bool,
}

/// A document for the moment between registering a session and its first snapshot.
pub(super) fn placeholder(id: u64, name: &str, world: &str) -> SessionDto {
    SessionDto {
        kind: "snapshot",
        version: 0,
        session: id,
        name: name.to_owned(),
        world: world.to_owned(),
        state: "paused",
        controller: None,
        driving: "step",
        rules: Vec::new(),
        plan: Vec::new(),
        operation_index: 0,
        current_operation: None,
        operations_completed: 0,
        reason: None,
        failed_operation: None,
        failure: None,
        questions: 0,
        answers: AnswersDto::from_answers(wismo_planning::Answers::default()),
        question: None,
        outcome: None,
        proposal: None,
        last_accept: None,
        faults: Vec::new(),
        symbolic_state: BTreeMap::new(),
        batch: None,
        actions: 0,
        simulated_s: 0.0,
        report: Vec::new(),
        library: String::new(),
        events: None,
        records: None,
        progress: None,
        breakpoints: Vec::new(),
        breakpoint: None,
    }
}

/// The HTTP status family of a refusal by the session.
fn refusal(e: TeachError) -> AppError {
    match e {
        TeachError::NotController { controller } => {
            let mut detail = serde_json::Map::new();
            detail.insert("controller".into(), serde_json::json!(controller));
            AppError::ConflictWith {
                message: TeachError::NotController {
                    controller: controller.clone(),
                }
                .to_string(),
                detail,
            }
        }
        TeachError::Conflicts(findings) => {
            let mut detail = serde_json::Map::new();
            let list: Vec<serde_json::Value> = findings
                .iter()
                .map(|f| {
                    serde_json::to_value(crate::wire::FindingDto::from_finding(f))
                        .unwrap_or_default()
                })
                .collect();
            detail.insert("conflicts".into(), serde_json::Value::Array(list));
            AppError::ConflictWith {
                message: TeachError::Conflicts(findings).to_string(),
                detail,
            }
        }
        e @ (TeachError::WrongState { .. } | TeachError::NothingToUndo) => {
            AppError::Conflict(e.to_string())
        }
        e @ (TeachError::BadChoice(_) | TeachError::BadClass { .. }) => {
            AppError::BadRequest(e.to_string())
        }
        TeachError::Invalid { field, reason } => AppError::BadField {
            message: format!("at `{field}`: {reason}"),
            field,
        },
        TeachError::Fault(wismo_cell::FaultError::Invalid { field, reason }) => {
            AppError::BadField {
                message: format!("at `{field}`: {reason}"),
                field: field.to_string(),
            }
        }
        TeachError::Fault(e @ wismo_cell::FaultError::UnknownObject(_)) => AppError::BadField {
            field: "object".into(),
            message: format!("at `object`: {e}"),
        },
        TeachError::Fault(e) => AppError::Unprocessable(e.to_string()),
        e @ TeachError::Execution(_) => AppError::Unprocessable(e.to_string()),
        e => AppError::internal(e),
    }
}

/// Whether a refusal changed nothing (no news for watchers).
fn changed_nothing(e: &AppError) -> bool {
    matches!(
        e,
        AppError::BadRequest(_)
            | AppError::BadRequestWith { .. }
            | AppError::BadField { .. }
            | AppError::Conflict(_)
            | AppError::ConflictWith { .. }
    )
}

impl Worker {
    pub(super) fn new(p: Parts) -> Worker {
        Worker {
            id: p.id,
            name: p.name,
            session: p.session,
            log: p.log,
            rules: p.rules,
            library: p.library,
            library_version: p.library_version,
            store: p.store,
            shared: p.shared,
            driving: if p.run { Driving::Run } else { Driving::Step },
            published: 0,
            state_logged: false,
            version: 0,
            questions: p.questions,
            last_batch: None,
            last_failure: None,
            last_accept: None,
            announced: None,
            step_ended: false,
        }
    }

    pub(super) fn serve(mut self, rx: mpsc::Receiver<Job>) {
        self.keep_running(&rx);
        loop {
            self.wait_open();
            let Ok(job) = rx.recv() else { break };
            self.shared.gate().took();
            let reply = self.handle(job.operator.as_deref(), job.command, job.announce);
            let go_on = reply.is_ok();
            // Answered once the command is done and durable; running on may take long, and its
            // progress goes to the snapshots and the event stream.
            let _ = job.reply.send(reply);
            if go_on {
                self.keep_running(&rx);
            }
        }
    }

    /// About to wait for the next command: publishes what is not yet, then opens the gate
    /// ([`super::gate`]) with what a command's start depends on, so that a stream command
    /// starting now is announced by its sender.
    fn wait_open(&mut self) {
        if self.session.session().events().len() > self.published {
            self.publish();
        }
        self.shared.gate().open(StartState::of(&self.session));
    }

    /// Who drives the cycle for a command: the named operator, else whoever controls the
    /// session, else the REST client (`api`), which may drive a session nobody controls.
    fn driver(&self, operator: Option<&str>) -> String {
        operator
            .map(str::to_owned)
            .or_else(|| self.session.controller().map(str::to_owned))
            .unwrap_or_else(|| "api".to_owned())
    }

    /// Runs on, one action at a time, while the last drive command was Run and the session is
    /// between actions. Commands arriving meanwhile are answered between two actions.
    fn keep_running(&mut self, rx: &mpsc::Receiver<Job>) {
        let mut last_publish = Instant::now();
        let mut stepped_any = false;
        while self.driving == Driving::Run
            && *self.session.state() == TeachState::Cycle(Status::Paused)
        {
            stepped_any = true;
            self.refresh_library();
            let driver = self.driver(None);
            let was_asking = matches!(
                self.session.state(),
                TeachState::Cycle(Status::NeedsInstruction(_))
            );
            let index = self.session.session().operation_index();
            let stepped = self.session.step_to_boundary(&driver).map(|_| ());
            if !was_asking
                && matches!(
                    self.session.state(),
                    TeachState::Cycle(Status::NeedsInstruction(_))
                )
            {
                self.questions += 1;
            }
            if let Err(e) = self.persist_log() {
                tracing::error!("session {}: {e}", self.id);
                break;
            }
            if stepped.is_err() || *self.session.state() != TeachState::Cycle(Status::Paused) {
                break;
            }
            if self.session.session().breakpoint_hit().is_some() {
                // A breakpoint stops running on: the operator looks, then steps or runs.
                self.driving = Driving::Step;
                break;
            }
            // A new operation is reported before its first action starts.
            if last_publish.elapsed() >= PROGRESS_EVERY
                || self.session.session().operation_index() != index
            {
                self.publish();
                last_publish = Instant::now();
            }
            while let Ok(job) = rx.try_recv() {
                self.shared.gate().took();
                let reply = self.handle(job.operator.as_deref(), job.command, job.announce);
                let _ = job.reply.send(reply);
            }
        }
        if *self.session.state() == TeachState::Cycle(Status::Paused) {
            self.driving = Driving::Step;
        }
        if stepped_any {
            self.publish();
        }
    }

    /// Installs the library's newest version if this session uses the learned rules and is
    /// between actions (an outcome awaiting confirmation keeps its rule base until confirmed).
    fn refresh_library(&mut self) -> bool {
        let now = self.library.current();
        if now.version == self.library_version || !self.rules.learned {
            return false;
        }
        // A step a breakpoint paused part-way keeps its rules until it is done.
        if matches!(self.session.state(), TeachState::Confirming(_))
            || self.session.session().is_suspended()
        {
            return false;
        }
        match self.session.set_library(self.rules.learned(&now)) {
            Ok(()) => {
                self.library_version = now.version;
                true
            }
            Err(e) => {
                tracing::warn!("session {}: new library not installed: {e}", self.id);
                false
            }
        }
    }

    fn handle(
        &mut self,
        operator: Option<&str>,
        cmd: Command,
        announce: Option<super::Announce>,
    ) -> Result<Reply, AppError> {
        // Reads answer at once: no driver needed, nothing changes.
        match &cmd {
            Command::Agenda => {
                return Ok(Reply::Agenda(Box::new(crate::wire::AgendaDto::from_view(
                    self.id,
                    &self.session.session().agenda_view(),
                ))));
            }
            Command::Firings(filter) => {
                return Ok(Reply::Firings(
                    filter.apply(self.session.session().events()),
                ));
            }
            Command::Check(chosen) => {
                return self
                    .session
                    .warnings(chosen)
                    .map(|w| {
                        Reply::Warnings(
                            w.iter()
                                .map(crate::wire::WarningDto::from_warning)
                                .collect(),
                        )
                    })
                    .map_err(refusal);
            }
            Command::Situation(demo) => {
                let s = self.session.session();
                let index = s.operation_index();
                let node = s
                    .plan()
                    .get(index)
                    .and_then(|op| demo.situation_of(s.world(), op, &s.state_facts()));
                return Ok(Reply::Situation(node, index));
            }
            _ => {}
        }
        let was_asking = matches!(
            self.session.state(),
            TeachState::Cycle(Status::NeedsInstruction(_))
        );
        let mut driving = self.driving;
        let read_only = matches!(cmd, Command::Preview(..));
        let needs_operator = !matches!(
            cmd,
            Command::Run
                | Command::Step
                | Command::Pause
                | Command::Abort
                | Command::Fault(_)
                | Command::Breakpoints(_)
        );
        if needs_operator && operator.is_none() {
            return Err(AppError::BadField {
                field: "operator".into(),
                message: format!("`{}` needs the `operator` taking part", cmd.name()),
            });
        }
        // Commands name who sends them; only a session nobody controls may be driven without a
        // name (by its REST client).
        let Some(op) = StartState::of(&self.session).driver(operator) else {
            let c = self.session.controller().unwrap_or_default();
            let mut detail = serde_json::Map::new();
            detail.insert("controller".into(), serde_json::json!(c));
            return Err(AppError::ConflictWith {
                message: format!(
                    "session {} is controlled by {c}: name the `operator` sending `{}`",
                    self.id,
                    cmd.name()
                ),
                detail,
            });
        };
        let mut preview = None;
        let mut fault = None;
        let mut step_ended = false;
        if matches!(cmd, Command::Run | Command::Step)
            && self.refresh_library()
            && matches!(
                self.session.state(),
                TeachState::Cycle(Status::NeedsInstruction(_))
            )
        {
            // Rules accepted elsewhere may answer the open question: try them first.
            self.session.reconsider(&op).map_err(refusal)?;
        }
        if let Some(a) = announce
            && self.will_start(&cmd, &op)
        {
            // Actions run on before this command (Run) are told first.
            if self.session.session().events().len() > self.published {
                self.publish();
            }
            // Numbered like every event, so it comes before the action's own events and the
            // status that ends the step, on every stream.
            self.emit(EventBody::CommandStarted {
                command: cmd.name(),
                request: a.request,
                by: op.clone(),
            });
        }
        let result: Result<(), AppError> = match cmd {
            Command::Control => self.session.take_control(&op).map_err(refusal),
            Command::Release => self.session.release_control(&op).map_err(refusal),
            // Answered at once; `keep_running` goes on one action at a time.
            Command::Run if *self.session.state() == TeachState::Cycle(Status::Paused) => self
                .session
                .pause(&op)
                .map(|()| driving = Driving::Run)
                .map_err(refusal),
            Command::Run => self
                .session
                .step(&op)
                .map(|_| driving = Driving::Run)
                .map_err(refusal),
            Command::Step => self
                .session
                .step(&op)
                .map(|_| {
                    driving = Driving::Step;
                    step_ended = true;
                })
                .map_err(refusal),
            Command::Pause => self
                .session
                .pause(&op)
                .map(|()| driving = Driving::Step)
                .map_err(refusal),
            Command::Abort => self.session.abort(&op).map_err(refusal),
            Command::Choose { chosen, go_on } => {
                let as_meant = self
                    .session
                    .choose(&op, chosen)
                    .map(|o| o.as_meant)
                    .map_err(refusal);
                match as_meant {
                    // What was meant happened: going on is the confirmation.
                    Ok(true) if go_on => self.session.confirm(&op, Vec::new()).map_err(refusal),
                    Ok(_) => Ok(()),
                    Err(e) => Err(e),
                }
            }
            Command::Confirm(c) => self.session.confirm(&op, c).map_err(refusal),
            Command::Undo => self.session.undo(&op).map(|_| ()).map_err(refusal),
            Command::Preview(g, t) => self
                .session
                .preview(g.as_deref(), t.as_deref())
                .map(|p| {
                    preview = Some(ProposalDto::from_proposal(
                        &p,
                        self.session.session().world(),
                    ));
                })
                .map_err(refusal),
            Command::Accept(a) => self.accept(&op, a),
            Command::Reject => self.session.reject(&op).map_err(refusal),
            Command::Follow => self.session.follow(&op).map(|_| ()).map_err(refusal),
            Command::Fault(f) => self
                .session
                .arm_fault(&op, f)
                .map(|r| fault = Some(FaultDto::from_record(&r)))
                .map_err(refusal),
            Command::Breakpoints(list) => self.set_breakpoints(list),
            Command::Agenda | Command::Firings(_) | Command::Situation(_) | Command::Check(_) => {
                Ok(())
            }
        };
        self.driving = driving;
        self.step_ended |= step_ended;
        if !was_asking
            && matches!(
                self.session.state(),
                TeachState::Cycle(Status::NeedsInstruction(_))
            )
        {
            self.questions += 1;
        }
        self.persist_log()?;
        // A preview, or a refusal that changed nothing, is no news for watchers (and a new
        // snapshot would replace the preview on the operator's page).
        let unchanged = read_only || result.as_ref().err().is_some_and(changed_nothing);
        if !unchanged {
            self.publish();
        }
        result?;
        Ok(match (preview, fault) {
            (Some(p), _) => Reply::Proposal(Box::new(p)),
            (None, Some(f)) => Reply::Fault(f),
            (None, None) => Reply::Session(self.snapshot()),
        })
    }

    /// Replaces the breakpoints, each rule named checked against the session's rules.
    fn set_breakpoints(&mut self, list: Vec<wismo_planning::Breakpoint>) -> Result<(), AppError> {
        let engine = self.session.session().engine();
        let known: std::collections::BTreeSet<&str> = (0..engine.rule_count())
            .map(|r| engine.rule_name(r))
            .collect();
        for (i, b) in list.iter().enumerate() {
            if let wismo_planning::Breakpoint::Rule(name) = b
                && !known.contains(name.as_str())
            {
                return Err(AppError::BadField {
                    field: format!("breakpoints[{i}].name"),
                    message: format!(
                        "no rule `{name}` in session {}'s rules ({} rules)",
                        self.id,
                        known.len()
                    ),
                });
            }
        }
        self.session.set_breakpoints(list.into_iter().collect());
        Ok(())
    }

    /// Whether `cmd` from `op` passes the session's checks and starts now.
    fn will_start(&self, cmd: &Command, op: &str) -> bool {
        StartState::of(&self.session).will_start(cmd, op)
    }

    /// Accepts the proposal into the library: under the library's write lock the session first
    /// takes the library's newest version (so the checks see every rule accepted meanwhile),
    /// accepts, makes its log durable, and only then are the rule files written (a crash
    /// between the two leaves the log saying what the folder lacks; resuming recovers it).
    fn accept(&mut self, op: &str, mut a: wismo_planning::Acceptance) -> Result<(), AppError> {
        // When the rules were accepted, as a time (UTC), not a session name.
        a.at = crate::session_id::utc_now_text();
        let uses_learned = self.rules.learned;
        let library = self.library.clone();
        let (version, report) = library.change(|current| {
            if uses_learned {
                self.session.set_library(current.clone()).map_err(refusal)?;
            }
            let report = self.session.accept(op, a).map_err(refusal)?;
            self.persist_log()?;
            let mut next = if uses_learned {
                self.session.library().clone()
            } else {
                current.clone()
            };
            if !uses_learned {
                next.adopt_missing(self.session.library());
            }
            let change = Change {
                kind: "accepted".into(),
                by: op.to_owned(),
                rules: report.installed.clone(),
                detail: self.session.demonstrations().last().map(|d| d.id.clone()),
            };
            Ok((next, change, report))
        })?;
        if uses_learned {
            self.library_version = version.version;
        }
        let mut files: Vec<String> = report
            .installed
            .iter()
            .map(|r| {
                let file = format!("{}.rules", wismo_planning::substrategy_of(r));
                self.library.learned_dir().join(file).display().to_string()
            })
            .collect();
        files.sort();
        files.dedup();
        self.last_accept = Some(AcceptReportDto {
            files,
            installed: report.installed,
            redundant: report.redundant,
            replaced: report.replaced,
            merged: report.merged,
        });
        Ok(())
    }

    /// Durable before acknowledged: appends and fsyncs the records of the last step.
    fn persist_log(&mut self) -> Result<(), AppError> {
        let records = self.session.take_unsynced();
        if let Err(e) = self.log.append(&records) {
            self.publish();
            return Err(AppError::Internal(e));
        }
        self.shared
            .records
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .extend(records.iter().map(crate::wire::record_json));
        Ok(())
    }

    /// The state as the session really is: `running` while it runs on after a reply.
    fn state_name(&self) -> &'static str {
        match self.session.state() {
            TeachState::Cycle(Status::Paused) if self.driving == Driving::Run => "running",
            TeachState::Cycle(Status::NeedsInstruction(_)) => "needs_instruction",
            s => s.name(),
        }
    }

    fn snapshot(&self) -> Arc<SessionDto> {
        self.shared
            .snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    fn emit(&mut self, body: EventBody) {
        self.shared.emit(body);
    }

    /// Publishes the new events, the report and the snapshot; logs to the viewer.
    pub(super) fn publish(&mut self) {
        let events: Vec<Event> = self.session.session().events()[self.published..].to_vec();
        // The recording's `/state`: the initial state once, then after every change.
        let state_changed = !std::mem::replace(&mut self.state_logged, true)
            || events
                .iter()
                .any(|e| matches!(e, Event::StateChanged { .. }));
        self.published += events.len();
        let controller = self.session.controller().map(str::to_owned);
        for e in &events {
            crate::session::log_event(self.session.session().cell(), e);
            match e {
                Event::ActionExecuted { batch } => {
                    self.last_failure = failure_of(batch);
                    self.last_batch = Some(BatchDto::from_batch(batch));
                }
                // The session's own status events say what the session really does (the
                // cycle's status is one part of it).
                Event::Status(_) => continue,
                _ => {}
            }
            self.emit(event_body(e, controller.as_deref()));
        }
        crate::session::log_lines(self.session.session().cell());
        if state_changed {
            let cell = self.session.session().cell();
            crate::session::log_state(cell, &self.session.session().state());
        }
        // The agenda at each question: what the session knew when it asked.
        let asked = events.iter().any(|e| {
            matches!(
                e,
                Event::Status(wismo_planning::Status::NeedsInstruction(_))
            )
        });
        if asked {
            let cell = self.session.session().cell();
            crate::session::log_agenda(cell, &self.session.session().agenda_view());
        }
        let doc = self.document();
        if self.announced != Some(doc.state) || std::mem::take(&mut self.step_ended) {
            self.announced = Some(doc.state);
            self.emit(EventBody::Status {
                state: doc.state,
                reason: doc.reason.clone(),
            });
        }
        *self
            .shared
            .stats
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = self.session.session().rule_stats().clone();
        let plan_lines: Vec<String> = doc
            .plan
            .iter()
            .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
            .collect();
        self.store.session_state(&self.name, &plan_lines, doc.state);
        crate::session::checkpoint(self.session.session().cell(), doc.state);
        // Made between actions: no action is under way, so the document has no `progress`.
        let text: Arc<str> = crate::wire::document_text(&doc).into();
        *self
            .shared
            .snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = Arc::new(doc);
        let _ = self.shared.stream.send(StreamItem::Snapshot(text));
    }

    fn document(&mut self) -> SessionDto {
        self.version += 1;
        let s = &self.session;
        let world = s.session().world();
        let plan = s.session().plan();
        let index = s.session().operation_index();
        let state = s.state();
        let question = match state {
            TeachState::Cycle(Status::NeedsInstruction(q)) => Some(QuestionDto {
                operation: q.operation,
                op: OperationDto::from_op(&q.op),
                state: q.state.clone(),
                why: q.why.clone(),
                // The cycle's own account first: a guarded stop that the classification found
                // to be a deviation is the failure to recover from, in the cycle's words.
                failure: q
                    .failure
                    .as_ref()
                    .map(|f| {
                        let state = self.last_failure.as_ref().map_or("failed", |l| l.state);
                        FailureDto::from_failure(state, f)
                    })
                    .or_else(|| self.last_failure.clone()),
                deviations: q
                    .deviations
                    .iter()
                    .map(DeviationDto::from_deviation)
                    .collect(),
                prediction: s.prediction().map(PredictionDto::from_prediction),
                suggestion: s.suggestion().map(|x| SuggestionDto {
                    chosen: ChosenDto::from_chosen(&x.chosen),
                    reason: x.reason,
                }),
                offers: s.offers().iter().map(OfferDto::from_offer).collect(),
            }),
            _ => None,
        };
        let outcome = match state {
            TeachState::Confirming(o) => Some(OutcomeDto::from_outcome(o)),
            _ => None,
        };
        let proposal = s.proposal().map(|p| ProposalDto::from_proposal(p, world));
        let (reason, failed_operation) = match state {
            TeachState::Cycle(Status::Failed(wismo_planning::FailedAt {
                operation,
                reason,
                ..
            })) => (Some(reason.clone()), Some(*operation)),
            TeachState::Cycle(Status::Aborted { operation }) => (
                Some(format!(
                    "aborted by the operator in operation {}",
                    operation + 1
                )),
                Some(*operation),
            ),
            TeachState::Cycle(Status::NeedsInstruction(q)) => (
                Some(match &self.last_failure {
                    Some(f) => format!(
                        "operation {} ({}, {}, {}) needs instruction: the last action failed \
                         ({}: {}) and no rule knows what to do next",
                        q.operation + 1,
                        q.op.operator,
                        q.op.gripped,
                        q.op.target,
                        f.cause,
                        f.reason
                    ),
                    None => format!(
                        "operation {} ({}, {}, {}) needs instruction: no action rule applies",
                        q.operation + 1,
                        q.op.operator,
                        q.op.gripped,
                        q.op.target
                    ),
                }),
                None,
            ),
            _ => (None, None),
        };
        let operations_completed = match state {
            TeachState::Cycle(Status::Completed) => plan.len(),
            _ => index.min(plan.len()),
        };
        SessionDto {
            kind: "snapshot",
            version: self.version,
            session: self.id,
            name: self.name.clone(),
            world: s.session().world().name().to_owned(),
            state: self.state_name(),
            controller: s.controller().map(str::to_owned),
            driving: self.driving.name(),
            rules: self.rules.names.clone(),
            plan: plan.iter().map(OperationDto::from_op).collect(),
            operation_index: index,
            current_operation: plan.get(index).map(OperationDto::from_op),
            operations_completed,
            reason,
            failed_operation,
            failure: question
                .as_ref()
                .and_then(|q| q.failure.clone())
                .or_else(|| self.last_failure.clone()),
            questions: self.questions,
            answers: AnswersDto::from_answers(s.answers()),
            question,
            outcome,
            proposal,
            last_accept: self.last_accept.clone(),
            faults: s.faults().iter().map(FaultDto::from_record).collect(),
            symbolic_state: s.session().state().into_iter().collect(),
            batch: self.last_batch.clone(),
            actions: s.session().report().len(),
            simulated_s: s.session().cell().time_s(),
            report: s
                .session()
                .report()
                .iter()
                .map(ReportedActionDto::from_entry)
                .collect(),
            library: s.library().to_text(),
            events: None,
            records: None,
            progress: None,
            breakpoints: s
                .session()
                .breakpoints()
                .iter()
                .map(crate::wire::BreakpointDto::from_breakpoint)
                .collect(),
            breakpoint: s
                .session()
                .breakpoint_hit()
                .map(crate::wire::BreakHitDto::from_hit),
        }
    }
}
