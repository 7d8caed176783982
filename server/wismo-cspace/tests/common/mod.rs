//! Shared fixtures: the real MANUTEC r3 from `worlds/robots/`, a coarse table built once per test
//! binary, and random worlds of boxes.
#![allow(clippy::expect_used, clippy::unwrap_used, dead_code)]

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{ArmModel, BoxObstacle, OcmemTable, Scene};
use wismo_robot::Robot;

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
