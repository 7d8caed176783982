//! Jogs, as at a teach pendant ([`Action::Jog`]): the whole motion is worked out and checked
//! first — joint limits, reach on the tool's straight line, the exact collision check against
//! the cell's obstacles, the floor, the pedestal and the arm itself — and refused with the cause
//! before the arm moves; a motion that passes is then followed step by step like any other.

use wismo_action::{Action, ActionState, Failure, FailureCause, Jog, SensorBatch};
use wismo_controller::Controller;
use wismo_cspace::{JointTrajectory, check_free_motion, joint_motion};
use wismo_robot::{IkError, Iso3, Joints, Point3};

use super::fine::tool_on_line;
use super::follow::{Followed, continuous};
use super::{ControlledCell, Peripherals};
use crate::config::CellError;

/// Joint-space step of a jog's samples, radians.
const JOG_STEP_RAD: f64 = 0.01;
/// The farthest any arm point moves between two exactly checked configurations, metres.
const JOG_CHECK_MOVE_M: f64 = 0.005;

impl<C: Controller + Peripherals> ControlledCell<C> {
    /// Checks that the arm may stand at `q` (a cell rebuilt after its world changed keeps the
    /// pose its operator jogged to): refused outside the joint limits, with an object in the
    /// gripper, or where the arm touches anything (the exact check).
    pub(crate) fn check_placement(&self, q: &Joints) -> Result<(), CellError> {
        self.robot
            .check_limits(q)
            .map_err(|e| CellError::Home(limit_words(&e)))?;
        let traj = JointTrajectory {
            t_s: vec![0.0],
            q_rad: vec![*q],
            wrist_m: vec![{
                let w = self.robot.wrist_centre(q);
                [w.x, w.y, w.z]
            }],
        };
        self.check_jog(&traj).map_err(|f| CellError::Home(f.reason))
    }

    /// Carries out a jog: checks it whole, then moves (or refuses with the arm still).
    pub(super) fn jog(&mut self, jog: &Jog) -> SensorBatch {
        let kind = Action::Jog(jog.clone()).kind();
        let planned = self.jog_trajectory(jog).and_then(|traj| {
            self.check_jog(&traj)?;
            Ok(traj)
        });
        match planned {
            Err(failure) => {
                let reason = failure.reason.clone();
                self.failure = Some(failure);
                self.batch(
                    kind,
                    ActionState::Blocked { reason },
                    false,
                    Vec::new(),
                    None,
                    0.0,
                )
            }
            Ok(traj) => {
                let (state, motion) = self.follow_jog(&traj);
                self.batch(kind, state, false, motion, None, 0.0)
            }
        }
    }

    /// The jog's joint trajectory from where the arm stands, or why there is none.
    fn jog_trajectory(&self, jog: &Jog) -> Result<JointTrajectory, Failure> {
        let q_now = self.joints();
        match jog {
            Jog::Joint { joint, step_rad } => {
                let Some(spec) = self.robot.joints().get(*joint) else {
                    return Err(Failure {
                        cause: FailureCause::Other,
                        reason: format!(
                            "the arm has joints J1 to J{}; there is no J{}",
                            self.robot.joints().len(),
                            joint + 1
                        ),
                    });
                };
                if !step_rad.is_finite() {
                    return Err(Failure {
                        cause: FailureCause::Other,
                        reason: "the step must be a finite angle".into(),
                    });
                }
                let mut to = q_now;
                to[*joint] += step_rad;
                if to[*joint] < spec.lower_rad - 1e-9 || to[*joint] > spec.upper_rad + 1e-9 {
                    let (limit, side) = if to[*joint] < spec.lower_rad {
                        (spec.lower_rad, "lower")
                    } else {
                        (spec.upper_rad, "upper")
                    };
                    return Err(Failure {
                        cause: FailureCause::Limits,
                        reason: format!(
                            "J{} would reach {:.1}°, beyond its {side} limit of {:.1}° (it stands \
                             at {:.1}°)",
                            joint + 1,
                            to[*joint].to_degrees(),
                            limit.to_degrees(),
                            q_now[*joint].to_degrees()
                        ),
                    });
                }
                Ok(self.joint_trajectory(&to))
            }
            Jog::Joints { name, joints } => {
                self.robot.check_limits(joints).map_err(|e| Failure {
                    cause: FailureCause::Limits,
                    reason: format!("{name} is outside the arm's range: {}", limit_words(&e)),
                })?;
                Ok(self.joint_trajectory(joints))
            }
            Jog::Tool { target } => self.tool_line(&target.world_from_tool, &target.name),
        }
    }

    /// A joint-interpolated motion from the arm's joints to `to`, timed by the joints' speed
    /// and acceleration limits.
    fn joint_trajectory(&self, to: &Joints) -> JointTrajectory {
        joint_motion(&self.robot, &self.joints(), to, JOG_STEP_RAD)
    }

