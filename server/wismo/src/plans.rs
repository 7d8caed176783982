//! Plan sessions over REST and WebSocket: `POST /api/plans` starts a session, `GET
//! /api/sessions/{id}` reports it, `POST /api/sessions/{id}/step|run|pause|abort` drives it, and
//! `GET /api/sessions/{id}/events` (WebSocket) streams every event.
//!
//! Each session runs on its own OS thread that owns the [`Session`] and its simulated cell (the
//! cycle is synchronous, CPU-bound work); handlers talk to it through a command channel and read
//! a snapshot the thread publishes after every action. Events go out as JSON on a broadcast
//! channel and are kept in the snapshot, so a client that connects late misses nothing.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, PoisonError};

use axum::Json;
use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use tokio::sync::broadcast;
use wismo_cell::{
    Action, ActionLevel, CellConfig, RadarEvent, SensorBatch, SharedTable, SimulatedCell,
};
use wismo_knowledge::RuleBase;
use wismo_planning::{Caps, Event, Session, Status, check_plan, parse_plan_text};
use wismo_robot::{Operation, World};
use wismo_viz::{VizCommand, VizHandle};

use crate::dto::PoseDto;
use crate::error::AppError;
use crate::state::AppState;

/// Most sessions kept at once; the oldest finished one is dropped to make room.
pub const MAX_SESSIONS: usize = 32;
/// Most commands waiting for one session's thread; more are refused with 429.
pub const MAX_QUEUED_COMMANDS: usize = 16;

/// The sessions of one server.
pub struct Sessions {
    world: Arc<World>,
    rules: Arc<RuleBase>,
    viz: VizHandle,
    table: SharedTable,
    /// The arm as the server reports it (`GET /api/robot/state`): the latest cell's.
    arm: Arc<Mutex<crate::state::ArmState>>,
    /// Simulated seconds per wall-clock second of the sessions' cells (`None`: unpaced).
    pace: Mutex<Option<f64>>,
    inner: Mutex<SessionsInner>,
}

#[derive(Default)]
struct SessionsInner {
    next_id: u64,
    sessions: BTreeMap<u64, Arc<Handle>>,
}

/// One running session as the handlers see it.
struct Handle {
    commands: mpsc::SyncSender<Command>,
    pause: Arc<AtomicBool>,
    snapshot: Arc<Mutex<SnapshotDto>>,
    events: broadcast::Sender<String>,
}

enum Command {
    Step,
    Run,
    Abort,
}

/// `POST /api/plans` body (JSON form).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanRequest {
    /// The world the plan is for; must be the server's world if given.
    #[serde(default)]
    pub world: Option<String>,
    /// The operations.
    pub operations: Vec<OperationDto>,
    /// Start running at once (default) or wait for `step`/`run`.
    #[serde(default = "yes")]
    pub run: bool,
    /// Bounds on the rule engine and the cycle (defaults: 500 firings per phase, 60 actions per
    /// operation).
    #[serde(default)]
    pub caps: Option<CapsDto>,
}

/// `caps` of a plan request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsDto {
    /// Rule firings allowed in one phase of one step, 1–10 000.
    pub firings_per_phase: Option<usize>,
    /// Elementary actions allowed for one operation, 1–1 000.
    pub actions_per_operation: Option<usize>,
}

impl CapsDto {
    fn caps(&self) -> Result<Caps, AppError> {
        let d = Caps::default();
        let bounded = |name: &str, v: Option<usize>, max: usize, default: usize| match v {
            None => Ok(default),
            Some(v) if (1..=max).contains(&v) => Ok(v),
            Some(v) => Err(AppError::BadRequest(format!(
                "at `caps.{name}`: {v} is outside 1..={max}"
            ))),
        };
        Ok(Caps {
            firings_per_phase: bounded(
                "firings_per_phase",
                self.firings_per_phase,
                10_000,
                d.firings_per_phase,
            )?,
            actions_per_operation: bounded(
                "actions_per_operation",
                self.actions_per_operation,
                1_000,
                d.actions_per_operation,
            )?,
        })
    }
}

