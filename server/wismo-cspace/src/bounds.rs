//! Bounding volumes for the exact check's broad phase: ball covers of the robot's collision
//! primitives, per-joint levers that bound how far a primitive moves for a joint step, and cheap
//! distance bounds between balls and an obstacle, four balls at a time (SIMD lanes).
//!
//! Every *lower* bound here is below the distance parry would report (less a margin that
//! absorbs parry's own rounding and the fast forward kinematics' rounding), so a pair whose
//! bound is above a threshold needs no exact query. *Upper* bounds (a ball inside the primitive
//! and the exact distance from its centre to a box, cylinder, ball or capsule obstacle) bound
//! the true distance from above; the exact check only uses them to decide which samples to
//! look at again, and verifies what they promise.

use parry3d_f64::query;
use parry3d_f64::shape::{ShapeType, SharedShape};
use wide::f64x4;
use wismo_robot::{Iso3, LinkChain, Point3, RigidMat, Robot, Shape};

use crate::obstacle::ExactObstacle;

/// Subtracted from every lower bound, metres: covers parry's rounding (its distances agree with
/// the geometric ones far below this) so a bound never exceeds the value parry computes.
pub(crate) const BOUND_MARGIN_M: f64 = 1e-6;

/// Allowance between an upper bound on the true distance and parry's value for the same pair,
/// relative and absolute: GJK stops once its bounds agree to `√(100 ε)` relative, yet parry's
/// distance was seen 10 µm above the true one (3.06 mm for 3.05 mm, a ball near a cylinder's
/// rim) and 2 µm above FCL's on a planned motion.
/// Upper bounds only choose which samples to look at again; a broken promise costs a second
/// walk, not a wrong answer.
pub(crate) const UPPER_REL: f64 = 1e-3;
pub(crate) const UPPER_ABS_M: f64 = 1e-4;

/// Most balls used to cover one primitive (three SIMD batches of four).
const MAX_BALLS: usize = 12;

/// Longest piece of a capsule's or cylinder's axis one ball covers, as a fraction of the radius:
/// each ball then exceeds the primitive by at most `r (√(1 + 0.3²) − 1)`, 4.4 % of its radius.
const PIECE_OF_RADIUS: f64 = 0.6;

/// One ball of a primitive's cover, in the primitive's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct CoverBall {
    /// Centre (inside the primitive).
    pub centre: Point3,
    /// Radius of a ball about `centre` that holds its part of the primitive (the cover).
    pub outer_m: f64,
    /// Radius of a ball about `centre` that lies inside the primitive (upper bounds).
    pub inner_m: f64,
}

