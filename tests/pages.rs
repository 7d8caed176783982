//! The rules and recordings endpoints against a real server with a temporary recordings folder:
//! `GET /api/rules` (files, lines, sources, provenance, firing counts), `GET /api/rules/graph`,
//! `GET /api/recordings` (world, plan, outcome; interrupted runs), downloads, re-creating a
//! teaching session's `.rrd` from its log, and bad names answered with JSON 4xx.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::pages_support;

use std::collections::BTreeSet;

use pages_support::{get_json, post_json, request, run_plan, run_teach, teach_put};
use serde_json::Value;
use wismo_tests::{Server, listed_recording};

/// Entity paths of all data in an `.rrd` file.
fn rrd_entities(bytes: &[u8]) -> BTreeSet<String> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let mut paths = BTreeSet::new();
    for msg in DecoderApp::decode_lazy(std::io::Cursor::new(bytes)) {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            paths.insert(chunk.entity_path().to_string());
        }
    }
    paths
}

#[test]
fn bad_names_get_json_errors_and_nothing_outside_the_folder() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &[]);
    let url = &server.url;
    // (method, path, status, part of the error)
    let cases = [
        (
            "GET",
            "/api/recordings/..%2f..%2fCargo.toml.log",
            400,
            "bad recording name",
        ),
        (
            "GET",
            "/api/recordings/..%2F..%2Fetc%2Fpasswd",
            400,
            "bad recording",
        ),
        (
            "GET",
            "/api/recordings/%2e%2e.rrd",
            400,
            "bad recording name",
        ),
        (
            "GET",
            "/api/recordings/.hidden.rrd",
            400,
            "bad recording name",
        ),
        (
            "GET",
            "/api/recordings/session-1.json",
            400,
            "bad recording file",
        ),
        (
            "GET",
            "/api/recordings/session-19990101-000000.rrd",
            404,
            "no recording file",
        ),
        (
            "GET",
            "/api/recordings/nothing.log",
            404,
            "no recording file",
        ),
        (
            "POST",
            "/api/recordings/..%2fx/rrd",
            400,
            "bad recording name",
        ),
        (
            "POST",
            "/api/recordings/nothing/rrd",
            404,
            "no instruction log nothing.log",
        ),
        ("GET", "/api/rules/graph", 400, "?demonstration="),
        (
            "GET",
            "/api/rules/graph?demonstration=..%2F..%2Fx%2Fop1",
            400,
            "bad",
        ),
        (
            "GET",
            "/api/rules/graph?demonstration=session-1-teach-1%2Fstep1",
            400,
            "bad demonstration",
        ),
        (
            "GET",
            "/api/rules/graph?demonstration=session-1-teach-1%2Fop1",
            404,
            "no instruction log",
        ),
        ("DELETE", "/api/recordings", 405, "not allowed"),
    ];
    for (method, path, status, error) in cases {
        let a = request(url, method, path, "application/json", "");
        let v = a.json();
        assert_eq!(a.status, status, "{method} {path}: {v}");
        assert!(
            v["error"].as_str().unwrap().contains(error),
            "{method} {path}: {v}"
        );
        assert!(a.content_type.starts_with("application/json"), "{path}");
    }

    // A damaged log is listed as such and cannot be replayed: 422, not a crash.
    std::fs::write(
        server
            .recordings
            .join("session-20000101-000000-teach-1.log"),
        "not a record\nnor this\n",
    )
    .unwrap();
    let list = get_json(url, "/api/recordings");
    let r = listed_recording(&list, "session-20000101-000000-teach-1");
    assert_eq!(r["outcome"], "damaged", "{r}");
    assert!(r["note"].as_str().unwrap().contains("`started`"), "{r}");
    let (status, v) = post_json(url, r["recreate_url"].as_str().unwrap(), &Value::Null);
    assert_eq!(status, 422, "{v}");
    assert!(v["error"].as_str().unwrap().contains("`started`"), "{v}");
}

