//! What a user of the server feels, measured against the real `wismo serve` binary:
//!
//! 1. `POST /api/plan` end to end (probe_1.pre → freezer.pre in space-lab: search, smoothing,
//!    trajectory, exact check, JSON), p50/p99 with 1 and with 8 concurrent keep-alive clients,
//!    beside the same motion's engine figures (the timings each answer reports, and the same
//!    call in this process without HTTP).
//! 2. 20 WebSocket clients for a while: 5 operators step their own plan sessions over their
//!    event streams (a new session when one ends), 15 watchers follow the sessions. The step's
//!    acknowledgement (sent → its `command_started` event), the first `progress` event of a
//!    motion (sent → it) and its end (sent → the reply after the `status`) with p50/p99; every
//!    client checks that it sees every numbered event once, in order (progress events are
//!    numbered like the others, and counted apart).
//!
//! ```text
//! cargo build --release --workspace --bins --examples
//! target/release/examples/serve_bench            # SERVE_BENCH_PLANS, SERVE_BENCH_STEP_SECS
//! ```

#![allow(clippy::unwrap_used, clippy::expect_used)] // A benchmark: a failure should stop loudly.

use std::sync::Arc;
use std::time::{Duration, Instant};

use futures_util::{SinkExt as _, StreamExt as _};
use serde_json::{Value, json};
use tokio::io::{AsyncBufReadExt as _, AsyncReadExt as _, AsyncWriteExt as _, BufReader};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest as _;
use wismo_tests::{Server, TEST_TOKEN, http, repo_root};

const REQUEST: &str = r#"{"from": "probe_1.pre", "to": "freezer.pre"}"#;

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn summary(mut xs: Vec<f64>) -> (f64, f64, f64) {
    xs.sort_by(f64::total_cmp);
    (
        percentile(&xs, 0.5),
        percentile(&xs, 0.99),
        *xs.last().unwrap(),
    )
}

/// One HTTP/1.1 keep-alive connection.
struct Conn {
    host: String,
    stream: BufReader<TcpStream>,
}

impl Conn {
    async fn open(host: &str) -> Conn {
        let stream = TcpStream::connect(host).await.unwrap();
        stream.set_nodelay(true).unwrap();
        Conn {
            host: host.to_owned(),
            stream: BufReader::new(stream),
        }
    }

    async fn post(&mut self, path: &str, body: &str) -> (u16, Vec<u8>) {
        let req = format!(
            "POST {path} HTTP/1.1\r\nHost: {}\r\nAuthorization: Bearer {TEST_TOKEN}\r\n\
             Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
            self.host,
            body.len()
        );
        self.stream
            .get_mut()
            .write_all(req.as_bytes())
            .await
            .unwrap();
        let mut line = String::new();
        self.stream.read_line(&mut line).await.unwrap();
        let status: u16 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        let mut length = None;
        loop {
            line.clear();
            self.stream.read_line(&mut line).await.unwrap();
            let l = line.trim_end();
            if l.is_empty() {
                break;
            }
            if let Some((k, v)) = l.split_once(':')
                && k.eq_ignore_ascii_case("content-length")
            {
                length = Some(v.trim().parse::<usize>().unwrap());
            }
        }
        let mut out = vec![0u8; length.expect("a Content-Length")];
        self.stream.read_exact(&mut out).await.unwrap();
        (status, out)
    }
}

/// Engine figures reported by one answer, milliseconds: search, smoothing, trajectory, exact.
fn engine_ms(v: &Value) -> [f64; 4] {
    let t = &v["timings"];
    ["search_ms", "smooth_ms", "trajectory_ms", "exact_check_ms"].map(|k| t[k].as_f64().unwrap())
}

