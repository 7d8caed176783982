//! The completeness benchmark's parts, shared by `examples/completeness.rs` (the full run) and
//! `tests/completeness.rs` (a seeded few hundred queries):
//!
//! - **cells**: each shipped arm's space-lab world with its fixed objects, plus random boxes and
//!   cylinders near the world's handling positions (standing on the table or floor under them,
//!   or hanging above them);
//! - **queries**: start and goal tool poses with the hand pointing down and a free yaw, drawn at
//!   handling positions or a few centimetres from an obstacle's surface;
//! - **the reference** ([`Reference`]): an RRT-Connect of our own over the configuration family
//!   the workbench plans in (wrist centre, hand down, yaw offset from φ, IK per branch, changes
//!   of branch as joint-linear motions), every motion checked continuously against exact parry
//!   geometry (obstacles, floor, pedestal; self-contact at every sample), with a fixed iteration
//!   budget. It uses none of the planners, maps or checks it judges;
//! - **the workbench's answer** from [`Scene::plan_gross_with`] with MINPOT;
//! - **the FCL replay** (`benches/completeness_fcl.py`, python-fcl) of every returned trajectory
//!   at the configurations the exact check samples.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

use nalgebra::Vector3;
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use wismo_cspace::{
    CSpaceConfig, ExactObstacle, JointTrajectory, Planner, PlannerKind, Scene,
    exact_check_reference_samples,
};
use wismo_robot::math::{hand_down, wrap_angle};
use wismo_robot::{Geometry, Iso3, Joints, KinematicState, Point3, Robot, Shape, World};

#[path = "peers.rs"]
mod peers;
use peers::{moved_by, moving_shapes, pose_json, shape_json};

/// The worlds that set up each shipped arm (MANUTEC r3, KUKA KR 6 R900, PUMA 560).
pub const WORLDS: [&str; 3] = ["space-lab", "space-lab-kr6", "space-lab-puma"];

/// The reference's least clearance, metres: a configuration closer than this to anything counts
/// as not free, which keeps its continuous check from creeping towards contact forever (and
/// makes "solvable" a slightly stronger claim than "exactly free").
pub const MIN_CLEARANCE_M: f64 = 1e-3;

/// Within this wrist distance of the query's start or goal the reference may come as close as
/// [`MIN_CLEARANCE_M`]; elsewhere it keeps the workbench's safety padding (its map's). The
/// workbench plans the same problem: the padding along the path, and closer only on the
/// exactly checked escape from the start and approach into the goal. A path that threads a
/// gap narrower than the padding in the middle of the motion is one the workbench must refuse.
pub const END_ZONE_M: f64 = wismo_cspace::END_ZONE_M;

/// The largest displacement of any arm point between two checked configurations of the
/// reference, metres (self-contact has no distance, so this bounds its sampling gap).
const MAX_MOVE_M: f64 = 0.02;

/// The wrist travel between two IK samples along a reference edge, metres.
const EDGE_STEP_M: f64 = 0.02;

/// The yaw change between two IK samples along a reference edge, radians.
const EDGE_STEP_YAW_RAD: f64 = 0.05;

/// The largest joint change between two IK samples of an edge, radians: more is a jump (a
/// whole turn of J6, a flip near a singularity), not a motion of this configuration family.
const MAX_IK_JUMP_RAD: f64 = 0.3;

/// The reference's steering step in its metric (metres of wrist travel, 0.1 m per radian of yaw).
const STEER_M: f64 = 0.2;

/// Metres per radian of yaw in the reference's metric.
const YAW_WEIGHT_M: f64 = 0.1;

fn worlds_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../worlds")
}

/// One shipped arm in its world: the scene with the world's fixed objects, the handling
/// positions and the surfaces obstacles can stand on.
pub struct Arm {
    /// The world's name.
    pub world_name: String,
    /// The robot's name.
    pub robot_name: String,
    /// The world's fixed objects as obstacles (the movable probes are left out).
    pub base: Scene,
    /// Every named position of every object, as tool poses.
    pub handling: Vec<Iso3>,
    /// Footprints (x, y minimum and maximum) and top heights of the fixed objects.
    supports: Vec<([f64; 2], [f64; 2], f64)>,
    /// The floor height the c-space uses, metres.
    floor_z_m: f64,
}

/// Loads an arm's world with the paper grid's tables (from the world's cache, built there once).
pub fn load_arm(world_name: &str) -> Arm {
    let world = World::load(&worlds_dir().join(world_name)).expect("world loads");
    let (mut base, _) =
        Scene::from_world(&world, &CSpaceConfig::default(), false).expect("scene builds");
    for o in world.objects().iter().filter(|o| !o.fixed) {
        base.remove_obstacle(&o.name);
    }
    let mut handling = Vec::new();
    for o in world.objects() {
        for position in world.positions_of(&o.name).keys() {
            if let Ok(p) = world.resolve(&o.name, position) {
                handling.push(p);
            }
        }
    }
    assert!(!handling.is_empty(), "{world_name} has handling positions");
    let supports = base
        .exact_obstacles()
        .iter()
        .map(|o| {
            let a = o.shape.compute_aabb(&o.world_from_shape);
            ([a.mins.x, a.mins.y], [a.maxs.x, a.maxs.y], a.maxs.z)
        })
        .collect();
    let floor_z_m = base.arm().floor_z_m;
    Arm {
        world_name: world_name.to_owned(),
        robot_name: world.robot().name().to_owned(),
        base,
        handling,
        supports,
        floor_z_m,
    }
}