#[test]
fn plan_runs_are_listed_with_world_plan_and_outcome_and_a_crash_is_interrupted() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let first = Server::start_in("space-lab", dir.path(), &[]);
    let done = run_plan(&first.url, "put, probe_1, freezer\n");
    assert_eq!(done["state"], "completed", "{done}");

    // The running server lists its own recording as live, with the plan it ran.
    let list = get_json(&first.url, "/api/recordings");
    let live = list["live"].as_str().unwrap().to_owned();
    let r = listed_recording(&list, &live);
    assert_eq!(r["kind"], "server");
    assert_eq!(r["outcome"], "live");
    assert_eq!(r["world"], "space-lab");
    assert_eq!(r["plan"][0], "put, probe_1, freezer");
    assert_eq!(r["sessions"][0]["state"], "completed");
    assert!(r["started"].as_str().unwrap().starts_with("20"), "{r}");

    // Every rule with its file, line and text; the plan's rules fired and some succeeded.
    let rules = get_json(&first.url, "/api/rules");
    let all = rules["rules"].as_array().unwrap();
    assert!(all.len() > 10, "{rules}");
    for rule in all {
        let name = rule["name"].as_str().unwrap();
        assert!(
            rule["file"]
                .as_str()
                .unwrap()
                .starts_with("rules/handling/"),
            "{rule}"
        );
        assert!(rule["line"].as_u64().unwrap() >= 1);
        assert!(
            rule["source"]
                .as_str()
                .unwrap()
                .starts_with(&format!("rule {name}")),
            "{rule}"
        );
        assert_eq!(rule["origin"], "hand-written");
    }
    let approach = all.iter().find(|r| r["name"] == "pick_approach").unwrap();
    assert_eq!(approach["kind"], "action");
    assert!(approach["fired"].as_u64().unwrap() >= 1, "{approach}");
    assert!(
        all.iter().any(|r| r["succeeded"].as_u64().unwrap() >= 1),
        "some action rule led to the goal"
    );
    assert!(
        all.iter()
            .any(|r| r["kind"] == "classify" && r["fired"].as_u64().unwrap() >= 1),
        "classification rules are counted too"
    );
    let fired_total: u64 = all.iter().map(|r| r["fired"].as_u64().unwrap()).sum();
    let events = done["events"].as_array().unwrap();
    let fired_events = events.iter().filter(|e| e["kind"] == "rule_fired").count() as u64;
    assert_eq!(fired_total, fired_events, "one count per rule_fired event");

    // A teaching session left asking: live while its server runs.
    let (status, teach) = post_json(
        &first.url,
        "/api/teach",
        &serde_json::json!({ "operations": [{ "operator": "put", "gripped": "probe_2", "target": "freezer_b" }],
                             "operator": "ada" }),
    );
    assert_eq!(status, 201, "{teach}");
    let asking = run_teach(&first.url, teach["session"].as_u64().unwrap());
    assert_eq!(asking["state"], "needs_instruction");
    let teach_name = teach["name"].as_str().unwrap().to_owned();
    let list = get_json(&first.url, "/api/recordings");
    let t = listed_recording(&list, &teach_name);
    assert_eq!(t["kind"], "session");
    assert_eq!(t["outcome"], "live", "{t}");
    assert_eq!(t["plan"][0], "put, probe_2, freezer_b");
    assert!(t["recreate_url"].is_string());

    let (status, _) = first.stop();
    assert!(status.success(), "{status}");

    // A second server sees the first run as ended, and downloads its recording.
    let second = Server::start_in("space-lab", dir.path(), &[]);
    let list = get_json(&second.url, "/api/recordings");
    let r = listed_recording(&list, &live);
    assert_eq!(r["outcome"], "1 completed, 1 needs_instruction", "{r}");
    assert_eq!(r["sessions"][1]["kind"], "session");
    assert_eq!(r["sessions"][1]["log"], teach_name.as_str());
    // The teaching session never finished: its log is listed as interrupted.
    assert_eq!(
        listed_recording(&list, &teach_name)["outcome"],
        "interrupted"
    );
    let bytes = r["rrd"]["bytes"].as_u64().unwrap();
    let a = request(
        &second.url,
        "GET",
        r["rrd"]["url"].as_str().unwrap(),
        "",
        "",
    );
    assert_eq!(a.status, 200);
    assert_eq!(a.body.len() as u64, bytes);
    assert_eq!(&a.body[..4], b"RRF2");
    let entities = rrd_entities(&a.body);
    assert!(entities.contains("/world/objects/probe_1"), "{entities:?}");
    assert_eq!(r["log"], Value::Null);
    assert_eq!(r["recreate_url"], Value::Null);
    // Rule counts belong to the server that ran the sessions.
    let rules = get_json(&second.url, "/api/rules");
    assert!(
        rules["rules"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["fired"] == 0)
    );

    // Killed without a shutdown: listed as interrupted by the next server.
    let second_name = list["live"].as_str().unwrap().to_owned();
    assert_ne!(second_name, live);
    drop(second);
    let third = Server::start_in("space-lab", dir.path(), &[]);
    let list = get_json(&third.url, "/api/recordings");
    assert_eq!(
        listed_recording(&list, &second_name)["outcome"],
        "interrupted"
    );
    assert_eq!(
        listed_recording(&list, &live)["outcome"],
        "1 completed, 1 needs_instruction"
    );
    // Three server runs, and the two sessions of the first (every session writes its log).
    assert_eq!(list["recordings"].as_array().unwrap().len(), 5, "{list}");
}