/// `n` requests on one connection: latencies (ms) and the answers' engine figures.
async fn plan_client(host: String, n: u64) -> (Vec<f64>, Vec<[f64; 4]>) {
    let mut c = Conn::open(&host).await;
    let mut lat = Vec::new();
    let mut engine = Vec::new();
    for _ in 0..n {
        let t = Instant::now();
        let (status, body) = c.post("/api/plan", REQUEST).await;
        lat.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
        let v: Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(v["scene"]["builds"], 1);
        assert!(v["exact_check"]["collision_free"].as_bool().unwrap());
        engine.push(engine_ms(&v));
    }
    (lat, engine)
}

fn engine_line(what: &str, engine: &[[f64; 4]]) {
    let med = |k: usize| summary(engine.iter().map(|e| e[k]).collect()).0;
    let total = summary(engine.iter().map(|e| e.iter().sum()).collect()).0;
    println!(
        "| {what} | {:.3} | {:.3} | {:.3} | {:.3} | {total:.3} |",
        med(0),
        med(1),
        med(2),
        med(3)
    );
}

async fn bench_plan(host: &str, n: u64) {
    plan_client(host.to_owned(), 50).await; // warm-up
    let (one, engine_one) = plan_client(host.to_owned(), n).await;
    let clients = 8;
    let per = n.div_ceil(2);
    let tasks: Vec<_> = (0..clients)
        .map(|_| tokio::spawn(plan_client(host.to_owned(), per)))
        .collect();
    let mut eight = Vec::new();
    let mut engine_eight = Vec::new();
    let t = Instant::now();
    for task in tasks {
        let (l, e) = task.await.unwrap();
        eight.extend(l);
        engine_eight.extend(e);
    }
    let wall = t.elapsed().as_secs_f64();
    let n8 = eight.len();
    let (p50, p99, max) = summary(one);
    let (q50, q99, qmax) = summary(eight);
    println!("\n## POST /api/plan, probe_1.pre → freezer.pre (space-lab)\n");
    println!("| clients | requests | p50 ms | p99 ms | max ms | throughput |");
    println!("|---|---|---|---|---|---|");
    println!("| 1 | {n} | {p50:.2} | {p99:.2} | {max:.2} | |");
    println!(
        "| 8 | {n8} | {q50:.2} | {q99:.2} | {qmax:.2} | {:.0} plans/s |",
        n8 as f64 / wall
    );
    println!("\nEngine figures the answers report (medians, ms):\n");
    println!("| run | search | smoothing | trajectory | exact check | sum |");
    println!("|---|---|---|---|---|---|");
    engine_line("1 client", &engine_one);
    engine_line("8 clients", &engine_eight);
}

/// The same motion planned in this process against a shared scene, without HTTP.
fn bench_in_process(n: u64) {
    let world = wismo_runtime::load_world(&repo_root().join("worlds/space-lab")).unwrap();
    let scene = wismo_runtime::motion::SharedScene::for_world(Arc::new(world));
    let req: wismo_runtime::wire::PlanRequestDto = serde_json::from_str(REQUEST).unwrap();
    let t = Instant::now();
    scene.snapshot().unwrap();
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut plan = Vec::new();
    let mut json = Vec::new();
    let mut engine = Vec::new();
    for i in 0..n + 50 {
        let t = Instant::now();
        let (dto, _, _) = scene.plan(&req).unwrap();
        let planned = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let bytes = serde_json::to_vec(&dto).unwrap();
        let serialised = t.elapsed().as_secs_f64() * 1e3;
        if i >= 50 {
            plan.push(planned);
            json.push(serialised);
            let v: Value = serde_json::from_slice(&bytes).unwrap();
            engine.push(engine_ms(&v));
        }
    }
    let (p50, p99, _) = summary(plan);
    let (j50, _, _) = summary(json);
    println!("\nIn this process, no HTTP ({n} plans after 50 warm-up):\n");
    println!("| what | median ms | p99 ms |");
    println!("|---|---|---|");
    println!("| scene build (once per server) | {build_ms:.1} | |");
    println!(
        "| `SharedScene::plan` (snapshot, plan, trajectory, exact check, answer) | {p50:.3} | {p99:.3} |"
    );
    println!("| answer to JSON | {j50:.3} | |");
    println!("\n| run | search | smoothing | trajectory | exact check | sum |");
    println!("|---|---|---|---|---|---|");
    engine_line("in process", &engine);
}

