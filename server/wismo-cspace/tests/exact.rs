//! The fast exact check against the reference sampler: on random obstacles (boxes, cylinders,
//! balls, any pose) and random joint trajectories (near contact, through obstacles, coarse and
//! fine steps, any gripper opening) and on planned motions in the shipped worlds, both give the
//! same configurations, the same contacts in the same order, the same continuity verdict and the
//! same least clearance (to 1e-6 m; the samples are the same and parry is asked with the same
//! poses, so in practice to the bit, or to 1e-9 m where samples tie).
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use proptest::prelude::*;
use wismo_cspace::{
    CSpaceConfig, ExactObstacle, ExactReport, JointTrajectory, PlannerKind, Scene, ball_cover,
    exact_check, exact_check_reference, exact_check_with_stats, shape_distance_lower_bound,
};
use wismo_robot::Joints;

fn assert_same(fast: &ExactReport, reference: &ExactReport, what: &str) {
    assert_eq!(
        fast.configurations, reference.configurations,
        "{what}: configurations"
    );
    assert_eq!(fast.hits, reference.hits, "{what}: contacts");
    assert_eq!(fast.continuous, reference.continuous, "{what}: continuity");
    let (a, b) = (fast.min_clearance_m, reference.min_clearance_m);
    assert!(
        a == b || (a - b).abs() <= 1e-6,
        "{what}: least clearance {a} vs reference {b}"
    );
}

/// An obstacle: kind 0 box, 1 cylinder, 2 ball; placed around the robot.
fn obstacle(
    i: usize,
    kind: u8,
    r_m: f64,
    phi_rad: f64,
    z_m: f64,
    size_m: [f64; 3],
    rpy: [f64; 3],
) -> ExactObstacle {
    let shape = match kind {
        0 => SharedShape::cuboid(size_m[0], size_m[1], size_m[2]),
        1 => SharedShape::cylinder(size_m[2], size_m[0]),
        _ => SharedShape::ball(size_m[0]),
    };
    ExactObstacle {
        name: format!("o{i}"),
        world_from_shape: Isometry3::from_parts(
            Translation3::new(r_m * phi_rad.cos(), r_m * phi_rad.sin(), z_m),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ),
        shape,
    }
}

fn obstacle_strategy() -> impl Strategy<Value = (u8, f64, f64, f64, [f64; 3], [f64; 3])> {
    (
        0u8..3,
        0.3..1.6f64,
        -3.2..3.2f64,
        -0.1..1.9f64,
        [0.01..0.35f64, 0.01..0.35f64, 0.01..0.35f64],
        [-3.2..3.2f64, -3.2..3.2f64, -3.2..3.2f64],
    )
}

