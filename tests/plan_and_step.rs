//! The server's shared c-space scene and steps driven over the event stream, against the real
//! `wismo` binary (no timing is asserted here; figures are in BENCHMARKS.md).
//!
//! - `POST /api/plan` plans against one scene per server: a box put on the table over REST is
//!   in the next plan (the tool's path avoids the box; the exact check, parry against every obstacle,
//!   finds it free), taking the box away gives the first path back, and the scene is built
//!   once for all of it.
//! - A `step` sent on a session's WebSocket is acknowledged by a numbered `command_started`
//!   event before the action's own events and the `status` that ends it; the sender's `reply`
//!   comes after them; a stream opened without the token cannot drive the arm.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::time::Duration;

use futures_util::{SinkExt as _, StreamExt as _};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest as _;
use wismo_tests::{Server, TEST_TOKEN, http};

fn xyz(v: &Value) -> [f64; 3] {
    std::array::from_fn(|k| v[k].as_f64().unwrap())
}

/// Whether the segment `a`–`b` meets the axis-aligned box `centre ± half` (slab test).
fn segment_meets_box(a: [f64; 3], b: [f64; 3], centre: [f64; 3], half: [f64; 3]) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let d = b[k] - a[k];
        let (lo, hi) = (centre[k] - half[k] - a[k], centre[k] + half[k] - a[k]);
        if d.abs() < 1e-12 {
            if lo > 0.0 || hi < 0.0 {
                return false;
            }
        } else {
            let (s0, s1) = ((lo / d).min(hi / d), (lo / d).max(hi / d));
            t0 = t0.max(s0);
            t1 = t1.min(s1);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// The tool points along a plan's smoothed path: the hand points down through a gross motion,
/// so each is 0.25 m below its wrist centre.
fn tool_path(plan: &Value) -> Vec<[f64; 3]> {
    plan["waypoints_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| {
            let w = xyz(w);
            [w[0], w[1], w[2] - 0.25]
        })
        .collect()
}

fn tool_path_meets(plan: &Value, centre: [f64; 3], half: [f64; 3]) -> bool {
    tool_path(plan)
        .windows(2)
        .any(|s| segment_meets_box(s[0], s[1], centre, half))
}

/// The point at `fraction` of a polyline's length.
fn along(points: &[[f64; 3]], fraction: f64) -> [f64; 3] {
    let len = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (b[k] - a[k]).powi(2)).sum::<f64>().sqrt();
    let total: f64 = points.windows(2).map(|s| len(s[0], s[1])).sum();
    let mut rest = fraction * total;
    for s in points.windows(2) {
        let l = len(s[0], s[1]);
        if rest <= l {
            return std::array::from_fn(|k| s[0][k] + rest / l * (s[1][k] - s[0][k]));
        }
        rest -= l;
    }
    *points.last().unwrap()
}

#[test]
fn plans_use_one_shared_scene_that_follows_the_table() {
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let request = json!({"from": "probe_1.pre", "to": "freezer.pre"}).to_string();
        let (status, nominal) = http("POST", &format!("{base}/api/plan"), &request).await;
        assert_eq!(status, 200, "{nominal}");
        assert_eq!(nominal["scene"]["builds"], 1, "{}", nominal["scene"]);
        assert!(nominal["exact_check"]["collision_free"].as_bool().unwrap());

        // A box around the middle of the tool's path: the hand would pass through it.
        let centre = along(&tool_path(&nominal), 0.5);
        let half = [0.06; 3];
        assert!(tool_path_meets(&nominal, centre, half));
        let drop = json!({"name": "crate_1", "size_m": [0.12, 0.12, 0.12], "position_m": centre});
        let (status, v) = http(
            "POST",
            &format!("{base}/api/world/obstacles"),
            &drop.to_string(),
        )
        .await;
        assert_eq!(status, 201, "{v}");

        let (status, around) = http("POST", &format!("{base}/api/plan"), &request).await;
        assert_eq!(status, 200, "{around}");
        let scene = &around["scene"];
        assert_eq!(scene["builds"], 1, "no request builds a scene: {scene}");
        assert!(
            scene["obstacles"]
                .as_array()
                .unwrap()
                .contains(&json!("table:crate_1")),
            "{scene}"
        );
        assert!(scene["version"].as_u64().unwrap() >= 1, "{scene}");
        assert_ne!(around["cells"], nominal["cells"], "the path changed");
        assert!(
            !tool_path_meets(&around, centre, half),
            "the tool's path avoids the box: {}",
            around["waypoints_m"]
        );
        let exact = &around["exact_check"];
        assert!(exact["collision_free"].as_bool().unwrap(), "{exact}");
        assert!(exact["hits"].as_array().unwrap().is_empty(), "{exact}");

        // Moved out of the way, then taken away: the first path again, still one scene.
        let (status, v) = http(
            "PUT",
            &format!("{base}/api/world/obstacles/crate_1"),
            &json!({"position_m": [-0.9, -0.9, 0.06]}).to_string(),
        )
        .await;
        assert_eq!(status, 200, "{v}");
        let (status, moved) = http("POST", &format!("{base}/api/plan"), &request).await;
        assert_eq!(status, 200, "{moved}");
        assert_eq!(moved["cells"], nominal["cells"]);
        let (status, _) = http("DELETE", &format!("{base}/api/world/obstacles/crate_1"), "").await;
        assert_eq!(status, 204);
        let (status, again) = http("POST", &format!("{base}/api/plan"), &request).await;
        assert_eq!(status, 200, "{again}");
        assert_eq!(again["cells"], nominal["cells"]);
        assert_eq!(again["trajectory"]["q_rad"], nominal["trajectory"]["q_rad"]);
        assert_eq!(again["scene"]["builds"], 1);
        assert!(
            !again["scene"]["obstacles"]
                .as_array()
                .unwrap()
                .contains(&json!("table:crate_1"))
        );
        // Another gripper opening is checked with that opening, on the same scene.
        let narrow = json!({"from": "probe_1.pre", "to": "freezer.pre", "gripper_width_m": 0.0});
        let (status, v) = http("POST", &format!("{base}/api/plan"), &narrow.to_string()).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["cells"], nominal["cells"]);
        assert_eq!(v["scene"]["builds"], 1);
    });
}

