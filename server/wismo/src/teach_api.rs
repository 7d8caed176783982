//! Instruction (teach-in) sessions over REST and WebSocket.
//!
//! - `POST /api/teach` starts a session: JSON `{"operations": [...], "operator": "ada"}` or the
//!   paper's text form (`text/plain`, `?operator=ada`). The rule base is
//!   `rules/handling/classify.rules` (classification and model update only: every action and
//!   parameter rule is what teaching supplies) plus the learned library read from the learned
//!   folder (`rules/learned/` of the project, or `wismo serve --learned DIR`). The operator
//!   named takes control at once. JSON `{"resume": "<session name>", "operator": "ada"}`
//!   instead resumes an interrupted session (its log has no `finished` record; a server that
//!   stopped or crashed) by replaying its log; it goes on appending to the same log.
//! - `GET /api/teach/{id}`: the state, the question with its offers, the outcome, the proposal
//!   (rules, findings, graph with DOT), the symbolic state, the last sensor batch, the events
//!   and the instruction log. Open to everyone (watchers).
//! - `POST /api/teach/{id}/{command}` with `control`, `release`, `run`, `step`, `pause`,
//!   `abort`, `choose`, `confirm`, `undo`, `preview`, `accept`, `reject`; the body is JSON with
//!   `operator` and whatever the command needs. Anyone but the controller gets a 409.
//! - `GET /api/teach/{id}/events`: a WebSocket sending `{"kind":"snapshot", ...}` after every
//!   command (the same document as `GET`), and while running at most four times a second.
//!
//! After Run, an answer (confirm, accept, reject) runs on to the next question, review or end;
//! after Step it pauses. The command is answered first (a snapshot saying `paused` with
//! `driving: "run"`); running on is reported by the snapshots that follow, the last of which
//! waits for someone (asking, reviewing, a final state, or `paused` with `driving: "step"`).
//! Running goes one action at a time, so commands sent meanwhile (Pause, Abort) are answered
//! between two actions. Accepted rules are handed to every other session,
//! so that their reviews check against them and their own accepts keep them.
//!
//! Each session runs on its own OS thread that owns the [`InstructionSession`], its simulated
//! cell and its instruction log, like plan sessions ([`crate::plans`]). A command is answered
//! only after the records it produced were appended and fsynced to `<recordings>/<name>.log`,
//! and after accepted rules were written (atomically) to the learned folder.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex, PoisonError};

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::QueryRejection;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::{Value as J, json};
use tokio::sync::{broadcast, oneshot};
use wismo_cell::{Action, CellConfig, SensorBatch, SimulatedCell};
use wismo_planning::{
    Acceptance, Caps, Chosen, ConflictPolicy, Event, InstructionSession, Involved, Library,
    ParamValue, Proposal, RecorderKind, StateFact, StateValue, TeachError, TeachState, check_plan,
    parse_plan_text,
};
use wismo_robot::{Operation, World};
use wismo_viz::{VizCommand, VizHandle};

use crate::dto::PoseDto;
use crate::error::AppError;
use crate::persist::{InstructionLog, save_learned};
use crate::state::AppState;

/// The hand-written rule files a teaching session starts from.
pub const TEACHING_BASE: &[&str] = &["rules/handling/classify.rules"];

/// The instruction sessions of one server.
pub struct Teach {
    world: Arc<World>,
    viz: VizHandle,
    recordings: PathBuf,
    learned: Mutex<PathBuf>,
    inner: Arc<Mutex<Inner>>,
}

#[derive(Default)]
struct Inner {
    next_id: u64,
    sessions: BTreeMap<u64, Arc<Handle>>,
}

struct Handle {
    /// The session's name (its log is `<recordings>/<name>.log`).
    name: String,
    commands: mpsc::Sender<Job>,
    snapshot: Arc<Mutex<J>>,
    events: broadcast::Sender<String>,
}

type Reply = Result<J, (StatusCode, J)>;

struct Job {
    operator: String,
    command: Cmd,
    reply: oneshot::Sender<Reply>,
}

enum Cmd {
    Control,
    Release,
    Run,
    Step,
    Pause,
    Abort,
    Choose(Chosen),
    Confirm(Vec<StateFact>),
    Undo,
    Preview(Option<String>, Option<String>),
    Accept(Acceptance),
    Reject,
    /// Another session accepted rules: the shared library now (not an operator's command).
    Library(Library),
}

/// How the operator last drove the cycle. After an answer (confirm, accept, reject) a
/// session that was running goes on to the next question, review or end; one that was
/// stepping stays paused.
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

/// While running, progress snapshots at most this often (the final one always).
const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_millis(250);

impl Teach {
    /// Sessions for `world`; logs go to `recordings`, learned rules to `rules/learned/` of the
    /// project until [`Teach::set_learned_dir`].
    pub fn new(world: Arc<World>, viz: VizHandle, recordings: PathBuf) -> Teach {
        Teach {
            world,
            viz,
            recordings,
            learned: Mutex::new(crate::paths::learned_dir()),
            inner: Arc::new(Mutex::new(Inner::default())),
        }
    }