/// A trajectory through random waypoints (fractions of each joint's range), each leg cut into
/// `steps` straight pieces.
fn trajectory(waypoints: &[[f64; 6]], steps: &[usize]) -> JointTrajectory {
    let joints = robot().joints();
    let q_of = |w: &[f64; 6]| -> Joints {
        std::array::from_fn(|j| {
            joints[j].lower_rad + w[j] * (joints[j].upper_rad - joints[j].lower_rad)
        })
    };
    let mut traj = JointTrajectory::default();
    let mut t = 0.0;
    traj.q_rad.push(q_of(&waypoints[0]));
    traj.t_s.push(t);
    for (k, w) in waypoints.windows(2).enumerate() {
        let (a, b) = (q_of(&w[0]), q_of(&w[1]));
        let n = steps[k % steps.len()];
        for i in 1..=n {
            let s = i as f64 / n as f64;
            t += 0.01;
            traj.t_s.push(t);
            traj.q_rad
                .push(std::array::from_fn(|j| a[j] + s * (b[j] - a[j])));
        }
    }
    traj.wrist_m = traj.q_rad.iter().map(|_| [0.0; 3]).collect();
    traj
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(12) as u32, ..ProptestConfig::default() })]

    /// Random worlds and random motions: the same report as the reference sampler.
    #[test]
    fn exact_check_equals_the_reference_sampler(
        obstacles in prop::collection::vec(obstacle_strategy(), 0..7),
        // Waypoints near the middle of each range keep most motions in the workspace; a wide
        // spread sweeps through the obstacles as well.
        waypoints in prop::collection::vec([0.2..0.8f64, 0.1..0.9, 0.1..0.9, 0.0..1.0, 0.1..0.9, 0.0..1.0], 2..4),
        steps in prop::collection::vec(1usize..8, 1..4),
        width_frac in 0.0..1.0f64,
        max_step_rad in prop::sample::select(vec![0.005, 0.02, 0.05]),
    ) {
        let obstacles: Vec<ExactObstacle> = obstacles
            .into_iter()
            .enumerate()
            .map(|(i, (k, r, phi, z, size, rpy))| obstacle(i, k, r, phi, z, size, rpy))
            .collect();
        let traj = trajectory(&waypoints, &steps);
        let width = width_frac * robot().gripper().max_width_m;
        let fast = exact_check(robot(), width, &obstacles, &traj, max_step_rad);
        let reference = exact_check_reference(robot(), width, &obstacles, &traj, max_step_rad);
        assert_same(&fast, &reference, "random");
    }

    /// Boxes next to the hand (box–box pairs, whose parry distance is not the true distance
    /// but a distance between two points of the shapes) on slow motions into and out of them.
    #[test]
    fn exact_check_equals_the_reference_near_the_hand(
        boxes in prop::collection::vec(([-0.15..0.15f64, -0.15..0.15, -0.15..0.15], [0.01..0.12f64, 0.01..0.12, 0.01..0.12], [-3.2..3.2f64, -3.2..3.2, -3.2..3.2]), 1..4),
        a in [0.3..0.7f64, 0.3..0.7, 0.3..0.7, 0.2..0.8, 0.3..0.7, 0.2..0.8],
        b in [0.3..0.7f64, 0.3..0.7, 0.3..0.7, 0.2..0.8, 0.3..0.7, 0.2..0.8],
        steps in 2usize..40,
        width_frac in 0.0..1.0f64,
    ) {
        let traj = trajectory(&[a, b], &[steps]);
        let tool = robot().tool_pose(&traj.q_rad[traj.q_rad.len() / 2]);
        let obstacles: Vec<ExactObstacle> = boxes
            .iter()
            .enumerate()
            .map(|(i, (off, half, rpy))| ExactObstacle {
                name: format!("b{i}"),
                world_from_shape: Isometry3::from_parts(
                    Translation3::from(tool.translation.vector + nalgebra::Vector3::new(off[0], off[1], off[2])),
                    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
                ),
                shape: SharedShape::cuboid(half[0], half[1], half[2]),
            })
            .collect();
        let width = width_frac * robot().gripper().max_width_m;
        let fast = exact_check(robot(), width, &obstacles, &traj, 0.02);
        let reference = exact_check_reference(robot(), width, &obstacles, &traj, 0.02);
        assert_same(&fast, &reference, "near the hand");
    }

    /// The hand lowered onto a box whose faces are parallel to the gripper's: parry's box–box
    /// distance then projects one support vertex and can report far more than the true gap
    /// (a vertex beyond the overlap of the faces), and the hand ends inside the box.
    #[test]
    fn exact_check_equals_the_reference_lowering_onto_an_aligned_box(
        x in 0.5..0.9f64,
        y in -0.3..0.3f64,
        offset in [-0.15..0.15f64, -0.15..0.15],
        half in [0.02..0.12f64, 0.02..0.12, 0.02..0.12],
        depth in 0.0..0.08f64,
        steps in 5usize..60,
    ) {
        let r = robot();
        let tool_at = |z: f64| {
            Isometry3::from_parts(
                Translation3::new(x, y, z),
                wismo_robot::math::hand_down(y.atan2(x)),
            )
        };
        let (Ok(qa), Ok(qb)) = (
            r.ik_tool(&tool_at(1.2), wismo_robot::KinematicState::default()),
            r.ik_tool(&tool_at(0.9), wismo_robot::KinematicState::default()),
        ) else {
            return Ok(());
        };
        let mut traj = JointTrajectory::default();
        for i in 0..=steps {
            let s = i as f64 / steps as f64;
            traj.t_s.push(0.01 * i as f64);
            traj.q_rad.push(std::array::from_fn(|j| qa[j] + s * (qb[j] - qa[j])));
            traj.wrist_m.push([0.0; 3]);
        }
        // The box hangs below the lowest tool pose, faces parallel to the gripper's.
        let bottom = r.tool_pose(&qb);
        let centre = bottom
            * nalgebra::Point3::new(offset[0], offset[1], half[2] - depth);
        let obstacles = vec![ExactObstacle {
            name: "aligned".into(),
            world_from_shape: Isometry3::from_parts(centre.coords.into(), bottom.rotation),
            shape: SharedShape::cuboid(half[0], half[1], half[2]),
        }];
        let fast = exact_check(r, 0.0, &obstacles, &traj, 0.02);
        let reference = exact_check_reference(r, 0.0, &obstacles, &traj, 0.02);
        assert_same(&fast, &reference, "lowering onto an aligned box");
    }

    /// The hand carried level over a box or past an upright cylinder (tool path straight in
    /// Cartesian space), as gross motions carry it over tables and probes: long stretches whose
    /// clearances tie to the nanometre, where the axis-aligned bounds are exact and the least
    /// clearance is decided after the walk. The same report as the reference sampler (the least
    /// clearance to 1e-9 m), without a second walk.
    #[test]
    fn exact_check_equals_the_reference_carrying_the_hand_level(
        from in [0.45..0.95f64, -0.5..0.5],
        to in [0.45..0.95f64, -0.5..0.5],
        z in 0.85..1.25f64,
        yaw in -3.2..3.2f64,
        cylinder in any::<bool>(),
        offset in [-0.25..0.25f64, -0.25..0.25],
        half in [0.01..0.3f64, 0.01..0.3, 0.01..0.3],
        gap in 0.005..0.25f64,
        steps in 5usize..80,
        width_frac in 0.0..1.0f64,
    ) {
        let r = robot();
        let mut traj = JointTrajectory::default();
        for i in 0..=steps {
            let s = i as f64 / steps as f64;
            let (x, y) = (from[0] + s * (to[0] - from[0]), from[1] + s * (to[1] - from[1]));
            let tool = Isometry3::from_parts(
                Translation3::new(x, y, z),
                wismo_robot::math::hand_down(y.atan2(x) + yaw),
            );
            let Ok(q) = r.ik_tool(&tool, wismo_robot::KinematicState::default()) else {
                return Ok(());
            };
            if let Some(prev) = traj.q_rad.last()
                && (0..6).any(|j| (q[j] - prev[j]).abs() > 0.25)
            {
                return Ok(());
            }
            traj.t_s.push(0.01 * i as f64);
            traj.q_rad.push(q);
            traj.wrist_m.push([0.0; 3]);
        }
        // The obstacle's top `gap` below the jaw tips (5 cm above the tool point).
        let top = z + 0.05 - gap;
        let centre = Translation3::new(
            0.5 * (from[0] + to[0]) + offset[0],
            0.5 * (from[1] + to[1]) + offset[1],
            top - half[2],
        );
        let obstacles = vec![if cylinder {
            ExactObstacle {
                name: "probe".into(),
                world_from_shape: Isometry3::from_parts(
                    centre,
                    UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
                ),
                shape: SharedShape::cylinder(half[2], half[0]),
            }
        } else {
            ExactObstacle {
                name: "table".into(),
                world_from_shape: Isometry3::from_parts(
                    centre,
                    UnitQuaternion::from_euler_angles(0.0, 0.0, offset[0] * 4.0),
                ),
                shape: SharedShape::cuboid(half[0], half[1], half[2]),
            }
        }];
        let width = width_frac * r.gripper().max_width_m;
        let (fast, stats) = exact_check_with_stats(r, width, &obstacles, &traj, 0.02);
        let reference = exact_check_reference(r, width, &obstacles, &traj, 0.02);
        assert_same(&fast, &reference, "carrying the hand level");
        let (a, b) = (fast.min_clearance_m, reference.min_clearance_m);
        prop_assert!(a == b || (a - b).abs() <= 1e-9, "least clearance {a} vs {b}");
        prop_assert_eq!(stats.rewalks, 0);
    }

    /// The ball bound used by the broad phase (and the cell's contact check) never exceeds
    /// parry's distance, for every primitive of the robot in any configuration.
    #[test]
    fn shape_bound_is_below_parrys_distance(
        o in obstacle_strategy(),
        w in [0.0..1.0f64, 0.0..1.0, 0.0..1.0, 0.0..1.0, 0.0..1.0, 0.0..1.0],
    ) {
        let ob = obstacle(0, o.0, o.1, o.2, o.3, o.4, o.5);
        let q = trajectory(&[w, w], &[1]).q_rad[0];
        for s in robot().placed_shapes(&q, 0.0) {
            let (shape_from_parry, shape) = s.shape.to_parry();
            let d = query::distance(
                &(s.world_from_shape * shape_from_parry),
                shape.as_ref(),
                &ob.world_from_shape,
                ob.shape.as_ref(),
            )
            .unwrap();
            let bound = shape_distance_lower_bound(&s.shape, &s.world_from_shape, &ob);
            prop_assert!(bound <= d, "bound {bound} above parry's {d}");
            prop_assert!(!ball_cover(&s.shape).is_empty());
        }
    }
}