fn yes() -> bool {
    true
}

/// One operation on the wire.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OperationDto {
    /// What is to be done.
    pub operator: String,
    /// The gripped object.
    pub gripped: String,
    /// The target object.
    pub target: String,
}

/// Operations as the plan checker takes them: each with its 1-based line.
pub fn numbered(ops: Vec<OperationDto>) -> Vec<(usize, Operation)> {
    ops.into_iter()
        .enumerate()
        .map(|(i, o)| {
            let op = Operation {
                operator: o.operator,
                gripped: o.gripped,
                target: o.target,
            };
            (i + 1, op)
        })
        .collect()
}

/// The answer to `POST /api/plans`.
#[derive(Serialize)]
pub struct CreatedDto {
    /// The session id.
    pub session: u64,
    /// Its state.
    pub state: &'static str,
    /// Number of operations.
    pub operations: usize,
    /// Where to read it.
    pub url: String,
    /// Where its events stream (WebSocket).
    pub events_url: String,
}

/// What `GET /api/sessions/{id}` reports.
#[derive(Clone, Debug, Serialize)]
pub struct SnapshotDto {
    /// The session id.
    pub session: u64,
    /// `running`, `paused`, `needs_instruction`, `completed`, `failed` or `aborted`.
    pub state: &'static str,
    /// The plan.
    pub plan: Vec<OperationDto>,
    /// Index of the current operation (equal to the plan's length when done).
    pub operation_index: usize,
    /// The current operation, if any.
    pub current_operation: Option<OperationDto>,
    /// Why the session stopped, if it did.
    pub reason: Option<String>,
    /// When it needs instruction: why no action rule applied.
    pub why: Vec<String>,
    /// The symbolic state, `subject.attribute` → value.
    pub symbolic_state: BTreeMap<String, String>,
    /// Elementary actions executed.
    pub actions: usize,
    /// Simulated time, seconds.
    pub simulated_s: f64,
    /// Every event so far, oldest first.
    pub log: Vec<serde_json::Value>,
}

/// A sensor batch on the wire.
#[derive(Serialize)]
struct BatchDto<'a> {
    action: &'a str,
    state: &'static str,
    detail: Option<String>,
    force_n: [f64; 3],
    torque_nm: [f64; 3],
    joints_rad: [f64; 6],
    tool: PoseDto,
    gripper_width_m: f64,
    grip_force_n: f64,
    object_present: bool,
    holding: Option<&'a str>,
    slip: bool,
    time_s: f64,
    /// The radar's reports during the action.
    radar: Vec<serde_json::Value>,
    /// Online replans of a gross motion.
    replans: Vec<ReplanDto<'a>>,
}

/// An online replan on the wire.
#[derive(Serialize)]
struct ReplanDto<'a> {
    time_s: f64,
    tracks: &'a [String],
    blocked_by: &'a str,
    /// Why the arm stopped instead, if it did.
    stopped: Option<&'a str>,
    /// The new wrist path, world frame, metres.
    wrist_waypoints_m: &'a [[f64; 3]],
    /// The lowest joint-space speed of the executed motion from the replan until it starts
    /// its final braking into the goal, rad/s: above zero means the arm never stopped.
    min_joint_speed_after_rad_s: f64,
    /// When that lowest speed was, seconds.
    min_joint_speed_at_s: f64,
}