    /// Where learned rules are read from and written to.
    pub fn set_learned_dir(&self, dir: PathBuf) {
        *self.learned.lock().unwrap_or_else(PoisonError::into_inner) = dir;
    }

    /// Where instruction logs are written.
    pub(crate) fn recordings_dir(&self) -> &std::path::Path {
        &self.recordings
    }

    /// Where learned rules are read from and written to.
    pub(crate) fn learned_dir(&self) -> PathBuf {
        self.learned
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    fn get(&self, id: u64) -> Result<Arc<Handle>, AppError> {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .sessions
            .get(&id)
            .cloned()
            .ok_or_else(|| AppError::NotFound(format!("no instruction session {id}")))
    }

    fn start(&self, ops: Vec<(usize, Operation)>, operator: &str) -> Result<J, AppError> {
        check_plan(&self.world, &ops).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| format!("plan line {}: {}", e.line, e.reason))
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        let base = teaching_base()?;
        let library = load_library(&self.learned_dir())?;
        let cell = self.cell()?;
        let plan: Vec<Operation> = ops.into_iter().map(|(_, o)| o).collect();

        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        let id = inner.next_id + 1;
        let name = format!("{}-teach-{id}", crate::session::new_session_id());
        let mut session = InstructionSession::new(
            self.world.clone(),
            base,
            library,
            cell,
            plan,
            Caps::default(),
            RecorderKind::Relevant,
            &name,
        )
        .map_err(|e| AppError::BadRequest(e.to_string()))?;
        session
            .take_control(operator)
            .map_err(|e| AppError::BadRequest(e.to_string()))?;
        let mut log = InstructionLog::create(&self.recordings, &name)?;
        log.append(&session.take_unsynced())?;
        self.spawn(&mut inner, name, session, log, 0)
    }

    /// Resumes the interrupted session `name` (a log in the recordings folder without a
    /// `finished` record) for `operator`: the log is replayed on a fresh cell with the learned
    /// rules on disk, and the session goes on appending to the same log. Whoever had control
    /// when it was interrupted loses it to `operator`.
    fn resume(&self, name: &str, operator: &str) -> Result<J, AppError> {
        if name.is_empty()
            || name.starts_with('.')
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(AppError::BadRequest(format!(
                "`{name}` is not a session name (letters, digits, `_` and `-`)"
            )));
        }
        let path = self.recordings.join(format!("{name}.log"));
        if !path.is_file() {
            return Err(AppError::NotFound(format!("no instruction log {name}.log")));
        }
        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        if inner.sessions.values().any(|h| h.name == name) {
            return Err(AppError::Conflict(format!(
                "session {name} is open: take control of it instead"
            )));
        }
        let (mut log, records) =
            InstructionLog::reopen(&path).map_err(|e| AppError::Unprocessable(format!("{e:#}")))?;
        if records
            .iter()
            .any(|r| matches!(r, wismo_planning::Record::Finished { .. }))
        {
            return Err(AppError::Conflict(format!(
                "session {name} has finished: there is nothing to resume"
            )));
        }
        match records.first() {
            Some(wismo_planning::Record::Started { world, .. }) if world == self.world.name() => {}
            Some(wismo_planning::Record::Started { world, .. }) => {
                return Err(AppError::Unprocessable(format!(
                    "session {name} ran in world `{world}`; this server runs `{}`",
                    self.world.name()
                )));
            }
            _ => {
                return Err(AppError::Unprocessable(format!(
                    "{name}.log does not start with a `started` record"
                )));
            }
        }
        let library = load_library(&self.learned_dir())?;
        // A crash after an accept's record was fsynced but before its rule files were renamed
        // leaves the log saying what the folder lacks: the replay installs them, and they are
        // written below.
        let unsaved = records.iter().any(|r| match r {
            wismo_planning::Record::Accepted { rules, .. } => {
                rules.iter().any(|n| library.get(n).is_none())
            }
            _ => false,
        });
        let mut session = InstructionSession::resume(
            self.world.clone(),
            teaching_base()?,
            library,
            self.cell()?,
            Caps::default(),
            &records,
        )
        .map_err(|e| AppError::Unprocessable(format!("{name}.log cannot be resumed: {e}")))?;
        if unsaved {
            save_learned(&self.learned_dir(), &session.library().files())?;
        }
        if let Some(holder) = session.controller().map(str::to_owned)
            && holder != operator
        {
            session
                .release_control(&holder)
                .map_err(|e| AppError::Internal(anyhow::anyhow!("{e}")))?;
        }
        if session.controller().is_none() {
            session
                .take_control(operator)
                .map_err(|e| AppError::Internal(anyhow::anyhow!("{e}")))?;
        }
        log.append(&session.take_unsynced())?;
        // Questions asked so far: every choice answered one, and one may be open.
        let questions = session.answers().choices
            + usize::from(matches!(session.state(), TeachState::Asking(_)));
        self.spawn(&mut inner, name.to_owned(), session, log, questions)
    }

    fn cell(&self) -> Result<SimulatedCell, AppError> {
        SimulatedCell::new(&self.world, CellConfig::default())
            .map_err(|e| AppError::Internal(anyhow::anyhow!("simulated cell: {e}")))
    }

    /// Starts the thread of a session and registers it; its first snapshot.
    fn spawn(
        &self,
        inner: &mut Inner,
        name: String,
        session: InstructionSession<SimulatedCell>,
        log: InstructionLog,
        questions: usize,
    ) -> Result<J, AppError> {
        inner.next_id += 1;
        let id = inner.next_id;
        let (commands, rx) = mpsc::channel();
        let (events, _) = broadcast::channel(256);
        let mut worker = Worker {
            id,
            name: name.clone(),
            session,
            log,
            learned: self.learned_dir(),
            viz: self.viz.clone(),
            snapshot: Arc::new(Mutex::new(J::Null)),
            events: events.clone(),
            peers: self.inner.clone(),
            driving: Driving::Step,
            pending_library: None,
            published: 0,
            version: 0,
            questions,
            last_batch: None,
            report: None,
        };
        worker.publish();
        let snapshot = worker.snapshot.clone();
        std::thread::Builder::new()
            .name(format!("teach-{id}"))
            .spawn(move || worker.serve(rx))
            .map_err(|e| AppError::Internal(anyhow::anyhow!("cannot start the thread: {e}")))?;
        let first = snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        inner.sessions.insert(
            id,
            Arc::new(Handle {
                name,
                commands,
                snapshot,
                events,
            }),
        );
        Ok(first)
    }
}

