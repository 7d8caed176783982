//! Shared fixtures: the real MANUTEC r3 from `worlds/robots/`, a coarse table built once per test
//! binary, and random worlds of boxes.
#![allow(clippy::expect_used, clippy::unwrap_used, dead_code)]

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{
    ArmModel, BoxObstacle, CCell, CSpaceMap, Cyl, Forbidden, GridView, MotionPlan, OcmemTable,
    Scene,
};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, Point3, Robot, World};

/// Number of random cases: `WISMO_CASES` overrides the debug-friendly default.
pub fn cases(default: usize) -> usize {
    std::env::var("WISMO_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

pub fn worlds_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../worlds")
}

/// A random free cell of the scene's map, if one of `tries` random cells is free.
pub fn random_free(scene: &Scene, rng: &mut ChaCha8Rng, tries: usize) -> Option<CCell> {
    let spec = *scene.spec();
    (0..tries).find_map(|_| {
        let c = CCell {
            r: rng.random_range(0..spec.n_r),
            phi: rng.random_range(0..spec.n_phi),
            z: rng.random_range(0..spec.n_z),
        };
        scene.map().is_free(c).then_some(c)
    })
}

/// The map of the grid `plan` was planned on: the scene's own, or after a fallback the finer
/// grid of `branch`.
pub fn planned_map<'a>(
    scene: &'a Scene,
    branch: wismo_robot::KinematicState,
    plan: &MotionPlan,
) -> Cow<'a, CSpaceMap> {
    if plan.grid == *scene.spec() {
        Cow::Borrowed(scene.map())
    } else {
        Cow::Owned(
            scene
                .finer_map_of(branch)
                .expect("served")
                .expect("finer map"),
        )
    }
}

/// The shipped world `name` (a folder of `worlds/`).
pub fn shipped_world(name: &str) -> World {
    World::load(&World::locate(name, &worlds_dir()).expect("world exists")).expect("world loads")
}

/// Every ordered pair of two of the first `n` objects (by name) that have a `pre` position, with
/// the two tool poses: `(a, b, a.pre, b.pre)`.
pub fn pre_pairs(world: &World, n: usize) -> Vec<(String, String, Iso3, Iso3)> {
    let mut pres: Vec<&str> = world
        .objects()
        .iter()
        .filter(|o| world.positions_of(&o.name).contains_key("pre"))
        .map(|o| o.name.as_str())
        .collect();
    pres.sort();
    pres.truncate(n);
    let mut pairs = Vec::new();
    for a in &pres {
        for b in &pres {
            if a != b {
                let pre = |o: &str| world.resolve(o, "pre").expect("pre");
                pairs.push((a.to_string(), b.to_string(), pre(a), pre(b)));
            }
        }
    }
    pairs
}

pub fn robot() -> &'static Robot {
    static R: OnceLock<Robot> = OnceLock::new();
    R.get_or_init(|| {
        Robot::from_urdf_file(&worlds_dir().join("robots/manutec_r3.urdf"))
            .expect("the r3 URDF loads")
    })
}

pub fn arm() -> &'static ArmModel {
    static A: OnceLock<ArmModel> = OnceLock::new();
    A.get_or_init(|| ArmModel::from_robot(robot(), None).expect("the r3 fits the c-space"))
}

/// Padding of the test tables, metres.
pub const PAD_M: f64 = 0.02;

/// A coarse table (10 cm × 10 cm × 4°) so debug builds stay fast; the claims do not depend on size.
pub fn coarse_table() -> Arc<OcmemTable> {
    static T: OnceLock<Arc<OcmemTable>> = OnceLock::new();
    T.get_or_init(|| {
        let spec = arm().default_grid(0.1, 0.1, 90);
        Arc::new(OcmemTable::build(arm(), spec, PAD_M, false))
    })
    .clone()
}

/// The paper's grid (5 cm × 5 cm × 2°).
pub fn paper_table() -> Arc<OcmemTable> {
    static T: OnceLock<Arc<OcmemTable>> = OnceLock::new();
    T.get_or_init(|| {
        let spec = arm().default_grid(0.05, 0.05, 180);
        Arc::new(OcmemTable::build(arm(), spec, PAD_M, false))
    })
    .clone()
}

/// A scene with the coarse table and no obstacles.
pub fn empty_scene() -> Scene {
    Scene::new(robot().clone(), arm().clone(), coarse_table())
}

/// A random box around the robot, clear of the pedestal.
pub fn random_box(rng: &mut ChaCha8Rng, thin: bool) -> BoxObstacle {
    let r = rng.random_range(0.45..1.5);
    let phi = rng.random_range(-3.1..3.1f64);
    let half = if thin {
        Vector3::new(
            0.005,
            rng.random_range(0.1..0.6),
            rng.random_range(0.1..0.6),
        )
    } else {
        Vector3::new(
            rng.random_range(0.01..0.2),
            rng.random_range(0.01..0.2),
            rng.random_range(0.01..0.3),
        )
    };
    let z = rng.random_range(0.0..1.9);
    let yaw = rng.random_range(-3.1..3.1f64);
    BoxObstacle {
        world_from_box: Isometry3::from_parts(
            Translation3::new(r * phi.cos(), r * phi.sin(), z),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        ),
        half_extents_m: half,
    }
}