/// Balls whose union contains `shape` (in the shape's own frame), with inner radii.
///
/// Capsules: centres spaced at most `0.6 r` along the core, both ends included, each holding
/// the slab of the capsule nearest it (`√(r² + (piece/2)²)`; the end balls hold the caps).
/// Cylinders: the same over slabs, centres in the slabs' middles. Boxes: cut along their two
/// longest edges into pieces no longer than the shortest edge. Spheres: themselves.
pub(crate) fn cover(shape: &Shape) -> Vec<CoverBall> {
    let ball = |centre: Point3, outer_m: f64, inner_m: f64| CoverBall {
        centre,
        outer_m,
        inner_m: inner_m.max(0.0),
    };
    match *shape {
        Shape::Capsule {
            radius_m: r,
            half_length_m: h,
        } => {
            if h <= 0.0 {
                return vec![ball(Point3::origin(), r, r)];
            }
            let n = pieces(2.0 * h, PIECE_OF_RADIUS * r, MAX_BALLS - 1);
            let piece = 2.0 * h / n as f64;
            let outer = r.hypot(0.5 * piece);
            (0..=n)
                .map(|k| ball(Point3::new(0.0, 0.0, -h + k as f64 * piece), outer, r))
                .collect()
        }
        Shape::Cylinder {
            radius_m: r,
            half_length_m: h,
        } => {
            let n = pieces(2.0 * h, PIECE_OF_RADIUS * r, MAX_BALLS);
            let half_piece = h / n as f64;
            let outer = r.hypot(half_piece);
            (0..n)
                .map(|k| {
                    let z = -h + (2 * k + 1) as f64 * half_piece;
                    ball(Point3::new(0.0, 0.0, z), outer, r.min(h - z.abs()))
                })
                .collect()
        }
        Shape::Box { half_extents_m: he } => {
            // Cut the two longest edges into pieces no longer than the shortest edge (at most
            // MAX_BALLS pieces in all, shared in proportion).
            let mut order = [0usize, 1, 2];
            order.sort_by(|&a, &b| he[b].total_cmp(&he[a]));
            let shortest = he[order[2]].max(1e-9);
            let mut n = [1usize; 3];
            n[order[0]] = pieces(2.0 * he[order[0]], 2.0 * shortest, MAX_BALLS);
            n[order[1]] = pieces(2.0 * he[order[1]], 2.0 * shortest, MAX_BALLS / n[order[0]]);
            let half: [f64; 3] = std::array::from_fn(|a| he[a] / n[a] as f64);
            let outer = (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt();
            let inner = half[0].min(half[1]).min(half[2]);
            let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
            for i in 0..n[0] {
                for j in 0..n[1] {
                    for k in 0..n[2] {
                        let at = |a: usize, m: usize| -he[a] + (2 * m + 1) as f64 * half[a];
                        out.push(ball(
                            Point3::new(at(0, i), at(1, j), at(2, k)),
                            outer,
                            inner,
                        ));
                    }
                }
            }
            out
        }
        Shape::Sphere { radius_m } => vec![ball(Point3::origin(), radius_m, radius_m)],
    }
}

/// Balls whose union contains `shape` (in the shape's own frame): centres and radii, metres.
///
/// Capsules are covered by balls centred on their core segment, at most `0.6 r` apart and at
/// both of its ends; cylinders by the balls of equal slabs; boxes by the balls of a grid of
/// pieces no longer than the shortest edge; spheres by themselves.
pub fn ball_cover(shape: &Shape) -> Vec<(Point3, f64)> {
    cover(shape)
        .into_iter()
        .map(|b| (b.centre, b.outer_m))
        .collect()
}

/// Pieces of at most `piece_m` (at least one, at most `most`) along `length_m`.
fn pieces(length_m: f64, piece_m: f64, most: usize) -> usize {
    let n = (length_m / piece_m).ceil();
    if n.is_finite() && n >= 1.0 {
        (n as usize).clamp(1, most.max(1))
    } else {
        1
    }
}

/// Four points (one per SIMD lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Points4 {
    pub x: f64x4,
    pub y: f64x4,
    pub z: f64x4,
}

impl Points4 {
    /// `m` applied to each of the four points.
    #[inline]
    pub fn transformed(&self, m: &RigidMat) -> Points4 {
        let r = &m.rot;
        let row = |i: usize| {
            self.x * f64x4::splat(r[i][0])
                + self.y * f64x4::splat(r[i][1])
                + self.z * f64x4::splat(r[i][2])
                + f64x4::splat(m.t[i])
        };
        Points4 {
            x: row(0),
            y: row(1),
            z: row(2),
        }
    }
}

/// A primitive's ball cover laid out for SIMD: batches of four centres (the last one padded by
/// repeating its last ball, which changes no minimum), in the frame of the primitive's link,
/// with one outer radius (the largest ball's: every ball is grown to it) and one inner radius
/// (the smallest inner ball's), so a bound needs one square root per primitive.
#[derive(Clone, Debug)]
pub(crate) struct BallBatches {
    pub centres: Vec<Points4>,
    pub outer_m: f64,
    pub inner_m: f64,
}

