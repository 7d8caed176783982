//! The conservative claim, checked with exact geometry: every wrist position in a free cell puts
//! the real robot (URDF shapes, parry) at least the padding away from every obstacle and the floor,
//! within its joint limits and free of self-collision.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wismo_cspace::Cyl;

/// Checks one wrist position with a random hand yaw; returns the clearance to the obstacles.
fn check_position(scene: &wismo_cspace::Scene, p: Cyl, yaw_offset: f64, width: f64) -> f64 {
    let robot = scene.robot();
    let q = free_cell_configuration(robot, p, yaw_offset);
    robot.check_limits(&q).expect("within limits");
    assert_eq!(
        robot.self_collision(&q, width),
        None,
        "self-collision at {p:?}"
    );
    let mut clearance = f64::INFINITY;
    for (link, pose, shape) in moving_parry_shapes(robot, &q, width) {
        let aabb = shape.compute_aabb(&pose);
        assert!(
            aabb.mins.z >= PAD_M - 1e-9 || robot.links()[link].name == "link1",
            "link {} near the floor at {p:?}",
            robot.links()[link].name
        );
        clearance = clearance.min(obstacle_distance_m(scene, &pose, &shape));
    }
    clearance
}

#[test]
fn every_position_in_a_free_cell_is_padding_clear() {
    let tested = check_worlds(coarse_table(), 0, cases(400));
    assert!(tested > 4000, "too few positions tested: {tested}");
}

#[test]
fn every_position_in_a_free_cell_is_padding_clear_at_the_paper_cell_size() {
    let tested = check_worlds(paper_table(), 10_000, cases(400) / 4);
    assert!(tested > 1000, "too few positions tested: {tested}");
}

fn check_worlds(
    table: std::sync::Arc<wismo_cspace::OcmemTable>,
    seed0: u64,
    n_worlds: usize,
) -> usize {
    let mut tested = 0;
    for seed in seed0..seed0 + n_worlds as u64 {
        let scene = random_scene_on(
            table.clone(),
            seed,
            1 + (seed % 6) as usize,
            (seed % 3) as usize,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        visit_free_cell_samples(&scene, &mut rng, 12, 9, |c, p, yaw, width| {
            let d = check_position(&scene, p, yaw, width);
            assert!(
                d >= PAD_M - 1e-9,
                "world {seed}: free cell {c:?} at {p:?} is only {d:.4} m from an obstacle"
            );
            tested += 1;
        });
    }
    tested
}
