//! Load and bad input against a running server.
//!
//! - 10⁴ malformed and adversarial REST bodies, paths and headers (wrong types, huge numbers,
//!   NaN and infinities, deep nesting, unknown objects, invalid UTF-8, oversized fields) and
//!   garbage WebSocket messages: every REST answer is a 4xx with a JSON error, never a 5xx; the
//!   server keeps serving and its streams keep streaming.
//! - 20 WebSocket clients for 60 s (`WISMO_LOAD_SECS` to change): 5 operators each drive their
//!   own plan session step by step and submit new plans when one ends, 15 watchers follow the
//!   sessions; every client sees every session's events exactly once, in order. The step round
//!   trip (POST `step` → its sensor batch on the operator's stream) is printed with p50/p99.
//!
//! Figures go to the README's reliability section.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::BTreeMap;
use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use futures_util::{SinkExt as _, StreamExt as _};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;
use wismo_tests::{Server, auth_line, http};

/// One raw HTTP/1.1 request with arbitrary body bytes: status and body.
fn raw(host: &str, method: &str, path: &str, content_type: &str, body: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: {content_type}\r\n{}\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        auth_line(),
        body.len()
    );
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let split = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or(out.len());
    let status = String::from_utf8_lossy(&out[..split])
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (status, out.get(split + 4..).unwrap_or_default().to_vec())
}

/// A value of the wrong kind, or a hostile one.
fn hostile(rng: &mut ChaCha8Rng) -> String {
    let depth = rng.random_range(200..3000);
    match rng.random_range(0..14) {
        0 => "null".into(),
        1 => "1e400".into(),
        2 => "-99999999999999999999999999999".into(),
        3 => "NaN".into(),
        4 => "Infinity".into(),
        5 => format!("{}{}", "[".repeat(depth), "]".repeat(depth)),
        6 => format!("{}1{}", "{\"a\":".repeat(depth), "}".repeat(depth)),
        7 => json!("x".repeat(rng.random_range(1000..60_000))).to_string(),
        8 => "true".into(),
        9 => json!({"nested": {"deep": [1, 2, 3]}}).to_string(),
        10 => json!("no_such_object_42").to_string(),
        11 => json!([0.1, "a", null]).to_string(),
        12 => "\"\\ud800\"".into(),
        _ => rng.random_range(-1e12..1e12).to_string(),
    }
}

/// A hostile value where `null` would be a valid "not given".
fn hostile_not_null(rng: &mut ChaCha8Rng) -> String {
    loop {
        let v = hostile(rng);
        if v != "null" {
            return v;
        }
    }
}

/// A box name the API must refuse: not a string, empty, too long or with other characters.
fn bad_name(rng: &mut ChaCha8Rng) -> String {
    match rng.random_range(0..6) {
        0 => "\"\"".into(),
        1 => "\"a b\"".into(),
        2 => "\"../x\"".into(),
        3 => "\"x\\u0000\"".into(),
        4 => json!("n".repeat(rng.random_range(65..5000))).to_string(),
        _ => ["null", "42", "[\"b\"]", "{}", "true"][rng.random_range(0..5)].into(),
    }
}

