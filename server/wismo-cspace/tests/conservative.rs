//! The conservative claim, checked with exact geometry: every wrist position in a free cell puts
//! the real robot (URDF shapes, parry) at least the padding away from every obstacle and the floor,
//! within its joint limits and free of self-collision.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use parry3d_f64::query;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{CCell, Cyl, GridView};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, KinematicState, Point3};

/// Checks one wrist position with a random hand yaw; returns the clearance to the obstacles.
fn check_position(scene: &wismo_cspace::Scene, p: Cyl, yaw_offset: f64, width: f64) -> f64 {
    let robot = scene.robot();
    let xyz = p.to_xyz();
    let w = Point3::new(xyz[0], xyz[1], xyz[2]);
    let rot = hand_down(p.phi_rad + yaw_offset);
    let tool = Iso3::from_parts((w.coords - rot * robot.wrist_in_tool().coords).into(), rot);
    let q = robot
        .ik_tool(&tool, KinematicState::default())
        .unwrap_or_else(|e| panic!("free cell but IK fails at {p:?}: {e}"));
    robot.check_limits(&q).expect("within limits");
    assert_eq!(
        robot.self_collision(&q, width),
        None,
        "self-collision at {p:?}"
    );
    let mut clearance = f64::INFINITY;
    for s in robot.placed_shapes(&q, width) {
        let (shape_from_parry, shape) = s.shape.to_parry();
        let pose = s.world_from_shape * shape_from_parry;
        let aabb = shape.compute_aabb(&pose);
        if robot.links()[s.link].parent.is_none() {
            continue;
        }
        assert!(
            aabb.mins.z >= PAD_M - 1e-9 || robot.links()[s.link].name == "link1",
            "link {} near the floor at {p:?}",
            robot.links()[s.link].name
        );
        for o in scene.exact_obstacles() {
            let d = query::distance(&pose, shape.as_ref(), &o.world_from_shape, o.shape.as_ref())
                .expect("supported shapes");
            clearance = clearance.min(d);
        }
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
        let spec = *scene.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let mut found = 0;
        for _ in 0..4000 {
            if found == 12 {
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
            // Most samples go to the frontier next to an obstacle's forbidden cells, where a
            // non-conservative map would fail first.
            let frontier = spec.neighbours(c).any(|n| {
                matches!(
                    scene.map().explain(n),
                    Some(wismo_cspace::Forbidden::Obstacles(_))
                )
            });
            if !frontier && found < 9 {
                continue;
            }
            found += 1;
            let (r0, r1) = spec.r_bounds(c.r);
            let (p0, p1) = spec.phi_bounds(c.phi);
            let (z0, z1) = spec.z_bounds(c.z);
            // Corners and faces matter most: bias samples to the cell boundary.
            let pick = |rng: &mut ChaCha8Rng, a: f64, b: f64| match rng.random_range(0..4) {
                0 => a,
                1 => b,
                _ => rng.random_range(a..=b),
            };
            for _ in 0..4 {
                let p = Cyl {
                    r_m: pick(&mut rng, r0, r1),
                    phi_rad: pick(&mut rng, p0, p1),
                    z_m: pick(&mut rng, z0, z1),
                };
                let yaw = rng.random_range(-3.1..3.1);
                let width = rng.random_range(0.0..=scene.robot().gripper().max_width_m);
                let d = check_position(&scene, p, yaw, width);
                assert!(
                    d >= PAD_M - 1e-9,
                    "world {seed}: free cell {c:?} at {p:?} is only {d:.4} m from an obstacle"
                );
                tested += 1;
            }
        }
    }
    tested
}
