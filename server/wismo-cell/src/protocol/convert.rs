//! Conversions at the protocol's boundary: `wismo-controller`'s values to and from the
//! messages, times to and from ROS durations, and the parsing of what the driver sends.

use wismo_controller::{
    ErrorCode, GoalStatus, GripperCommand, GuardStop, JointState, JointTolerance, JointTrajectory,
    Tolerances, TrajectoryGoal, TrajectoryPoint, Wrench, WrenchGuard,
};

use wismo_action::RadarBox;
use wismo_robot::Point3;

use super::messages::{
    ClientMessage, DetectedBoxMsg, DriverMessage, Duration, FollowJointTrajectoryGoal,
    ForceGuardExtension, GripperCommandMsg, GuardStopExtension, Header, JointToleranceMsg,
    JointTrajectoryMsg, JointTrajectoryPointMsg, Vector3Msg, WrenchMsg,
};

/// A message that cannot be read or does not make sense.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// Not JSON, or not one of the protocol's messages (the reader's words, with line and
    /// column).
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A time that is not finite, negative where it cannot be, out of range, or with
    /// `nanosec` ≥ 10⁹.
    #[error("bad time: {0}")]
    BadTime(String),
    /// A perceived box that is not one: a value not finite, a negative half-extent, or an id
    /// given twice in one scan.
    #[error("bad detected box: {0}")]
    BadDetection(String),
    /// A result code that `FollowJointTrajectory` does not define.
    #[error("unknown FollowJointTrajectory error code {0}")]
    UnknownErrorCode(i32),
}

/// Seconds as a ROS duration, rounded to the nanosecond. Refused: not finite, or beyond the
/// range of `sec` (an `int32`).
pub fn duration_from_secs(secs: f64) -> Result<Duration, ProtocolError> {
    if !secs.is_finite() || secs.abs() >= f64::from(i32::MAX) {
        return Err(ProtocolError::BadTime(format!("{secs} s")));
    }
    let total_ns = (secs * 1e9).round() as i64;
    let sec = total_ns.div_euclid(1_000_000_000);
    let nanosec = total_ns.rem_euclid(1_000_000_000);
    Ok(Duration {
        sec: i32::try_from(sec).map_err(|_| ProtocolError::BadTime(format!("{secs} s")))?,
        nanosec: nanosec as u32,
    })
}

/// A ROS duration in seconds. Refused: `nanosec` ≥ 10⁹.
pub fn secs_from_duration(d: Duration) -> Result<f64, ProtocolError> {
    if d.nanosec >= 1_000_000_000 {
        return Err(ProtocolError::BadTime(format!(
            "nanosec {} is not below 10⁹",
            d.nanosec
        )));
    }
    Ok(f64::from(d.sec) + f64::from(d.nanosec) * 1e-9)
}

/// Reads one message of the driver's.
pub fn parse_driver_message(text: &str) -> Result<DriverMessage, ProtocolError> {
    serde_json::from_str(text).map_err(|e| ProtocolError::Malformed(e.to_string()))
}

/// Reads one message of our side's (what a driver, or a test peer, receives).
pub fn parse_client_message(text: &str) -> Result<ClientMessage, ProtocolError> {
    serde_json::from_str(text).map_err(|e| ProtocolError::Malformed(e.to_string()))
}

fn tolerances_msg(tolerances: &[JointTolerance]) -> Vec<JointToleranceMsg> {
    tolerances
        .iter()
        .map(|t| JointToleranceMsg {
            name: t.name.clone(),
            position: t.position_rad,
            velocity: t.velocity_rad_s,
            acceleration: t.acceleration_rad_s2,
        })
        .collect()
}

fn tolerances(msgs: &[JointToleranceMsg]) -> Vec<JointTolerance> {
    msgs.iter()
        .map(|t| JointTolerance {
            name: t.name.clone(),
            position_rad: t.position,
            velocity_rad_s: t.velocity,
            acceleration_rad_s2: t.acceleration,
        })
        .collect()
}

