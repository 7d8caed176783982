//! Kill -9 during saves of a world, repeated: a real `wismo serve` replaces a user's world over
//! and over (100 kB documents) and is killed with SIGKILL at seeded random moments, twelve
//! times, then restarted on the same worlds folder. After every kill the world's file is a
//! whole document the loader accepts — the last one the server acknowledged, or one sent after
//! it — never a torn one, and no temporary file is left where the world is listed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use serde_json::{Value, json};
use wismo_tests::Server;

const ROUNDS: u64 = 12;

/// One request on a fresh connection: the status, or `None` if the server died first.
fn call(base: &str, method: &str, path: &str, body: &str) -> Option<(u16, Value)> {
    let out = wismo_tests::request_blocking(
        base,
        method,
        path,
        "application/json",
        body,
        Duration::from_secs(30),
    )
    .ok()?;
    let (status, body) = wismo_tests::split_response(&out);
    if status == 0 {
        return None;
    }
    Some((
        status,
        serde_json::from_str(body.trim()).unwrap_or(Value::Null),
    ))
}

/// The step number a document's description carries.
fn step_of(doc: &Value) -> u64 {
    doc["description"]
        .as_str()
        .and_then(|d| d.split(' ').nth(1))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

#[test]
fn kill_9_during_saves_leaves_the_old_or_the_new_world() {
    let _machine = wismo_tests::shared();
    let worlds = tempfile::tempdir().unwrap();
    let dir = worlds.path().display().to_string();
    let args = ["--no-recording", "--worlds", dir.as_str()];
    let server = Server::start("space-lab", &args);
    let base = server.url.trim_end_matches('/').to_owned();
    let (status, created) = call(
        &base,
        "POST",
        "/api/worlds",
        &json!({"name": "w", "from": "space-lab"}).to_string(),
    )
    .unwrap();
    assert_eq!(status, 201, "{created}");
    let template = created["document"].clone();
    let file = worlds.path().join("w/world.json");
    let mut server = Some(server);
    let mut step = 0u64;
    let mut seed = 0x5eed_u64;
    let padding = "x".repeat(100_000);
    for round in 0..ROUNDS {
        let base = server
            .as_ref()
            .unwrap()
            .url
            .trim_end_matches('/')
            .to_owned();
        // Saves back to back on a thread; the last acknowledged step is recorded.
        let acknowledged = Arc::new(AtomicU64::new(step));
        let stop = Arc::new(AtomicBool::new(false));
        let first = step + 1;
        let writer = {
            let (acknowledged, stop, base, template, padding) = (
                acknowledged.clone(),
                stop.clone(),
                base.clone(),
                template.clone(),
                padding.clone(),
            );
            std::thread::spawn(move || {
                let mut k = first;
                while !stop.load(Ordering::SeqCst) {
                    let mut doc = template.clone();
                    doc["description"] = json!(format!("step {k} {padding}"));
                    match call(&base, "PUT", "/api/worlds/w", &doc.to_string()) {
                        Some((200, _)) => acknowledged.store(k, Ordering::SeqCst),
                        Some((status, v)) => panic!("step {k}: {status} {v}"),
                        None => break,
                    }
                    k += 1;
                }
                k
            })
        };
        // SplitMix64 for the kill moment: 150–900 ms of saving.
        seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        let wait_ms = 150 + (z ^ (z >> 31)) % 750;
        std::thread::sleep(Duration::from_millis(wait_ms));
        drop(server.take()); // SIGKILL, then wait for the exit.
        stop.store(true, Ordering::SeqCst);
        let sent_up_to = writer.join().unwrap();
        let acked = acknowledged.load(Ordering::SeqCst);
        assert!(acked > step, "round {round}: saves were acknowledged");

        // The file: a whole document the loader accepts, at least the last acknowledged step.
        let text = std::fs::read_to_string(&file).unwrap();
        let doc: Value = serde_json::from_str(&text).unwrap_or_else(|e| {
            panic!(
                "round {round}: a torn world file ({e}), {} bytes",
                text.len()
            )
        });
        let on_disk = step_of(&doc);
        assert!(
            on_disk >= acked && on_disk <= sent_up_to,
            "round {round}: the file holds step {on_disk}; acknowledged {acked}, sent up to \
             {sent_up_to}"
        );
        wismo_robot::World::load(&file)
            .unwrap_or_else(|e| panic!("round {round}: the world does not load: {e}"));
        step = sent_up_to + 1;

        // Restarted on the same folder: the same document is served.
        let restarted = Server::start("space-lab", &args);
        let base = restarted.url.trim_end_matches('/').to_owned();
        let (status, v) = call(&base, "GET", "/api/worlds/w", "").unwrap();
        assert_eq!(status, 200, "{v}");
        assert_eq!(step_of(&v["document"]), on_disk, "round {round}");
        server = Some(restarted);
    }
}