impl Arm {
    /// The height of the highest fixed object under (x, y), or the floor.
    fn support_z(&self, x: f64, y: f64) -> f64 {
        self.supports
            .iter()
            .filter(|(lo, hi, _)| x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1])
            .map(|s| s.2)
            .fold(self.floor_z_m, f64::max)
    }

    /// A random cell: the fixed objects and 2–5 boxes or cylinders near handling positions,
    /// named `obstacle_0` …, none within 0.35 m of the J1 axis (where they would stand on the
    /// robot's pedestal).
    pub fn random_cell(&self, rng: &mut ChaCha8Rng) -> Scene {
        let mut scene = self.base.clone();
        let n = rng.random_range(2..=5);
        for k in 0..n {
            for _attempt in 0..50 {
                let h = self.handling[rng.random_range(0..self.handling.len())].translation;
                let along = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                let off = rng.random_range(0.05..0.35);
                let (x, y) = (h.x + off * along.cos(), h.y + off * along.sin());
                let (geometry, footprint_m) = if rng.random_bool(0.6) {
                    let size = Vector3::new(
                        rng.random_range(0.04..0.4),
                        rng.random_range(0.04..0.4),
                        rng.random_range(0.05..0.5),
                    );
                    (Geometry::Box { size_m: size }, 0.5 * size.xy().norm())
                } else {
                    let radius_m = rng.random_range(0.02..0.12);
                    let height_m = rng.random_range(0.1..0.6);
                    (Geometry::Cylinder { radius_m, height_m }, radius_m)
                };
                if x.hypot(y) < 0.35 + footprint_m {
                    continue;
                }
                // Most stand on what is under them; some hang above the handling position's
                // surroundings (a shelf, a lamp), where the hand passes.
                let z = if rng.random_bool(0.7) {
                    self.support_z(x, y)
                } else {
                    h.z + rng.random_range(-0.35..0.15)
                };
                let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                let pose = wismo_robot::math::iso_from_xyz_yaw([x, y, z], yaw);
                scene.add_object(&format!("obstacle_{k}"), &pose, &geometry);
                break;
            }
        }
        scene
    }

    /// A tool pose with the hand pointing down and a yaw offset from the wrist's azimuth within
    /// ±(π/2 − 0.01) (the gripper is symmetric under a half turn, so that covers every yaw):
    /// 40 % at a handling position (± 5 cm), 60 % near a face of an obstacle. Near a face, 85 %
    /// are moved out along the face's normal (5 mm steps) until the arm, on the first served
    /// branch that reaches the pose, keeps a drawn 3–50 mm from everything (measured exactly by
    /// `reference`); the rest stay where drawn, 3–50 mm from the face, often in contact. Also
    /// says which kind it drew.
    pub fn draw_pose(
        &self,
        scene: &Scene,
        reference: &Reference<'_>,
        rng: &mut ChaCha8Rng,
    ) -> (Iso3, &'static str) {
        let robot = scene.robot();
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let rot = hand_down(yaw);
        let pose_at = |p: Point3| Iso3::from_parts(p.coords.into(), rot);
        let (tool_point, kind) = if rng.random_bool(0.4) {
            let h = self.handling[rng.random_range(0..self.handling.len())].translation;
            let j = Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            (Point3::from(h.vector + j), "handling")
        } else {
            let obstacles = scene.exact_obstacles();
            let o = &obstacles[rng.random_range(0..obstacles.len())];
            let (p, n) = near_surface(o, rng);
            let gap = rng.random_range(0.003..0.05);
            let mut point = p + n * gap;
            if rng.random_bool(0.85) {
                for k in 0..60 {
                    let candidate = p + n * (0.005 * f64::from(k));
                    let tool = pose_at(candidate);
                    let clear = scene
                        .branches()
                        .iter()
                        .find_map(|b| robot.ik_tool(&tool, *b).ok())
                        .is_some_and(|q| reference.clearance_m(&q) >= gap);
                    if clear {
                        point = candidate;
                        break;
                    }
                }
            }
            (point, "near surface")
        };
        let wrist = tool_point + rot * robot.wrist_in_tool().coords;
        let offset = wrap_angle(yaw - wrist.y.atan2(wrist.x));
        // Outside the band, the half turn of the hand is the same grip with the offset inside.
        let rot = if offset.abs() < std::f64::consts::FRAC_PI_2 - 0.01 {
            rot
        } else {
            hand_down(yaw + std::f64::consts::PI)
        };
        (Iso3::from_parts(tool_point.coords.into(), rot), kind)
    }
}

/// A point on a face of `o` (its top with probability 0.6, else a side) and the face's outward
/// normal, in the world.
fn near_surface(o: &ExactObstacle, rng: &mut ChaCha8Rng) -> (Point3, Vector3<f64>) {
    let top = rng.random_bool(0.6);
    let (local, normal) = if let Some(c) = o.shape.as_cuboid() {
        let h = c.half_extents;
        let (u, v, w) = (
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if top {
            (
                Point3::new(u * h.x, v * h.y, h.z),
                Vector3::new(0.0, 0.0, 1.0),
            )
        } else {
            let side = rng.random_range(0..4);
            let s = if side % 2 == 0 { 1.0 } else { -1.0 };
            if side < 2 {
                (
                    Point3::new(s * h.x, v * h.y, w * h.z),
                    Vector3::new(s, 0.0, 0.0),
                )
            } else {
                (
                    Point3::new(u * h.x, s * h.y, w * h.z),
                    Vector3::new(0.0, s, 0.0),
                )
            }
        }
    } else if let Some(c) = o.shape.as_cylinder() {
        // Parry's cylinders stand along their local y axis.
        let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        if top {
            let rho = c.radius * rng.random_range(0.0..1.0f64).sqrt();
            (
                Point3::new(rho * a.cos(), c.half_height, rho * a.sin()),
                Vector3::new(0.0, 1.0, 0.0),
            )
        } else {
            let w = rng.random_range(-1.0..1.0);
            (
                Point3::new(c.radius * a.cos(), w * c.half_height, c.radius * a.sin()),
                Vector3::new(a.cos(), 0.0, a.sin()),
            )
        }
    } else {
        let a = o.shape.compute_local_aabb();
        (Point3::new(0.0, 0.0, a.maxs.z), Vector3::new(0.0, 0.0, 1.0))
    };
    (
        o.world_from_shape * local,
        o.world_from_shape.rotation * normal,
    )
}

/// One query: from a configuration (IK of a drawn start pose) to a drawn tool pose.
#[derive(Clone, Debug)]
pub struct Query {
    /// Index within the arm's run.
    pub id: usize,
    /// Index of its cell.
    pub cell: usize,
    /// The start configuration.
    pub q_from: Joints,
    /// The start's tool pose.
    pub from: Iso3,
    /// The goal tool pose.
    pub to: Iso3,
    /// How the start and the goal were drawn ("handling" or "near surface").
    pub kinds: (&'static str, &'static str),
}

/// Draws `n_cells` random cells with `per_cell` queries each, seeded: the start's
/// configuration is its IK on the first served branch that reaches it (starts are drawn again
/// until one does); goals are drawn again up to 20 times until some served branch reaches them.
pub fn draw_queries(
    arm: &Arm,
    seed: u64,
    n_cells: usize,
    per_cell: usize,
) -> Vec<(Scene, Vec<Query>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n_cells);
    let mut id = 0;
    for cell in 0..n_cells {
        let scene = arm.random_cell(&mut rng);
        let reference = Reference::new(&scene);
        let robot = scene.robot();
        let branches = scene.branches();
        let mut queries = Vec::with_capacity(per_cell);
        while queries.len() < per_cell {
            let (from, kind_from) = arm.draw_pose(&scene, &reference, &mut rng);
            let Some(q_from) = branches.iter().find_map(|b| robot.ik_tool(&from, *b).ok()) else {
                continue;
            };
            let mut goal = arm.draw_pose(&scene, &reference, &mut rng);
            for _ in 0..20 {
                if branches.iter().any(|b| robot.ik_tool(&goal.0, *b).is_ok()) {
                    break;
                }
                goal = arm.draw_pose(&scene, &reference, &mut rng);
            }
            queries.push(Query {
                id,
                cell,
                q_from,
                from: robot.tool_pose(&q_from),
                to: goal.0,
                kinds: (kind_from, goal.1),
            });
            id += 1;
        }
        out.push((scene, queries));
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The reference.

/// What the reference says of a query.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// An exactly free path exists: the reference found one.
    Solved {
        /// Iterations used.
        iterations: usize,
        /// The least clearance along the path found, metres.
        clearance_m: f64,
        /// Whether the path changes branch.
        changes_branch: bool,
    },
    /// The start configuration is not free (the pair and distance in words).
    StartInCollision(String),
    /// No served branch reaches the goal pose within the joint limits.
    GoalOutOfReach,
    /// Every branch's goal configuration is not free (the first branch's pair in words).
    GoalInCollision(String),
    /// Start and goal are free, but no path was found within the iteration budget.
    NoPathInBudget {
        /// The budget.
        iterations: usize,
    },
}

impl Verdict {
    /// Whether the reference found a path.
    pub fn is_solved(&self) -> bool {
        matches!(self, Verdict::Solved { .. })
    }

    /// A short category for the tables.
    pub fn category(&self) -> &'static str {
        match self {
            Verdict::Solved { .. } => "solved",
            Verdict::StartInCollision(_) => "start in collision",
            Verdict::GoalOutOfReach => "goal out of reach",
            Verdict::GoalInCollision(_) => "goal in collision",
            Verdict::NoPathInBudget { .. } => "no path in budget",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Verdict::Solved {
                iterations,
                clearance_m,
                changes_branch,
            } => write!(
                f,
                "solved in {iterations} iterations, least clearance {}{:.1} mm{}",
                if *clearance_m >= MAX_MOVE_M {
                    "≥ "
                } else {
                    ""
                },
                clearance_m.min(MAX_MOVE_M) * 1e3,
                if *changes_branch {
                    ", with a change of branch"
                } else {
                    ""
                }
            ),
            Verdict::StartInCollision(s) => write!(f, "start not free: {s}"),
            Verdict::GoalOutOfReach => write!(f, "goal out of reach on every served branch"),
            Verdict::GoalInCollision(s) => write!(f, "goal not free: {s}"),
            Verdict::NoPathInBudget { iterations } => {
                write!(f, "no path found within {iterations} iterations")
            }
        }
    }
}

