//! The one path from a session to its Rerun recording, shared by live sessions, `wismo run`
//! and the replay of an instruction log.
//!
//! A session's cell is a [`RecordedCell`]: a [`SessionCell`] (simulated or driven) that records, into the session's
//! own recording ([`SessionViz`]), the arm at every control step, every gross motion's c-space
//! at its start and every online replan (through the cell's plan tap, while the planner's field
//! is this motion's), and each executed action's sensor batch the moment it is executed (moved
//! objects, planned path, wrench and grip plots, radar boxes, replans). The cycle's events
//! (rules fired, actions selected, operations, state changes) become lines of the text log at
//! the simulated time they happened ([`log_event`]), and the summary the recordings page shows
//! ([`RecordingSummary`]) is kept beside the file ([`checkpoint`]).

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use wismo_cell::{Action, ActionLevel, MotionSample, PlannedMotion, RadarEvent, SensorBatch};
use wismo_planning::Event;
use wismo_robot::World;
use wismo_viz::{CSpaceViz, GrossMotion, SessionRecording, SessionViz, VizCommand, VizHandle};

use super::live::SessionCell;
use super::progress::ProgressTap;
use crate::wire::{OperationMark, RecordingSummary};

/// How long a session waits for its recording to be flushed or closed at most.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// Opens the recording of session `name` (its Rerun recording id is the session's name, unique
/// across server runs) into `path` (none: the live stream only), batching the file compactly.
/// Never fails: a recording that cannot be opened is reported and the session records nothing.
pub fn begin_recording(viz: &VizHandle, name: &str, path: Option<PathBuf>) -> SessionViz {
    begin_recording_with(viz, name, path, wismo_viz::FileBatching::Compact)
}

/// [`begin_recording`] with the file's batching given (to measure the difference).
pub fn begin_recording_with(
    viz: &VizHandle,
    name: &str,
    path: Option<PathBuf>,
    batching: wismo_viz::FileBatching,
) -> SessionViz {
    begin(viz, name, path, batching, None)
}

/// [`begin_recording`] for a session in another world than the server's: the recording starts
/// with that world.
pub fn begin_recording_in(
    viz: &VizHandle,
    name: &str,
    path: Option<PathBuf>,
    world: &World,
) -> SessionViz {
    let scene = Arc::new(crate::convert::scene_from_world(world));
    begin(
        viz,
        name,
        path,
        wismo_viz::FileBatching::Compact,
        Some(scene),
    )
}

fn begin(
    viz: &VizHandle,
    name: &str,
    path: Option<PathBuf>,
    batching: wismo_viz::FileBatching,
    world: Option<Arc<wismo_viz::WorldScene>>,
) -> SessionViz {
    let rec = SessionRecording {
        recording_id: name.to_owned(),
        name: name.to_owned(),
        recording_path: path,
        batching,
        world,
    };
    viz.begin_session(&rec).unwrap_or_else(|e| {
        tracing::error!("session {name}: no recording: {e}");
        SessionViz::disabled()
    })
}

/// A session's cell (simulated or driven) that records what it does into its session's
/// recording.
pub struct RecordedCell {
    cell: SessionCell,
    viz: SessionViz,
    world: Arc<World>,
    actions: usize,
    /// The progress of the action under way, from the cell's control steps.
    progress: ProgressTap,
    /// What the cycle's events add (text lines, the summary); shared with [`log_event`],
    /// which sees the cell through the session (read-only).
    log: Mutex<EventLog>,
}

/// The text lines waiting for their time and the summary of the recording.
#[derive(Default)]
struct EventLog {
    lines: Vec<String>,
    /// The end of the latest executed action: the time the next lines belong to.
    time_s: f64,
    summary: RecordingSummary,
    /// The summary's file, if the recording has a file.
    path: Option<PathBuf>,
    /// The summary as last written.
    written: Option<RecordingSummary>,
}

/// A callback that sees every control step of the arm.
pub type SampleTap = Box<dyn FnMut(&MotionSample) + Send>;

impl RecordedCell {
    /// Records `cell` into `viz`; `on_sample` also sees every control step (the server's
    /// `GET /api/robot/state`).
    pub fn new(
        cell: impl Into<SessionCell>,
        world: &Arc<World>,
        viz: SessionViz,
        mut on_sample: Option<SampleTap>,
    ) -> RecordedCell {
        let mut cell = cell.into();
        let arm = viz.clone();
        let progress = ProgressTap::new(cell.robot().clone());
        let tap = progress.clone();
        cell.set_tap(move |s| {
            tap.sample(s);
            if let Some(f) = on_sample.as_mut() {
                f(s);
            }
            arm.send(VizCommand::LogArmState {
                sim_time_secs: s.time_s,
                joints: s.joints,
                gripper_width_m: s.gripper_width_m,
            });
        });
        let plans = viz.clone();
        cell.set_plan_tap(move |m| log_plan(&plans, m));
        let summary = RecordingSummary {
            recording_id: viz.recording_id().to_owned(),
            state: "running".into(),
            ..RecordingSummary::default()
        };
        let path = viz.recording_path().map(Into::into);
        RecordedCell {
            cell,
            viz,
            world: world.clone(),
            actions: 0,
            progress,
            log: Mutex::new(EventLog {
                summary,
                path,
                ..EventLog::default()
            }),
        }
    }

