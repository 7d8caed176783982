//! Bounding volumes for the exact check's broad phase: ball covers of the robot's collision
//! primitives, per-joint levers that bound how far a primitive moves for a joint step, and cheap
//! distance lower bounds between a ball and an obstacle.
//!
//! Every number here is a *lower bound* on the distance parry would report (less a margin that
//! absorbs parry's own rounding), so a pair whose bound is above a threshold needs no exact query.

use parry3d_f64::shape::{ShapeType, SharedShape};
use wismo_robot::{Iso3, Joints, Point3, Robot, Shape};

use crate::obstacle::ExactObstacle;
use crate::robot_arm::link_segments;

/// Subtracted from every lower bound, metres: covers parry's rounding (its distances agree with
/// the geometric ones far below this) so a bound never exceeds the value parry computes.
pub(crate) const BOUND_MARGIN_M: f64 = 1e-6;

/// Most balls used to cover one primitive.
const MAX_BALLS: usize = 8;

/// Balls whose union contains `shape` (in the shape's own frame): centres and radii, metres.
///
/// Capsules and cylinders (a cylinder lies inside the capsule of the same radius and core) are
/// cut along their axis into pieces no longer than their radius; each piece lies within
/// `radius + piece/2` of the piece's centre. Boxes are cut along their longest edge.
pub fn ball_cover(shape: &Shape) -> Vec<(Point3, f64)> {
    match *shape {
        Shape::Capsule {
            radius_m,
            half_length_m,
        }
        | Shape::Cylinder {
            radius_m,
            half_length_m,
        } => {
            if half_length_m <= 0.0 {
                return vec![(Point3::origin(), radius_m)];
            }
            let n = pieces(2.0 * half_length_m, radius_m);
            let half_piece = half_length_m / n as f64;
            (0..n)
                .map(|k| {
                    let z = -half_length_m + (2 * k + 1) as f64 * half_piece;
                    (Point3::new(0.0, 0.0, z), radius_m + half_piece)
                })
                .collect()
        }
        Shape::Box { half_extents_m: h } => {
            let axis = if h.x >= h.y && h.x >= h.z {
                0
            } else if h.y >= h.z {
                1
            } else {
                2
            };
            let others: Vec<f64> = (0..3).filter(|&a| a != axis).map(|a| h[a]).collect();
            let n = pieces(2.0 * h[axis], others[0].max(others[1]).max(1e-9));
            let half_piece = h[axis] / n as f64;
            let radius =
                (half_piece * half_piece + others[0] * others[0] + others[1] * others[1]).sqrt();
            (0..n)
                .map(|k| {
                    let mut c = Point3::origin();
                    c[axis] = -h[axis] + (2 * k + 1) as f64 * half_piece;
                    (c, radius)
                })
                .collect()
        }
        Shape::Sphere { radius_m } => vec![(Point3::origin(), radius_m)],
    }
}

/// Pieces of at most `piece_m` (at least one, at most [`MAX_BALLS`]) along `length_m`.
fn pieces(length_m: f64, piece_m: f64) -> usize {
    let n = (length_m / piece_m).ceil();
    if n.is_finite() && n >= 1.0 {
        (n as usize).min(MAX_BALLS)
    } else {
        1
    }
}

/// One moving collision primitive of the robot, with its bounds.
#[derive(Clone)]
pub(crate) struct ColliderBound {
    /// Index of the link in [`Robot::links`].
    pub link: usize,
    /// Its pose in the link frame.
    pub link_from_shape: Iso3,
    /// The parry shape's pose in the primitive's frame.
    pub shape_from_parry: Iso3,
    /// The parry shape.
    pub parry: SharedShape,
    /// Ball cover in the primitive's frame.
    pub balls: Vec<(Point3, f64)>,
    /// Radius of a ball about the primitive's origin that holds it, metres.
    pub radius_m: f64,
    /// For each arm axis, a bound on the distance of any point of the primitive from that axis,
    /// in every configuration, metres (0 for axes that do not move it): a joint step `Δq` moves
    /// no point of the primitive by more than `Σ_j |Δq_j| lever_m[j]`.
    pub lever_m: [f64; 6],
}

/// The robot's moving primitives (in [`Robot::placed_shapes`] order) with their bounds, for one
/// gripper opening.
#[derive(Clone)]
pub(crate) struct RobotBounds {
    pub colliders: Vec<ColliderBound>,
}

