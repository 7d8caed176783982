//! The instruction dialog's model checks over REST (`POST /api/sessions/{id}/check`): a grip
//! where nothing can be gripped, an unguarded fine motion that would hit something (the exact
//! check), opening an open gripper and a motion to where the arm is are warned about before
//! they run, and, chosen anyway, do what they did before; the sensible answers are not. The
//! question's `suggestion` is the plausible next step: answered with it and `go_on`, a put
//! is taught in nine answers and no `confirm`. Then the recordings list each session at its own
//! start, not the server's.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, http, wait_final};

struct Session {
    base: String,
    id: u64,
}

impl Session {
    async fn start(base: &str, gripped: &str, target: &str) -> Session {
        let (status, created) = http(
            "POST",
            &format!("{base}/api/teach"),
            &json!({"operations": [{"operator": "put", "gripped": gripped, "target": target}], "operator": "ada"})
                .to_string(),
        )
        .await;
        assert_eq!(status, 201, "{created}");
        let s = Session {
            base: base.to_owned(),
            id: created["session"].as_u64().unwrap(),
        };
        let (status, v) = s.command("run", json!({})).await;
        assert_eq!(status, 200, "{v}");
        s
    }

    async fn command(&self, name: &str, mut body: Value) -> (u16, Value) {
        body["operator"] = json!("ada");
        let url = format!("{}/api/sessions/{}/{name}", self.base, self.id);
        http("POST", &url, &body.to_string()).await
    }

    async fn settled(&self) -> Value {
        wait_final(&self.base, self.id).await
    }

    /// The warnings `check` gives for `action` with `params` (the session unchanged).
    async fn warnings(&self, action: &str, params: Value) -> Vec<(String, String)> {
        let before = self.settled().await;
        let (status, v) = self
            .command("check", json!({"action": action, "params": params}))
            .await;
        assert_eq!(status, 200, "{v}");
        let after = self.settled().await;
        assert_eq!(
            before["version"], after["version"],
            "a check changes nothing"
        );
        v["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| {
                let message = w["message"].as_str().unwrap().to_owned();
                for internal in ["CCell", "Some(", "::", "params["] {
                    assert!(!message.contains(internal), "{internal:?} in {message:?}");
                }
                (w["kind"].as_str().unwrap().to_owned(), message)
            })
            .collect()
    }
}

fn position(kind: &str, of: &str) -> Value {
    json!({"position": {"kind": kind, "of": of, "offset_m": [0.0, 0.0, 0.0]}})
}

fn state_of(doc: &Value, key: &str) -> String {
    doc["question"]["state"]
        .as_array()
        .unwrap()
        .iter()
        .find(|kv| kv[0] == key)
        .map(|kv| kv[1].as_str().unwrap().to_owned())
        .unwrap_or_default()
}