/// A scene with `n` random boxes (named `box_0` …), seeded.
pub fn random_scene(seed: u64, n: usize, thin: usize) -> Scene {
    random_scene_on(coarse_table(), seed, n, thin)
}

/// A scene on `table` with `n` random boxes, the first `thin` of them 1 cm plates.
pub fn random_scene_on(table: Arc<OcmemTable>, seed: u64, n: usize, thin: usize) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scene = Scene::new(robot().clone(), arm().clone(), table);
    for i in 0..n {
        let b = random_box(&mut rng, i < thin);
        scene.add_box(&format!("box_{i}"), b);
    }
    scene
}

/// Draws wrist positions in free cells of `scene`'s map and hands each to `visit` with the cell,
/// a hand yaw (radians) and a gripper opening (metres), as the conservative checks test them:
/// up to `cells` free cells out of 4000 draws, the first `frontier` of them next to an
/// obstacle's forbidden cells (where a non-conservative map would fail first), and four
/// positions in each, biased to the cell's corners and faces (where they matter most).
pub fn visit_free_cell_samples(
    scene: &Scene,
    rng: &mut ChaCha8Rng,
    cells: usize,
    frontier: usize,
    mut visit: impl FnMut(CCell, Cyl, f64, f64),
) {
    let spec = *scene.spec();
    let mut found = 0;
    for _ in 0..4000 {
        if found == cells {
            break;
        }
        let c = CCell {
            r: rng.random_range(0..spec.n_r),
            phi: rng.random_range(0..spec.n_phi),
            z: rng.random_range(0..spec.n_z),
        };
        if !scene.map().is_free(c) {
            continue;
        }
        let at_frontier = spec
            .neighbours(c)
            .any(|n| matches!(scene.map().explain(n), Some(Forbidden::Obstacles(_))));
        if !at_frontier && found < frontier {
            continue;
        }
        found += 1;
        let (r0, r1) = spec.r_bounds(c.r);
        let (p0, p1) = spec.phi_bounds(c.phi);
        let (z0, z1) = spec.z_bounds(c.z);
        let pick = |rng: &mut ChaCha8Rng, a: f64, b: f64| match rng.random_range(0..4) {
            0 => a,
            1 => b,
            _ => rng.random_range(a..=b),
        };
        for _ in 0..4 {
            let p = Cyl {
                r_m: pick(rng, r0, r1),
                phi_rad: pick(rng, p0, p1),
                z_m: pick(rng, z0, z1),
            };
            let yaw_rad = rng.random_range(-3.1..3.1);
            let width_m = rng.random_range(0.0..=scene.robot().gripper().max_width_m);
            visit(c, p, yaw_rad, width_m);
        }
    }
}

/// The tool pose that puts the wrist centre at `p` with the hand pointing down, turned by
/// `yaw_rad` from the position's azimuth.
pub fn hand_down_tool(robot: &Robot, p: Cyl, yaw_rad: f64) -> Iso3 {
    let xyz = p.to_xyz();
    let w = Point3::new(xyz[0], xyz[1], xyz[2]);
    let rot = hand_down(p.phi_rad + yaw_rad);
    Iso3::from_parts((w.coords - rot * robot.wrist_in_tool().coords).into(), rot)
}

/// The arm's configuration with the wrist at `p` (hand down, turned by `yaw_rad`) on the
/// default branch; a free cell's position must have one, so IK failing panics.
pub fn free_cell_configuration(robot: &Robot, p: Cyl, yaw_rad: f64) -> wismo_robot::Joints {
    let tool = hand_down_tool(robot, p, yaw_rad);
    robot
        .ik_tool(&tool, wismo_robot::KinematicState::default())
        .unwrap_or_else(|e| panic!("free cell but IK fails at {p:?}: {e}"))
}

/// The moving links' collision primitives at `q` as parry shapes in the world:
/// `(link index, world_from_parry, shape)` (the fixed base left out).
pub fn moving_parry_shapes(
    robot: &Robot,
    q: &wismo_robot::Joints,
    width_m: f64,
) -> Vec<(usize, Iso3, SharedShape)> {
    robot
        .placed_shapes(q, width_m)
        .into_iter()
        .filter(|s| robot.links()[s.link].parent.is_some())
        .map(|s| {
            let (shape_from_parry, shape) = s.shape.to_parry();
            (s.link, s.world_from_shape * shape_from_parry, shape)
        })
        .collect()
}

/// The least exact (parry) distance from `shape` placed at `pose` to the scene's exact
/// obstacles, metres (infinite without obstacles).
pub fn obstacle_distance_m(scene: &Scene, pose: &Iso3, shape: &SharedShape) -> f64 {
    let mut least = f64::INFINITY;
    for o in scene.exact_obstacles() {
        let d = query::distance(pose, shape.as_ref(), &o.world_from_shape, o.shape.as_ref())
            .expect("supported shapes");
        least = least.min(d);
    }
    least
}