impl RobotBounds {
    /// Bounds for `robot` with the jaws `gripper_width_m` apart. Primitives of links no arm axis
    /// moves are left out, as the exact check leaves them out.
    pub fn new(robot: &Robot, gripper_width_m: f64) -> Self {
        let seg = link_segments(robot);
        let q0: Joints = [0.0; 6];
        let poses = robot.link_poses(&q0, gripper_width_m);
        let links = robot.links();
        // Which arm axis (if any) sits between a link and its parent: the relative pose changes
        // when that axis turns. Found by moving each axis, so no joint ordering is assumed.
        let relative = |p: &[Iso3], i: usize| links[i].parent.map(|par| p[par].inverse() * p[i]);
        let mut axis_of: Vec<Option<usize>> = vec![None; links.len()];
        for j in 0..6 {
            let mut q = q0;
            q[j] = 0.3;
            let moved = robot.link_poses(&q, gripper_width_m);
            for (i, axis) in axis_of.iter_mut().enumerate() {
                if let (Some(a), Some(b)) = (relative(&poses, i), relative(&moved, i))
                    && ((a.translation.vector - b.translation.vector).norm() > 1e-12
                        || a.rotation.angle_to(&b.rotation) > 1e-12)
                {
                    *axis = Some(j);
                }
            }
        }
        let mut colliders = Vec::new();
        for (i, link) in links.iter().enumerate() {
            if seg[i] == 0 {
                continue;
            }
            for c in &link.colliders {
                let radius_m = c.shape.bounding_radius_m();
                // Walk to the root: the distance from the primitive's centre to each axis origin
                // above it is at most the sum of the fixed distances between consecutive axis
                // origins (each pair is rigidly joined), plus the primitive's radius.
                let mut lever_m = [0.0_f64; 6];
                let mut from = poses[i] * c.link_from_shape * Point3::origin();
                let mut reach_m = 0.0_f64;
                let mut a = i;
                while let Some(parent) = links[a].parent {
                    if let Some(j) = axis_of[a] {
                        let axis_origin = poses[a] * Point3::origin();
                        reach_m += (from - axis_origin).norm();
                        lever_m[j] = lever_m[j].max(reach_m + radius_m);
                        from = axis_origin;
                    }
                    a = parent;
                }
                let (shape_from_parry, parry) = c.shape.to_parry();
                colliders.push(ColliderBound {
                    link: i,
                    link_from_shape: c.link_from_shape,
                    shape_from_parry,
                    parry,
                    balls: ball_cover(&c.shape),
                    radius_m,
                    lever_m,
                });
            }
        }
        Self { colliders }
    }
}

/// How a point's distance to an obstacle is bounded.
#[derive(Clone, Copy)]
enum PointBound {
    /// Parry's closed-form point query on the shape itself (balls, boxes, cylinders, capsules).
    Exact,
    /// The distance to the shape's local bounding box (any other shape).
    Aabb { mins: Point3, maxs: Point3 },
}

/// An obstacle prepared for distance lower bounds (the exact check's broad phase, the cell's
/// contact check): its inverse pose, an enclosing ball and a point-distance test.
#[derive(Clone)]
pub struct ObstacleBound {
    shape_from_world: Iso3,
    shape: SharedShape,
    point: PointBound,
    /// Centre of a ball holding the obstacle (world).
    pub(crate) centre: Point3,
    /// Its radius, metres.
    pub(crate) radius_m: f64,
    /// Whether parry's distance query supports this shape against the robot's primitives
    /// (support-map shapes always are); if not the exact check treats every pair as a contact,
    /// as parry's error does.
    pub(crate) supported: bool,
}

impl ObstacleBound {
    /// Prepares `o`.
    pub fn new(o: &ExactObstacle) -> Self {
        Self::from_parts(&o.world_from_shape, &o.shape)
    }

    /// Prepares the parry shape `shape` placed at `world_from_shape`.
    pub fn from_parts(world_from_shape: &Iso3, shape: &SharedShape) -> Self {
        let o = ExactObstacle {
            name: String::new(),
            world_from_shape: *world_from_shape,
            shape: shape.clone(),
        };
        let aabb = o.shape.compute_local_aabb();
        let centre_local = aabb.center();
        let point = match o.shape.shape_type() {
            ShapeType::Ball | ShapeType::Cuboid | ShapeType::Cylinder | ShapeType::Capsule => {
                PointBound::Exact
            }
            _ => PointBound::Aabb {
                mins: aabb.mins,
                maxs: aabb.maxs,
            },
        };
        let supported = o.shape.as_support_map().is_some() || {
            // Composite shapes: ask parry once with a ball standing in for a robot primitive.
            let ball = SharedShape::ball(0.01);
            parry3d_f64::query::distance(
                &Iso3::identity(),
                ball.as_ref(),
                &o.world_from_shape,
                o.shape.as_ref(),
            )
            .is_ok()
        };
        Self {
            shape_from_world: o.world_from_shape.inverse(),
            shape: o.shape.clone(),
            point,
            centre: o.world_from_shape * centre_local,
            radius_m: aabb.half_extents().norm(),
            supported,
        }
    }

    /// A lower bound on the distance from `p_world` to the obstacle (0 inside), metres, before
    /// the margin.
    pub(crate) fn point_distance(&self, p_world: &Point3) -> f64 {
        let p = self.shape_from_world * p_world;
        match self.point {
            PointBound::Exact => self.shape.distance_to_local_point(&p, true),
            PointBound::Aabb { mins, maxs } => {
                let dx = (mins.x - p.x).max(p.x - maxs.x).max(0.0);
                let dy = (mins.y - p.y).max(p.y - maxs.y).max(0.0);
                let dz = (mins.z - p.z).max(p.z - maxs.z).max(0.0);
                (dx * dx + dy * dy + dz * dz).sqrt()
            }
        }
    }