/// One operator: sessions created and stepped over the event stream until `deadline`.
/// Returns acknowledgement, first-progress and end latencies (ms).
async fn operator(
    k: usize,
    base: String,
    deadline: Instant,
    sessions: tokio::sync::mpsc::UnboundedSender<u64>,
) -> Latencies {
    let plans = [
        json!([{"operator": "put", "gripped": "probe_1", "target": "freezer"}]),
        json!([{"operator": "put", "gripped": "probe_2", "target": "freezer_b"}]),
        json!([{"operator": "insert", "gripped": "probe_3", "target": "satellite"}]),
    ];
    let ws_base = base.replacen("http://", "ws://", 1);
    let mut out = Latencies::default();
    let mut tag = 0u64;
    while Instant::now() < deadline {
        let body = json!({"operations": plans[k % plans.len()], "run": false});
        let (status, v) = http("POST", &format!("{base}/api/plans"), &body.to_string()).await;
        if status == 429 {
            tokio::time::sleep(Duration::from_millis(50)).await;
            continue;
        }
        assert_eq!(status, 201, "{v}");
        let id = v["session"].as_u64().unwrap();
        let _ = sessions.send(id);
        let mut req = format!("{ws_base}/api/sessions/{id}/events")
            .into_client_request()
            .unwrap();
        req.headers_mut().insert(
            "Authorization",
            format!("Bearer {TEST_TOKEN}").parse().unwrap(),
        );
        let (mut ws, _) = tokio_tungstenite::connect_async(req).await.unwrap();
        let mut next = 0u64;
        'session: while Instant::now() < deadline {
            tag += 1;
            let mine = format!("{k}-{tag}");
            let t = Instant::now();
            ws.send(Message::text(
                json!({"command": "step", "request": mine}).to_string(),
            ))
            .await
            .unwrap();
            let mut acked = false;
            let mut progressed = false;
            loop {
                let m = tokio::time::timeout(Duration::from_secs(60), ws.next())
                    .await
                    .expect("a message within 60 s")
                    .unwrap()
                    .unwrap();
                let e: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
                match e["kind"].as_str() {
                    Some("snapshot") => continue,
                    Some("reply") => {
                        assert_eq!(e["request"], mine.as_str(), "{e}");
                        if e["ok"] != true {
                            // A step sent after the session's end: it is over.
                            assert_eq!(e["status"], 409, "{e}");
                            break 'session;
                        }
                        assert!(acked, "reply before acknowledgement: {e}");
                        out.ends.push(t.elapsed().as_secs_f64() * 1e3);
                        if matches!(
                            e["state"].as_str(),
                            Some("completed" | "failed" | "needs_instruction" | "aborted")
                        ) {
                            break 'session;
                        }
                        break;
                    }
                    _ => {}
                }
                assert_eq!(
                    e["seq"].as_u64(),
                    Some(next),
                    "operator {k} session {id}: {e}"
                );
                next += 1;
                out.events += 1;
                if e["kind"] == "command_started" && e["request"] == mine.as_str() {
                    out.acks.push(t.elapsed().as_secs_f64() * 1e3);
                    acked = true;
                }
                if e["kind"] == "progress" {
                    assert!(acked, "progress before the acknowledgement: {e}");
                    out.progress_events += 1;
                    if !progressed {
                        out.first_progress.push(t.elapsed().as_secs_f64() * 1e3);
                        progressed = true;
                    }
                }
            }
        }
    }
    out
}

/// What one operator measured.
#[derive(Default)]
struct Latencies {
    /// Sent → `command_started`, ms.
    acks: Vec<f64>,
    /// Sent → the first `progress` event, ms (steps whose action is a motion).
    first_progress: Vec<f64>,
    /// Sent → the reply, ms.
    ends: Vec<f64>,
    /// Numbered events seen.
    events: usize,
    /// Of them, `progress` events.
    progress_events: usize,
}

