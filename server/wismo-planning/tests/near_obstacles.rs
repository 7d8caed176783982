//! A home pose a few centimetres from an obstacle: exactly free, but inside the c-space map's
//! conservative margin, so its cell is forbidden. The planner leaves it by an exactly checked
//! escape and `stow-all` runs; a home pose exactly in collision is refused naming the pair. For
//! the MANUTEC r3 (no offsets) and the KUKA KR 6 R900 (shoulder and elbow offsets).
//!
//! The obstacle is a post placed beside the arm at home, at a distance measured here with parry
//! on the URDF's collision shapes (the oracle), independently of the planner's own checks.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::{root, session};
use parry3d_f64::query;
use serde_json::{Value, json};
use wismo_cell::{ActionState, CellConfig, SimulatedCell};
use wismo_cspace::{CSpaceConfig, End, PlannerKind, Scene, SceneError};
use wismo_planning::{Event, Status};
use wismo_robot::{Iso3, Point3, World, kinematic_state};

/// Half the post's footprint, metres, and its height.
const POST_HALF_M: f64 = 0.04;
const POST_HEIGHT_M: f64 = 0.6;

/// The least exact distance between the arm's moving links at `q` and a post whose bottom
/// centre is `at` (both jaw openings; negative: penetration depth).
fn post_distance(world: &World, at: &Point3) -> f64 {
    let robot = world.robot();
    let q = world.home_joints();
    let post = parry3d_f64::shape::Cuboid::new(nalgebra::Vector3::new(
        POST_HALF_M,
        POST_HALF_M,
        POST_HEIGHT_M * 0.5,
    ));
    let post_pose = Iso3::translation(at.x, at.y, at.z + POST_HEIGHT_M * 0.5);
    let fixed = robot.placed_shapes(&[0.0; 6], 0.0);
    let mut best = f64::INFINITY;
    for width in [0.0, robot.gripper().max_width_m] {
        for p in robot.placed_shapes(&q, width) {
            // The pedestal does not move with the joints.
            if fixed
                .iter()
                .any(|f| f.link == p.link && f.world_from_shape == p.world_from_shape)
            {
                continue;
            }
            let (from_parry, shape) = p.shape.to_parry();
            let pose = p.world_from_shape * from_parry;
            let d = query::contact(&pose, shape.as_ref(), &post_pose, &post, 1.0)
                .unwrap()
                .map_or(1.0, |c| c.dist);
            best = best.min(d);
        }
    }
    best
}

