//! The one path from a session's sensor batches to the viewer, shared by live sessions and the
//! replay of an instruction log.

use std::sync::Arc;

use wismo_cell::{ActionLevel, RadarEvent, SensorBatch, SimulatedCell};
use wismo_planning::Event;
use wismo_robot::World;
use wismo_viz::{VizCommand, VizHandle};

/// Logs what one event of a session shows: an executed action's motion end, moved objects,
/// planned path, wrench and grip plots, radar boxes, replans, and the c-space after a radar
/// report; everything else as a line of the text log (`pending_log`, flushed with the next
/// step).
pub fn log_event(
    viz: &VizHandle,
    world: &World,
    cell: &SimulatedCell,
    event: &Event,
    pending_log: &mut Vec<String>,
) {
    match event {
        Event::RuleFired(x) => pending_log.push(format!(
            "rule {} ({:?}) fired: {}",
            x.rule,
            x.kind,
            x.effects.join("; ")
        )),
        Event::ActionSelected { action, rule } => {
            pending_log.push(format!("action {} selected by {rule}", action.kind()));
        }
        Event::OperationStarted { index, op } => pending_log.push(format!(
            "operation {}: {}, {}, {}",
            index + 1,
            op.operator,
            op.gripped,
            op.target
        )),
        Event::GoalReached { index } => {
            pending_log.push(format!("operation {} done: goal holds", index + 1));
        }
        Event::Status(s) => pending_log.push(format!("session {}", s.name())),
        Event::StateChanged {
            subject,
            attribute,
            value,
        } => pending_log.push(format!("{subject}.{attribute} = {value}")),
        Event::ActionExecuted { batch } => {
            log_batch(viz, world, cell, batch, std::mem::take(pending_log));
        }
        Event::ActionFailed { action, failure } => {
            pending_log.push(format!("{} failed: {failure}", action.kind()));
        }
        Event::FaultArmed(f) => pending_log.push(format!(
            "fault armed: {} of {}",
            f.fault.kind.name(),
            f.fault.object
        )),
        Event::FaultTriggered(f) => pending_log.push(format!(
            "fault triggered: {} of {}",
            f.fault.kind.name(),
            f.fault.object
        )),
    }
}

/// Logs an executed action: the arm at its end (the motion itself went to the viewer step by
/// step through the cell's tap), the objects that can move, the planned path, the plots, the
/// radar and the replans, and `log` lines.
pub fn log_batch(
    viz: &VizHandle,
    world: &World,
    cell: &SimulatedCell,
    batch: &SensorBatch,
    mut log: Vec<String>,
) {
    viz.send(VizCommand::LogArmState {
        sim_time_secs: batch.time_s,
        joints: batch.joints,
        gripper_width_m: batch.gripper_width_m,
    });
    log.push(format!("{} → {}", batch.action, batch.state.name()));
    let step = wismo_viz::SessionStep {
        sim_time_secs: batch.time_s,
        objects: cell
            .bodies()
            .filter(|(name, _, _)| world.object(name).is_some_and(|o| !o.fixed))
            .map(|(name, _, pose)| (name.to_owned(), pose))
            .collect(),
        planned_path_m: batch.planned.as_ref().map(|p| p.wrist_waypoints_m.clone()),
        wrench: Some((
            [batch.force_n.x, batch.force_n.y, batch.force_n.z],
            [batch.torque_nm.x, batch.torque_nm.y, batch.torque_nm.z],
        )),
        grip_force_n: Some(batch.grip_force_n),
        log,
        radar: radar_viz(batch),
        replans: replan_viz(batch),
        cspace: (!batch.radar.is_empty()).then(|| {
            let scene = cell.scene();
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
    viz.send(VizCommand::LogSessionStep(Box::new(step)));
}

/// Flushes text-log lines that no executed action carried.
pub fn log_lines(viz: &VizHandle, cell: &impl ActionLevel, lines: Vec<String>) {
    if lines.is_empty() {
        return;
    }
    viz.send(VizCommand::LogSessionStep(Box::new(
        wismo_viz::SessionStep {
            sim_time_secs: cell.time_s(),
            log: lines,
            ..Default::default()
        },
    )));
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