    /// The tool's straight line from its pose to `to`, sampled at the fine motion's step and
    /// solved on the arm's branch, at the fine motion's speed.
    fn tool_line(&self, to: &Iso3, name: &str) -> Result<JointTrajectory, Failure> {
        let from = self.tool();
        let delta = to.translation.vector - from.translation.vector;
        let turn = from.rotation.angle_to(&to.rotation);
        // A turn in place moves the jaws' tips by about their reach times the angle.
        let length = delta.norm().max(turn * 0.1);
        let steps = ((length / self.cfg.fine_step_m).ceil() as usize).max(1);
        let q_now = self.joints();
        let state = wismo_robot::kinematic_state(&self.robot, &q_now);
        let mut traj = JointTrajectory::default();
        let mut prev = q_now;
        for k in 0..=steps {
            let s = k as f64 / steps as f64;
            let pose = tool_on_line(&from, to, s);
            let q = if k == 0 {
                q_now
            } else {
                let q = self.robot.ik_tool(&pose, state).map_err(|e| {
                    let (cause, words) = match &e {
                        IkError::JointLimit { .. } => (FailureCause::Limits, limit_words(&e)),
                        _ => (FailureCause::Ik, e.to_string()),
                    };
                    Failure {
                        cause,
                        reason: format!("the tool cannot go to {name}: {words}"),
                    }
                })?;
                continuous(&prev, q)
            };
            let w = self.robot.wrist_centre(&q);
            traj.t_s.push(length * s / self.cfg.fine_speed_m_s);
            traj.q_rad.push(q);
            traj.wrist_m.push([w.x, w.y, w.z]);
            prev = q;
        }
        Ok(traj)
    }

    /// What an unguarded fine motion to `target` would touch if it ran now: the tool's
    /// straight line from where it stands, through the exact check against the modelled cell
    /// (the planner's scene for the current load), the jaws as they are. A held object is not
    /// part of the check (the arm and the jaws are). `None` also when the line cannot be
    /// followed at all (the motion itself then reports why).
    pub(super) fn foresee_fine(&self, target: &crate::Target) -> Option<Failure> {
        let traj = self.tool_line(&target.world_from_tool, &target.name).ok()?;
        self.check_motion(&traj).err().map(|mut f| {
            // In words for the person deciding: no code quotes around the object's name.
            f.reason = format!(
                "an unguarded fine motion to {} would hit: {}",
                target.name,
                f.reason.replace('`', "")
            );
            f
        })
    }

    /// The exact check of a jog's whole motion, with the jaws as they are.
    fn check_jog(&self, traj: &JointTrajectory) -> Result<(), Failure> {
        if self.held.is_some() {
            return Err(Failure {
                cause: FailureCause::Other,
                reason: "jogging with an object in the gripper is not supported: the exact \
                         check does not model a held object; open the gripper first"
                    .into(),
            });
        }
        self.check_motion(traj)
    }

    /// The exact check of a motion against the scene of the current load, the floor, the
    /// pedestal and the arm itself, with the jaws as they are.
    fn check_motion(&self, traj: &JointTrajectory) -> Result<(), Failure> {
        let scene = self.scene();
        let report = check_free_motion(
            &self.robot,
            self.gripper_width_m(),
            scene.exact_obstacles(),
            scene.arm().floor_z_m,
            traj,
            JOG_CHECK_MOVE_M,
        );
        if report.is_free() {
            return Ok(());
        }
        let reason = match report.hits.first() {
            Some(hit) => {
                let k = (hit.at_sample.max(0.0) as usize).min(traj.q_rad.len() - 1);
                let q = traj.q_rad[k];
                let tool: Point3 = self.robot.tool_pose(&q) * Point3::origin();
                format!(
                    "the arm's {} would touch {} (the tool at x {:.0}, y {:.0}, z {:.0} mm)",
                    hit.link,
                    self.thing(&hit.obstacle),
                    tool.x * 1000.0,
                    tool.y * 1000.0,
                    tool.z * 1000.0
                )
            }
            None => format!(
                "the motion comes within {:.1} mm of an obstacle where the exact check cannot \
                 prove it free",
                report.min_clearance_m.max(0.0) * 1000.0
            ),
        };
        Err(Failure {
            cause: FailureCause::Contact,
            reason,
        })
    }

    /// Follows a checked jog, each sample a control step (no guard: the whole motion was
    /// checked free).
    fn follow_jog(&mut self, traj: &JointTrajectory) -> (ActionState, Vec<(f64, Joints)>) {
        let t0 = self.controller.time_s();
        let end = t0 + traj.duration_s();
        let mut motion = vec![(t0, self.joints())];
        let points: Vec<(f64, Joints)> = traj
            .t_s
            .iter()
            .copied()
            .zip(traj.q_rad.iter().copied())
            .collect();
        match self.follow(&points, None, t0, end, &mut motion) {
            Followed::Reached => (ActionState::Completed, motion),
            Followed::Guarded(stop) => {
                let reason = format!(
                    "the jog stopped on a contact of {:.1} N",
                    stop.wrench.force_norm_n()
                );
                (self.motion_failed(reason), motion)
            }
            Followed::Failed(reason) => (self.motion_failed(reason), motion),
        }
    }
}

/// A joint-limit refusal in degrees, as a person reads it.
fn limit_words(e: &IkError) -> String {
    match e {
        IkError::JointLimit {
            joint,
            value_rad,
            lower_rad,
            upper_rad,
        } => format!(
            "J{} would be at {:.1}°, outside its range {:.1}° to {:.1}°",
            joint + 1,
            value_rad.to_degrees(),
            lower_rad.to_degrees(),
            upper_rad.to_degrees()
        ),
        other => other.to_string(),
    }
}

impl<C: Controller + Peripherals> ControlledCell<C> {
    /// An obstacle's name as the check reports it, in words: the floor and the arm's own links
    /// are not objects of the world.
    fn thing(&self, name: &str) -> String {
        if name == "floor" {
            "the floor".to_owned()
        } else if self.robot.link_index(name).is_some() {
            format!("the arm's own {name}")
        } else {
            format!("`{name}`")
        }
    }
}
