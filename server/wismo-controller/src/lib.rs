//! The robot controller interface: follow a timed joint trajectory with tolerances and a force guard, command the gripper, read joint state, wrist force/torque, jaw state and time, stop.
//!
//! This is what a robot controller offers and nothing of the workbench above it — no c-space,
//! no objects, no rules — in the manner of openrr's `arci`: one trait per capability
//! ([`JointTrajectoryClient`], [`Gripper`], [`ForceTorqueSensor`], [`Clock`]) and
//! [`Controller`], which a whole arm with a gripper and a wrist sensor implements. The cell's
//! action level plans every motion on our side and hands the controller timed joint
//! trajectories; the in-process kinematic simulator is one implementation, a driver for a
//! real arm (or another simulator) would be another.
//!
//! # Concepts
//!
//! - **Trajectory goal** ([`TrajectoryGoal`]): joint names, points with positions, velocities,
//!   accelerations and `time_from_start` (the fields of ROS 2's
//!   `control_msgs/FollowJointTrajectory`), path and goal tolerances and the goal-time
//!   tolerance, and an optional [`WrenchGuard`]: stop as soon as the wrist force or torque
//!   reaches a limit and report where. Sending a goal while another runs replaces it from the
//!   arm's current state (or, stamped ahead, from the stamp on), as ROS 2's joint trajectory
//!   controller does.
//! - **Feedback** ([`Feedback`]): one control cycle of the goal under way — the actual joint
//!   state, the desired positions, the wrench — with the goal's [`GoalStatus`]: executing,
//!   succeeded, stopped by the guard ([`GuardStop`]), or aborted with an [`ErrorCode`].
//! - **Gripper** ([`GripperCommand`]: jaw width and force limit, as ROS 2's
//!   `control_msgs/GripperCommand` `position`/`max_effort`; [`GripperState`]).
//! - **Readings**: [`JointState`] (names, positions, velocities), [`Wrench`] (force and torque
//!   at the wrist), the jaws, and the controller's own clock, with how it moves while the
//!   caller computes ([`ClockKind`]: stepped by the caller, or free-running at an observed
//!   rate).
//! - **Start time** ([`TrajectoryGoal::start_s`], ROS 2's `trajectory.header.stamp`): when a
//!   goal starts on the controller's clock, 0 for now. A replacement stamped ahead leaves the
//!   goal under way running until then, so a caller that replans while a free-running arm
//!   moves on splices its new path in where the arm will be, not where it was.
//!
//! # Invariants
//!
//! - Architecture invariant: depends on `thiserror` only. No geometry crate, no async runtime,
//!   nothing of ours; `tests/layers.rs` checks it from `cargo metadata`.
//! - Units are in the names (`_rad`, `_rad_s`, `_m`, `_n`, `_nm`, `_s`); positions follow the
//!   order of [`JointTrajectory::joint_names`], never an implied one.
//! - Every method answers an error as a value ([`ControllerError`]); none panics on bad input.

mod error;
mod state;
mod traits;
mod trajectory;

pub use error::{ControllerError, ErrorCode};
pub use state::{
    Feedback, GoalStatus, GripperCommand, GripperState, GuardStop, JointState, Wrench,
};
pub use traits::{Clock, ClockKind, Controller, ForceTorqueSensor, Gripper, JointTrajectoryClient};
pub use trajectory::{
    JointTolerance, JointTrajectory, Tolerances, TrajectoryGoal, TrajectoryPoint, WrenchGuard,
};