/// The hand-written rule files a teaching session starts from, read from the project.
fn teaching_base() -> Result<Vec<(String, String)>, AppError> {
    let root = crate::paths::project_root();
    TEACHING_BASE
        .iter()
        .map(|f| {
            std::fs::read_to_string(root.join(f))
                .map(|t| ((*f).to_owned(), t))
                .map_err(|e| AppError::Internal(anyhow::anyhow!("cannot read {f}: {e}")))
        })
        .collect()
}

/// Reads every `*.rules` file of the learned folder (a missing folder is an empty library).
fn load_library(dir: &std::path::Path) -> Result<Library, AppError> {
    let mut files: Vec<(String, String)> = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "rules") {
                let text = std::fs::read_to_string(&p).map_err(|err| {
                    AppError::Internal(anyhow::anyhow!("cannot read {}: {err}", p.display()))
                })?;
                let name = p
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                files.push((name, text));
            }
        }
    }
    files.sort();
    let sources: Vec<(&str, &str)> = files
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    Library::parse(&sources).map_err(|e| AppError::Internal(anyhow::anyhow!("learned rules: {e}")))
}

struct Worker {
    id: u64,
    name: String,
    session: InstructionSession<SimulatedCell>,
    log: InstructionLog,
    learned: PathBuf,
    viz: VizHandle,
    snapshot: Arc<Mutex<J>>,
    events: broadcast::Sender<String>,
    /// The server's sessions, to hand accepted rules to the others.
    peers: Arc<Mutex<Inner>>,
    driving: Driving,
    /// A library from another session, installed as soon as this one is between actions.
    pending_library: Option<Library>,
    published: usize,
    /// Snapshot number: clients keep the highest they have seen.
    version: u64,
    questions: usize,
    last_batch: Option<J>,
    report: Option<J>,
}

fn refusal(e: &TeachError) -> (StatusCode, J) {
    let status = match e {
        TeachError::NotController { .. }
        | TeachError::WrongState { .. }
        | TeachError::NothingToUndo
        | TeachError::Conflicts(_) => StatusCode::CONFLICT,
        TeachError::BadChoice(_) | TeachError::BadClass { .. } => StatusCode::BAD_REQUEST,
        TeachError::Execution(_) => StatusCode::UNPROCESSABLE_ENTITY,
        _ => StatusCode::INTERNAL_SERVER_ERROR,
    };
    let mut body = json!({ "error": e.to_string() });
    match e {
        TeachError::NotController { controller } => body["controller"] = json!(controller),
        TeachError::Conflicts(findings) => {
            body["conflicts"] = J::Array(findings.iter().map(finding_json).collect())
        }
        _ => {}
    }
    (status, body)
}

impl Worker {
    fn serve(mut self, rx: mpsc::Receiver<Job>) {
        while let Ok(job) = rx.recv() {
            let reply = self.handle(&job.operator, job.command);
            let go_on = reply.is_ok();
            // Answered once the command is done and durable; running on may take long, and its
            // progress goes to the snapshot and the WebSocket.
            let _ = job.reply.send(reply);
            if go_on {
                self.keep_running(&rx);
            }
        }
    }

