//! Mesh obstacles: the conservative claim against the exact mesh (its surface and the solid it
//! bounds), and a world with a mesh obstacle whose gross motions avoid it and pass the exact
//! check.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use std::sync::{Arc, OnceLock};

use common::*;
use nalgebra::{Translation3, UnitQuaternion};
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{CSpaceConfig, Cyl, Forbidden, GridView, PlannerKind, Scene};
use wismo_robot::{Iso3, Mesh, MeshOptions, Point3, World, sphere_triangles, torus_triangles};

/// A concave mesh (a torus, 4 608 triangles) and a convex one (a tessellated ball).
fn meshes() -> &'static [Arc<Mesh>; 2] {
    static M: OnceLock<[Arc<Mesh>; 2]> = OnceLock::new();
    M.get_or_init(|| {
        let (v, t) = torus_triangles(0.22, 0.08, 96, 24);
        let torus = Mesh::from_triangles("torus", &v, &t, &MeshOptions::default()).unwrap();
        let ball = sphere_triangles(0.15, 24, 16);
        let ball = Mesh::from_triangles("ball", &ball.0, &ball.1, &MeshOptions::default()).unwrap();
        assert_eq!(ball.exact_kind(), wismo_robot::ExactKind::ConvexHull);
        assert_eq!(torus.exact_kind(), wismo_robot::ExactKind::CoverBoxes);
        [Arc::new(torus), Arc::new(ball)]
    })
}

/// The exact distance from a convex robot primitive to a mesh's solid: 0 when it meets the
/// surface, or lies inside the solid, or holds the solid; else its distance to the surface.
fn solid_distance_m(
    mesh: &Mesh,
    surface: &SharedShape,
    world_from_mesh: &Iso3,
    pose: &Iso3,
    shape: &SharedShape,
) -> f64 {
    let d = query::distance(pose, shape.as_ref(), world_from_mesh, surface.as_ref()).unwrap();
    let centre_in_mesh = world_from_mesh.inverse() * (pose * Point3::origin());
    let vertex = world_from_mesh * mesh.vertices_m()[0];
    if mesh.contains_point(&centre_in_mesh) || shape.contains_point(pose, &vertex) {
        0.0
    } else {
        d
    }
}

#[test]
fn every_position_in_a_free_cell_is_padding_clear_of_the_exact_mesh() {
    let tested = check_mesh_worlds(coarse_table(), 0, cases(40));
    assert!(tested > 400, "too few positions tested: {tested}");
}

#[test]
fn every_position_in_a_free_cell_is_padding_clear_of_the_exact_mesh_at_the_paper_cell_size() {
    let tested = check_mesh_worlds(paper_table(), 1000, cases(40) / 4);
    assert!(tested > 100, "too few positions tested: {tested}");
}

fn check_mesh_worlds(table: Arc<wismo_cspace::OcmemTable>, seed0: u64, n_worlds: usize) -> usize {
    let surfaces: Vec<SharedShape> = meshes()
        .iter()
        .map(|m| m.surface_shape().unwrap())
        .collect();
    let mut tested = 0;
    let mut nearest = f64::INFINITY;
    for seed in seed0..seed0 + n_worlds as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(500 + seed);
        let mut scene = Scene::new(robot().clone(), arm().clone(), table.clone());
        let mut placed = Vec::new();
        for k in 0..1 + (seed % 2) as usize {
            let which = rng.random_range(0..2);
            let r = rng.random_range(0.55..1.3);
            let phi = rng.random_range(-3.1..3.1);
            let z = rng.random_range(0.0..1.2);
            // Any orientation: the map must not rely on meshes standing upright.
            let rot = UnitQuaternion::from_euler_angles(
                rng.random_range(-3.1..3.1),
                rng.random_range(-1.5..1.5),
                rng.random_range(-3.1..3.1),
            );
            let pose = Iso3::from_parts(
                Translation3::new(r * f64::cos(phi), r * f64::sin(phi), z),
                rot,
            );
            let name = format!("mesh_{k}");
            scene.add_mesh(&name, &pose, &meshes()[which]);
            placed.push((which, pose));
        }
        let robot = scene.robot().clone();
        visit_free_cell_samples(&scene, &mut rng, 12, 9, |c, p: Cyl, yaw, width| {
            let q = free_cell_configuration(&robot, p, yaw);
            for (link, pose, shape) in moving_parry_shapes(&robot, &q, width) {
                for (which, world_from_mesh) in &placed {
                    let d = solid_distance_m(
                        &meshes()[*which],
                        &surfaces[*which],
                        world_from_mesh,
                        &pose,
                        &shape,
                    );
                    nearest = nearest.min(d);
                    assert!(
                        d >= PAD_M - 1e-9,
                        "world {seed}: free cell {c:?} at {p:?}: link {} is {d:.4} m from {}",
                        robot.links()[link].name,
                        meshes()[*which].source()
                    );
                    // The exact check's shape contains the solid: never farther than it (to
                    // GJK's tolerance, for a hull equal to the mesh).
                    let exact = scene
                        .exact_obstacles()
                        .iter()
                        .map(|o| {
                            query::distance(
                                &pose,
                                shape.as_ref(),
                                &o.world_from_shape,
                                o.shape.as_ref(),
                            )
                            .unwrap()
                        })
                        .fold(f64::INFINITY, f64::min);
                    assert!(exact <= d + 1e-5, "exact shape {exact} vs mesh {d}");
                }
            }
            tested += 1;
        });
    }
    eprintln!("{tested} positions, nearest {nearest:.3} m");
    tested
}