/// The numbered events and the replies a client reads until `until` holds for a message.
async fn read_until<S>(ws: &mut S, until: impl Fn(&Value) -> bool) -> Vec<Value>
where
    S: futures_util::Stream<Item = Result<Message, tokio_tungstenite::tungstenite::Error>> + Unpin,
{
    let mut out = Vec::new();
    loop {
        let m = tokio::time::timeout(Duration::from_secs(60), ws.next())
            .await
            .expect("a message within 60 s")
            .expect("the stream is open")
            .expect("a message");
        let Ok(text) = m.to_text() else { continue };
        let v: Value = serde_json::from_str(text).unwrap();
        if v["kind"] == "snapshot" {
            continue;
        }
        let done = until(&v);
        out.push(v);
        if done {
            return out;
        }
    }
}

#[test]
fn a_step_on_the_stream_is_acknowledged_before_its_action_ends() {
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let ws_base = base.replacen("http://", "ws://", 1);
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let plan = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
        let (status, v) = http("POST", &format!("{base}/api/plans"), &plan.to_string()).await;
        assert_eq!(status, 201, "{v}");
        let id = v["session"].as_u64().unwrap();
        let url = format!("{ws_base}/api/sessions/{id}/events");

        // Without the token the stream watches but does not drive.
        let (mut watcher, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        watcher
            .send(Message::text(json!({"command": "step", "request": "w1"}).to_string()))
            .await
            .unwrap();
        let seen = read_until(&mut watcher, |v| v["kind"] == "reply").await;
        let reply = seen.last().unwrap();
        assert_eq!(reply["ok"], false, "{reply}");
        assert_eq!(reply["status"], 401, "{reply}");
        assert_eq!(reply["request"], "w1");
        assert!(seen.iter().all(|v| v["kind"] != "command_started"), "{seen:?}");

        let mut req = url.as_str().into_client_request().unwrap();
        req.headers_mut().insert(
            "Authorization",
            format!("Bearer {TEST_TOKEN}").parse().unwrap(),
        );
        let (mut operator, _) = tokio_tungstenite::connect_async(req).await.unwrap();
        for k in 0..3 {
            let tag = format!("s{k}");
            operator
                .send(Message::text(
                    json!({"command": "step", "request": tag, "operator": "ann"}).to_string(),
                ))
                .await
                .unwrap();
            let got = read_until(&mut operator, |v| v["kind"] == "reply").await;
            let reply = got.last().unwrap();
            assert_eq!(reply["ok"], true, "{reply}");
            assert_eq!(reply["request"], tag.as_str());
            let position = |f: &dyn Fn(&Value) -> bool| got.iter().position(f);
            let ack = position(&|v| v["kind"] == "command_started" && v["request"] == tag.as_str())
                .unwrap_or_else(|| panic!("no acknowledgement: {got:?}"));
            assert_eq!(got[ack]["command"], "step");
            assert_eq!(got[ack]["by"], "ann");
            let executed = position(&|v| v["kind"] == "action_executed")
                .unwrap_or_else(|| panic!("no action: {got:?}"));
            let end = got
                .iter()
                .rposition(|v| v["kind"] == "status" && v["state"] == "paused")
                .unwrap_or_else(|| panic!("no end of the step: {got:?}"));
            assert!(ack < executed && executed < end, "{got:?}");
            assert_eq!(end, got.len() - 2, "the reply follows the end: {got:?}");
        }

        // The watcher's stream holds the same numbered events, each once and in order.
        let (status, doc) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        assert_eq!(status, 200);
        let events = doc["events"].as_array().unwrap();
        let seqs: Vec<u64> = events.iter().map(|e| e["seq"].as_u64().unwrap()).collect();
        assert_eq!(seqs, (0..seqs.len() as u64).collect::<Vec<_>>());
        let acks = events
            .iter()
            .filter(|e| e["kind"] == "command_started")
            .count();
        assert_eq!(acks, 3);
        let last = seqs.len() as u64 - 1;
        let mut watched: Vec<u64> = seen.iter().filter_map(|v| v["seq"].as_u64()).collect();
        if watched.last() != Some(&last) {
            let more = read_until(&mut watcher, |v| v["seq"].as_u64() == Some(last)).await;
            watched.extend(more.iter().filter_map(|v| v["seq"].as_u64()));
        }
        assert_eq!(watched, seqs, "the watcher saw every event once, in order");

        // Refused commands are only a reply: an unknown command, a tag too long.
        operator
            .send(Message::text(json!({"command": "choose"}).to_string()))
            .await
            .unwrap();
        let got = read_until(&mut operator, |v| v["kind"] == "reply").await;
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0]["status"], 400, "{got:?}");
        // Text that is no command ends the stream, as before.
        operator.send(Message::text("step")).await.unwrap();
        let got = read_until(&mut operator, |v| v["error"].is_string()).await;
        assert!(got.last().unwrap()["error"].as_str().unwrap().contains("not a command"));
    });
}