    /// Runs on, one action at a time, while the operator's last drive command was Run and
    /// the session is between actions. Commands arriving meanwhile (Pause, Abort, a watcher's
    /// Take control) are answered between two actions. A session left between actions is no
    /// longer running on (a snapshot says `paused` with `driving: "step"`).
    fn keep_running(&mut self, rx: &mpsc::Receiver<Job>) {
        let mut last_publish = std::time::Instant::now();
        let mut stepped_any = false;
        while self.driving == Driving::Run && *self.session.state() == TeachState::Paused {
            stepped_any = true;
            let Some(operator) = self.session.controller().map(str::to_owned) else {
                break;
            };
            let stepped = self.session.step(&operator).map(|_| ());
            if matches!(self.session.state(), TeachState::Asking(_)) {
                self.questions += 1;
            }
            if let Err((_, e)) = self.persist() {
                tracing::error!("instruction session {}: {}", self.id, e["error"]);
                break;
            }
            if stepped.is_err() || *self.session.state() != TeachState::Paused {
                break;
            }
            if last_publish.elapsed() >= PROGRESS_EVERY {
                self.publish();
                last_publish = std::time::Instant::now();
            }
            while let Ok(job) = rx.try_recv() {
                let reply = self.handle(&job.operator, job.command);
                let _ = job.reply.send(reply);
            }
        }
        if *self.session.state() == TeachState::Paused {
            self.driving = Driving::Step;
        }
        if stepped_any {
            self.publish();
        }
    }

    fn handle(&mut self, op: &str, cmd: Cmd) -> Reply {
        let s = &mut self.session;
        let was_asking = matches!(s.state(), TeachState::Asking(_));
        let mut extra = J::Null;
        let mut driving = self.driving;
        let read_only = matches!(cmd, Cmd::Preview(..));
        let result: Result<(), TeachError> = match cmd {
            Cmd::Control => s.take_control(op),
            Cmd::Release => s.release_control(op),
            // The first action now, the rest in `keep_running`.
            Cmd::Run => s.step(op).map(|_| driving = Driving::Run),
            Cmd::Step => s.step(op).map(|_| driving = Driving::Step),
            Cmd::Pause => s.pause(op).map(|()| driving = Driving::Step),
            Cmd::Abort => s.abort(op),
            Cmd::Choose(c) => s.choose(op, c).map(|_| ()),
            Cmd::Confirm(c) => s.confirm(op, c),
            Cmd::Undo => s.undo(op).map(|_| ()),
            Cmd::Preview(g, t) => s.preview(g.as_deref(), t.as_deref()).map(|p| {
                extra = proposal_json(&p, s.session().world());
            }),
            Cmd::Accept(a) => s.accept(op, a).map(|r| {
                self.report = Some(json!({
                    "installed": r.installed, "redundant": r.redundant,
                    "replaced": r.replaced, "merged": r.merged,
                }));
            }),
            Cmd::Reject => s.reject(op),
            Cmd::Library(library) => {
                self.pending_library = Some(library);
                Ok(())
            }
        };
        self.driving = driving;
        if !was_asking && matches!(self.session.state(), TeachState::Asking(_)) {
            self.questions += 1;
        }
        let accepted = self.persist()?;
        if accepted {
            self.share_library();
        }
        let library_changed = self.install_pending_library();
        // A preview, or a refusal that changed nothing, is no news for watchers (and a new
        // snapshot would replace the preview on the operator's page).
        let unchanged = read_only
            || matches!(
                result,
                Err(TeachError::NotController { .. }
                    | TeachError::WrongState { .. }
                    | TeachError::BadChoice(_)
                    | TeachError::BadClass { .. }
                    | TeachError::NothingToUndo
                    | TeachError::Conflicts(_))
            );
        if !unchanged || library_changed {
            self.publish();
        }
        match result {
            Err(e) => Err(refusal(&e)),
            Ok(()) if !extra.is_null() => Ok(extra),
            Ok(()) => Ok(self
                .snapshot
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .clone()),
        }
    }

    /// Durable before acknowledged: appends and fsyncs the records of the last step, then
    /// writes the learned rules if some were accepted (returned `true`).
    fn persist(&mut self) -> Result<bool, (StatusCode, J)> {
        let records = self.session.take_unsynced();
        let accepted = records
            .iter()
            .any(|r| matches!(r, wismo_planning::Record::Accepted { .. }));
        let saved = self.log.append(&records).and_then(|()| {
            if accepted {
                save_learned(&self.learned, &self.session.library().files())
            } else {
                Ok(())
            }
        });
        if let Err(e) = saved {
            self.publish();
            return Err((
                StatusCode::INTERNAL_SERVER_ERROR,
                json!({ "error": format!("{e:#}") }),
            ));
        }
        Ok(accepted)
    }

    /// Hands this session's library (just saved) to every other session of the server, so
    /// that their reviews check against it and their rules do not overwrite it.
    fn share_library(&self) {
        let peers: Vec<Arc<Handle>> = self
            .peers
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .sessions
            .iter()
            .filter(|(id, _)| **id != self.id)
            .map(|(_, h)| h.clone())
            .collect();
        for h in peers {
            let (reply, _) = oneshot::channel();
            let _ = h.commands.send(Job {
                operator: String::new(),
                command: Cmd::Library(self.session.library().clone()),
                reply,
            });
        }
    }

