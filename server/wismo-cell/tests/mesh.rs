//! A CAD part in the simulated cell: the arm reaches into the hole of a ring read from an STL
//! file — inside the ring's bounding box, outside its mesh — without touching it, and a gross
//! motion across the cell passes it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use wismo_cell::{Action, ActionLevel, ActionState, CellConfig, ForceGuard, SimulatedCell, target};
use wismo_robot::{Vec3, World, binary_stl, torus_triangles};

fn ring_world(dir: &Path) -> World {
    // A flat ring on the floor: 0.30 m to the tube's centre, a 6 cm tube, so its hole is
    // 0.48 m wide and its top 0.12 m high.
    let (v, t) = torus_triangles(0.30, 0.06, 96, 24);
    std::fs::write(dir.join("ring.stl"), binary_stl(&v, &t)).unwrap();
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/robots/manutec_r3.urdf");
    let text = format!(
        r#"{{"name": "ring-cell",
  "robot": {{"urdf": "{}", "home_joints_rad": [0, 0.3, 1.2, 0, 1.6, 0]}},
  "classes": [{{"name": "object"}}],
  "objects": [
    {{"name": "ring", "class": "object", "fixed": true,
      "geometry": {{"mesh": {{"file": "ring.stl", "offset_m": [0, 0, 0.06]}}}},
      "placement": {{"type": "world", "position_m": [0.9, 0.0, 0.0]}},
      "positions": {{"pre": {{"type": "object", "offset_m": [0, 0, 0.35]}},
                     "inside": {{"type": "object", "offset_m": [0, 0, 0.04]}}}}}},
    {{"name": "mark", "class": "object", "fixed": true,
      "geometry": {{"box": {{"size_m": [0.05, 0.05, 0.05]}}}},
      "placement": {{"type": "world", "position_m": [0.2, -0.9, 0.0]}},
      "positions": {{"pre": {{"type": "object", "offset_m": [0, 0, 0.4]}}}}}}]}}"#,
        urdf.display()
    );
    let file = dir.join("world.json");
    std::fs::write(&file, text).unwrap();
    World::load(&file).unwrap()
}

#[test]
fn the_arm_reaches_into_a_rings_hole_without_touching_it_and_passes_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = ring_world(dir.path());
    w.set_tables_dir(Path::new(env!("CARGO_TARGET_TMPDIR")).join("ocmem"));
    let ring = w.object("ring").unwrap();
    let Some(wismo_robot::Geometry::Box { size_m }) = ring.geometry else {
        panic!("{:?}", ring.geometry)
    };
    // The tool point inside goes below the bounding box's top: only the mesh lets it in.
    assert!(size_m.z > 0.1, "{size_m:?}");
    let mut c = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let go = |object: &str, position: &str| Action::GrossMotion {
        target: target(&w, object, position, Vec3::zeros()).unwrap(),
    };
    let b = c.execute(&go("ring", "pre"));
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    let b = c.execute(&Action::FineMotion {
        target: target(&w, "ring", "inside", Vec3::zeros()).unwrap(),
        guard: Some(ForceGuard { max_force_n: 5.0 }),
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    assert!(b.force_n.norm() < 1e-9, "touched the ring: {:?}", b.force_n);
    let b = c.execute(&Action::FineMotion {
        target: target(&w, "ring", "pre", Vec3::zeros()).unwrap(),
        guard: None,
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    // Across the cell and back, past the ring.
    for (object, position) in [("mark", "pre"), ("ring", "pre")] {
        let b = c.execute(&go(object, position));
        assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
        assert!(b.force_n.norm() < 1e-9, "{:?}", b.force_n);
    }
}
