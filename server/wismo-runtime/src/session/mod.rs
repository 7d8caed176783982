//! The one session runtime: every session — an operation plan submitted over REST, the page's
//! Run panel, a teaching session — is the paper's planning–acting–perception cycle with
//! instruction mode inline ([`wismo_planning::InstructionSession`]). It runs autonomously on
//! its rule set; when no rule knows the next action it asks, any operator takes control and
//! answers, and the same session goes on.
//!
//! Each session runs on an OS thread of its own ([`worker`]) that owns the session, its
//! simulated cell (attached to the server's shared table, paced, tapped for the viewer) and its
//! instruction log. Commands reach it through a bounded queue and are answered once done and
//! durable (records appended and fsynced; accepted rules written to the library). Between two
//! actions the worker answers queued commands, so Pause and Abort take effect at once, and it
//! installs the library's newest version, so rules accepted anywhere are used at the next
//! action.
//!
//! Everything a session publishes goes through one stream per session: numbered events (no
//! gaps, never repeated, the past ones first for a late subscriber) and snapshots of the session
//! document.
//!
//! *Architecture invariant:* knows nothing of HTTP; the routes parse requests into
//! [`Command`]s and turn replies into responses.

mod command;
mod gate;
mod handle;
mod live;
mod progress;
mod viz;
mod worker;

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, PoisonError, mpsc};

pub use command::{ArmPose, Command, FiringFilter, Reply, StartRequest};
pub use handle::{Announce, Handle, StreamItem};
use handle::{Job, Shared};
pub use live::SessionCell;
pub use progress::{ProgressSink, ProgressTap};
use serde_json::value::RawValue;
use tokio::sync::{broadcast, oneshot};
pub use viz::RecordedCell;
use wismo_cell::{CellConfig, CellScenes, SharedTable, SimulatedCell};
use wismo_planning::{
    Acceptance, Caps, Chosen, InstructionSession, Record, RecorderKind, RuleStats, StateFact,
    check_plan,
};
use wismo_robot::{Joints, Operation, World};
use wismo_viz::VizHandle;

use crate::error::AppError;
use crate::library::{RuleLibrary, RuleSet};
use crate::store::Store;
use crate::wire::{
    EventBody, EventDto, InterruptedDto, ProposalDto, SessionDto, SessionListDto, SessionSummaryDto,
};

pub use viz::{
    begin_recording, begin_recording_with, checkpoint, log_agenda, log_event, log_lines, log_state,
};

/// Sessions kept at most (finished ones are dropped first).
pub const MAX_SESSIONS: usize = 32;
/// Commands queued per session at most.
pub const MAX_QUEUED_COMMANDS: usize = 16;

#[derive(Default)]
struct Inner {
    next_id: u64,
    sessions: BTreeMap<u64, Arc<Handle>>,
    /// Rule counts of sessions dropped from the registry.
    retired: BTreeMap<String, RuleStats>,
}

/// A world sessions run in: its model, the shared table of its cell (the boxes users put in)
/// and the planner's scenes of the world as modelled, built once (every session's cell starts
/// from a clone).
pub struct WorldCell {
    world: Arc<World>,
    table: SharedTable,
    scenes: Mutex<Option<CellScenes>>,
    /// The model this one replaced after an edit, and its scenes if they were built: the new
    /// scenes come from them, re-mapping only the objects that changed.
    previous: Mutex<Option<(Arc<World>, CellScenes)>>,
    /// Changes of the stored world this model was loaded at (another load after an edit is
    /// another cell).
    changes: u64,
}

impl WorldCell {
    fn new(world: Arc<World>, table: SharedTable, changes: u64) -> WorldCell {
        WorldCell {
            world,
            table,
            scenes: Mutex::new(None),
            previous: Mutex::new(None),
            changes,
        }
    }
}

/// A world other than the server's that a session is to run in: its model, loaded from the
/// worlds store at `changes`.
pub struct OtherWorld {
    /// The model.
    pub world: World,
    /// The store's change count it was loaded at.
    pub changes: u64,
}

