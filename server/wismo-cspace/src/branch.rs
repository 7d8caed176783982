//! Changing the kinematic branch: a joint-space motion through free space between two
//! configurations that hold the wrist centre at the same place on different branches.
//!
//! A c-space path never changes branch: the branches meet only at singular arm shapes (elbow
//! stretched, wrist centre above the shoulder, J5 = 0), which the c-space forbids. A change of
//! branch is therefore its own motion, planned in joint space and checked against the exact
//! geometry — the world's obstacles, the floor, the pedestal and the arm itself — at steps small
//! enough that no point of the arm moves farther between two checks than its clearance allows.

use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use wismo_robot::{Iso3, Joints, KinematicState, Robot};

use crate::bounds::shape_distance;
use crate::exact::{ExactHit, ExactReport};
use crate::motion::{JointTrajectory, time_segment};
use crate::obstacle::ExactObstacle;
use crate::robot_arm::link_segments;

/// A planned change of kinematic branch.
#[derive(Clone, Debug)]
pub struct BranchChange {
    /// The branch before.
    pub from: KinematicState,
    /// The branch after.
    pub to: KinematicState,
    /// The joint-space motion, at rest at both ends.
    pub trajectory: JointTrajectory,
    /// Its check against the exact geometry (obstacles, floor, pedestal, self-contact).
    pub exact: ExactReport,
}

/// Farthest any point of the arm (hand and load included) lies from a joint axis, metres: a
/// joint step of `dq` rad moves no point farther than `LEVER_M · Σ|dq|`.
const LEVER_M: f64 = 2.5;

/// The joint-linear motion from `q_from` to `q_to` (each joint taking the turn nearest
/// `q_from` that its limits allow), sampled every `max_step_rad` of the largest joint move and
/// timed rest to rest within the speed and acceleration limits.
pub fn joint_motion(
    robot: &Robot,
    q_from: &Joints,
    q_to: &Joints,
    max_step_rad: f64,
) -> JointTrajectory {
    let tau = std::f64::consts::TAU;
    let mut to = *q_to;
    for (j, joint) in robot.joints().iter().enumerate() {
        for turn in [-tau, tau] {
            let alt = to[j] + turn;
            if (alt - q_from[j]).abs() < (to[j] - q_from[j]).abs()
                && alt >= joint.lower_rad
                && alt <= joint.upper_rad
            {
                to[j] = alt;
            }
        }
    }
    let largest = (0..6)
        .map(|j| (to[j] - q_from[j]).abs())
        .fold(0.0, f64::max);
    let n = ((largest / max_step_rad).ceil() as usize).max(1);
    let qs: Vec<Joints> = (0..=n)
        .map(|i| {
            let s = i as f64 / n as f64;
            std::array::from_fn(|j| q_from[j] + s * (to[j] - q_from[j]))
        })
        .collect();
    let vmax: [f64; 6] = std::array::from_fn(|j| robot.joints()[j].max_velocity_rad_s);
    let amax: [f64; 6] =
        std::array::from_fn(|j| robot.joints()[j].max_acceleration_rad_s2.min(1e6));
    let t_s = time_segment(&qs, &vmax, &amax);
    let wrist_m = qs
        .iter()
        .map(|q| {
            let w = robot.wrist_centre(q);
            [w.x, w.y, w.z]
        })
        .collect();
    JointTrajectory {
        t_s,
        q_rad: qs,
        wrist_m,
    }
}

