//! The parallel-jaw gripper and grasp contact: closing on the movable body between the jaws
//! (friction of both jaws against its weight decides whether it is held or slips), releasing
//! it onto the surface below (or the bottom of a hole), and the screwdriver's motor driving a
//! screw along its thread.

use wismo_action::ActionState;
use wismo_controller::{ControllerError, Gripper, GripperCommand, GripperState};
use wismo_robot::math::rot_z;
use wismo_robot::{Iso3, Point3, Vec3, kinematic_state};

use super::{Held, SimController};
use crate::level::continuous;

/// How long the jaws take to open or close, seconds.
const GRIPPER_MOTION_S: f64 = 0.5;

impl Gripper for SimController {
    fn gripper_state(&self) -> Result<GripperState, ControllerError> {
        Ok(GripperState {
            width_m: self.width_m,
            force_n: self.grip_force_n,
            stalled: self.stalled,
            reached_goal: !self.stalled,
        })
    }

    fn command_gripper(
        &mut self,
        command: GripperCommand,
    ) -> Result<GripperState, ControllerError> {
        command.check()?;
        self.begin_command();
        let max = self.robot.gripper().max_width_m;
        if command.position_m >= self.width_m || self.held.is_some() {
            // Opening (or a command to a held object's width or wider): whatever is held is
            // let go, the jaws go to the opening asked for.
            self.open();
            self.width_m = command.position_m.min(max);
            self.stalled = false;
        } else {
            let (_, slip) = self.grip(command.max_effort_n);
            self.stalled = self.held.is_some() || slip;
            if !self.stalled {
                self.width_m = command.position_m;
            }
        }
        self.advance(GRIPPER_MOTION_S);
        self.gripper_state()
    }
}

impl SimController {
    /// The movable body between the jaws, if any: its axis within the jaws' depth and its width
    /// within the opening, overlapping the jaws' height.
    pub(super) fn body_between_jaws(&self) -> Option<usize> {
        let tool = self.tool();
        let tool_from_world = tool.inverse();
        self.bodies.iter().enumerate().position(|(i, b)| {
            if !b.movable || self.held.as_ref().is_some_and(|h| h.body == i) {
                return false;
            }
            let bottom = tool_from_world * (b.world_from_object * Point3::origin());
            let top = tool_from_world
                * (b.world_from_object * Point3::new(0.0, 0.0, b.geometry.height_m()));
            // Tool z points down; the jaws span z ∈ [-0.08, 0.02] in the tool frame.
            let (z_lo, z_hi) = (top.z.min(bottom.z), top.z.max(bottom.z));
            bottom.x.abs() < 0.015
                && bottom.y.abs() + b.radius_m() <= self.width_m * 0.5 + 1e-9
                && z_hi > -0.08
                && z_lo < 0.02
        })
    }

    /// Closes the jaws on what stands between them with `force_n`: held if the friction of
    /// the two jaws (2·μ·F) carries its weight, else it slips and stays where it stands.
    fn grip(&mut self, force_n: f64) -> (ActionState, bool) {
        let gripper = self.robot.gripper().max_width_m;
        match self.body_between_jaws() {
            Some(i) => {
                let b = &self.bodies[i];
                let width = 2.0 * b.radius_m();
                let mu = if b.slippery || self.slip_now {
                    0.02
                } else {
                    self.cfg.friction
                };
                let holding_force = 2.0 * mu * force_n;
                let weight = b.mass_kg * 9.81;
                self.width_m = width.min(gripper);
                if holding_force < weight {
                    // The object slips out as soon as the arm lifts: it stays where it stands.
                    self.grip_force_n = force_n;
                    self.held = None;
                    return (ActionState::Completed, true);
                }
                self.grip_force_n = force_n;
                let tool_from_object = self.tool().inverse() * b.world_from_object;
                self.held = Some(Held {
                    body: i,
                    tool_from_object,
                });
                (ActionState::Completed, false)
            }
            None => {
                self.width_m = 0.0;
                self.grip_force_n = 0.0;
                (ActionState::Completed, false)
            }
        }
    }

    /// Opens the jaws fully; a held body comes to rest below them.
    fn open(&mut self) {
        self.width_m = self.robot.gripper().max_width_m;
        self.grip_force_n = 0.0;
        let Some(h) = self.held.take() else { return };
        let pose = self.robot.tool_pose(&self.q) * h.tool_from_object;
        let settled = self.settle(h.body, pose);
        self.bodies[h.body].world_from_object = settled;
    }

