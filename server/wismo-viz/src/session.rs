//! A plan session on the timeline: moved objects, the planned path, the wrist force/torque and
//! grip-force plots, and a text log of rule firings and actions.

use crate::recording::Recording;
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
    /// What the radar reported during the step, each at its scan time.
    pub radar: Vec<RadarViz>,
    /// Online replans during the step: the path replaced and the one spliced in.
    pub replans: Vec<ReplanViz>,
    /// The c-space after the step's radar updates (forbidden cells, with the new path).
    pub cspace: Option<std::sync::Arc<crate::CSpaceViz>>,
}

/// One radar track as reported at one scan.
#[derive(Clone, Debug, PartialEq)]
pub struct RadarViz {
    /// Scan time, seconds.
    pub time_s: f64,
    /// The track's name.
    pub track: String,
    /// The reported (inflated) box, world frame, metres; `None` when the track vanished.
    pub min_max_m: Option<([f64; 3], [f64; 3])>,
}

/// One online replan of a gross motion.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanViz {
    /// When, seconds.
    pub time_s: f64,
    /// The wrist path that was being followed, world frame, metres.
    pub old_path_m: Vec<[f64; 3]>,
    /// The wrist path spliced in (empty when the arm stopped instead).
    pub new_path_m: Vec<[f64; 3]>,
    /// Why the arm stopped, if it did.
    pub stopped: Option<String>,
}

fn strip(path: &[[f64; 3]]) -> Vec<[f32; 3]> {
    path.iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect()
}

/// The boxes users put on the table, as they are now, replacing the previous set: static data
/// in the server's own recording (it has no session time), on the timeline at the latest time in
/// a session's recording (so the session shows when a box came and went).
pub(crate) fn log_table_boxes(
    rec: &mut Recording,
    boxes: &[(String, [f64; 3], [f64; 3])],
) -> Result<(), rerun::RecordingStreamError> {
    let timed = rec.timed_table_boxes;
    let t = rec.latest_time_s;
    rec.at(t);
    let gone: Vec<String> = rec
        .table_boxes
        .iter()
        .filter(|name| !boxes.iter().any(|(n, _, _)| n == *name))
        .cloned()
        .collect();
    for name in &gone {
        let path = format!("world/table_boxes/{name}");
        if timed {
            rec.clear_state(&path, true)?;
        } else {
            rec.each(|r| r.log_static(path.as_str(), &rerun::Clear::recursive()))?;
        }
    }
    for (name, centre, size) in boxes {
        let half = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
        let shape = rerun::Boxes3D::from_centers_and_half_sizes(
            [[centre[0] as f32, centre[1] as f32, centre[2] as f32]],
            [[half[0] as f32, half[1] as f32, half[2] as f32]],
        )
        .with_colors([[230, 80, 40, 255]])
        .with_labels([name.as_str()]);
        let path = format!("world/table_boxes/{name}");
        if timed {
            rec.log_state(&path, &shape)?;
        } else {
            rec.each(|r| r.log_static(path.as_str(), &shape))?;
        }
    }
    rec.table_boxes = boxes.iter().map(|(n, _, _)| n.clone()).collect();
    Ok(())
}

/// The symbolic state (facts of the world model) as a text document at `sim_time_secs`.
pub(crate) fn log_symbolic_state(
    rec: &mut Recording,
    sim_time_secs: f64,
    text: &str,
) -> Result<(), rerun::RecordingStreamError> {
    rec.at(sim_time_secs);
    rec.log_state("state", &rerun::TextDocument::new(text))
}

/// The agenda at a question (the activations waiting, in firing order) as a text document
/// at `sim_time_secs`: what the session knew when it asked.
pub(crate) fn log_agenda(
    rec: &mut Recording,
    sim_time_secs: f64,
    text: &str,
) -> Result<(), rerun::RecordingStreamError> {
    rec.at(sim_time_secs);
    rec.each(|r| r.log("agenda", &rerun::TextDocument::new(text)))
}

fn log_radar_and_replans(
    rec: &mut Recording,
    s: &SessionStep,
) -> Result<(), rerun::RecordingStreamError> {
    for r in &s.radar {
        rec.at(r.time_s);
        let path = format!("world/radar/{}", r.track);
        match r.min_max_m {
            Some((lo, hi)) => rec.log_state(
                &path,
                &rerun::Boxes3D::from_mins_and_sizes(
                    [[lo[0] as f32, lo[1] as f32, lo[2] as f32]],
                    [[
                        (hi[0] - lo[0]) as f32,
                        (hi[1] - lo[1]) as f32,
                        (hi[2] - lo[2]) as f32,
                    ]],
                )
                .with_colors([[255, 120, 60, 120]])
                .with_labels([format!("radar: {}", r.track)]),
            )?,
            None => rec.clear_state(&path, true)?,
        }
    }
    for r in &s.replans {
        rec.at(r.time_s);
        let what = match &r.stopped {
            Some(why) => format!("replan: {why}"),
            None => format!("replan: new path spliced in at {:.2} s", r.time_s),
        };
        rec.log_state(
            "world/replanned/old_path",
            &rerun::LineStrips3D::new([strip(&r.old_path_m)])
                .with_colors([[150, 150, 150, 255]])
                .with_radii([0.004]),
        )?;
        if r.new_path_m.is_empty() {
            rec.clear_state("world/replanned/new_path", false)?;
        } else {
            rec.log_state(
                "world/replanned/new_path",
                &rerun::LineStrips3D::new([strip(&r.new_path_m)])
                    .with_colors([[40, 200, 255, 255]])
                    .with_radii([0.006]),
            )?;
        }
        rec.each(|rec| rec.log("log", &rerun::TextLog::new(what.as_str())))?;
    }
    Ok(())
}

pub(crate) fn log_session_step(
    rec: &mut Recording,
    s: &SessionStep,
) -> Result<(), crate::VizError> {
    log_radar_and_replans(rec, s)?;
    rec.at(s.sim_time_secs);
    for (name, pose) in &s.objects {
        let t = pose.translation.vector;
        rec.log_state(
            &format!("world/objects/{name}"),
            &rerun::Transform3D::from_translation_rotation(
                f32x3(&t),
                rerun::Quaternion::from_xyzw(quat_xyzw_f32(&pose.rotation)),
            ),
        )?;
    }
    if let Some(path) = &s.planned_path_m {
        rec.log_state(
            "world/planned_path",
            &rerun::LineStrips3D::new([strip(path)])
                .with_colors([[255, 200, 40, 255]])
                .with_radii([0.006]),
        )?;
    }
    rec.each(|rec| {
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
    })?;
    if let Some(c) = &s.cspace {
        crate::cspace::log_cspace(rec, c)?;
    }
    Ok(())
}