    /// Installs a library another session shared, unless an outcome awaits confirmation (then
    /// after it).
    /// Whether a library was installed.
    fn install_pending_library(&mut self) -> bool {
        if matches!(self.session.state(), TeachState::Confirming(_)) {
            return false;
        }
        let Some(library) = self.pending_library.take() else {
            return false;
        };
        match self.session.set_library(library) {
            Ok(()) => true,
            Err(e) => {
                tracing::warn!(
                    "instruction session {}: shared rules not installed: {e}",
                    self.id
                );
                false
            }
        }
    }

    fn publish(&mut self) {
        let s = &self.session;
        let events = s.session().events();
        for e in &events[self.published..] {
            if let Event::ActionExecuted { batch } = e {
                self.last_batch = Some(batch_json(batch));
                for (t, q) in &batch.motion {
                    self.viz.send(VizCommand::LogArmState {
                        sim_time_secs: *t,
                        joints: *q,
                        gripper_width_m: batch.gripper_width_m,
                    });
                }
                self.viz.send(VizCommand::LogArmState {
                    sim_time_secs: batch.time_s,
                    joints: batch.joints,
                    gripper_width_m: batch.gripper_width_m,
                });
            }
        }
        self.published = events.len();
        let world = s.session().world();
        let plan = s.session().plan();
        let index = s.session().operation_index();
        let state = s.state();
        let question = match state {
            TeachState::Asking(q) => json!({
                "operation": q.operation,
                "op": op_json(&q.op),
                "state": q.state.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
                "why": q.why,
                "offers": s.offers().iter().map(|o| json!({
                    "action": o.action, "summary": o.summary,
                    "params": o.params.iter().map(|p| json!({
                        "name": p.name, "required": p.required,
                        "offset_allowed": p.offset_allowed, "number_allowed": p.number_allowed,
                        "options": p.options.iter().map(|x| json!({
                            "value": param_json(&x.value), "text": x.text, "resolved": x.resolved,
                        })).collect::<Vec<_>>(),
                    })).collect::<Vec<_>>(),
                })).collect::<Vec<_>>(),
            }),
            _ => J::Null,
        };
        let outcome = match state {
            TeachState::Confirming(o) => json!({
                "operation": o.operation,
                "chosen": chosen_json(&o.chosen),
                "executed": action_json(&o.executed),
                "batch": batch_json(&o.batch),
                "classification": o.classification.iter().map(fact_json).collect::<Vec<_>>(),
                "state": o.state.iter().map(fact_json).collect::<Vec<_>>(),
            }),
            _ => J::Null,
        };
        let proposal = s.proposal().map_or(J::Null, |p| proposal_json(p, world));
        let (reason, failed_op) = match state {
            TeachState::Failed { operation, reason } => (Some(reason.clone()), Some(*operation)),
            TeachState::Aborted { operation } => (Some("aborted".to_owned()), Some(*operation)),
            _ => (None, None),
        };
        let answers = s.answers();
        self.version += 1;
        let doc = json!({
            "kind": "snapshot",
            "version": self.version,
            "session": self.id,
            "name": self.name,
            "log_path": self.log.path().display().to_string(),
            "state": state.name(),
            "controller": s.controller(),
            "driving": self.driving.name(),
            "plan": plan.iter().map(op_json).collect::<Vec<_>>(),
            "operation_index": index,
            "current_operation": plan.get(index).map(op_json),
            "reason": reason,
            "failed_operation": failed_op,
            "questions": self.questions,
            "answers": {
                "choices": answers.choices, "confirmations": answers.confirmations,
                "corrections": answers.corrections, "reviews": answers.reviews,
                "undos": answers.undos, "total": answers.total(),
            },
            "question": question,
            "outcome": outcome,
            "proposal": proposal,
            "last_accept": self.report,
            "symbolic_state": s.session().state().into_iter().collect::<BTreeMap<_, _>>(),
            "batch": self.last_batch,
            "events": events.iter().enumerate().map(|(i, e)| event_json(i, e)).collect::<Vec<_>>(),
            "records": s.records().iter().map(|r| r.to_json()).collect::<Vec<_>>(),
            "library": s.library().to_text(),
        });
        let text = doc.to_string();
        // Counts and journal first: whoever sees the new snapshot sees them too.
        crate::activity::teach_published(&self.viz, &self.name, &self.session);
        *self.snapshot.lock().unwrap_or_else(PoisonError::into_inner) = doc;
        let _ = self.events.send(text);
    }
}

fn op_json(o: &Operation) -> J {
    json!({ "operator": o.operator, "gripped": o.gripped, "target": o.target })
}

fn fact_json(f: &StateFact) -> J {
    json!({ "subject": f.subject, "attribute": f.attribute, "value": f.value.to_string() })
}

fn involved(i: Involved) -> &'static str {
    i.name()
}