/// Dense samples on a straight motion through a box: contacts found at the same samples, and the
/// motion is not continuous-free.
#[test]
fn a_motion_through_a_box_has_the_same_contacts() {
    let obstacles = vec![obstacle(
        0,
        0,
        0.9,
        0.0,
        1.0,
        [0.1, 0.4, 0.1],
        [0.0, 0.0, 0.0],
    )];
    let traj = trajectory(
        &[
            [0.35, 0.5, 0.5, 0.5, 0.5, 0.5],
            [0.65, 0.5, 0.5, 0.5, 0.5, 0.5],
        ],
        &[40],
    );
    let fast = exact_check(robot(), 0.0, &obstacles, &traj, 0.02);
    let reference = exact_check_reference(robot(), 0.0, &obstacles, &traj, 0.02);
    assert_same(&fast, &reference, "through a box");
    assert!(!reference.hits.is_empty() || reference.min_clearance_m > 0.0);
}

/// Planned motions between the pre-positions of the shipped worlds (what the server checks),
/// for the r3 and the two arms with offsets: the same reports, with far fewer exact queries
/// than the reference's pairs × samples, and never a second walk.
#[test]
fn planned_motions_in_the_shipped_worlds_give_the_same_report() {
    for name in ["space-lab", "assembly", "space-lab-kr6", "space-lab-puma"] {
        let world = shipped_world(name);
        let (mut scene, _) =
            Scene::from_world(&world, &CSpaceConfig::default(), false).expect("scene");
        let (mut queries, mut reference_pairs) = (0, 0);
        for (a, b, ta, tb) in pre_pairs(&world, cases(5)) {
            let Ok(plan) = scene.plan_tool(&ta, &tb, PlannerKind::Minpot) else {
                continue;
            };
            let obstacles = scene.exact_obstacles();
            let reference = exact_check_reference(
                scene.robot(),
                scene.gripper_width_m,
                obstacles,
                &plan.trajectory,
                0.02,
            );
            let (fast, stats) = exact_check_with_stats(
                scene.robot(),
                scene.gripper_width_m,
                obstacles,
                &plan.trajectory,
                0.02,
            );
            assert_same(&fast, &reference, &format!("{name}: {a}.pre → {b}.pre"));
            assert_eq!(stats.rewalks, 0, "{name}: {a}.pre → {b}.pre walked twice");
            assert_eq!(plan.exact, fast, "the scene uses the fast check");
            queries += stats.exact_queries;
            reference_pairs += reference.configurations * obstacles.len();
        }
        assert!(
            queries * 4 < reference_pairs,
            "{name}: {queries} exact queries against the reference's {reference_pairs} pairs"
        );
    }
}

#[test]
fn an_empty_world_and_an_empty_trajectory() {
    let traj = trajectory(&[[0.5; 6], [0.6; 6]], &[5]);
    let fast = exact_check(robot(), 0.0, &[], &traj, 0.02);
    assert_same(
        &fast,
        &exact_check_reference(robot(), 0.0, &[], &traj, 0.02),
        "empty world",
    );
    let empty = JointTrajectory::default();
    let o = vec![obstacle(0, 2, 1.0, 0.0, 1.0, [0.1; 3], [0.0; 3])];
    assert_same(
        &exact_check(robot(), 0.0, &o, &empty, 0.02),
        &exact_check_reference(robot(), 0.0, &o, &empty, 0.02),
        "empty trajectory",
    );
}