impl BallBatches {
    fn new(balls: &[CoverBall], link_from_shape: &Iso3) -> Self {
        let mut out = BallBatches {
            centres: Vec::new(),
            outer_m: balls.iter().map(|b| b.outer_m).fold(0.0, f64::max),
            inner_m: balls
                .iter()
                .map(|b| b.inner_m)
                .fold(f64::INFINITY, f64::min),
        };
        for chunk in balls.chunks(4) {
            let at = |k: usize| chunk[k.min(chunk.len() - 1)];
            let c: [Point3; 4] = std::array::from_fn(|k| link_from_shape * at(k).centre);
            out.centres.push(Points4 {
                x: f64x4::from(c.map(|p| p.x)),
                y: f64x4::from(c.map(|p| p.y)),
                z: f64x4::from(c.map(|p| p.z)),
            });
        }
        out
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
    /// The primitive, and its pose in the link frame as a matrix.
    pub shape: Shape,
    pub link_from_shape_mat: RigidMat,
    /// Ball cover, in the link's frame, batched.
    pub balls: BallBatches,
    /// Centre of a ball that holds the primitive, in the link's frame.
    pub centre_in_link: Point3,
    /// Its radius, metres.
    pub radius_m: f64,
    /// For each arm axis, a bound on the distance of any point of the primitive from that axis,
    /// in every configuration, metres (0 for axes that do not move it): a joint step `Δq` moves
    /// no point of the primitive by more than `Σ_j |Δq_j| lever_m[j]`.
    pub lever_m: [f64; 6],
}

/// The robot's moving primitives (in [`Robot::placed_shapes`] order) with their bounds, for one
/// gripper opening, and the robot's fast forward kinematics.
#[derive(Clone)]
pub(crate) struct RobotBounds {
    pub chain: LinkChain,
    pub colliders: Vec<ColliderBound>,
}

impl RobotBounds {
    /// Bounds for `robot` with the jaws `gripper_width_m` apart. Primitives of links no arm axis
    /// moves are left out, as the exact check leaves them out.
    pub fn new(robot: &Robot, gripper_width_m: f64) -> Self {
        let chain = robot.link_chain();
        let mut frames = vec![RigidMat::IDENTITY; chain.len()];
        chain.world_from_links(&[0.0; 6], gripper_width_m, &mut frames);
        let links = robot.links();
        let mut colliders = Vec::new();
        for (i, link) in links.iter().enumerate() {
            if !chain.moved_by_arm(i) {
                continue;
            }
            for c in &link.colliders {
                let radius_m = c.shape.bounding_radius_m();
                // Walk to the root: the distance from the primitive's centre to each axis origin
                // above it is at most the sum of the fixed distances between consecutive axis
                // origins (each pair is rigidly joined), plus the primitive's radius.
                let mut lever_m = [0.0_f64; 6];
                let centre_in_link = c.link_from_shape * Point3::origin();
                let mut from = frames[i].apply_point(&centre_in_link);
                let mut reach_m = 0.0_f64;
                let mut a = i;
                while let Some(parent) = chain.parent(a) {
                    if let Some(j) = chain.arm_axis(a) {
                        let axis_origin = Point3::from(frames[a].t);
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
                    shape: c.shape,
                    link_from_shape_mat: RigidMat::from_iso(&c.link_from_shape),
                    balls: BallBatches::new(&cover(&c.shape), &c.link_from_shape),
                    centre_in_link,
                    radius_m,
                    lever_m,
                });
            }
        }
        Self { chain, colliders }
    }
}

/// How a point's distance to an obstacle is computed, in the obstacle's frame.
#[derive(Clone, Copy, Debug)]
enum PointBound {
    /// A cuboid of these half extents: exact.
    Cuboid { half: [f64; 3] },
    /// Parry's cylinder (axis y): exact.
    Cylinder { radius_m: f64, half_height_m: f64 },
    /// A ball: exact.
    Ball { radius_m: f64 },
    /// A capsule (core segment `a`–`b`): exact.
    Capsule {
        a: [f64; 3],
        ab: [f64; 3],
        inv_len2: f64,
        radius_m: f64,
    },
    /// The distance to the shape's local bounding box (any other shape): a lower bound only.
    Aabb { mins: [f64; 3], maxs: [f64; 3] },
}

/// An obstacle prepared for distance bounds (the exact check's broad phase, the cell's contact
/// check): its inverse pose and a point-distance test.
#[derive(Clone)]
pub struct ObstacleBound {
    shape_from_world: RigidMat,
    point: PointBound,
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
        let aabb = shape.compute_local_aabb();
        let arr = |p: &Point3| [p.x, p.y, p.z];
        let point = match shape.shape_type() {
            ShapeType::Cuboid => {
                let h = shape
                    .as_cuboid()
                    .map_or(aabb.half_extents(), |c| c.half_extents);
                PointBound::Cuboid {
                    half: [h.x, h.y, h.z],
                }
            }
            ShapeType::Cylinder => match shape.as_cylinder() {
                Some(c) => PointBound::Cylinder {
                    radius_m: c.radius,
                    half_height_m: c.half_height,
                },
                None => PointBound::Aabb {
                    mins: arr(&aabb.mins),
                    maxs: arr(&aabb.maxs),
                },
            },
            ShapeType::Ball => match shape.as_ball() {
                Some(b) => PointBound::Ball { radius_m: b.radius },
                None => PointBound::Aabb {
                    mins: arr(&aabb.mins),
                    maxs: arr(&aabb.maxs),
                },
            },
            ShapeType::Capsule => match shape.as_capsule() {
                Some(c) => {
                    let ab = c.segment.b - c.segment.a;
                    let len2 = ab.norm_squared();
                    PointBound::Capsule {
                        a: arr(&c.segment.a),
                        ab: [ab.x, ab.y, ab.z],
                        inv_len2: if len2 > 0.0 { 1.0 / len2 } else { 0.0 },
                        radius_m: c.radius,
                    }
                }
                None => PointBound::Aabb {
                    mins: arr(&aabb.mins),
                    maxs: arr(&aabb.maxs),
                },
            },
            _ => PointBound::Aabb {
                mins: arr(&aabb.mins),
                maxs: arr(&aabb.maxs),
            },
        };
        let supported = shape.as_support_map().is_some() || {
            // Composite shapes: ask parry once with a ball standing in for a robot primitive.
            let ball = SharedShape::ball(0.01);
            parry3d_f64::query::distance(
                &Iso3::identity(),
                ball.as_ref(),
                world_from_shape,
                shape.as_ref(),
            )
            .is_ok()
        };
        Self {
            shape_from_world: RigidMat::from_iso(&world_from_shape.inverse()),
            point,
            supported,
        }
    }

