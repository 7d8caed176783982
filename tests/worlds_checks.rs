//! The world loader's checks of a cell's geometry through the worlds routes, against the real
//! `wismo` binary: an object placed inside another or in the robot's base, a container whose
//! slots do not fit it, a mesh that is too large, malformed or degenerate — each a 400 naming
//! its field, the stored world byte-identical afterwards; a position out of the arm's reach
//! and an open mesh accepted, stored, with a warning that names them and why.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_robot::Point3;
use wismo_tests::{Server, auth_line, http, http_raw};

/// `PUT` of raw bytes with the token.
async fn put_bytes(url: &str, bytes: &[u8]) -> (u16, Value) {
    http_raw("PUT", url, &auth_line(), "application/octet-stream", bytes).await
}

/// A closed tetrahedron without its last face: an open surface.
fn open_tetrahedron() -> Vec<u8> {
    let v = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(0.06, 0.0, 0.0),
        Point3::new(0.0, 0.06, 0.0),
        Point3::new(0.0, 0.0, 0.06),
    ];
    wismo_robot::binary_stl(&v, &[[0, 2, 1], [0, 1, 3], [1, 2, 3]])
}

#[test]
fn bad_cells_are_refused_with_their_field_and_out_of_reach_positions_warned() {
    let _machine = wismo_tests::shared();
    let (_server, worlds_dir, base) = Server::with_worlds();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let url = |p: &str| format!("{base}/api/worlds{p}");
        let (status, lab) = http("POST", &url(""), &json!({"name": "my-lab", "from": "space-lab"}).to_string()).await;
        assert_eq!(status, 201, "{lab}");
        assert_eq!(lab["warnings"], json!([]), "a shipped world has no warning: {lab}");
        let doc = lab["document"].clone();
        let objects = doc["objects"].as_array().unwrap().clone();
        let next = objects.len();
        let index_of = |list: &str, name: &str| {
            doc[list].as_array().unwrap().iter().position(|c| c["name"] == name).unwrap()
        };
        let freezer_unit = index_of("classes", "freezer_unit");
        let freezer = index_of("objects", "freezer");

        // Parts the loader refuses, written beside the world as a copy of one would bring
        // them (the upload route refuses them itself: see below).
        let parts = worlds_dir.path().join("my-lab/parts");
        std::fs::create_dir_all(&parts).unwrap();
        // 2 × 320 × 313 = 200 320 triangles: over the limit of 200 000.
        let (v, t) = wismo_robot::torus_triangles(0.06, 0.015, 320, 313);
        let huge = wismo_robot::binary_stl(&v, &t);
        std::fs::write(parts.join("huge.stl"), &huge).unwrap();
        std::fs::write(parts.join("junk.stl"), b"solid junk\n facet normal 0 0 0\n outer loop\n vertex 1 2\n").unwrap();
        let flat = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.0, 0.0), Point3::new(0.1, 0.1, 0.0), Point3::new(0.0, 0.1, 0.0)];
        std::fs::write(parts.join("flat.stl"), wismo_robot::binary_stl(&flat, &[[0, 1, 2], [0, 2, 3]])).unwrap();
        let file = worlds_dir.path().join("my-lab/world.json");
        let stored = std::fs::read(&file).unwrap();

        let object = |geometry: Value, position_m: [f64; 3]| {
            json!({"class": "object", "fixed": true, "geometry": geometry,
                   "placement": {"type": "world", "position_m": position_m}})
        };
        let crate_box = json!({"box": {"size_m": [0.2, 0.2, 0.2]}});
        let mesh = |file: &str| json!({"mesh": {"file": file}});
        let mut wide_slot = doc["classes"][freezer_unit].clone();
        wide_slot["slots"][2]["offset_m"] = json!([0.35, 0.0, 0.635]);
        let mut same_slot = doc["classes"][freezer_unit].clone();
        same_slot["slots"][1] = same_slot["slots"][0].clone();
        let mut own_slots = objects[freezer].clone();
        own_slots["slots"] = json!([
            {"type": "object", "offset_m": [-0.1, 0.0, 0.635]},
            {"type": "object", "offset_m": [0.1, 0.0, 0.635]},
            {"type": "world", "position_m": [0.3, 0.0, 0.635]}
        ]);
        let cases: Vec<(String, Value, String, &str)> = vec![
            // Sunk 10 cm into the table (top at 0.72 m), not a part of it.
            (url("/my-lab/objects/crate_1"), object(crate_box.clone(), [1.0, 0.0, 0.62]), format!("objects[{next}].placement"), "`crate_1` and `table` interpenetrate"),
            // Beside the freezer, reaching 5 cm into it.
            (url("/my-lab/objects/crate_1"), object(crate_box.clone(), [0.3, -0.6, 0.0]), format!("objects[{next}].placement"), "`crate_1` and `freezer` interpenetrate"),
            // At the robot's feet, in its pedestal (a cylinder of radius 0.20 m).
            (url("/my-lab/objects/crate_1"), object(crate_box.clone(), [0.25, 0.0, 0.0]), format!("objects[{next}].placement"), "intersects the robot's base (link `base_link`"),
            (url("/my-lab/classes/freezer_unit"), wide_slot, format!("classes[{freezer_unit}].slots[2]"), "beyond its box of 0.400 × 0.400 m"),
            (url("/my-lab/classes/freezer_unit"), same_slot, format!("classes[{freezer_unit}].slots[1]"), "is the place of slot 1"),
            (url("/my-lab/objects/freezer"), own_slots, format!("objects[{freezer}].slots[2]"), "slot 3 of `freezer`"),
            (url("/my-lab/objects/huge_1"), object(mesh("parts/huge.stl"), [0.9, 0.3, 0.72]), format!("objects[{next}].geometry.mesh.file"), "200320 triangles; a mesh may have at most 200000"),
            (url("/my-lab/objects/junk_1"), object(mesh("parts/junk.stl"), [0.9, 0.3, 0.72]), format!("objects[{next}].geometry.mesh.file"), "not a valid STL file"),
            (url("/my-lab/objects/flat_1"), object(mesh("parts/flat.stl"), [0.9, 0.3, 0.72]), format!("objects[{next}].geometry.mesh.file"), "degenerate mesh"),
        ];
        for (u, body, field, says) in &cases {
            let (status, v) = http("PUT", u, &body.to_string()).await;
            assert_eq!(status, 400, "PUT {u} {body}: {v}");
            assert_eq!(v["field"].as_str(), Some(field.as_str()), "PUT {u}: {v}");
            let error = v["error"].as_str().unwrap();
            assert!(error.contains(says), "PUT {u}: wanted `{says}` in: {error}");
            assert_eq!(std::fs::read(&file).unwrap(), stored, "PUT {u}: the stored world changed");
        }
        // The same refusals for a whole document (POST /api/worlds), with its prefix, and
        // nothing created.
        let mut inside = doc.clone();
        inside["objects"].as_array_mut().unwrap().push(json!({"name": "crate_1", "class": "object", "geometry": crate_box, "placement": {"type": "world", "position_m": [1.0, 0.0, 0.62]}}));
        let (status, v) = http("POST", &url(""), &json!({"name": "inside", "document": inside}).to_string()).await;
        assert_eq!(status, 400, "{v}");
        assert_eq!(v["field"].as_str(), Some(format!("document.objects[{next}].placement").as_str()), "{v}");
        assert!(!worlds_dir.path().join("inside").exists());

        // The upload route refuses the parts the loader would.
        for (name, bytes, says) in [
            ("huge.stl", huge.clone(), "a mesh may have at most 200000"),
            ("junk.stl", b"solid junk\n facet normal 0 0 0\n".to_vec(), "not a valid STL file"),
        ] {
            let (status, v) = put_bytes(&url(&format!("/my-lab/parts/{name}")), &bytes).await;
            assert_eq!(status, 400, "{name}: {v}");
            assert_eq!(v["field"], "body", "{name}: {v}");
            assert!(v["error"].as_str().unwrap().contains(says), "{name}: {v}");
        }
        assert_eq!(std::fs::read(&file).unwrap(), stored);

        // A position out of reach: stored, with a warning naming the object, the position and why.
        let high = json!({"type": "object", "offset_m": [0.0, 0.0, 2.5]});
        let (status, v) = http("PUT", &url("/my-lab/objects/probe_4/positions/pre"), &high.to_string()).await;
        assert_eq!(status, 200, "{v}");
        let probe_4 = index_of("objects", "probe_4");
        let warnings = v["warnings"].as_array().unwrap();
        assert_eq!(warnings.len(), 1, "{v}");
        assert_eq!(warnings[0]["field"].as_str(), Some(format!("objects[{probe_4}].positions.pre").as_str()), "{v}");
        let message = warnings[0]["message"].as_str().unwrap();
        assert!(message.contains("`probe_4.pre` at (0.700, -0.350, 3.220) m is out of the arm's reach"), "{message}");
        assert!(message.contains("out of reach: wrist centre"), "{message}");
        assert_eq!(v["document"]["objects"][probe_4]["positions"]["pre"], high, "{v}");
        let (_, now) = http("GET", &url("/my-lab"), "").await;
        assert_eq!(now["document"]["objects"][probe_4]["positions"]["pre"], high, "stored: {now}");
        assert_ne!(std::fs::read(&file).unwrap(), stored);
        // Undone, the warning is gone with the position.
        let (status, v) = http("POST", &url("/my-lab/undo"), "").await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["warnings"], json!([]), "{v}");
        assert_eq!(std::fs::read(&file).unwrap(), stored);

        // An open mesh: uploaded and used, hulled, with a warning that says so.
        let (status, v) = put_bytes(&url("/my-lab/parts/open.stl"), &open_tetrahedron()).await;
        assert_eq!(status, 201, "{v}");
        assert!(v["warnings"][0].as_str().unwrap().contains("not watertight"), "{v}");
        let (status, v) = http("PUT", &url("/my-lab/objects/open_1"), &object(mesh("parts/open.stl"), [0.9, 0.3, 0.72]).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let warnings = v["warnings"].as_array().unwrap();
        assert!(
            warnings.iter().any(|w| w["field"] == format!("objects[{next}].geometry.mesh")
                && w["message"].as_str().unwrap().contains("not watertight")
                && w["message"].as_str().unwrap().contains("convex hull")),
            "{v}"
        );

        // The warnings are part of the documented answer.
        let (status, api) = http("GET", &format!("{base}/api/openapi.json"), "").await;
        assert_eq!(status, 200);
        let dto = &api["components"]["schemas"]["WorldDocumentDto"];
        assert!(dto["required"].as_array().unwrap().contains(&json!("warnings")), "{dto}");
        let warning = &api["components"]["schemas"]["WorldWarningDto"]["properties"];
        assert!(warning["field"].is_object() && warning["message"].is_object(), "{warning}");
    });
}