/// What a fixed body is, for the checks it takes part in.
#[derive(Clone, Copy, Debug, PartialEq)]
enum FixedKind {
    /// A world obstacle: every moving primitive is checked against it.
    Obstacle,
    /// The robot's pedestal: primitives that only J1 moves stand on it and are not checked.
    Pedestal,
}

#[derive(Clone)]
struct Fixed {
    name: String,
    pose: Iso3,
    shape: SharedShape,
    centre: Point3,
    radius_m: f64,
    kind: FixedKind,
}

#[derive(Clone)]
struct Collider {
    /// Index into `placed_shapes`.
    placed: usize,
    link: usize,
    from_parry: Iso3,
    shape: SharedShape,
    local: Shape,
    radius_m: f64,
    /// Moved by some arm joint (else part of the pedestal).
    moving: bool,
    /// Moved by a joint other than J1 (so checked against the floor and the pedestal).
    above_column: bool,
}

/// The clearance of one configuration: the least distance (capped), its pair, and self-contact.
struct Clearance {
    d_m: f64,
    /// The clearance this configuration needs: [`MIN_CLEARANCE_M`] near the query's ends, the
    /// padding elsewhere.
    need_m: f64,
    /// (collider index, fixed index or `None` for the floor) of the least distance.
    pair: Option<(usize, Option<usize>)>,
    self_contact: Option<(usize, usize)>,
}

/// An RRT-Connect over (branch, wrist r, φ, z, yaw offset) with the exact geometry, independent
/// of the workbench's planners, maps and exact check.
///
/// A configuration is free when every moving primitive keeps [`MIN_CLEARANCE_M`] (within
/// [`END_ZONE_M`] of the query's ends; elsewhere the workbench's padding) from the
/// obstacles (parry distance), every primitive above the J1 column from the floor (exact
/// lowest point) and the pedestal, and no two non-adjacent links touch. A motion between two
/// configurations is joint-linear and checked continuously: with `L_j` a bound on any point's
/// distance from axis j (the chain lengths from the axis to the primitive plus its radius, which
/// no configuration changes), a step moves no point farther than `Σ |Δq_j| L_j`, and steps are
/// kept below the clearance at their start (and [`MAX_MOVE_M`]). An edge of the tree is a
/// straight line in (r, φ, z, yaw) on one branch, IK-sampled every 2 cm / 0.05 rad, refused
/// where IK fails or jumps; a change of branch is a joint-linear motion at one wrist position.
#[derive(Clone)]
pub struct Reference<'a> {
    robot: &'a Robot,
    /// The wrist at the query's start and goal (empty outside a query: no padding needed).
    ends_m: Vec<Point3>,
    /// The safety padding kept away from the ends, metres (the scene's map's).
    padding_m: f64,
    width_m: f64,
    branches: Vec<KinematicState>,
    colliders: Vec<Collider>,
    fixed: Vec<Fixed>,
    floor_z_m: f64,
    lever_m: [f64; 6],
    r_max_m: f64,
    z_range_m: (f64, f64),
}

#[derive(Clone, Copy)]
struct Node {
    branch: usize,
    c: [f64; 4],
    q: Joints,
    d_m: f64,
    /// The least clearance on the edge from the parent (and at this node).
    edge_m: f64,
    parent: usize,
}

enum Step {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

impl<'a> Reference<'a> {
    /// The reference for `scene`'s robot, branches and exact obstacles (floor from its c-space).
    pub fn new(scene: &'a Scene) -> Self {
        let robot = scene.robot();
        let width_m = scene.gripper_width_m;
        let q0: Joints = [0.0; 6];
        let p0 = robot.placed_shapes(&q0, width_m);
        let moved_by = moved_by(robot, width_m);
        let axes = robot.joint_axes(&q0);
        let mut lever_m = [0.0f64; 6];
        let mut colliders = Vec::new();
        let mut fixed = Vec::new();
        for (k, p) in p0.iter().enumerate() {
            let (from_parry, shape) = p.shape.to_parry();
            let radius_m = p.shape.bounding_radius_m();
            let moving = moved_by[k].iter().any(|&m| m);
            if !moving {
                let pose = p.world_from_shape * from_parry;
                fixed.push(Fixed {
                    name: robot.links()[p.link].name.clone(),
                    pose,
                    shape,
                    centre: p.world_from_shape.translation.vector.into(),
                    radius_m,
                    kind: FixedKind::Pedestal,
                });
                continue;
            }
            // The chain from each moving joint to the primitive's origin: joint origins are
            // fixed in the links on both sides of the joint, so these lengths hold everywhere.
            let chain: Vec<usize> = (0..6).filter(|&j| moved_by[k][j]).collect();
            let centre: Point3 = p.world_from_shape.translation.vector.into();
            for (i, &j) in chain.iter().enumerate() {
                let mut len = 0.0;
                for w in chain[i..].windows(2) {
                    len += (axes[w[1]].0 - axes[w[0]].0).norm();
                }
                len += (centre - axes[*chain.last().unwrap()].0).norm();
                lever_m[j] = lever_m[j].max(len + radius_m);
            }
            colliders.push(Collider {
                placed: k,
                link: p.link,
                from_parry,
                shape,
                local: p.shape,
                radius_m,
                moving,
                above_column: chain.iter().any(|&j| j > 0),
            });
        }
        for o in scene.exact_obstacles() {
            let a = o.shape.compute_aabb(&o.world_from_shape);
            fixed.push(Fixed {
                name: o.name.clone(),
                pose: o.world_from_shape,
                shape: o.shape.clone(),
                centre: a.center(),
                radius_m: a.half_extents().norm(),
                kind: FixedKind::Obstacle,
            });
        }
        let spec = scene.spec();
        Reference {
            robot,
            width_m,
            branches: scene.branches(),
            colliders,
            fixed,
            floor_z_m: scene.arm().floor_z_m,
            ends_m: Vec::new(),
            padding_m: scene.map().table().key().padding_m,
            lever_m,
            r_max_m: f64::from(spec.n_r) * spec.dr_m,
            z_range_m: (spec.z0_m, spec.z0_m + f64::from(spec.n_z) * spec.dz_m),
        }
    }

