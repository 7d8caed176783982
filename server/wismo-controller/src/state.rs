//! What a controller reports: joint state, the wrist wrench, the jaws, feedback of the goal
//! under way and how it ended.

use crate::error::{ControllerError, ErrorCode};

/// The arm's joints at one instant (ROS 2 `sensor_msgs/JointState`; effort left out).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// The controller's clock, seconds.
    pub time_s: f64,
    /// The joints, in the controller's order.
    pub names: Vec<String>,
    /// Positions, radians.
    pub positions_rad: Vec<f64>,
    /// Velocities, rad/s.
    pub velocities_rad_s: Vec<f64>,
}

/// Force and torque at the wrist (ROS 2 `geometry_msgs/Wrench`): the force the environment
/// exerts on the hand, in the robot's base frame, and its torque about the tool point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force, newtons, base frame.
    pub force_n: [f64; 3],
    /// Torque about the tool point, newton-metres, base frame.
    pub torque_nm: [f64; 3],
}

impl Wrench {
    /// The force's magnitude, newtons.
    pub fn force_norm_n(&self) -> f64 {
        norm(&self.force_n)
    }

    /// The torque's magnitude, newton-metres.
    pub fn torque_norm_nm(&self) -> f64 {
        norm(&self.torque_nm)
    }
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A gripper command (ROS 2 `control_msgs/GripperCommand`): move the jaws to `position_m`
/// apart, squeezing with at most `max_effort_n`. Closing onto an object stops at it and holds
/// it with that force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperCommand {
    /// The jaw opening asked for, metres (0: closed).
    pub position_m: f64,
    /// The most force the jaws squeeze with, newtons.
    pub max_effort_n: f64,
}

impl GripperCommand {
    /// Refuses a command no gripper can follow: a position or force limit that is not a
    /// finite number ≥ 0.
    pub fn check(&self) -> Result<(), ControllerError> {
        if !(self.position_m.is_finite() && self.max_effort_n.is_finite())
            || self.position_m < 0.0
            || self.max_effort_n < 0.0
        {
            return Err(ControllerError::InvalidGripperCommand(
                "position and max_effort must be finite numbers ≥ 0".into(),
            ));
        }
        Ok(())
    }
}

/// The jaws as they are, and how the last gripper command ended (ROS 2
/// `control_msgs/GripperCommand` result: `position`, `effort`, `stalled`, `reached_goal`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GripperState {
    /// Jaw opening, metres.
    pub width_m: f64,
    /// The force the jaws squeeze with, newtons.
    pub force_n: f64,
    /// The jaws stopped before the commanded opening (on an object).
    pub stalled: bool,
    /// The jaws reached the commanded opening.
    pub reached_goal: bool,
}

/// Where a guard stopped the arm.
#[derive(Clone, Debug, PartialEq)]
pub struct GuardStop {
    /// The controller's clock at the stop, seconds.
    pub time_s: f64,
    /// The joints where the arm stopped, in the trajectory's order, radians.
    pub positions_rad: Vec<f64>,
    /// The wrench that tripped the guard.
    pub wrench: Wrench,
}

/// The state of a trajectory goal.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalStatus {
    /// Still moving.
    Executing,
    /// The last point was reached (within the goal tolerances).
    Succeeded,
    /// The guard tripped: the arm stands where it stopped.
    GuardStopped(GuardStop),
    /// The goal was aborted: the arm stands still.
    Aborted {
        /// The result code.
        code: ErrorCode,
        /// The controller's words.
        reason: String,
    },
}

impl GoalStatus {
    /// Whether the goal is over (anything but [`GoalStatus::Executing`]).
    pub fn is_final(&self) -> bool {
        !matches!(self, GoalStatus::Executing)
    }
}

/// One control cycle of the goal under way (ROS 2 `FollowJointTrajectory` feedback, with the
/// wrench and the goal's status).
#[derive(Clone, Debug, PartialEq)]
pub struct Feedback {
    /// The goal's own time of this cycle, seconds after it started.
    pub time_from_start_s: f64,
    /// The joints as they are.
    pub actual: JointState,
    /// Where the trajectory wanted them, in the trajectory's order, radians.
    pub desired_positions_rad: Vec<f64>,
    /// The wrist wrench at this cycle.
    pub wrench: Wrench,
    /// The goal's state after this cycle.
    pub status: GoalStatus,
}