    /// Whether [`ObstacleBound::point_distances_sq`] is the exact distance (then a ball inside a
    /// primitive gives an upper bound on the primitive's distance), not only a lower bound.
    pub(crate) fn exact_points(&self) -> bool {
        !matches!(self.point, PointBound::Aabb { .. })
    }

    /// The squared distances from four world points to the obstacle (0 inside), metres², before
    /// the margin: exact for boxes, cylinders, balls and capsules, a lower bound otherwise.
    #[inline]
    pub(crate) fn point_distances_sq(&self, world: &Points4) -> f64x4 {
        let p = world.transformed(&self.shape_from_world);
        let zero = f64x4::ZERO;
        match self.point {
            PointBound::Cuboid { half } => {
                let dx = (p.x.abs() - f64x4::splat(half[0])).fast_max(zero);
                let dy = (p.y.abs() - f64x4::splat(half[1])).fast_max(zero);
                let dz = (p.z.abs() - f64x4::splat(half[2])).fast_max(zero);
                dx * dx + dy * dy + dz * dz
            }
            PointBound::Cylinder {
                radius_m,
                half_height_m,
            } => {
                let radial = (p.x * p.x + p.z * p.z).sqrt();
                let dr = (radial - f64x4::splat(radius_m)).fast_max(zero);
                let dy = (p.y.abs() - f64x4::splat(half_height_m)).fast_max(zero);
                dr * dr + dy * dy
            }
            PointBound::Ball { radius_m } => {
                let d = ((p.x * p.x + p.y * p.y + p.z * p.z).sqrt() - f64x4::splat(radius_m))
                    .fast_max(zero);
                d * d
            }
            PointBound::Capsule {
                a,
                ab,
                inv_len2,
                radius_m,
            } => {
                let (ax, ay, az) = (
                    p.x - f64x4::splat(a[0]),
                    p.y - f64x4::splat(a[1]),
                    p.z - f64x4::splat(a[2]),
                );
                let (bx, by, bz) = (
                    f64x4::splat(ab[0]),
                    f64x4::splat(ab[1]),
                    f64x4::splat(ab[2]),
                );
                let t = ((ax * bx + ay * by + az * bz) * f64x4::splat(inv_len2))
                    .fast_max(zero)
                    .fast_min(f64x4::ONE);
                let (ex, ey, ez) = (ax - t * bx, ay - t * by, az - t * bz);
                let d =
                    ((ex * ex + ey * ey + ez * ez).sqrt() - f64x4::splat(radius_m)).fast_max(zero);
                d * d
            }
            PointBound::Aabb { mins, maxs } => {
                let d = |v: f64x4, lo: f64, hi: f64| {
                    (f64x4::splat(lo) - v)
                        .fast_max(v - f64x4::splat(hi))
                        .fast_max(zero)
                };
                let (dx, dy, dz) = (
                    d(p.x, mins[0], maxs[0]),
                    d(p.y, mins[1], maxs[1]),
                    d(p.z, mins[2], maxs[2]),
                );
                dx * dx + dy * dy + dz * dz
            }
        }
    }

