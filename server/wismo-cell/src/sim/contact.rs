//! Force sensing: the wrist force and torque from penetration × stiffness against the exact
//! geometry of the actual bodies (parry; a CAD part's mesh shape), a held object touching as
//! the hand does, one inside a hole touching only the hole's bottom.

use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use wismo_controller::{ControllerError, ForceTorqueSensor, Wrench};
use wismo_robot::{Iso3, Joints, Point3, Vec3};

use super::{Body, Cavity, SimController};

impl SimController {
    /// The wrist force and torque (about the tool point) at configuration `q`, the deepest
    /// contact and what it is with. Every robot primitive and the held object are tested against
    /// every other body; a held object inside a hole touches only the hole's bottom.
    pub(super) fn wrench_at(
        &self,
        q: &Joints,
        width_m: f64,
    ) -> (Vec3, Vec3, Option<(String, f64)>) {
        let tool = self.robot.tool_pose(q);
        let tool_point = tool * Point3::origin();
        let mut force = Vec3::zeros();
        let mut torque = Vec3::zeros();
        let mut deepest: Option<(String, f64)> = None;
        let mut add = |name: &str, depth: f64, normal_on_robot: Vec3, at: Point3| {
            if depth <= 1e-6 {
                return;
            }
            let f = -normal_on_robot * (self.cfg.stiffness_n_per_m * depth);
            force += f;
            torque += (at - tool_point).cross(&f);
            if deepest.as_ref().is_none_or(|(_, d)| depth > *d) {
                deepest = Some((name.to_owned(), depth));
            }
        };
        let held_body = self.held.as_ref().map(|h| h.body);
        let placed = self.robot.placed_shapes(q, width_m);
        let robot_shapes: Vec<(Iso3, SharedShape)> = placed
            .iter()
            .map(|s| {
                let (shape_from_parry, p) = s.shape.to_parry();
                (s.world_from_shape * shape_from_parry, p)
            })
            .collect();
        for (bi, body) in self.bodies.iter().chain(&self.user).enumerate() {
            if Some(bi) == held_body {
                continue;
            }
            let (pose, shape) = body.parry();
            // The exact check's broad phase: a pair whose distance lower bound is positive is
            // apart, and a zero-prediction contact query reports nothing for it.
            let bound = wismo_cspace::ObstacleBound::from_parts(&pose, &shape);
            for ((rp, rs), s) in robot_shapes.iter().zip(&placed) {
                if bound.shape_lower_bound_m(&s.shape, &s.world_from_shape) > 0.0 {
                    continue;
                }
                if let Ok(Some(c)) = query::contact(rp, rs.as_ref(), &pose, shape.as_ref(), 0.0) {
                    add(&body.name, -c.dist, c.normal1.into_inner(), c.point1);
                }
            }
            if let Some(h) = &self.held {
                let held = &self.bodies[h.body];
                let held_pose = tool * h.tool_from_object;
                if let Some(cavity) = self.cavity_holding(held, &held_pose, &body.name) {
                    let bottom_z = held_pose.translation.vector.z;
                    let floor_z = cavity.opening.z - cavity.depth_m;
                    add(
                        &body.name,
                        floor_z - bottom_z,
                        -Vec3::z(),
                        held_pose * Point3::origin(),
                    );
                    continue;
                }
                let (object_from_parry, hs) = held.local_parry();
                let hp = held_pose * object_from_parry;
                if let Ok(Some(c)) = query::contact(&hp, hs.as_ref(), &pose, shape.as_ref(), 0.0) {
                    add(&body.name, -c.dist, c.normal1.into_inner(), c.point1);
                }
            }
        }
        (force, torque, deepest)
    }

    /// A hole of `parent` that the held object's axis is inside of, with room for it.
    pub(super) fn cavity_holding(
        &self,
        held: &Body,
        held_pose: &Iso3,
        parent: &str,
    ) -> Option<&Cavity> {
        let axis = held_pose * Point3::origin();
        self.cavities.iter().find(|c| {
            c.parent == parent
                && (axis.xy() - c.opening.xy()).norm() + held.radius_m() <= c.radius_m + 1e-9
        })
    }

    pub(crate) fn deepest_contact(&self, q: &Joints, width_m: f64) -> Option<(String, f64)> {
        self.wrench_at(q, width_m).2
    }
}

impl ForceTorqueSensor for SimController {
    fn wrench(&self) -> Result<Wrench, ControllerError> {
        let (force, torque, _) = self.wrench_at(&self.q, self.width_m);
        Ok(Wrench {
            force_n: [force.x, force.y, force.z],
            torque_nm: [torque.x, torque.y, torque.z],
        })
    }
}
