//! Replaying an instruction log on a fresh simulated cell: a teaching session's recording
//! re-created from its log, and its demonstrations (for the substrategy graph).
//!
//! The log is the durable record; everything else is derived from it. The replay drives an
//! [`InstructionSession::resume`] through the logged operator inputs (the cycle and the
//! simulated cell are deterministic, so every step repeats and the resumed session checks each
//! taught step's resulting state against the log) on a cell wrapped in [`RecordingCell`], which
//! logs every executed action to the viewer as the live session did.
//!
//! The rule base is the one the session started from: the hand-written teaching base and the
//! learned rules some earlier session's demonstration produced. Rules learned in this session or
//! later are left out, so that the replay asks where the session asked.

use std::path::Path;
use std::sync::Arc;

use wismo_cell::{Action, ActionLevel, CellConfig, SensorBatch, SimulatedCell};
use wismo_planning::{Caps, Demonstration, InstructionSession, Library, Record};
use wismo_robot::World;
use wismo_viz::{VizCommand, VizHandle};

use crate::error::AppError;

/// A [`SimulatedCell`] that logs each executed action to the viewer: the arm's motion, the
/// poses of the objects that can move, the planned path, the wrench and grip-force plots.
pub struct RecordingCell {
    cell: SimulatedCell,
    viz: VizHandle,
    movable: Vec<String>,
    actions: usize,
}

impl RecordingCell {
    /// A fresh cell for `world`, logging to `viz` (a disabled handle logs nothing).
    pub fn new(world: &World, viz: VizHandle) -> Result<RecordingCell, AppError> {
        let cell = SimulatedCell::new(world, CellConfig::default())
            .map_err(|e| AppError::Internal(anyhow::anyhow!("simulated cell: {e}")))?;
        let movable = world
            .objects()
            .iter()
            .filter(|o| !o.fixed)
            .map(|o| o.name.clone())
            .collect();
        Ok(RecordingCell {
            cell,
            viz,
            movable,
            actions: 0,
        })
    }

    /// Elementary actions executed so far.
    pub fn actions(&self) -> usize {
        self.actions
    }
}

impl ActionLevel for RecordingCell {
    fn execute(&mut self, action: &Action) -> SensorBatch {
        let batch = self.cell.execute(action);
        self.actions += 1;
        let arm = |t: f64, joints| VizCommand::LogArmState {
            sim_time_secs: t,
            joints,
            gripper_width_m: batch.gripper_width_m,
        };
        for (t, q) in &batch.motion {
            self.viz.send(arm(*t, *q));
        }
        self.viz.send(arm(batch.time_s, batch.joints));
        let objects = self
            .cell
            .bodies()
            .filter(|(name, _, _)| self.movable.iter().any(|m| m == name))
            .map(|(name, _, pose)| (name.to_owned(), pose))
            .collect();
        self.viz.send(VizCommand::LogSessionStep(Box::new(
            wismo_viz::SessionStep {
                sim_time_secs: batch.time_s,
                objects,
                planned_path_m: batch.planned.as_ref().map(|p| p.wrist_waypoints_m.clone()),
                wrench: Some((
                    [batch.force_n.x, batch.force_n.y, batch.force_n.z],
                    [batch.torque_nm.x, batch.torque_nm.y, batch.torque_nm.z],
                )),
                grip_force_n: Some(batch.grip_force_n),
                log: vec![format!(
                    "action {}: {} → {}",
                    self.actions,
                    batch.action,
                    batch.state.name()
                )],
                ..Default::default()
            },
        )));
        batch
    }

    fn sense(&self) -> SensorBatch {
        self.cell.sense()
    }

    fn time_s(&self) -> f64 {
        self.cell.time_s()
    }
}

/// The session part of a demonstration id or log name, split into its start time and the
/// instruction session's number (`session-20261212-074240-teach-3` → `("20261212-074240", 3)`),
/// to order sessions.
fn session_order(name: &str) -> Option<(String, u64)> {
    let rest = name.strip_prefix("session-")?;
    let (time, n) = rest.split_once("-teach-")?;
    Some((time.to_owned(), n.parse().ok()?))
}