#[test]
fn a_mesh_obstacle_moves_and_goes_with_its_layer() {
    let mut scene = empty_scene();
    let pose = Iso3::translation(0.9, 0.0, 0.3);
    scene.add_mesh("ring", &pose, &meshes()[0]);
    let before = scene.map().obstacle_layer("ring").unwrap().clone();
    assert!(before.count() > 0);
    // Moving the bounding box moves the mesh: the same cells as adding it at the new pose.
    let bound = *scene.map().obstacle("ring").unwrap();
    let turn = Iso3::rotation(nalgebra::Vector3::z() * 1.0);
    assert!(scene.move_obstacle("ring", turn * bound.world_from_box));
    let mut fresh = empty_scene();
    fresh.add_mesh("ring", &(turn * pose), &meshes()[0]);
    assert_eq!(
        scene.map().obstacle_layer("ring"),
        fresh.map().obstacle_layer("ring")
    );
    let (a, b) = (
        &scene.exact_obstacles()[0].world_from_shape,
        &fresh.exact_obstacles()[0].world_from_shape,
    );
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
    assert!(scene.remove_obstacle("ring"));
    assert_eq!(scene.map().forbidden(), empty_scene().map().forbidden());
}

/// A world whose only obstacle is a torus (from an STL file) between two tool poses.
fn ring_world(dir: &std::path::Path) -> World {
    let (v, t) = torus_triangles(0.25, 0.12, 128, 48);
    let mm: Vec<Point3> = v.iter().map(|p| Point3::from(p.coords * 1000.0)).collect();
    let stl = wismo_robot::binary_stl(&mm, &t);
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    std::fs::write(dir.join("parts/ring.stl"), stl).unwrap();
    let urdf = worlds_dir().join("robots/manutec_r3.urdf");
    let text = format!(
        r#"{{"name": "ring-cell",
  "robot": {{"urdf": "{}", "home_joints_rad": [0, 0, 0, 0, 0, 0]}},
  "classes": [{{"name": "object"}}],
  "objects": [
    {{"name": "ring", "class": "object", "fixed": true,
      "geometry": {{"mesh": {{"file": "parts/ring.stl", "scale": 0.001, "offset_m": [0, 0, 0.52]}}}},
      "placement": {{"type": "world", "position_m": [1.0, 0.0, 0.0]}}}}]}}"#,
        urdf.display()
    );
    let file = dir.join("world.json");
    std::fs::write(&file, text).unwrap();
    World::load(&file).unwrap()
}