/// One watcher of session `id`: the events it saw (and of them progress events), checked to
/// be 0, 1, 2, … without gaps.
async fn watcher(id: u64, ws_base: String) -> (u64, u64) {
    let (mut ws, _) =
        tokio_tungstenite::connect_async(format!("{ws_base}/api/sessions/{id}/events"))
            .await
            .unwrap();
    let mut next = 0u64;
    let mut progress = 0u64;
    while let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_secs(5), ws.next()).await {
        let Ok(text) = m.to_text() else { continue };
        let e: Value = serde_json::from_str(text).unwrap();
        if e["kind"] == "snapshot" {
            continue;
        }
        assert_eq!(
            e["seq"].as_u64(),
            Some(next),
            "watcher of session {id}: {e}"
        );
        next += 1;
        progress += u64::from(e["kind"] == "progress");
        if e["kind"] == "status"
            && matches!(
                e["state"].as_str(),
                Some("completed" | "failed" | "needs_instruction" | "aborted")
            )
        {
            break;
        }
    }
    (next, progress)
}

async fn bench_steps(base: &str, secs: u64) {
    let deadline = Instant::now() + Duration::from_secs(secs);
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let operators: Vec<_> = (0..5)
        .map(|k| tokio::spawn(operator(k, base.to_owned(), deadline, tx.clone())))
        .collect();
    drop(tx);
    let ws_base = base.replacen("http://", "ws://", 1);
    let mut watchers = Vec::new();
    let mut sessions = 0usize;
    let mut w = 0usize;
    while let Some(id) = rx.recv().await {
        sessions += 1;
        // 15 watchers in all: the newest sessions get three each, round-robin (as `tests/load.rs`).
        for _ in 0..3 {
            if watchers.len() < 15 || w.is_multiple_of(5) {
                watchers.push(tokio::spawn(watcher(id, ws_base.clone())));
            }
            w += 1;
        }
    }
    let mut all = Latencies::default();
    for o in operators {
        let l = o.await.unwrap();
        all.acks.extend(l.acks);
        all.first_progress.extend(l.first_progress);
        all.ends.extend(l.ends);
        all.events += l.events;
        all.progress_events += l.progress_events;
    }
    let (mut watched, mut watched_progress) = (0, 0);
    for h in watchers {
        let (n, p) = h.await.unwrap();
        watched += n;
        watched_progress += p;
    }
    let (events, progress) = (all.events, all.progress_events);
    let steps = all.acks.len();
    let moving = all.first_progress.len();
    let (a50, a99, amax) = summary(all.acks);
    let (e50, e99, emax) = summary(all.ends);
    println!("\n## Steps over the event stream: 5 operators + 15 watchers, {secs} s\n");
    println!(
        "{sessions} sessions, {steps} steps ({moving} of them motions that reported progress), \
         {events} operator events ({progress} progress) and {watched} watcher events \
         ({watched_progress} progress), each seen once and in order.\n"
    );
    println!("| step, sent → | p50 ms | p99 ms | max ms |");
    println!("|---|---|---|---|");
    println!("| acknowledged (`command_started`) | {a50:.2} | {a99:.2} | {amax:.2} |");
    if moving > 0 {
        let (p50, p99, pmax) = summary(all.first_progress);
        println!("| first `progress` of a motion | {p50:.2} | {p99:.2} | {pmax:.2} |");
    }
    println!("| ended (reply after the `status`) | {e50:.2} | {e99:.2} | {emax:.2} |");
}

fn main() {
    let n = env_or("SERVE_BENCH_PLANS", 400);
    let secs = env_or("SERVE_BENCH_STEP_SECS", 30);
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let host = base.trim_start_matches("http://").to_owned();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(bench_plan(&host, n));
    bench_in_process(n);
    rt.block_on(bench_steps(&base, secs));
    let (status, _) = server.stop();
    assert!(status.success(), "{status:?}");
}
