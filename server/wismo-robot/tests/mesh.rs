//! CAD meshes: STL (binary, ASCII) and OBJ read into the same checked mesh, bad files refused
//! with the file and the reason, the cover containing the solid, meshes in world files and as
//! URDF link geometry. Fixtures are generated here (a cube, a torus).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_robot::{
    ExactKind, Geometry, MAX_MESH_BYTES, MAX_MESH_TRIANGLES, Mesh, MeshError, MeshOptions,
    OpenMesh, Point3, Vec3, World, torus_triangles,
};

/// A unit cube's 12 outward triangles, corner at the origin.
fn cube() -> (Vec<Point3>, Vec<[u32; 3]>) {
    let v: Vec<Point3> = (0..8)
        .map(|i| {
            Point3::new(
                f64::from(i & 1),
                f64::from((i >> 1) & 1),
                f64::from((i >> 2) & 1),
            )
        })
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, t)
}

/// A binary STL whose header starts with `solid`, as some exporters write it.
fn binary_stl(v: &[Point3], t: &[[u32; 3]]) -> Vec<u8> {
    let mut out = wismo_robot::binary_stl(v, t);
    let header = b"solid but binary: some exporters start the header like this";
    out[..header.len()].copy_from_slice(header);
    out
}

fn ascii_stl(v: &[Point3], t: &[[u32; 3]]) -> Vec<u8> {
    let mut s = String::from("solid fixture\n");
    for tri in t {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for i in tri {
            let p = v[*i as usize];
            s.push_str(&format!(
                "      vertex {} {} {}\n",
                p.x as f32, p.y as f32, p.z as f32
            ));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid fixture\n");
    s.into_bytes()
}

fn obj(v: &[Point3], t: &[[u32; 3]]) -> Vec<u8> {
    let mut s = String::from("# fixture\no part\n");
    for p in v {
        s.push_str(&format!("v {} {} {}\n", p.x as f32, p.y as f32, p.z as f32));
    }
    for tri in t {
        s.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
    }
    s.into_bytes()
}

fn torus() -> (Vec<Point3>, Vec<[u32; 3]>) {
    torus_triangles(0.2, 0.06, 48, 24)
}

fn import(name: &str, bytes: &[u8]) -> Result<Mesh, MeshError> {
    Mesh::import_bytes(name, bytes, &MeshOptions::default())
}

#[test]
fn binary_and_ascii_stl_and_obj_give_the_same_mesh() {
    let (v, t) = cube();
    let a = import("cube.stl", &binary_stl(&v, &t)).unwrap();
    let b = import("cube.stl", &ascii_stl(&v, &t)).unwrap();
    let c = import("cube.OBJ", &obj(&v, &t)).unwrap();
    for m in [&a, &b, &c] {
        assert_eq!(m.vertices_m().len(), 8);
        assert_eq!(m.triangles().len(), 12);
        assert!(m.watertight(), "{m:?}");
        assert!(m.warnings().is_empty(), "{:?}", m.warnings());
        assert!((m.volume_m3() - 1.0).abs() < 1e-9);
        assert_eq!(m.exact_kind(), ExactKind::ConvexHull);
    }
    assert_eq!(a.vertices_m(), b.vertices_m());
    assert_eq!(a.triangles(), b.triangles());
    assert_eq!(a.vertices_m(), c.vertices_m());
    assert_eq!(a.triangles(), c.triangles());
}

#[test]
fn scale_and_offset_place_the_mesh_and_an_inside_out_mesh_is_turned_round() {
    let (v, t) = cube();
    let flipped: Vec<[u32; 3]> = t.iter().map(|x| [x[0], x[2], x[1]]).collect();
    let options = MeshOptions {
        offset_m: Vec3::new(-0.05, -0.05, 0.0),
        ..MeshOptions::scaled(0.1)
    };
    let m = Mesh::import_bytes("mm.stl", &binary_stl(&v, &flipped), &options).unwrap();
    let (lo, hi) = m.aabb_m();
    assert!((lo - Point3::new(-0.05, -0.05, 0.0)).norm() < 1e-6);
    assert!((hi - Point3::new(0.05, 0.05, 0.1)).norm() < 1e-6);
    assert!((m.volume_m3() - 1e-3).abs() < 1e-8, "{}", m.volume_m3());
    assert!(m.contains_point(&Point3::new(0.0, 0.0, 0.05)));
    assert!(!m.contains_point(&Point3::new(0.0, 0.0, 0.15)));
}

#[test]
fn the_cover_contains_the_solid_of_a_concave_mesh() {
    let (v, t) = torus();
    let m = import("torus.obj", &obj(&v, &t)).unwrap();
    assert!(m.watertight());
    assert_eq!(m.exact_kind(), ExactKind::CoverBoxes);
    let exact = m.exact_shape();
    let (lo, hi) = m.aabb_m();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut inside, mut outside_in_cover) = (0, 0);
    for _ in 0..20_000 {
        let p = Point3::new(
            rng.random_range(lo.x..hi.x),
            rng.random_range(lo.y..hi.y),
            rng.random_range(lo.z..hi.z),
        );
        let in_cover = m.cover().iter().any(|b| {
            (p - b.centre_m)
                .iter()
                .zip(b.half_extents_m.iter())
                .all(|(d, h)| d.abs() <= *h)
        });
        let in_exact = exact.contains_point(&wismo_robot::Iso3::identity(), &p);
        assert_eq!(in_cover, in_exact, "cover and exact shape differ at {p:?}");
        if m.contains_point(&p) {
            inside += 1;
            assert!(in_cover, "{p:?} is inside the torus but not in its cover");
        } else if in_cover {
            outside_in_cover += 1;
            // The cover exceeds the solid by less than a voxel's diagonal.
            let surface = m.surface_shape().unwrap();
            let d = surface
                .distance_to_point(&wismo_robot::Iso3::identity(), &p, true)
                .abs();
            assert!(d <= m.voxel_m() * 3f64.sqrt() + 1e-9, "{p:?} is {d} m out");
        }
    }
    assert!(inside > 1000, "{inside}");
    // The hole stays free: the centre of the torus is not covered.
    assert!(!exact.contains_point(&wismo_robot::Iso3::identity(), &Point3::origin()));
    let solid = std::f64::consts::PI * 0.06f64.powi(2) * std::f64::consts::TAU * 0.2;
    assert!(
        (m.volume_m3() - solid).abs() < 0.02 * solid,
        "{}",
        m.volume_m3()
    );
    assert!(outside_in_cover < inside, "{outside_in_cover} vs {inside}");
    assert!(m.cover().len() < 3000, "{} boxes", m.cover().len());
}

#[test]
fn the_same_mesh_gives_the_same_shapes() {
    let (v, t) = torus();
    let a = Mesh::from_triangles("a", &v, &t, &MeshOptions::default()).unwrap();
    let b = Mesh::from_triangles("a", &v, &t, &MeshOptions::default()).unwrap();
    assert_eq!(a.cover(), b.cover());
}

#[test]
fn a_truncated_binary_stl_is_refused_naming_the_file_and_the_reason() {
    let (v, t) = cube();
    let mut bytes = binary_stl(&v, &t);
    bytes.truncate(bytes.len() - 20);
    let e = import("parts/bracket.stl", &bytes).unwrap_err();
    assert!(matches!(e, MeshError::Malformed { .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.starts_with("parts/bracket.stl: "), "{text}");
    assert!(text.contains("announces 12 triangles"), "{text}");
    for short in [
        &b""[..],
        b"\x00\x01",
        b"solid x\n  facet normal 0 0 0\n    outer loop\n",
    ] {
        let e = import("short.stl", short).unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::Malformed { .. } | MeshError::Degenerate { .. }
            ),
            "{e:?}"
        );
    }
    let e = import("junk.obj", b"f 1 2 3\nv 0 0 0\n").unwrap_err();
    assert!(e.to_string().starts_with("junk.obj: "), "{e}");
    let e = import("part.step", b"ISO-10303-21;").unwrap_err();
    assert!(matches!(e, MeshError::UnknownFormat { .. }), "{e:?}");
}

#[test]
fn zero_area_triangles_are_dropped_and_a_mesh_of_only_those_refused() {
    let v = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(2.0, 0.0, 0.0),
    ];
    let t = vec![[0, 1, 2], [0, 0, 1], [2, 2, 2]];
    let e = import("flat.stl", &binary_stl(&v, &t)).unwrap_err();
    assert!(
        matches!(e, MeshError::Degenerate { .. }) && e.to_string().contains("zero area"),
        "{e}"
    );
    // A flat sheet has area but no volume.
    let v = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let e = import("sheet.stl", &binary_stl(&v, &[[0, 1, 2], [0, 2, 1]])).unwrap_err();
    assert!(e.to_string().contains("encloses no volume"), "{e}");
    // A cube with a sliver: the sliver is dropped with a warning, the cube stays closed.
    let (mut v, mut t) = cube();
    v.push(Point3::new(0.5, 0.0, 0.0));
    t.push([0, 1, 8]);
    let m = import("sliver.stl", &binary_stl(&v, &t)).unwrap();
    assert_eq!(m.triangles().len(), 12);
    assert!(m.watertight());
    assert!(
        m.warnings()[0].contains("1 of 13 triangles have zero area"),
        "{:?}",
        m.warnings()
    );
}

