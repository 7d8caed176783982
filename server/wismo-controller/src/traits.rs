//! The controller's capabilities, one trait each (openrr's `arci`), and [`Controller`], the
//! whole arm.
//!
//! Calls are synchronous: [`JointTrajectoryClient::next_feedback`] blocks until the next control
//! cycle, so the caller watches every cycle of a motion (for replanning or its own guard) and
//! can replace or cancel the goal between two. A simulator advances its clock there; a driver
//! waits for the arm's next message.

use crate::error::ControllerError;
use crate::state::{Feedback, GripperCommand, GripperState, JointState, Wrench};
use crate::trajectory::TrajectoryGoal;

/// Follows joint trajectories.
pub trait JointTrajectoryClient {
    /// The joints this controller drives, in its order.
    fn joint_names(&self) -> Vec<String>;

    /// The joints as they are now.
    fn joint_state(&self) -> Result<JointState, ControllerError>;

    /// Starts following `goal` from the arm's current state, replacing any goal under way
    /// (the arm does not stop in between). A point at `time_from_start` 0 is where the arm
    /// stands. Refused, with the arm unaffected, if the goal does not validate.
    ///
    /// A goal stamped ahead ([`TrajectoryGoal::start_s`]) is taken now and starts at its
    /// stamp: until then the goal it replaces runs on (feedback before the stamp is that
    /// motion's, reported at `time_from_start` 0 of the new goal by a driver), and its point
    /// at `time_from_start` 0 is where that motion has the arm at the stamp. A stamp that has
    /// passed is refused with [`ControllerError::StartPassed`], the goal under way going on.
    fn send_goal(&mut self, goal: TrajectoryGoal) -> Result<(), ControllerError>;

    /// Waits for the next control cycle of the goal under way and reports it; the cycle whose
    /// status is final ends the goal. [`ControllerError::NoGoal`] without a goal.
    fn next_feedback(&mut self) -> Result<Feedback, ControllerError>;

    /// Cancels the goal under way (if any): the arm stops where it is.
    fn cancel(&mut self) -> Result<JointState, ControllerError>;
}

/// A parallel-jaw gripper.
pub trait Gripper {
    /// The jaws as they are, and how the last command ended.
    fn gripper_state(&self) -> Result<GripperState, ControllerError>;

    /// Moves the jaws and waits until they stand (at the opening, or stalled on an object).
    fn command_gripper(&mut self, command: GripperCommand)
    -> Result<GripperState, ControllerError>;
}

/// A force/torque sensor at the wrist.
pub trait ForceTorqueSensor {
    /// The wrench now.
    fn wrench(&self) -> Result<Wrench, ControllerError>;
}

/// How a controller's clock moves while its caller is busy (planning, say): what a goal sent
/// to replace the one under way must allow for, since the arm goes on until the new goal
/// reaches the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClockKind {
    /// The clock moves only when the caller asks for the next feedback or waits: while the
    /// caller computes, no time passes and the arm stands where the last feedback has it (a
    /// stepped simulator).
    Stepped,
    /// The clock runs on its own (a real arm, a simulator on its own clock), as observed by
    /// the caller's side.
    FreeRunning {
        /// Controller seconds per wall-clock second (1 for a real arm; a simulator running
        /// as fast as it can, more), as observed from feedback stamps against the wall clock.
        rate: f64,
        /// The controller's time now, seconds, as estimated (it may be ahead of the latest
        /// feedback the caller has read).
        now_s: f64,
        /// A typical recent round trip of a goal to the controller and its acceptance back
        /// (the median of the latest), wall-clock seconds.
        round_trip_s: f64,
    },
}

/// The controller's clock.
pub trait Clock {
    /// The controller's time, seconds (simulated time for a simulator).
    fn time_s(&self) -> f64;

    /// Lets `duration_s` pass with the arm standing still (a sensor reading's or a camera's
    /// time).
    fn wait(&mut self, duration_s: f64) -> Result<(), ControllerError>;

    /// How the clock moves while the caller is busy. A controller that says nothing is
    /// [`ClockKind::Stepped`].
    fn clock_kind(&self) -> ClockKind {
        ClockKind::Stepped
    }
}

/// A robot controller: an arm following trajectories, a gripper, a wrist sensor and a clock.
pub trait Controller: JointTrajectoryClient + Gripper + ForceTorqueSensor + Clock {
    /// Stops everything now: the goal under way is cancelled and the arm holds where it is.
    fn stop(&mut self) -> Result<(), ControllerError> {
        self.cancel().map(|_| ())
    }
}