    /// The clearance of `q`, exact up to `cap_m` (pairs whose bounding balls are farther apart
    /// are not queried and count as `cap_m`).
    fn clearance(&self, q: &Joints, cap_m: f64) -> Clearance {
        let placed = self.robot.placed_shapes(q, self.width_m);
        let wrist = self.robot.wrist_centre(q);
        let near_end =
            self.ends_m.is_empty() || self.ends_m.iter().any(|e| (wrist - e).norm() <= END_ZONE_M);
        let mut best = Clearance {
            d_m: cap_m,
            need_m: if near_end {
                MIN_CLEARANCE_M
            } else {
                self.padding_m
            },
            pair: None,
            self_contact: None,
        };
        for (idx, c) in self.colliders.iter().enumerate() {
            let p = &placed[c.placed];
            let pose = p.world_from_shape * c.from_parry;
            let centre: Point3 = p.world_from_shape.translation.vector.into();
            if c.above_column {
                let d = lowest_z(&p.shape, &p.world_from_shape) - self.floor_z_m;
                if d < best.d_m {
                    best.d_m = d;
                    best.pair = Some((idx, None));
                }
            }
            for (f_idx, f) in self.fixed.iter().enumerate() {
                if f.kind == FixedKind::Pedestal && !c.above_column {
                    continue;
                }
                if (centre - f.centre).norm() - c.radius_m - f.radius_m >= best.d_m {
                    continue;
                }
                let d = exact_distance(&pose, &c.shape, &f.pose, &f.shape);
                if d < best.d_m {
                    best.d_m = d;
                    best.pair = Some((idx, Some(f_idx)));
                }
            }
        }
        if best.d_m >= MIN_CLEARANCE_M {
            best.self_contact = self.robot.self_collision(q, self.width_m);
        }
        best
    }

    /// The least exact distance of `q` to the obstacles, floor and pedestal (0 with
    /// self-contact), metres.
    pub fn clearance_m(&self, q: &Joints) -> f64 {
        let c = self.clearance(q, f64::INFINITY);
        if c.self_contact.is_some() { 0.0 } else { c.d_m }
    }

    fn is_free(c: &Clearance) -> bool {
        c.d_m >= c.need_m && c.self_contact.is_none()
    }

    /// Words for why `q` is not free: the pair and its distance (negative: penetration depth).
    fn describe(&self, q: &Joints) -> String {
        let c = self.clearance(q, f64::INFINITY);
        if let Some((a, b)) = c.self_contact.or_else(|| {
            (c.d_m >= MIN_CLEARANCE_M)
                .then(|| self.robot.self_collision(q, self.width_m))
                .flatten()
        }) {
            return format!(
                "links {} and {} in contact (self-collision)",
                self.robot.links()[a].name,
                self.robot.links()[b].name
            );
        }
        let Some((ci, fi)) = c.pair else {
            return "free".to_owned();
        };
        let col = &self.colliders[ci];
        let link = &self.robot.links()[col.link].name;
        let placed = self.robot.placed_shapes(q, self.width_m);
        let p = &placed[col.placed];
        let pose = p.world_from_shape * col.from_parry;
        match fi {
            None => format!("{link} and the floor at {:.1} mm", c.d_m * 1e3),
            Some(fi) => {
                let f = &self.fixed[fi];
                let depth = if c.d_m <= 0.0 {
                    query::contact(&pose, col.shape.as_ref(), &f.pose, f.shape.as_ref(), 0.0)
                        .ok()
                        .flatten()
                        .map_or(0.0, |ct| ct.dist)
                } else {
                    c.d_m
                };
                format!("{link} and {} at {:.1} mm", f.name, depth * 1e3)
            }
        }
    }

    /// The tool pose of a c-space point (wrist r, φ, z, yaw offset) and its IK on `branch`.
    fn ik(&self, c: &[f64; 4], branch: usize) -> Option<Joints> {
        let w = Point3::new(c[0] * c[1].cos(), c[0] * c[1].sin(), c[2]);
        let rot = hand_down(c[1] + c[3]);
        let tool = Iso3::from_parts(
            (w.coords - rot * self.robot.wrist_in_tool().coords).into(),
            rot,
        );
        self.robot.ik_tool(&tool, self.branches[branch]).ok()
    }

    /// The c-space point of a configuration.
    fn point_of(&self, q: &Joints) -> [f64; 4] {
        let w = self.robot.wrist_centre(q);
        let phi = w.y.atan2(w.x);
        // `hand_down(θ)` turns the tool's x axis to −(cos θ, sin θ); Euler angles would
        // read the same rotation as a roll of π with yaw θ + π.
        let x = self.robot.tool_pose(q).rotation * Vector3::x();
        let yaw = (-x.y).atan2(-x.x);
        [w.x.hypot(w.y), phi, w.z, wrap_angle(yaw - phi)]
    }

    /// Checks the joint-linear motion from `qa` (clearance `da`) to `qb` continuously; returns
    /// the clearance at `qb` and the least on the way, or `None` if it is not free.
    fn motion(&self, qa: &Joints, da: f64, qb: &Joints) -> Option<(f64, f64)> {
        let sweep: f64 = (0..6)
            .map(|j| (qb[j] - qa[j]).abs() * self.lever_m[j])
            .sum();
        let mut s = 0.0;
        let mut d_prev = da;
        let mut least = da;
        while s < 1.0 {
            let room = d_prev.min(MAX_MOVE_M);
            let ds = if sweep > 0.0 { room / sweep } else { 1.0 };
            s = (s + ds).min(1.0);
            let q: Joints = std::array::from_fn(|j| qa[j] + s * (qb[j] - qa[j]));
            let c = self.clearance(&q, MAX_MOVE_M);
            if !Self::is_free(&c) {
                return None;
            }
            d_prev = c.d_m;
            least = least.min(c.d_m);
        }
        Some((d_prev, least))
    }