/// Worlds other than the server's kept for sessions at most (the oldest loaded goes first).
const MAX_OTHER_WORLDS: usize = 8;

/// The sessions of one server.
pub struct Sessions {
    /// The server's own world (`--world`): the live view, `/api/robot/state` and the shared
    /// table follow its sessions.
    home: Arc<WorldCell>,
    /// Other worlds sessions run in, by name.
    others: Mutex<Vec<(String, Arc<WorldCell>)>>,
    viz: VizHandle,
    arm: Arc<Mutex<ArmPose>>,
    library: Arc<RuleLibrary>,
    store: Arc<Store>,
    server_session: String,
    pace: Mutex<Option<f64>>,
    /// The robot controller the server's world's sessions drive (`--controller`), if not
    /// the simulator.
    controller: Mutex<Option<String>>,
    inner: Mutex<Inner>,
}

impl Sessions {
    /// The sessions of a server running `world`.
    pub fn new(
        world: Arc<World>,
        viz: VizHandle,
        table: SharedTable,
        arm: Arc<Mutex<ArmPose>>,
        library: Arc<RuleLibrary>,
        store: Arc<Store>,
        server_session: String,
    ) -> Sessions {
        Sessions {
            home: Arc::new(WorldCell::new(world, table, 0)),
            others: Mutex::new(Vec::new()),
            viz,
            arm,
            library,
            store,
            server_session,
            pace: Mutex::new(None),
            controller: Mutex::new(None),
            inner: Mutex::new(Inner::default()),
        }
    }

    /// Paces new sessions' cells: `Some(1.0)` runs motions in real time (so people can watch
    /// and put boxes in the arm's way), `None` as fast as the CPU allows.
    pub fn set_pace(&self, pace: Option<f64>) {
        *self.pace.lock().unwrap_or_else(PoisonError::into_inner) = pace;
    }

    /// Sessions in the server's world drive the robot controller at `url` (`ws://…`, the
    /// driver protocol) instead of the simulator; `None`: the simulator.
    pub fn set_controller(&self, url: Option<String>) {
        *self
            .controller
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = url;
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // The map is only ever changed whole-entry at a time; a panic elsewhere cannot leave it
        // half-updated.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The session numbered `id`.
    pub fn get(&self, id: u64) -> Result<Arc<Handle>, AppError> {
        self.lock()
            .sessions
            .get(&id)
            .cloned()
            .ok_or_else(|| AppError::NotFound(format!("no session {id}")))
    }

    /// The library.
    pub fn library(&self) -> &Arc<RuleLibrary> {
        &self.library
    }

    /// The sessions of this server, and the interrupted ones of the recordings folder.
    pub fn list(&self) -> SessionListDto {
        let handles: Vec<Arc<Handle>> = self.lock().sessions.values().cloned().collect();
        let open: Vec<String> = handles.iter().map(|h| h.name.clone()).collect();
        let sessions = handles
            .iter()
            .map(|h| {
                let s = h.snapshot();
                SessionSummaryDto {
                    session: h.id,
                    name: h.name.clone(),
                    state: s.state,
                    controller: s.controller.clone(),
                    operation_index: s.operation_index,
                    operations: s.plan.len(),
                    current_operation: s.current_operation.clone(),
                    plan: s
                        .plan
                        .iter()
                        .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
                        .collect(),
                    rules: s.rules.clone(),
                }
            })
            .collect();
        let interrupted = self
            .store
            .interrupted()
            .iter()
            .filter_map(|p| {
                let name = p.file_stem()?.to_string_lossy().into_owned();
                if open.contains(&name) {
                    return None;
                }
                let (records, _) = std::fs::read(p)
                    .ok()
                    .and_then(|bytes| wismo_planning::decode_log(&bytes).ok())?;
                match records.first() {
                    Some(Record::Started { world, plan, .. }) => Some(InterruptedDto {
                        name,
                        world: world.clone(),
                        plan: plan
                            .iter()
                            .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
                            .collect(),
                    }),
                    _ => None,
                }
            })
            .collect();
        SessionListDto {
            sessions,
            interrupted,
        }
    }

    /// The state of the session writing log `name`, if this server runs it.
    pub fn state_of(&self, name: &str) -> Option<&'static str> {
        let handles: Vec<Arc<Handle>> = self.lock().sessions.values().cloned().collect();
        handles
            .iter()
            .find(|h| h.name == name)
            .map(|h| h.snapshot().state)
    }

