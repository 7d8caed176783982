//! Planned joint trajectories become the controller's goals, and goals are followed: every
//! control cycle recorded in the action's motion and shown to the tap.

use wismo_action::ActionState;
use wismo_controller::{
    Controller, ControllerError, GoalStatus, GuardStop, JointTolerance, JointTrajectory,
    Tolerances, TrajectoryGoal, TrajectoryPoint, WrenchGuard,
};
use wismo_robot::Joints;

use super::{ControlledCell, MotionProgress, Peripherals};

/// How far the arm may lag its trajectory before the controller aborts the goal, radians: a
/// follower that falls a few degrees behind at 100 Hz is not following.
const PATH_TOLERANCE_RAD: f64 = 0.05;

/// A planned trajectory sampled in equal steps of at most `control_s` (no sliver at the end),
/// from time 0 (where the arm stands) to its end: the points the controller is to pass.
pub(super) fn control_points(
    traj: &wismo_cspace::JointTrajectory,
    control_s: f64,
) -> Vec<(f64, Joints)> {
    let duration = traj.duration_s();
    let dt = duration / (duration / control_s - 1e-9).ceil().max(1.0);
    let mut points = vec![(0.0, traj.sample(0.0))];
    let mut t = 0.0;
    while t < duration - 1e-9 {
        let t_next = (t + dt).min(duration);
        points.push((t_next, traj.sample(t_next)));
        t = t_next;
    }
    points
}

/// How a followed goal ended.
pub(super) enum Followed {
    /// Every point was reached.
    Reached,
    /// The guard stopped the arm.
    Guarded(GuardStop),
    /// The controller aborted the goal, or failed.
    Failed(String),
}

impl<C: Controller + Peripherals> ControlledCell<C> {
    /// The controller's goal through `points` (times from the goal's start), the arm's joints
    /// by name, velocities by differences, with the path tolerance and `guard`.
    pub(super) fn goal(
        &self,
        points: &[(f64, Joints)],
        guard: Option<WrenchGuard>,
    ) -> TrajectoryGoal {
        let velocity = |k: usize| -> Vec<f64> {
            let (a, b) = match k {
                0 if points.len() > 1 => (0, 1),
                0 => return vec![0.0; 6],
                k => (k - 1, k),
            };
            let h = (points[b].0 - points[a].0).max(1e-12);
            (0..6)
                .map(|j| (points[b].1[j] - points[a].1[j]) / h)
                .collect()
        };
        TrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: self.joint_names.clone(),
                points: points
                    .iter()
                    .enumerate()
                    .scan(f64::NEG_INFINITY, |last_s, (k, (t, q))| {
                        // A motion planned as instantaneous (a turn in place of zero length)
                        // still takes a microsecond per point: a controller's times increase.
                        let time_from_start_s = if k == 0 { *t } else { t.max(*last_s + 1e-6) };
                        *last_s = time_from_start_s;
                        Some(TrajectoryPoint {
                            positions_rad: q.to_vec(),
                            velocities_rad_s: velocity(k),
                            accelerations_rad_s2: Vec::new(),
                            time_from_start_s,
                        })
                    })
                    .collect(),
            },
            tolerances: Tolerances {
                path: self
                    .joint_names
                    .iter()
                    .map(|name| JointTolerance {
                        name: name.clone(),
                        position_rad: PATH_TOLERANCE_RAD,
                        velocity_rad_s: 0.0,
                        acceleration_rad_s2: 0.0,
                    })
                    .collect(),
                goal: Vec::new(),
                goal_time_tolerance_s: 0.0,
            },
            guard,
            start_s: 0.0,
        }
    }

    /// Follows `points` (the first is where the arm stands) to the end, `motion` collecting
    /// every cycle, the tap seeing each with the motion's progress from `started_s` to
    /// `end_s`.
    pub(super) fn follow(
        &mut self,
        points: &[(f64, Joints)],
        guard: Option<WrenchGuard>,
        started_s: f64,
        end_s: f64,
        motion: &mut Vec<(f64, Joints)>,
    ) -> Followed {
        if points.len() < 2 {
            return Followed::Reached;
        }
        let goal = self.goal(points, guard);
        if let Err(e) = self.controller.send_goal(goal) {
            return Followed::Failed(format!("the controller refused the motion: {e}"));
        }
        loop {
            let feedback = match self.controller.next_feedback() {
                Ok(f) => f,
                Err(e) => return Followed::Failed(self.stop_after(&e)),
            };
            let q = self.arm_joints(&feedback.actual.positions_rad);
            if record_step(motion, feedback.actual.time_s, q) {
                self.progress = Some(MotionProgress {
                    started_s,
                    end_s,
                    replans: 0,
                });
                self.tell_step(feedback.actual.time_s, q);
            }
            match feedback.status {
                GoalStatus::Executing => {}
                GoalStatus::Succeeded => return Followed::Reached,
                GoalStatus::GuardStopped(stop) => return Followed::Guarded(stop),
                GoalStatus::Aborted { code, reason } => {
                    return Followed::Failed(format!(
                        "the controller aborted the motion (code {}): {reason}",
                        code.code()
                    ));
                }
            }
        }
    }

    /// Stops the arm after a controller error during a motion, and says what happened.
    pub(super) fn stop_after(&mut self, e: &ControllerError) -> String {
        // The error is what the action reports; a stop that fails too adds nothing to it.
        let _ = self.controller.stop();
        format!("the motion stopped: {e}")
    }

    /// The state a motion ends in when the controller failed it.
    pub(super) fn motion_failed(&mut self, reason: String) -> ActionState {
        self.failure = Some(wismo_action::Failure {
            cause: wismo_action::FailureCause::Other,
            reason: reason.clone(),
        });
        ActionState::Failed { reason }
    }
}

/// Appends a control step to a motion unless it is the instant the motion ends with already
/// (a driver reports its last cycle, then the result at the same instant): whether it was new.
pub(super) fn record_step(motion: &mut Vec<(f64, Joints)>, time_s: f64, q: Joints) -> bool {
    if motion
        .last()
        .is_some_and(|(t, last)| *t == time_s && *last == q)
    {
        return false;
    }
    motion.push((time_s, q));
    true
}

/// Keeps joint values continuous with the previous configuration (no whole-turn jumps).
pub(crate) fn continuous(prev: &Joints, mut q: Joints) -> Joints {
    for i in 0..6 {
        let tau = std::f64::consts::TAU;
        while q[i] - prev[i] > std::f64::consts::PI {
            q[i] -= tau;
        }
        while q[i] - prev[i] < -std::f64::consts::PI {
            q[i] += tau;
        }
    }
    q
}