#[tokio::test(flavor = "multi_thread")]
async fn pointless_and_unsafe_answers_are_asked_about_and_sensible_ones_suggested() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &[]);
    let base = server.url.trim_end_matches('/').to_owned();

    // A grip at home: nothing is between the jaws. Warned; chosen anyway, the probe is
    // classified missing as before.
    let b = Session::start(&base, "probe_3", "freezer").await;
    let doc = b.settled().await;
    assert_eq!(doc["state"], "needs_instruction", "{doc}");
    assert_eq!(state_of(&doc, "robot.at"), "home");
    let grip = json!([{"name": "force_n", "value": {"number": 20.0}}]);
    let w = b.warnings("grip", grip.clone()).await;
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].0, "nothing_to_grip");
    assert!(
        w[0].1.contains("home") && w[0].1.contains(" mm"),
        "{}",
        w[0].1
    );
    // A refusal stays a refusal, at its field.
    let (status, v) = b
        .command(
            "check",
            json!({"action": "grip", "params": [{"name": "force_n", "value": {"number": -50.0}}]}),
        )
        .await;
    assert_eq!(status, 400, "{v}");
    assert_eq!(v["field"], "params[0].value.number", "{v}");
    let (status, v) = b
        .command("choose", json!({"action": "grip", "params": grip}))
        .await;
    assert_eq!(status, 200, "{v}");
    let doc = b.settled().await;
    assert_eq!(doc["state"], "confirming", "{doc}");
    assert!(
        doc["outcome"]["classification"]
            .to_string()
            .contains("missing"),
        "{}",
        doc["outcome"]
    );
    let (status, v) = b.command("abort", json!({})).await;
    assert_eq!(status, 200, "{v}");

    // Straight down from home to a probe in the rack, unguarded: the exact check finds the
    // contact before anything moves; chosen anyway, the motion collides as before.
    let c = Session::start(&base, "probe_3", "freezer").await;
    let doc = c.settled().await;
    assert_eq!(doc["state"], "needs_instruction", "{doc}");
    let down = json!([{"name": "target", "value": position("grip", "gripped")}]);
    let w = c.warnings("fine_motion", down.clone()).await;
    assert!(
        w.iter()
            .any(|(k, m)| k == "collision" && m.contains("would hit") && m.contains("probe")),
        "{w:?}"
    );
    // The same descent guarded by force is what a guard is for: no collision warning.
    let guarded = json!([
        {"name": "target", "value": position("grip", "gripped")},
        {"name": "force_limit_n", "value": {"number": 10.0}}
    ]);
    let w = c.warnings("fine_motion", guarded).await;
    assert!(w.iter().all(|(k, _)| k != "collision"), "{w:?}");
    let (status, v) = c
        .command("choose", json!({"action": "fine_motion", "params": down}))
        .await;
    assert_eq!(status, 200, "{v}");
    let doc = c.settled().await;
    assert_eq!(doc["state"], "confirming", "{doc}");
    assert_eq!(
        doc["outcome"]["batch"]["state"], "failed",
        "{}",
        doc["outcome"]
    );
    assert!(
        doc["outcome"].to_string().contains("collision"),
        "{}",
        doc["outcome"]
    );
    let (status, v) = c.command("abort", json!({})).await;
    assert_eq!(status, 200, "{v}");

    // The sessions above ran within a second of the server's start; this one starts later.
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;

    // A put taught by taking every suggestion, going on where the outcome is as meant: the
    // suggestions are never warned about; on the way, opening the open gripper and a motion
    // to where the arm stands are.
    let a = Session::start(&base, "probe_1", "freezer").await;
    let mut asked = 0;
    let mut seen_open = false;
    let mut seen_there = false;
    loop {
        let doc = a.settled().await;
        match doc["state"].as_str().unwrap() {
            "needs_instruction" => {}
            "reviewing" => break,
            other => panic!("{other}: {doc}"),
        }
        asked += 1;
        assert!(
            asked <= 9,
            "more questions than the put's nine actions: {doc}"
        );
        let suggestion = &doc["question"]["suggestion"];
        assert!(suggestion.is_object(), "a suggestion at every step: {doc}");
        assert!(
            suggestion["reason"].as_str().unwrap().len() > 10,
            "{suggestion}"
        );
        let action = suggestion["chosen"]["action"].as_str().unwrap().to_owned();
        let params: Vec<Value> = suggestion["chosen"]["params"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| json!({"name": p["name"], "value": p["value"]}))
            .collect();
        assert_eq!(
            a.warnings(&action, json!(params)).await,
            vec![],
            "the suggested {action} {params:?}"
        );
        let at = state_of(&doc, "robot.at");
        if at == "pre(probe_1)" && state_of(&doc, "gripper.state") == "open" {
            let w = a.warnings("open_gripper", json!([])).await;
            assert_eq!(
                w.iter().map(|x| x.0.as_str()).collect::<Vec<_>>(),
                ["already_open"]
            );
            let w = a
                .warnings(
                    "gross_motion",
                    json!([{"name": "target", "value": position("pre", "gripped")}]),
                )
                .await;
            assert_eq!(
                w.iter().map(|x| x.0.as_str()).collect::<Vec<_>>(),
                ["already_there"],
                "{w:?}"
            );
            seen_open = true;
            seen_there = true;
        }
        let (status, v) = a
            .command(
                "choose",
                json!({"action": action, "params": params, "go_on": true}),
            )
            .await;
        assert_eq!(status, 200, "{v}");
    }
    assert_eq!(asked, 9, "the put takes nine answers, none a confirmation");
    assert!(seen_open && seen_there);
    let doc = a.settled().await;
    assert_eq!(doc["answers"]["total"], 9, "{}", doc["answers"]);
    assert_eq!(doc["answers"]["confirmations"], 0, "{}", doc["answers"]);
    // Accepted: the answer says where the rules went.
    let (status, v) = a.command("accept", json!({})).await;
    assert_eq!(status, 200, "{v}");
    let report = &v["last_accept"];
    let files = report["files"].as_array().unwrap();
    assert!(!files.is_empty(), "{report}");
    for f in files {
        let path = std::path::Path::new(f.as_str().unwrap());
        assert!(path.is_file(), "{} is where the rules are", path.display());
    }

    // Each session row at its own start: the one started after the pause later than the
    // server.
    let (status, list) = http("GET", &format!("{base}/api/recordings"), "").await;
    assert_eq!(status, 200, "{list}");
    let rows = list["recordings"].as_array().unwrap();
    let server_row = rows.iter().find(|r| r["kind"] == "server").unwrap();
    let server_started = server_row["started"].as_str().unwrap();
    let sessions: Vec<&Value> = rows.iter().filter(|r| r["kind"] == "session").collect();
    assert_eq!(sessions.len(), 3, "{list}");
    for r in &sessions {
        let entry = server_row["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["log"] == r["name"])
            .unwrap();
        assert_eq!(r["started"], entry["started"], "{r}");
    }
    let latest = sessions
        .iter()
        .map(|r| r["started"].as_str().unwrap())
        .max()
        .unwrap();
    assert!(
        latest > server_started,
        "the last session started at {latest}, after the server ({server_started})"
    );
}