#[test]
fn too_many_triangles_or_bytes_are_refused() {
    let n = MAX_MESH_TRIANGLES + 1;
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&(n as u32).to_le_bytes());
    bytes.resize(84 + 50 * n, 0);
    let e = import("big.stl", &bytes).unwrap_err();
    assert_eq!(
        e,
        MeshError::TooManyTriangles {
            file: "big.stl".into(),
            triangles: n as u64,
            limit: MAX_MESH_TRIANGLES,
        }
    );
    // A header that claims more than the file holds is refused before anything is read.
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&u32::MAX.to_le_bytes());
    let e = import("claims.stl", &bytes).unwrap_err();
    assert!(matches!(e, MeshError::TooManyTriangles { .. }), "{e:?}");
    let e = import("huge.obj", &vec![b' '; MAX_MESH_BYTES + 1]).unwrap_err();
    assert!(matches!(e, MeshError::TooLarge { .. }), "{e:?}");
}

#[test]
fn an_open_mesh_is_hulled_with_a_warning_or_refused() {
    let (v, mut t) = cube();
    t.pop();
    let bytes = binary_stl(&v, &t);
    let m = import("open.stl", &bytes).unwrap();
    assert!(!m.watertight());
    assert_eq!(m.exact_kind(), ExactKind::ConvexHull);
    assert!(
        m.warnings()[0].contains("not watertight"),
        "{:?}",
        m.warnings()
    );
    assert!(
        m.warnings()[0].contains("convex hull"),
        "{:?}",
        m.warnings()
    );
    let refuse = MeshOptions {
        open: OpenMesh::Refuse,
        ..MeshOptions::default()
    };
    let e = Mesh::import_bytes("open.stl", &bytes, &refuse).unwrap_err();
    assert!(matches!(e, MeshError::NotWatertight { .. }), "{e:?}");
    assert!(e.to_string().contains("3 edges"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// World files and URDFs.

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn world_with(dir: &Path, geometry: &str) -> String {
    let urdf = repo().join("worlds/robots/manutec_r3.urdf");
    format!(
        r#"{{"name": "mesh-cell",
  "robot": {{"urdf": "{}", "home_joints_rad": [0, 0, 0, 0, 0, 0]}},
  "classes": [{{"name": "object"}}],
  "objects": [{{"name": "bracket", "class": "object", "fixed": true, "geometry": {geometry},
               "placement": {{"type": "world", "position_m": [0.8, 0.2, 0.0]}}}}]}}"#,
        urdf.display()
    )
    .replace("DIR", &dir.display().to_string())
}

#[test]
fn a_world_object_may_be_a_mesh_and_its_geometry_bounds_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    let (v, t) = torus();
    std::fs::write(dir.path().join("parts/ring.stl"), binary_stl(&v, &t)).unwrap();
    let file = dir.path().join("world.json");
    let text = world_with(
        dir.path(),
        r#"{"mesh": {"file": "parts/ring.stl", "scale": 10000, "offset_m": [0, 0, 600]}}"#,
    );
    // Kilometres across: refused by size.
    let e = World::from_str(&text, &file).unwrap_err();
    assert_eq!(
        e.problems[0].json_path, "objects[0].geometry.mesh.scale",
        "{e}"
    );
    assert!(e.problems[0].reason.contains("beyond"), "{e}");
    let text = world_with(
        dir.path(),
        r#"{"mesh": {"file": "parts/ring.stl", "scale": 1.0, "offset_m": [0, 0, 0.06]}}"#,
    );
    let w = World::from_str(&text, &file).unwrap();
    let o = w.object("bracket").unwrap();
    let mesh = o.mesh.as_ref().unwrap();
    assert!(mesh.watertight());
    let Some(Geometry::Box { size_m }) = o.geometry else {
        panic!("{:?}", o.geometry)
    };
    assert!(
        (size_m - Vec3::new(0.52, 0.52, 0.12)).norm() < 1e-6,
        "{size_m:?}"
    );
    assert!(w.warnings().is_empty());
    let (pose, shape) = o.collision_shape().unwrap();
    assert!(shape.as_compound().is_some());
    assert_eq!(pose, wismo_robot::Iso3::identity());
}

