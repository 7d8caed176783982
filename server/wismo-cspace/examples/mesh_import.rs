//! Import time and collision-shape size of a 100 000-triangle CAD mesh (a finely tessellated
//! torus, generated here as binary STL, ASCII STL and OBJ), then mapping it into the paper's
//! c-space and the exact check of a gross motion past it.
//!
//! `cargo run --release -p wismo-cspace --example mesh_import [-- N_MAJOR N_MINOR]`
//! (default 500 × 100 = 100 000 triangles). Results go in BENCHMARKS.md.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use wismo_cspace::{ArmModel, Cyl, GridView, OcmemTable, PlannerKind, Scene};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, Mesh, MeshOptions, Point3, Robot, sphere_triangles, torus_triangles};

fn median(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut times = Vec::with_capacity(runs);
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        last = Some(f());
        times.push(t.elapsed());
    }
    (median(times), last.unwrap())
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let args: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (n_major, n_minor) = (
        args.first().copied().unwrap_or(500),
        args.get(1).copied().unwrap_or(100),
    );
    // 0.30 m major radius, 0.10 m tube, in millimetres as CAD exports it.
    let (v, t) = torus_triangles(300.0, 100.0, n_major, n_minor);
    let mut binary = vec![0u8; 80];
    binary.extend_from_slice(&(t.len() as u32).to_le_bytes());
    let mut ascii = String::from("solid torus\n");
    let mut obj = String::new();
    for p in &v {
        obj.push_str(&format!("v {} {} {}\n", p.x as f32, p.y as f32, p.z as f32));
    }
    for tri in &t {
        binary.extend_from_slice(&[0u8; 12]);
        ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
        for i in tri {
            let p = v[*i as usize];
            for x in [p.x, p.y, p.z] {
                binary.extend_from_slice(&(x as f32).to_le_bytes());
            }
            ascii.push_str(&format!(
                "   vertex {} {} {}\n",
                p.x as f32, p.y as f32, p.z as f32
            ));
        }
        binary.extend_from_slice(&[0u8; 2]);
        ascii.push_str("  endloop\n endfacet\n");
        obj.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
    }
    ascii.push_str("endsolid torus\n");
    let options = MeshOptions {
        offset_m: wismo_robot::Vec3::new(0.0, 0.0, 0.45),
        ..MeshOptions::scaled(0.001)
    };
    println!(
        "torus: {} triangles, {} vertices (binary STL {:.1} MB, ASCII STL {:.1} MB, OBJ {:.1} MB)",
        t.len(),
        v.len(),
        binary.len() as f64 / 1e6,
        ascii.len() as f64 / 1e6,
        obj.len() as f64 / 1e6
    );
    let runs = 5;
    let (t_bin, mesh) = time(runs, || {
        Mesh::import_bytes("torus.stl", &binary, &options).unwrap()
    });
    let (t_ascii, _) = time(runs, || {
        Mesh::import_bytes("torus.stl", ascii.as_bytes(), &options).unwrap()
    });
    let (t_obj, _) = time(runs, || {
        Mesh::import_bytes("torus.obj", obj.as_bytes(), &options).unwrap()
    });
    // The same triangles already welded: what the checks, the hull and the cover take.
    let (t_shapes, _) = time(runs, || {
        Mesh::from_triangles("torus", &v, &t, &options).unwrap()
    });
    // A convex part of as many triangles: its solid is its hull, which the import computes.
    let (sv, st) = sphere_triangles(150.0, 500, 101);
    let (t_sphere, sphere) = time(runs, || {
        Mesh::from_triangles("sphere", &sv, &st, &options).unwrap()
    });
    println!(
        "import (parse, weld, checks, hull, voxel cover; median of {runs}): binary STL {:.0} ms, \
         ASCII STL {:.0} ms, OBJ {:.0} ms; of which checks and cover {:.0} ms; a convex sphere of \
         {} triangles (checks, hull, cover): {:.0} ms, exact shape {:?} with {} hull vertices",
        ms(t_bin),
        ms(t_ascii),
        ms(t_obj),
        ms(t_shapes),
        st.len(),
        ms(t_sphere),
        sphere.exact_kind(),
        sphere
            .exact_shape()
            .as_convex_polyhedron()
            .map_or(0, |c| c.points().len())
    );
    let compound_parts = mesh
        .exact_shape()
        .as_compound()
        .map_or(1, |c| c.shapes().len());
    println!(
        "collision shapes: watertight {}, volume {:.4} m³, voxel {:.1} mm, cover {} boxes \
         ({} KiB as centre + half extents), exact shape {:?} with {} parts; the surface itself: \
         {} vertices + {} triangles = {} KiB",
        mesh.watertight(),
        mesh.volume_m3(),
        mesh.voxel_m() * 1e3,
        mesh.cover().len(),
        mesh.cover().len() * 48 / 1024,
        mesh.exact_kind(),
        compound_parts,
        mesh.vertices_m().len(),
        mesh.triangles().len(),
        (mesh.vertices_m().len() * 24 + mesh.triangles().len() * 12) / 1024
    );

    // Map it into the paper's c-space (5 cm × 5 cm × 2°) of the MANUTEC r3.
    let worlds = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let robot = Robot::from_urdf_file(&worlds.join("robots/manutec_r3.urdf")).unwrap();
    let arm = ArmModel::from_robot(&robot, None).unwrap();
    let spec = arm.default_grid(0.05, 0.05, 180);
    let cache = std::env::temp_dir().join("wismo-mesh-import-bench");
    let (table, _) = OcmemTable::load_or_build(&cache, &arm, spec, 0.02, false).unwrap();
    let mut scene = Scene::new(robot.clone(), arm, Arc::new(table));
    // The ring hangs at the tool's height across the way between the two poses below.
    let world_from_object = Iso3::translation(0.8, 0.0, 0.0);
    let (t_map, ()) = time(21, || scene.add_mesh("torus", &world_from_object, &mesh));
    let layer = scene.map().obstacle_layer("torus").unwrap().count();
    let cells = wismo_cspace::mesh_obstacle(&world_from_object, &mesh);
    println!(
        "map into the c-space (median of 21): {:.2} ms for {} cover boxes, {layer} c-space cells \
         forbidden",
        ms(t_map),
        cells.1.len()
    );

    // A gross motion past it, and its exact check against the exact shape.
    let tool = |x: f64, y: f64, z: f64| {
        let rot = hand_down(Cyl::from_xyz([x, y, z]).phi_rad);
        Iso3::from_parts(Point3::new(x, y, z).coords.into(), rot)
    };
    let (from, to) = (tool(0.8, -0.65, 0.45), tool(0.8, 0.65, 0.45));
    let plan_past = |scene: &mut Scene| scene.plan_tool(&from, &to, PlannerKind::Minpot).unwrap();
    let plan = plan_past(&mut scene);
    assert!(plan.exact.is_free(), "{:?}", plan.exact.hits);
    let (t_exact, report) = time(21, || scene.exact_check(&plan.trajectory));
    // The same trajectory against the bounding box of the mesh instead (it collides with the
    // box, so this is only the cost of a check with one cuboid there).
    let mut boxed = scene.clone();
    boxed.remove_obstacle("torus");
    boxed.add_box(
        "torus",
        wismo_cspace::mesh_obstacle(&world_from_object, &mesh).0,
    );
    let (t_exact_box, _) = time(21, || boxed.exact_check(&plan.trajectory));
    let (t_plan, p2) = time(21, || plan_past(&mut scene));
    println!(
        "the next plan alone (median of 21): {:.2} ms ({}; ends {:.2} ms, search {:.3} ms, \
         exact check {:.2} ms)",
        ms(t_plan),
        p2.answered_by(),
        p2.timings.ends_s * 1e3,
        p2.timings.search_s * 1e3,
        p2.timings.exact_s * 1e3
    );
    // An edit: the mesh put in again (removed, added), then the next plan, which avoids it.
    let (t_edit, replanned) = time(21, || {
        scene.remove_obstacle("torus");
        scene.add_mesh("torus", &world_from_object, &mesh);
        plan_past(&mut scene)
    });
    assert!(replanned.exact.is_free());
    println!(
        "gross motion past it: {} cells, {:.2} s trajectory; exact check (median of 21) \
         {:.3} ms, {} configurations, least clearance {:.3} m, free {}",
        plan.path.cells.len(),
        plan.trajectory.duration_s(),
        ms(t_exact),
        report.configurations,
        report.min_clearance_m,
        report.is_free()
    );
    println!(
        "the same trajectory's exact check with the bounding box as the obstacle (median of 21): \
         {:.3} ms",
        ms(t_exact_box)
    );
    // End motions near the mesh: start and goal at the edge of the reach, in forbidden cells,
    // so both ends escape on the exact lattice (one exact clearance per node), the ring on the
    // floor between them; and the same with its bounding box instead.
    let mut near = scene.clone();
    near.remove_obstacle("torus");
    let low = Iso3::translation(1.0, 0.0, -0.35);
    near.add_mesh("torus", &low, &mesh);
    let (edge_from, edge_to) = (tool(1.0, -0.7, 0.5), tool(1.0, 0.7, 0.5));
    let (t_near, p_near) = time(5, || {
        near.plan_tool(&edge_from, &edge_to, PlannerKind::Minpot)
            .unwrap()
    });
    let (bound, _) = wismo_cspace::mesh_obstacle(&low, &mesh);
    near.remove_obstacle("torus");
    near.add_box("torus", bound);
    let (t_box, p_box) = time(5, || {
        near.plan_tool(&edge_from, &edge_to, PlannerKind::Minpot)
            .unwrap()
    });
    println!(
        "a motion whose ends escape, past the mesh (median of 5): {:.1} ms (ends {:.1} ms); past \
         its bounding box instead: {:.1} ms (ends {:.1} ms)",
        ms(t_near),
        p_near.timings.ends_s * 1e3,
        ms(t_box),
        p_box.timings.ends_s * 1e3
    );
    println!(
        "edit → scene updated → next plan avoids it (remove + add_mesh + plan_tool with its exact \
         check, median of 21): {:.2} ms",
        ms(t_edit)
    );
    assert!(plan.path.cells.iter().all(|c| scene.map().is_free(*c)) || plan.escape.is_some());
}
