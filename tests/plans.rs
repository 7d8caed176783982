//! Plan sessions over REST and WebSocket, and `wismo run` headless.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::time::{Duration, Instant};

use axum::Router;
use axum::body::{Body, to_bytes};
use axum::http::{Request, StatusCode, header};
use serde_json::{Value, json};
use tower::ServiceExt as _;
use wismo_tests::{Server, repo_root, rrd_entities, wismo_bin, wismo_json, wismo_out};

fn app() -> Router {
    wismo_tests::in_process_app(false)
}

async fn call(
    app: &Router,
    method: &str,
    uri: &str,
    content_type: &str,
    body: &str,
) -> (StatusCode, Value) {
    let req = Request::builder()
        .method(method)
        .uri(uri)
        .header(
            header::AUTHORIZATION,
            format!("Bearer {}", wismo_tests::TEST_TOKEN),
        )
        .header(header::CONTENT_TYPE, content_type)
        .body(Body::from(body.to_owned()))
        .unwrap();
    let res = app.clone().oneshot(req).await.unwrap();
    let status = res.status();
    let bytes = to_bytes(res.into_body(), 1 << 24).await.unwrap();
    let v = serde_json::from_slice(&bytes)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&bytes)));
    (status, v)
}

/// `POST /api/plans` of `body`, which must create a session: the answer.
async fn create(app: &Router, body: &Value) -> Value {
    let (status, created) = post(app, "/api/plans", body).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    created
}

/// A `POST` of a JSON body.
async fn post(app: &Router, uri: &str, body: &Value) -> (StatusCode, Value) {
    call(app, "POST", uri, "application/json", &body.to_string()).await
}

/// A request without a body.
async fn bare(app: &Router, method: &str, uri: &str) -> (StatusCode, Value) {
    call(app, method, uri, "application/json", "").await
}