    /// The edge from `node` to `target` on the node's branch: IK samples along the straight
    /// (r, φ, z, yaw) line, each joint-linear piece checked. The end's joints and clearances.
    fn edge(&self, node: &Node, target: &[f64; 4]) -> Option<(Joints, f64, f64)> {
        let a = node.c;
        let dphi = wrap_angle(target[1] - a[1]);
        let r_mean = 0.5 * (a[0] + target[0]);
        let travel =
            ((target[0] - a[0]).powi(2) + (r_mean * dphi).powi(2) + (target[2] - a[2]).powi(2))
                .sqrt();
        let n = ((travel / EDGE_STEP_M).max((target[3] - a[3]).abs() / EDGE_STEP_YAW_RAD))
            .ceil()
            .max(1.0) as usize;
        let (mut q_prev, mut d_prev, mut least) = (node.q, node.d_m, node.d_m);
        for i in 1..=n {
            let s = i as f64 / n as f64;
            let c = [
                a[0] + s * (target[0] - a[0]),
                a[1] + s * dphi,
                a[2] + s * (target[2] - a[2]),
                a[3] + s * (target[3] - a[3]),
            ];
            let q = self.ik(&c, node.branch)?;
            if (0..6).any(|j| (q[j] - q_prev[j]).abs() > MAX_IK_JUMP_RAD) {
                return None;
            }
            let (d, l) = self.motion(&q_prev, d_prev, &q)?;
            least = least.min(l);
            (q_prev, d_prev) = (q, d);
        }
        Some((q_prev, d_prev, least))
    }

    fn distance(a: &[f64; 4], b: &[f64; 4]) -> f64 {
        let dphi = wrap_angle(b[1] - a[1]);
        let r_mean = 0.5 * (a[0] + b[0]);
        ((b[0] - a[0]).powi(2)
            + (r_mean * dphi).powi(2)
            + (b[2] - a[2]).powi(2)
            + (YAW_WEIGHT_M * (b[3] - a[3])).powi(2))
        .sqrt()
    }

    fn nearest(tree: &[Node], branch: Option<usize>, c: &[f64; 4]) -> Option<usize> {
        tree.iter()
            .enumerate()
            .filter(|(_, n)| branch.is_none_or(|b| n.branch == b))
            .min_by(|x, y| Self::distance(&x.1.c, c).total_cmp(&Self::distance(&y.1.c, c)))
            .map(|(i, _)| i)
    }

    /// One RRT step of `tree` towards `target` on `branch` (changing branch at the nearest node
    /// of any branch if the tree has none on `branch`).
    fn extend(&self, tree: &mut Vec<Node>, branch: usize, target: &[f64; 4]) -> Step {
        let near = match Self::nearest(tree, Some(branch), target) {
            Some(i) => i,
            None => {
                let i = Self::nearest(tree, None, target).expect("a tree has a root");
                let n = tree[i];
                let Some(q) = self.ik(&n.c, branch) else {
                    return Step::Trapped;
                };
                let Some((d, least)) = self.motion(&n.q, n.d_m, &q) else {
                    return Step::Trapped;
                };
                tree.push(Node {
                    branch,
                    c: n.c,
                    q,
                    d_m: d,
                    edge_m: least,
                    parent: i,
                });
                tree.len() - 1
            }
        };
        let from = tree[near];
        let dist = Self::distance(&from.c, target);
        let (goal, reached) = if dist <= STEER_M {
            (*target, true)
        } else {
            let s = STEER_M / dist;
            let dphi = wrap_angle(target[1] - from.c[1]);
            (
                [
                    from.c[0] + s * (target[0] - from.c[0]),
                    wrap_angle(from.c[1] + s * dphi),
                    from.c[2] + s * (target[2] - from.c[2]),
                    from.c[3] + s * (target[3] - from.c[3]),
                ],
                false,
            )
        };
        match self.edge(&from, &goal) {
            None => Step::Trapped,
            Some((q, d, least)) => {
                tree.push(Node {
                    branch,
                    c: goal,
                    q,
                    d_m: d,
                    edge_m: least,
                    parent: near,
                });
                let i = tree.len() - 1;
                if reached {
                    Step::Reached(i)
                } else {
                    Step::Advanced(i)
                }
            }
        }
    }

    fn connect(&self, tree: &mut Vec<Node>, branch: usize, target: &[f64; 4]) -> Step {
        loop {
            match self.extend(tree, branch, target) {
                Step::Advanced(_) => continue,
                other => return other,
            }
        }
    }

    /// Prints the path through node `i` of tree `a` and node `j` of tree `b`, start first.
    fn print_path(&self, a: &[Node], i: usize, b: &[Node], j: usize, a_is_start: bool) {
        let mut chain = Vec::new();
        let mut k = i;
        loop {
            chain.push(a[k]);
            if a[k].parent == usize::MAX {
                break;
            }
            k = a[k].parent;
        }
        chain.reverse();
        let mut k = b[j].parent;
        while k != usize::MAX {
            chain.push(b[k]);
            k = b[k].parent;
        }
        if !a_is_start {
            chain.reverse();
        }
        for n in &chain {
            let w = self.robot.wrist_centre(&n.q);
            println!(
                "    branch {} wrist ({:.3}, {:.3}, {:.3}) m, yaw offset {:.1}°, clearance {:.1} mm, q {:?}°",
                self.branches[n.branch],
                w.x,
                w.y,
                w.z,
                n.c[3].to_degrees(),
                n.d_m * 1e3,
                n.q.map(|x| (x.to_degrees() * 10.0).round() / 10.0)
            );
        }
    }

    fn path_stats(tree: &[Node], mut i: usize) -> (f64, Vec<usize>) {
        let mut least = f64::INFINITY;
        let mut branches = Vec::new();
        loop {
            let n = &tree[i];
            least = least.min(n.edge_m);
            branches.push(n.branch);
            if n.parent == usize::MAX {
                return (least, branches);
            }
            i = n.parent;
        }
    }

    /// Judges a query: checks start and goal exactly, then runs RRT-Connect for at most
    /// `budget` iterations, seeded with `seed`.
    pub fn solve(&self, q_from: &Joints, to: &Iso3, budget: usize, seed: u64) -> Verdict {
        let this = Reference {
            ends_m: vec![
                self.robot.wrist_centre(q_from),
                self.robot.wrist_for_tool(to),
            ],
            ..self.clone()
        };
        this.solve_query(q_from, to, budget, seed)
    }