fn param_json(p: &ParamValue) -> J {
    match p {
        ParamValue::Position { kind, of, offset_m } => {
            json!({ "position": { "kind": kind, "of": involved(*of), "offset_m": offset_m } })
        }
        ParamValue::Number(x) => json!({ "number": x }),
        ParamValue::Attribute {
            of,
            attribute,
            factor,
        } => {
            json!({ "attribute": { "of": involved(*of), "attribute": attribute, "factor": factor } })
        }
    }
}

fn chosen_json(c: &Chosen) -> J {
    json!({
        "action": c.action,
        "params": c.params.iter().map(|(n, v)| json!({ "name": n, "value": param_json(v), "text": v.text() })).collect::<Vec<_>>(),
    })
}

fn finding_json(f: &wismo_planning::Finding) -> J {
    json!({
        "kind": f.kind.name(), "new_rule": f.new_rule, "existing_rule": f.existing_rule,
        "new_text": f.new_text, "existing_text": f.existing_text,
        "existing_learned": f.existing_learned, "merged_class": f.merged_class,
    })
}

fn proposal_json(p: &Proposal, world: &World) -> J {
    let classes = |object: &str| -> Vec<String> {
        world
            .object(object)
            .map(|o| {
                world
                    .ancestors(&o.class)
                    .into_iter()
                    .map(str::to_owned)
                    .collect()
            })
            .unwrap_or_default()
    };
    let op = &p.demonstration.op;
    json!({
        "demonstration": p.demonstration.id,
        "operation": op_json(op),
        "level": { "gripped": p.level.gripped, "target": p.level.target },
        "class_options": { "gripped": classes(&op.gripped), "target": classes(&op.target) },
        "text": p.text(),
        "rules": p.rules.iter().map(|r| json!({ "name": r.name(), "text": r.text() })).collect::<Vec<_>>(),
        "findings": p.findings.iter().map(finding_json).collect::<Vec<_>>(),
        "conflicts": p.conflicts().len(),
        "graph": {
            "nodes": p.graph.nodes.iter().map(|n| json!({ "id": n.id, "label": n.label })).collect::<Vec<_>>(),
            "edges": p.graph.edges.iter().map(|e| json!({ "from": e.from, "to": e.to, "label": e.label })).collect::<Vec<_>>(),
            "dot": p.graph.dot(&p.demonstration.id),
        },
    })
}

fn action_json(a: &Action) -> J {
    match a {
        Action::GrossMotion { target } => {
            json!({ "action": "gross_motion", "target": target.name })
        }
        Action::FineMotion { target, guard } => json!({
            "action": "fine_motion", "target": target.name,
            "force_limit_n": guard.map(|g| g.max_force_n),
        }),
        Action::Grip { force_n } => json!({ "action": "grip", "force_n": force_n }),
        Action::Screw {
            turns,
            max_torque_nm,
        } => json!({ "action": "screw", "turns": turns, "max_torque_nm": max_torque_nm }),
        other => json!({ "action": other.kind() }),
    }
}

fn batch_json(b: &SensorBatch) -> J {
    let detail = match &b.state {
        wismo_cell::ActionState::Completed => None,
        wismo_cell::ActionState::StoppedOnContact { force_n, with } => Some(format!(
            "{force_n:.1} N against {}",
            with.as_deref().unwrap_or("something")
        )),
        wismo_cell::ActionState::Blocked { reason }
        | wismo_cell::ActionState::Failed { reason } => Some(reason.clone()),
    };
    json!({
        "action": b.action, "state": b.state.name(), "detail": detail,
        "force_n": [b.force_n.x, b.force_n.y, b.force_n.z],
        "torque_nm": [b.torque_nm.x, b.torque_nm.y, b.torque_nm.z],
        "joints_rad": b.joints, "tool": PoseDto::from_iso(&b.world_from_tool),
        "gripper_width_m": b.gripper_width_m, "grip_force_n": b.grip_force_n,
        "object_present": b.object_present, "holding": b.holding, "slip": b.slip,
        "time_s": b.time_s,
    })
}

fn event_json(seq: usize, e: &Event) -> J {
    match e {
        Event::OperationStarted { index, op } => {
            json!({ "seq": seq, "kind": "operation_started", "index": index, "operation": op_json(op) })
        }
        Event::RuleFired(x) => json!({
            "seq": seq, "kind": "rule_fired", "rule": x.rule,
            "rule_kind": format!("{:?}", x.kind).to_lowercase(),
            "bindings": x.bindings,
            "matched": x.matched.iter().map(|(c, f)| json!({ "condition": c, "fact": f })).collect::<Vec<_>>(),
            "effects": x.effects,
        }),
        Event::ActionSelected { action, rule } => {
            json!({ "seq": seq, "kind": "action_selected", "action": action_json(action), "rule": rule })
        }
        Event::ActionExecuted { batch } => {
            json!({ "seq": seq, "kind": "action_executed", "action": batch.action, "state": batch.state.name() })
        }
        Event::StateChanged {
            subject,
            attribute,
            value,
        } => json!({
            "seq": seq, "kind": "state_changed", "subject": subject,
            "attribute": attribute, "value": value,
        }),
        Event::GoalReached { index } => {
            json!({ "seq": seq, "kind": "goal_reached", "index": index })
        }
        Event::Status(s) => json!({ "seq": seq, "kind": "status", "state": s.name() }),
    }
}

