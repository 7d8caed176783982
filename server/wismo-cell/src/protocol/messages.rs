//! The driver protocol's messages: every JSON object either side sends, tagged by `type`.
//! Field names and units are ROS 2's (SI units, radians, `builtin_interfaces/Duration` and
//! `Time` as `sec` + `nanosec`); ours are prefixed `wismo_`.

use serde::{Deserialize, Serialize};

/// The protocol's name, sent in the handshake.
pub const PROTOCOL_NAME: &str = "wismo-driver";

/// The protocol's version: a peer speaking another is refused at the handshake.
pub const PROTOCOL_VERSION: u32 = 1;

/// A time or duration as ROS 2 writes it (`builtin_interfaces/Duration`, `Time`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, 0 ≤ nanosec < 10⁹.
    pub nanosec: u32,
}

/// A message header (`std_msgs/Header`): the sender's clock and the frame values are in.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// The controller's clock when the values were taken.
    pub stamp: Duration,
    /// The frame (`base_link` for a wrench in the robot's base frame).
    pub frame_id: String,
}

/// One trajectory point (`trajectory_msgs/JointTrajectoryPoint`; `effort` left out).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointTrajectoryPointMsg {
    /// Radians (metres for a prismatic joint).
    pub positions: Vec<f64>,
    /// rad/s; empty when not given.
    #[serde(default)]
    pub velocities: Vec<f64>,
    /// rad/s²; empty when not given.
    #[serde(default)]
    pub accelerations: Vec<f64>,
    /// When, after the goal's start.
    pub time_from_start: Duration,
}

/// A joint trajectory (`trajectory_msgs/JointTrajectory`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointTrajectoryMsg {
    /// Its header (a zero stamp: start now).
    #[serde(default)]
    pub header: Header,
    /// The joints, in the points' order.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPointMsg>,
}

/// A tolerance on one joint (`control_msgs/JointTolerance`): 0 the controller's default,
/// negative none.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointToleranceMsg {
    /// The joint.
    pub name: String,
    /// Radians.
    pub position: f64,
    /// rad/s.
    pub velocity: f64,
    /// rad/s².
    pub acceleration: f64,
}

/// The force guard, our extension of the `FollowJointTrajectory` goal: stop the arm as soon as
/// the wrist force (or torque) magnitude reaches the limit, and report where in the result's
/// `wismo_guard_stop`. A controller that cannot guard must refuse such a goal
/// (`INVALID_GOAL`); our side also cancels the goal itself from the streamed wrench.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceGuardExtension {
    /// Newtons.
    pub max_force: f64,
    /// Newton-metres; absent: force only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_torque: Option<f64>,
}

/// The goal of `control_msgs/action/FollowJointTrajectory` (the multi-DOF and component
/// fields left out), with the force guard extension.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowJointTrajectoryGoal {
    /// The trajectory.
    pub trajectory: JointTrajectoryMsg,
    /// Tolerances along the way.
    #[serde(default)]
    pub path_tolerance: Vec<JointToleranceMsg>,
    /// Tolerances at the end.
    #[serde(default)]
    pub goal_tolerance: Vec<JointToleranceMsg>,
    /// Time allowed past the last point to come within the goal tolerance.
    #[serde(default)]
    pub goal_time_tolerance: Duration,
    /// Extension: the force guard, if the motion is guarded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wismo_force_guard: Option<ForceGuardExtension>,
}

/// A 3-vector (`geometry_msgs/Vector3`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vector3Msg {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// A wrench (`geometry_msgs/Wrench`): newtons and newton-metres, torque about the tool point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchMsg {
    /// Force, N.
    pub force: Vector3Msg,
    /// Torque, N·m.
    pub torque: Vector3Msg,
}

/// The gripper command (`control_msgs/GripperCommand`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperCommandMsg {
    /// Jaw opening, metres.
    pub position: f64,
    /// Most squeezing force, newtons.
    pub max_effort: f64,
}

/// Where the guard stopped the arm: our extension of the `FollowJointTrajectory` result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuardStopExtension {
    /// The controller's clock at the stop.
    pub stamp: Duration,
    /// The joints where the arm stopped, in the goal's joint order, radians.
    pub positions: Vec<f64>,
    /// The wrench that tripped the guard.
    pub wrench: WrenchMsg,
}

/// One box a driver perceives on the table (our extension, after `vision_msgs/Detection3D`
/// with an axis-aligned bounding box): its track's id, centre and half-extents in the robot's
/// base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectedBoxMsg {
    /// The driver's name for the track: the same body keeps the same id from scan to scan.
    pub id: String,
    /// The box's centre, metres.
    pub centre_m: [f64; 3],
    /// Half its edge lengths along x, y and z, metres (each ≥ 0).
    pub half_extents_m: [f64; 3],
}