    /// Firings and successes per rule, summed over every session of this server.
    pub fn rule_totals(&self) -> BTreeMap<String, RuleStats> {
        let inner = self.lock();
        let mut out = inner.retired.clone();
        for h in inner.sessions.values() {
            h.add_rule_stats(&mut out);
        }
        out
    }

    /// A clone of `wc`'s cells' scenes, built on first use.
    fn cell_scenes(wc: &WorldCell, cfg: &CellConfig) -> Result<CellScenes, AppError> {
        let mut scenes = wc.scenes.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(s) = &*scenes {
            return Ok(s.clone());
        }
        let previous = wc
            .previous
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        let built = match previous {
            Some((before, old)) => old.updated(&before, &wc.world).map(|(s, remapped)| {
                tracing::info!(
                    "world `{}` changed: {remapped} objects re-mapped",
                    wc.world.name()
                );
                s
            }),
            None => CellScenes::for_world(&wc.world, &cfg.cspace),
        }
        .map_err(|e| AppError::internal(format!("simulated cell: {e}")))?;
        *scenes = Some(built.clone());
        Ok(built)
    }

    /// Builds the server's world's cells' scenes now (at server start), so that the first
    /// session finds them.
    pub fn warm(&self) -> Result<(), AppError> {
        Self::cell_scenes(&self.home, &CellConfig::default()).map(drop)
    }

    /// The model and the table of boxes of a world sessions run in (`other`, or the
    /// server's): what `?world=` routes read and change.
    pub fn world_table(&self, other: Option<OtherWorld>) -> (Arc<World>, SharedTable) {
        let wc = self.world_cell(other);
        (wc.world.clone(), wc.table.clone())
    }

    /// The cell of the world a session asks for: the server's, or another loaded from the
    /// worlds store (kept while its stored document is unchanged; sessions on it share its
    /// table).
    fn world_cell(&self, other: Option<OtherWorld>) -> Arc<WorldCell> {
        let Some(other) = other else {
            return self.home.clone();
        };
        let name = other.world.name().to_owned();
        let mut others = self.others.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((_, wc)) = others
            .iter()
            .find(|(n, wc)| *n == name && wc.changes == other.changes)
        {
            return wc.clone();
        }
        // An edited world: the boxes users put into its cell stay, and its scenes are derived
        // from the old ones.
        let replaced = others
            .iter()
            .position(|(n, _)| *n == name)
            .map(|i| others.remove(i).1);
        if others.len() >= MAX_OTHER_WORLDS {
            others.remove(0);
        }
        let world = Arc::new(other.world);
        let table = replaced.as_ref().map_or_else(
            || SharedTable::new(world.objects().iter().map(|o| o.name.clone())),
            |old| old.table.clone(),
        );
        let wc = Arc::new(WorldCell::new(world, table, other.changes));
        if let Some(old) = replaced {
            let scenes = old
                .scenes
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .clone();
            *wc.previous.lock().unwrap_or_else(PoisonError::into_inner) =
                scenes.map(|s| (old.world.clone(), s));
        }
        others.push((name, wc.clone()));
        wc
    }

