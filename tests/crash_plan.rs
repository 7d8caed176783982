//! kill -9 during an autonomous plan session, 10 seeded rounds: every record the server had
//! acknowledged is in the log, the session resumes from its log on the next server where it was
//! acknowledged and completes, and its `.rrd` re-created from the log shows what a live,
//! uninterrupted session of the same plan recorded (the same entities, the same number of arm
//! states on the same simulated times).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use rand::{Rng as _, SeedableRng as _};
use serde_json::{Value, json};
use wismo_tests::{Server, http};

const PLAN: &[(&str, &str, &str)] = &[
    ("put", "probe_1", "freezer"),
    ("put", "probe_2", "freezer_b"),
    ("insert", "probe_3", "satellite"),
];

fn plan_body() -> Value {
    json!({ "operations": PLAN.iter().map(|(o, g, t)| json!({"operator": o, "gripped": g, "target": t})).collect::<Vec<_>>() })
}

fn base(server: &Server) -> String {
    server.url.trim_end_matches('/').to_owned()
}

async fn wait_final(url: &str, id: u64) -> Value {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let (status, v) = http("GET", &format!("{url}/api/sessions/{id}"), "").await;
        assert_eq!(status, 200, "{v}");
        if matches!(
            v["state"].as_str(),
            Some("completed" | "failed" | "aborted" | "needs_instruction")
        ) {
            return v;
        }
        assert!(Instant::now() < deadline, "no end: {}", v["state"]);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The records of a log on disk, as JSON.
fn log_records(path: &Path) -> Vec<Value> {
    let bytes = std::fs::read(path).unwrap();
    let (records, _) = wismo_planning::decode_log(&bytes).unwrap();
    records
        .iter()
        .map(|r| serde_json::to_value(r).unwrap())
        .collect()
}

/// Per entity of an `.rrd`: rows on the `sim_time` timeline and the latest time.
fn arm_rows(rrd: &Path) -> BTreeMap<String, (u64, i64)> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let file = std::io::BufReader::new(std::fs::File::open(rrd).unwrap());
    let mut out: BTreeMap<String, (u64, i64)> = BTreeMap::new();
    for msg in DecoderApp::decode_lazy(file) {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let path = chunk.entity_path().to_string();
            if !path.starts_with("/world/robot") {
                continue;
            }
            let Some(t) = chunk.timelines().get(&"sim_time".into()) else {
                continue;
            };
            let e = out.entry(path).or_default();
            e.0 += chunk.num_rows() as u64;
            if let Some(max) = t.times_raw().iter().max() {
                e.1 = e.1.max(*max);
            }
        }
    }
    out
}