/// The lowest joint-space speed over the motion's steps from `from_s` until the final braking
/// (the steps after the last speed maximum), and when it was.
fn min_speed_after(motion: &[(f64, wismo_robot::Joints)], from_s: f64) -> (f64, f64) {
    let first = motion
        .partition_point(|(t, _)| *t < from_s)
        .saturating_sub(1);
    let speeds: Vec<(f64, f64)> = motion[first..]
        .windows(2)
        .filter(|w| w[1].0 > w[0].0)
        .map(|w| {
            let d: f64 = (0..6).map(|j| (w[1].1[j] - w[0].1[j]).powi(2)).sum();
            (w[1].0, d.sqrt() / (w[1].0 - w[0].0))
        })
        .collect();
    // The final braking: the monotone decrease at the end.
    let mut end = speeds.len();
    while end > 1 && speeds[end - 2].1 >= speeds[end - 1].1 {
        end -= 1;
    }
    speeds[..end]
        .iter()
        .copied()
        .fold((f64::INFINITY, from_s), |(v, t), (ts, s)| {
            if s < v { (s, ts) } else { (v, t) }
        })
}

fn batch_json(seq: usize, b: &SensorBatch) -> serde_json::Value {
    let detail = match &b.state {
        wismo_cell::ActionState::Completed => None,
        wismo_cell::ActionState::StoppedOnContact { force_n, with } => Some(format!(
            "{force_n:.1} N against {}",
            with.as_deref().unwrap_or("something")
        )),
        wismo_cell::ActionState::Blocked { reason }
        | wismo_cell::ActionState::Failed { reason } => Some(reason.clone()),
    };
    let dto = BatchDto {
        action: b.action,
        state: b.state.name(),
        detail,
        force_n: [b.force_n.x, b.force_n.y, b.force_n.z],
        torque_nm: [b.torque_nm.x, b.torque_nm.y, b.torque_nm.z],
        joints_rad: b.joints,
        tool: PoseDto::from_iso(&b.world_from_tool),
        gripper_width_m: b.gripper_width_m,
        grip_force_n: b.grip_force_n,
        object_present: b.object_present,
        holding: b.holding.as_deref(),
        slip: b.slip,
        time_s: b.time_s,
        radar: b
            .radar
            .iter()
            .map(|r| {
                let events: Vec<serde_json::Value> = r
                    .events
                    .iter()
                    .map(|e| match e {
                        RadarEvent::Appeared { track, reported } => serde_json::json!({
                            "kind": "appeared", "track": track,
                            "min_m": <[f64; 3]>::from(reported.min_m.coords),
                            "max_m": <[f64; 3]>::from(reported.max_m.coords),
                        }),
                        RadarEvent::Moved { track, reported } => serde_json::json!({
                            "kind": "moved", "track": track,
                            "min_m": <[f64; 3]>::from(reported.min_m.coords),
                            "max_m": <[f64; 3]>::from(reported.max_m.coords),
                        }),
                        RadarEvent::Vanished { track } => {
                            serde_json::json!({ "kind": "vanished", "track": track })
                        }
                    })
                    .collect();
                serde_json::json!({ "time_s": r.time_s, "events": events })
            })
            .collect(),
        replans: b
            .replans
            .iter()
            .map(|r| {
                let (min_speed, min_at) = min_speed_after(&b.motion, r.time_s);
                ReplanDto {
                    time_s: r.time_s,
                    tracks: &r.tracks,
                    blocked_by: &r.blocked_by,
                    stopped: r.stopped.as_deref(),
                    wrist_waypoints_m: &r.wrist_waypoints_m,
                    min_joint_speed_after_rad_s: min_speed,
                    min_joint_speed_at_s: min_at,
                }
            })
            .collect(),
    };
    serde_json::json!({ "seq": seq, "kind": "sensor_batch", "batch": dto })
}

fn action_text(a: &Action) -> (String, serde_json::Value) {
    match a {
        Action::GrossMotion { target } => (
            "gross_motion".into(),
            serde_json::json!({ "target": target.name }),
        ),
        Action::FineMotion { target, guard } => (
            "fine_motion".into(),
            serde_json::json!({ "target": target.name, "force_limit_n": guard.map(|g| g.max_force_n) }),
        ),
        Action::Grip { force_n } => ("grip".into(), serde_json::json!({ "force_n": force_n })),
        Action::Screw {
            turns,
            max_torque_nm,
        } => (
            "screw".into(),
            serde_json::json!({ "turns": turns, "max_torque_nm": max_torque_nm }),
        ),
        other => (other.kind().into(), serde_json::json!({})),
    }
}

