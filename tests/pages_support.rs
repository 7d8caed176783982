//! Shared by the rules and recordings page tests (`pages.rs`, `pages_browser.rs`): a small

// Each test crate that includes this module uses part of it.
#![allow(dead_code)]
//! blocking HTTP client, waiting for a plan session, and teaching `put, probe_1, freezer` over
//! REST with the answers the hand-written rules would give.

use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// An HTTP answer.
pub struct Answer {
    pub status: u16,
    pub content_type: String,
    pub body: Vec<u8>,
}

impl Answer {
    /// The body as JSON (panics with the body if it is not).
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}), status {}: {}",
                self.status,
                String::from_utf8_lossy(&self.body)
            )
        })
    }
}

/// One request to the server at `base` (`http://127.0.0.1:PORT/`); `path` is sent as given, so
/// encoded traversals reach the server unchanged.
pub fn request(base: &str, method: &str, path: &str, content_type: &str, body: &str) -> Answer {
    let host = base
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_owned();
    let mut stream = TcpStream::connect(&host).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(300)))
        .unwrap();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: {content_type}\r\n{}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        wismo_tests::auth_line(),
        body.len()
    );
    stream.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    stream.read_to_end(&mut out).unwrap();
    let split = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("HTTP header end");
    let head = String::from_utf8_lossy(&out[..split]).into_owned();
    let body = out[split + 4..].to_vec();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("status");
    let header = |name: &str| {
        head.lines()
            .find_map(|l| {
                let (k, v) = l.split_once(':')?;
                k.eq_ignore_ascii_case(name).then(|| v.trim().to_owned())
            })
            .unwrap_or_default()
    };
    assert!(
        !header("transfer-encoding").contains("chunked"),
        "chunked answers are not expected here"
    );
    Answer {
        status,
        content_type: header("content-type"),
        body,
    }
}

/// `GET path` as JSON, asserting 200.
pub fn get_json(base: &str, path: &str) -> Value {
    let a = request(base, "GET", path, "application/json", "");
    let v = a.json();
    assert_eq!(a.status, 200, "GET {path}: {v}");
    v
}

/// `POST path` with a JSON body; status and JSON answer.
pub fn post_json(base: &str, path: &str, body: &Value) -> (u16, Value) {
    let a = request(base, "POST", path, "application/json", &body.to_string());
    (a.status, a.json())
}

