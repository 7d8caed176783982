//! The controller calls of [`DriverClient`], each answered from the driver's messages in the
//! order they come.

use std::time::Instant;

use wismo_controller::{
    Clock, Controller, ControllerError, Feedback, ForceTorqueSensor, GoalStatus, Gripper,
    GripperCommand, GripperState, JointState, JointTrajectory, JointTrajectoryClient, Tolerances,
    TrajectoryGoal, TrajectoryPoint, Wrench,
};

use super::super::convert::{gripper_command_msg, secs_from_duration};
use super::super::link::kind_of;
use super::super::messages::{ClientMessage, DriverMessage};
use super::{DriverClient, goal_of};

impl JointTrajectoryClient for DriverClient {
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    fn joint_state(&self) -> Result<JointState, ControllerError> {
        Ok(self.state.clone())
    }

    fn send_goal(&mut self, goal: TrajectoryGoal) -> Result<(), ControllerError> {
        self.start_goal(goal)
    }

    fn next_feedback(&mut self) -> Result<Feedback, ControllerError> {
        let Some(id) = self.goal.as_ref().map(|g| g.id) else {
            return Err(ControllerError::NoGoal);
        };
        loop {
            let deadline = Instant::now() + self.options.feedback_timeout;
            let m = match self.recv(deadline, &format!("feedback of goal {id}")) {
                Ok(m) => m,
                Err(e @ ControllerError::Timeout { .. }) => {
                    // Late feedback: the arm is stopped, the goal is over.
                    let _ = self.send(&ClientMessage::Stop {});
                    if let Some(g) = self.goal.take() {
                        self.finished.push(g.id);
                    }
                    return Err(e);
                }
                Err(e) => return Err(e),
            };
            let was_wrench = matches!(m, DriverMessage::WrenchStamped { .. });
            let Some(m) = self.absorb_sensor(m)? else {
                if was_wrench {
                    self.check_goal(None, None)?;
                }
                continue;
            };
            match m {
                DriverMessage::FollowJointTrajectoryFeedback {
                    goal_id,
                    header,
                    joint_names,
                    desired,
                    actual,
                    ..
                } if goal_id == id => {
                    let (Ok(stamp_s), Ok(t)) = (
                        secs_from_duration(header.stamp),
                        secs_from_duration(desired.time_from_start),
                    ) else {
                        return Err(self.fault(format!("feedback of goal {id} with a bad time")));
                    };
                    return self.take_feedback(
                        stamp_s,
                        &joint_names,
                        &desired.positions,
                        &actual.positions,
                        t,
                    );
                }
                DriverMessage::FollowJointTrajectoryResult {
                    goal_id,
                    error_code,
                    error_string,
                    wismo_guard_stop,
                } if goal_id == id => {
                    return self.take_result(error_code, &error_string, wismo_guard_stop.as_ref());
                }
                other => {
                    let about = goal_of(&other);
                    if about.is_some_and(|g| self.finished.contains(&g)) {
                        continue;
                    }
                    return Err(self.fault(format!(
                        "out-of-order message: {}{} while goal {id} is under way",
                        kind_of(&other),
                        about.map(|g| format!(" of goal {g}")).unwrap_or_default()
                    )));
                }
            }
        }
    }

    fn cancel(&mut self) -> Result<JointState, ControllerError> {
        let Some(id) = self.goal.as_ref().map(|g| g.id) else {
            return Ok(self.state.clone());
        };
        self.send(&ClientMessage::CancelGoal { goal_id: id })?;
        let deadline = Instant::now() + self.options.answer_timeout;
        loop {
            let m = self.recv(deadline, &format!("the result of cancelled goal {id}"))?;
            let Some(m) = self.absorb_sensor(m)? else {
                continue;
            };
            match m {
                DriverMessage::FollowJointTrajectoryResult { goal_id, .. } if goal_id == id => {
                    self.goal = None;
                    self.finished.push(id);
                    return Ok(self.state.clone());
                }
                DriverMessage::FollowJointTrajectoryFeedback { goal_id, .. } if goal_id == id => {}
                other => self.absorb_between_goals(other)?,
            }
        }
    }
}

impl Gripper for DriverClient {
    fn gripper_state(&self) -> Result<GripperState, ControllerError> {
        Ok(self.gripper)
    }