/// An event as JSON, numbered.
fn event_json(seq: usize, e: &Event) -> serde_json::Value {
    match e {
        Event::OperationStarted { index, op } => serde_json::json!({
            "seq": seq, "kind": "operation_started", "index": index,
            "operation": { "operator": op.operator, "gripped": op.gripped, "target": op.target },
        }),
        Event::RuleFired(x) => serde_json::json!({
            "seq": seq, "kind": "rule_fired", "rule": x.rule, "rule_kind": format!("{:?}", x.kind).to_lowercase(),
            "bindings": x.bindings, "matched": x.matched.iter().map(|(c, f)| serde_json::json!({"condition": c, "fact": f})).collect::<Vec<_>>(),
            "effects": x.effects,
        }),
        Event::ActionSelected { action, rule } => {
            let (kind, params) = action_text(action);
            serde_json::json!({ "seq": seq, "kind": "action_selected", "action": kind, "parameters": params, "rule": rule })
        }
        Event::ActionExecuted { batch } => batch_json(seq, batch),
        Event::StateChanged {
            subject,
            attribute,
            value,
        } => serde_json::json!({
            "seq": seq, "kind": "state_changed", "subject": subject, "attribute": attribute, "value": value,
        }),
        Event::GoalReached { index } => {
            serde_json::json!({ "seq": seq, "kind": "goal_reached", "index": index })
        }
        Event::Status(s) => serde_json::json!({ "seq": seq, "kind": "status", "state": s.name() }),
    }
}

/// The radar's reports of one action, for the viewer.
fn radar_viz(batch: &SensorBatch) -> Vec<wismo_viz::RadarViz> {
    batch
        .radar
        .iter()
        .flat_map(|r| {
            r.events.iter().map(|e| {
                let (track, reported) = match e {
                    RadarEvent::Appeared { track, reported }
                    | RadarEvent::Moved { track, reported } => (track, Some(reported)),
                    RadarEvent::Vanished { track } => (track, None),
                };
                wismo_viz::RadarViz {
                    time_s: r.time_s,
                    track: track.clone(),
                    min_max_m: reported.map(|b| (b.min_m.coords.into(), b.max_m.coords.into())),
                }
            })
        })
        .collect()
}

/// The online replans of one action (each replaces the path followed until then).
fn replan_viz(batch: &SensorBatch) -> Vec<wismo_viz::ReplanViz> {
    let mut followed = batch
        .planned
        .as_ref()
        .map(|p| p.wrist_waypoints_m.clone())
        .unwrap_or_default();
    batch
        .replans
        .iter()
        .map(|r| {
            let old = std::mem::replace(&mut followed, r.wrist_waypoints_m.clone());
            wismo_viz::ReplanViz {
                time_s: r.time_s,
                old_path_m: old,
                new_path_m: r.wrist_waypoints_m.clone(),
                stopped: r.stopped.clone(),
            }
        })
        .collect()
}

fn op_dto(o: &Operation) -> OperationDto {
    OperationDto {
        operator: o.operator.clone(),
        gripped: o.gripped.clone(),
        target: o.target.clone(),
    }
}

impl Sessions {
    /// Sessions for `world` with `rules`, recorded through `viz`.
    pub fn new(
        world: Arc<World>,
        rules: Arc<RuleBase>,
        viz: VizHandle,
        table: SharedTable,
        arm: Arc<Mutex<crate::state::ArmState>>,
    ) -> Sessions {
        Sessions {
            world,
            rules,
            viz,
            table,
            arm,
            pace: Mutex::new(None),
            inner: Mutex::new(SessionsInner::default()),
        }
    }

