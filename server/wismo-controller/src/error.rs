//! The controller's errors, and the result codes of a trajectory goal (ROS 2
//! `FollowJointTrajectory` result `error_code`).

/// Why a goal ended other than successfully: ROS 2's `FollowJointTrajectory` result codes,
/// with their numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorCode {
    /// `SUCCESSFUL` (0).
    Successful,
    /// `INVALID_GOAL` (-1): the goal is malformed.
    InvalidGoal,
    /// `INVALID_JOINTS` (-2): the goal names joints the controller does not drive.
    InvalidJoints,
    /// `OLD_HEADER_TIMESTAMP` (-3): the goal's start time has passed.
    OldHeaderTimestamp,
    /// `PATH_TOLERANCE_VIOLATED` (-4): the arm left a path tolerance.
    PathToleranceViolated,
    /// `GOAL_TOLERANCE_VIOLATED` (-5): the arm did not reach the goal tolerance in time.
    GoalToleranceViolated,
}

impl ErrorCode {
    /// The ROS 2 number of the code.
    pub fn code(self) -> i32 {
        match self {
            ErrorCode::Successful => 0,
            ErrorCode::InvalidGoal => -1,
            ErrorCode::InvalidJoints => -2,
            ErrorCode::OldHeaderTimestamp => -3,
            ErrorCode::PathToleranceViolated => -4,
            ErrorCode::GoalToleranceViolated => -5,
        }
    }

    /// The code of a ROS 2 number, if it is one.
    pub fn from_code(code: i32) -> Option<ErrorCode> {
        [
            ErrorCode::Successful,
            ErrorCode::InvalidGoal,
            ErrorCode::InvalidJoints,
            ErrorCode::OldHeaderTimestamp,
            ErrorCode::PathToleranceViolated,
            ErrorCode::GoalToleranceViolated,
        ]
        .into_iter()
        .find(|c| c.code() == code)
    }
}

/// An error a controller answers with.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The goal is malformed (no points, times not increasing, values not finite, …).
    #[error("invalid goal: {0}")]
    InvalidGoal(String),
    /// The goal names joints the controller does not drive, or names one twice.
    #[error("invalid joints: {0}")]
    InvalidJoints(String),
    /// Feedback was asked for with no goal under way.
    #[error("no trajectory goal is under way")]
    NoGoal,
    /// A gripper command is malformed.
    #[error("invalid gripper command: {0}")]
    InvalidGripperCommand(String),
    /// The link to the controller is lost or broken.
    #[error("the controller's link is lost: {0}")]
    Disconnected(String),
    /// The controller did not answer in time.
    #[error("the controller did not answer within {timeout_s} s: {what}")]
    Timeout {
        /// What was waited for.
        what: String,
        /// How long, seconds.
        timeout_s: f64,
    },
    /// The goal's start time (`header.stamp`) had passed when the controller got it; the goal
    /// under way, if any, goes on. Sent again with a later start, it may be taken.
    #[error(
        "the goal was to start at {start_s:.3} s, but the controller's clock was at {now_s:.3} s"
    )]
    StartPassed {
        /// The goal's start, controller seconds.
        start_s: f64,
        /// The controller's time when it got the goal (as far as the caller knows it).
        now_s: f64,
    },
    /// The controller itself reports a fault (drives off, emergency stop, …).
    #[error("the controller reports a fault: {0}")]
    Fault(String),
    /// The controller broke the protocol it is spoken to in: a malformed or out-of-order
    /// message, another protocol version.
    #[error("the controller broke the protocol: {0}")]
    Protocol(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_ros_numbers_both_ways() {
        for n in -5..=0 {
            assert_eq!(ErrorCode::from_code(n).map(ErrorCode::code), Some(n));
        }
        assert_eq!(ErrorCode::from_code(-6), None);
        assert_eq!(ErrorCode::PathToleranceViolated.code(), -4);
    }
}
