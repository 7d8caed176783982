//! A running session as readers and the routes see it: its handle (commands in, snapshots,
//! events and records out), the state its worker shares with them, and its stream.

use super::*;

pub(super) struct Job {
    pub(super) operator: Option<String>,
    pub(super) command: Command,
    /// Announce the command's start on the event stream (`command_started`, with this request
    /// tag), so that its sender knows at once that it runs. `None` also when the sender has
    /// announced it already ([`gate`]).
    pub(super) announce: Option<Announce>,
    pub(super) reply: oneshot::Sender<Result<Reply, AppError>>,
}

/// Who asked for an announced command, as the `command_started` event names them.
#[derive(Clone, Debug)]
pub struct Announce {
    /// The sender's tag for the command (echoed in the event and the reply).
    pub request: Option<String>,
}

/// One message of a session's stream.
#[derive(Clone, Debug)]
pub enum StreamItem {
    /// A numbered event (JSON text).
    Event {
        /// Its number.
        seq: usize,
        /// The JSON.
        text: Arc<RawValue>,
    },
    /// A snapshot of the session document (JSON text).
    Snapshot(Arc<str>),
}

/// What a session's worker shares with the readers.
pub(super) struct Shared {
    pub(super) snapshot: Mutex<Arc<SessionDto>>,
    /// Every event so far, as JSON text (the stream's past).
    pub(super) events: Mutex<Vec<Arc<RawValue>>>,
    /// The instruction log's records so far, as JSON (what was acknowledged).
    pub(super) records: Mutex<Vec<Arc<RawValue>>>,
    pub(super) stream: broadcast::Sender<StreamItem>,
    pub(super) stats: Mutex<BTreeMap<String, RuleStats>>,
    /// Whether a command sent now starts now.
    pub(super) gate: Mutex<gate::Gate>,
}

impl Shared {
    /// Numbers an event and publishes it: kept in the stream's past and sent to the
    /// subscribers under one lock, so that numbers and the stream's order agree whoever emits
    /// (the worker between actions, the cell's progress tap during one).
    pub(super) fn emit(&self, body: EventBody) {
        let mut events = self.events.lock().unwrap_or_else(PoisonError::into_inner);
        let seq = events.len();
        let text = crate::wire::raw_json(&EventDto { seq, body });
        events.push(text.clone());
        // No receiver is fine: the events list keeps everything.
        let _ = self.stream.send(StreamItem::Event { seq, text });
    }

