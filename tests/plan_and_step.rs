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
//! - Commands sent back to back, one of them refused, are each acknowledged once and in the
//!   order they run (the first by the stream as it queues it, the later ones by the session
//!   as it starts them, after the step before has ended); the refused one only gets its reply.
//! - A stepped gross motion reports its progress while it runs: after the acknowledgement and
//!   before the action's end, `progress` events with increasing fraction in (0, 1) and
//!   simulated time, at most one per 0.1 s of simulated time, agreeing with the motion's end in
//!   its sensor batch; every watcher sees the same numbered events as the operator.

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
    let _machine = wismo_tests::shared();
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

/// A client of the event stream at `url` that may drive the session (its upgrade carries the
/// access token).
async fn driving_stream(
    url: &str,
) -> tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>> {
    let mut req = url.into_client_request().unwrap();
    req.headers_mut().insert(
        "Authorization",
        format!("Bearer {TEST_TOKEN}").parse().unwrap(),
    );
    tokio_tungstenite::connect_async(req).await.unwrap().0
}

/// A plan session `put, probe_1, freezer` that waits for `step` or `run`: its number and the
/// URL of its event stream.
async fn waiting_put(base: &str) -> (u64, String) {
    let plan = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
    let v = wismo_tests::post_plan(base, &plan).await;
    let id = v["session"].as_u64().unwrap();
    let ws_base = base.replacen("http://", "ws://", 1);
    (id, format!("{ws_base}/api/sessions/{id}/events"))
}

#[test]
fn a_step_on_the_stream_is_acknowledged_before_its_action_ends() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (id, url) = waiting_put(&base).await;

        // Without the token the stream watches but does not drive.
        let (mut watcher, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        watcher
            .send(Message::text(
                json!({"command": "step", "request": "w1"}).to_string(),
            ))
            .await
            .unwrap();
        let seen = read_until(&mut watcher, |v| v["kind"] == "reply").await;
        let reply = seen.last().unwrap();
        assert_eq!(reply["ok"], false, "{reply}");
        assert_eq!(reply["status"], 401, "{reply}");
        assert_eq!(reply["request"], "w1");
        assert!(
            seen.iter().all(|v| v["kind"] != "command_started"),
            "{seen:?}"
        );

        let mut operator = driving_stream(&url).await;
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
        assert!(
            got.last().unwrap()["error"]
                .as_str()
                .unwrap()
                .contains("not a command")
        );
    });
}

#[test]
fn steps_sent_back_to_back_are_acknowledged_once_each_in_the_order_they_run() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        // ann controls the session from the start.
        let plan = json!({
            "operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}],
            "run": false,
            "operator": "ann",
        });
        let v = wismo_tests::post_plan(&base, &plan).await;
        let id = v["session"].as_u64().unwrap();
        let url = format!(
            "{}/api/sessions/{id}/events",
            base.replacen("http://", "ws://", 1)
        );
        let mut ws = driving_stream(&url).await;
        // Everything the session published before: its first events.
        let (status, doc) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        assert_eq!(status, 200);
        let before = doc["events"].as_array().unwrap().len();
        // Four commands at once: bob does not control the session.
        let sent = [("b0", "ann"), ("b1", "bob"), ("b2", "ann"), ("b3", "ann")];
        for (tag, op) in sent {
            ws.send(Message::text(
                json!({"command": "step", "request": tag, "operator": op}).to_string(),
            ))
            .await
            .unwrap();
        }
        let mut got = Vec::new();
        let mut replies = 0;
        while replies < sent.len() {
            let more = read_until(&mut ws, |v| v["kind"] == "reply").await;
            replies += 1;
            got.extend(more);
        }
        let reply = |tag: &str| {
            got.iter()
                .find(|v| v["kind"] == "reply" && v["request"] == tag)
                .unwrap_or_else(|| panic!("no reply to {tag}: {got:?}"))
        };
        for tag in ["b0", "b2", "b3"] {
            assert_eq!(reply(tag)["ok"], true, "{}", reply(tag));
        }
        assert_eq!(reply("b1")["ok"], false, "{}", reply("b1"));
        assert_eq!(reply("b1")["status"], 409, "{}", reply("b1"));

        // Numbered events: every one once, in order, after the session's first ones.
        let events: Vec<&Value> = got.iter().filter(|v| v["seq"].is_u64()).collect();
        let seqs: Vec<u64> = events.iter().map(|v| v["seq"].as_u64().unwrap()).collect();
        let first = seqs.iter().position(|&s| s == before as u64).unwrap();
        assert_eq!(
            seqs[first..],
            (before as u64..before as u64 + (seqs.len() - first) as u64).collect::<Vec<_>>()[..]
        );
        let acks: Vec<&str> = events
            .iter()
            .filter(|v| v["kind"] == "command_started")
            .map(|v| v["request"].as_str().unwrap())
            .collect();
        assert_eq!(acks, ["b0", "b2", "b3"], "{got:?}");
        // Each step: its acknowledgement, its action, its end, then the next acknowledgement.
        let at = |f: &dyn Fn(&Value) -> bool, from: usize| {
            events[from..]
                .iter()
                .position(|v| f(v))
                .map(|i| i + from)
                .unwrap_or_else(|| panic!("missing after {from}: {got:?}"))
        };
        let mut from = first;
        for tag in ["b0", "b2", "b3"] {
            let ack = at(
                &|v| v["kind"] == "command_started" && v["request"] == tag,
                from,
            );
            assert_eq!(events[ack]["by"], "ann");
            let executed = at(&|v| v["kind"] == "action_executed", ack);
            let end = at(
                &|v| v["kind"] == "status" && v["state"] == "paused",
                executed,
            );
            from = end + 1;
        }
        // The session holds the same events, and did three actions.
        let (_, doc) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        assert_eq!(doc["actions"], 3, "{}", doc["actions"]);
        let all = doc["events"].as_array().unwrap();
        let kept: Vec<u64> = all[before..]
            .iter()
            .map(|e| e["seq"].as_u64().unwrap())
            .collect();
        assert_eq!(kept, seqs[first..]);
    });
}