    fn solve_query(&self, q_from: &Joints, to: &Iso3, budget: usize, seed: u64) -> Verdict {
        let start_branch = wismo_robot::kinematic_state(self.robot, q_from);
        let Some(b0) = self.branches.iter().position(|b| *b == start_branch) else {
            return Verdict::StartInCollision(format!("branch {start_branch} not served"));
        };
        let c0 = self.clearance(q_from, f64::INFINITY);
        if !Self::is_free(&c0) {
            return Verdict::StartInCollision(self.describe(q_from));
        }
        let mut start_tree = vec![Node {
            branch: b0,
            c: self.point_of(q_from),
            q: *q_from,
            d_m: c0.d_m.min(MAX_MOVE_M),
            edge_m: c0.d_m,
            parent: usize::MAX,
        }];
        let mut goal_tree = Vec::new();
        let mut goal_blocked = None;
        for (b, branch) in self.branches.iter().enumerate() {
            let Ok(q) = self.robot.ik_tool(to, *branch) else {
                continue;
            };
            let c = self.clearance(&q, f64::INFINITY);
            if Self::is_free(&c) {
                goal_tree.push(Node {
                    branch: b,
                    c: self.point_of(&q),
                    q,
                    d_m: c.d_m.min(MAX_MOVE_M),
                    edge_m: c.d_m,
                    parent: usize::MAX,
                });
            } else if goal_blocked.is_none() {
                goal_blocked = Some(format!("{branch}: {}", self.describe(&q)));
            }
        }
        if goal_tree.is_empty() {
            return match goal_blocked {
                Some(s) => Verdict::GoalInCollision(s),
                None => Verdict::GoalOutOfReach,
            };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut a, mut b) = (&mut start_tree, &mut goal_tree);
        let mut a_is_start = true;
        for it in 0..budget {
            // The first iteration aims straight at the goal (the easy query's one step).
            let (branch, target) = if it == 0 {
                (b[0].branch, b[0].c)
            } else {
                self.sample(&mut rng)
            };
            let new = match self.extend(a, branch, &target) {
                Step::Trapped => None,
                Step::Advanced(i) | Step::Reached(i) => Some(i),
            };
            if let Some(i) = new {
                let n = a[i];
                if let Step::Reached(j) = self.connect(b, n.branch, &n.c)
                    && (0..6).all(|k| (b[j].q[k] - n.q[k]).abs() < 1e-6)
                {
                    let (la, ba) = Self::path_stats(a, i);
                    let (lb, bb) = Self::path_stats(b, j);
                    if std::env::var_os("WISMO_REFERENCE_TRACE").is_some() {
                        self.print_path(a, i, b, j, a_is_start);
                    }
                    let changes_branch = ba.iter().chain(&bb).any(|&x| x != ba[0]);
                    return Verdict::Solved {
                        iterations: it + 1,
                        clearance_m: la.min(lb),
                        changes_branch,
                    };
                }
            }
            std::mem::swap(&mut a, &mut b);
            a_is_start = !a_is_start;
        }
        Verdict::NoPathInBudget { iterations: budget }
    }

    /// A random branch and a point in the grid's extent that its IK reaches (up to 20 draws).
    fn sample(&self, rng: &mut ChaCha8Rng) -> (usize, [f64; 4]) {
        let branch = rng.random_range(0..self.branches.len());
        let mut c = [0.0; 4];
        for _ in 0..20 {
            c = [
                self.r_max_m * rng.random_range(0.0..1.0f64).sqrt(),
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                rng.random_range(self.z_range_m.0..self.z_range_m.1),
                rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2),
            ];
            if self.ik(&c, branch).is_some() {
                break;
            }
        }
        (branch, c)
    }
}

/// The exact distance of two convex shapes (0 when they touch or overlap), metres, by GJK on
/// their support maps. Not `query::distance`: for two cuboids it takes the distance between a
/// support point and its projection, which exceeds the true distance near parallel faces (a jaw
/// resting flat on a table reads millimetres away), and the reference must never overestimate.
fn exact_distance(pose1: &Iso3, s1: &SharedShape, pose2: &Iso3, s2: &SharedShape) -> f64 {
    match (s1.as_support_map(), s2.as_support_map()) {
        (Some(a), Some(b)) => {
            query::details::distance_support_map_support_map(&pose1.inv_mul(pose2), a, b)
        }
        _ => query::distance(pose1, s1.as_ref(), pose2, s2.as_ref()).unwrap_or(0.0),
    }
}

/// The lowest point of a primitive (a robot [`Shape`], z axis along its length) at `pose`.
fn lowest_z(shape: &Shape, pose: &Iso3) -> f64 {
    let z = pose.translation.z;
    let axis = pose.rotation * Vector3::z();
    match *shape {
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => z - axis.z.abs() * half_length_m - radius_m,
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => z - axis.z.abs() * half_length_m - radius_m * (1.0 - axis.z * axis.z).max(0.0).sqrt(),
        Shape::Box { half_extents_m: h } => {
            let m = pose.rotation.to_rotation_matrix();
            let r = m.matrix();
            z - (r[(2, 0)].abs() * h.x + r[(2, 1)].abs() * h.y + r[(2, 2)].abs() * h.z)
        }
        Shape::Sphere { radius_m } => z - radius_m,
    }
}

// ---------------------------------------------------------------------------------------------
// The workbench.

/// What the workbench answered.
#[derive(Clone, Debug)]
pub enum Answer {
    /// A trajectory that starts at the start, ends at the goal and passed the exact check.
    Solved {
        /// The whole motion.
        trajectory: JointTrajectory,
        /// Segments of the plan.
        segments: usize,
    },
    /// A trajectory came back but is not a solution (named why: not exactly free, wrong end).
    Flawed {
        /// The whole motion.
        trajectory: JointTrajectory,
        /// Why it is no solution.
        why: String,
    },
    /// The workbench refused.
    Refused {
        /// The error's variant path (`Plan::Unreachable`), from its Debug form.
        kind: String,
        /// The error's message.
        text: String,
    },
}

impl Answer {
    /// Whether the workbench solved the query.
    pub fn is_solved(&self) -> bool {
        matches!(self, Answer::Solved { .. })
    }

    /// The returned trajectory, if any.
    pub fn trajectory(&self) -> Option<&JointTrajectory> {
        match self {
            Answer::Solved { trajectory, .. } | Answer::Flawed { trajectory, .. } => {
                Some(trajectory)
            }
            Answer::Refused { .. } => None,
        }
    }
}

/// The variant path of an error from its Debug form: `Plan(StartForbidden { .. })` gives
/// `Plan::StartForbidden`, so refusals are grouped without naming the error's variants here.
pub fn variant_path(debug: &str) -> String {
    let mut out = Vec::new();
    let mut rest = debug;
    for _ in 0..3 {
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if end == 0 {
            break;
        }
        out.push(&rest[..end]);
        rest = &rest[end..];
        if !rest.starts_with('(') {
            break;
        }
        rest = &rest[1..];
    }
    out.join("::")
}

/// Asks the workbench ([`Scene::plan_gross_with`], MINPOT) and judges what comes back; the
/// planning time in seconds (the call alone).
pub fn ask_workbench(scene: &Scene, planner: &mut Planner, q: &Query) -> (Answer, f64) {
    let t = Instant::now();
    let result = scene.plan_gross_with(planner, &q.q_from, &q.to, PlannerKind::Minpot);
    let seconds = t.elapsed().as_secs_f64();
    let answer = match result {
        Err(e) => Answer::Refused {
            kind: variant_path(&format!("{e:?}")),
            text: e.to_string(),
        },
        Ok(plan) => {
            let trajectory = plan.trajectory();
            let robot = scene.robot();
            let mut why = Vec::new();
            if !plan.is_exactly_free() {
                why.push("the plan's exact check found contact".to_owned());
            }
            match (trajectory.q_rad.first(), trajectory.q_rad.last()) {
                (Some(first), Some(last)) => {
                    if (0..6).any(|j| (first[j] - q.q_from[j]).abs() > 1e-6) {
                        why.push(format!("starts at {first:?}, not at {:?}", q.q_from));
                    }
                    let end = robot.tool_pose(last);
                    let dp = (end.translation.vector - q.to.translation.vector).norm();
                    let da = end.rotation.angle_to(&q.to.rotation);
                    // The gripper is symmetric under a half turn about its axis.
                    let da = da.min((std::f64::consts::PI - da).abs());
                    if dp > 1e-3 || da > 1e-3 {
                        why.push(format!(
                            "ends {:.1} mm and {:.2}° from the goal",
                            dp * 1e3,
                            da.to_degrees()
                        ));
                    }
                }
                _ => why.push("empty trajectory".to_owned()),
            }
            if why.is_empty() {
                Answer::Solved {
                    trajectory,
                    segments: plan.segments.len(),
                }
            } else {
                Answer::Flawed {
                    trajectory,
                    why: why.join("; "),
                }
            }
        }
    };
    (answer, seconds)
}