#[test]
fn bad_mesh_geometry_names_the_field_file_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let (v, t) = cube();
    let mut truncated = binary_stl(&v, &t);
    truncated.truncate(100);
    std::fs::write(dir.path().join("cut.stl"), truncated).unwrap();
    std::fs::write(dir.path().join("cube.stl"), binary_stl(&v, &t)).unwrap();
    let file = dir.path().join("world.json");
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    let cases = [
        (
            r#"{"mesh": {"file": "missing.stl"}}"#,
            "objects[0].geometry.mesh.file",
            "missing.stl: cannot read",
        ),
        (
            r#"{"mesh": {"file": "cut.stl"}}"#,
            "objects[0].geometry.mesh.file",
            "cut.stl: not a valid STL file",
        ),
        (
            r#"{"mesh": {"file": "/etc/hostname"}}"#,
            "objects[0].geometry.mesh.file",
            "relative to the world file",
        ),
        (
            r#"{"mesh": {"file": "../outside.stl"}}"#,
            "objects[0].geometry.mesh.file",
            "no `..`",
        ),
        (
            r#"{"mesh": {"file": "parts"}}"#,
            "objects[0].geometry.mesh.file",
            "parts: cannot read: not a regular file",
        ),
        (
            r#"{"mesh": {"file": "cube.stl", "scale": -1}}"#,
            "objects[0].geometry.mesh.scale",
            "positive",
        ),
        (
            r#"{"mesh": {"file": "cube.stl", "offset_m": [0, 0, -0.5]}}"#,
            "objects[0].geometry.mesh",
            "below its object's frame",
        ),
        (
            r#"{"mesh": {"file": "cube.stl", "colour": "red"}}"#,
            "objects[0].geometry.mesh",
            "unknown field `colour`",
        ),
    ];
    for (geometry, path, reason) in cases {
        let e = World::from_str(&world_with(dir.path(), geometry), &file).unwrap_err();
        let p = &e.problems[0];
        assert!(
            p.json_path.starts_with(path)
                && p.reason.contains(reason)
                // The reason names the file as the document does, never a server path.
                && !p.reason.contains(&dir.path().display().to_string()),
            "{geometry}: {e}"
        );
    }
    // An open mesh loads with a warning at its object.
    let (v, mut t) = cube();
    t.pop();
    std::fs::write(dir.path().join("open.stl"), binary_stl(&v, &t)).unwrap();
    let w = World::from_str(
        &world_with(
            dir.path(),
            r#"{"mesh": {"file": "open.stl", "scale": 0.1}}"#,
        ),
        &file,
    )
    .unwrap();
    assert_eq!(w.warnings()[0].json_path, "objects[0].geometry.mesh");
    assert!(w.warnings()[0].reason.contains("not watertight"));
}