/// A trajectory goal as the protocol's goal message.
pub fn goal_message(goal_id: u64, goal: &TrajectoryGoal) -> Result<ClientMessage, ProtocolError> {
    let points = goal
        .trajectory
        .points
        .iter()
        .map(|p| {
            Ok(JointTrajectoryPointMsg {
                positions: p.positions_rad.clone(),
                velocities: p.velocities_rad_s.clone(),
                accelerations: p.accelerations_rad_s2.clone(),
                time_from_start: duration_from_secs(p.time_from_start_s)?,
            })
        })
        .collect::<Result<_, ProtocolError>>()?;
    Ok(ClientMessage::FollowJointTrajectoryGoal {
        goal_id,
        goal: FollowJointTrajectoryGoal {
            trajectory: JointTrajectoryMsg {
                header: Header {
                    stamp: duration_from_secs(goal.start_s)?,
                    frame_id: String::new(),
                },
                joint_names: goal.trajectory.joint_names.clone(),
                points,
            },
            path_tolerance: tolerances_msg(&goal.tolerances.path),
            goal_tolerance: tolerances_msg(&goal.tolerances.goal),
            goal_time_tolerance: duration_from_secs(goal.tolerances.goal_time_tolerance_s)?,
            wismo_force_guard: goal.guard.map(|g| ForceGuardExtension {
                max_force: g.max_force_n,
                max_torque: g.max_torque_nm,
            }),
        },
    })
}

/// The protocol's goal as a trajectory goal (to be validated by the controller that follows
/// it).
pub fn trajectory_goal(msg: &FollowJointTrajectoryGoal) -> Result<TrajectoryGoal, ProtocolError> {
    let points = msg
        .trajectory
        .points
        .iter()
        .map(|p| {
            Ok(TrajectoryPoint {
                positions_rad: p.positions.clone(),
                velocities_rad_s: p.velocities.clone(),
                accelerations_rad_s2: p.accelerations.clone(),
                time_from_start_s: secs_from_duration(p.time_from_start)?,
            })
        })
        .collect::<Result<_, ProtocolError>>()?;
    Ok(TrajectoryGoal {
        trajectory: JointTrajectory {
            joint_names: msg.trajectory.joint_names.clone(),
            points,
        },
        tolerances: Tolerances {
            path: tolerances(&msg.path_tolerance),
            goal: tolerances(&msg.goal_tolerance),
            goal_time_tolerance_s: secs_from_duration(msg.goal_time_tolerance)?,
        },
        guard: msg.wismo_force_guard.map(|g| WrenchGuard {
            max_force_n: g.max_force,
            max_torque_nm: g.max_torque,
        }),
        start_s: secs_from_duration(msg.trajectory.header.stamp)?,
    })
}

/// A wrench as the protocol writes it.
pub fn wrench_msg(w: &Wrench) -> WrenchMsg {
    let v = |a: [f64; 3]| Vector3Msg {
        x: a[0],
        y: a[1],
        z: a[2],
    };
    WrenchMsg {
        force: v(w.force_n),
        torque: v(w.torque_nm),
    }
}

/// The protocol's wrench.
pub fn wrench(m: &WrenchMsg) -> Wrench {
    let a = |v: Vector3Msg| [v.x, v.y, v.z];
    Wrench {
        force_n: a(m.force),
        torque_nm: a(m.torque),
    }
}

/// A gripper command as the protocol writes it.
pub fn gripper_command_msg(c: &GripperCommand) -> GripperCommandMsg {
    GripperCommandMsg {
        position: c.position_m,
        max_effort: c.max_effort_n,
    }
}

/// The protocol's gripper command.
pub fn gripper_command(m: &GripperCommandMsg) -> GripperCommand {
    GripperCommand {
        position_m: m.position,
        max_effort_n: m.max_effort,
    }
}

/// A joint state as the protocol's `joint_state` message (no efforts), stamped with its time.
pub fn joint_state_message(s: &JointState) -> Result<DriverMessage, ProtocolError> {
    Ok(DriverMessage::JointState {
        header: Header {
            stamp: duration_from_secs(s.time_s)?,
            frame_id: String::new(),
        },
        name: s.names.clone(),
        position: s.positions_rad.clone(),
        velocity: s.velocities_rad_s.clone(),
        effort: Vec::new(),
    })
}