    fn command_gripper(
        &mut self,
        command: GripperCommand,
    ) -> Result<GripperState, ControllerError> {
        command.check()?;
        self.ensure_link()?;
        if self.goal.is_some() {
            self.cancel()?;
        }
        let id = self.next_id;
        self.next_id += 1;
        self.send(&ClientMessage::GripperCommandGoal {
            goal_id: id,
            command: gripper_command_msg(&command),
        })?;
        let deadline = Instant::now() + self.options.answer_timeout;
        loop {
            let m = self.recv(deadline, &format!("the result of gripper command {id}"))?;
            let Some(m) = self.absorb_sensor(m)? else {
                continue;
            };
            match m {
                DriverMessage::GoalAccepted { goal_id } if goal_id == id => {}
                DriverMessage::GoalRejected {
                    goal_id,
                    error_string,
                    ..
                } if goal_id == id => {
                    self.finished.push(id);
                    return Err(ControllerError::InvalidGripperCommand(error_string));
                }
                DriverMessage::GripperCommandResult {
                    goal_id,
                    position,
                    effort,
                    stalled,
                    reached_goal,
                } if goal_id == id => {
                    if !(position.is_finite() && effort.is_finite()) {
                        return Err(self.fault(
                            "gripper_command_result with a value that is not finite".into(),
                        ));
                    }
                    self.finished.push(id);
                    self.gripper = GripperState {
                        width_m: position,
                        force_n: effort,
                        stalled,
                        reached_goal,
                    };
                    return Ok(self.gripper);
                }
                other => self.absorb_between_goals(other)?,
            }
        }
    }
}

impl ForceTorqueSensor for DriverClient {
    fn wrench(&self) -> Result<Wrench, ControllerError> {
        Ok(self.wrench)
    }
}

impl Clock for DriverClient {
    fn time_s(&self) -> f64 {
        self.state.time_s
    }

    /// The driver's clock runs on its own, at the rate observed from its feedback stamps
    /// against the wall clock.
    fn clock_kind(&self) -> wismo_controller::ClockKind {
        self.observed_clock()
    }

    /// The arm holds where it stands for `duration_s` of the driver's time: a goal of two
    /// points at the current joints, so that a simulator lets its time pass as a real arm does.
    fn wait(&mut self, duration_s: f64) -> Result<(), ControllerError> {
        if !(duration_s.is_finite() && duration_s >= 0.0) {
            return Err(ControllerError::InvalidGoal(
                "a wait must be a finite time ≥ 0".into(),
            ));
        }
        if duration_s == 0.0 {
            return Ok(());
        }
        self.ensure_link()?;
        let q = self.state.positions_rad.clone();
        let point = |t: f64| TrajectoryPoint {
            positions_rad: q.clone(),
            velocities_rad_s: vec![0.0; q.len()],
            accelerations_rad_s2: Vec::new(),
            time_from_start_s: t,
        };
        self.start_goal(TrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: self.joint_names.clone(),
                points: vec![point(0.0), point(duration_s)],
            },
            tolerances: Tolerances::default(),
            guard: None,
            start_s: 0.0,
        })?;
        loop {
            let f = self.next_feedback()?;
            match f.status {
                GoalStatus::Executing => {}
                GoalStatus::Succeeded | GoalStatus::GuardStopped(_) => return Ok(()),
                GoalStatus::Aborted { code, reason } => {
                    return Err(ControllerError::Fault(format!(
                        "holding still failed (code {}): {reason}",
                        code.code()
                    )));
                }
            }
        }
    }
}

impl Controller for DriverClient {
    fn stop(&mut self) -> Result<(), ControllerError> {
        if let Some(g) = self.goal.take() {
            self.finished.push(g.id);
        }
        match &self.link {
            Some(link) => link.send(&ClientMessage::Stop {}),
            None => Ok(()),
        }
    }
}

/// A driver's only sensor of the cell's besides the arm's is its perception of the table
/// (`wismo_detected_boxes`), tracked as the radar; elsewhere the action level answers from its
/// model where the cell cannot tell.
impl crate::level::Peripherals for DriverClient {
    fn radar_scan(&mut self) -> Option<wismo_action::RadarReport> {
        self.take_radar_report()
    }
}
