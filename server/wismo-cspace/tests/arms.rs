//! The c-space of every shipped robot (the MANUTEC r3 without offsets, the PUMA 560 and the
//! KR 6 R900 with offsets) on every branch it allows: the conservative claim against exact
//! geometry, random-world planning with the executed trajectory checked exactly, and a target
//! that only a non-default branch reaches.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use std::sync::Arc;

use common::{
    PAD_M, cases, hand_down_tool, obstacle_distance_m, planned_map, random_box, random_free,
    visit_free_cell_samples, worlds_dir,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{
    ArmModel, BoxObstacle, CCell, Cyl, GridView, GrossSegment, MotionOptions, OcmemTable,
    PlannerKind, Scene, SceneError, segment_free,
};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, Joints, KinematicState, Point3, Robot, kinematic_state};

/// The shipped robots.
const ROBOTS: [&str; 3] = ["manutec_r3", "puma_560", "kuka_kr6_r900"];

fn load(name: &str) -> Robot {
    Robot::from_urdf_file(&worlds_dir().join(format!("robots/{name}.urdf"))).expect("loads")
}

/// The arm models and coarse tables (10 cm × 10 cm × 4°) of every branch a robot allows.
fn spaces(robot: &Robot) -> Vec<(ArmModel, Arc<OcmemTable>)> {
    KinematicState::all()
        .into_iter()
        .filter_map(|b| ArmModel::from_robot_branch(robot, None, b).ok())
        .map(|arm| {
            let spec = arm.default_grid(0.1, 0.1, 90);
            let table = Arc::new(OcmemTable::build(&arm, spec, PAD_M, false));
            (arm, table)
        })
        .collect()
}

/// Links the pedestal carries or J1 alone turns (they stand on the floor by design).
fn grounded_links(robot: &Robot) -> Vec<bool> {
    let a = robot.link_poses(&[0.0; 6], 0.0);
    let b = robot.link_poses(&[0.0, 0.3, 0.3, 0.3, 0.3, 0.3], 0.0);
    a.iter()
        .zip(&b)
        .map(|(x, y)| {
            (x.translation.vector - y.translation.vector).norm() < 1e-12
                && x.rotation.angle_to(&y.rotation) < 1e-12
        })
        .collect()
}

fn check_position(scene: &Scene, branch: KinematicState, p: Cyl, yaw: f64, width: f64) -> f64 {
    let robot = scene.robot();
    let tool = hand_down_tool(robot, p, yaw);
    let q = robot.ik_tool(&tool, branch).unwrap_or_else(|e| {
        panic!(
            "{}: free cell on {branch} but IK fails at {p:?}: {e}",
            robot.name()
        )
    });
    assert_eq!(
        robot.self_collision(&q, width),
        None,
        "self-collision at {p:?} on {branch}"
    );
    let grounded = grounded_links(robot);
    let mut clearance = f64::INFINITY;
    for s in robot.placed_shapes(&q, width) {
        if grounded[s.link] {
            continue;
        }
        let (shape_from_parry, shape) = s.shape.to_parry();
        let pose = s.world_from_shape * shape_from_parry;
        assert!(
            shape.compute_aabb(&pose).mins.z >= PAD_M - 1e-9,
            "{}: link {} near the floor at {p:?} on {branch}",
            robot.name(),
            robot.links()[s.link].name
        );
        clearance = clearance.min(obstacle_distance_m(scene, &pose, &shape));
    }
    clearance
}

/// A random box within the arm's reach, clear of the pedestal (scaled from the r3's boxes).
fn box_for(rng: &mut ChaCha8Rng, arm: &ArmModel, thin: bool) -> BoxObstacle {
    let mut b = random_box(rng, thin);
    let scale = (arm.upper_arm_m + arm.forearm_m) / 1.23;
    let t = b.world_from_box.translation.vector;
    b.world_from_box.translation.vector = nalgebra::Vector3::new(t.x * scale, t.y * scale, t.z);
    b
}

#[test]
fn offset_arms_load_on_their_branches_and_the_r3_refuses_a_wrist_flip() {
    for name in ["puma_560", "kuka_kr6_r900"] {
        let robot = load(name);
        let n = KinematicState::all()
            .into_iter()
            .filter(|b| ArmModel::from_robot_branch(&robot, None, *b).is_ok())
            .count();
        assert!(n >= 2, "{name}: only {n} branches fit");
        let arm = ArmModel::from_robot(&robot, None).expect("default branch fits");
        assert!(
            arm.shoulder_x_m.abs() > 1e-3 || arm.lateral_m.abs() > 1e-3,
            "{name} has offsets"
        );
    }
    let r3 = load("manutec_r3");
    let flip = KinematicState {
        wrist: wismo_robot::Wrist::Flip,
        ..KinematicState::default()
    };
    let err = ArmModel::from_robot_branch(&r3, None, flip).expect_err("J4 cannot make a half turn");
    assert!(err.to_string().contains("joint limits"), "{err}");
}