#[test]
fn a_taught_substrategy_has_provenance_a_graph_and_a_recording_recreated_from_its_log() {
    let _machine = wismo_tests::shared();
    let (dir, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning("space-lab", dir.path(), learned.path(), &[]);
    let url = &server.url;
    let snap = teach_put(url);
    let name = snap["name"].as_str().unwrap().to_owned();

    // Learned rules with their demonstration, and the hand-written ones beside them.
    let rules = get_json(url, "/api/rules");
    let all = rules["rules"].as_array().unwrap();
    let learned_rules: Vec<&Value> = all.iter().filter(|r| r["origin"] == "learned").collect();
    assert!(learned_rules.len() >= 8, "{rules}");
    let demo = format!("{name}/op1");
    for r in &learned_rules {
        let p = &r["provenance"][0];
        assert_eq!(p["demonstration"], demo.as_str(), "{r}");
        assert_eq!(p["operator"], "ada");
        assert_eq!(p["operation"], "put, probe_1, freezer");
        // When it was accepted: a UTC time, `YYYY-MM-DDTHH:MM:SSZ`, not the session's name.
        let at = p["at"].as_str().unwrap();
        assert!(
            at.len() == 20
                && at.as_bytes()[4] == b'-'
                && at.as_bytes()[10] == b'T'
                && at.ends_with('Z')
                && !at.contains("session"),
            "the provenance time {at:?}: {r}"
        );
        assert_eq!(p["log"], format!("/api/recordings/{name}.log"));
        // One file per substrategy: the grasp, then the put's own steps.
        let file = r["file"].as_str().unwrap().to_owned();
        let file_name = file.rsplit('/').next().unwrap();
        assert!(
            file.starts_with("rules/learned/")
                && (file_name == "grasp_probe.rules" || file_name.starts_with("put_")),
            "{r}"
        );
        let text = std::fs::read_to_string(learned.path().join(file_name)).unwrap();
        let line = text
            .lines()
            .nth(r["line"].as_u64().unwrap() as usize - 1)
            .unwrap();
        assert!(line.starts_with(&format!("rule {}", r["name"].as_str().unwrap())));
    }
    assert!(all.iter().any(|r| r["origin"] == "hand-written"));
    assert_eq!(rules["demonstrations"][0]["id"], demo.as_str());
    // The teaching session fired the classification rules.
    assert!(
        all.iter()
            .any(|r| r["kind"] == "classify" && r["fired"].as_u64().unwrap() > 0)
    );

    // Taught once, the substrategy runs by itself for another probe: its rules are counted.
    let (status, second) = post_json(
        url,
        "/api/teach",
        &serde_json::json!({ "operations": [{ "operator": "put", "gripped": "probe_2", "target": "freezer_b" }],
                             "operator": "ada" }),
    );
    assert_eq!(status, 201, "{second}");
    let ran = run_teach(url, second["session"].as_u64().unwrap());
    let second_name = second["name"].as_str().unwrap().to_owned();
    assert_eq!(ran["state"], "completed", "no question: {ran}");
    assert_eq!(ran["questions"], 0, "{ran}");
    let counted = get_json(url, "/api/rules");
    let first_rule = learned_rules[0]["name"].as_str().unwrap();
    let r = counted["rules"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == first_rule)
        .unwrap();
    assert_eq!(r["fired"], 1, "{r}");
    assert_eq!(r["succeeded"], 1, "{r}");

    // The substrategy as a graph of situations and actions.
    let graph = get_json(
        url,
        rules["demonstrations"][0]["graph_url"].as_str().unwrap(),
    );
    let nodes = graph["nodes"].as_array().unwrap();
    let edges = graph["edges"].as_array().unwrap();
    assert!(nodes.len() >= 4, "{graph}");
    assert_eq!(
        graph["steps"].as_u64().unwrap(),
        snap["answers"]["choices"].as_u64().unwrap()
    );
    assert!(edges.len() >= 4, "{graph}");
    assert!(
        nodes
            .iter()
            .any(|n| n["label"].as_str().unwrap().starts_with("goal"))
    );
    // Every step was taught: each edge names the operator's substrategy as taught.
    assert!(
        edges
            .iter()
            .all(|e| e["label"].as_str().unwrap().contains("taught")),
        "{graph}"
    );
    let ids: BTreeSet<&str> = nodes.iter().map(|n| n["id"].as_str().unwrap()).collect();
    assert!(
        edges
            .iter()
            .all(|e| ids.contains(e["from"].as_str().unwrap())
                && ids.contains(e["to"].as_str().unwrap()))
    );
    assert!(graph["dot"].as_str().unwrap().starts_with("digraph"));

    // The teaching session in the listing, and its log to download.
    let list = get_json(url, "/api/recordings");
    let r = listed_recording(&list, &name);
    assert_eq!(r["kind"], "session");
    assert_eq!(r["outcome"], "completed", "{r}");
    assert_eq!(r["world"], "space-lab");
    assert_eq!(r["plan"][0], "put, probe_1, freezer");
    assert_eq!(r["operators"][0], "ada");
    assert_eq!(r["demonstrations"], serde_json::json!([demo]));
    assert!(r["taught"].as_u64().unwrap() >= 8);
    assert_eq!(r["accepted"].as_array().unwrap().len(), learned_rules.len());
    assert_eq!(r["rrd"], Value::Null);
    let a = request(url, "GET", r["log"]["url"].as_str().unwrap(), "", "");
    assert_eq!(a.status, 200);
    assert_eq!(
        a.body,
        std::fs::read(dir.path().join(format!("{name}.log"))).unwrap()
    );

    // Re-created from the log: a recording of the replayed session that the viewer can read.
    let (status, made) = post_json(url, r["recreate_url"].as_str().unwrap(), &Value::Null);
    assert_eq!(status, 201, "{made}");
    assert_eq!(made["state"], "completed");
    assert!(made["actions"].as_u64().unwrap() >= 8, "{made}");
    let bytes = std::fs::read(dir.path().join(format!("{name}.rrd"))).unwrap();
    assert_eq!(bytes.len() as u64, made["rrd"]["bytes"].as_u64().unwrap());
    let entities = rrd_entities(&bytes);
    for e in [
        "/world/robot/link2",
        "/world/objects/probe_1",
        "/world/planned_path",
        "/sensors/grip_force_n",
        "/log",
    ] {
        assert!(entities.contains(e), "{e} missing: {entities:?}");
    }
    // Never overwritten; the listing now offers the recording instead of re-creating it.
    let (status, again) = post_json(
        url,
        &format!("/api/recordings/{name}.log/rrd"),
        &Value::Null,
    );
    assert_eq!(status, 409, "{again}");
    assert!(
        again["error"]
            .as_str()
            .unwrap()
            .contains("never overwritten")
    );
    let list = get_json(url, "/api/recordings");
    let r = listed_recording(&list, &name);
    assert_eq!(r["rrd"]["url"], format!("/api/recordings/{name}.rrd"));
    assert_eq!(r["recreate_url"], Value::Null);
    // Not waiting: 202 at once, the replay goes on in the background (the learned rules from
    // the earlier session drive it, as they drove the session), and nothing is made twice.
    let path = format!("/api/recordings/{second_name}/rrd?wait=0");
    let (status, pending) = post_json(url, &path, &Value::Null);
    assert_eq!(status, 202, "{pending}");
    assert_eq!(pending["state"], "recreating");
    let (status, again) = post_json(url, &path, &Value::Null);
    assert_eq!(status, 409, "{again}");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let r = loop {
        let list = get_json(url, "/api/recordings");
        let r = listed_recording(&list, &second_name).clone();
        if !r["recreating"].as_bool().unwrap() {
            break r;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "still re-creating: {r}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert_eq!(r["note"], Value::Null, "{r}");
    let bytes = std::fs::read(dir.path().join(format!("{second_name}.rrd"))).unwrap();
    assert_eq!(bytes.len() as u64, r["rrd"]["bytes"].as_u64().unwrap());
    assert!(rrd_entities(&bytes).contains("/world/objects/probe_2"));

    // No temporary replay file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
