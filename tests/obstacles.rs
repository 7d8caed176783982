//! Boxes dropped on the table over REST while the arm moves: the running motion picks them up
//! through the radar and replans without stopping, or stops safely when no path is left; the
//! REST surface answers bad requests with a 4xx JSON error; the viewer's recording shows the
//! box, the radar's report and the old and new paths.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use wismo_tests::{Server, http, rrd_entities, wait_final};

/// The world point at `fraction` of the length of a polyline.
fn along(points: &[Value], fraction: f64) -> [f64; 3] {
    let p: Vec<[f64; 3]> = points
        .iter()
        .map(|v| std::array::from_fn(|k| v[k].as_f64().unwrap()))
        .collect();
    let dist =
        |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    let total: f64 = p.windows(2).map(|w| dist(&w[0], &w[1])).sum();
    let mut left = fraction * total;
    for w in p.windows(2) {
        let d = dist(&w[0], &w[1]);
        if d >= left {
            return std::array::from_fn(|k| w[0][k] + (w[1][k] - w[0][k]) * left / d);
        }
        left -= d;
    }
    *p.last().unwrap()
}

fn dist(a: &Value, b: &[f64; 3]) -> f64 {
    (0..3)
        .map(|k| (a[k].as_f64().unwrap() - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Runs `put probe_1 → freezer, put probe_2 → freezer_b` and, once the arm has left the
/// freezer on its way across the table to probe_2, drops `box_1` (edge `edge_m`) at the tool
/// point the nominal path has at `fraction` of its length, shifted by `offset_m`. Returns the
/// final session and the sensor batch of the crossing.
/// The paced scenarios run one at a time: their timing should not depend on each other's load.
static PACED: std::sync::Mutex<()> = std::sync::Mutex::new(());

async fn drop_during_the_crossing(
    base: &str,
    fraction: f64,
    edge_m: f64,
    offset_m: [f64; 3],
) -> (Value, Value) {
    // The first put leaves the arm above the freezer's first place (its class declares three,
    // 0.12 m apart along the freezer's x; the first is at -0.12 m from `place`), so the crossing
    // starts there, not at `freezer.pre`.
    let (_, world) = http("GET", &format!("{base}/api/world"), "").await;
    let freezer = world["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == "freezer")
        .unwrap();
    let pre = freezer["positions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "pre")
        .unwrap()["world"]["position_m"]
        .clone();
    let yaw = freezer["pose"]["rpy_deg"][2].as_f64().unwrap().to_radians();
    let from: Vec<f64> = (0..3)
        .map(|k| pre[k].as_f64().unwrap() + [-0.12 * yaw.cos(), -0.12 * yaw.sin(), 0.0][k])
        .collect();
    let (status, nominal) = http(
        "POST",
        &format!("{base}/api/plan"),
        &json!({"from": format!("{},{},{}", from[0], from[1], from[2]), "to": "probe_2.pre"})
            .to_string(),
    )
    .await;
    assert_eq!(status, 200, "{nominal}");
    let wrist = along(nominal["waypoints_m"].as_array().unwrap(), fraction);
    // The hand points down: the tool point is 0.25 m below the wrist centre.
    let centre: [f64; 3] = std::array::from_fn(|k| wrist[k] - [0.0, 0.0, 0.25][k] + offset_m[k]);
    let start: [f64; 3] = std::array::from_fn(|k| nominal["from"]["wrist_m"][k].as_f64().unwrap());

    let plan = json!({"operations": [
        {"operator": "put", "gripped": "probe_1", "target": "freezer"},
        {"operator": "put", "gripped": "probe_2", "target": "freezer_b"},
    ]});
    let created = wismo_tests::post_plan(base, &plan).await;
    let id = created["session"].as_u64().unwrap();
    // Wait for the second operation, then for the arm to leave the freezer.
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let (_, v) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        if v["operation_index"] == 1 {
            break;
        }
        assert!(
            matches!(v["state"].as_str(), Some("running" | "paused")),
            "{v}"
        );
        assert!(Instant::now() < deadline, "no second operation: {v}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    loop {
        let (_, arm) = http("GET", &format!("{base}/api/robot/state"), "").await;
        if dist(&arm["wrist_centre_m"], &start) > 0.02 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the arm did not leave the freezer"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let body = json!({"name": "box_1", "size_m": [edge_m, edge_m, edge_m], "position_m": centre});
    let (status, dropped) = http(
        "POST",
        &format!("{base}/api/world/obstacles"),
        &body.to_string(),
    )
    .await;
    assert_eq!(status, 201, "{dropped}");
    assert_eq!(dropped["surveyed"], true, "{dropped}");

    let session = wait_final(base, id).await;
    // The crossing: the second operation's first action.
    let log = session["events"].as_array().unwrap();
    let op2 = log
        .iter()
        .position(|e| e["kind"] == "operation_started" && e["index"] == 1)
        .unwrap_or_else(|| panic!("no second operation: {session}"));
    let crossing = log[op2..]
        .iter()
        .find(|e| e["kind"] == "action_executed")
        .map(|e| e["batch"].clone())
        .unwrap();
    assert_eq!(crossing["action"], "gross_motion", "{crossing}");
    assert!(
        !crossing["radar"].as_array().unwrap().is_empty(),
        "the radar saw nothing during the crossing: {crossing}"
    );
    (session, crossing)
}

#[test]
fn a_box_dropped_over_rest_mid_motion_is_avoided_without_stopping() {
    let _machine = wismo_tests::alone();
    let _one_at_a_time = PACED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start_in("space-lab", dir.path(), &["--speed", "1"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (session, crossing) = drop_during_the_crossing(&base, 0.5, 0.1, [0.0; 3]).await;
        assert_eq!(session["state"], "completed", "{}", session["reason"]);
        assert_eq!(crossing["state"], "completed", "{crossing}");
        let events = &crossing["radar"][0]["events"];
        assert_eq!(events[0]["kind"], "appeared", "{crossing}");
        assert_eq!(events[0]["track"], "box_1");
        let replan = &crossing["replans"][0];
        assert!(replan["stopped"].is_null(), "{replan}");
        assert!(
            replan["blocked_by"]
                .as_str()
                .unwrap()
                .contains("radar:box_1"),
            "{replan}"
        );
        // The arm never stopped between the replan and its braking into the goal.
        let slowest = replan["min_joint_speed_after_rad_s"].as_f64().unwrap();
        assert!(
            slowest > 0.05,
            "joint speed fell to {slowest} rad/s: {replan}"
        );
        // The box stays listed in the world until it is taken away.
        let (_, world) = http("GET", &format!("{base}/api/world"), "").await;
        assert_eq!(
            world["obstacles"][0]["name"], "box_1",
            "{}",
            world["obstacles"]
        );
        let (status, _) = http("DELETE", &format!("{base}/api/world/obstacles/box_1"), "").await;
        assert_eq!(status, 204);
    });
    let recordings = server.recordings.clone();
    let (status, _dir) = server.stop();
    assert!(status.success(), "{status:?}");
    let rrd = wismo_tests::find_rrd(&recordings);
    let entities = rrd_entities(&rrd);
    for e in [
        "/world/table_boxes/box_1",
        "/world/radar/box_1",
        "/world/replanned/old_path",
        "/world/replanned/new_path",
        // One entity per obstacle layer below this path.
        "/cspace/forbidden/obstacles",
    ] {
        assert!(
            entities
                .iter()
                .any(|x| x == e || x.starts_with(&format!("{e}/"))),
            "{e} missing from the recording: {entities:?}"
        );
    }
}

#[test]
fn a_box_over_the_goal_stops_the_arm_safely_and_the_session_says_why() {
    let _machine = wismo_tests::alone();
    let _one_at_a_time = PACED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let server = Server::start("space-lab", &["--speed", "1", "--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        // A tall box right under probe_2's pre-position: no path can reach it.
        let (session, crossing) =
            drop_during_the_crossing(&base, 1.0, 0.2, [0.0, 0.0, -0.05]).await;
        assert_eq!(crossing["state"], "blocked", "{crossing}");
        let detail = crossing["detail"].as_str().unwrap();
        assert!(detail.contains("stopped safely"), "{detail}");
        assert!(detail.contains("radar:box_1"), "{detail}");
        let replan = crossing["replans"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .clone();
        assert!(replan["stopped"].is_string(), "{replan}");
        // No contact: the wrist force stayed at the load's weight, far below a collision's.
        let f: f64 = (0..3)
            .map(|k| crossing["force_n"][k].as_f64().unwrap().powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(f < 1.0, "wrist force {f} N");
        assert!(
            matches!(
                session["state"].as_str(),
                Some("needs_instruction" | "failed")
            ),
            "{session}"
        );
        assert!(session["reason"].is_string(), "{session}");
    });
    let (status, _) = server.stop();
    assert!(status.success());
}

#[test]
fn the_obstacle_endpoints_answer_bad_requests_with_json_errors() {
    let _machine = wismo_tests::alone();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let url = format!("{base}/api/world/obstacles");
        let ok = json!({"name": "box_1", "size_m": [0.2, 0.2, 0.2], "position_m": [0.9, -0.3, 0.82]});
        let (status, v) = http("POST", &url, &ok.to_string()).await;
        assert_eq!(status, 201, "{v}");
        assert_eq!(v["position_m"], json!([0.9, -0.3, 0.82]));
        let (_, listed) = http("GET", &url, "").await;
        assert_eq!(listed.as_array().unwrap().len(), 1, "{listed}");
        for (body, want) in [
            (ok.to_string(), 409),
            (json!({"name": "freezer", "size_m": [0.2, 0.2, 0.2], "position_m": [0.9, 0.3, 0.82]}).to_string(), 409),
            (String::new(), 400),
            ("{".to_owned(), 400),
            ("[1, 2, 3]".to_owned(), 400),
            (json!({"name": "b", "size_m": [0.2, 0.2], "position_m": [0, 0, 1]}).to_string(), 400),
            (json!({"name": "b", "size_m": [0.2, 0.2, -1], "position_m": [0, 0, 1]}).to_string(), 400),
            (json!({"name": "b", "size_m": [0.2, 0.2, 0.2], "position_m": [0, 0, 1e300]}).to_string(), 400),
            (json!({"name": "a b", "size_m": [0.2, 0.2, 0.2], "position_m": [0, 0, 1]}).to_string(), 400),
            (json!({"name": "b", "size": [0.2, 0.2, 0.2], "position_m": [0, 0, 1]}).to_string(), 400),
            (json!({"name": "b", "size_m": ["x", 0.2, 0.2], "position_m": [0, 0, 1]}).to_string(), 400),
        ] {
            let (status, v) = http("POST", &url, &body).await;
            assert_eq!(status, want, "{body}: {v}");
            assert!(v["error"].is_string(), "{body}: {v}");
        }
        // Move, then remove; unknown names are 404.
        let (status, v) = http("PUT", &format!("{url}/box_1"), r#"{"position_m": [0.95, -0.2, 0.82]}"#).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["position_m"], json!([0.95, -0.2, 0.82]));
        let (status, v) = http("PUT", &format!("{url}/box_9"), r#"{"position_m": [0.9, 0, 0.82]}"#).await;
        assert_eq!(status, 404, "{v}");
        let (status, v) = http("PUT", &format!("{url}/box_1"), r#"{"position_m": [0.9, 0, "up"]}"#).await;
        assert_eq!(status, 400, "{v}");
        let (status, _) = http("DELETE", &format!("{url}/box_1"), "").await;
        assert_eq!(status, 204);
        let (status, v) = http("DELETE", &format!("{url}/box_1"), "").await;
        assert_eq!(status, 404, "{v}");
        assert!(v["error"].is_string());

        // With a session's arm in the cell, a box cannot be put on it.
        let plan = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
        wismo_tests::post_plan(&base, &plan).await;
        let (_, arm) = http("GET", &format!("{base}/api/robot/state"), "").await;
        let on_arm = json!({"name": "box_2", "size_m": [0.1, 0.1, 0.1], "position_m": arm["tcp"]["position_m"]});
        let (status, v) = http("POST", &url, &on_arm.to_string()).await;
        assert_eq!(status, 422, "{v}");
        assert!(v["error"].as_str().unwrap().contains("arm"), "{v}");
    });
    let (status, _) = server.stop();
    assert!(status.success());
}