    /// Paces new sessions' cells: `Some(1.0)` runs motions in real time (so people can watch
    /// and put boxes in the arm's way), `None` as fast as the CPU allows.
    pub fn set_pace(&self, pace: Option<f64>) {
        *self.pace.lock().unwrap_or_else(PoisonError::into_inner) = pace;
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, SessionsInner> {
        // The map is only ever changed whole-entry at a time; a panic elsewhere cannot leave it
        // half-updated.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn get(&self, id: u64) -> Result<Arc<Handle>, AppError> {
        self.lock()
            .sessions
            .get(&id)
            .cloned()
            .ok_or_else(|| AppError::NotFound(format!("no session {id}")))
    }

    /// Checks and starts a plan; every rejected line is reported.
    fn start(
        &self,
        ops: Vec<(usize, Operation)>,
        run: bool,
        caps: Caps,
    ) -> Result<CreatedDto, AppError> {
        check_plan(&self.world, &ops).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| format!("plan line {}: {}", e.line, e.reason))
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        let cfg = CellConfig {
            pace: *self.pace.lock().unwrap_or_else(PoisonError::into_inner),
            ..CellConfig::default()
        };
        let mut cell = SimulatedCell::new(&self.world, cfg)
            .map_err(|e| AppError::Internal(anyhow::anyhow!("simulated cell: {e}")))?;
        cell.attach_table(self.table.clone());
        // The viewer and `GET /api/robot/state` follow the arm at every control step, not only
        // after each action.
        let viz = self.viz.clone();
        let arm = self.arm.clone();
        cell.set_tap(move |s| {
            *arm.lock().unwrap_or_else(PoisonError::into_inner) = crate::state::ArmState {
                joints: s.joints,
                gripper_width_m: s.gripper_width_m,
            };
            viz.send(VizCommand::LogArmState {
                sim_time_secs: s.time_s,
                joints: s.joints,
                gripper_width_m: s.gripper_width_m,
            });
        });
        let plan: Vec<Operation> = ops.into_iter().map(|(_, o)| o).collect();
        let session = Session::new(self.world.clone(), &self.rules, cell, plan.clone(), caps)
            .map_err(|e| AppError::BadRequest(e.to_string()))?;

        let mut inner = self.lock();
        if inner.sessions.len() >= MAX_SESSIONS {
            // Drop the oldest finished session; refuse if every session is still live.
            let finished = inner.sessions.iter().find(|(_, h)| {
                let s = h.snapshot.lock().unwrap_or_else(PoisonError::into_inner);
                matches!(s.state, "completed" | "failed" | "aborted")
            });
            match finished.map(|(id, _)| *id) {
                Some(id) => {
                    inner.sessions.remove(&id);
                }
                None => {
                    return Err(AppError::BadRequest(format!(
                        "too many live sessions ({MAX_SESSIONS}); abort one first"
                    )));
                }
            }
        }
        inner.next_id += 1;
        let id = inner.next_id;
        let (commands, rx) = mpsc::sync_channel(MAX_QUEUED_COMMANDS);
        let (events, _) = broadcast::channel(4096);
        let pause = Arc::new(AtomicBool::new(false));
        let snapshot = Arc::new(Mutex::new(SnapshotDto {
            session: id,
            state: session.status().name(),
            plan: plan.iter().map(op_dto).collect(),
            operation_index: 0,
            current_operation: plan.first().map(op_dto),
            reason: None,
            why: Vec::new(),
            symbolic_state: session.state().into_iter().collect(),
            actions: 0,
            simulated_s: 0.0,
            log: Vec::new(),
        }));
        let handle = Arc::new(Handle {
            commands,
            pause: pause.clone(),
            snapshot: snapshot.clone(),
            events: events.clone(),
        });
        let worker = Worker {
            session,
            snapshot,
            events,
            pause,
            viz: self.viz.clone(),
            published: 0,
            actions: 0,
        };
        std::thread::Builder::new()
            .name(format!("session-{id}"))
            .spawn(move || worker.serve(rx))
            .map_err(|e| {
                AppError::Internal(anyhow::anyhow!("cannot start the session thread: {e}"))
            })?;
        inner.sessions.insert(id, handle.clone());
        drop(inner);
        if run {
            let _ = handle.commands.try_send(Command::Run);
        }
        Ok(CreatedDto {
            session: id,
            state: if run { "running" } else { "paused" },
            operations: plan.len(),
            url: format!("/api/sessions/{id}"),
            events_url: format!("/api/sessions/{id}/events"),
        })
    }
}