/// Runs the text plan `plan` as a plan session and waits until it is no longer running.
pub fn run_plan(base: &str, plan: &str) -> Value {
    let a = request(base, "POST", "/api/plans", "text/plain", plan);
    let created = a.json();
    assert_eq!(a.status, 201, "{created}");
    let id = created["session"].as_u64().unwrap();
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let v = get_json(base, &format!("/api/sessions/{id}"));
        if !matches!(v["state"].as_str(), Some("running" | "paused")) {
            return v;
        }
        assert!(Instant::now() < deadline, "plan session did not end: {v}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

const ADA: &str = "ada";

fn position(kind: &str, of: &str, offset_m: [f64; 3]) -> Value {
    json!({ "position": { "kind": kind, "of": of, "offset_m": offset_m } })
}

/// What the hand-written rules (`pick.rules`, `place.rules`) do in symbolic state `st` for
/// `put, g, t`: the action and its parameters on the wire.
fn oracle(st: &Value, g: &str, t: &str) -> (&'static str, Vec<Value>) {
    let s = |k: &str| st[k].as_str().unwrap_or_default().to_owned();
    let (at, hold, gs) = (s("robot.at"), s("gripper.holding"), s("gripper.state"));
    let target = |v: Value| json!({ "name": "target", "value": v });
    let number = |n: &str, x: f64| json!({ "name": n, "value": { "number": x } });
    if hold == "none" {
        if at == format!("place({t})") {
            return (
                "fine_motion",
                vec![target(position("pre", "target", [0.0; 3]))],
            );
        }
        if at != format!("pre({g})") && at != format!("grip({g})") {
            return (
                "gross_motion",
                vec![target(position("pre", "gripped", [0.0; 3]))],
            );
        }
        if at == format!("pre({g})") && gs == "closed" {
            return ("open_gripper", vec![]);
        }
        if at == format!("pre({g})") {
            return (
                "fine_motion",
                vec![
                    target(position("grip", "gripped", [0.0; 3])),
                    number("force_limit_n", 10.0),
                ],
            );
        }
        if at == format!("grip({g})") && gs == "open" {
            return (
                "grip",
                vec![json!({ "name": "force_n", "value": { "attribute": {
                    "of": "gripped", "attribute": "grip_force_n" } } })],
            );
        }
    } else if hold == g {
        if at == format!("grip({g})") {
            return (
                "fine_motion",
                vec![target(position("pre", "gripped", [0.0; 3]))],
            );
        }
        if at == format!("pre({t})") {
            return (
                "fine_motion",
                vec![
                    target(position("place", "target", [0.0, 0.0, -0.03])),
                    number("force_limit_n", 15.0),
                ],
            );
        }
        if at == format!("place({t})") {
            return ("open_gripper", vec![]);
        }
        return (
            "gross_motion",
            vec![target(position("pre", "target", [0.0; 3]))],
        );
    }
    panic!("no hand-written answer in state {st}");
}

/// Teaches `put, probe_1, freezer` over REST (every question answered as the hand-written
/// rules would, every proposal accepted) and returns the final snapshot.
pub fn teach_put(base: &str) -> Value {
    let (status, mut snap) = post_json(
        base,
        "/api/teach",
        &json!({ "operations": [{ "operator": "put", "gripped": "probe_1", "target": "freezer" }],
                 "operator": ADA }),
    );
    assert_eq!(status, 201, "{snap}");
    let id = snap["session"].as_u64().unwrap();
    let cmd = |name: &str, extra: Value| -> (u16, Value) {
        let mut body = json!({ "operator": ADA });
        if let (Some(b), Some(e)) = (body.as_object_mut(), extra.as_object()) {
            b.extend(e.clone());
        }
        post_json(base, &format!("/api/teach/{id}/{name}"), &body)
    };
    let must = |name: &str, (status, v): (u16, Value)| {
        assert_eq!(status, 200, "{name}: {v}");
    };
    let deadline = Instant::now() + Duration::from_secs(300);
    while Instant::now() < deadline {
        // The session may go on by itself after an answer: act on what it says now.
        snap = get_json(base, &format!("/api/teach/{id}"));
        match snap["state"].as_str().unwrap() {
            "completed" => return snap,
            "running" => std::thread::sleep(Duration::from_millis(50)),
            "paused" => {
                let (status, v) = cmd("run", json!({}));
                // Refused only when the session has moved on meanwhile.
                assert!(status == 200 || status == 409, "run: {v}");
            }
            "needs_instruction" => {
                let (action, params) = oracle(&snap["symbolic_state"], "probe_1", "freezer");
                must(
                    "choose",
                    cmd("choose", json!({ "action": action, "params": params })),
                );
                must("confirm", cmd("confirm", json!({ "corrections": [] })));
            }
            "reviewing" => must("accept", cmd("accept", json!({}))),
            other => panic!("unexpected teaching state {other}: {snap}"),
        }
    }
    panic!("teaching did not complete: {snap}");
}

/// Runs instruction session `id` until it stops; returns the snapshot then (`completed`, or
/// wherever it asks or fails).
pub fn run_teach(base: &str, id: u64) -> Value {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let snap = get_json(base, &format!("/api/teach/{id}"));
        match snap["state"].as_str().unwrap() {
            "running" => std::thread::sleep(Duration::from_millis(50)),
            "paused" => {
                let (status, v) = post_json(
                    base,
                    &format!("/api/teach/{id}/run"),
                    &json!({ "operator": ADA }),
                );
                assert!(status == 200 || status == 409, "run: {v}");
            }
            _ => return snap,
        }
        assert!(
            Instant::now() < deadline,
            "session {id} did not stop: {snap}"
        );
    }
}
