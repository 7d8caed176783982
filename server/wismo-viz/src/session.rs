//! A plan session on the timeline: moved objects, the planned path, the wrist force/torque and
//! grip-force plots, and a text log of rule firings and actions.

use rerun::RecordingStream;
use wismo_robot::Iso3;
use wismo_robot::math::{f32x3, quat_xyzw_f32};

/// What happened in one step of a session, at one simulated time.
#[derive(Debug, Default)]
pub struct SessionStep {
    /// Simulated time, seconds since the session started.
    pub sim_time_secs: f64,
    /// Current poses of the objects that can move (held objects move with the gripper).
    pub objects: Vec<(String, Iso3)>,
    /// The gross motion's planned wrist-centre path, world frame, metres.
    pub planned_path_m: Option<Vec<[f64; 3]>>,
    /// Wrist force, newtons, and torque, newton-metres (after an action; `None` for log-only
    /// steps).
    pub wrench: Option<([f64; 3], [f64; 3])>,
    /// Grip force, newtons.
    pub grip_force_n: Option<f64>,
    /// Log lines: rules fired, actions selected and their outcome.
    pub log: Vec<String>,
}

pub(crate) fn log_session_step(
    rec: &RecordingStream,
    s: &SessionStep,
) -> Result<(), rerun::RecordingStreamError> {
    rec.set_duration_secs("sim_time", s.sim_time_secs);
    for (name, pose) in &s.objects {
        let t = pose.translation.vector;
        rec.log(
            format!("world/objects/{name}"),
            &rerun::Transform3D::from_translation_rotation(
                f32x3(&t),
                rerun::Quaternion::from_xyzw(quat_xyzw_f32(&pose.rotation)),
            ),
        )?;
    }
    if let Some(path) = &s.planned_path_m {
        let points: Vec<[f32; 3]> = path
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
            .collect();
        rec.log(
            "world/planned_path",
            &rerun::LineStrips3D::new([points])
                .with_colors([[255, 200, 40, 255]])
                .with_radii([0.006]),
        )?;
    }
    if let Some((force, torque)) = s.wrench {
        for (axis, i) in [("x", 0), ("y", 1), ("z", 2)] {
            rec.log(
                format!("sensors/force_n/{axis}"),
                &rerun::Scalars::single(force[i]),
            )?;
            rec.log(
                format!("sensors/torque_nm/{axis}"),
                &rerun::Scalars::single(torque[i]),
            )?;
        }
    }
    if let Some(g) = s.grip_force_n {
        rec.log("sensors/grip_force_n", &rerun::Scalars::single(g))?;
    }
    for line in &s.log {
        rec.log("log", &rerun::TextLog::new(line.as_str()))?;
    }
    Ok(())
}