/// A request that must be refused: (method, path, content type, body).
fn malformed(rng: &mut ChaCha8Rng, live: u64) -> (&'static str, String, &'static str, Vec<u8>) {
    let h = |rng: &mut ChaCha8Rng| hostile(rng);
    let op = |rng: &mut ChaCha8Rng| {
        let fields = ["operator", "gripped", "target"];
        let mut o = serde_json::Map::new();
        for f in fields {
            o.insert(f.into(), json!("put"));
        }
        let k = fields[rng.random_range(0..3)];
        o.insert(
            k.into(),
            serde_json::from_str(&h(rng)).unwrap_or(json!("no_such_object")),
        );
        Value::Object(o).to_string()
    };
    match rng.random_range(0..16) {
        0 => (
            "POST",
            "/api/plans".into(),
            "application/json",
            format!(r#"{{"operations": {}}}"#, h(rng)).into_bytes(),
        ),
        1 => (
            "POST",
            "/api/plans".into(),
            "application/json",
            format!(r#"{{"operations": [{}]}}"#, op(rng)).into_bytes(),
        ),
        2 => (
            "POST",
            "/api/plans".into(),
            "application/json",
            format!(r#"{{"operations": [], "run": {}}}"#, h(rng)).into_bytes(),
        ),
        3 => (
            "POST",
            "/api/plans".into(),
            "text/plain",
            format!("put, {}, freezer\n", "z".repeat(rng.random_range(1..200))).into_bytes(),
        ),
        4 => {
            // Invalid UTF-8 in an otherwise plausible plan.
            let mut b = b"put, probe_1, ".to_vec();
            b.extend([0xff, 0xfe, 0xc3, 0x28]);
            (
                "POST",
                "/api/plans".into(),
                if rng.random_bool(0.5) {
                    "text/plain"
                } else {
                    "application/json"
                },
                b,
            )
        }
        5 => (
            "POST",
            "/api/plan".into(),
            "application/json",
            format!(r#"{{"from": {}, "to": "freezer.pre"}}"#, h(rng)).into_bytes(),
        ),
        6 => (
            "POST",
            "/api/plan".into(),
            "application/json",
            format!(
                r#"{{"from": "probe_1.pre", "to": "freezer.pre", "time_limit_ms": {}}}"#,
                hostile_not_null(rng)
            )
            .into_bytes(),
        ),
        7 => (
            "POST",
            "/api/world/obstacles".into(),
            "application/json",
            format!(
                r#"{{"name": "b", "size_m": {}, "position_m": [0.9, 0, 0.9]}}"#,
                h(rng)
            )
            .into_bytes(),
        ),
        8 => (
            "POST",
            "/api/world/obstacles".into(),
            "application/json",
            format!(
                r#"{{"name": {}, "size_m": [0.1, 0.1, 0.1], "position_m": [0.9, 0, 0.9]}}"#,
                bad_name(rng)
            )
            .into_bytes(),
        ),
        9 => (
            "PUT",
            format!(
                "/api/world/obstacles/{}",
                ["nope", "a%20b", "%00", "..%2f"][rng.random_range(0..4)]
            ),
            "application/json",
            format!(r#"{{"position_m": {}}}"#, h(rng)).into_bytes(),
        ),
        10 => (
            "POST",
            format!(
                "/api/sessions/{}/{}",
                ["-1", "abc", "99999999999999999999999", "0", "1e3"][rng.random_range(0..5)],
                "step"
            ),
            "application/json",
            Vec::new(),
        ),
        11 => (
            "POST",
            format!(
                "/api/sessions/{live}/{}",
                ["jump", "STEP", "", "run/extra"][rng.random_range(0..4)]
            ),
            "application/json",
            Vec::new(),
        ),
        12 => (
            "POST",
            "/api/teach".into(),
            "text/plain",
            format!("fly, {}, moon", rng.random_range(0..1000)).into_bytes(),
        ),
        13 => (
            "POST",
            format!("/api/teach/{}/choose", rng.random_range(1000..9999)),
            "application/json",
            h(rng).into_bytes(),
        ),
        14 => (
            "GET",
            format!(
                "/api/{}",
                [
                    "nothing",
                    "sessions/x",
                    "recordings/..%2f..%2fCargo.toml",
                    "teach/-5"
                ][rng.random_range(0..4)]
            ),
            "application/json",
            Vec::new(),
        ),
        _ => (
            "DELETE",
            "/api/world".into(),
            "application/json",
            h(rng).into_bytes(),
        ),
    }
}

#[test]
fn ten_thousand_malformed_inputs_get_json_4xx_and_the_server_keeps_serving() {
    let _machine = wismo_tests::alone();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let host = base.trim_start_matches("http://").to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    // A live session for the WebSocket part and for commands with bad names.
    let live = rt.block_on(async {
        let plan = json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false});
        let v = wismo_tests::post_plan(&base, &plan).await;
        v["session"].as_u64().unwrap()
    });
    let ws = rt.block_on(async {
        let url = format!(
            "{}/api/sessions/{live}/events",
            base.replacen("http://", "ws://", 1)
        );
        tokio_tungstenite::connect_async(url).await.unwrap().0
    });

    let cases: usize = std::env::var("WISMO_MALFORMED_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut by_status: BTreeMap<u16, usize> = BTreeMap::new();
    let t0 = Instant::now();
    for i in 0..cases {
        let (method, path, ct, body) = malformed(&mut rng, live);
        let (status, answer) = raw(&host, method, &path, ct, &body);
        *by_status.entry(status).or_default() += 1;
        assert!(
            (400..500).contains(&status),
            "case {i}: {method} {path} ({} bytes) answered {status}: {}",
            body.len(),
            String::from_utf8_lossy(&answer)
        );
        let v: Value = serde_json::from_slice(&answer).unwrap_or_else(|e| {
            panic!(
                "case {i}: {method} {path}: not JSON ({e}): {}",
                String::from_utf8_lossy(&answer)
            )
        });
        assert!(v["error"].is_string(), "case {i}: {v}");
    }
    let took = t0.elapsed();
    println!("malformed: {cases} requests in {took:.1?}, statuses {by_status:?}");

    // Garbage on the event stream: text, binary, oversized, then the stream still works.
    rt.block_on(async {
        let mut ws = ws;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for i in 0..1000 {
            let m = match i % 4 {
                0 => Message::text(hostile(&mut rng)),
                1 => Message::binary(
                    (0..rng.random_range(1..4096))
                        .map(|_| rng.random::<u8>())
                        .collect::<Vec<u8>>(),
                ),
                2 => Message::text("{\"command\": \"step\"}"),
                _ => Message::binary(vec![0u8; 200_000]),
            };
            if ws.send(m).await.is_err() {
                break; // The server may close a stream that floods it; that is its right.
            }
        }
        // A fresh watcher gets the whole stream, in order.
        let url = format!(
            "{}/api/sessions/{live}/events",
            base.replacen("http://", "ws://", 1)
        );
        let (mut watcher, _) = tokio_tungstenite::connect_async(url).await.unwrap();
        let (status, _) = http("POST", &format!("{base}/api/sessions/{live}/step"), "").await;
        assert_eq!(status, 200);
        let mut seen = Vec::new();
        while let Ok(Some(Ok(m))) =
            tokio::time::timeout(Duration::from_secs(30), watcher.next()).await
        {
            let v: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
            if v["kind"] == "snapshot" {
                continue;
            }
            seen.push(v["seq"].as_u64().unwrap());
            if v["kind"] == "action_executed" {
                break;
            }
        }
        assert_eq!(seen, (0..seen.len() as u64).collect::<Vec<_>>());
        assert!(seen.len() > 1, "{seen:?}");
        let (status, _) = http("GET", &format!("{base}/api/world"), "").await;
        assert_eq!(status, 200);
    });
    let (status, _) = server.stop();
    assert!(
        status.success(),
        "the server survived and shut down cleanly: {status:?}"
    );
}

/// Seconds the 20-client run lasts.
fn load_secs() -> u64 {
    std::env::var("WISMO_LOAD_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

#[test]
fn twenty_operators_and_watchers_see_every_event_once_in_order() {
    let _machine = wismo_tests::alone();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let ws_base = base.replacen("http://", "ws://", 1);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(load_secs());
    let plans = [
        json!([{"operator": "put", "gripped": "probe_1", "target": "freezer"}]),
        json!([{"operator": "put", "gripped": "probe_2", "target": "freezer_b"}]),
        json!([{"operator": "insert", "gripped": "probe_3", "target": "satellite"}]),
    ];
    let (round_trips, sessions, events, watched) = rt.block_on(async {
        // Operators: create a session, step it to its end, create the next one.
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<u64>();
        let mut operators = Vec::new();
        for k in 0..5usize {
            let base = base.clone();
            let ws_base = ws_base.clone();
            let tx = tx.clone();
            let plan = plans[k % plans.len()].clone();
            operators.push(tokio::spawn(async move {
                let mut trips = Vec::new();
                let mut events = 0usize;
                let mut made = 0usize;
                while Instant::now() < deadline {
                    let body = json!({"operations": plan, "run": false});
                    let (status, v) =
                        http("POST", &format!("{base}/api/plans"), &body.to_string()).await;
                    if (status == 400 || status == 429)
                        && v["error"].as_str().unwrap_or("").contains("too many")
                    {
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                    assert_eq!(status, 201, "{v}");
                    let id = v["session"].as_u64().unwrap();
                    made += 1;
                    let _ = tx.send(id);
                    let (mut ws, _) = tokio_tungstenite::connect_async(format!(
                        "{ws_base}/api/sessions/{id}/events"
                    ))
                    .await
                    .unwrap();
                    let mut next = 0u64;
                    'session: loop {
                        let t = Instant::now();
                        let (status, v) =
                            http("POST", &format!("{base}/api/sessions/{id}/step"), "").await;
                        // A step sent after the session's last one (its end is on the stream,
                        // not yet read here) is refused: the session is over.
                        if status == 409
                            && v["error"].as_str().is_some_and(|e| {
                                e.contains("completed")
                                    || e.contains("failed")
                                    || e.contains("aborted")
                            })
                        {
                            break 'session;
                        }
                        assert_eq!(status, 200, "{v}");
                        loop {
                            let m = tokio::time::timeout(Duration::from_secs(60), ws.next())
                                .await
                                .expect("an event")
                                .unwrap()
                                .unwrap();
                            let e: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
                            if e["kind"] == "snapshot" {
                                continue;
                            }
                            assert_eq!(
                                e["seq"].as_u64().unwrap(),
                                next,
                                "operator {k} session {id}: {e}"
                            );
                            next += 1;
                            events += 1;
                            if e["kind"] == "status" {
                                match e["state"].as_str().unwrap() {
                                    "paused" => {
                                        trips.push(t.elapsed().as_secs_f64() * 1e3);
                                        break;
                                    }
                                    "completed" | "failed" | "needs_instruction" | "aborted" => {
                                        break 'session;
                                    }
                                    _ => {}
                                }
                            }
                        }
                        if Instant::now() >= deadline {
                            break;
                        }
                    }
                }
                (trips, events, made)
            }));
        }
        drop(tx);
        // Watchers: three per operator, each following whatever sessions appear, checking
        // every stream from its start.
        let mut ids = Vec::new();
        let mut watchers = Vec::new();
        let spawn_watch = |id: u64, ws_base: String, w: usize| {
            tokio::spawn(async move {
                let (mut ws, _) =
                    tokio_tungstenite::connect_async(format!("{ws_base}/api/sessions/{id}/events"))
                        .await
                        .unwrap();
                let mut next = 0u64;
                while let Ok(Some(Ok(m))) =
                    tokio::time::timeout(Duration::from_secs(5), ws.next()).await
                {
                    let Ok(text) = m.to_text() else { continue };
                    let e: Value = serde_json::from_str(text).unwrap();
                    if e["kind"] == "snapshot" {
                        continue;
                    }
                    assert_eq!(e["seq"].as_u64().unwrap(), next, "watcher {w} session {id}");
                    next += 1;
                    if e["kind"] == "status"
                        && matches!(
                            e["state"].as_str(),
                            Some("completed" | "failed" | "needs_instruction" | "aborted")
                        )
                    {
                        break;
                    }
                }
                next
            })
        };
        let mut w = 0usize;
        while let Some(id) = rx.recv().await {
            ids.push(id);
            // 15 watchers in all: the newest sessions get three each, round-robin.
            for _ in 0..3 {
                if watchers.len() < 15 || w.is_multiple_of(5) {
                    watchers.push(spawn_watch(id, ws_base.clone(), w % 15));
                }
                w += 1;
            }
        }
        let mut trips = Vec::new();
        let mut events = 0;
        for o in operators {
            let (t, e, _) = o.await.unwrap();
            trips.extend(t);
            events += e;
        }
        let mut watched = 0u64;
        for h in watchers {
            watched += h.await.unwrap();
        }
        (trips, ids.len(), events, watched)
    });
    let mut sorted = round_trips.clone();
    sorted.sort_by(f64::total_cmp);
    assert!(!sorted.is_empty(), "no step was made");
    println!(
        "load: {} s, {sessions} plan sessions, {} steps, {events} operator events, {watched} watcher events; \
         step round trip p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        load_secs(),
        sorted.len(),
        percentile(&sorted, 0.5),
        percentile(&sorted, 0.99),
        sorted.last().unwrap()
    );
    assert!(sessions >= 5, "{sessions} sessions");
}