/// What our side (the action level) sends to the driver.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// The first message: who we are and the protocol version we speak.
    Hello {
        /// [`PROTOCOL_NAME`].
        protocol: String,
        /// [`PROTOCOL_VERSION`].
        version: u32,
        /// Our software, for the driver's log.
        client: String,
    },
    /// Follow a trajectory (replacing the goal under way, as ROS 2's joint trajectory
    /// controller does).
    FollowJointTrajectoryGoal {
        /// Our number for the goal, echoed in its feedback and result.
        goal_id: u64,
        /// The goal.
        goal: FollowJointTrajectoryGoal,
    },
    /// Cancel a goal: the arm stops where it is.
    CancelGoal {
        /// The goal.
        goal_id: u64,
    },
    /// Move the jaws (`control_msgs/action/GripperCommand` goal).
    GripperCommandGoal {
        /// Our number for the command.
        goal_id: u64,
        /// The command.
        command: GripperCommandMsg,
    },
    /// Stop everything now (a struct variant, so that stray fields are refused as elsewhere).
    Stop {},
    /// We are alive; `seq` counts up from 1.
    Heartbeat {
        /// The heartbeat's number.
        seq: u64,
    },
}

/// What the driver sends to our side.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum DriverMessage {
    /// The answer to `hello` in the same version: the joints the driver drives and how often
    /// both sides send heartbeats.
    Welcome {
        /// [`PROTOCOL_NAME`].
        protocol: String,
        /// The version, equal to ours.
        version: u32,
        /// The joints the driver drives, in its order.
        joint_names: Vec<String>,
        /// Each side sends a heartbeat at least this often; three missed end the session.
        heartbeat_period: Duration,
        /// Extension: the jaw joints among those `joint_state` streams (each the jaw's travel
        /// from the centre, metres; the opening is their sum), absent if it streams none.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        wismo_jaw_joints: Vec<String>,
    },
    /// The answer to `hello` in another version (the link then closes).
    VersionMismatch {
        /// The versions the driver speaks.
        supported: Vec<u32>,
        /// Its words.
        reason: String,
    },
    /// A goal was accepted (trajectory or gripper).
    GoalAccepted {
        /// The goal.
        goal_id: u64,
    },
    /// A goal was refused before anything moved; `error_code` as in the result.
    GoalRejected {
        /// The goal.
        goal_id: u64,
        /// `FollowJointTrajectory` result code (-1 invalid goal, -2 invalid joints, …).
        error_code: i32,
        /// The driver's words.
        error_string: String,
    },
    /// One control cycle of a trajectory goal (`FollowJointTrajectory` feedback).
    FollowJointTrajectoryFeedback {
        /// The goal.
        goal_id: u64,
        /// The controller's clock.
        header: Header,
        /// The joints of `desired`, `actual` and `error`.
        joint_names: Vec<String>,
        /// Where the trajectory wants them now.
        desired: JointTrajectoryPointMsg,
        /// Where they are.
        actual: JointTrajectoryPointMsg,
        /// `actual` − `desired`.
        error: JointTrajectoryPointMsg,
    },
    /// How a trajectory goal ended (`FollowJointTrajectory` result).
    FollowJointTrajectoryResult {
        /// The goal.
        goal_id: u64,
        /// 0 successful, -1 invalid goal, -2 invalid joints, -3 old header timestamp, -4 path
        /// tolerance violated, -5 goal tolerance violated.
        error_code: i32,
        /// The driver's words.
        error_string: String,
        /// Extension: where the force guard stopped the arm (then `error_code` is 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        wismo_guard_stop: Option<GuardStopExtension>,
    },
    /// How a gripper command ended (`control_msgs/action/GripperCommand` result).
    GripperCommandResult {
        /// The command.
        goal_id: u64,
        /// Jaw opening, metres.
        position: f64,
        /// Squeezing force, newtons.
        effort: f64,
        /// The jaws stopped on an object.
        stalled: bool,
        /// The jaws reached the position asked for.
        reached_goal: bool,
    },
    /// The joints (`sensor_msgs/JointState`), streamed at the control rate.
    JointState {
        /// The controller's clock.
        header: Header,
        /// The joints.
        name: Vec<String>,
        /// Radians.
        position: Vec<f64>,
        /// rad/s.
        velocity: Vec<f64>,
        /// N·m; may be empty.
        #[serde(default)]
        effort: Vec<f64>,
    },
    /// The wrist wrench (`geometry_msgs/WrenchStamped`), streamed at the control rate.
    WrenchStamped {
        /// The controller's clock and the frame (`base_link`).
        header: Header,
        /// The wrench.
        wrench: WrenchMsg,
    },
    /// Extension: one scan of the driver's perception of the table (a detected-objects
    /// topic), every box it sees at the scan's stamp; an empty list: nothing seen. A driver
    /// without perception never sends it.
    WismoDetectedBoxes {
        /// The controller's clock at the scan and the frame (`base_link`).
        header: Header,
        /// The boxes seen, at most one per id.
        boxes: Vec<DetectedBoxMsg>,
    },
    /// The driver is alive; `seq` counts up from 1.
    Heartbeat {
        /// The heartbeat's number.
        seq: u64,
    },
    /// The driver could not read a message, or reports a fault; the link stays up unless it
    /// closes it.
    Error {
        /// Its words.
        message: String,
    },
}