    pub(super) fn gate(&self) -> std::sync::MutexGuard<'_, gate::Gate> {
        self.gate.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A session of the server, as readers and the routes see it.
pub struct Handle {
    /// Its number in this server.
    pub id: u64,
    /// Its name (its log's stem).
    pub name: String,
    pub(super) commands: mpsc::SyncSender<Job>,
    pub(super) shared: Arc<Shared>,
    /// The progress of the action under way.
    pub(super) progress: ProgressTap,
}

impl Handle {
    /// The session document now.
    pub fn snapshot(&self) -> Arc<SessionDto> {
        self.shared
            .snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Every event so far, as JSON text.
    pub fn events(&self) -> Vec<Arc<RawValue>> {
        self.shared
            .events
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// The instruction log's records so far, as JSON.
    pub fn records(&self) -> Vec<Arc<RawValue>> {
        self.shared
            .records
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// The whole document as JSON text: the snapshot with every event and every record of the
    /// log so far (`GET /api/sessions/{id}` and command replies). The events and records are
    /// kept as JSON text and written as they are: a long session's document costs its length,
    /// not more.
    pub fn full_document(&self) -> String {
        self.document(true)
    }

    /// The snapshot as JSON text (the event stream's first and catching-up snapshots).
    pub fn snapshot_text(&self) -> String {
        self.document(false)
    }

    /// The document, with the progress of the action under way if one is (the worker's
    /// snapshots are made between actions), and with the events and records if `with_log`.
    pub(super) fn document(&self, with_log: bool) -> String {
        let snapshot = self.snapshot();
        let progress = self.progress.latest();
        if progress.is_none() && !with_log {
            return crate::wire::document_text(&snapshot);
        }
        let (events, records) = if with_log {
            (Some(self.events()), Some(self.records()))
        } else {
            (None, None)
        };
        crate::wire::document_text(&SessionDto {
            progress,
            events,
            records,
            ..(*snapshot).clone()
        })
    }

    /// Subscribes to the stream, and the events before the subscription (nothing is lost or
    /// sent twice: events in both carry the same `seq`, and the caller skips those it sent).
    pub fn subscribe(
        &self,
    ) -> (
        broadcast::Receiver<StreamItem>,
        Vec<Arc<RawValue>>,
        Arc<str>,
    ) {
        let rx = self.shared.stream.subscribe();
        let past = self.events();
        let snapshot = self.snapshot_text().into();
        (rx, past, snapshot)
    }

    /// Sends a command and waits for its answer. A full queue is a 429; a session whose worker
    /// has ended answers that it has.
    pub async fn command(
        &self,
        operator: Option<String>,
        command: Command,
    ) -> Result<Reply, AppError> {
        self.command_announced(operator, command, None).await
    }

    /// [`Handle::command`], and with `announce` a numbered `command_started` event goes on the
    /// stream when the command starts (for a step: when its action starts), long before the
    /// answer of a motion.
    pub async fn command_announced(
        &self,
        operator: Option<String>,
        command: Command,
        announce: Option<Announce>,
    ) -> Result<Reply, AppError> {
        self.send(operator, command, announce)?
            .await
            .map_err(|_| AppError::internal(format!("session {} stopped", self.id)))?
    }

    /// Queues a command; its answer comes on the receiver. With `announce`, a command that
    /// starts now — the worker waits with nothing queued and the command passes the session's
    /// checks ([`gate`]) — has its `command_started` event on the stream when this returns;
    /// any other has it from the worker when it starts. A full queue is a 429; a session whose
    /// worker has ended answers that it has.
    pub fn send(
        &self,
        operator: Option<String>,
        command: Command,
        announce: Option<Announce>,
    ) -> Result<oneshot::Receiver<Result<Reply, AppError>>, AppError> {
        let (tx, rx) = oneshot::channel();
        // Held until the event is out: the worker takes the command under this lock, so
        // nothing it does comes before the announcement.
        let mut gate = self.shared.gate();
        let starts = gate.queue(&command, operator.as_deref(), announce.is_some());
        let started = starts.as_ref().map(|by| EventBody::CommandStarted {
            command: command.name(),
            request: announce.as_ref().and_then(|a| a.request.clone()),
            by: by.clone(),
        });
        let job = Job {
            operator,
            command,
            announce: if started.is_some() { None } else { announce },
            reply: tx,
        };
        // A gate that was open had nothing queued and a live worker: a command it announced
        // is always queued (the gate stays closed otherwise; the worker opens it).
        if let Err(e) = self.commands.try_send(job) {
            return Err(match e {
                mpsc::TrySendError::Full(_) => AppError::TooManyRequests(format!(
                    "session {} has {MAX_QUEUED_COMMANDS} commands queued; try again",
                    self.id
                )),
                mpsc::TrySendError::Disconnected(_) => {
                    AppError::Conflict(format!("session {} has ended", self.id))
                }
            });
        }
        if let Some(body) = started {
            self.shared.emit(body);
        }
        Ok(rx)
    }

    /// Adds this session's firings and successes per rule to `totals`.
    pub(super) fn add_rule_stats(&self, totals: &mut BTreeMap<String, RuleStats>) {
        let stats = self
            .shared
            .stats
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        for (rule, s) in stats.iter() {
            let t = totals.entry(rule.clone()).or_default();
            t.fired += s.fired;
            t.succeeded += s.succeeded;
        }
    }

    pub(super) fn is_final(&self) -> bool {
        matches!(self.snapshot().state, "completed" | "failed" | "aborted")
    }
}
