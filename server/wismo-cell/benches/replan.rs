//! Sensor report → new path spliced: a 10 cm box on the path of freezer.pre → probe_1.pre, seen
//! mid-motion; mapped into the c-space, the splice planned and timed from the arm's state.
//! `cargo bench -p wismo-cell --bench replan`.
#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use wismo_cspace::{
    ArmState, BoxObstacle, CSpaceConfig, Planner, PlannerKind, Scene, SpliceGoal, SpliceOptions,
    splice,
};
use wismo_robot::{Iso3, Point3, Vec3, World};

fn replan(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/space-lab");
    let world = World::load(&root).unwrap();
    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false).unwrap();
    let from = world.resolve("freezer", "pre").unwrap();
    let to = world.resolve("probe_1", "pre").unwrap();
    let plan = scene.plan_tool(&from, &to, PlannerKind::Minpot).unwrap();
    let traj = plan.trajectory;
    let t = 0.3 * traj.duration_s();
    let q = traj.sample(t);
    let qb = traj.sample(t - 0.005);
    let state = ArmState {
        q_rad: q,
        qdot_rad_s: std::array::from_fn(|j| (q[j] - qb[j]) / 0.005),
    };
    let hit = scene
        .robot()
        .tool_pose(&traj.sample(0.5 * traj.duration_s()))
        * Point3::origin();
    let goal_wrist = scene.robot().wrist_for_tool(&to);
    let goal = SpliceGoal {
        wrist: goal_wrist,
        yaw_offset_rad: 0.0,
    };
    let b = BoxObstacle {
        world_from_box: Iso3::translation(hit.x, hit.y, hit.z),
        half_extents_m: Vec3::new(0.085, 0.085, 0.085),
    };
    let mut planner = Planner::new();
    let robot = scene.robot().clone();
    scene.add_box("radar:box_1", b);
    let once = splice(
        &robot,
        scene.map(),
        &mut planner,
        PlannerKind::Minpot,
        &state,
        &goal,
        &SpliceOptions::default(),
    );
    eprintln!(
        "splice once: {:?}",
        once.as_ref().map(|s| s.trajectory.duration_s())
    );
    scene.remove_obstacle("radar:box_1");
    c.bench_function(
        "radar report -> box mapped -> splice planned and timed",
        |bch| {
            bch.iter(|| {
                scene.add_box("radar:box_1", b);
                let s = splice(
                    &robot,
                    scene.map(),
                    &mut planner,
                    PlannerKind::Minpot,
                    &state,
                    &goal,
                    &SpliceOptions::default(),
                );
                scene.remove_obstacle("radar:box_1");
                s.is_ok()
            })
        },
    );
}

criterion_group!(benches, replan);
criterion_main!(benches);