/// Simulated time between two `progress` events of one action at least, seconds (the server's
/// `PROGRESS_PERIOD_S`).
const PROGRESS_PERIOD_S: f64 = 0.1;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (b[k] - a[k]).powi(2)).sum::<f64>().sqrt()
}

/// The numbered events a client reads until the one numbered `last`.
async fn events_until<S>(ws: &mut S, last: u64) -> Vec<Value>
where
    S: futures_util::Stream<Item = Result<Message, tokio_tungstenite::tungstenite::Error>> + Unpin,
{
    read_until(ws, |v| v["seq"].as_u64() == Some(last))
        .await
        .into_iter()
        .filter(|v| v["seq"].is_u64())
        .collect()
}

#[test]
fn a_stepped_gross_motion_reports_its_progress_in_order_to_every_watcher() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (id, url) = waiting_put(&base).await;
        let (mut w1, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let (mut w2, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let mut operator = driving_stream(&url).await;

        // Step until two gross motions have run: the first from home, the second from where
        // the actions before it left the tool.
        let mut gross = 0;
        let mut tool_before: Option<[f64; 3]> = None;
        let mut operator_seen = Vec::new();
        for k in 0..16 {
            let tag = format!("g{k}");
            operator
                .send(Message::text(
                    json!({"command": "step", "request": tag}).to_string(),
                ))
                .await
                .unwrap();
            let got = read_until(&mut operator, |v| v["kind"] == "reply").await;
            assert_eq!(got.last().unwrap()["ok"], true, "{got:?}");
            let got: Vec<Value> = got.into_iter().filter(|v| v["seq"].is_u64()).collect();
            operator_seen.extend(got.iter().cloned());
            let ack = got
                .iter()
                .position(|v| v["kind"] == "command_started" && v["request"] == tag.as_str())
                .unwrap_or_else(|| panic!("no acknowledgement: {got:?}"));
            let executed = got
                .iter()
                .position(|v| v["kind"] == "action_executed")
                .unwrap_or_else(|| panic!("no action: {got:?}"));
            let end = got
                .iter()
                .rposition(|v| v["kind"] == "status")
                .unwrap_or_else(|| panic!("no end of the step: {got:?}"));
            let batch = &got[executed]["batch"];
            let progress: Vec<&Value> = got.iter().filter(|v| v["kind"] == "progress").collect();
            // Every progress event lies between the acknowledgement and the action's end.
            for p in &progress {
                let at = got.iter().position(|v| v["seq"] == p["seq"]).unwrap();
                assert!(ack < at && at < executed && executed < end, "{got:?}");
            }
            let is_gross = batch["action"] == "gross_motion" && batch["state"] == "completed";
            if !is_gross {
                tool_before = Some(xyz(&batch["tool"]["position_m"]));
                continue;
            }
            gross += 1;
            assert!(
                !progress.is_empty(),
                "a gross motion reports progress: {got:?}"
            );
            let index = progress[0]["action_index"].as_u64().unwrap();
            let total_s = progress[0]["total_s"].as_f64().unwrap();
            assert!(total_s > 0.0, "{}", progress[0]);
            assert!(progress[0]["branch"].is_string(), "{}", progress[0]);
            let started_s = progress[0]["time_s"].as_f64().unwrap()
                - progress[0]["elapsed_s"].as_f64().unwrap();
            for (i, p) in progress.iter().enumerate() {
                assert_eq!(p["action"], "gross_motion", "{p}");
                assert_eq!(p["action_index"].as_u64(), Some(index), "{p}");
                assert_eq!(p["replans"], 0, "{p}");
                let fraction = p["fraction"].as_f64().unwrap();
                assert!(fraction > 0.0 && fraction < 1.0, "{p}");
                // No replan: the planned duration holds throughout.
                assert!(
                    (p["total_s"].as_f64().unwrap() - total_s).abs() < 1e-9,
                    "{p}"
                );
                let elapsed = p["elapsed_s"].as_f64().unwrap();
                assert!((fraction * total_s - elapsed).abs() < 1e-9, "{p}");
                assert!(
                    (p["time_s"].as_f64().unwrap() - elapsed - started_s).abs() < 1e-9,
                    "{p}"
                );
                if i > 0 {
                    let q = progress[i - 1];
                    assert!(fraction > q["fraction"].as_f64().unwrap(), "{q} then {p}");
                    let dt = p["time_s"].as_f64().unwrap() - q["time_s"].as_f64().unwrap();
                    assert!(dt >= PROGRESS_PERIOD_S - 1e-6, "throttled: {q} then {p}");
                    assert!(p["seq"].as_u64().unwrap() > q["seq"].as_u64().unwrap());
                }
            }
            // The throttle: no more than one event per period of simulated time (the first at
            // the motion's first control step), whatever the 100 Hz control rate.
            assert!(
                progress.len() as f64 <= 1.0 + total_s / PROGRESS_PERIOD_S,
                "{} progress events over {total_s} s",
                progress.len()
            );
            // The motion ends where its reports said it would: the batch's end time.
            let end_s = batch["time_s"].as_f64().unwrap();
            assert!((end_s - started_s - total_s).abs() < 1e-6, "{batch}");
            assert!(progress.last().unwrap()["time_s"].as_f64().unwrap() < end_s);
            // The first report is one control step into the motion: the tool has barely left
            // where the action before put it (it starts from rest).
            if let Some(before) = tool_before {
                let first = xyz(&progress[0]["tool_m"]);
                assert!(dist(first, before) < 0.01, "{first:?} vs {before:?}");
            }
            tool_before = Some(xyz(&batch["tool"]["position_m"]));
            if gross == 2 {
                break;
            }
        }
        assert_eq!(gross, 2, "two gross motions stepped");

        // Every watcher saw the same numbered events as the operator and the document, each
        // once and in order, progress included.
        let (status, doc) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        assert_eq!(status, 200);
        let events = doc["events"].as_array().unwrap();
        let last = events.last().unwrap()["seq"].as_u64().unwrap();
        let first = operator_seen[0]["seq"].as_u64().unwrap() as usize;
        assert_eq!(
            &events[first..],
            &operator_seen[..],
            "the operator's stream"
        );
        let seen1 = events_until(&mut w1, last).await;
        let seen2 = events_until(&mut w2, last).await;
        assert_eq!(&seen1, events, "watcher 1");
        assert_eq!(&seen2, events, "watcher 2");
        assert!(events.iter().filter(|e| e["kind"] == "progress").count() >= 2);
        // Progress is derived from the motion, not a record of the instruction log.
        assert!(
            doc["records"]
                .as_array()
                .unwrap()
                .iter()
                .all(|r| !r.to_string().contains("\"progress\"")),
            "{}",
            doc["records"]
        );
    });
}