    /// A cell of its own for the cell editor of a world (`other`, or the server's): the arm
    /// at `arm`'s joints with the jaws open if it says so (home and closed when `None`; home
    /// when the arm would touch something there in the world as it is now: then the reason
    /// comes back too), attached to the world's shared
    /// table, recording live into a recording named `label` (no file). The planner's scenes
    /// are the world's, shared with its sessions.
    pub fn editing_cell(
        &self,
        other: Option<OtherWorld>,
        label: &str,
        arm: Option<(Joints, bool)>,
    ) -> Result<(RecordedCell, Arc<World>, Option<String>), AppError> {
        let wc = self.world_cell(other);
        let cfg = CellConfig {
            radar: false,
            ..CellConfig::default()
        };
        let scenes = Self::cell_scenes(&wc, &cfg)?;
        let mut cell = SimulatedCell::with_scenes(&wc.world, cfg, scenes)
            .map_err(|e| AppError::internal(format!("simulated cell: {e}")))?;
        cell.attach_table(wc.table.clone());
        let (joints, open) = match arm {
            Some((q, open)) => (Some(q), open),
            None => (None, false),
        };
        if open {
            wismo_cell::ActionLevel::execute(&mut cell, &wismo_cell::Action::OpenGripper);
        }
        let moved_home = match joints {
            Some(q) => cell.place_arm(q).err().map(|e| e.to_string()),
            None => None,
        };
        let home = std::ptr::eq(&*wc, &*self.home);
        let viz = if home {
            viz::begin_recording(&self.viz, label, None)
        } else {
            viz::begin_recording_in(&self.viz, label, None, &wc.world)
        };
        // The arm where it stands, before any jog: the viewer draws it at once.
        viz.send(wismo_viz::VizCommand::LogArmState {
            sim_time_secs: 0.0,
            joints: cell.joints(),
            gripper_width_m: cell.gripper_width_m(),
        });
        let world = wc.world.clone();
        Ok((
            RecordedCell::new(cell, &world, viz, None),
            world,
            moved_home,
        ))
    }

    /// A fresh cell in `wc` for session `name`, attached to the world's shared table and
    /// recording into the session's own recording (`<name>.rrd` when the server records).
    fn cell(&self, wc: &WorldCell, name: &str) -> Result<RecordedCell, AppError> {
        let cfg = CellConfig {
            pace: *self.pace.lock().unwrap_or_else(PoisonError::into_inner),
            ..CellConfig::default()
        };
        let scenes = Self::cell_scenes(wc, &cfg)?;
        let home = std::ptr::eq(wc, &*self.home);
        let controller = self
            .controller
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        let cell = match controller.filter(|_| home) {
            // The server's world runs on the robot controller it was given.
            Some(url) => SessionCell::driven(&url, &wc.world, cfg, scenes)
                .map_err(|e| AppError::internal(format!("robot controller: {e}")))?,
            None => {
                let mut cell = SimulatedCell::with_scenes(&wc.world, cfg, scenes)
                    .map_err(|e| AppError::internal(format!("simulated cell: {e}")))?;
                cell.attach_table(wc.table.clone());
                SessionCell::from(cell)
            }
        };
        let path = self
            .store
            .session_recording(name)
            .map_err(AppError::Internal)?;
        let viz = if home {
            viz::begin_recording(&self.viz, name, path)
        } else {
            viz::begin_recording_in(&self.viz, name, path, &wc.world)
        };
        // The viewer and `GET /api/robot/state` follow the server's world's arm at every
        // control step, not only after each action.
        let arm = self.arm.clone();
        let follow = home.then(|| -> viz::SampleTap {
            Box::new(move |s| {
                *arm.lock().unwrap_or_else(PoisonError::into_inner) = ArmPose {
                    joints: s.joints,
                    gripper_width_m: s.gripper_width_m,
                };
            })
        });
        Ok(RecordedCell::new(cell, &wc.world, viz, follow))
    }

    /// Makes room for one more session: the oldest finished one goes.
    fn make_room(&self, inner: &mut Inner) -> Result<(), AppError> {
        if inner.sessions.len() < MAX_SESSIONS {
            return Ok(());
        }
        let finished = inner
            .sessions
            .iter()
            .find(|(_, h)| h.is_final())
            .map(|(id, _)| *id);
        match finished {
            Some(id) => {
                if let Some(h) = inner.sessions.remove(&id) {
                    h.add_rule_stats(&mut inner.retired);
                }
                Ok(())
            }
            None => Err(AppError::TooManyRequests(format!(
                "too many live sessions ({MAX_SESSIONS}); abort one first"
            ))),
        }
    }