/// The thread that owns a session.
struct Worker {
    session: Session<SimulatedCell>,
    snapshot: Arc<Mutex<SnapshotDto>>,
    events: broadcast::Sender<String>,
    pause: Arc<AtomicBool>,
    viz: VizHandle,
    published: usize,
    actions: usize,
}

impl Worker {
    fn serve(mut self, rx: mpsc::Receiver<Command>) {
        // Start paused: `run` or `step` set it going.
        if *self.session.status() == Status::Running {
            self.session.pause();
        }
        self.publish();
        while let Ok(cmd) = rx.recv() {
            match cmd {
                Command::Step => {
                    self.session.step();
                    self.publish();
                }
                Command::Run => {
                    self.pause.store(false, Ordering::SeqCst);
                    loop {
                        self.session.step();
                        self.publish();
                        if *self.session.status() != Status::Paused
                            || self.pause.load(Ordering::SeqCst)
                        {
                            break;
                        }
                        // An abort queued meanwhile ends the run.
                        if let Ok(Command::Abort) = rx.try_recv() {
                            self.session.abort();
                            self.publish();
                            break;
                        }
                    }
                    if self.pause.swap(false, Ordering::SeqCst) {
                        self.session.pause();
                        self.publish();
                    }
                }
                Command::Abort => {
                    self.session.abort();
                    self.publish();
                }
            }
        }
    }