/// Checks a joint-linear trajectory against `obstacles`, the floor at `floor_z_m`, the robot's
/// fixed links (pedestal) and self-contact, continuously: between two checked configurations no
/// point moves farther than the smaller of `max_move_m` and the clearance found at the first.
/// Links that J1 alone moves are not checked against the pedestal they stand on.
pub fn check_free_motion(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    floor_z_m: f64,
    traj: &JointTrajectory,
    max_move_m: f64,
) -> ExactReport {
    let seg = link_segments(robot);
    let fixed = fixed_shapes(robot, gripper_width_m, obstacles, floor_z_m);
    let mut hits = Vec::new();
    let mut configurations = 0;
    let mut min_clearance = f64::INFINITY;
    let mut clearance = |q: &Joints, at: f64, hits: &mut Vec<ExactHit>| -> f64 {
        configurations += 1;
        let mut best = f64::INFINITY;
        for p in robot.placed_shapes(q, gripper_width_m) {
            if seg[p.link] == 0 {
                continue;
            }
            let (from_parry, shape) = p.shape.to_parry();
            let pose = p.world_from_shape * from_parry;
            let ball = shape.compute_bounding_sphere(&pose);
            for Fixed {
                name,
                pose: o_pose,
                shape: o_shape,
                pedestal: is_pedestal,
                ball: o_ball,
            } in &fixed
            {
                if *is_pedestal && seg[p.link] <= 1 {
                    continue;
                }
                // A pair whose bounding balls are farther apart than the least clearance so
                // far cannot lower it (nor touch).
                if (ball.center - o_ball.center).norm() - ball.radius - o_ball.radius >= best {
                    continue;
                }
                let d = shape_distance(&pose, &shape, o_pose, o_shape);
                let link = &robot.links()[p.link].name;
                // One hit per link and obstacle, however many of a compound's parts it meets.
                let known = hits.last().is_some_and(|h: &ExactHit| {
                    h.at_sample == at && &h.link == link && &h.obstacle == name
                });
                if d <= 0.0 && !known {
                    hits.push(ExactHit {
                        at_sample: at,
                        link: link.clone(),
                        obstacle: name.clone(),
                    });
                }
                best = best.min(d);
            }
        }
        if let Some((a, b)) = robot.self_collision(q, gripper_width_m) {
            hits.push(ExactHit {
                at_sample: at,
                link: robot.links()[a].name.clone(),
                obstacle: robot.links()[b].name.clone(),
            });
        }
        best
    };
    let qs = &traj.q_rad;
    let mut continuous = true;
    if let Some(first) = qs.first() {
        let mut d_prev = clearance(first, 0.0, &mut hits);
        min_clearance = min_clearance.min(d_prev);
        for i in 0..qs.len() - 1 {
            let (qa, qb) = (qs[i], qs[i + 1]);
            let total: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs()).sum();
            let mut s = 0.0;
            while s < 1.0 {
                // Self-contact has no distance here, so the step is also capped at max_move_m.
                let room = d_prev.max(0.0).min(max_move_m).max(1e-4);
                let ds = if total > 0.0 {
                    (room / (LEVER_M * total)).max(1e-5)
                } else {
                    1.0
                };
                let s_next = (s + ds).min(1.0);
                let q: Joints = std::array::from_fn(|j| qa[j] + s_next * (qb[j] - qa[j]));
                let d = clearance(&q, i as f64 + s_next, &mut hits);
                min_clearance = min_clearance.min(d);
                if (s_next - s) * total * LEVER_M >= d_prev.max(0.0) + d.max(0.0) {
                    continuous = false;
                }
                d_prev = d;
                s = s_next;
            }
        }
    }
    ExactReport {
        configurations,
        hits,
        min_clearance_m: min_clearance,
        continuous,
    }
}

/// A shape the moving arm must keep clear of: the floor, a pedestal link or an obstacle.
struct Fixed {
    name: String,
    pose: Iso3,
    shape: SharedShape,
    /// A fixed link of the robot (links J1 alone moves stand on it and are not checked).
    pedestal: bool,
    /// Its bounding ball in the world.
    ball: parry3d_f64::bounding_volume::BoundingSphere,
}

/// The floor as a thick slab below `floor_z_m`, the pedestal as the fixed links' shapes, then
/// the obstacles.
fn fixed_shapes(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    floor_z_m: f64,
) -> Vec<Fixed> {
    let seg = link_segments(robot);
    let ball = |pose: &Iso3, shape: &SharedShape| shape.compute_bounding_sphere(pose);
    let floor_pose = Iso3::translation(0.0, 0.0, floor_z_m - 1.0);
    let floor = SharedShape::cuboid(20.0, 20.0, 1.0);
    let mut fixed = vec![Fixed {
        name: "floor".to_owned(),
        ball: ball(&floor_pose, &floor),
        pose: floor_pose,
        shape: floor,
        pedestal: false,
    }];
    let zero = robot.placed_shapes(&[0.0; 6], gripper_width_m);
    for p in zero.iter().filter(|p| seg[p.link] == 0) {
        let (from_parry, shape) = p.shape.to_parry();
        let pose = p.world_from_shape * from_parry;
        fixed.push(Fixed {
            name: robot.links()[p.link].name.clone(),
            ball: ball(&pose, &shape),
            pose,
            shape,
            pedestal: true,
        });
    }
    // A compound (a concave mesh's boxes) goes in part by part, each culled by its own ball.
    let split = crate::obstacle::split_compounds(obstacles);
    for o in split.as_deref().unwrap_or(obstacles) {
        fixed.push(Fixed {
            name: o.name.clone(),
            ball: ball(&o.world_from_shape, &o.shape),
            pose: o.world_from_shape,
            shape: o.shape.clone(),
            pedestal: false,
        });
    }
    fixed
}