/// No false free cell: every wrist position in a free cell, on every branch, with any hand yaw
/// and gripper opening, keeps the real arm the padding away from every box and the floor.
#[test]
fn free_cells_of_every_robot_are_padding_clear_on_every_branch() {
    for name in ROBOTS {
        let robot = load(name);
        let mut tested = 0;
        for (arm, table) in spaces(&robot) {
            let branch = arm.branch;
            for seed in 0..cases(40) as u64 {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut scene = Scene::new(robot.clone(), arm.clone(), table.clone());
                for i in 0..1 + (seed % 5) as usize {
                    let b = box_for(&mut rng, &arm, i < (seed % 3) as usize);
                    scene.add_box(&format!("box_{i}"), b);
                }
                visit_free_cell_samples(&scene, &mut rng, 10, 7, |c, p, yaw, width| {
                    let d = check_position(&scene, branch, p, yaw, width);
                    assert!(
                        d >= PAD_M - 1e-9,
                        "{name} {branch} world {seed}: free cell {c:?} at {p:?} is {d:.4} m from a box"
                    );
                    tested += 1;
                });
            }
        }
        assert!(tested > 1500, "{name}: too few positions tested: {tested}");
    }
}

/// Random worlds: every planned motion stays in free cells, keeps its branch, its executed
/// trajectory passes the exact check and keeps the limits.
#[test]
fn every_robot_plans_random_worlds_on_every_branch_and_the_trajectories_are_exactly_free() {
    for name in ROBOTS {
        let robot = load(name);
        let spaces = spaces(&robot);
        let (mut executed, mut tried, mut j6_refused) = (0, 0, 0);
        for seed in 0..cases(60) as u64 {
            let (arm, table) = &spaces[seed as usize % spaces.len()];
            let branch = arm.branch;
            let mut rng = ChaCha8Rng::seed_from_u64(500 + seed);
            let mut scene = Scene::new(robot.clone(), arm.clone(), table.clone());
            for i in 0..(seed % 4) as usize {
                let b = box_for(&mut rng, arm, false);
                scene.add_box(&format!("box_{i}"), b);
            }
            let spec = *scene.spec();
            let (Some(a), Some(b)) = (
                random_free(&scene, &mut rng, 20_000),
                random_free(&scene, &mut rng, 20_000),
            ) else {
                continue;
            };
            let at = |c: CCell| {
                let p = spec.centre(c).to_xyz();
                Point3::new(p[0], p[1], p[2])
            };
            let opts = MotionOptions {
                yaw_offset_rad: (rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)),
                branch,
                ..MotionOptions::default()
            };
            tried += 1;
            match scene.plan_wrist(&at(a), &at(b), PlannerKind::Minpot, &opts) {
                Ok(plan) => {
                    // The waypoints stay in free cells of the grid the path was planned on
                    // (the finer one after a fallback).
                    let planned = planned_map(&scene, branch, &plan);
                    let map = &*planned;
                    assert_eq!(*map.table().spec(), plan.grid);
                    // The last fallback plans without cells (the grids found no way): it
                    // keeps the padding only away from the ends; the exact check has the word.
                    let on_grid = plan.planner != PlannerKind::ExactLattice;
                    // End motions (out of a free pocket the other end's region does not
                    // reach) are exactly checked, not held to cells.
                    let lead = plan.escape.as_ref().map_or(0, |e| e.via_m.len() + 1);
                    let tail = plan.approach.as_ref().map_or(0, |a| a.via_m.len() + 1);
                    if on_grid {
                        let n = plan.waypoints.len();
                        for w in plan.waypoints[lead..n - tail].windows(2) {
                            assert!(
                                segment_free(map, w[0].wrist, w[1].wrist),
                                "{name} {branch} world {seed}: {} ({:?}), attempts {:?}",
                                plan.answered_by(),
                                plan.grid,
                                plan.attempts
                            );
                        }
                    }
                    assert!(
                        plan.exact.is_free(),
                        "{name} {branch} world {seed}: {:?}",
                        plan.exact.hits
                    );
                    assert!(!on_grid || plan.exact.min_clearance_m >= PAD_M - 1e-9);
                    for q in &plan.trajectory.q_rad {
                        assert_eq!(
                            kinematic_state(&robot, q),
                            branch,
                            "{name}: the motion keeps its branch"
                        );
                    }
                    let (v, acc) = plan
                        .trajectory
                        .limit_ratios(&arm.max_speed_rad_s, &arm.max_accel_rad_s2);
                    assert!(
                        v <= 1.0 + 1e-9 && acc <= 1.0 + 1e-9,
                        "{name}: ×{v:.3} ×{acc:.3}"
                    );
                    executed += 1;
                }
                Err(SceneError::Refused(_)) => {}
                // A known gap: near J6's limit a yawed hand can need a whole turn of J6 that
                // the limits do not allow; the trajectory refuses (never runs) the motion.
                Err(SceneError::Motion(wismo_cspace::MotionError::Discontinuous {
                    joint: 6,
                    ..
                })) => {
                    j6_refused += 1;
                }
                Err(e) => panic!("{name} {branch} world {seed}: {e}"),
            }
        }
        assert!(
            executed * 3 > tried,
            "{name}: executed {executed} of {tried}"
        );
        assert!(
            j6_refused * 10 <= tried,
            "{name}: J6 refused {j6_refused} of {tried}"
        );
    }
}