    /// Publishes new events (broadcast + log) and the snapshot; streams motions to the viewer.
    fn publish(&mut self) {
        let new: Vec<(usize, Event)> = self.session.events()[self.published..]
            .iter()
            .cloned()
            .enumerate()
            .map(|(i, e)| (self.published + i, e))
            .collect();
        let mut lines = Vec::with_capacity(new.len());
        let mut text_log: Vec<String> = Vec::new();
        for (seq, e) in &new {
            match e {
                Event::RuleFired(x) => text_log.push(format!(
                    "rule {} ({:?}) fired: {}",
                    x.rule,
                    x.kind,
                    x.effects.join("; ")
                )),
                Event::ActionSelected { action, rule } => {
                    let (kind, params) = action_text(action);
                    text_log.push(format!("action {kind} {params} selected by {rule}"));
                }
                Event::OperationStarted { index, op } => {
                    text_log.push(format!(
                        "operation {}: {}, {}, {}",
                        index + 1,
                        op.operator,
                        op.gripped,
                        op.target
                    ));
                }
                Event::GoalReached { index } => {
                    text_log.push(format!("operation {} done: goal holds", index + 1))
                }
                Event::Status(s) => text_log.push(format!("session {}", s.name())),
                _ => {}
            }
            if let Event::ActionExecuted { batch } = e {
                self.actions += 1;
                // The motion itself went to the viewer step by step (the cell's tap).
                self.viz.send(VizCommand::LogArmState {
                    sim_time_secs: batch.time_s,
                    joints: batch.joints,
                    gripper_width_m: batch.gripper_width_m,
                });
                text_log.push(format!("{} → {}", batch.action, batch.state.name()));
                let step = wismo_viz::SessionStep {
                    sim_time_secs: batch.time_s,
                    objects: self
                        .session
                        .cell()
                        .bodies()
                        .filter(|(name, _, _)| {
                            self.session.world().object(name).is_some_and(|o| !o.fixed)
                        })
                        .map(|(name, _, pose)| (name.to_owned(), pose))
                        .collect(),
                    planned_path_m: batch.planned.as_ref().map(|p| p.wrist_waypoints_m.clone()),
                    wrench: Some((
                        [batch.force_n.x, batch.force_n.y, batch.force_n.z],
                        [batch.torque_nm.x, batch.torque_nm.y, batch.torque_nm.z],
                    )),
                    grip_force_n: Some(batch.grip_force_n),
                    log: std::mem::take(&mut text_log),
                    radar: radar_viz(batch),
                    replans: replan_viz(batch),
                    cspace: (!batch.radar.is_empty()).then(|| {
                        let scene = self.session.cell().scene();
                        let label = format!("after the radar report at {:.2} s", batch.time_s);
                        Arc::new(wismo_viz::CSpaceViz::new(
                            scene.map(),
                            scene.planner(),
                            None,
                            &[],
                            &label,
                        ))
                    }),
                };
                self.viz.send(VizCommand::LogSessionStep(Box::new(step)));
            }
            lines.push(event_json(*seq, e));
        }
        if !text_log.is_empty() {
            self.viz.send(VizCommand::LogSessionStep(Box::new(
                wismo_viz::SessionStep {
                    sim_time_secs: self.session.cell().time_s(),
                    log: text_log,
                    ..Default::default()
                },
            )));
        }
        self.published += new.len();
        let status = self.session.status().clone();
        let (reason, why) = match &status {
            Status::NeedsInstruction(q) => (
                Some("no action rule applies: the operation needs instruction".to_owned()),
                q.why.clone(),
            ),
            Status::Failed { reason, .. } => (Some(reason.clone()), Vec::new()),
            Status::Aborted { operation } => (
                Some(format!(
                    "aborted by the operator in operation {}",
                    operation + 1
                )),
                Vec::new(),
            ),
            _ => (None, Vec::new()),
        };
        let index = self.session.operation_index();
        // Counts and journal first: whoever sees the new snapshot sees them too.
        crate::activity::plan_published(&self.viz, &self.session);
        {
            let mut s = self.snapshot.lock().unwrap_or_else(PoisonError::into_inner);
            s.state = status.name();
            s.operation_index = index;
            s.current_operation = self.session.plan().get(index).map(op_dto);
            s.reason = reason;
            s.why = why;
            s.symbolic_state = self.session.state().into_iter().collect();
            s.actions = self.actions;
            s.simulated_s = self.session.cell().time_s();
            s.log.extend(lines.iter().cloned());
        }
        for l in lines {
            // No receiver is fine: the log keeps everything.
            let _ = self.events.send(l.to_string());
        }
    }
}

/// Parses a plan body: JSON (`application/json`) or the paper's text form (`text/plain`).
fn parse_body(
    world: &World,
    headers: &HeaderMap,
    body: &Bytes,
) -> Result<(Vec<(usize, Operation)>, bool, Caps), AppError> {
    let content_type = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let text = std::str::from_utf8(body)
        .map_err(|_| AppError::BadRequest("the body is not valid UTF-8".into()))?;
    if content_type.starts_with("text/plain") {
        let ops = parse_plan_text(text).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        return Ok((ops, true, Caps::default()));
    }
    if !content_type.starts_with("application/json") {
        return Err(AppError::BadRequest(format!(
            "unsupported content type `{content_type}`: send application/json or text/plain"
        )));
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    let req: PlanRequest = serde_path_to_error::deserialize(de)
        .map_err(|e| AppError::BadRequest(format!("at `{}`: {}", e.path(), e.inner())))?;
    if let Some(w) = &req.world
        && w != world.name()
    {
        return Err(AppError::BadRequest(format!(
            "this server runs world `{}`, not `{w}`",
            world.name()
        )));
    }
    let ops = numbered(req.operations);
    let caps = req
        .caps
        .as_ref()
        .map_or(Ok(Caps::default()), CapsDto::caps)?;
    Ok((ops, req.run, caps))
}

/// `POST /api/plans`.
pub async fn create(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<(StatusCode, Json<CreatedDto>), AppError> {
    let sessions = state.sessions();
    let (ops, run, caps) = parse_body(state.world(), &headers, &body)?;
    // Setting up the cell may load the c-space tables from disk: not on the async runtime.
    let created = tokio::task::spawn_blocking(move || sessions.start(ops, run, caps))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("session setup: {e}")))??;
    Ok((StatusCode::CREATED, Json(created)))
}

