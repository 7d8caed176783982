//! The cell editor's arm over HTTP against the real `wismo` binary, as an operator uses a teach
//! pendant: joint and tool jogs move the arm of a world's editing cell by the steps asked for;
//! a jog past a joint limit, out of reach or into the table is refused with its cause and the
//! arm stays where it was; only the operator in control jogs; the tool pose is taken as typed
//! positions (object-relative for an object and for a class, world) that resolve back to the
//! pose the arm stood at; an edit that puts an object where the arm stands sends it home.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, http};

fn tool(arm: &Value) -> [f64; 4] {
    let t = &arm["tool"];
    ["x_mm", "y_mm", "z_mm", "yaw_deg"].map(|k| t[k].as_f64().unwrap())
}

fn joints(arm: &Value) -> Vec<f64> {
    arm["joints_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Jogs the tool to `to` (mm, world) in steps of at most 150 mm each way, as a person holds
/// the jog keys; returns the last answer (a refusal stops it).
async fn jog_to(url: &str, to: [f64; 3]) -> (u16, Value) {
    loop {
        let (_, arm) = http("GET", &url.replace("/jog?operator=ada", "/arm"), "").await;
        let t = tool(&arm);
        let d: Vec<f64> = (0..3)
            .map(|k| (to[k] - t[k]).clamp(-150.0, 150.0))
            .collect();
        if d.iter().all(|v| v.abs() < 0.01) {
            return (200, arm);
        }
        let (status, v) = http(
            "POST",
            url,
            &json!({"tool": {"dx_mm": d[0], "dy_mm": d[1], "dz_mm": d[2]}}).to_string(),
        )
        .await;
        if status != 200 {
            return (status, v);
        }
    }
}

#[test]
fn the_editing_arm_jogs_refuses_and_captures_positions_as_at_a_pendant() {
    let _machine = wismo_tests::shared();
    let (_server, _worlds, base) = Server::with_worlds();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let url = |p: &str| format!("{base}/api/worlds/cell{p}");
        let jog = |body: Value| {
            let u = url("/jog?operator=ada");
            async move { http("POST", &u, &body.to_string()).await }
        };
        let (status, v) = http("POST", &format!("{base}/api/worlds"), &json!({"name": "cell", "robot": "manutec_r3"}).to_string()).await;
        assert_eq!(status, 201, "{v}");
        for (path, body) in [
            ("/classes/bench", json!({"parent": "object", "attributes": {"movable": false}})),
            ("/classes/vial", json!({"parent": "object", "attributes": {"movable": true, "grip_force_n": 15.0}})),
            ("/objects/bench_1", json!({"class": "bench", "fixed": true,
                "geometry": {"box": {"size_m": [0.5, 1.0, 0.7]}},
                "placement": {"type": "world", "position_m": [0.8, 0.0, 0.0], "yaw_deg": 30.0}})),
            ("/objects/vial_1", json!({"class": "vial", "mass_kg": 0.1,
                "geometry": {"cylinder": {"radius_m": 0.015, "height_m": 0.1}},
                "placement": {"type": "part_of", "parent": "bench_1", "offset_m": [0.0, -0.2, 0.7]}})),
        ] {
            let (status, v) = http("PUT", &url(path), &body.to_string()).await;
            assert_eq!(status, 200, "PUT {path}: {v}");
        }

        // At home; a joint jog turns J1 by the step and nothing else.
        let (status, home) = http("GET", &url("/arm"), "").await;
        assert_eq!(status, 200, "{home}");
        assert_eq!(home["world"], "cell");
        assert_eq!(home["joint_names"].as_array().unwrap().len(), 6);
        let (status, a) = jog(json!({"joint": 0, "step_deg": 10.0})).await;
        assert_eq!(status, 200, "{a}");
        let (q0, q1) = (joints(&home), joints(&a));
        assert!((q1[0] - q0[0] - 10.0).abs() < 1e-6, "{q0:?} → {q1:?}");
        assert!(q0[1..].iter().zip(&q1[1..]).all(|(x, y)| (x - y).abs() < 1e-9));
        // J1 in steps of 45° up to its upper limit: the step past it is refused, the arm where
        // it was.
        let upper = home["limits_deg"][0][1].as_f64().unwrap();
        let mut at = a;
        let v = loop {
            let (status, v) = jog(json!({"joint": 0, "step_deg": 45.0})).await;
            if status != 200 {
                assert_eq!(status, 422, "{v}");
                break v;
            }
            at = v;
        };
        assert_eq!(v["cause"], "limits", "{v}");
        assert_eq!(v["field"], "step_deg", "{v}");
        assert!(v["error"].as_str().unwrap().contains("J1"), "{v}");
        let q = joints(&at);
        assert!(q[0] <= upper && q[0] + 45.0 > upper, "J1 at {}°, its limit {upper}°", q[0]);
        let (_, still) = http("GET", &url("/arm"), "").await;
        assert_eq!(joints(&still), q, "a refused jog does not move the arm");
        let (status, v) = jog(json!({"joint": 0, "step_deg": 120.0})).await;
        assert_eq!(status, 400, "a step too large for one jog: {v}");
        assert_eq!(v["field"], "step_deg", "{v}");
        let (status, _) = jog(json!({"home": true})).await;
        assert_eq!(status, 200);

        // Tool jogs in the world: the tool point moves by the steps, the hand stays down.
        let (_, start) = http("GET", &url("/arm"), "").await;
        let (status, a) = jog(json!({"tool": {"dx_mm": 20.0, "dy_mm": -10.0, "dz_mm": -30.0, "dyaw_deg": 15.0}})).await;
        assert_eq!(status, 200, "{a}");
        let (t0, t1) = (tool(&start), tool(&a));
        for (k, d) in [20.0, -10.0, -30.0].iter().enumerate() {
            assert!((t1[k] - t0[k] - d).abs() < 0.05, "axis {k}: {t0:?} → {t1:?}");
        }
        assert!((t1[3] - t0[3] - 15.0).abs() < 0.05, "yaw: {t0:?} → {t1:?}");
        assert_eq!(a["hand_down"], true, "{a}");
        // In the bench's frame (yawed 30°): 50 mm along its x axis.
        let (status, b) = jog(json!({"tool": {"dx_mm": 50.0}, "frame": "bench_1"})).await;
        assert_eq!(status, 200, "{b}");
        let t2 = tool(&b);
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        assert!((t2[0] - t1[0] - 50.0 * c).abs() < 0.05 && (t2[1] - t1[1] - 50.0 * s).abs() < 0.05, "{t1:?} → {t2:?}");
        let (status, v) = jog(json!({"tool": {"dx_mm": 5.0}, "frame": "nowhere"})).await;
        assert_eq!(status, 400, "{v}");
        assert_eq!(v["field"], "frame");

        // Over vial_1 (at the bench's offset, read from the model), then down onto the bench:
        // the jog that would put the jaws into it is refused by the exact check, not stopped on
        // contact — the last pose the arm reached is above the bench top.
        let (_, model) = http("GET", &format!("{base}/api/world?world=cell"), "").await;
        let vial = model["objects"].as_array().unwrap().iter().find(|o| o["name"] == "vial_1").unwrap().clone();
        let vp = vial["pose"]["position_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() * 1000.0).collect::<Vec<_>>();
        let (status, over) = jog_to(&url("/jog?operator=ada"), [vp[0], vp[1], vp[2] + 300.0]).await;
        assert_eq!(status, 200, "{over}");
        let mut last = over;
        let refused = loop {
            let (status, v) = jog(json!({"tool": {"dz_mm": -20.0}})).await;
            match status {
                200 => last = v,
                422 => break v,
                s => panic!("{s}: {v}"),
            }
            assert!(tool(&last)[2] > 0.0, "went below the floor: {last}");
        };
        assert_eq!(refused["cause"], "contact", "{refused}");
        assert!(refused["error"].as_str().unwrap().contains("vial_1"), "the vial stands in the way: {refused}");
        let z = tool(&last)[2];
        assert!(z > vp[2] + 100.0 && z < vp[2] + 100.0 + 20.0 + 30.0, "stopped {z} mm, the vial's top at {}", vp[2] + 100.0);
        let (_, still) = http("GET", &url("/arm"), "").await;
        assert_eq!(tool(&still), tool(&last), "a refused jog does not move the arm");

        // Out of reach: 200 mm steps outwards until refused, with the reach as the cause.
        let refused = loop {
            let (status, v) = jog(json!({"tool": {"dx_mm": 200.0, "dz_mm": 100.0}})).await;
            if status == 422 {
                break v;
            }
            assert_eq!(status, 200, "{v}");
        };
        assert!(["ik", "limits"].contains(&refused["cause"].as_str().unwrap()), "{refused}");
        assert_eq!(refused["field"], "tool", "{refused}");

        // Back over the vial: its pre-position, object-relative, captured; it resolves to the
        // pose the arm stands at.
        let (status, at_pre) = jog_to(&url("/jog?operator=ada"), [vp[0], vp[1], vp[2] + 250.0]).await;
        assert_eq!(status, 200, "{at_pre}");
        let (status, v) = http("POST", &url("/capture?operator=ada"), &json!({"position": "pre", "class": "vial", "relative_to": "vial_1"}).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let vial_class = v["document"]["classes"].as_array().unwrap().iter().find(|c| c["name"] == "vial").unwrap();
        let pre = &vial_class["positions"]["pre"];
        assert_eq!(pre["type"], "object", "{pre}");
        assert!((pre["offset_m"][2].as_f64().unwrap() - 0.25).abs() < 1e-4, "{pre}");
        let (status, v) = http("POST", &url("/capture?operator=ada"), &json!({"position": "look", "object": "bench_1", "frame": "world"}).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let (_, model) = http("GET", &format!("{base}/api/world?world=cell"), "").await;
        let pose_of = |object: &str, position: &str| -> Vec<f64> {
            let o = model["objects"].as_array().unwrap().iter().find(|o| o["name"] == object).unwrap();
            let p = o["positions"].as_array().unwrap().iter().find(|p| p["name"] == position).unwrap();
            p["world"]["position_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() * 1000.0).collect()
        };
        let t = tool(&at_pre);
        for got in [pose_of("vial_1", "pre"), pose_of("bench_1", "look")] {
            for k in 0..3 {
                assert!((got[k] - t[k]).abs() < 0.02, "captured {got:?}, the arm at {t:?}");
            }
        }
        // The jaws opened, the arm goes down round the vial (closed, it could not: the vial
        // stands between them) and its grip position is captured there.
        let (status, v) = jog(json!({"gripper": "open"})).await;
        assert_eq!(status, 200, "{v}");
        assert!(v["gripper_width_mm"].as_f64().unwrap() > 40.0, "{v}");
        let (status, at_grip) = jog_to(&url("/jog?operator=ada"), [vp[0], vp[1], vp[2] + 70.0]).await;
        assert_eq!(status, 200, "the open jaws pass either side of the vial: {at_grip}");
        let (status, v) = http("POST", &url("/capture?operator=ada"), &json!({"position": "grip", "object": "vial_1"}).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let vial_doc = v["document"]["objects"].as_array().unwrap().iter().find(|o| o["name"] == "vial_1").unwrap();
        let grip = &vial_doc["positions"]["grip"];
        assert!((grip["offset_m"][2].as_f64().unwrap() - 0.07).abs() < 1e-4, "{grip}");
        assert!(grip["offset_m"][0].as_f64().unwrap().abs() < 1e-4, "{grip}");
        let (status, v) = jog(json!({"gripper": "wide"})).await;
        assert_eq!((status, v["field"].as_str()), (400, Some("gripper")), "{v}");
        let (status, _) = jog_to(&url("/jog?operator=ada"), [vp[0], vp[1], vp[2] + 250.0]).await;
        assert_eq!(status, 200);

        // Bad captures: each a 400 on its field.
        for (body, field) in [
            (json!({"position": "pre", "class": "vial"}), "relative_to"),
            (json!({"position": "pre", "class": "vial", "relative_to": "bench_1"}), "relative_to"),
            (json!({"position": "pre", "object": "nope"}), "object"),
            (json!({"position": "Bad Name", "object": "vial_1"}), "position"),
            (json!({"position": "pre", "object": "vial_1", "frame": "tool"}), "frame"),
        ] {
            let (status, v) = http("POST", &url("/capture?operator=ada"), &body.to_string()).await;
            assert_eq!(status, 400, "{body}: {v}");
            assert_eq!(v["field"], field, "{body}: {v}");
        }

        // One operator jogs at a time: while ada controls the world's editing, bob is refused.
        let (status, v) = http("POST", &url("/control?operator=ada"), "").await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = http("POST", &url("/jog?operator=bob"), &json!({"joint": 5, "step_deg": 5.0}).to_string()).await;
        assert_eq!(status, 409, "{v}");
        assert_eq!(v["controller"], "ada", "{v}");
        let (status, v) = http("POST", &url("/jog"), &json!({"joint": 5, "step_deg": 5.0}).to_string()).await;
        assert_eq!(status, 400, "no operator: {v}");
        assert_eq!(v["field"], "operator", "{v}");

        // A box put where the arm stands: the rebuilt editing cell sends the arm home and says why.
        let t = tool(&at_pre);
        let (status, v) = http("PUT", &url("/objects/crate_1?operator=ada"), &json!({"class": "bench", "fixed": true,
            "geometry": {"box": {"size_m": [0.3, 0.3, 0.2]}},
            "placement": {"type": "world", "position_m": [t[0] / 1000.0, t[1] / 1000.0, t[2] / 1000.0 - 0.1]}}).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let (_, arm) = http("GET", &url("/arm"), "").await;
        assert_eq!(joints(&arm), joints(&home), "{arm}");
        assert!(arm["note"].as_str().unwrap_or_default().contains("crate_1"), "{arm}");
        let (status, v) = http("GET", &format!("{base}/api/worlds/nope/arm"), "").await;
        assert_eq!(status, 404, "{v}");

        // The routes that take `?world=` (or `"world"`) see this world's cell: its editing
        // arm, its recording, its boxes and its plan scene; the server's world is untouched.
        let (status, rs) = http("GET", &format!("{base}/api/robot/state?world=cell"), "").await;
        assert_eq!(status, 200, "{rs}");
        let jr: Vec<f64> = rs["joints"].as_array().unwrap().iter().map(|j| j["position_rad"].as_f64().unwrap().to_degrees()).collect();
        for (a, b) in jr.iter().zip(joints(&arm)) {
            assert!((a - b).abs() < 1e-3, "{rs} vs {arm}");
        }
        let (_, viz) = http("GET", &format!("{base}/api/viz?world=cell"), "").await;
        assert!(viz["recording_id"].as_str().unwrap_or_default().starts_with("editor-cell"), "{viz}");
        let (status, v) = http("POST", &format!("{base}/api/world/obstacles?world=cell"), &json!({"name": "box_a", "size_m": [0.1, 0.1, 0.1], "position_m": [0.3, 0.6, 0.8]}).to_string()).await;
        assert_eq!(status, 201, "{v}");
        let (_, here) = http("GET", &format!("{base}/api/world/obstacles?world=cell"), "").await;
        let (_, home_boxes) = http("GET", &format!("{base}/api/world/obstacles"), "").await;
        assert_eq!(here.as_array().unwrap().len(), 1, "{here}");
        assert_eq!(home_boxes.as_array().unwrap().len(), 0, "{home_boxes}");
        let (status, v) = http("GET", &format!("{base}/api/world/obstacles?world=nope"), "").await;
        assert_eq!(status, 400, "{v}");
        let plan = |body: Value| {
            let u = format!("{base}/api/plan");
            async move { http("POST", &u, &body.to_string()).await }
        };
        // The crate stands at vial_1's pre-position: no motion from there in this world.
        let (status, p) = plan(json!({"world": "cell", "from": "vial_1.pre", "to": "bench_1.look"})).await;
        assert_eq!(status, 400, "{p}");
        assert!(p["error"].as_str().unwrap().contains("crate_1"), "{p}");
        let obstacles = |p: &Value| p["scene"]["obstacles"].as_array().unwrap().iter().map(|o| o.as_str().unwrap().to_owned()).collect::<Vec<_>>();
        // An edit reaches the plan scene: the crate taken away, a post added.
        let (status, v) = http("DELETE", &url("/objects/crate_1?operator=ada"), "").await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = http("PUT", &url("/objects/post_1?operator=ada"), &json!({"class": "bench", "fixed": true,
            "geometry": {"cylinder": {"radius_m": 0.03, "height_m": 1.2}},
            "placement": {"type": "world", "position_m": [0.2, -0.6, 0.0]}}).to_string()).await;
        assert_eq!(status, 200, "{v}");
        let (status, p) = plan(json!({"world": "cell", "from": "vial_1.pre", "to": "bench_1.look"})).await;
        assert_eq!(status, 200, "{p}");
        assert_eq!(p["world"], "cell");
        let names = obstacles(&p);
        assert!(names.contains(&"post_1".to_owned()) && !names.contains(&"crate_1".to_owned()), "{names:?}");
        assert!(names.iter().any(|o| o.ends_with("box_a")), "the box users put in stays: {names:?}");
        assert_eq!(p["exact_check"]["collision_free"], true, "{p}");
        let (status, v) = plan(json!({"world": "nope", "from": "vial_1.pre", "to": "bench_1.look"})).await;
        assert_eq!(status, 400, "{v}");
        assert_eq!(v["field"], "world", "{v}");
    });
}