// ----- wire input ------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CreateRequest {
    /// The plan of a new session.
    #[serde(default)]
    operations: Option<Vec<crate::plans::OperationDto>>,
    /// Or the name of an interrupted session to resume.
    #[serde(default)]
    resume: Option<String>,
    operator: String,
}

/// `?operator=` of `POST /api/teach` with a text plan.
#[derive(Deserialize)]
pub struct OperatorQuery {
    /// Who takes control.
    pub operator: Option<String>,
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum ParamWire {
    Position {
        kind: String,
        of: RoleWire,
        #[serde(default)]
        offset_m: [f64; 3],
    },
    Number(f64),
    Attribute {
        of: RoleWire,
        attribute: String,
        #[serde(default = "one")]
        factor: f64,
    },
}

fn one() -> f64 {
    1.0
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum RoleWire {
    Gripped,
    Target,
}

impl From<RoleWire> for Involved {
    fn from(r: RoleWire) -> Involved {
        match r {
            RoleWire::Gripped => Involved::Gripped,
            RoleWire::Target => Involved::Target,
        }
    }
}

impl From<ParamWire> for ParamValue {
    fn from(p: ParamWire) -> ParamValue {
        match p {
            ParamWire::Position { kind, of, offset_m } => ParamValue::Position {
                kind,
                of: of.into(),
                offset_m,
            },
            ParamWire::Number(x) => ParamValue::Number(x),
            ParamWire::Attribute {
                of,
                attribute,
                factor,
            } => ParamValue::Attribute {
                of: of.into(),
                attribute,
                factor,
            },
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NamedParam {
    name: String,
    value: ParamWire,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrectionWire {
    subject: String,
    attribute: String,
    value: String,
}

/// The body of every command: the operator and the command's own fields.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CommandBody {
    operator: String,
    #[serde(default)]
    action: Option<String>,
    #[serde(default)]
    params: Vec<NamedParam>,
    #[serde(default)]
    corrections: Vec<CorrectionWire>,
    #[serde(default)]
    gripped_class: Option<String>,
    #[serde(default)]
    target_class: Option<String>,
    #[serde(default)]
    replace_learned: bool,
    #[serde(default = "yes")]
    merge: bool,
}

fn yes() -> bool {
    true
}

/// A corrected value as the operator types it: a number, a position `kind(object)`, or a
/// symbol.
fn state_value(text: &str) -> StateValue {
    let t = text.trim();
    if let Ok(i) = t.parse::<i64>() {
        return StateValue::Int(i);
    }
    if let Ok(x) = t.parse::<f64>() {
        return StateValue::Float(x);
    }
    if let Some((kind, rest)) = t.split_once('(')
        && let Some(object) = rest.strip_suffix(')')
        && !kind.is_empty()
        && !object.contains(['(', ',', ')'])
    {
        return StateValue::pos(kind.trim(), object.trim());
    }
    StateValue::sym(t)
}

fn parse_json<T: serde::de::DeserializeOwned>(body: &Bytes) -> Result<T, AppError> {
    let text = std::str::from_utf8(body)
        .map_err(|_| AppError::BadRequest("the body is not valid UTF-8".into()))?;
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de)
        .map_err(|e| AppError::BadRequest(format!("at `{}`: {}", e.path(), e.inner())))
}

fn check_operator(name: &str) -> Result<(), AppError> {
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(AppError::BadRequest(format!(
            "operator `{name}`: 1–64 letters, digits, `_` or `-`"
        )));
    }
    Ok(())
}

// ----- handlers ---------------------------------------------------------------------------

/// `POST /api/teach`.
pub async fn create(
    State(state): State<AppState>,
    q: Result<Query<OperatorQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<(StatusCode, Json<J>), AppError> {
    let content_type = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let (ops, operator) = if content_type.starts_with("text/plain") {
        let text = std::str::from_utf8(&body)
            .map_err(|_| AppError::BadRequest("the body is not valid UTF-8".into()))?;
        let ops = parse_plan_text(text).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        let Query(q) = q.map_err(|e| AppError::BadRequest(e.body_text()))?;
        let operator = q
            .operator
            .ok_or_else(|| AppError::BadRequest("`?operator=` is required".into()))?;
        (ops, operator)
    } else if content_type.starts_with("application/json") {
        let req: CreateRequest = parse_json(&body)?;
        let operations = match (req.operations, req.resume) {
            (Some(ops), None) => ops,
            (None, Some(name)) => {
                check_operator(&req.operator)?;
                let teach = state.teach();
                let operator = req.operator;
                let doc = tokio::task::spawn_blocking(move || teach.resume(&name, &operator))
                    .await
                    .map_err(|e| AppError::Internal(anyhow::anyhow!("resume: {e}")))??;
                return Ok((StatusCode::CREATED, Json(doc)));
            }
            _ => {
                return Err(AppError::BadRequest(
                    "give either `operations` (a new session) or `resume` (an interrupted one)"
                        .into(),
                ));
            }
        };
        let ops = crate::plans::numbered(operations);
        (ops, req.operator)
    } else {
        return Err(AppError::BadRequest(format!(
            "unsupported content type `{content_type}`: send application/json or text/plain"
        )));
    };
    check_operator(&operator)?;
    if ops.is_empty() {
        return Err(AppError::BadRequest("the plan has no operations".into()));
    }
    let teach = state.teach();
    let doc = tokio::task::spawn_blocking(move || teach.start(ops, &operator))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("session setup: {e}")))??;
    Ok((StatusCode::CREATED, Json(doc)))
}

/// A session number from the path: a JSON 400, not the extractor's plain-text one.
fn session_id(text: &str) -> Result<u64, AppError> {
    text.parse()
        .map_err(|_| AppError::BadRequest(format!("`{text}` is not a session number")))
}

/// `GET /api/teach/{id}`.
pub async fn get(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<J>, AppError> {
    let h = state.teach().get(session_id(&id)?)?;
    let doc = h
        .snapshot
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    Ok(Json(doc))
}

/// `POST /api/teach/{id}/{command}`.
pub async fn command(
    State(state): State<AppState>,
    Path((id, command)): Path<(String, String)>,
    body: Bytes,
) -> Result<Response, AppError> {
    let id = session_id(&id)?;
    let h = state.teach().get(id)?;
    let b: CommandBody = parse_json(&body)?;
    check_operator(&b.operator)?;
    let cmd = match command.as_str() {
        "control" => Cmd::Control,
        "release" => Cmd::Release,
        "run" => Cmd::Run,
        "step" => Cmd::Step,
        "pause" => Cmd::Pause,
        "abort" => Cmd::Abort,
        "undo" => Cmd::Undo,
        "reject" => Cmd::Reject,
        "choose" => Cmd::Choose(Chosen {
            action: b
                .action
                .ok_or_else(|| AppError::BadRequest("`choose` needs `action`".into()))?,
            params: b
                .params
                .into_iter()
                .map(|p| (p.name, p.value.into()))
                .collect(),
        }),
        "confirm" => Cmd::Confirm(
            b.corrections
                .iter()
                .map(|c| StateFact::new(&c.subject, &c.attribute, state_value(&c.value)))
                .collect(),
        ),
        "preview" => Cmd::Preview(b.gripped_class, b.target_class),
        "accept" => Cmd::Accept(Acceptance {
            gripped_class: b.gripped_class,
            target_class: b.target_class,
            on_conflict: if b.replace_learned {
                ConflictPolicy::ReplaceLearned
            } else {
                ConflictPolicy::Refuse
            },
            merge: b.merge,
            at: crate::session::new_session_id(),
        }),
        other => {
            return Err(AppError::NotFound(format!(
                "no instruction command `{other}` (control, release, run, step, pause, abort, \
                 choose, confirm, undo, preview, accept, reject)"
            )));
        }
    };
    let (tx, rx) = oneshot::channel();
    h.commands
        .send(Job {
            operator: b.operator,
            command: cmd,
            reply: tx,
        })
        .map_err(|_| AppError::BadRequest(format!("instruction session {id} has ended")))?;
    let reply = rx
        .await
        .map_err(|_| AppError::Internal(anyhow::anyhow!("instruction session {id} stopped")))?;
    Ok(match reply {
        Ok(doc) => (StatusCode::OK, Json(doc)).into_response(),
        Err((status, body)) => (status, Json(body)).into_response(),
    })
}

/// `GET /api/teach/{id}/events`: a WebSocket of snapshots, the current one first.
pub async fn events(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, AppError> {
    let ws = ws.map_err(|e| {
        AppError::BadRequest(format!(
            "the event stream is a WebSocket: {}",
            e.body_text()
        ))
    })?;
    let h = state.teach().get(session_id(&id)?)?;
    Ok(ws
        .max_message_size(crate::ws::MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| stream(socket, h)))
}

async fn stream(mut socket: WebSocket, h: Arc<Handle>) {
    let mut rx = h.events.subscribe();
    let now = h
        .snapshot
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .to_string();
    if socket.send(Message::Text(now.into())).await.is_err() {
        return;
    }
    loop {
        let Some(next) = crate::ws::next_event(&mut socket, &mut rx).await else {
            return;
        };
        match next {
            Ok(text) => {
                if socket.send(Message::Text(text.into())).await.is_err() {
                    return;
                }
            }
            // Snapshots are whole documents: a lagging client only needs the newest.
            Err(broadcast::error::RecvError::Lagged(_)) => {
                let now = h
                    .snapshot
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .to_string();
                if socket.send(Message::Text(now.into())).await.is_err() {
                    return;
                }
            }
            Err(broadcast::error::RecvError::Closed) => return,
        }
    }
}