/// The learned rules a session started from: those with a demonstration from an earlier
/// session.
fn library_before(library: &Library, session: &str) -> Library {
    let Some(this) = session_order(session) else {
        return Library::new();
    };
    library.filtered(|r| {
        r.provenance.iter().any(|p| {
            let s = p.demonstration.split('/').next().unwrap_or_default();
            session_order(s).is_some_and(|o| o < this)
        })
    })
}

/// Replays the instruction log `records` of session `session` on a fresh cell logging to `viz`.
/// `learned` is the library on disk now.
pub fn replay(
    world: &Arc<World>,
    records: &[Record],
    learned: &Library,
    viz: VizHandle,
) -> Result<InstructionSession<RecordingCell>, AppError> {
    let Some(Record::Started {
        session,
        world: logged_world,
        ..
    }) = records.first()
    else {
        return Err(AppError::Unprocessable(
            "the log does not start with a `started` record".into(),
        ));
    };
    if logged_world != world.name() {
        return Err(AppError::Unprocessable(format!(
            "the log is of world `{logged_world}`; this server runs `{}`",
            world.name()
        )));
    }
    let root = crate::paths::project_root();
    let base = crate::teach_api::TEACHING_BASE
        .iter()
        .map(|f| {
            std::fs::read_to_string(root.join(f))
                .map(|t| ((*f).to_owned(), t))
                .map_err(|e| AppError::Internal(anyhow::anyhow!("cannot read {f}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let cell = RecordingCell::new(world, viz)?;
    let mut s = InstructionSession::resume(
        world.clone(),
        base,
        library_before(learned, session),
        cell,
        Caps::default(),
        records,
    )
    .map_err(|e| AppError::Unprocessable(format!("the log cannot be replayed: {e}")))?;
    // The inputs are replayed; what the session did after the last one (the rules running on
    // to the end, or the abort) is not an input. Do it the same way.
    if let Some(Record::Finished { status }) = records.last()
        && !s.state().is_final()
    {
        let who = s.controller().map(str::to_owned).or_else(|| {
            records.iter().rev().find_map(|r| match r {
                Record::Control {
                    operator,
                    taken: true,
                } => Some(operator.clone()),
                _ => None,
            })
        });
        if let Some(who) = who {
            let _ = s.take_control(&who);
            let done = if status == "aborted" {
                s.abort(&who)
            } else {
                s.run(&who).map(|_| ())
            };
            done.map_err(|e| {
                AppError::Unprocessable(format!("the log cannot be replayed to its end: {e}"))
            })?;
        }
    }
    Ok(s)
}

/// The demonstrations of the instruction log at `path` (accepted or rejected ones), by replay.
pub fn demonstrations(
    world: &Arc<World>,
    path: &Path,
    learned: &Library,
) -> Result<Vec<Demonstration>, AppError> {
    let records = read_log(path)?;
    let s = replay(world, &records, learned, VizHandle::disabled())?;
    Ok(s.demonstrations().to_vec())
}

/// Reads and decodes an instruction log (a torn last record is left out: it was never
/// acknowledged).
pub fn read_log(path: &Path) -> Result<Vec<Record>, AppError> {
    let bytes = std::fs::read(path).map_err(|e| {
        AppError::NotFound(format!(
            "cannot read {}: {e}",
            path.file_name().unwrap_or_default().to_string_lossy()
        ))
    })?;
    let (records, _) = wismo_planning::decode_log(&bytes)
        .map_err(|e| AppError::Unprocessable(format!("the log is damaged: {e}")))?;
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sessions_order_by_time_then_number() {
        let a = session_order("session-20261212-074240-teach-2").unwrap();
        let b = session_order("session-20261212-074240-teach-10").unwrap();
        let c = session_order("session-20261212-080000-teach-1").unwrap();
        assert!(a < b && b < c);
        assert_eq!(session_order("session-20261212-074240"), None);
        assert_eq!(session_order("../etc"), None);
    }
}