#[test]
fn a_gross_motion_past_a_mesh_obstacle_avoids_it_and_is_exactly_free() {
    let dir = tempfile::tempdir().unwrap();
    let mut world = ring_world(dir.path());
    world.set_tables_dir(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ocmem"));
    let ring = world.object("ring").unwrap();
    assert_eq!(ring.mesh.as_ref().unwrap().triangles().len(), 12_288);
    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false).unwrap();
    assert!(scene.map().obstacle_layer("ring").unwrap().count() > 0);
    // The ring (a torus of 0.37 m outer radius, 0.52 m up to 0.64 m) stands across the line
    // between the two tool poses.
    let from = hand_down_tool(scene.robot(), Cyl::from_xyz([1.0, -0.6, 0.75]), 0.0);
    let to = hand_down_tool(scene.robot(), Cyl::from_xyz([1.0, 0.6, 0.75]), 0.0);
    let spec = *scene.spec();
    let blocked = (0..=20).any(|k| {
        let s = f64::from(k) / 20.0;
        let p = from.translation.vector * (1.0 - s) + to.translation.vector * s;
        let w = p + nalgebra::Vector3::new(0.0, 0.0, 0.25);
        spec.ccell_at(Cyl::from_xyz([w.x, w.y, w.z])).is_some_and(
            |c| matches!(scene.map().explain(c), Some(Forbidden::Obstacles(n)) if n == ["ring"]),
        )
    });
    assert!(blocked, "the straight way crosses the ring's cells");
    let plan = scene.plan_tool(&from, &to, PlannerKind::Minpot).unwrap();
    assert!(plan.exact.is_free(), "{:?}", plan.exact.hits);
    for c in &plan.path.cells {
        assert!(scene.map().is_free(*c) || plan.escape.is_some() || plan.approach.is_some());
    }
    // Against the exact mesh too, at every sample of the trajectory.
    let mesh = ring.mesh.as_ref().unwrap();
    let surface = mesh.surface_shape().unwrap();
    let robot = scene.robot().clone();
    let mut least = f64::INFINITY;
    for q in &plan.trajectory.q_rad {
        for (_, pose, shape) in moving_parry_shapes(&robot, q, 0.0) {
            least = least.min(solid_distance_m(
                mesh,
                &surface,
                &ring.world_from_object,
                &pose,
                &shape,
            ));
        }
    }
    assert!(
        least >= plan.exact.min_clearance_m - 1e-9,
        "{least} vs {}",
        plan.exact.min_clearance_m
    );
    assert!(least > 0.0);
    eprintln!(
        "planned {} cells, {:.3} m of waypoints, least clearance to the mesh {least:.3} m",
        plan.path.cells.len(),
        plan.waypoint_length_m
    );
}

#[test]
fn an_arm_whose_forearm_is_a_mesh_maps_and_plans() {
    let dir = tempfile::tempdir().unwrap();
    // The forearm as an ellipsoid mesh (a unit sphere scaled by the URDF), in OBJ.
    let (v, t) = sphere_triangles(1.0, 32, 16);
    let mut obj = String::new();
    for p in &v {
        obj.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
    }
    for f in &t {
        obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/forearm.obj"), obj).unwrap();
    let urdf = std::fs::read_to_string(worlds_dir().join("robots/manutec_r3.urdf")).unwrap();
    let capsule = r#"<geometry><capsule radius="0.07" length="0.36"/></geometry>"#;
    assert_eq!(urdf.matches(capsule).count(), 1);
    let text = urdf.replace(
        capsule,
        r#"<geometry><mesh filename="meshes/forearm.obj" scale="0.07 0.07 0.25"/></geometry>"#,
    );
    let path = dir.path().join("arm.urdf");
    std::fs::write(&path, text).unwrap();
    let robot = wismo_robot::Robot::from_urdf_file(&path).unwrap();
    let link3 = robot.links().iter().find(|l| l.name == "link3").unwrap();
    let wismo_robot::Shape::Box { half_extents_m } = link3.colliders[0].shape else {
        panic!("{:?}", link3.colliders)
    };
    assert!((half_extents_m - nalgebra::Vector3::new(0.07, 0.07, 0.25)).norm() < 1e-6);
    let arm = wismo_cspace::ArmModel::from_robot(&robot, None).unwrap();
    let table = wismo_cspace::OcmemTable::build(&arm, arm.default_grid(0.1, 0.1, 90), PAD_M, false);
    let mut scene = Scene::new(robot.clone(), arm, Arc::new(table));
    scene.add_mesh("ring", &Iso3::translation(0.9, 0.0, 0.3), &meshes()[0]);
    let from = hand_down_tool(&robot, Cyl::from_xyz([0.9, -0.6, 0.9]), 0.0);
    let to = hand_down_tool(&robot, Cyl::from_xyz([0.9, 0.6, 0.9]), 0.0);
    let plan = scene.plan_tool(&from, &to, PlannerKind::Optimal).unwrap();
    assert!(plan.exact.is_free(), "{:?}", plan.exact.hits);
}