    /// Checks and starts a session; every rejected plan line is reported.
    pub fn start(&self, req: StartRequest) -> Result<Arc<Handle>, AppError> {
        if req.operations.is_empty() {
            return Err(AppError::BadRequest("the plan has no operations".into()));
        }
        let wc = self.world_cell(req.world);
        let operators = self.library.current().operators.clone();
        check_plan(&wc.world, &operators, &req.operations).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| format!("plan line {}: {}", e.line, e.reason))
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        let rules = self.library.rule_set(req.rules.as_deref())?;
        let version = self.library.current();
        let plan: Vec<Operation> = req.operations.into_iter().map(|(_, o)| o).collect();

        let mut inner = self.lock();
        self.make_room(&mut inner)?;
        let id = inner.next_id + 1;
        let name = format!("{}-s{id}", self.server_session);
        let mut session = InstructionSession::new(
            wc.world.clone(),
            rules.base(&version),
            rules.learned(&version),
            &version.operators,
            self.cell(&wc, &name)?,
            plan,
            req.caps,
            req.recorder,
            &name,
        )
        .map_err(|e| AppError::BadRequest(e.to_string()))?;
        session.note_rule_set(&rules.names);
        if let Some(op) = &req.operator {
            session
                .take_control(op)
                .map_err(|e| AppError::BadRequest(e.to_string()))?;
        }
        let mut log = self.store.create_log(&name)?;
        log.append(&session.take_unsynced())?;
        self.spawn(
            &mut inner,
            id,
            name,
            session,
            log,
            rules,
            version.version,
            0,
            req.run,
        )
    }

    /// Resumes the interrupted session `name` (a log in the recordings folder without a
    /// `finished` record) for `operator`: the log is replayed on a fresh cell with the library
    /// as it is now, and the session goes on appending to the same log. Whoever had control
    /// when it was interrupted loses it to `operator`.
    pub fn resume(
        &self,
        name: &str,
        operator: Option<&str>,
        other_world: &dyn Fn(&str) -> Option<OtherWorld>,
    ) -> Result<Arc<Handle>, AppError> {
        if name.is_empty()
            || name.starts_with('.')
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(AppError::BadField {
                field: "resume".into(),
                message: format!("`{name}` is not a session name (letters, digits, `_` and `-`)"),
            });
        }
        if !self.store.log_path(name).is_file() {
            return Err(AppError::NotFound(format!("no instruction log {name}.log")));
        }
        let mut inner = self.lock();
        if inner.sessions.values().any(|h| h.name == name) {
            return Err(AppError::Conflict(format!(
                "session {name} is open: take control of it instead"
            )));
        }
        self.make_room(&mut inner)?;
        let (mut log, records) = self
            .store
            .reopen_log(name)
            .map_err(|e| AppError::Unprocessable(format!("{e:#}")))?;
        if records.iter().any(|r| matches!(r, Record::Finished { .. })) {
            return Err(AppError::Conflict(format!(
                "session {name} has finished: there is nothing to resume"
            )));
        }
        let wc = match records.first() {
            Some(Record::Started { world, .. }) if world == self.home.world.name() => {
                self.home.clone()
            }
            Some(Record::Started { world, .. }) => match other_world(world) {
                Some(o) if o.world.name() == world => self.world_cell(Some(o)),
                _ => {
                    return Err(AppError::Unprocessable(format!(
                        "session {name} ran in world `{world}`, which this server does not \
                         know (its worlds are the shipped ones and those in its worlds folder)"
                    )));
                }
            },
            _ => {
                return Err(AppError::Unprocessable(format!(
                    "{name}.log does not start with a `started` record"
                )));
            }
        };
        let names = wismo_planning::rule_set_of(&records).unwrap_or_else(|| {
            crate::library::TEACHING_RULES
                .iter()
                .map(|s| (*s).to_owned())
                .collect()
        });
        let rules = self.library.rule_set(Some(&names))?;
        let version = self.library.current();
        let learned = rules.learned(&version);
        // A crash after an accept's record was fsynced but before its rule files were renamed
        // leaves the log saying what the folder lacks: the replay installs them, and they are
        // saved below.
        let unsaved = records.iter().any(|r| match r {
            Record::Accepted { rules, .. } => {
                rules.iter().any(|n| version.learned.get(n).is_none())
            }
            _ => false,
        });
        let mut session = InstructionSession::resume(
            wc.world.clone(),
            rules.base(&version),
            learned,
            &version.operators,
            self.cell(&wc, name)?,
            Caps::default(),
            &records,
        )
        .map_err(|e| AppError::Unprocessable(format!("{name}.log cannot be resumed: {e}")))?;
        if unsaved {
            let mine = session.library().clone();
            self.library.change(|current| {
                let mut merged = current.clone();
                merged.adopt_missing(&mine);
                Ok((
                    merged,
                    crate::library::Change {
                        kind: "accepted".into(),
                        by: operator.unwrap_or("resume").to_owned(),
                        rules: mine.rules().iter().map(|r| r.name().to_owned()).collect(),
                        detail: Some(format!("recovered from {name}.log")),
                    },
                    (),
                ))
            })?;
        }
        if let Some(holder) = session.controller().map(str::to_owned)
            && operator.is_some_and(|o| o != holder)
        {
            session
                .release_control(&holder)
                .map_err(|e| AppError::internal(e.to_string()))?;
        }
        if let Some(op) = operator
            && session.controller().is_none()
        {
            session
                .take_control(op)
                .map_err(|e| AppError::internal(e.to_string()))?;
        }
        log.append(&session.take_unsynced())?;
        // Questions asked so far: every choice answered one, and one may be open.
        let questions = session.answers().choices
            + usize::from(matches!(
                session.state(),
                wismo_planning::TeachState::Cycle(wismo_planning::Status::NeedsInstruction(_))
            ));
        let id = inner.next_id + 1;
        let version = self.library.current().version;
        self.spawn(
            &mut inner,
            id,
            name.to_owned(),
            session,
            log,
            rules,
            version,
            questions,
            false,
        )
    }

    /// Starts the worker thread of a session and registers it.
    #[allow(clippy::too_many_arguments)]
    fn spawn(
        &self,
        inner: &mut Inner,
        id: u64,
        name: String,
        session: InstructionSession<RecordedCell>,
        log: crate::persist::InstructionLog,
        rules: RuleSet,
        library_version: u64,
        questions: usize,
        run: bool,
    ) -> Result<Arc<Handle>, AppError> {
        inner.next_id = id;
        let (commands, rx) = mpsc::sync_channel(MAX_QUEUED_COMMANDS);
        let (stream, _) = broadcast::channel(4096);
        let shared = Arc::new(Shared {
            snapshot: Mutex::new(Arc::new(worker::placeholder(
                id,
                &name,
                session.session().world().name(),
            ))),
            events: Mutex::new(Vec::new()),
            records: Mutex::new(
                session
                    .records()
                    .iter()
                    .map(crate::wire::record_json)
                    .collect(),
            ),
            stream,
            stats: Mutex::new(BTreeMap::new()),
            gate: Mutex::new(gate::Gate::default()),
        });
        let progress = session.session().cell().progress().clone();
        let mut w = worker::Worker::new(worker::Parts {
            id,
            name: name.clone(),
            session,
            log,
            rules,
            library: self.library.clone(),
            library_version,
            store: self.store.clone(),
            shared: shared.clone(),
            questions,
            run,
        });
        w.publish();
        // Live from here: the replay of a resumed session's log reported nothing, and its
        // events were published just now, before any action's progress.
        let sink = shared.clone();
        progress.set_sink(Box::new(move |p| {
            sink.emit(EventBody::Progress { progress: p });
        }));
        std::thread::Builder::new()
            .name(format!("session-{id}"))
            .spawn(move || w.serve(rx))
            .map_err(|e| AppError::internal(format!("cannot start the session thread: {e}")))?;
        let handle = Arc::new(Handle {
            id,
            name,
            commands,
            shared,
            progress,
        });
        inner.sessions.insert(id, handle.clone());
        Ok(handle)
    }
}