    /// A lower bound on the distance between the balls `balls_world` (their union holds a robot
    /// primitive) and the obstacle, margin included.
    pub(crate) fn balls_distance(&self, balls_world: &[(Point3, f64)]) -> f64 {
        balls_world
            .iter()
            .map(|(c, r)| self.point_distance(c) - r)
            .fold(f64::INFINITY, f64::min)
            - BOUND_MARGIN_M
    }

    /// A lower bound from the two enclosing balls only (cheap), margin included.
    pub(crate) fn ball_distance(&self, centre: &Point3, radius_m: f64) -> f64 {
        (centre - self.centre).norm() - radius_m - self.radius_m - BOUND_MARGIN_M
    }
}

/// A lower bound on the distance between a robot primitive placed at `world_from_shape` and an
/// obstacle with exact geometry, metres: the primitive's ball cover against the obstacle (closed
/// form for balls, boxes, cylinders and capsules, its bounding box otherwise).
///
/// Never above the distance parry's `query::distance` reports for the pair, so a positive bound
/// proves the pair apart without the exact query (what the cell's contact check relies on).
pub fn shape_distance_lower_bound(
    shape: &Shape,
    world_from_shape: &Iso3,
    obstacle: &ExactObstacle,
) -> f64 {
    ObstacleBound::new(obstacle).shape_lower_bound_m(shape, world_from_shape)
}

impl ObstacleBound {
    /// [`shape_distance_lower_bound`] for this prepared obstacle (prepare once, test many
    /// primitives): the enclosing balls first, the ball cover only when those touch.
    pub fn shape_lower_bound_m(&self, shape: &Shape, world_from_shape: &Iso3) -> f64 {
        if !self.supported {
            return f64::NEG_INFINITY;
        }
        let centre = world_from_shape * Point3::origin();
        let coarse = self.ball_distance(&centre, shape.bounding_radius_m());
        if coarse > 0.0 {
            return coarse;
        }
        let balls: Vec<(Point3, f64)> = ball_cover(shape)
            .into_iter()
            .map(|(c, r)| (world_from_shape * c, r))
            .collect();
        self.balls_distance(&balls).max(coarse)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Every point of a primitive lies inside one of its balls.
    #[test]
    fn ball_covers_hold_their_shapes() {
        let shapes = [
            Shape::Capsule {
                radius_m: 0.05,
                half_length_m: 0.3,
            },
            Shape::Cylinder {
                radius_m: 0.2,
                half_length_m: 0.02,
            },
            Shape::Box {
                half_extents_m: Vector3::new(0.3, 0.05, 0.1),
            },
            Shape::Sphere { radius_m: 0.1 },
        ];
        for shape in shapes {
            let balls = ball_cover(&shape);
            let (from_parry, parry) = shape.to_parry();
            let aabb = parry.compute_aabb(&from_parry);
            let n = 24;
            for i in 0..=n {
                for j in 0..=n {
                    for k in 0..=n {
                        let t = |a: f64, b: f64, s: usize| a + (b - a) * s as f64 / n as f64;
                        let p = Point3::new(
                            t(aabb.mins.x, aabb.maxs.x, i),
                            t(aabb.mins.y, aabb.maxs.y, j),
                            t(aabb.mins.z, aabb.maxs.z, k),
                        );
                        let inside = parry.contains_point(&from_parry, &p);
                        if inside {
                            assert!(
                                balls.iter().any(|(c, r)| (p - c).norm() <= r + 1e-12),
                                "{shape:?}: {p} outside every ball"
                            );
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod lever_tests {
    use super::*;

    #[test]
    fn levers_bound_the_motion_of_every_primitive() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../worlds/robots/manutec_r3.urdf");
        let robot = Robot::from_urdf_file(&path).unwrap();
        for width in [0.0, robot.gripper().max_width_m] {
            let rb = RobotBounds::new(&robot, width);
            let mut seed = 1u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..2000 {
                let qa: Joints = std::array::from_fn(|_| (rnd() - 0.5) * 6.0);
                let qb: Joints = std::array::from_fn(|j| qa[j] + (rnd() - 0.5) * 0.4);
                let (pa, pb) = (robot.link_poses(&qa, width), robot.link_poses(&qb, width));
                for cb in &rb.colliders {
                    let bound: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs() * cb.lever_m[j]).sum();
                    for (c, r) in &cb.balls {
                        for d in [-1.0, 1.0] {
                            let p = c + nalgebra::Vector3::new(d * r, 0.0, 0.0);
                            let a = pa[cb.link] * cb.link_from_shape * p;
                            let b = pb[cb.link] * cb.link_from_shape * p;
                            assert!(
                                (a - b).norm() <= bound + 1e-9,
                                "link {}: moved {} > bound {bound}, levers {:?}",
                                robot.links()[cb.link].name,
                                (a - b).norm(),
                                cb.lever_m
                            );
                        }
                    }
                }
            }
        }
    }
}