#[test]
fn a_urdf_link_may_use_a_mesh_and_is_covered_by_its_bounding_box() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::fs::read_to_string(repo().join("worlds/robots/manutec_r3.urdf")).unwrap();
    // Replace the first box of the file by a mesh of the same cube in millimetres.
    let start = urdf.find("<box size=").expect("a box in the URDF");
    let end = start + urdf[start..].find("/>").unwrap() + 2;
    let (v, t) = cube();
    let shifted: Vec<Point3> = v.iter().map(|p| p - Vec3::repeat(0.5)).collect();
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/link.stl"), binary_stl(&shifted, &t)).unwrap();
    let mut text = urdf.clone();
    text.replace_range(
        start..end,
        r#"<mesh filename="meshes/link.stl" scale="0.1 0.1 0.1"/>"#,
    );
    let path = dir.path().join("arm.urdf");
    std::fs::write(&path, &text).unwrap();
    let robot = wismo_robot::Robot::from_urdf_file(&path).unwrap();
    let boxes = robot
        .links()
        .iter()
        .flat_map(|l| &l.colliders)
        .filter(|c| {
            matches!(c.shape, wismo_robot::Shape::Box { half_extents_m }
                if (half_extents_m - Vec3::repeat(0.05)).norm() < 1e-6)
        })
        .count();
    assert!(boxes >= 1, "the mesh's box is among the colliders");

    let mut missing = urdf.clone();
    missing.replace_range(start..end, r#"<mesh filename="meshes/none.stl"/>"#);
    std::fs::write(&path, &missing).unwrap();
    let e = wismo_robot::Robot::from_urdf_file(&path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.stl: cannot read"), "{e}");
    let mut package = urdf;
    package.replace_range(
        start..end,
        r#"<mesh filename="package://r3/meshes/a.stl"/>"#,
    );
    std::fs::write(&path, &package).unwrap();
    let e = wismo_robot::Robot::from_urdf_file(&path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("package://"), "{e}");
}

#[test]
fn mutated_mesh_files_are_errors_or_meshes_never_panics() {
    let (v, t) = torus_triangles(0.2, 0.06, 12, 8);
    let files = [
        ("m.stl", binary_stl(&v, &t)),
        ("m.stl", ascii_stl(&v, &t)),
        ("m.obj", obj(&v, &t)),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..wismo_robot_cases(600) {
        for (name, bytes) in &files {
            let mut b = bytes.clone();
            match rng.random_range(0..4) {
                // Byte flips.
                0 => {
                    for _ in 0..rng.random_range(1..8) {
                        let i = rng.random_range(0..b.len());
                        b[i] = rng.random();
                    }
                }
                // A cut.
                1 => b.truncate(rng.random_range(0..b.len())),
                // A slice copied elsewhere.
                2 => {
                    let i = rng.random_range(0..b.len());
                    let j = rng.random_range(i..b.len().min(i + 200));
                    let piece = b[i..j].to_vec();
                    let at = rng.random_range(0..b.len());
                    b.splice(at..at, piece);
                }
                // Digits replaced by huge or odd numbers (text formats).
                _ => {
                    let text = String::from_utf8_lossy(&b).replacen(
                        "0.",
                        ["1e308 ", "nan ", "-inf ", "1e-320 ", "9999999999."]
                            [rng.random_range(0..5)],
                        rng.random_range(1..4),
                    );
                    b = text.into_bytes();
                }
            }
            match import(name, &b) {
                Ok(m) => {
                    ok += 1;
                    assert!(
                        m.vertices_m()
                            .iter()
                            .all(|p| p.iter().all(|x| x.is_finite()))
                    );
                    assert!(!m.cover().is_empty());
                }
                Err(e) => {
                    refused += 1;
                    assert!(e.to_string().starts_with("m."), "{e}");
                }
            }
        }
    }
    eprintln!("{ok} mutants loaded, {refused} refused");
}

fn wismo_robot_cases(default: usize) -> usize {
    std::env::var("WISMO_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn a_mesh_of_long_slanted_triangles_is_covered_in_bounded_time() {
    // A thin slanted slab of 2 m, in two long triangles per face: every triangle's bounding
    // box holds most of the voxel grid.
    let mut v = Vec::new();
    for (x, y, z) in [(0.0, 0.0, 0.0), (2.0, 2.0, 2.0)] {
        v.push(Point3::new(x, y, z));
        v.push(Point3::new(x + 0.01, y, z));
        v.push(Point3::new(x, y + 0.01, z));
        v.push(Point3::new(x, y, z + 0.01));
    }
    // The hull of the two tetrahedra-ish ends, as triangles.
    let (hv, ht) = parry3d_f64::transformation::convex_hull(&v);
    let t0 = std::time::Instant::now();
    let m = Mesh::from_triangles("slab", &hv, &ht, &MeshOptions::default()).unwrap();
    assert!(t0.elapsed().as_secs_f64() < 20.0, "{:?}", t0.elapsed());
    assert!(m.watertight());
}

#[test]
fn two_separate_convex_parts_are_not_taken_for_their_hull() {
    let (v, t) = cube();
    let mut v2 = v.clone();
    v2.extend(v.iter().map(|p| p + Vec3::new(3.0, 0.0, 0.0)));
    let mut t2 = t.clone();
    t2.extend(t.iter().map(|x| x.map(|i| i + 8)));
    let m = Mesh::from_triangles("pair", &v2, &t2, &MeshOptions::scaled(0.1)).unwrap();
    assert!(m.watertight());
    assert_eq!(m.exact_kind(), ExactKind::CoverBoxes);
    let gap = Point3::new(0.2, 0.05, 0.05);
    assert!(
        !m.exact_shape()
            .contains_point(&wismo_robot::Iso3::identity(), &gap)
    );
    assert!((m.volume_m3() - 2e-3).abs() < 1e-9);
}

fn in_cover(m: &Mesh, p: &Point3) -> bool {
    m.cover().iter().any(|b| {
        (p - b.centre_m)
            .iter()
            .zip(b.half_extents_m.iter())
            .all(|(d, h)| d.abs() <= *h)
    })
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: wismo_robot_cases(24) as u32,
        ..proptest::prelude::ProptestConfig::default()
    })]

    /// Any torus, turned any way and scaled: every point inside the solid is in the cover and
    /// in the exact shape; the cover exceeds the solid by less than a voxel's diagonal.
    #[test]
    fn the_cover_and_the_exact_shape_contain_the_solid(
        major in 0.05f64..0.6,
        ratio in 0.1f64..0.8,
        n in 8u32..40,
        roll in -3.1f64..3.1,
        pitch in -1.5f64..1.5,
        yaw in -3.1f64..3.1,
        seed in 0u64..1000,
    ) {
        let (v, t) = torus_triangles(major, major * ratio, 2 * n, n);
        let rot = wismo_robot::Rot3::from_euler_angles(roll, pitch, yaw);
        let v: Vec<Point3> = v.iter().map(|p| rot * p).collect();
        let m = Mesh::from_triangles("t", &v, &t, &MeshOptions::default()).unwrap();
        proptest::prop_assert!(m.watertight());
        let (lo, hi) = m.aabb_m();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let surface = m.surface_shape().unwrap();
        let id = wismo_robot::Iso3::identity();
        for _ in 0..500 {
            let p = Point3::new(
                rng.random_range(lo.x..hi.x),
                rng.random_range(lo.y..hi.y),
                rng.random_range(lo.z..hi.z),
            );
            let covered = in_cover(&m, &p);
            if m.contains_point(&p) {
                proptest::prop_assert!(covered, "{p:?} inside but not covered");
                proptest::prop_assert!(m.exact_shape().contains_point(&id, &p));
            } else if covered {
                let d = surface.distance_to_point(&id, &p, true).abs();
                proptest::prop_assert!(d <= m.voxel_m() * 3f64.sqrt() + 1e-9, "{d}");
            }
        }
    }

    /// A random convex solid is recognised as one: its exact shape is its hull, the same solid.
    #[test]
    fn a_convex_solid_is_its_own_exact_shape(seed in 0u64..10_000, n in 5usize..60) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cloud: Vec<Point3> = (0..n)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(0.0..0.4),
                )
            })
            .collect();
        let Ok((hv, ht)) = parry3d_f64::transformation::try_convex_hull(&cloud) else {
            return Ok(());
        };
        let Ok(m) = Mesh::from_triangles("hull", &hv, &ht, &MeshOptions::default()) else {
            return Ok(());
        };
        proptest::prop_assert_eq!(m.exact_kind(), ExactKind::ConvexHull);
        let id = wismo_robot::Iso3::identity();
        for k in 0..50 {
            // A convex combination of three vertices lies in the solid.
            let h = hv.len();
            let (a, b, c) = (hv[k % h], hv[(3 * k + 1) % h], hv[(7 * k + 2) % h]);
            let p = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            proptest::prop_assert!(in_cover(&m, &p), "{p:?} in the solid but not covered");
            proptest::prop_assert!(m.exact_shape().distance_to_point(&id, &p, true) <= 1e-9);
        }
    }
}