    /// The distance from `p_world` to the obstacle (0 inside), metres, before the margin: exact
    /// for boxes, cylinders, balls and capsules, a lower bound otherwise (scalar).
    #[inline]
    pub(crate) fn point_distance(&self, p_world: &Point3) -> f64 {
        let [x, y, z] = self
            .shape_from_world
            .apply([p_world.x, p_world.y, p_world.z]);
        match self.point {
            PointBound::Cuboid { half } => {
                let dx = (x.abs() - half[0]).max(0.0);
                let dy = (y.abs() - half[1]).max(0.0);
                let dz = (z.abs() - half[2]).max(0.0);
                (dx * dx + dy * dy + dz * dz).sqrt()
            }
            PointBound::Cylinder {
                radius_m,
                half_height_m,
            } => {
                // Plain square roots: glibc's `hypot` guards against overflow at a cost these
                // magnitudes never need.
                let dr = ((x * x + z * z).sqrt() - radius_m).max(0.0);
                let dy = (y.abs() - half_height_m).max(0.0);
                (dr * dr + dy * dy).sqrt()
            }
            PointBound::Ball { radius_m } => ((x * x + y * y + z * z).sqrt() - radius_m).max(0.0),
            _ => {
                let p = Points4 {
                    x: f64x4::splat(x),
                    y: f64x4::splat(y),
                    z: f64x4::splat(z),
                };
                // The general shapes through the batch, in the obstacle frame already.
                let local = ObstacleBound {
                    shape_from_world: RigidMat::IDENTITY,
                    point: self.point,
                    supported: self.supported,
                };
                local.point_distances_sq(&p).to_array()[0].sqrt()
            }
        }
    }

    /// Lower and upper bounds on the distance between a primitive and the obstacle, from the
    /// primitive's ball cover placed in the world (`centres`; radii as in `balls`): the lower
    /// one with the margin, the upper one (the true distance's, `+∞` when the point distance is
    /// only a bound) without.
    #[inline]
    pub(crate) fn cover_bounds(&self, centres: &[Points4], balls: &BallBatches) -> (f64, f64) {
        let mut least = f64x4::splat(f64::INFINITY);
        for c in centres {
            least = least.fast_min(self.point_distances_sq(c));
        }
        let d = least
            .to_array()
            .into_iter()
            .fold(f64::INFINITY, f64::min)
            .sqrt();
        let upper = if self.exact_points() {
            (d - balls.inner_m).max(0.0)
        } else {
            f64::INFINITY
        };
        (d - balls.outer_m - BOUND_MARGIN_M, upper)
    }