/// `GET /api/sessions/{id}`.
pub async fn get(
    State(state): State<AppState>,
    Path(id): Path<u64>,
) -> Result<Json<SnapshotDto>, AppError> {
    let h = state.sessions().get(id)?;
    let s = h
        .snapshot
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    Ok(Json(s))
}

/// `POST /api/sessions/{id}/{command}` with `step`, `run`, `pause` or `abort`.
pub async fn command(
    State(state): State<AppState>,
    Path((id, command)): Path<(u64, String)>,
) -> Result<(StatusCode, Json<serde_json::Value>), AppError> {
    let h = state.sessions().get(id)?;
    let send = |c| {
        h.commands.try_send(c).map_err(|e| match e {
            mpsc::TrySendError::Full(_) => AppError::TooManyRequests(format!(
                "session {id} has {MAX_QUEUED_COMMANDS} commands waiting; try again when it \
                 has caught up"
            )),
            mpsc::TrySendError::Disconnected(_) => {
                AppError::BadRequest(format!("session {id} has ended"))
            }
        })
    };
    match command.as_str() {
        "step" => send(Command::Step)?,
        "run" => send(Command::Run)?,
        "pause" => h.pause.store(true, Ordering::SeqCst),
        "abort" => {
            h.pause.store(true, Ordering::SeqCst);
            send(Command::Abort)?;
        }
        other => {
            return Err(AppError::NotFound(format!(
                "no session command `{other}` (step, run, pause, abort)"
            )));
        }
    }
    Ok((
        StatusCode::ACCEPTED,
        Json(serde_json::json!({ "session": id, "command": command })),
    ))
}

/// `GET /api/sessions/{id}/events`: a WebSocket of every event as JSON, the past ones first.
pub async fn events(
    State(state): State<AppState>,
    Path(id): Path<u64>,
    ws: WebSocketUpgrade,
) -> Result<Response, AppError> {
    let h = state.sessions().get(id)?;
    Ok(ws
        .max_message_size(crate::ws::MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| stream_events(socket, h)))
}

async fn stream_events(mut socket: WebSocket, h: Arc<Handle>) {
    // Subscribe before reading the log, then skip what the log already had: nothing is lost or
    // sent twice.
    let mut rx = h.events.subscribe();
    let past: Vec<serde_json::Value> = h
        .snapshot
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .log
        .clone();
    let mut next_seq = past.len();
    for e in past {
        if socket
            .send(Message::Text(e.to_string().into()))
            .await
            .is_err()
        {
            return;
        }
    }
    loop {
        let Some(next) = crate::ws::next_event(&mut socket, &mut rx).await else {
            return;
        };
        match next {
            Ok(text) => {
                let seq = serde_json::from_str::<serde_json::Value>(&text)
                    .ok()
                    .and_then(|v| v.get("seq").and_then(serde_json::Value::as_u64))
                    .map_or(usize::MAX, |s| s as usize);
                if seq != usize::MAX && seq < next_seq {
                    continue;
                }
                next_seq = seq.saturating_add(1);
                if socket.send(Message::Text(text.into())).await.is_err() {
                    return;
                }
            }
            Err(broadcast::error::RecvError::Lagged(_)) => {
                // Catch up from the log instead of dropping events.
                let log: Vec<serde_json::Value> = h
                    .snapshot
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .log
                    .clone();
                for e in log.into_iter().skip(next_seq) {
                    next_seq += 1;
                    if socket
                        .send(Message::Text(e.to_string().into()))
                        .await
                        .is_err()
                    {
                        return;
                    }
                }
            }
            Err(broadcast::error::RecvError::Closed) => return,
        }
    }
}