async fn wait_final(app: &Router, id: u64) -> Value {
    let start = Instant::now();
    loop {
        let (status, v) = bare(app, "GET", &format!("/api/sessions/{id}")).await;
        assert_eq!(status, StatusCode::OK);
        let state = v["state"].as_str().unwrap().to_owned();
        if !matches!(state.as_str(), "running" | "paused")
            || start.elapsed() > Duration::from_secs(120)
        {
            return v;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_json_plan_runs_to_completion() {
    let _machine = wismo_tests::shared();
    let app = app();
    let body = json!({"world": "space-lab", "operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]});
    let created = create(&app, &body).await;
    let id = created["session"].as_u64().unwrap();
    let v = wait_final(&app, id).await;
    assert_eq!(v["state"], "completed", "{v}");
    assert_eq!(v["symbolic_state"]["probe_1.location"], "freezer");
    let log = v["events"].as_array().unwrap();
    for kind in [
        "operation_started",
        "rule_fired",
        "action_selected",
        "action_executed",
        "state_changed",
        "goal_reached",
    ] {
        assert!(log.iter().any(|e| e["kind"] == kind), "no {kind} event");
    }
    // Events are numbered without gaps.
    for (i, e) in log.iter().enumerate() {
        assert_eq!(e["seq"].as_u64().unwrap() as usize, i);
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_papers_text_form_is_accepted() {
    let _machine = wismo_tests::shared();
    let app = app();
    let (status, created) = call(
        &app,
        "POST",
        "/api/plans",
        "text/plain",
        "# stow\nput, probe_2, freezer_b\n",
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let v = wait_final(&app, created["session"].as_u64().unwrap()).await;
    assert_eq!(v["state"], "completed", "{v}");
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_plans_are_rejected_with_the_line_and_reason() {
    let _machine = wismo_tests::shared();
    let app = app();
    // (content type, body, status, a part of the JSON error)
    let cases = [
        (
            "text/plain",
            "put, probe_1, freezer\nput probe_2 freezer\n",
            400,
            "line 2: expected `operator, gripped, target`",
        ),
        (
            "text/plain",
            "put, probe_1, freezer\njuggle, probe_1, freezer\n",
            400,
            "plan line 2: unknown operator `juggle`",
        ),
        (
            "application/json",
            r#"{"operations": [{"operator": "put", "gripped": "freezer", "target": "probe_1"}]}"#,
            400,
            "needs a gripped object of class `part`",
        ),
        (
            "application/json",
            r#"{"operations": [{"operator": "put"}]}"#,
            400,
            "missing field `gripped`",
        ),
        (
            "application/json",
            r#"{"world": "moon", "operations": []}"#,
            400,
            "no world named `moon`",
        ),
        (
            "application/json",
            r#"{"operations": []}"#,
            400,
            "the plan has no operations",
        ),
        (
            "application/xml",
            "<plan/>",
            400,
            "unsupported content type",
        ),
    ];
    for (content_type, body, status, error) in cases {
        let (s, v) = call(&app, "POST", "/api/plans", content_type, body).await;
        assert_eq!(s.as_u16(), status, "{body}: {v}");
        assert!(v["error"].as_str().unwrap().contains(error), "{body}: {v}");
    }
    let (s, v) = bare(&app, "GET", "/api/sessions/999").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert_eq!(v["error"], "no session 999");
}

#[tokio::test(flavor = "multi_thread")]
async fn step_pause_and_abort() {
    let _machine = wismo_tests::shared();
    let app = app();
    let body = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
    let (_, created) = post(&app, "/api/plans", &body).await;
    let id = created["session"].as_u64().unwrap();
    assert_eq!(created["state"], "paused");
    let (s, _) = bare(&app, "POST", &format!("/api/sessions/{id}/step")).await;
    assert_eq!(s, StatusCode::OK);
    // One step executes one elementary action and pauses again.
    let start = Instant::now();
    let v = loop {
        let (_, v) = bare(&app, "GET", &format!("/api/sessions/{id}")).await;
        if v["actions"].as_u64() == Some(1) || start.elapsed() > Duration::from_secs(30) {
            break v;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(v["actions"], 1);
    assert_eq!(v["state"], "paused");
    let (s, _) = bare(&app, "POST", &format!("/api/sessions/{id}/abort")).await;
    assert_eq!(s, StatusCode::OK);
    let v = wait_final(&app, id).await;
    assert_eq!(v["state"], "aborted");
    assert!(v["reason"].as_str().unwrap().contains("operation 1"), "{v}");
    let (s, v) = bare(&app, "POST", &format!("/api/sessions/{id}/dance")).await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{v}");
}

#[test]
fn websocket_streams_every_event_in_order() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let http = server.url.trim_end_matches('/').to_owned();
        let client = |path: &str| format!("{http}{path}");
        let body = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
        let created: Value = post_json(&client("/api/plans"), &body.to_string()).await;
        let id = created["session"].as_u64().unwrap();
        let ws_url = format!("{}/api/sessions/{id}/events", http.replacen("http://", "ws://", 1));
        let (mut ws, _) = tokio_tungstenite::connect_async(ws_url).await.expect("websocket");
        let _: Value = post_json(&client(&format!("/api/sessions/{id}/run")), "").await;
        use futures_util::StreamExt as _;
        let mut seqs = Vec::new();
        let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
        loop {
            let msg = tokio::time::timeout_at(deadline, ws.next()).await.expect("events in time").unwrap().unwrap();
            let v: Value = serde_json::from_str(msg.to_text().unwrap()).unwrap();
            if v["kind"] == "snapshot" {
                continue;
            }
            seqs.push(v["seq"].as_u64().unwrap());
            if v["kind"] == "status" && v["state"] == "completed" {
                break;
            }
        }
        let expected: Vec<u64> = (0..seqs.len() as u64).collect();
        assert_eq!(seqs, expected, "no event lost, duplicated or reordered");
    });
}

async fn http_json(method: &str, url: &str, body: &str) -> Value {
    wismo_tests::http(method, url, body).await.1
}

async fn post_json(url: &str, body: &str) -> Value {
    http_json("POST", url, body).await
}

async fn get_json(url: &str) -> Value {
    http_json("GET", url, "").await
}

#[test]
fn wismo_run_executes_plans_headless() {
    let _machine = wismo_tests::shared();
    let v = wismo_json(&["run", "--world", "assembly", "--plan", "peg-in-hole"], 0);
    assert_eq!(v["state"], "completed");
    assert_eq!(v["operations_completed"], 2);

    // The paper-scale assembly: 60 operations over 12 objects, tool handling and screwing.
    let v = wismo_json(
        &[
            "run",
            "--world",
            "paper-assembly",
            "--plan",
            "full-assembly",
        ],
        0,
    );
    assert_eq!(v["state"], "completed");
    assert_eq!(v["operations_completed"], 60);

    // A rule base that knows nothing: the first operation needs instruction, exit code 2.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("empty.rules"),
        "rule noop kind classify\n  when sensor slip == yes\n  then set robot.note = slipped\n",
    )
    .unwrap();
    let plan = dir.path().join("plan.txt");
    std::fs::write(&plan, "put, probe_1, freezer\n").unwrap();
    let (plan_arg, rules_arg) = (plan.display().to_string(), dir.path().display().to_string());
    let v = wismo_json(
        &[
            "run",
            "--world",
            "space-lab",
            "--plan",
            &plan_arg,
            "--rules",
            &rules_arg,
        ],
        2,
    );
    assert_eq!(v["state"], "needs_instruction");
    assert_eq!(v["stopped_at"]["operation"], 1);
    assert_eq!(v["stopped_at"]["gripped"], "probe_1");

    // A plan line that does not parse is rejected before execution.
    std::fs::write(&plan, "put probe_1 freezer\n").unwrap();
    let out = std::process::Command::new(wismo_bin())
        .current_dir(repo_root())
        .args(["run", "--plan"])
        .arg(&plan)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(":1: expected `operator, gripped, target`"),
        "{err}"
    );
}

/// `stow-all` on each shipped arm in its own cell, run from the CLI as an operator would:
/// the MANUTEC r3, the PUMA 560 (lateral shoulder offset) and the KR 6 R900 (shoulder and
/// elbow offsets). Every gross motion reports the kinematic branch it used, and the text report
/// says how the motions divided among branches.
#[test]
fn wismo_run_stows_every_probe_with_every_shipped_arm() {
    let _machine = wismo_tests::shared();
    for world in ["space-lab", "space-lab-puma", "space-lab-kr6"] {
        let v = wismo_json(&["run", "--world", world, "--plan", "stow-all"], 0);
        assert_eq!(v["state"], "completed", "{world}");
        assert_eq!(v["operations_completed"], v["operations"], "{world}");
        let actions = v["report"].as_array().unwrap();
        let gross: Vec<&Value> = actions
            .iter()
            .filter(|a| a["action"]["kind"] == "gross_motion")
            .collect();
        assert!(!gross.is_empty(), "{world}: gross motions in {actions:?}");
        for a in &gross {
            let branches = a["branches"]
                .as_array()
                .unwrap_or_else(|| panic!("{world}: {a}"));
            assert!(!branches.is_empty(), "{world}: {a}");
            for b in branches {
                let name = b.as_str().unwrap();
                assert!(
                    name.split('-').count() == 3
                        && ["front", "back"].iter().any(|p| name.starts_with(p)),
                    "{world}: branch name {name}"
                );
            }
        }
        let stdout = wismo_out(&["run", "--world", world, "--plan", "stow-probe"], 0);
        assert!(
            stdout.contains("gross motions by branch: "),
            "{world}: {stdout}"
        );
    }
}

#[test]
fn a_session_is_recorded_for_the_viewer() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start_in("space-lab", dir.path(), &[]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let http = server.url.trim_end_matches('/').to_owned();
        let body =
            json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]});
        let created: Value = post_json(&format!("{http}/api/plans"), &body.to_string()).await;
        let id = created["session"].as_u64().unwrap();
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let v: Value = get_json(&format!("{http}/api/sessions/{id}")).await;
            if v["state"] == "completed" {
                break;
            }
            assert!(Instant::now() < deadline, "session did not complete: {v}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    let recordings = server.recordings.clone();
    let (status, _recordings_dir) = server.stop();
    assert!(status.success(), "{status:?}");
    let rrd = wismo_tests::find_rrd(&recordings);
    let entities = rrd_entities(&rrd);
    for e in [
        "/world/robot/link2",
        "/world/objects/probe_1",
        "/world/planned_path",
        "/sensors/force_n/z",
        "/sensors/grip_force_n",
        "/log",
        "/robot/gripper_width_m",
    ] {
        assert!(
            entities.contains(e),
            "{e} missing from the recording: {entities:?}"
        );
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn caps_in_a_plan_request_bound_the_cycle() {
    let _machine = wismo_tests::shared();
    let app = app();
    let op = json!([{"operator": "put", "gripped": "probe_1", "target": "freezer"}]);
    // Two actions per operation cannot put a probe away: the cap ends the session, saying so.
    let body = json!({"operations": op, "caps": {"actions_per_operation": 2}});
    let created = create(&app, &body).await;
    let v = wait_final(&app, created["session"].as_u64().unwrap()).await;
    assert_eq!(v["state"], "failed", "{v}");
    assert!(v["reason"].as_str().unwrap().contains('2'), "{v}");
    assert_eq!(v["actions"], 2, "{v}");
    // Out-of-range and unknown caps are refused before anything runs.
    for caps in [
        json!({"actions_per_operation": 0}),
        json!({"firings_per_phase": 1_000_000}),
        json!({"firings_per_phase": -1}),
        json!({"max_time": 5}),
    ] {
        let body = json!({"operations": op, "caps": caps});
        let (status, v) = post(&app, "/api/plans", &body).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{caps}: {v}");
        assert!(v["error"].as_str().unwrap().contains("caps"), "{caps}: {v}");
    }
    // The planner's time limit is bounded too.
    for limit in [json!(0), json!(60_000), json!("soon")] {
        let body = json!({"from": "probe_1.pre", "to": "freezer.pre", "time_limit_ms": limit});
        let (status, v) = post(&app, "/api/plan", &body).await;
        assert!(status.is_client_error(), "{limit}: {status} {v}");
        assert!(v["error"].is_string(), "{v}");
    }
}