    /// For a box or cylinder obstacle, lower and upper bounds on its distance from `shape`
    /// placed at `obstacle_from_shape` (the lower one with the margin), or `None` for other
    /// obstacles.
    ///
    /// Lower: the distance between the obstacle and the primitive's bounding box in the
    /// obstacle's axes: for a box the gaps between their intervals on each axis; for a cylinder
    /// the gap along its axis and the gap between its radius and the box's nearest point to
    /// the axis. Exact for a primitive whose nearest face, edge or corner is parallel to the
    /// obstacle's faces (a jaw above a table, or above a probe's top). Upper: the exact
    /// distance from the obstacle to the primitive's point farthest toward it.
    pub(crate) fn axis_bounds(
        &self,
        shape: &Shape,
        obstacle_from_shape: &RigidMat,
    ) -> Option<(f64, f64)> {
        let mut r = obstacle_from_shape.rot;
        let mut c = obstacle_from_shape.t;
        if let PointBound::Cylinder { .. } = self.point {
            // The cylinder is the same turned about its axis (y): turn the frame so that one
            // of the primitive's axes lies in the x–y plane, which makes the bounding box of
            // an upright primitive its own.
            let j = usize::from(!matches!(shape, Shape::Box { .. })) * 2;
            let (ux, uz) = (r[0][j], r[2][j]);
            let n = (ux * ux + uz * uz).sqrt();
            if n > 1e-9 {
                let (cos, sin) = (ux / n, uz / n);
                let turn = |x: f64, z: f64| (cos * x + sin * z, -sin * x + cos * z);
                (c[0], c[2]) = turn(c[0], c[2]);
                let [row_x, _, row_z] = &mut r;
                for (x, z) in row_x.iter_mut().zip(row_z.iter_mut()) {
                    (*x, *z) = turn(*x, *z);
                }
            }
        }
        let r = &r;
        let reach = reach_along_axes(shape, r);
        let (gap, lower) = match self.point {
            PointBound::Cuboid { half } => {
                let gap: [f64; 3] = std::array::from_fn(|i| {
                    (c[i].abs() - half[i] - reach[i]).max(0.0) * c[i].signum()
                });
                (gap, dot(gap, gap).sqrt())
            }
            PointBound::Cylinder {
                radius_m,
                half_height_m,
            } => {
                // The box's nearest point to the axis (y) in the x–z plane.
                let near = |v: f64, e: f64| v.signum() * (v.abs() - e).max(0.0);
                let (nx, nz) = (near(c[0], reach[0]), near(c[2], reach[2]));
                let radial = (nx * nx + nz * nz).sqrt();
                let gr = (radial - radius_m).max(0.0);
                let gy = (c[1].abs() - half_height_m - reach[1]).max(0.0) * c[1].signum();
                let k = if radial > 0.0 { gr / radial } else { 0.0 };
                ([nx * k, gy, nz * k], (gr * gr + gy * gy).sqrt())
            }
            _ => return None,
        };
        if lower <= 0.0 {
            return Some((-BOUND_MARGIN_M, f64::INFINITY));
        }
        let d = [-gap[0] / lower, -gap[1] / lower, -gap[2] / lower];
        let p = support_point(shape, r, c, d);
        let local = ObstacleBound {
            shape_from_world: RigidMat::IDENTITY,
            point: self.point,
            supported: self.supported,
        };
        let upper = local.point_distance(&Point3::new(p[0], p[1], p[2]));
        Some((lower - BOUND_MARGIN_M, upper))
    }

    /// [`ObstacleBound::axis_bounds`] for `shape` placed at `world_from_shape`.
    #[inline]
    pub(crate) fn axis_bounds_world(
        &self,
        shape: &Shape,
        world_from_shape: &RigidMat,
    ) -> Option<(f64, f64)> {
        if !matches!(
            self.point,
            PointBound::Cuboid { .. } | PointBound::Cylinder { .. }
        ) {
            return None;
        }
        self.axis_bounds(shape, &self.shape_from_world.compose(world_from_shape))
    }

