//! The HTTP API and static serving, through `tower::ServiceExt::oneshot` on the router (no
//! socket, no Rerun thread).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use axum::Router;
use axum::body::{Body, to_bytes};
use axum::http::{Request, StatusCode, header};
use serde_json::Value;
use tower::ServiceExt as _;

fn app() -> Router {
    wismo_tests::in_process_app(true)
}

struct Reply {
    status: StatusCode,
    content_type: String,
    body: Vec<u8>,
}

impl Reply {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
}

async fn call(method: &str, uri: &str) -> Reply {
    let request = Request::builder()
        .method(method)
        .uri(uri)
        .header(
            header::AUTHORIZATION,
            format!("Bearer {}", wismo_tests::TEST_TOKEN),
        )
        .body(Body::empty())
        .unwrap();
    let response = app().oneshot(request).await.unwrap();
    let status = response.status();
    let content_type = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_owned();
    let body = to_bytes(response.into_body(), 64 * 1024 * 1024)
        .await
        .unwrap()
        .to_vec();
    Reply {
        status,
        content_type,
        body,
    }
}

async fn get(uri: &str) -> Reply {
    call("GET", uri).await
}

#[tokio::test]
async fn world_lists_robot_classes_objects_and_initial_state() {
    let _machine = wismo_tests::shared();
    let reply = get("/api/world").await;
    assert_eq!(reply.status, StatusCode::OK);
    assert!(reply.content_type.starts_with("application/json"));
    let world = reply.json();
    assert_eq!(world["name"], "space-lab");

    // The MANUTEC r3's published limits for J1–J3.
    let joints = world["robot"]["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 6);
    let upper: Vec<f64> = joints
        .iter()
        .map(|j| j["upper_rad"].as_f64().unwrap())
        .collect();
    assert_eq!(&upper[..3], &[2.97, 2.01, 2.86]);
    // Its kinematics as derived from the URDF (no offsets: upper arm 0.50 m, forearm 0.73 m)
    // and the one branch space-lab serves, in use at home.
    let k = &world["robot"]["kinematics"];
    assert_eq!(k["closed_form"], true);
    let m = |key: &str| k[key].as_f64().unwrap();
    assert!((m("upper_arm_m") - 0.50).abs() < 1e-9, "{k}");
    assert!((m("forearm_m") - 0.73).abs() < 1e-9, "{k}");
    assert!(m("shoulder_offset_m").abs() < 1e-9 && m("lateral_offset_m").abs() < 1e-9);
    assert!(m("elbow_offset_m").abs() < 1e-9, "{k}");
    let branches = world["robot"]["branches"].as_array().unwrap();
    assert_eq!(branches.len(), 1, "{branches:?}");
    assert_eq!(branches[0]["name"], "front-up-noflip");
    assert!(branches[0]["refused"].is_null());
    assert_eq!(world["robot"]["branch_in_use"], "front-up-noflip");

    let objects = world["objects"].as_array().unwrap();
    let names: Vec<&str> = objects
        .iter()
        .map(|o| o["name"].as_str().unwrap())
        .collect();
    for expected in ["freezer", "probe_1"] {
        assert!(names.contains(&expected), "{expected} in {names:?}");
    }
    // Handled objects have a pre-position and a grip position, inherited or their own, resolved
    // to tool poses in the world.
    let probe = objects.iter().find(|o| o["name"] == "probe_1").unwrap();
    let probe_positions: Vec<&str> = probe["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    for expected in ["pre", "grip"] {
        assert!(
            probe_positions.contains(&expected),
            "probe_1 has {expected}: {probe_positions:?}"
        );
    }
    for o in objects {
        for p in o["positions"].as_array().unwrap() {
            if p["kind"] == "tool_correction" {
                assert!(p["world"].is_null());
                continue;
            }
            assert_eq!(p["world"]["position_m"].as_array().unwrap().len(), 3, "{p}");
            assert_eq!(
                p["world"]["orientation_xyzw"].as_array().unwrap().len(),
                4,
                "{p}"
            );
        }
    }

    let classes = world["classes"].as_array().unwrap();
    let class_names: Vec<&str> = classes
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for o in objects {
        assert!(
            class_names.contains(&o["class"].as_str().unwrap()),
            "class of {}",
            o["name"]
        );
    }
    // Every parent is a class too: the tree is closed.
    for c in classes {
        if let Some(parent) = c["parent"].as_str() {
            assert!(
                class_names.contains(&parent),
                "parent {parent} of {}",
                c["name"]
            );
        }
    }
    assert!(!world["initial_state"].as_array().unwrap().is_empty());
}

#[tokio::test]
async fn robot_state_is_the_home_pose() {
    let _machine = wismo_tests::shared();
    let world = get("/api/world").await.json();
    let state = get("/api/robot/state").await.json();
    let home = world["robot"]["home_rad"].as_array().unwrap();
    let joints = state["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 6);
    for (j, h) in joints.iter().zip(home) {
        assert_eq!(&j["position_rad"], h);
    }
    assert_eq!(state["branch"], world["robot"]["branch_in_use"]);
    let width = state["gripper_width_m"].as_f64().unwrap();
    assert_eq!(
        width,
        world["robot"]["gripper_max_width_m"].as_f64().unwrap()
    );
    // The TCP is above the floor and within reach (upper arm 0.50 m + forearm 0.73 m + tool
    // 0.25 m, on a pedestal).
    let tcp = state["tcp"]["position_m"].as_array().unwrap();
    let z = tcp[2].as_f64().unwrap();
    assert!(z > 0.0 && z < 3.0, "tcp z = {z}");
    let q = state["tcp"]["orientation_xyzw"].as_array().unwrap();
    let norm: f64 = q.iter().map(|c| c.as_f64().unwrap().powi(2)).sum();
    assert!((norm - 1.0).abs() < 1e-9);
}

#[tokio::test]
async fn unknown_api_path_is_a_json_404() {
    let _machine = wismo_tests::shared();
    let reply = get("/api/no/such/thing").await;
    assert_eq!(reply.status, StatusCode::NOT_FOUND);
    assert!(reply.content_type.starts_with("application/json"));
    assert_eq!(reply.json()["error"], "no API endpoint /api/no/such/thing");
}

#[tokio::test]
async fn wrong_method_is_a_json_405() {
    let _machine = wismo_tests::shared();
    let reply = call("POST", "/api/world").await;
    assert_eq!(reply.status, StatusCode::METHOD_NOT_ALLOWED);
    assert!(reply.json()["error"].as_str().unwrap().contains("POST"));
}

#[tokio::test]
async fn serves_the_page_from_web() {
    let _machine = wismo_tests::shared();
    let reply = get("/").await;
    assert_eq!(reply.status, StatusCode::OK);
    assert!(reply.content_type.starts_with("text/html"));
    assert!(reply.text().contains("WISMO"));
    let js = get("/app.js").await;
    assert_eq!(js.status, StatusCode::OK);
    assert!(
        js.content_type.contains("javascript"),
        "{}",
        js.content_type
    );
}

#[tokio::test]
async fn static_serving_cannot_escape_web() {
    let _machine = wismo_tests::shared();
    for uri in [
        "/../Cargo.toml",
        "/%2e%2e/Cargo.toml",
        "/..%2fCargo.toml",
        "/%2e%2e%2fCargo.toml",
        "/web/../../Cargo.toml",
        "//etc/passwd",
        "/%2Fetc%2Fpasswd",
    ] {
        let reply = get(uri).await;
        assert!(
            reply.status.is_client_error(),
            "{uri} answered {} with {}",
            reply.status,
            reply.text()
        );
        assert!(
            !reply.text().contains("[workspace]"),
            "{uri} leaked Cargo.toml"
        );
        assert!(!reply.text().contains("root:"), "{uri} leaked /etc/passwd");
    }
}

#[tokio::test]
async fn serves_the_embedded_viewer() {
    let _machine = wismo_tests::shared();
    let wasm = get("/viewer/re_viewer_bg.wasm").await;
    assert_eq!(wasm.status, StatusCode::OK);
    assert_eq!(wasm.content_type, "application/wasm");
    assert_eq!(&wasm.body[..4], b"\0asm");
    let index = get("/viewer/").await;
    assert_eq!(index.status, StatusCode::OK);
    assert!(index.text().contains("re_viewer.js"));
    let missing = get("/viewer/nope.js").await;
    assert_eq!(missing.status, StatusCode::NOT_FOUND);
    assert!(
        missing.json()["error"]
            .as_str()
            .unwrap()
            .contains("nope.js")
    );
}

#[tokio::test]
async fn viz_without_a_live_stream_has_no_viewer_url() {
    let _machine = wismo_tests::shared();
    let viz = get("/api/viz").await.json();
    assert_eq!(viz["session"], "session-test");
    assert!(viz["viewer_url"].is_null());
    assert_eq!(viz["rerun_version"], "0.36.3");
}
