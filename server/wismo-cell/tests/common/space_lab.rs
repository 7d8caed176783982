//! The space-lab world and the actions and checks the simulated cell's tests share: the cell
//! on it, gross and fine motions to an object's named position, and the exact check of an
//! executed motion.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::Path;

use parry3d_f64::shape::SharedShape;
use wismo_cell::{
    Action, CellConfig, ForceGuard, Replan, SensorBatch, SimulatedCell, Target, target,
};
use wismo_cspace::{ExactObstacle, JointTrajectory};
use wismo_robot::{Iso3, Joints, Point3, Vec3, World};

/// The shipped space-lab world.
pub fn world() -> World {
    World::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/space-lab")).unwrap()
}

/// The simulated cell on `world` with the default configuration.
pub fn cell(world: &World) -> SimulatedCell {
    SimulatedCell::new(world, CellConfig::default()).unwrap()
}

/// The simulated cell on `world` with the radar off: nothing reports an unmodelled box, the
/// wrist force alone stops the arm at it.
pub fn cell_without_radar(world: &World) -> SimulatedCell {
    let cfg = CellConfig {
        radar: false,
        ..CellConfig::default()
    };
    SimulatedCell::new(world, cfg).unwrap()
}

/// The first replan of a motion, which must have gone round the radar's `track` (blocked by
/// `radar:<track>`) without stopping.
pub fn replanned_round<'a>(b: &'a SensorBatch, track: &str) -> &'a Replan {
    let replan = b.replans.first().expect("the motion was replanned");
    assert!(replan.stopped.is_none(), "{replan:?}");
    assert!(
        replan.blocked_by.contains(&format!("radar:{track}")),
        "{}",
        replan.blocked_by
    );
    replan
}

/// The target of `object`'s `position`, without offset.
pub fn to(w: &World, object: &str, position: &str) -> Target {
    target(w, object, position, Vec3::zeros()).unwrap()
}

/// Reaching probe_1 to grip it: over it, the jaws open, down onto its grip position guarded
/// at 10 N.
pub fn reach_probe_1(w: &World) -> [Action; 3] {
    [
        Action::GrossMotion {
            target: to(w, "probe_1", "pre"),
        },
        Action::OpenGripper,
        Action::FineMotion {
            target: to(w, "probe_1", "grip"),
            guard: Some(ForceGuard { max_force_n: 10.0 }),
        },
    ]
}

/// A target 3 m out, hand down: beyond the arm's reach.
pub fn far_away() -> Target {
    Target {
        name: "far away".into(),
        world_from_tool: Iso3::from_parts(
            Vec3::new(3.0, 0.0, 1.0).into(),
            wismo_robot::math::hand_down(0.0),
        ),
    }
}

/// A gross motion to `object`'s `position`.
pub fn go(w: &World, object: &str, position: &str) -> Action {
    Action::GrossMotion {
        target: to(w, object, position),
    }
}

/// A fine motion to `object`'s `position`, guarded at `guard_n` newtons if given.
pub fn fine(w: &World, object: &str, position: &str, guard_n: Option<f64>) -> Action {
    Action::FineMotion {
        target: to(w, object, position),
        guard: guard_n.map(|max_force_n| ForceGuard { max_force_n }),
    }
}

/// An executed motion `(time, joints)` as a trajectory for the exact check.
pub fn trajectory(samples: &[(f64, Joints)]) -> JointTrajectory {
    JointTrajectory::from_samples(samples)
}

/// A box of `size_m` centred at `centre_m`, as the exact check sees obstacles.
pub fn exact_box(name: &str, size_m: Vec3, centre_m: Point3) -> ExactObstacle {
    ExactObstacle {
        name: name.into(),
        world_from_shape: Iso3::translation(centre_m.x, centre_m.y, centre_m.z),
        shape: SharedShape::cuboid(size_m.x / 2.0, size_m.y / 2.0, size_m.z / 2.0),
    }
}

/// The modelled objects as the planner's scene has them (the radar's boxes left out).
pub fn modelled(c: &SimulatedCell) -> Vec<ExactObstacle> {
    c.scene()
        .exact_obstacles()
        .iter()
        .filter(|o| !o.name.starts_with("radar:"))
        .cloned()
        .collect()
}
