//! The driver protocol's client side: the messages our action level and an external
//! controller (a ROS 2 node, a vendor bridge, another simulator) exchange over a WebSocket,
//! as JSON whose fields mirror ROS 2's `control_msgs/action/FollowJointTrajectory`,
//! `sensor_msgs/JointState`, `geometry_msgs/WrenchStamped` and
//! `control_msgs/action/GripperCommand`, so that a bridge maps them one to one; plus a version
//! handshake, a heartbeat and the force guard as a documented extension field
//! (`wismo_force_guard`). `PROTOCOL.md` at the repository root documents every message.
//!
//! This module is, beside the server's `wire/`, the one place that defines JSON types: the
//! protocol's, converted to and from `wismo-controller`'s values at this boundary only.

mod client;
mod clock;
mod convert;
mod link;
mod messages;
mod scene;

pub use client::{ClientOptions, DriverClient};
pub use link::MISSED_HEARTBEATS;
pub use scene::{
    CellScene, SceneBody, SceneHole, SceneObstacle, SceneRobot, SceneShape, cell_scene,
};

pub use convert::{
    DetectedScan, ProtocolError, detected_boxes, duration_from_secs, goal_message, gripper_command,
    gripper_command_msg, joint_state, joint_state_message, parse_client_message,
    parse_driver_message, result_fields, result_status, secs_from_duration, trajectory_goal,
    wrench, wrench_msg,
};
pub use messages::{
    ClientMessage, DetectedBoxMsg, DriverMessage, Duration, FollowJointTrajectoryGoal,
    ForceGuardExtension, GripperCommandMsg, GuardStopExtension, Header, JointToleranceMsg,
    JointTrajectoryMsg, JointTrajectoryPointMsg, PROTOCOL_NAME, PROTOCOL_VERSION, Vector3Msg,
    WrenchMsg,
};