/// The joint state of a `joint_state` message; `None` for any other message.
pub fn joint_state(m: &DriverMessage) -> Option<Result<JointState, ProtocolError>> {
    let DriverMessage::JointState {
        header,
        name,
        position,
        velocity,
        ..
    } = m
    else {
        return None;
    };
    Some(secs_from_duration(header.stamp).map(|time_s| JointState {
        time_s,
        names: name.clone(),
        positions_rad: position.clone(),
        velocities_rad_s: velocity.clone(),
    }))
}

/// How a goal ended, as the result's code, words and guard stop.
pub fn result_fields(
    status: &GoalStatus,
) -> Result<(i32, String, Option<GuardStopExtension>), ProtocolError> {
    Ok(match status {
        GoalStatus::Executing | GoalStatus::Succeeded => {
            (ErrorCode::Successful.code(), String::new(), None)
        }
        GoalStatus::GuardStopped(stop) => (
            ErrorCode::Successful.code(),
            "stopped by the force guard".into(),
            Some(GuardStopExtension {
                stamp: duration_from_secs(stop.time_s)?,
                positions: stop.positions_rad.clone(),
                wrench: wrench_msg(&stop.wrench),
            }),
        ),
        GoalStatus::Aborted { code, reason } => (code.code(), reason.clone(), None),
    })
}

/// The goal status of a result's fields.
pub fn result_status(
    error_code: i32,
    error_string: &str,
    guard_stop: Option<&GuardStopExtension>,
) -> Result<GoalStatus, ProtocolError> {
    let code =
        ErrorCode::from_code(error_code).ok_or(ProtocolError::UnknownErrorCode(error_code))?;
    Ok(match (code, guard_stop) {
        (ErrorCode::Successful, Some(stop)) => GoalStatus::GuardStopped(GuardStop {
            time_s: secs_from_duration(stop.stamp)?,
            positions_rad: stop.positions.clone(),
            wrench: wrench(&stop.wrench),
        }),
        (ErrorCode::Successful, None) => GoalStatus::Succeeded,
        (code, _) => GoalStatus::Aborted {
            code,
            reason: error_string.to_owned(),
        },
    })
}

/// One scan of a driver's perception: its time and the boxes seen, by id (sorted), as
/// axis-aligned boxes in the base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectedScan {
    /// The controller's clock at the scan, seconds.
    pub time_s: f64,
    /// The boxes, sorted by id.
    pub boxes: Vec<(String, RadarBox)>,
}

/// The scan of a `wismo_detected_boxes` message; `None` for any other message.
pub fn detected_boxes(m: &DriverMessage) -> Option<Result<DetectedScan, ProtocolError>> {
    let DriverMessage::WismoDetectedBoxes { header, boxes } = m else {
        return None;
    };
    Some(detected_scan(header, boxes))
}

fn detected_scan(header: &Header, boxes: &[DetectedBoxMsg]) -> Result<DetectedScan, ProtocolError> {
    let time_s = secs_from_duration(header.stamp)?;
    let mut out = Vec::with_capacity(boxes.len());
    for b in boxes {
        let finite = b
            .centre_m
            .iter()
            .chain(&b.half_extents_m)
            .all(|x| x.is_finite());
        if !finite || b.half_extents_m.iter().any(|h| *h < 0.0) {
            return Err(ProtocolError::BadDetection(format!(
                "`{}`: centre {:?} m, half-extents {:?} m (finite, half-extents ≥ 0)",
                b.id, b.centre_m, b.half_extents_m
            )));
        }
        let c = Point3::from(b.centre_m);
        let h = wismo_robot::Vec3::from(b.half_extents_m);
        out.push((
            b.id.clone(),
            RadarBox {
                min_m: c - h,
                max_m: c + h,
            },
        ));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    if let Some(w) = out.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(ProtocolError::BadDetection(format!(
            "`{}` twice in one scan",
            w[0].0
        )));
    }
    Ok(DetectedScan { time_s, boxes: out })
}
