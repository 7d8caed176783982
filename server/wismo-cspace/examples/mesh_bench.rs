//! A 100 000-triangle CAD part as a user brings it into a world: import time (parse and
//! collision shapes), collision-shape size, and **edit → scene updated → next plan avoids the
//! change**: the world document edited as the worlds store edits it (the object added, the
//! document checked by the world loader, the old file kept for undo, the new one written
//! atomically and synced, the change logged), the scene updated incrementally
//! (`Scene::add_world_object`, the path boxes take), and the next gross motion planned
//! (`Scene::plan_tool`) — whose exact clearance to the new object is asserted positive.
//!
//! `cargo run --release -p wismo-cspace --example mesh_bench [-- RUNS]` (default 9 runs of
//! each measurement; medians). Results go in BENCHMARKS.md.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use wismo_cspace::{ArmModel, Cyl, OcmemTable, PlannerKind, Scene, exact_check};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, Mesh, MeshOptions, Point3, Robot, World, binary_stl, torus_triangles};

fn median(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Writes `bytes` to `file` as the worlds store does: a temporary file beside it, synced,
/// renamed over it, the folder synced.
fn write_atomic(file: &Path, bytes: &[u8]) {
    let dir = file.parent().unwrap();
    let tmp = dir.join(".bench.tmp");
    let mut f = std::fs::File::create(&tmp).unwrap();
    f.write_all(bytes).unwrap();
    f.sync_all().unwrap();
    std::fs::rename(&tmp, file).unwrap();
    std::fs::File::open(dir).unwrap().sync_all().unwrap();
}

/// One change of a world document as the worlds store makes it: `f` on the stored document,
/// the result checked by the world loader, the old file kept in `history/`, the new one
/// written atomically, the change appended to the log. Returns the loaded world and the time
/// the loader took.
fn edit(file: &Path, seq: u64, f: impl FnOnce(&mut Value)) -> (World, Duration) {
    let dir = file.parent().unwrap();
    let old = std::fs::read(file).unwrap();
    let mut document: Value = serde_json::from_slice(&old).unwrap();
    f(&mut document);
    let text = serde_json::to_string_pretty(&document).unwrap() + "\n";
    let t0 = Instant::now();
    let world = World::from_str(&text, file).unwrap_or_else(|e| panic!("{e}"));
    let loader = t0.elapsed();
    write_atomic(&dir.join("history").join(format!("{seq:06}.json")), &old);
    write_atomic(file, text.as_bytes());
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("history/log.jsonl"))
        .unwrap();
    log.write_all(format!("{{\"seq\":{seq},\"change\":\"PUT objects/ring_1\"}}\n").as_bytes())
        .unwrap();
    log.sync_all().unwrap();
    (world, loader)
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(9);
    // 2 × 500 × 100 = 100 000 triangles: a ring of 0.30 m major radius and a 0.10 m tube,
    // in millimetres as CAD exports it.
    let (v, t) = torus_triangles(300.0, 100.0, 500, 100);
    let stl = binary_stl(&v, &t);
    let options = MeshOptions::scaled(0.001);
    let mut times = Vec::new();
    let mut mesh = None;
    for _ in 0..runs {
        let t0 = Instant::now();
        mesh = Some(Mesh::import_bytes("ring.stl", &stl, &options).unwrap());
        times.push(t0.elapsed());
    }
    let mesh = mesh.unwrap();
    let parts = mesh
        .exact_shape()
        .as_compound()
        .map_or(1, |c| c.shapes().len());
    println!(
        "mesh: {} triangles, {} welded vertices, binary STL {:.1} MB",
        mesh.triangles().len(),
        mesh.vertices_m().len(),
        stl.len() as f64 / 1e6
    );
    println!(
        "import (parse, weld, checks, voxel cover, exact shape; median of {runs}): {:.0} ms",
        ms(median(times))
    );
    println!(
        "collision shapes: exact shape {:?} of {parts} parts ({} vertices as boxes), cover of {} \
         boxes (voxel {:.1} mm), watertight {}",
        mesh.exact_kind(),
        parts * 8,
        mesh.cover().len(),
        mesh.voxel_m() * 1e3,
        mesh.watertight()
    );

    // A user's world: an empty cell for the MANUTEC r3 with the part uploaded beside it.
    let worlds = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let folder = tempfile::tempdir().unwrap();
    let dir = folder.path().join("bench-cell");
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    std::fs::create_dir_all(dir.join("history")).unwrap();
    std::fs::write(dir.join("parts/ring.stl"), &stl).unwrap();
    let file = dir.join("world.json");
    let urdf = worlds.join("robots/manutec_r3.urdf");
    let empty = json!({
        "name": "bench-cell",
        "robot": {"urdf": urdf.display().to_string(),
                  "home_joints_rad": [0.0, -0.3437, 1.7365, 0.0, 1.7488, 0.0]},
        "classes": [{"name": "object"}],
        "objects": [],
        "initial_state": {},
        "plans": []
    });
    std::fs::write(&file, serde_json::to_string_pretty(&empty).unwrap()).unwrap();
    let world = World::load(&file).unwrap();

    // The world's scene on the paper's c-space (5 cm × 5 cm × 2°; the table cached).
    let robot: Robot = world.robot().clone();
    let arm = ArmModel::from_robot(&robot, None).unwrap();
    let spec = arm.default_grid(0.05, 0.05, 180);
    let cache = std::env::temp_dir().join("wismo-mesh-import-bench");
    let (table, _) = OcmemTable::load_or_build(&cache, &arm, spec, 0.02, false).unwrap();
    let empty_scene = Scene::new(robot.clone(), arm, Arc::new(table));

    // The gross motion: across the front of the cell at the tool's height, where the ring
    // will lie (flat, 0.45 m up, its centre 0.8 m in front of the robot).
    let tool = |x: f64, y: f64, z: f64| {
        let rot = hand_down(Cyl::from_xyz([x, y, z]).phi_rad);
        Iso3::from_parts(Point3::new(x, y, z).coords.into(), rot)
    };
    let (from, to) = (tool(0.8, -0.65, 0.45), tool(0.8, 0.65, 0.45));
    let mut before = empty_scene.clone();
    let straight = before.plan_tool(&from, &to, PlannerKind::Minpot).unwrap();
    let ring = json!({"name": "ring_1", "class": "object", "fixed": true,
        "geometry": {"mesh": {"file": "parts/ring.stl", "scale": 0.001, "offset_m": [0.0, 0.0, 0.1]}},
        "placement": {"type": "world", "position_m": [0.8, 0.0, 0.35]}});

    let mut t_edit = Vec::new();
    let mut t_loader = Vec::new();
    let mut t_scene = Vec::new();
    let mut t_plan = Vec::new();
    let mut t_total = Vec::new();
    let mut last = None;
    for run in 0..runs {
        // Each run from the empty cell: the stored file and the scene as before the edit.
        std::fs::write(&file, serde_json::to_string_pretty(&empty).unwrap()).unwrap();
        let mut scene = empty_scene.clone();
        let t0 = Instant::now();
        let (edited, loader) = edit(&file, run as u64 + 2, |d| {
            d["objects"].as_array_mut().unwrap().push(ring.clone());
        });
        let t1 = Instant::now();
        let object = edited.object("ring_1").unwrap();
        assert!(scene.add_world_object(object));
        let t2 = Instant::now();
        let plan = scene.plan_tool(&from, &to, PlannerKind::Minpot).unwrap();
        let t3 = Instant::now();
        t_edit.push(t1 - t0);
        t_loader.push(loader);
        t_scene.push(t2 - t1);
        t_plan.push(t3 - t2);
        t_total.push(t3 - t0);
        // The next plan avoids the change: its exact clearance to the new object alone.
        let ring_only: Vec<_> = scene
            .exact_obstacles()
            .iter()
            .filter(|o| o.name == "ring_1")
            .cloned()
            .collect();
        assert_eq!(ring_only.len(), 1);
        let to_ring = exact_check(
            &robot,
            scene.gripper_width_m,
            &ring_only,
            &plan.trajectory,
            0.02,
        );
        assert!(
            to_ring.is_free() && to_ring.min_clearance_m > 0.0,
            "the plan after the edit touches the ring: {to_ring:?}"
        );
        assert!(plan.exact.is_free(), "{:?}", plan.exact.hits);
        last = Some((plan, to_ring, object.mesh.is_some()));
    }
    let (plan, to_ring, is_mesh) = last.unwrap();
    assert!(is_mesh);
    // The motion planned before the edit goes through where the ring now is.
    let ring_obstacle: Vec<_> = {
        let mut s = empty_scene.clone();
        let w = World::load(&file).unwrap();
        s.add_world_object(w.object("ring_1").unwrap());
        s.exact_obstacles().to_vec()
    };
    let old_path = exact_check(
        &robot,
        empty_scene.gripper_width_m,
        &ring_obstacle,
        &straight.trajectory,
        0.02,
    );
    println!(
        "before the edit the motion is {} cells, {:.2} s, and would hit the ring: {} contacts \
         (least clearance {:.3} m)",
        straight.path.cells.len(),
        straight.trajectory.duration_s(),
        old_path.hits.len(),
        old_path.min_clearance_m
    );
    println!(
        "after it: {} cells, {:.2} s ({}); exact clearance to the ring {:.3} m over {} \
         configurations, continuous {}",
        plan.path.cells.len(),
        plan.trajectory.duration_s(),
        plan.answered_by(),
        to_ring.min_clearance_m,
        to_ring.configurations,
        to_ring.continuous
    );
    println!(
        "edit → scene updated → next plan avoids it (median of {runs}): {:.1} ms = edit through \
         the loader and the atomic, synced save {:.1} ms (the loader, which reads the part and \
         checks the cell: {:.1} ms) + scene update (add_world_object) {:.2} \
         ms + plan with its exact check {:.2} ms",
        ms(median(t_total)),
        ms(median(t_edit)),
        ms(median(t_loader)),
        ms(median(t_scene)),
        ms(median(t_plan))
    );
}
