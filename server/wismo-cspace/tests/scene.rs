//! A scene held and updated incrementally (what a server keeps per world) answers exactly like
//! one built afresh from the final obstacles, and concurrent planners reading one scene get the
//! plans the scene's own planner gets.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{BoxObstacle, GridView, Planner, PlannerKind, Scene};
use wismo_robot::{Geometry, Iso3, Point3};

fn assert_same_scene(a: &Scene, b: &Scene) {
    let spec = *a.spec();
    for i in 0..spec.n_cells() {
        let c = spec.cell(i);
        assert_eq!(a.map().is_free(c), b.map().is_free(c), "cell {c:?}");
    }
    assert_eq!(a.obstacle_names(), b.obstacle_names());
    for (x, y) in a.exact_obstacles().iter().zip(b.exact_obstacles()) {
        let (xn, yn) = (x.name.clone(), y.name.clone());
        let y = b
            .exact_obstacles()
            .iter()
            .find(|o| o.name == xn)
            .unwrap_or_else(|| panic!("{xn} missing (next is {yn})"));
        assert!(
            (x.world_from_shape.translation.vector - y.world_from_shape.translation.vector).norm()
                < 1e-12
                && x.world_from_shape
                    .rotation
                    .angle_to(&y.world_from_shape.rotation)
                    < 1e-12,
            "{xn}: pose"
        );
        assert_eq!(
            x.shape.compute_local_aabb(),
            y.shape.compute_local_aabb(),
            "{xn}: shape"
        );
    }
}

#[test]
fn incremental_updates_equal_a_fresh_build() {
    for seed in 0..cases(4) as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let boxes: Vec<BoxObstacle> = (0..5).map(|_| random_box(&mut rng, false)).collect();
        let moved = random_box(&mut rng, false);
        let object_pose = Iso3::translation(0.8, -0.3, 0.6);
        let object = Geometry::Cylinder {
            radius_m: 0.05,
            height_m: 0.2,
        };
        // Held: built once, then a radar box appears, one box moves, one is picked up (removed),
        // and an object is put down.
        let mut held = empty_scene();
        for (i, b) in boxes.iter().enumerate() {
            held.add_box(&format!("box_{i}"), *b);
        }
        held.add_box("radar:1", moved);
        assert!(held.move_obstacle("box_0", moved.world_from_box));
        assert!(held.remove_obstacle("box_1"));
        assert!(!held.remove_obstacle("box_1"), "already gone");
        held.add_object("probe", &object_pose, &object);
        assert!(held.contains_obstacle("probe") && !held.contains_obstacle("box_1"));

        let mut fresh = empty_scene();
        let mut moved_0 = boxes[0];
        moved_0.world_from_box = moved.world_from_box;
        fresh.add_box("box_0", moved_0);
        for (i, b) in boxes.iter().enumerate().skip(2) {
            fresh.add_box(&format!("box_{i}"), *b);
        }
        fresh.add_box("radar:1", moved);
        fresh.add_object("probe", &object_pose, &object);
        assert_same_scene(&held, &fresh);

        // Putting the object down again somewhere else replaces it.
        let elsewhere = Iso3::translation(-0.7, 0.4, 0.6);
        held.add_object("probe", &elsewhere, &object);
        fresh.remove_obstacle("probe");
        fresh.add_object("probe", &elsewhere, &object);
        assert_same_scene(&held, &fresh);
    }
}

#[test]
fn planners_sharing_one_scene_get_the_scenes_own_plans() {
    let mut scene = empty_scene();
    scene.add_box(
        "block",
        BoxObstacle {
            world_from_box: Iso3::translation(0.6, 0.6, 0.9),
            half_extents_m: Vector3::new(0.1, 0.1, 0.1),
        },
    );
    let ends = [
        (Point3::new(0.9, 0.0, 0.9), Point3::new(-0.2, 0.9, 1.0)),
        (Point3::new(0.6, -0.6, 0.7), Point3::new(0.0, 1.0, 0.8)),
    ];
    let opts = wismo_cspace::MotionOptions::default();
    let own: Vec<_> = ends
        .iter()
        .map(|(a, b)| {
            scene
                .plan_wrist(a, b, PlannerKind::Minpot, &opts)
                .map(|p| (p.path.cells, p.trajectory, p.exact))
                .map_err(|e| e.to_string())
        })
        .collect();
    let shared = &scene;
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let mut planner = Planner::new();
                    ends.iter()
                        .map(|(a, b)| {
                            shared
                                .plan_wrist_with(&mut planner, a, b, PlannerKind::Minpot, &opts)
                                .map(|p| (p.path.cells, p.trajectory, p.exact))
                                .map_err(|e| e.to_string())
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), own);
        }
    });
    assert!(own.iter().all(Result::is_ok), "every query plans: {own:?}");
}