#[test]
fn kill_nine_during_an_autonomous_plan_loses_nothing_acknowledged() {
    let _machine = wismo_tests::shared();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let recordings = tempfile::tempdir().unwrap();
    let learned = tempfile::tempdir().unwrap();
    let learned_arg = learned.path().display().to_string();
    // Paced at 20× real time, so that the plan (about 30 s simulated) is mid-way at most kills.
    let args = ["--learned", learned_arg.as_str(), "--speed", "20"];

    // What a live, uninterrupted session of the plan records.
    let reference_dir = tempfile::tempdir().unwrap();
    let reference = {
        let server = Server::start_in("space-lab", reference_dir.path(), &args);
        let url = base(&server);
        rt.block_on(async {
            let created = wismo_tests::post_plan(&url, &plan_body()).await;
            let done = wait_final(&url, created["session"].as_u64().unwrap()).await;
            assert_eq!(done["state"], "completed", "{}", done["reason"]);
        });
        let (status, _) = server.stop();
        assert!(status.success());
        let rrd = wismo_tests::find_rrd(reference_dir.path());
        arm_rows(&rrd)
    };
    assert!(!reference.is_empty(), "the live recording shows the arm");

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20261217);
    let (mut resumed, mut finished_first, mut acknowledged_total) = (0, 0, 0);
    for round in 0..10 {
        let server = Server::start_in("space-lab", recordings.path(), &args);
        let url = base(&server);
        let kill_after = Duration::from_millis(rng.random_range(50..1400));
        let (name, acknowledged) = rt.block_on(async {
            let created = wismo_tests::post_plan(&url, &plan_body()).await;
            let id = created["session"].as_u64().unwrap();
            let name = created["name"].as_str().unwrap().to_owned();
            let mut acknowledged: Vec<Value> = created["snapshot"]["records"]
                .as_array()
                .cloned()
                .unwrap_or_default();
            let start = Instant::now();
            while start.elapsed() < kill_after {
                let (status, v) = http("GET", &format!("{url}/api/sessions/{id}"), "").await;
                if status == 200 {
                    acknowledged = v["records"].as_array().unwrap().clone();
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            (name, acknowledged)
        });
        // kill -9.
        drop(server);
        let log = recordings.path().join(format!("{name}.log"));
        let on_disk = log_records(&log);
        assert!(
            on_disk.len() >= acknowledged.len()
                && on_disk[..acknowledged.len()] == acknowledged[..],
            "round {round}: an acknowledged record is missing from the log"
        );
        acknowledged_total += acknowledged.len();
        let finished = on_disk.iter().any(|r| r["type"] == "finished");

        let server = Server::start_in("space-lab", recordings.path(), &args);
        let url = base(&server);
        rt.block_on(async {
            let (_, list) = http("GET", &format!("{url}/api/sessions"), "").await;
            let offered = list["interrupted"]
                .as_array()
                .unwrap()
                .iter()
                .any(|s| s["name"] == name.as_str());
            assert_eq!(offered, !finished, "round {round}: {list}");
            if finished {
                finished_first += 1;
                return;
            }
            let (status, created) = http(
                "POST",
                &format!("{url}/api/plans"),
                &json!({ "resume": name }).to_string(),
            )
            .await;
            assert_eq!(status, 201, "round {round}: {created}");
            let id = created["session"].as_u64().unwrap();
            let (_, doc) = http("GET", &format!("{url}/api/sessions/{id}"), "").await;
            let records = doc["records"].as_array().unwrap();
            assert!(
                records.len() >= on_disk.len() && records[..on_disk.len()] == on_disk[..],
                "round {round}: the resumed session is not where its log was"
            );
            let (status, v) = http("POST", &format!("{url}/api/sessions/{id}/run"), "{}").await;
            assert_eq!(status, 200, "{v}");
            let done = wait_final(&url, id).await;
            assert_eq!(
                done["state"], "completed",
                "round {round}: {}",
                done["reason"]
            );
            assert_eq!(done["symbolic_state"]["probe_1.location"], "freezer");
            assert_eq!(done["symbolic_state"]["probe_3.location"], "satellite");
            resumed += 1;
        });
        drop(server);
    }
    println!(
        "kill -9 rounds: 10, resumed {resumed}, finished before the kill {finished_first}, \
         {acknowledged_total} acknowledged records, none lost"
    );
    assert!(
        resumed >= 5,
        "most rounds kill the session mid-plan ({resumed} resumed)"
    );

    // The last resumed session's recording, re-created from its log, shows what the live one did.
    let server = Server::start_in("space-lab", recordings.path(), &args);
    let url = base(&server);
    let name = std::fs::read_dir(recordings.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "log"))
        .filter(|p| log_records(p).iter().any(|r| r["type"] == "finished"))
        .max()
        .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap();
    rt.block_on(async {
        let (status, v) = http(
            "POST",
            &format!("{url}/api/recordings/{name}/rrd?wait=20"),
            "",
        )
        .await;
        assert_eq!(status, 201, "{v}");
    });
    let recreated = arm_rows(&recordings.path().join(format!("{name}.rrd")));
    assert_eq!(
        recreated, reference,
        "the re-created recording has the live session's arm states"
    );
}