    /// The cell.
    pub fn inner(&self) -> &SessionCell {
        &self.cell
    }

    /// Elementary actions executed so far.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// The progress reporting of the action under way.
    pub fn progress(&self) -> &ProgressTap {
        &self.progress
    }

    /// The session's recording.
    pub fn viz(&self) -> &SessionViz {
        &self.viz
    }

    /// The recording's summary so far.
    pub fn summary(&self) -> RecordingSummary {
        self.lock().summary.clone()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, EventLog> {
        // Only this session's thread uses it; a panic elsewhere leaves lines, not broken state.
        self.log.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl ActionLevel for RecordedCell {
    fn execute(&mut self, action: &Action) -> SensorBatch {
        self.progress.begin(self.actions, action);
        let batch = self.cell.execute(action);
        self.progress.end();
        self.actions += 1;
        log_batch(&self.viz, &self.world, &self.cell, &batch);
        batch
    }

    fn arm_fault(&mut self, fault: wismo_cell::ArmedFault) -> Result<u64, wismo_cell::FaultError> {
        self.cell.arm_fault(fault)
    }

    fn faults(&self) -> Vec<wismo_cell::FaultRecord> {
        self.cell.faults()
    }

    fn foresee(&self, action: &Action) -> Option<wismo_cell::Failure> {
        self.cell.foresee(action)
    }

    fn sense(&self) -> SensorBatch {
        self.cell.sense()
    }

    fn time_s(&self) -> f64 {
        self.cell.time_s()
    }
}

/// A gross motion's c-space at its start, or a replan's (the path it replaces stays visible
/// as replaced).
fn log_plan(viz: &SessionViz, m: &PlannedMotion<'_>) {
    let label = if m.replan {
        format!("replan to {}", m.target)
    } else {
        format!("to {}", m.target)
    };
    let view = CSpaceViz::gross_motion(GrossMotion {
        map: m.map,
        planner: m.planner,
        path: m.path,
        waypoints: m.waypoints,
        planning_s: m.planning_s,
        start_time_s: m.time_s,
        label: &label,
        replan: m.replan,
    });
    viz.send(VizCommand::LogCSpace(Arc::new(view)));
}

fn op_text(op: &wismo_robot::Operation) -> String {
    format!("{}, {}, {}", op.operator, op.gripped, op.target)
}

/// Adds what one event of a session shows to its recording: a line of the text log at the
/// simulated time it happened (an executed action's data went in when it was executed), and
/// the operations, actions, questions, faults and replans of the summary.
pub fn log_event(cell: &RecordedCell, event: &Event) {
    let mut log = cell.lock();
    let line = match event {
        Event::RuleFired(x) => format!(
            "rule {} ({:?}) fired: {}",
            x.rule,
            x.kind,
            x.effects.join("; ")
        ),
        Event::ActionSelected { action, rule } => {
            format!("action {} selected by {rule}", action.kind())
        }
        Event::OperationStarted { index, op } => {
            let start_s = log.time_s;
            log.summary.operations.push(OperationMark {
                index: *index,
                operation: op_text(op),
                start_s,
            });
            format!("operation {}: {}", index + 1, op_text(op))
        }
        Event::GoalReached { index } => format!("operation {} done: goal holds", index + 1),
        Event::BreakpointHit(h) => format!(
            "breakpoint on {} `{}`: {}",
            h.breakpoint.kind(),
            h.breakpoint.name(),
            h.text
        ),
        Event::Status(s) => {
            if matches!(s, wismo_planning::Status::NeedsInstruction(_)) {
                log.summary.questions += 1;
            }
            format!("session {}", s.name())
        }
        Event::StateChanged {
            subject,
            attribute,
            value,
        } => format!("{subject}.{attribute} = {value}"),
        Event::ActionExecuted { batch } => {
            // The lines before it (its selection) belong to the action's start.
            flush_lines(&cell.viz, &mut log);
            log.time_s = log.time_s.max(batch.time_s);
            log.summary.actions += 1;
            log.summary.gross_motions += usize::from(batch.planned.is_some());
            log.summary.replans += batch.replans.len();
            log.summary.duration_s = log.time_s;
            return;
        }
        Event::ActionFailed { action, failure } => format!("{} failed: {failure}", action.kind()),
        Event::FaultArmed(f) => {
            format!("fault armed: {} of {}", f.fault.kind.name(), f.fault.object)
        }
        Event::FaultTriggered(f) => {
            log.summary.faults += 1;
            format!(
                "fault triggered: {} of {}",
                f.fault.kind.name(),
                f.fault.object
            )
        }
    };
    log.lines.push(line);
}

/// Logs the symbolic state `facts` (`subject.attribute = value`, sorted) to the session's
/// recording as the document `/state` at the latest action's end (after the lines before it):
/// one document per change, so a review shows what the session knew at any time.
pub fn log_state(cell: &RecordedCell, facts: &[(String, String)]) {
    let mut log = cell.lock();
    flush_lines(&cell.viz, &mut log);
    let text = facts
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join("\n");
    cell.viz.send(VizCommand::LogSymbolicState {
        sim_time_secs: log.time_s,
        text,
    });
}

/// The agenda at a question, one activation per line in firing order, into the recording's
/// `/agenda`.
pub fn log_agenda(cell: &RecordedCell, agenda: &wismo_planning::AgendaView) {
    let mut log = cell.lock();
    flush_lines(&cell.viz, &mut log);
    let mut text = format!(
        "operation {}, phase {}: {} activations\n",
        agenda.operation + 1,
        agenda.phase.name(),
        agenda.entries.len()
    );
    for (i, e) in agenda.entries.iter().enumerate() {
        let a = &e.activation;
        text.push_str(&format!(
            "{i}. {} ({}, {}, tier {}, salience {}, specificity {}/{}, recency {}){} {}\n",
            a.name,
            a.kind.keyword(),
            e.phase.name(),
            a.tier.0,
            a.salience,
            a.specificity.class_depth,
            a.specificity.conditions,
            a.recency,
            if e.held_back { " held back" } else { "" },
            e.facts.join(", ")
        ));
    }
    cell.viz.send(VizCommand::LogAgenda {
        sim_time_secs: log.time_s,
        text,
    });
}

/// Sends the text lines no executed action has carried yet, at the latest action's end.
pub fn log_lines(cell: &RecordedCell) {
    let mut log = cell.lock();
    flush_lines(&cell.viz, &mut log);
}

fn flush_lines(viz: &SessionViz, log: &mut EventLog) {
    if log.lines.is_empty() {
        return;
    }
    viz.send(VizCommand::LogSessionStep(Box::new(
        wismo_viz::SessionStep {
            sim_time_secs: log.time_s,
            log: std::mem::take(&mut log.lines),
            ..Default::default()
        },
    )));
}

/// After the session published its state `state`: the recording is closed when the session
/// has ended (its file complete), flushed when it waits for someone (so a reviewer can open it
/// now), and its summary is written when it changed.
pub fn checkpoint(cell: &RecordedCell, state: &str) {
    log_lines(cell);
    let mut log = cell.lock();
    let ended = matches!(state, "completed" | "failed" | "aborted");
    let waiting = matches!(
        state,
        "needs_instruction" | "paused" | "confirming" | "reviewing"
    );
    log.summary.state = state.to_owned();
    log.summary.duration_s = log.summary.duration_s.max(cell.cell.time_s());
    // Written when something a reviewer navigates by changed: a new operation, another
    // state, or anything while the session waits or at its end (not at every progress report).
    let news = match &log.written {
        None => true,
        Some(w) if w == &log.summary => false,
        Some(w) => {
            ended
                || waiting
                || w.state != log.summary.state
                || w.operations.len() != log.summary.operations.len()
        }
    };
    if !news {
        return;
    }
    if ended {
        if let Err(e) = cell.viz.finish_blocking(FLUSH_TIMEOUT) {
            tracing::warn!("closing the recording {}: {e}", cell.viz.recording_id());
        }
        log.summary.complete = true;
    } else if waiting && let Err(e) = cell.viz.flush_blocking(FLUSH_TIMEOUT) {
        tracing::warn!("flushing the recording {}: {e}", cell.viz.recording_id());
    }
    if let Some(path) = &log.path
        && let Err(e) = crate::store::write_summary(path, &log.summary)
    {
        tracing::warn!("writing the summary of {}: {e:#}", path.display());
    }
    log.written = Some(log.summary.clone());
}

/// Logs an executed action: the arm at its end (the motion itself went to the viewer step by
/// step through the cell's tap), the objects that can move, the planned path, the plots, the
/// radar and the replans.
fn log_batch(viz: &SessionViz, world: &World, cell: &SessionCell, batch: &SensorBatch) {
    viz.send(VizCommand::LogArmState {
        sim_time_secs: batch.time_s,
        joints: batch.joints,
        gripper_width_m: batch.gripper_width_m,
    });
    let step = wismo_viz::SessionStep {
        sim_time_secs: batch.time_s,
        objects: cell.movable_poses(world),
        planned_path_m: batch.planned.as_ref().map(|p| p.wrist_waypoints_m.clone()),
        wrench: Some((
            [batch.force_n.x, batch.force_n.y, batch.force_n.z],
            [batch.torque_nm.x, batch.torque_nm.y, batch.torque_nm.z],
        )),
        grip_force_n: Some(batch.grip_force_n),
        log: vec![format!("{} → {}", batch.action, batch.state.name())],
        radar: radar_viz(batch),
        replans: replan_viz(batch),
        cspace: (!batch.radar.is_empty()).then(|| {
            let scene = cell.scene();
            let label = format!("after the radar report at {:.2} s", batch.time_s);
            Arc::new(CSpaceViz::new(
                scene.map(),
                scene.planner(),
                None,
                &[],
                &label,
            ))
        }),
    };
    viz.send(VizCommand::LogSessionStep(Box::new(step)));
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