    /// Where a released body comes to rest: upright, on the highest surface below its footprint
    /// (or the bottom of a hole it is in), or the floor.
    fn settle(&self, body: usize, pose: Iso3) -> Iso3 {
        let b = &self.bodies[body];
        let centre = pose * Point3::origin();
        let r = b.radius_m();
        let mut rest_z: f64 = 0.0;
        for (i, other) in self.bodies.iter().chain(&self.user).enumerate() {
            if i == body {
                continue;
            }
            let (op, os) = other.parry();
            let aabb = os.compute_aabb(&op);
            let overlaps = centre.x + r > aabb.mins.x
                && centre.x - r < aabb.maxs.x
                && centre.y + r > aabb.mins.y
                && centre.y - r < aabb.maxs.y;
            if !overlaps {
                continue;
            }
            let mut top = aabb.maxs.z;
            if let Some(c) = self.cavity_holding(b, &pose, &other.name) {
                top = c.opening.z - c.depth_m;
            }
            // A support may be slightly above the released bottom: a guarded motion stops
            // after the object has pressed into it by a millimetre or so.
            if top <= centre.z + 0.005 {
                rest_z = rest_z.max(top);
            }
        }
        let yaw = pose.rotation.euler_angles().2;
        Iso3::from_parts(Vec3::new(centre.x, centre.y, rest_z).into(), rot_z(yaw))
    }

    /// The screwdriver's motor: drives the screw under the held tool's tip along its thread.
    pub(super) fn screw(&mut self, turns: f64, max_torque_nm: f64) -> (ActionState, f64) {
        let Some(h) = &self.held else {
            return (
                ActionState::Failed {
                    reason: "no screwdriver in the gripper".into(),
                },
                0.0,
            );
        };
        // The tip is the held tool's bottom (its tool correction points there).
        let tool_pose = self.tool() * h.tool_from_object;
        let tip = tool_pose * Point3::origin();
        let screw = self.bodies.iter().position(|b| {
            let top = b.world_from_object * Point3::new(0.0, 0.0, b.geometry.height_m());
            b.movable && (top.xy() - tip.xy()).norm() < 0.003 && (top.z - tip.z).abs() < 0.006
        });
        let Some(si) = screw else {
            return (
                ActionState::Failed {
                    reason: "no screw head under the screwdriver tip".into(),
                },
                0.0,
            );
        };
        // A screw standing on a thread site moves between the site's surface (loose) and the
        // site's depth (seated); driving past the seat raises the torque to the limit.
        let here = self.bodies[si].world_from_object.translation.vector;
        let Some(site) = self
            .threads
            .iter()
            .find(|t| (t.opening.coords.xy() - here.xy()).norm() < 0.003)
        else {
            return (
                ActionState::Failed {
                    reason: "the screw is not on a thread".into(),
                },
                0.0,
            );
        };
        let (surface, seat) = (site.opening.z, site.opening.z - site.depth_m);
        let b = &mut self.bodies[si];
        let z = b.world_from_object.translation.vector.z;
        let new_z = (z - turns * self.cfg.screw_pitch_m).clamp(seat, surface);
        b.world_from_object.translation.vector.z = new_z;
        let turned = ((z - new_z) / self.cfg.screw_pitch_m).abs();
        let name = b.name.clone();
        self.advance(turned * 0.25);
        // The arm follows the screw axially (the controller's compliance along the tool axis),
        // so the bit stays on the head without pressing into it.
        let tool = self.tool();
        let followed = Iso3::from_parts(
            (tool.translation.vector + Vec3::new(0.0, 0.0, new_z - z)).into(),
            tool.rotation,
        );
        if let Ok(q) = self
            .robot
            .ik_tool(&followed, kinematic_state(&self.robot, &self.q))
        {
            self.q = continuous(&self.q, q);
        }
        if turns > 0.0 && new_z <= seat + 1e-9 {
            (
                ActionState::StoppedOnContact {
                    force_n: 0.0,
                    with: Some(name),
                },
                max_torque_nm,
            )
        } else {
            (ActionState::Completed, 0.1 * max_torque_nm)
        }
    }
}