/// The exact clearance of one arm configuration: its nearest pair and, where links touch or
/// penetrate something, the deepest such pair.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigurationClearance {
    /// The pair nearest to contact: (arm link, what it comes near, signed distance in metres,
    /// negative = penetration depth).
    pub nearest: Option<(String, String, f64)>,
    /// Two links of the arm that touch each other, if any.
    pub self_contact: Option<(String, String)>,
}

impl ConfigurationClearance {
    /// Whether the configuration is exactly free (no pair at or below zero distance, no
    /// self-contact).
    pub fn is_free(&self) -> bool {
        self.self_contact.is_none() && self.nearest.as_ref().is_none_or(|n| n.2 > 0.0)
    }
}

/// The exact clearance of configuration `q` against `obstacles`, the floor at `floor_z_m`, the
/// robot's fixed links and itself, with signed distances (parry's contact depth where shapes
/// overlap), as [`check_free_motion`] sees one configuration.
pub fn configuration_clearance(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    floor_z_m: f64,
    q: &Joints,
) -> ConfigurationClearance {
    let seg = link_segments(robot);
    let fixed = fixed_shapes(robot, gripper_width_m, obstacles, floor_z_m);
    let mut nearest: Option<(String, String, f64)> = None;
    for p in robot.placed_shapes(q, gripper_width_m) {
        if seg[p.link] == 0 {
            continue;
        }
        let (from_parry, shape) = p.shape.to_parry();
        let pose = p.world_from_shape * from_parry;
        for f in &fixed {
            if f.pedestal && seg[p.link] <= 1 {
                continue;
            }
            let mut d = shape_distance(&pose, &shape, &f.pose, &f.shape);
            if d <= 0.0 {
                // Overlapping: the contact's signed distance is minus the penetration depth.
                d = query::contact(&pose, shape.as_ref(), &f.pose, f.shape.as_ref(), 0.0)
                    .ok()
                    .flatten()
                    .map_or(0.0, |c| c.dist.min(0.0));
            }
            if nearest.as_ref().is_none_or(|n| d < n.2) {
                nearest = Some((robot.links()[p.link].name.clone(), f.name.clone(), d));
            }
        }
    }
    let self_contact = robot
        .self_collision(q, gripper_width_m)
        .map(|(a, b)| (robot.links()[a].name.clone(), robot.links()[b].name.clone()));
    ConfigurationClearance {
        nearest,
        self_contact,
    }
}

/// The world prepared once for many single-configuration clearances (the end-motion search
/// asks for hundreds): the fixed shapes with their bounding balls and the links' segments.
pub(crate) struct ClearanceProbe<'a> {
    robot: &'a Robot,
    gripper_width_m: f64,
    seg: Vec<usize>,
    fixed: Vec<Fixed>,
}

impl<'a> ClearanceProbe<'a> {
    pub(crate) fn new(
        robot: &'a Robot,
        gripper_width_m: f64,
        obstacles: &[ExactObstacle],
        floor_z_m: f64,
    ) -> Self {
        Self {
            robot,
            gripper_width_m,
            seg: link_segments(robot),
            fixed: fixed_shapes(robot, gripper_width_m, obstacles, floor_z_m),
        }
    }

    /// The least exact distance of `q` to the obstacles, the floor and the pedestal, metres,
    /// as [`check_free_motion`] measures one configuration; 0 where two links touch.
    pub(crate) fn clearance_m(&self, q: &Joints) -> f64 {
        let mut best = f64::INFINITY;
        for p in self.robot.placed_shapes(q, self.gripper_width_m) {
            if self.seg[p.link] == 0 {
                continue;
            }
            let (from_parry, shape) = p.shape.to_parry();
            let pose = p.world_from_shape * from_parry;
            let ball = shape.compute_bounding_sphere(&pose);
            for f in &self.fixed {
                if f.pedestal && self.seg[p.link] <= 1 {
                    continue;
                }
                if (ball.center - f.ball.center).norm() - ball.radius - f.ball.radius >= best {
                    continue;
                }
                best = best.min(shape_distance(&pose, &shape, &f.pose, &f.shape));
            }
            if best <= 0.0 {
                return best;
            }
        }
        if self.robot.self_collision(q, self.gripper_width_m).is_some() {
            return 0.0;
        }
        best
    }
}