/// The world `name` with a post beside the arm's wrist at home, across the arm's vertical plane
/// on the side `side` (±1, the side away from the cell's handling positions), at exact distance
/// `clearance_m` from the arm (found by bisection on the oracle).
fn world_with_post(name: &str, side: f64, clearance_m: f64) -> (Arc<World>, Point3) {
    let path = root().join("worlds").join(name).join("world.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let plain = World::from_str(&text, &path).unwrap();
    let wrist = plain.robot().wrist_centre(&plain.home_joints());
    let phi = wrist.y.atan2(wrist.x);
    let side = side * nalgebra::Vector3::new(-phi.sin(), phi.cos(), 0.0);
    let at = |s: f64| {
        Point3::new(
            wrist.x + s * side.x,
            wrist.y + s * side.y,
            wrist.z - POST_HEIGHT_M * 0.5,
        )
    };
    let (mut lo, mut hi) = (0.0, 0.6);
    assert!(post_distance(&plain, &at(hi)) > clearance_m);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if post_distance(&plain, &at(mid)) < clearance_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = at(hi);
    let mut doc: Value = serde_json::from_str(&text).unwrap();
    doc["objects"].as_array_mut().unwrap().push(json!({
        "name": "post",
        "class": "fixture",
        "fixed": true,
        "geometry": {"box": {"size_m": [2.0 * POST_HALF_M, 2.0 * POST_HALF_M, POST_HEIGHT_M]}},
        "placement": {"type": "world", "position_m": [p.x, p.y, p.z]}
    }));
    let world = World::from_str(&doc.to_string(), &path).unwrap();
    (Arc::new(world), p)
}

/// Runs `stow-all` with the post `clearance_m` from the arm at home: the home cell is forbidden
/// (else the test proves nothing), the plan completes, and its first gross motion begins with
/// an exactly free escape.
fn stow_all_leaves_home(name: &str, side: f64, clearance_m: f64) {
    let (world, post) = world_with_post(name, side, clearance_m);
    let d = post_distance(&world, &post);
    assert!(
        (d - clearance_m).abs() < 1e-6,
        "the post stands {d} m from the arm"
    );
    let (scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false).unwrap();
    let q = world.home_joints();
    let wrist = world.robot().wrist_centre(&q);
    let branch = kinematic_state(world.robot(), &q);
    let why = scene.why_forbidden_on(&wrist, branch);
    assert!(
        why.as_ref().is_some_and(|w| w.to_string().contains("post")),
        "{name}: home's cell is forbidden by the post: {why:?}"
    );
    let plan = world.plans().iter().find(|p| p.name == "stow-all").unwrap();
    let mut s = session(&world, plan.operations.clone());
    s.run();
    if *s.status() != Status::Completed {
        for e in s.events() {
            eprintln!("{e:?}");
        }
        panic!("{name}: stow-all not completed: {:?}", s.status());
    }
    let first = s
        .events()
        .iter()
        .find_map(|e| match e {
            Event::ActionExecuted { batch } if batch.action == "gross_motion" => Some(batch),
            _ => None,
        })
        .expect("a gross motion");
    assert_eq!(first.state, ActionState::Completed);
    let planned = first.planned.as_ref().expect("planned");
    let escape = planned
        .end_motions
        .iter()
        .find(|e| e.at_start)
        .expect("the first motion leaves home by an escape");
    assert!(
        escape.why_forbidden.contains("post"),
        "{}",
        escape.why_forbidden
    );
    assert!(
        escape.min_clearance_m > 0.0 && escape.min_clearance_m <= clearance_m + 1e-6,
        "{name}: escape clearance {} (home's own is {clearance_m})",
        escape.min_clearance_m
    );
    assert!(escape.length_m > 0.0 && escape.length_m < 0.25);
    let start = escape.exact_wrist_m;
    assert!(
        (Point3::new(start[0], start[1], start[2]) - wrist).norm() < 1e-6,
        "the escape starts at home"
    );
    assert!(planned.min_clearance_m > 0.0);
    eprintln!(
        "{name}: escape {:.3} m, clearance {:.3} m; planners {:?}",
        escape.length_m, escape.min_clearance_m, planned.planners
    );
}

/// With the post overlapping the arm at home, the cell refuses to start there and the planner
/// refuses every motion from there, each naming the link and the post and how deep they overlap.
fn home_in_collision_is_refused(name: &str, side: f64) {
    let (world, post) = world_with_post(name, side, -0.01);
    assert!(post_distance(&world, &post) < 0.0);
    let links: Vec<&str> = world
        .robot()
        .links()
        .iter()
        .map(|l| l.name.as_str())
        .collect();
    let names_the_pair = |reason: &str| {
        assert!(reason.contains("post"), "{name}: {reason}");
        assert!(
            links.iter().any(|l| reason.contains(l)),
            "{name}: the reason names the link: {reason}"
        );
        assert!(
            !reason.contains("CCell"),
            "{name}: no cell indices: {reason}"
        );
    };
    match SimulatedCell::new(&world, CellConfig::default()) {
        Ok(_) => panic!("{name}: the cell started with the arm inside the post"),
        Err(e) => names_the_pair(&e.to_string()),
    }
    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false).unwrap();
    let goal = world
        .objects()
        .iter()
        .find(|o| o.name == "probe_1")
        .map(|o| o.world_from_object * Iso3::translation(0.0, 0.0, 0.4))
        .unwrap();
    let goal = Iso3::from_parts(goal.translation, wismo_robot::math::hand_down(0.0));
    match scene.plan_gross(&world.home_joints(), &goal, PlannerKind::Minpot) {
        Err(e @ SceneError::InCollision { .. }) => {
            let SceneError::InCollision {
                end,
                ref link,
                ref with,
                distance_m,
                ..
            } = e
            else {
                unreachable!()
            };
            assert_eq!(end, End::Start);
            assert_eq!(with, "post");
            assert!(links.contains(&link.as_str()), "{link}");
            assert!(distance_m < 0.0, "a penetration depth: {distance_m}");
            names_the_pair(&e.to_string());
            assert!(e.to_string().contains("mm deep"), "{e}");
        }
        other => panic!("{name}: expected the start in collision, got {other:?}"),
    }
}

#[test]
fn the_r3_leaves_a_home_pose_next_to_a_post() {
    stow_all_leaves_home("space-lab", -1.0, 0.04);
}

#[test]
fn the_kr6_with_offsets_leaves_a_home_pose_next_to_a_post() {
    stow_all_leaves_home("space-lab-kr6", 1.0, 0.04);
}

#[test]
fn a_home_pose_in_collision_is_refused_naming_the_pair() {
    home_in_collision_is_refused("space-lab", -1.0);
    home_in_collision_is_refused("space-lab-kr6", 1.0);
}
