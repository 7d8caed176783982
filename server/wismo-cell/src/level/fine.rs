//! Fine and guarded motions (the tool on a straight line, no avoidance, stopped by the force
//! guard or the safety force), grip and release with the model's picking and placing, and
//! the locate sensor.

use wismo_action::{ActionState, Failure, FailureCause, ForceGuard, Located, Target};
use wismo_controller::{Controller, GripperCommand, WrenchGuard};
use wismo_robot::math::rot_z;
use wismo_robot::{Iso3, Joints, Point3, kinematic_state};

use super::follow::{Followed, continuous};
use super::{ControlledCell, ModelHeld, Peripherals};

/// A jaw opening below this after closing means nothing is between the jaws, metres.
const EMPTY_JAWS_M: f64 = 1e-4;

/// How far a pair of jaws may stand inside an object's nominal width and still be on it,
/// metres: physical jaws and parts give a little under the grip force.
const SQUEEZE_M: f64 = 0.003;

impl<C: Controller + Peripherals> ControlledCell<C> {
    /// A fine motion: the tool's straight line to the target in steps of the fine step, solved
    /// on the arm's branch, at the fine speed; stopped when the wrist force reaches the guard's
    /// limit (a contact, the guard's purpose) or, unguarded, the safety force (a collision).
    pub(super) fn fine_motion(
        &mut self,
        target: &Target,
        guard: Option<ForceGuard>,
    ) -> (ActionState, Vec<(f64, Joints)>) {
        let q0 = self.joints();
        let from = self.robot.tool_pose(&q0);
        let to = target.world_from_tool;
        let delta = to.translation.vector - from.translation.vector;
        let dist = delta.norm();
        let steps = ((dist / self.cfg.fine_step_m).ceil() as usize).max(1);
        let state = kinematic_state(&self.robot, &q0);
        let t0 = self.controller.time_s();
        let mut motion = vec![(t0, q0)];
        // The whole line first: the arm goes as far as the line is solvable, then the action
        // ends where it left the workspace.
        let mut points = vec![(0.0, q0)];
        let mut unreachable = None;
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let pose = tool_on_line(&from, &to, s);
            match self.robot.ik_tool(&pose, state) {
                Ok(q) => {
                    let prev = points[points.len() - 1].1;
                    points.push((dist * s / self.cfg.fine_speed_m_s, continuous(&prev, q)));
                }
                Err(e) => {
                    unreachable = Some((k, e));
                    break;
                }
            }
        }
        let limit = guard.map_or(self.cfg.safety_force_n, |g| g.max_force_n);
        let end_s = t0 + dist / self.cfg.fine_speed_m_s;
        let followed = self.follow(
            &points,
            Some(WrenchGuard {
                max_force_n: limit,
                max_torque_nm: None,
            }),
            t0,
            end_s,
            &mut motion,
        );
        match followed {
            Followed::Failed(reason) => (self.motion_failed(reason), motion),
            Followed::Guarded(stop) => {
                let force_n = stop.wrench.force_norm_n();
                let with = self.controller.perceive().and_then(|p| p.touching);
                if guard.is_some() {
                    (ActionState::StoppedOnContact { force_n, with }, motion)
                } else {
                    let reason = format!(
                        "collision with {} at {:.0} N during an unguarded fine motion",
                        with.as_deref().unwrap_or("something"),
                        force_n
                    );
                    self.failure = Some(Failure {
                        cause: FailureCause::Contact,
                        reason: reason.clone(),
                    });
                    (ActionState::Failed { reason }, motion)
                }
            }
            Followed::Reached => match unreachable {
                None => (ActionState::Completed, motion),
                Some((k, e)) => {
                    let reason =
                        format!("fine motion to {} leaves the workspace: {e}", target.name);
                    self.failure = Some(Failure {
                        cause: match e {
                            wismo_robot::IkError::JointLimit { .. } => FailureCause::Limits,
                            _ => FailureCause::Ik,
                        },
                        reason: reason.clone(),
                    });
                    if k == 1 {
                        (ActionState::Blocked { reason }, motion)
                    } else {
                        (ActionState::Failed { reason }, motion)
                    }
                }
            },
        }
    }

    /// Closes the jaws with `force_n`; what they hold becomes the model's held object (its
    /// layer leaves the c-space, whose loaded version the planner then uses). Also whether the
    /// object slipped out (the jaws closed on it but do not hold it).
    pub(super) fn grip(&mut self, force_n: f64) -> (ActionState, bool) {
        let closed = self.controller.command_gripper(GripperCommand {
            position_m: 0.0,
            max_effort_n: force_n,
        });
        let jaws = match closed {
            Ok(g) => g,
            Err(e) => return (self.controller_failed("the gripper", &e), false),
        };
        let perceived = self.controller.perceive();
        let something = jaws.width_m > EMPTY_JAWS_M;
        let held = match &perceived {
            Some(p) => p
                .holding
                .as_ref()
                .and_then(|name| self.objects.iter().position(|o| o.name == *name)),
            None if something => self.model_between_jaws(),
            None => None,
        };
        let slip = perceived.is_some() && something && held.is_none();
        if let Some(i) = held {
            let name = self.objects[i].name.clone();
            let world_from_object = self
                .controller
                .body_pose(&name)
                .unwrap_or(self.objects[i].world_from_object);
            self.held = Some(ModelHeld {
                object: i,
                tool_from_object: self.tool().inverse() * world_from_object,
            });
            for scene in self.scenes_mut() {
                scene.remove_obstacle(&name);
            }
        }
        (ActionState::Completed, slip)
    }

    /// Opens the jaws fully; a held object is where the cell sees it come to rest (or, where
    /// it cannot tell, where the jaws let it go, upright), and goes back into the c-space.
    pub(super) fn release(&mut self) -> ActionState {
        let held = self.held.take();
        if let Err(e) = self.controller.command_gripper(self.open_command()) {
            self.held = held;
            return self.controller_failed("the gripper", &e);
        }
        let Some(h) = held else {
            return ActionState::Completed;
        };
        let name = self.objects[h.object].name.clone();
        let settled = self.controller.body_pose(&name).unwrap_or_else(|| {
            let pose = self.tool() * h.tool_from_object;
            let yaw = pose.rotation.euler_angles().2;
            Iso3::from_parts(pose.translation, rot_z(yaw))
        });
        let o = &mut self.objects[h.object];
        o.world_from_object = settled;
        let (geometry, mesh) = (o.geometry, o.mesh.clone());
        for scene in self.scenes_mut() {
            match &mesh {
                Some(mesh) => scene.add_mesh(&name, &settled, mesh),
                None => scene.add_object(&name, &settled, &geometry),
            }
        }
        ActionState::Completed
    }

    /// Whether the object the model holds has left the jaws: they closed on nothing (a
    /// physical grasp whose friction could not carry the load through the motion). Then the
    /// model lets go of it where it was gripped — where a slip on the way up leaves it — and
    /// puts it back into the c-space there. A cell that perceives its grasp reports a slip
    /// itself; this is what the jaws' opening tells of any other.
    pub(super) fn lost_hold(&mut self) -> bool {
        if self.held.is_none() || self.controller.perceive().is_some() {
            return false;
        }
        if self.gripper_width_m() > EMPTY_JAWS_M {
            return false;
        }
        let Some(h) = self.held.take() else {
            return false;
        };
        let o = &self.objects[h.object];
        let (name, pose, geometry, mesh) = (
            o.name.clone(),
            o.world_from_object,
            o.geometry,
            o.mesh.clone(),
        );
        for scene in self.scenes_mut() {
            match &mesh {
                Some(mesh) => scene.add_mesh(&name, &pose, mesh),
                None => scene.add_object(&name, &pose, &geometry),
            }
        }
        true
    }

    /// The modelled movable object between the jaws, if any: its axis within the jaws' depth
    /// and its width within the opening, overlapping the jaws' height.
    pub(super) fn model_between_jaws(&self) -> Option<usize> {
        let tool_from_world = self.tool().inverse();
        let width_m = self.gripper_width_m();
        let held = self.held.as_ref().map(|h| h.object);
        self.objects.iter().enumerate().position(|(i, o)| {
            if Some(i) == held {
                return false;
            }
            let bottom = tool_from_world * (o.world_from_object * Point3::origin());
            let top = tool_from_world
                * (o.world_from_object * Point3::new(0.0, 0.0, o.geometry.height_m()));
            // Tool z points down; the jaws span z ∈ [-0.08, 0.02] in the tool frame.
            let (z_lo, z_hi) = (top.z.min(bottom.z), top.z.max(bottom.z));
            bottom.x.abs() < 0.015
                && bottom.y.abs() + radius_m(&o.geometry) <= width_m * 0.5 + SQUEEZE_M
                && z_hi > -0.08
                && z_lo < 0.02
        })
    }

    /// The locate sensor's answer, or, for a cell without one, the modelled movable object
    /// nearest the target's tool point within `radius_m` (the model's belief, not a
    /// measurement).
    pub(super) fn locate(&self, around: &Target, radius_m: f64) -> Option<Located> {
        if let Some(seen) = self.controller.locate(around, radius_m) {
            return seen;
        }
        let at = around.world_from_tool.translation.vector.xy();
        let held = self.held.as_ref().map(|h| h.object);
        self.objects
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != held)
            .map(|(_, o)| (o, (o.world_from_object.translation.vector.xy() - at).norm()))
            .filter(|(_, d)| d.is_finite() && *d <= radius_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(o, d)| Located {
                object: Some(o.name.clone()),
                world_from_object: o.world_from_object,
                distance_m: d,
            })
    }
}

/// The radius of an object's footprint (a box's larger half edge), metres.
pub(crate) fn radius_m(geometry: &wismo_robot::Geometry) -> f64 {
    match *geometry {
        wismo_robot::Geometry::Box { size_m } => 0.5 * size_m.x.max(size_m.y),
        wismo_robot::Geometry::Cylinder { radius_m, .. } => radius_m,
    }
}

/// The tool pose a fraction `s` of the way from `from` to `to`: along the straight line, the
/// hand turning by the shortest rotation.
pub(super) fn tool_on_line(from: &Iso3, to: &Iso3, s: f64) -> Iso3 {
    let delta = to.translation.vector - from.translation.vector;
    Iso3::from_parts(
        (from.translation.vector + delta * s).into(),
        from.rotation.slerp(&to.rotation, s),
    )
}