// ---------------------------------------------------------------------------------------------
// The FCL replay.

/// What FCL found over one arm's replayed motions.
#[derive(Clone, Debug, Default)]
pub struct FclResult {
    /// The python-fcl version.
    pub version: String,
    /// Motions replayed (controls excluded).
    pub motions: usize,
    /// Configurations replayed.
    pub samples: usize,
    /// Narrow-phase pair tests FCL ran (after the bounding-ball cull).
    pub pair_tests: usize,
    /// Motions in which FCL found a collision: (motion name, sample, link, obstacle).
    pub colliding: Vec<(String, usize, String, String)>,
    /// Control configurations (known to penetrate an obstacle) replayed.
    pub controls: usize,
    /// Controls in which FCL found no collision (the replay would be blind).
    pub controls_missed: Vec<String>,
}

/// A running FCL replay: `benches/completeness_fcl.py` reading JSON lines from its stdin.
pub struct FclReplay {
    child: std::process::Child,
    input: BufWriter<std::process::ChildStdin>,
    moving: Vec<usize>,
    width_m: f64,
    /// A copy of the input (`WISMO_FCL_DUMP`), to replay a finding by hand.
    dump: Option<BufWriter<std::fs::File>>,
}

impl FclReplay {
    /// Starts the script for `robot`'s moving primitives. An error if python3 cannot start.
    pub fn start(robot: &Robot, width_m: f64) -> Result<Self, String> {
        let script = peers::script_path("completeness_fcl.py");
        let mut child = Command::new("python3")
            .arg(&script)
            .arg("-")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("python3 {}: {e}", script.display()))?;
        let input = BufWriter::new(child.stdin.take().expect("piped stdin"));
        let moving = moving_shapes(robot, width_m);
        let placed = robot.placed_shapes(&[0.0; 6], width_m);
        let colliders: Vec<Value> = moving
            .iter()
            .map(|&k| {
                let mut v = shape_json(&placed[k].shape);
                v["link"] = json!(robot.links()[placed[k].link].name);
                v
            })
            .collect();
        let dump = std::env::var_os("WISMO_FCL_DUMP")
            .and_then(|p| {
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .ok()
            })
            .map(BufWriter::new);
        let mut replay = Self {
            child,
            input,
            moving,
            width_m,
            dump,
        };
        replay.line(&json!({"type": "robot", "colliders": colliders}));
        Ok(replay)
    }

    fn line(&mut self, v: &Value) {
        // A write error means the script died; `finish` reports its stderr.
        let _ = writeln!(self.input, "{v}");
        if let Some(d) = &mut self.dump {
            let _ = writeln!(d, "{v}");
        }
    }

    /// Sends a cell's obstacles (motions that follow are replayed against them).
    pub fn cell(&mut self, cell: &str, obstacles: &[ExactObstacle]) {
        let obstacles: Vec<Value> = obstacles
            .iter()
            .map(|o| peers::obstacle_json(o).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        self.line(&json!({"type": "cell", "cell": cell, "obstacles": obstacles}));
    }

    /// Sends configurations of a motion; `control`: they are known to penetrate an obstacle
    /// (FCL must find it).
    pub fn motion(&mut self, robot: &Robot, name: &str, configurations: &[Joints], control: bool) {
        let poses: Vec<Value> = configurations
            .iter()
            .map(|q| {
                let placed = robot.placed_shapes(q, self.width_m);
                Value::Array(
                    self.moving
                        .iter()
                        .map(|&k| pose_json(&placed[k].world_from_shape))
                        .collect(),
                )
            })
            .collect();
        self.line(&json!({"type": "motion", "name": name, "control": control, "poses": poses}));
    }

    /// Closes the input and reads the script's verdict.
    pub fn finish(mut self) -> Result<FclResult, String> {
        self.input.flush().map_err(|e| e.to_string())?;
        if let Some(d) = &mut self.dump {
            d.flush().map_err(|e| e.to_string())?;
        }
        drop(self.input);
        let out = self.child.wait_with_output().map_err(|e| e.to_string())?;
        if !out.status.success() {
            return Err(format!(
                "the FCL replay failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        let v = peers::last_json_line(&out.stdout, "FCL")?;
        let n = |k: &str| v.get(k).and_then(Value::as_u64).unwrap_or(0) as usize;
        let s = |x: &Value| x.as_str().unwrap_or("").to_owned();
        Ok(FclResult {
            version: v.get("fcl_version").map(s).unwrap_or_default(),
            motions: n("motions"),
            samples: n("samples"),
            pair_tests: n("pair_tests"),
            colliding: v
                .get("colliding")
                .and_then(Value::as_array)
                .map(|a| {
                    a.iter()
                        .map(|c| {
                            (
                                s(&c["name"]),
                                c["sample"].as_u64().unwrap_or(0) as usize,
                                s(&c["link"]),
                                s(&c["obstacle"]),
                            )
                        })
                        .collect()
                })
                .unwrap_or_default(),
            controls: n("controls"),
            controls_missed: v
                .get("controls_missed")
                .and_then(Value::as_array)
                .map(|a| a.iter().map(s).collect())
                .unwrap_or_default(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// A run over one arm.

/// One query's outcome.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The query.
    pub query: Query,
    /// The workbench's answer.
    pub answer: Answer,
    /// Its planning time, seconds.
    pub plan_s: f64,
    /// The reference's verdict.
    pub verdict: Verdict,
}

/// Figures of one arm's run.
#[derive(Clone, Debug)]
pub struct ArmRun {
    /// The world.
    pub world_name: String,
    /// The robot.
    pub robot_name: String,
    /// Every query's outcome, in order.
    pub outcomes: Vec<Outcome>,
    /// The FCL replay's result.
    pub fcl: FclResult,
    /// The exact check's sample configurations of the returned trajectories.
    pub replayed_samples: usize,
    /// Wall time of the reference, seconds.
    pub reference_s: f64,
}

/// Runs one arm: `n_cells` × `per_cell` queries seeded by `seed`, the reference with `budget`
/// iterations per query (queries judged in parallel with `threads` threads; each query's seed
/// is fixed, so the verdicts do not depend on the threads), the workbench one query after
/// another (its times undisturbed by the reference), and the FCL replay of every returned
/// trajectory at the configurations the exact check samples (0.02 rad), with up to 20 start
/// configurations the reference found penetrating an obstacle as controls.
pub fn run_arm(
    arm: &Arm,
    seed: u64,
    n_cells: usize,
    per_cell: usize,
    budget: usize,
    threads: usize,
) -> Result<ArmRun, String> {
    let cells = draw_queries(arm, seed, n_cells, per_cell);
    let t = Instant::now();
    let verdicts: Vec<Vec<Verdict>> = {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        pool.install(|| {
            use rayon::prelude::*;
            cells
                .par_iter()
                .map(|(scene, queries)| {
                    let reference = Reference::new(scene);
                    queries
                        .iter()
                        .map(|q| {
                            reference.solve(
                                &q.q_from,
                                &q.to,
                                budget,
                                seed ^ (q.id as u64 + 1) << 20,
                            )
                        })
                        .collect()
                })
                .collect()
        })
    };
    let reference_s = t.elapsed().as_secs_f64();
    let robot = arm.base.robot();
    let mut fcl = FclReplay::start(robot, arm.base.gripper_width_m)?;
    let mut outcomes = Vec::new();
    let mut planner = Planner::new();
    let mut replayed_samples = 0;
    let mut controls = 0;
    for ((scene, queries), verdicts) in cells.iter().zip(verdicts) {
        let cell_name = format!("{}#{}", arm.world_name, queries[0].cell);
        fcl.cell(&cell_name, scene.exact_obstacles());
        for (q, verdict) in queries.iter().zip(verdicts) {
            let (answer, plan_s) = ask_workbench(scene, &mut planner, q);
            if let Some(traj) = answer.trajectory() {
                let (_, samples) = exact_check_reference_samples(
                    scene.robot(),
                    scene.gripper_width_m,
                    scene.exact_obstacles(),
                    traj,
                    0.02,
                );
                replayed_samples += samples.len();
                fcl.motion(
                    robot,
                    &format!("{cell_name} query {}", q.id),
                    &samples,
                    false,
                );
            }
            if controls < 20
                && let Verdict::StartInCollision(why) = &verdict
                && penetrates_obstacle(why)
            {
                fcl.motion(
                    robot,
                    &format!("{cell_name} control {}", q.id),
                    &[q.q_from],
                    true,
                );
                controls += 1;
            }
            outcomes.push(Outcome {
                query: q.clone(),
                answer,
                plan_s,
                verdict,
            });
        }
    }
    let fcl = fcl.finish()?;
    Ok(ArmRun {
        world_name: arm.world_name.clone(),
        robot_name: arm.robot_name.clone(),
        outcomes,
        fcl,
        replayed_samples,
        reference_s,
    })
}

/// Whether a "start not free" description names an obstacle penetrated by more than 2 mm.
fn penetrates_obstacle(why: &str) -> bool {
    why.contains(" obstacle_")
        && why
            .rsplit(" at ")
            .next()
            .and_then(|s| s.trim_end_matches(" mm").parse::<f64>().ok())
            .is_some_and(|mm| mm < -2.0)
}

impl ArmRun {
    /// Queries the reference solved.
    pub fn solvable(&self) -> usize {
        self.outcomes
            .iter()
            .filter(|o| o.verdict.is_solved())
            .count()
    }

    /// Queries both solved.
    pub fn solved_of_solvable(&self) -> usize {
        self.outcomes
            .iter()
            .filter(|o| o.verdict.is_solved() && o.answer.is_solved())
            .count()
    }

    /// Queries the workbench solved that the reference did not.
    pub fn solved_unsolvable(&self) -> Vec<&Outcome> {
        self.outcomes
            .iter()
            .filter(|o| !o.verdict.is_solved() && o.answer.is_solved())
            .collect()
    }

    /// Queries the reference solved and the workbench refused or answered with a flawed motion.
    pub fn missed(&self) -> Vec<&Outcome> {
        self.outcomes
            .iter()
            .filter(|o| o.verdict.is_solved() && !o.answer.is_solved())
            .collect()
    }

    /// Returned trajectories that are no solution (not exactly free, wrong ends).
    pub fn flawed(&self) -> Vec<&Outcome> {
        self.outcomes
            .iter()
            .filter(|o| matches!(o.answer, Answer::Flawed { .. }))
            .collect()
    }

    /// Planning time percentile (0–100) over every query, seconds.
    pub fn plan_percentile_s(&self, p: f64) -> f64 {
        let mut t: Vec<f64> = self.outcomes.iter().map(|o| o.plan_s).collect();
        t.sort_by(f64::total_cmp);
        if t.is_empty() {
            return f64::NAN;
        }
        t[(((t.len() - 1) as f64) * p / 100.0).round() as usize]
    }

    /// Counts of the reference's verdicts by category, sorted.
    pub fn verdict_counts(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for o in &self.outcomes {
            *m.entry(o.verdict.category()).or_insert(0) += 1;
        }
        m
    }

    /// Counts of the workbench's refusals by error variant, sorted.
    pub fn refusal_counts(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for o in &self.outcomes {
            if let Answer::Refused { kind, .. } = &o.answer {
                *m.entry(kind.clone()).or_insert(0) += 1;
            }
        }
        m
    }
}

/// The markdown table header of [`table_row`].
pub const TABLE_HEADER: &str = "| arm (world) | queries | reference solvable | workbench solved / solvable | solved, reference unsolved | refused where the reference solved | returned, not a solution | FCL collisions (motions / configurations replayed) | FCL controls found | plan p50 | plan p99 |\n|---|---|---|---|---|---|---|---|---|---|---|";

/// One arm's markdown table row.
pub fn table_row(r: &ArmRun) -> String {
    format!(
        "| {} ({}) | {} | {} | {} / {} | {} | {} | {} | {} ({} / {}) | {} of {} | {:.3} ms | {:.3} ms |",
        r.robot_name,
        r.world_name,
        r.outcomes.len(),
        r.solvable(),
        r.solved_of_solvable(),
        r.solvable(),
        r.solved_unsolvable().len(),
        r.missed()
            .iter()
            .filter(|o| matches!(o.answer, Answer::Refused { .. }))
            .count(),
        r.flawed().len(),
        r.fcl.colliding.len(),
        r.fcl.motions,
        r.fcl.samples,
        r.fcl.controls - r.fcl.controls_missed.len(),
        r.fcl.controls,
        r.plan_percentile_s(50.0) * 1e3,
        r.plan_percentile_s(99.0) * 1e3,
    )
}

/// A line per query the reference solved and the workbench did not, with both sides' words.
pub fn describe_missed(r: &ArmRun) -> Vec<String> {
    r.missed()
        .iter()
        .map(|o| {
            let q = &o.query;
            let (t, g) = (q.from.translation.vector, q.to.translation.vector);
            let answer = match &o.answer {
                Answer::Refused { kind, text } => format!("refused ({kind}): {text}"),
                Answer::Flawed { why, .. } => format!("returned a flawed motion: {why}"),
                Answer::Solved { .. } => unreachable!("missed queries are unsolved"),
            };
            format!(
                "{} query {} (cell {}, {} → {}): tool ({:.3}, {:.3}, {:.3}) → ({:.3}, {:.3}, {:.3}); reference {}; workbench {}",
                r.world_name, q.id, q.cell, q.kinds.0, q.kinds.1, t.x, t.y, t.z, g.x, g.y, g.z,
                o.verdict, answer
            )
        })
        .collect()
}