/// Plans a gross motion from `q_start` to the wrist position `goal` (hand down) that only a
/// branch other than the start's reaches, and checks it: it changes branch (a joint-space
/// motion through free space, checked exactly), then plans on the other branch; the whole
/// executed trajectory is continuous, exactly free and ends at the goal on the other branch.
fn check_branch_change(scene: &mut Scene, q_start: Joints, goal: Point3) {
    let robot = scene.robot().clone();
    let default = kinematic_state(&robot, &q_start);
    assert!(scene.why_forbidden_on(&goal, default).is_some());
    let rot = hand_down(goal.y.atan2(goal.x));
    let to = Iso3::from_parts(
        (goal.coords - rot * robot.wrist_in_tool().coords).into(),
        rot,
    );
    let plan = scene
        .plan_gross(&q_start, &to, PlannerKind::Minpot)
        .expect("planned via another branch");
    let branches = plan.branches();
    assert_eq!(branches.first(), Some(&default));
    assert_eq!(
        branches.last(),
        Some(&plan.segments.last().unwrap().branch())
    );
    assert_ne!(branches.last(), Some(&default), "{branches:?}");
    assert!(
        plan.segments
            .iter()
            .any(|s| matches!(s, GrossSegment::BranchChange(_)))
    );
    assert!(
        plan.is_exactly_free(),
        "every segment passes its exact check"
    );
    // Executed: the concatenated trajectory is continuous (no jump at the change) and ends at
    // the goal on the other branch.
    let traj = plan.trajectory();
    assert_eq!(traj.q_rad[0], q_start);
    for w in traj.q_rad.windows(2) {
        for (j, (b, a)) in w[1].iter().zip(&w[0]).enumerate() {
            assert!((b - a).abs() < 0.3, "jump in J{}", j + 1);
        }
    }
    let end = *traj.q_rad.last().unwrap();
    assert!((robot.wrist_centre(&end) - goal).norm() < 1e-6);
    assert_ne!(kinematic_state(&robot, &end), default);
    // And against the exact geometry once more, as a whole (obstacles).
    assert!(scene.exact_check(&traj).hits.is_empty());
}

/// The r3 reaches straight behind itself only over its back: J1's ±2.97 rad keep the default
/// branch from azimuth π, the back branch gets there with J1 near 0.
#[test]
fn a_target_behind_the_r3_is_reached_on_the_back_branch() {
    let robot = load("manutec_r3");
    let mut scene = Scene::with_branches(robot.clone(), spaces(&robot));
    assert!(scene.branches().len() >= 2, "{:?}", scene.branches());
    let default = KinematicState::default();
    let spec = *scene.spec();
    let behind = spec.n_phi / 2;
    let goal = (0..spec.n_z)
        .flat_map(|z| (0..spec.n_r).map(move |r| CCell { r, phi: behind, z }))
        .find(|&c| {
            scene.branches()[1..]
                .iter()
                .any(|b| scene.map_of(*b).unwrap().is_free(c))
                && matches!(
                    scene.map_of(default).unwrap().explain(c),
                    Some(wismo_cspace::Forbidden::Static(
                        wismo_cspace::StaticReason::JointLimit
                    ))
                )
        })
        .map(|c| {
            let p = spec.centre(c).to_xyz();
            Point3::new(p[0], p[1], p[2])
        })
        .expect("a cell behind the robot only the back branch reaches");
    let q_start = robot
        .ik_wrist(&Point3::new(0.0, 0.8, 1.0), default)
        .expect("start");
    check_branch_change(&mut scene, q_start, goal);
}