    /// A lower bound from a ball holding the primitive (cheap), margin included: the distance
    /// from its centre to the obstacle less its radius.
    #[inline]
    pub(crate) fn ball_distance(&self, centre: &Point3, radius_m: f64) -> f64 {
        self.point_distance(centre) - radius_m - BOUND_MARGIN_M
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Half the extent of `shape` (rotated by `r` into some frame) along that frame's axes.
fn reach_along_axes(shape: &Shape, r: &[[f64; 3]; 3]) -> [f64; 3] {
    match *shape {
        Shape::Sphere { radius_m } => [radius_m; 3],
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => std::array::from_fn(|i| r[i][2].abs() * half_length_m + radius_m),
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => std::array::from_fn(|i| {
            let a = r[i][2];
            a.abs() * half_length_m + radius_m * (1.0 - a * a).max(0.0).sqrt()
        }),
        Shape::Box { half_extents_m: e } => {
            std::array::from_fn(|i| r[i][0].abs() * e.x + r[i][1].abs() * e.y + r[i][2].abs() * e.z)
        }
    }
}

/// A point of `shape` (rotated by `r`, centred at `c`) farthest along the unit direction `d`.
fn support_point(shape: &Shape, r: &[[f64; 3]; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    let col = |j: usize| [r[0][j], r[1][j], r[2][j]];
    let sign = |v: f64| if v >= 0.0 { 1.0 } else { -1.0 };
    let add =
        |p: [f64; 3], v: [f64; 3], k: f64| [p[0] + k * v[0], p[1] + k * v[1], p[2] + k * v[2]];
    match *shape {
        Shape::Sphere { radius_m } => add(c, d, radius_m),
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => {
            let a = col(2);
            add(add(c, a, sign(dot(a, d)) * half_length_m), d, radius_m)
        }
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => {
            let a = col(2);
            let along = dot(a, d);
            let p = add(c, a, sign(along) * half_length_m);
            let radial = add(d, a, -along);
            let n = dot(radial, radial).sqrt();
            if n > 1e-12 {
                add(p, radial, radius_m / n)
            } else {
                p
            }
        }
        Shape::Box { half_extents_m: e } => {
            let mut p = c;
            for (j, ej) in [e.x, e.y, e.z].into_iter().enumerate() {
                let cj = col(j);
                p = add(p, cj, sign(dot(cj, d)) * ej);
            }
            p
        }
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
    /// primitives): the enclosing ball first, the ball cover only when that touches.
    pub fn shape_lower_bound_m(&self, shape: &Shape, world_from_shape: &Iso3) -> f64 {
        if !self.supported {
            return f64::NEG_INFINITY;
        }
        let centre = world_from_shape * Point3::origin();
        let coarse = self.ball_distance(&centre, shape.bounding_radius_m());
        if coarse > 0.0 {
            return coarse;
        }
        let balls = BallBatches::new(&cover(shape), &Iso3::identity());
        let m = RigidMat::from_iso(world_from_shape);
        let centres: Vec<Points4> = balls.centres.iter().map(|c| c.transformed(&m)).collect();
        self.cover_bounds(&centres, &balls).0.max(coarse)
    }
}

/// The exact distance of two shapes (0 when they touch or overlap), metres: GJK on the support
/// maps of convex shapes, parry's `query::distance` otherwise (an unsupported pair counts as
/// touching). Not `query::distance` for convex pairs: for two cuboids it measures from a
/// support point to its projection, which exceeds the true distance near parallel faces (a jaw
/// resting flat on a table read millimetres away, and FCL found the contact).
pub fn shape_distance(
    pose1: &parry3d_f64::math::Isometry<f64>,
    s1: &parry3d_f64::shape::SharedShape,
    pose2: &parry3d_f64::math::Isometry<f64>,
    s2: &parry3d_f64::shape::SharedShape,
) -> f64 {
    match (s1.as_support_map(), s2.as_support_map()) {
        (Some(a), Some(b)) => {
            query::details::distance_support_map_support_map(&pose1.inv_mul(pose2), a, b)
        }
        _ => query::distance(pose1, s1.as_ref(), pose2, s2.as_ref()).unwrap_or(0.0),
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod bracket_tests;

#[cfg(test)]
mod lever_tests;
