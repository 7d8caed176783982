//! The worlds routes against the real `wismo` binary: the shipped worlds are listed read-only,
//! the user's are created (from a copy, a document, an empty cell for a shipped arm), read,
//! edited by part and replaced; every bad input is a 400 naming its field with the stored file
//! byte-identical afterwards; the last 20 changes can be undone; worlds that differ from every
//! shipped one — one edited by part, one posted whole as a document with slots and a stack —
//! run their own plans to completion while sessions on the default world run beside them; a
//! saved world loads from the command line.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, auth_line, http, http_raw, repo_root, wait_final, wismo_bin};

/// `PUT` of raw bytes with the token.
async fn put_bytes(url: &str, bytes: &[u8]) -> (u16, Value) {
    http_raw("PUT", url, &auth_line(), "application/octet-stream", bytes).await
}

#[test]
fn worlds_are_listed_created_edited_refused_undone_and_run_side_by_side() {
    let _machine = wismo_tests::shared();
    let (server, worlds_dir, base) = Server::with_worlds();
    let dir = worlds_dir.path().display().to_string();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let url = |p: &str| format!("{base}/api/worlds{p}");
        // The shipped worlds, read-only; the robots an empty cell can use.
        let (status, list) = http("GET", &url(""), "").await;
        assert_eq!(status, 200, "{list}");
        assert_eq!(list["default"], "space-lab");
        assert_eq!(list["user_folder"].as_str(), Some(dir.as_str()));
        let names: Vec<&str> = list["worlds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w["name"].as_str().unwrap())
            .collect();
        for shipped in ["space-lab", "space-lab-kr6", "space-lab-puma", "assembly"] {
            assert!(names.contains(&shipped), "{shipped} in {names:?}");
        }
        assert!(list["worlds"].as_array().unwrap().iter().all(|w| w["source"] == "shipped" && w["writable"] == false));
        assert!(list["robots"].as_array().unwrap().contains(&json!("kuka_kr6_r900.urdf")));

        // A copy of a shipped world; the shipped one cannot be changed.
        let (status, lab) = http("POST", &url(""), &json!({"name": "my-lab", "from": "space-lab"}).to_string()).await;
        assert_eq!(status, 201, "{lab}");
        assert_eq!(lab["source"], "user");
        assert_eq!(lab["document"]["name"], "my-lab");
        let (status, v) = http("PUT", &url("/space-lab"), &lab["document"].to_string()).await;
        assert_eq!(status, 409, "{v}");
        assert!(v["error"].as_str().unwrap().contains("read-only"), "{v}");
        let (status, v) = http("POST", &url(""), &json!({"name": "my-lab", "from": "space-lab"}).to_string()).await;
        assert_eq!(status, 409, "the name is taken: {v}");
        let (status, v) = http("POST", &url(""), &json!({"name": "space-lab", "robot": "manutec_r3"}).to_string()).await;
        assert_eq!(status, 409, "a shipped name is taken: {v}");

        // Bad inputs: each a 400 with its field, the stored file byte-identical.
        let file = worlds_dir.path().join("my-lab/world.json");
        let stored = std::fs::read(&file).unwrap();
        let objects = lab["document"]["objects"].as_array().unwrap().clone();
        let probe_index = objects.iter().position(|o| o["name"] == "probe_1").unwrap();
        let mut probe = objects[probe_index].clone();
        probe["class"] = json!("no_such_class");
        let mut cyclic = lab["document"].clone();
        let classes = cyclic["classes"].as_array_mut().unwrap();
        let part = classes.iter().position(|c| c["name"] == "part").unwrap();
        classes[part]["parent"] = json!("probe");
        let mut duplicate = lab["document"].clone();
        let first = duplicate["objects"][0].clone();
        duplicate["objects"].as_array_mut().unwrap().push(first);
        let mut inside = objects[probe_index].clone();
        inside["name"] = json!("probe_9");
        inside["placement"] = json!({"type": "part_of", "parent": "nowhere", "offset_m": [0, 0, 0]});
        let cases: Vec<(&str, String, String, &str)> = vec![
            ("PUT", url("/my-lab/objects/probe_1"), probe.to_string(), "objects[2].class"),
            ("PUT", url("/my-lab"), cyclic.to_string(), "classes"),
            ("PUT", url("/my-lab"), duplicate.to_string(), "objects"),
            ("PUT", url("/my-lab/objects/probe_9"), inside.to_string(), "objects"),
            ("DELETE", url("/my-lab/classes/probe"), String::new(), "objects"),
            ("PUT", url("/my-lab/objects/probe_1/positions/pre"), json!({"type": "object", "offset_m": "high"}).to_string(), "objects[2].positions"),
            ("PUT", url("/my-lab/initial_state/nobody"), json!({"location": "rack_1"}).to_string(), "initial_state"),
            ("POST", url(""), json!({"name": "Bad Name", "from": "space-lab"}).to_string(), "name"),
            ("POST", url(""), json!({"name": "x", "from": "space-lab", "robot": "manutec_r3"}).to_string(), "document"),
            ("POST", url(""), json!({"name": "y", "robot": "no_such_arm"}).to_string(), "robot"),
            ("POST", url(""), json!({"name": "z", "document": {"name": "z", "robot": {"urdf": "../robots/nope.urdf", "home_joints_rad": [0, 0, 0, 0, 0, 0]}, "classes": [{"name": "object"}], "objects": [], "initial_state": {}, "plans": []}}).to_string(), "document.robot.urdf"),
            ("POST", url(""), json!({"name": "w", "document": {"name": "w"}}).to_string(), "document"),
        ];
        for (method, u, body, field) in &cases {
            let (status, v) = http(method, u, body).await;
            assert_eq!(status, 400, "{method} {u} {body}: {v}");
            let got = v["field"].as_str().unwrap_or_default();
            assert!(got.starts_with(field), "{method} {u}: field `{got}`, wanted `{field}…`: {v}");
            assert!(!v["error"].as_str().unwrap().is_empty());
            assert_eq!(std::fs::read(&file).unwrap(), stored, "{method} {u}: the stored world changed");
        }
        let (_, list) = http("GET", &url(""), "").await;
        assert_eq!(
            list["worlds"].as_array().unwrap().iter().filter(|w| w["source"] == "user").count(),
            1,
            "no refused world was created: {list}"
        );

        // 22 changes by part; 20 undone step by step, back to the document after change 2.
        let mut after_two = Value::Null;
        for i in 0..22u64 {
            let (status, v) = http(
                "PUT",
                &url(&format!("/my-lab/plans/note-{i}")),
                &json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]})
                    .to_string(),
            )
            .await;
            assert_eq!(status, 200, "{v}");
            assert_eq!(v["changes"].as_u64(), Some(i + 2), "{v}");
            if i == 1 {
                after_two = v["document"].clone();
            }
        }
        let (_, history) = http("GET", &url("/my-lab/history"), "").await;
        let changes = history["changes"].as_array().unwrap();
        assert_eq!(changes.len(), 23, "creation and 22 changes: {history}");
        assert_eq!(changes.iter().filter(|c| c["undoable"] == true).count(), 20);
        let mut last = Value::Null;
        for _ in 0..20 {
            let (status, v) = http("POST", &url("/my-lab/undo"), "").await;
            assert_eq!(status, 200, "{v}");
            last = v["document"].clone();
        }
        assert_eq!(last, after_two, "20 undos lead back to the document after the second change");
        let (status, v) = http("POST", &url("/my-lab/undo"), "").await;
        assert_eq!(status, 409, "the 21st undo: {v}");

        // Another layout: the freezer mirrored across the table with two slots of its own, the
        // rack moved; the world's own plan runs while the default world's runs beside it.
        let mut freezer_unit = lab["document"]["classes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "freezer_unit")
            .unwrap()
            .clone();
        freezer_unit["attributes"]["capacity"] = json!(2);
        freezer_unit["slots"] = json!([
            {"type": "object", "offset_m": [-0.08, 0.06, 0.635]},
            {"type": "object", "offset_m": [0.08, -0.06, 0.635]}
        ]);
        let (status, v) = http("PUT", &url("/my-lab/classes/freezer_unit"), &freezer_unit.to_string()).await;
        assert_eq!(status, 200, "{v}");
        let mut freezer = objects.iter().find(|o| o["name"] == "freezer").unwrap().clone();
        freezer["placement"]["position_m"] = json!([0.45, -0.8, 0.0]);
        let (status, v) = http("PUT", &url("/my-lab/objects/freezer"), &freezer.to_string()).await;
        assert_eq!(status, 200, "{v}");
        let mut rack = objects.iter().find(|o| o["name"] == "rack_1").unwrap().clone();
        rack["placement"]["offset_m"] = json!([0.05, 0.3, 0.72]);
        let (status, v) = http("PUT", &url("/my-lab/objects/rack_1"), &rack.to_string()).await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = http(
            "PUT",
            &url("/my-lab/plans/two-in"),
            &json!({"description": "two probes into the moved freezer", "operations": [
                {"operator": "put", "gripped": "probe_1", "target": "freezer"},
                {"operator": "put", "gripped": "probe_2", "target": "freezer"}
            ]})
            .to_string(),
        )
        .await;
        assert_eq!(status, 200, "{v}");
        let mine = json!({"world": "my-lab", "operations": [
            {"operator": "put", "gripped": "probe_1", "target": "freezer"},
            {"operator": "put", "gripped": "probe_2", "target": "freezer"}
        ]});
        let default = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]});
        let a = wismo_tests::post_plan(&base, &mine).await;
        let b = wismo_tests::post_plan(&base, &default).await;
        let a = wait_final(&base, a["session"].as_u64().unwrap()).await;
        let b = wait_final(&base, b["session"].as_u64().unwrap()).await;
        assert_eq!(a["state"], "completed", "my-lab: {}", a["reason"]);
        assert_eq!(b["state"], "completed", "space-lab: {}", b["reason"]);
        assert_eq!(a["world"], "my-lab", "{a}");
        assert_eq!(b["world"], "space-lab", "{b}");
        assert_eq!(a["symbolic_state"]["probe_1.location"], "freezer", "{a}");
        assert_eq!(a["symbolic_state"]["probe_2.location"], "freezer", "{a}");
        // A world posted whole as a document, unlike any shipped one: the rack and the
        // freezer moved, the freezer given two slots of its own and freezer_b a stack of two,
        // the camera mast gone. Its three-put plan runs while a default-world session runs.
        let (_, shipped) = http("GET", &url("/space-lab"), "").await;
        let mut doc = shipped["document"].clone();
        doc["description"] = json!("A cell posted as a document: slots and a stack");
        let objects = doc["objects"].as_array_mut().unwrap();
        objects.retain(|o| o["name"] != "camera_mast");
        for o in objects.iter_mut() {
            match o["name"].as_str().unwrap() {
                "rack_1" => o["placement"]["offset_m"] = json!([0.05, 0.3, 0.72]),
                "freezer" => {
                    o["placement"]["position_m"] = json!([0.45, -0.8, 0.0]);
                    o["slots"] = json!([
                        {"type": "object", "offset_m": [-0.08, 0.06, 0.635]},
                        {"type": "object", "offset_m": [0.08, -0.06, 0.635]}
                    ]);
                    o["attributes"] = json!({"capacity": 2});
                }
                "freezer_b" => {
                    o["stack_offset_m"] = json!([0.0, 0.0, 0.12]);
                    o["attributes"] = json!({"capacity": 2});
                }
                _ => {}
            }
        }
        doc["initial_state"].as_object_mut().unwrap().remove("camera_mast");
        let (status, v) = http("POST", &url(""), &json!({"name": "doc-lab", "document": doc}).to_string()).await;
        assert_eq!(status, 201, "{v}");
        let mine = json!({"world": "doc-lab", "operations": [
            {"operator": "put", "gripped": "probe_1", "target": "freezer"},
            {"operator": "put", "gripped": "probe_2", "target": "freezer_b"},
            {"operator": "put", "gripped": "probe_3", "target": "freezer_b"}
        ]});
        let a = wismo_tests::post_plan(&base, &mine).await;
        let b = wismo_tests::post_plan(&base, &default).await;
        let a = wait_final(&base, a["session"].as_u64().unwrap()).await;
        let b = wait_final(&base, b["session"].as_u64().unwrap()).await;
        assert_eq!((a["state"].as_str(), a["world"].as_str()), (Some("completed"), Some("doc-lab")), "{}", a["reason"]);
        assert_eq!(b["state"], "completed", "space-lab: {}", b["reason"]);
        for (probe, at) in [("probe_1", "freezer"), ("probe_2", "freezer_b"), ("probe_3", "freezer_b")] {
            assert_eq!(a["symbolic_state"][format!("{probe}.location")], at, "{a}");
        }

        // The edited world's model over `GET /api/world?world=`: the moved freezer, two slots.
        let (status, model) = http("GET", &format!("{base}/api/world?world=my-lab"), "").await;
        assert_eq!(status, 200, "{model}");
        assert_eq!(model["name"], "my-lab");
        let (status, v) = http("GET", &format!("{base}/api/world?world=nope"), "").await;
        assert_eq!(status, 400, "{v}");
        assert_eq!(v["field"], "world", "{v}");
        // An unknown world is a 400 on `world`.
        let (status, v) = http("POST", &format!("{base}/api/plans"), &json!({"world": "nope", "operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]}).to_string()).await;
        assert_eq!(status, 400, "{v}");
        assert_eq!(v["field"], "world", "{v}");

        // A CAD part: uploaded (larger than the API's 256 KiB body limit), used by an object,
        // copied with its world; bad files refused with the reason.
        let (status, v) = http("POST", &url(""), &json!({"name": "ring-lab", "from": "space-lab"}).to_string()).await;
        assert_eq!(status, 201, "{v}");
        let (vertices, triangles) = wismo_robot::torus_triangles(0.06, 0.015, 160, 48);
        let stl = wismo_robot::binary_stl(&vertices, &triangles);
        assert!(stl.len() > 256 * 1024, "{} bytes", stl.len());
        let (status, v) = put_bytes(&url("/ring-lab/parts/ring.stl"), &stl).await;
        assert_eq!(status, 201, "{v}");
        assert_eq!(v["file"], "parts/ring.stl");
        assert_eq!(v["triangles"].as_u64(), Some(triangles.len() as u64), "{v}");
        let (status, v) = http("GET", &url("/ring-lab/parts/ring.stl"), "").await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["state"], "stored", "{v}");
        assert_eq!(v["triangles"].as_u64(), Some(triangles.len() as u64), "{v}");
        // A 100 000-triangle part: its import's progress can be read while the upload waits,
        // stage by stage, never going back.
        let (vertices, big) = wismo_robot::torus_triangles(0.08, 0.02, 250, 200);
        assert_eq!(big.len(), 100_000);
        let big_stl = wismo_robot::binary_stl(&vertices, &big);
        let upload = tokio::spawn({
            let u = url("/ring-lab/parts/big.stl");
            async move { put_bytes(&u, &big_stl).await }
        });
        let mut seen = Vec::new();
        while !upload.is_finished() {
            let (status, v) = http("GET", &url("/ring-lab/parts/big.stl"), "").await;
            if status == 200 {
                seen.push((v["state"].as_str().unwrap().to_owned(), v["fraction"].as_f64().unwrap()));
            }
            tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        }
        let (status, v) = upload.await.unwrap();
        assert_eq!(status, 201, "{v}");
        assert!(seen.iter().any(|(s, f)| s == "processing" && *f > 0.0 && *f < 1.0), "{seen:?}");
        assert!(seen.windows(2).all(|w| w[1].1 >= w[0].1), "progress goes forward: {seen:?}");
        let (_, v) = http("GET", &url("/ring-lab/parts/big.stl"), "").await;
        assert_eq!((v["state"].as_str(), v["triangles"].as_u64()), (Some("stored"), Some(100_000)), "{v}");
        for (name, bytes, field) in [
            ("junk.stl", b"solid nothing here".to_vec(), "body"),
            ("ring.txt", stl.clone(), "body"),
            ("a%20b.stl", stl.clone(), "file"),
        ] {
            let (status, v) = put_bytes(&url(&format!("/ring-lab/parts/{name}")), &bytes).await;
            assert_eq!(status, 400, "{name}: {v}");
            assert_eq!(v["field"], field, "{name}: {v}");
        }
        let (status, v) = http("GET", &url("/ring-lab/parts/junk.stl"), "").await;
        assert_eq!((status, v["state"].as_str()), (200, Some("refused")), "{v}");
        assert!(!v["error"].as_str().unwrap_or_default().is_empty(), "{v}");
        let (status, v) = http("GET", &url("/ring-lab/parts/never.stl"), "").await;
        assert_eq!(status, 404, "{v}");
        let ring = json!({"class": "fixture", "fixed": true,
            "geometry": {"mesh": {"file": "parts/ring.stl", "offset_m": [0.0, 0.0, 0.015]}},
            "placement": {"type": "world", "position_m": [1.05, -0.5, 0.72]}});
        let (status, v) = http("PUT", &url("/ring-lab/objects/ring_1"), &ring.to_string()).await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = http("POST", &url(""), &json!({"name": "ring-copy", "from": "ring-lab"}).to_string()).await;
        assert_eq!(status, 201, "the copy brings its part: {v}");
        assert!(worlds_dir.path().join("ring-copy/parts/ring.stl").is_file());

        // An empty cell for a shipped arm, and a world deleted.
        let (status, empty) = http("POST", &url(""), &json!({"name": "new-cell", "robot": "kuka_kr6_r900"}).to_string()).await;
        assert_eq!(status, 201, "{empty}");
        assert_eq!(empty["document"]["objects"], json!([]));
        let (status, _) = http("DELETE", &url("/new-cell"), "").await;
        assert_eq!(status, 204);
        let (status, _) = http("GET", &url("/new-cell"), "").await;
        assert_eq!(status, 404);
    });
    drop(server);

    // The saved world loads from the command line on its own (its robot copied beside it).
    let out = std::process::Command::new(wismo_bin())
        .current_dir(repo_root())
        .args(["run", "--world"])
        .arg(worlds_dir.path().join("my-lab"))
        .args(["--plan", "two-in", "--speed", "0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "wismo run --world my-lab: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn one_operator_edits_a_world_at_a_time() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let url = |p: &str| format!("{base}/api/worlds{p}");
        let (status, v) = http(
            "POST",
            &url(""),
            &json!({"name": "shared", "from": "space-lab"}).to_string(),
        )
        .await;
        assert_eq!(status, 201, "{v}");
        let plan =
            json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]})
                .to_string();
        // Nobody controls it: anyone edits.
        let (status, v) = http("PUT", &url("/shared/plans/p0"), &plan).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["editor"], Value::Null);
        // ada takes control; bob, and a client naming nobody, are refused, the file unchanged.
        let (status, v) = http("POST", &url("/shared/control?operator=ada"), "").await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["editor"], "ada");
        let (status, v) = http("POST", &url("/shared/control?operator=bob"), "").await;
        assert_eq!(status, 409, "{v}");
        assert_eq!(v["controller"], "ada", "{v}");
        let (_, before) = http("GET", &url("/shared"), "").await;
        for who in ["?operator=bob", ""] {
            for (method, path, body) in [
                ("PUT", format!("/shared/plans/p1{who}"), plan.clone()),
                ("DELETE", format!("/shared/plans/p0{who}"), String::new()),
                ("POST", format!("/shared/undo{who}"), String::new()),
                ("DELETE", format!("/shared{who}"), String::new()),
            ] {
                let (status, v) = http(method, &url(&path), &body).await;
                assert_eq!(status, 409, "{method} {path}: {v}");
                assert_eq!(v["controller"], "ada", "{method} {path}: {v}");
            }
        }
        let (_, after) = http("GET", &url("/shared"), "").await;
        assert_eq!(before["document"], after["document"]);
        assert_eq!(before["changes"], after["changes"]);
        // ada edits; her change is logged as hers; bob cannot release her control.
        let (status, v) = http("PUT", &url("/shared/plans/p1?operator=ada"), &plan).await;
        assert_eq!(status, 200, "{v}");
        let (_, history) = http("GET", &url("/shared/history"), "").await;
        let last = history["changes"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .clone();
        assert!(
            last["change"].as_str().unwrap().contains("by ada"),
            "{last}"
        );
        let (status, v) = http("POST", &url("/shared/release?operator=bob"), "").await;
        assert_eq!(status, 409, "{v}");
        let (status, v) = http("POST", &url("/shared/release?operator=ada"), "").await;
        assert_eq!(status, 200, "{v}");
        // Released: bob takes over.
        let (status, v) = http("POST", &url("/shared/control?operator=bob"), "").await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = http("PUT", &url("/shared/plans/p2?operator=bob"), &plan).await;
        assert_eq!(status, 200, "{v}");
        // A shipped world has no editor to take.
        let (status, v) = http("POST", &url("/space-lab/control?operator=ada"), "").await;
        assert_eq!(status, 409, "{v}");
    });
}
