//! Instruction sessions over HTTP (`/api/teach`) and their WebSocket, against a real `wismo
//! serve` on port 0 with the learned rules in a temporary folder.
//!
//! The operator is scripted: [`RuleOracle`] answers each question the way the hand-written
//! rules of `rules/handling/` would, and the answer is sent as the page sends it (the action
//! and parameters relative to `?g` and `?t`).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::teach_support;

use std::sync::Arc;
use std::time::Duration;

use serde_json::{Value, json};
use teach_support::{choice_json, oracle, question};
use wismo_planning::{Chosen, RuleOracle};
use wismo_robot::World;
use wismo_tests::{Server, repo_root};

/// A server with its recordings and learned-rules folders.
struct Teach {
    server: Server,
    world: String,
    recordings: tempfile::TempDir,
    learned: tempfile::TempDir,
}

impl Teach {
    fn start(world: &str) -> Teach {
        let recordings = tempfile::tempdir().unwrap();
        let learned = tempfile::tempdir().unwrap();
        let server = Teach::serve(world, recordings.path(), learned.path());
        Teach {
            server,
            world: world.to_owned(),
            recordings,
            learned,
        }
    }

    fn serve(world: &str, recordings: &std::path::Path, learned: &std::path::Path) -> Server {
        let dir = learned.to_str().unwrap().to_owned();
        Server::start_in(world, recordings, &["--learned", &dir])
    }

    /// Kills the server (as a crash would) and starts another on the same folders.
    fn crash_and_restart(&mut self) {
        self.server = Teach::serve(&self.world, self.recordings.path(), self.learned.path());
    }

    /// The WebSocket of session `id`.
    fn events_url(&self, id: u64) -> String {
        format!(
            "{}api/teach/{id}/events",
            self.server.url.replacen("http://", "ws://", 1)
        )
    }

    /// One HTTP/1.1 request on a fresh connection: the status and the JSON body.
    fn call(&self, method: &str, path: &str, content_type: &str, body: &str) -> (u16, Value) {
        let out = wismo_tests::request_blocking(
            &self.server.url,
            method,
            path,
            content_type,
            body,
            Duration::from_secs(600),
        )
        .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        let (status, body) = wismo_tests::split_response(&out);
        assert_ne!(status, 0, "{method} {path}: no status in {body}");
        let value = serde_json::from_str(body.trim())
            .unwrap_or_else(|e| panic!("{method} {path}: not JSON ({e}): {status}\n{body}"));
        (status, value)
    }

    fn get(&self, path: &str) -> (u16, Value) {
        self.call("GET", path, "application/json", "")
    }

    /// `POST /api/teach/{id}/{command}` as `operator` with the command's own fields.
    fn command(&self, id: u64, command: &str, operator: &str, mut fields: Value) -> (u16, Value) {
        fields["operator"] = json!(operator);
        self.call(
            "POST",
            &format!("/api/teach/{id}/{command}"),
            "application/json",
            &fields.to_string(),
        )
    }

    /// The snapshot of session `id` once it waits for someone: not running on after Run.
    fn settle(&self, id: u64) -> Value {
        let deadline = std::time::Instant::now() + Duration::from_secs(600);
        loop {
            let (status, v) = self.get(&format!("/api/teach/{id}"));
            assert_eq!(status, 200, "{v}");
            if !(v["state"] == "running" || (v["state"] == "paused" && v["driving"] == "run")) {
                return v;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "session {id} runs on: {v}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// A command that must succeed, and the snapshot once the session waits for someone again.
    fn act(&self, id: u64, command: &str, operator: &str, fields: Value) -> Value {
        self.ok(id, command, operator, fields);
        self.settle(id)
    }

    /// Like [`Teach::command`], which must succeed.
    fn ok(&self, id: u64, command: &str, operator: &str, fields: Value) -> Value {
        let (status, v) = self.command(id, command, operator, fields);
        assert_eq!(status, 200, "{command}: {v}");
        v
    }

    /// Like [`Teach::command`], which must be refused with `status` and an error saying `says`.
    fn refused(
        &self,
        id: u64,
        command: &str,
        operator: &str,
        fields: Value,
        status: u16,
        says: &str,
    ) -> Value {
        let (got, v) = self.command(id, command, operator, fields);
        assert_eq!(got, status, "{command}: {v}");
        assert!(
            v["error"].as_str().is_some_and(|e| e.contains(says)),
            "{command}: `{says}` in {v}"
        );
        v
    }

    /// A server on space-lab, the person who answers as the hand-written rules would, and
    /// ada's instruction session of `put, probe_1, freezer` (paused).
    fn ada_puts_probe_1() -> (Teach, RuleOracle, u64) {
        let t = Teach::start("space-lab");
        let oracle = oracle(&world("space-lab"));
        let id = t.create("put, probe_1, freezer", "ada")["session"]
            .as_u64()
            .unwrap();
        (t, oracle, id)
    }

    /// Starts a session over a text plan; it waits, paused, for Run or Step.
    fn create(&self, plan: &str, operator: &str) -> Value {
        let (status, v) = self.call(
            "POST",
            &format!("/api/teach?operator={operator}"),
            "text/plain",
            plan,
        );
        assert_eq!(status, 201, "{v}");
        assert_eq!(v["state"], "paused", "{v}");
        v
    }
}

fn world(name: &str) -> Arc<World> {
    Arc::new(World::load(&repo_root().join("worlds").join(name)).unwrap())
}

/// How a session taught through the API went.
#[derive(Debug, Default)]
struct Taught {
    questions: usize,
    reviews: usize,
    last: Value,
}

/// Runs session `id` to its end as `operator`: answers every question with the oracle's choice
/// (after `tweak`), confirms every outcome as classified and accepts every proposal at the
/// instances' classes.
fn teach_to_the_end(
    t: &Teach,
    id: u64,
    operator: &str,
    oracle: &RuleOracle,
    tweak: &dyn Fn(Chosen) -> Chosen,
) -> Taught {
    let doc = t.act(id, "run", operator, json!({}));
    answer_from(t, id, operator, oracle, tweak, doc)
}

/// Like [`teach_to_the_end`], from the snapshot `doc` on.
fn answer_from(
    t: &Teach,
    id: u64,
    operator: &str,
    oracle: &RuleOracle,
    tweak: &dyn Fn(Chosen) -> Chosen,
    mut doc: Value,
) -> Taught {
    let mut out = Taught::default();
    for _ in 0..2000 {
        match doc["state"].as_str().unwrap() {
            "needs_instruction" => {
                out.questions += 1;
                let (op, state) = question(&doc);
                let chosen = tweak(oracle.answer(&op, &state).expect("the oracle knows"));
                let outcome = t.ok(id, "choose", operator, choice_json(&chosen));
                assert_eq!(outcome["state"], "confirming", "{}", outcome["error"]);
                assert_eq!(
                    outcome["outcome"]["chosen"]["action"],
                    chosen.action.as_str()
                );
                doc = t.act(id, "confirm", operator, json!({ "corrections": [] }));
            }
            "reviewing" => {
                out.reviews += 1;
                doc = t.act(id, "accept", operator, json!({}));
            }
            "completed" => {
                out.last = doc;
                return out;
            }
            other => panic!("unexpected state {other}: {doc}"),
        }
    }
    panic!("no end in sight: {doc}");
}

/// The names of the learned rules in the folder, with the rules' count per substrategy (the
/// rule name up to its step number).
fn learned_rules(dir: &std::path::Path) -> (usize, std::collections::BTreeMap<String, usize>) {
    let mut per = std::collections::BTreeMap::new();
    let mut total = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let text = std::fs::read_to_string(e.path()).unwrap();
        for line in text.lines() {
            let Some(rest) = line.strip_prefix("rule ") else {
                continue;
            };
            let name = rest.split_whitespace().next().unwrap();
            let key = name
                .split('_')
                .take_while(|p| p.parse::<u32>().is_err())
                .collect::<Vec<_>>()
                .join("_");
            *per.entry(key).or_insert(0) += 1;
            total += 1;
        }
    }
    (total, per)
}

#[test]
fn put_taught_over_rest_runs_for_another_probe_while_a_second_operator_watches() {
    let _machine = wismo_tests::shared();
    let t = Teach::start("space-lab");
    let w = world("space-lab");
    let oracle = oracle(&w);
    let created = t.create("put, probe_1, freezer", "ada");
    let id = created["session"].as_u64().unwrap();
    assert_eq!(created["controller"], "ada");

    // bob watches over the WebSocket from the start.
    let (mut socket, _) = tokio_tungstenite::tungstenite::connect(t.events_url(id)).unwrap();
    let watcher = std::thread::spawn(move || {
        let mut seen: Vec<(u64, String)> = Vec::new();
        loop {
            let msg = socket.read().expect("the event stream stays open");
            let Ok(text) = msg.to_text() else { continue };
            if text.is_empty() {
                continue;
            }
            let v: Value = serde_json::from_str(text).unwrap();
            // Numbered events come in between the snapshots the watcher follows here.
            if v["kind"] != "snapshot" {
                continue;
            }
            let state = v["state"].as_str().unwrap().to_owned();
            seen.push((v["version"].as_u64().unwrap(), state.clone()));
            if state == "completed" {
                return seen;
            }
        }
    });

    // The first question: what the page shows.
    let doc = t.act(id, "run", "ada", json!({}));
    assert_eq!(doc["state"], "needs_instruction", "{doc}");
    assert_eq!(doc["questions"], 1);
    let q = &doc["question"];
    assert_eq!(q["op"]["gripped"], "probe_1");
    assert!(!q["why"].as_array().unwrap().is_empty() || q["why"].is_array());
    let gross = q["offers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["action"] == "gross_motion")
        .expect("a gross motion is offered");
    let targets: Vec<&str> = gross["params"][0]["options"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["text"].as_str().unwrap())
        .collect();
    assert_eq!(
        targets,
        ["pre(?g)", "pre(?t)"],
        "targets relative to the objects"
    );
    assert_eq!(doc["symbolic_state"]["robot.at"], "home");

    // bob can read but not drive.
    let v = t.refused(id, "run", "bob", json!({}), 409, "controlled by ada");
    assert_eq!(v["controller"], "ada");
    let (status, v) = t.command(id, "control", "bob", json!({}));
    assert_eq!(status, 409, "{v}");
    let (status, v) = t.get(&format!("/api/teach/{id}"));
    assert_eq!(status, 200);
    assert_eq!(v["state"], "needs_instruction");

    // ada answers the rest; the last confirm leads straight to the review (she pressed Run).
    let first = {
        let (op, state) = question(&doc);
        oracle.answer(&op, &state).unwrap()
    };
    let outcome = t.ok(id, "choose", "ada", choice_json(&first));
    assert_eq!(outcome["state"], "confirming");
    let o = &outcome["outcome"];
    assert_eq!(o["batch"]["state"], "completed", "{o}");
    assert!(
        o["classification"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["subject"] == "robot" && f["value"] == "pre(probe_1)"),
        "{o}"
    );
    let mut doc = t.act(id, "confirm", "ada", json!({ "corrections": [] }));
    let mut asked = 1;
    while doc["state"] == "needs_instruction" {
        asked += 1;
        let (op, state) = question(&doc);
        let chosen = oracle.answer(&op, &state).unwrap();
        assert_eq!(
            t.ok(id, "choose", "ada", choice_json(&chosen))["state"],
            "confirming"
        );
        doc = t.act(id, "confirm", "ada", json!({ "corrections": [] }));
    }
    assert_eq!(doc["state"], "reviewing", "{doc}");
    assert_eq!(asked, 9);
    let p = &doc["proposal"];
    assert_eq!(p["level"]["gripped"], "probe");
    assert!(p["text"].as_str().unwrap().contains("?g isa probe"));
    assert!(p["graph"]["dot"].as_str().unwrap().starts_with("digraph"));
    assert_eq!(p["conflicts"], 0);

    // A preview at another class level changes nothing.
    let preview = t.ok(id, "preview", "ada", json!({ "gripped_class": "object" }));
    assert_eq!(preview["level"]["gripped"], "object", "{preview}");
    assert!(preview["text"].as_str().unwrap().contains("?g isa object"));
    let (status, v) = t.command(
        id,
        "preview",
        "ada",
        json!({ "gripped_class": "freezer_unit" }),
    );
    assert_eq!(status, 400, "{v}");
    assert!(v["error"].as_str().unwrap().contains("superclass"), "{v}");

    let done = t.act(id, "accept", "ada", json!({}));
    assert_eq!(done["state"], "completed", "{done}");
    assert_eq!(
        done["last_accept"]["installed"].as_array().unwrap().len(),
        16
    );
    let (rules, _) = learned_rules(t.learned.path());
    assert_eq!(rules, 16);
    assert!(
        done["library"]
            .as_str()
            .unwrap()
            .contains("rule grasp_probe_01")
    );

    // bob saw every state on the stream, in order, without gaps in what matters.
    let seen = watcher.join().unwrap();
    let versions: Vec<u64> = seen.iter().map(|(v, _)| *v).collect();
    assert!(versions.windows(2).all(|w| w[0] < w[1]), "{versions:?}");
    let mut states: Vec<&str> = seen.iter().map(|(_, s)| s.as_str()).collect();
    states.dedup();
    // A session that runs on after an answer says so (`running`) until it waits again.
    let mut expected = vec!["paused", "running", "needs_instruction"];
    for _ in 0..8 {
        expected.extend(["confirming", "running", "needs_instruction"]);
    }
    expected.extend(["confirming", "running", "reviewing", "running", "completed"]);
    assert_eq!(
        states, expected,
        "each confirm runs on to the next question"
    );

    // Another probe into another freezer: no question.
    let second = t.create("put, probe_2, freezer_b", "bob");
    let id2 = second["session"].as_u64().unwrap();
    let end = t.act(id2, "run", "bob", json!({}));
    assert_eq!(end["state"], "completed", "{end}");
    assert_eq!(end["questions"], 0);
    assert_eq!(end["symbolic_state"]["probe_2.location"], "freezer_b");
    let rules_fired: Vec<&str> = end["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "action_selected")
        .map(|e| e["rule"].as_str().unwrap())
        .collect();
    assert_eq!(rules_fired.len(), 9, "{rules_fired:?}");
    assert!(
        rules_fired
            .iter()
            .all(|r| r.starts_with("put_probe_freezer_unit_") || r.starts_with("grasp_probe_")),
        "{rules_fired:?}"
    );
}

#[test]
fn step_pause_undo_and_abort() {
    let _machine = wismo_tests::shared();
    let (t, oracle, id) = Teach::ada_puts_probe_1();
    // Nothing to undo before the first question; nothing to confirm.
    let (status, v) = t.command(id, "undo", "ada", json!({}));
    assert_eq!(status, 409, "{v}");
    t.refused(
        id,
        "confirm",
        "ada",
        json!({}),
        409,
        "cannot confirm while paused",
    );

    let asking = t.ok(id, "step", "ada", json!({}));
    assert_eq!(asking["state"], "needs_instruction");
    assert_eq!(asking["driving"], "step");
    let state0 = asking["symbolic_state"].clone();
    let (op, state) = question(&asking);
    let first = oracle.answer(&op, &state).unwrap();
    assert_eq!(first.action, "gross_motion");

    // Undo while confirming: back to the question, the state as before.
    let confirming = t.ok(id, "choose", "ada", choice_json(&first));
    assert_ne!(confirming["symbolic_state"], state0);
    let back = t.ok(id, "undo", "ada", json!({}));
    assert_eq!(back["state"], "needs_instruction");
    assert_eq!(back["symbolic_state"], state0);
    assert_eq!(back["answers"]["undos"], 1);

    // Stepping: after the confirm the session pauses; the next step asks again.
    t.ok(id, "choose", "ada", choice_json(&first));
    let paused = t.act(id, "confirm", "ada", json!({ "corrections": [] }));
    assert_eq!(paused["state"], "paused", "{paused}");
    assert_eq!(paused["symbolic_state"]["robot.at"], "pre(probe_1)");
    let asking = t.ok(id, "step", "ada", json!({}));
    assert_eq!(asking["state"], "needs_instruction");
    // Undo after confirming: the last taught step, the arm moves back.
    let back = t.ok(id, "undo", "ada", json!({}));
    assert_eq!(back["state"], "needs_instruction");
    assert_eq!(back["symbolic_state"], state0);
    t.refused(id, "undo", "ada", json!({}), 409, "nothing taught to undo");

    // Pause is accepted between actions; release lets bob take over, then bob aborts.
    let p = t.ok(id, "pause", "ada", json!({}));
    assert_eq!(p["state"], "needs_instruction");
    t.ok(id, "release", "ada", json!({}));
    let (status, _) = t.command(id, "choose", "ada", choice_json(&first));
    assert_eq!(status, 409);
    let taken = t.ok(id, "control", "bob", json!({}));
    assert_eq!(taken["controller"], "bob");
    let aborted = t.ok(id, "abort", "bob", json!({}));
    assert_eq!(aborted["state"], "aborted");
    let (status, v) = t.command(id, "run", "bob", json!({}));
    assert_eq!(status, 409, "{v}");
    // The log ends with the abort.
    let log = std::fs::read_to_string(
        t.recordings
            .path()
            .join(format!("{}.log", aborted["name"].as_str().unwrap())),
    )
    .unwrap();
    assert_eq!(log.matches(r#""type":"undone""#).count(), 2, "{log}");
    assert!(
        log.lines()
            .last()
            .unwrap()
            .contains(r#""status":"aborted""#),
        "{log}"
    );
}

#[test]
fn bad_input_is_a_4xx_with_a_json_error() {
    let _machine = wismo_tests::shared();
    let t = Teach::start("space-lab");
    let id = t.create("put, probe_1, freezer", "ada")["session"]
        .as_u64()
        .unwrap();
    let s = |cmd: &str| format!("/api/teach/{id}/{cmd}");
    let plan = "put, probe_1, freezer\n";
    let text = "text/plain";
    let json = "application/json";
    let ada = r#"{"operator": "ada"}"#;
    // (method, path, content type, body, status, part of the error)
    #[rustfmt::skip]
    let cases: Vec<(&str, String, &str, &str, u16, &str)> = vec![
        ("POST", "/api/teach?operator=ada".into(), text, "put, probe_1\n", 400, "line 1"),
        ("POST", "/api/teach?operator=ada".into(), text, "put, probe_1, nowhere\n", 400, "nowhere"),
        ("POST", "/api/teach?operator=ada".into(), text, "# nothing\n", 400, "no operations"),
        ("POST", "/api/teach".into(), text, plan, 400, "?operator="),
        ("POST", "/api/teach?operator=a%20b".into(), text, plan, 400, "operator"),
        ("POST", "/api/teach?operator=%ZZ".into(), text, plan, 400, "operator"),
        ("POST", "/api/teach".into(), "application/xml", "<plan/>", 400, "content type"),
        ("POST", "/api/teach".into(), json, "{", 400, "EOF"),
        ("POST", "/api/teach".into(), json, r#"{"operations": [], "operator": "ada", "x": 1}"#, 400, "unknown field"),
        ("POST", "/api/teach".into(), json, r#"{"operations": [], "operator": "ada"}"#, 400, "no operations"),
        ("GET", "/api/teach/999".into(), json, "", 404, "no session 999"),
        ("GET", "/api/teach/abc".into(), json, "", 400, "not a session number"),
        ("GET", s("events"), json, "", 400, "WebSocket"),
        ("POST", "/api/teach/999/run".into(), json, ada, 404, "999"),
        ("POST", s("fly"), json, ada, 404, "no session command `fly`"),
        ("POST", s("run"), json, "", 409, "controlled by ada"),
        ("POST", s("run"), json, r#"{"operator": ""}"#, 400, "operator"),
        ("POST", s("run"), json, r#"{"operator": "ada", "speed": 3}"#, 400, "unknown field"),
        ("POST", s("choose"), json, ada, 400, "needs `action`"),
        ("POST", s("choose"), json, r#"{"operator": "ada", "action": "fly"}"#, 409, "cannot choose"),
        ("POST", s("confirm"), json, ada, 409, "cannot confirm"),
        ("POST", s("accept"), json, ada, 409, "cannot accept"),
        ("POST", s("reject"), json, ada, 409, "cannot reject"),
        ("POST", s("preview"), json, ada, 409, "cannot preview"),
        ("PUT", s("run"), json, ada, 405, "PUT"),
        ("DELETE", "/api/teach".into(), json, "", 405, "DELETE"),
    ];
    let check = |method: &str, path: &str, ct: &str, body: &str, want: u16, needle: &str| {
        let (status, v) = t.call(method, path, ct, body);
        assert_eq!(status, want, "{method} {path} {body}: {v}");
        let error = v["error"]
            .as_str()
            .unwrap_or_else(|| panic!("{method} {path}: no error in {v}"));
        assert!(error.contains(needle), "{method} {path} {body}: {error}");
    };
    for (method, path, ct, body, want, needle) in &cases {
        check(method, path, ct, body, *want, needle);
    }

    // Asking: bad choices are refused and the question stays.
    assert_eq!(
        t.act(id, "run", "ada", json!({}))["state"],
        "needs_instruction"
    );
    let target = |value: &str| {
        format!(
            r#"{{"operator": "ada", "action": "gross_motion", "params": [{{"name": "target", "value": {value}}}]}}"#
        )
    };
    #[rustfmt::skip]
    let choices = [
        (r#"{"operator": "ada", "action": "fly"}"#.to_owned(), 400, "unknown action `fly`"),
        (target(r#"{"number": 0.5}"#), 400, "`target` is not a plain number"),
        (target(r#"{"position": {"kind": "pre", "of": "elsewhere"}}"#), 400, "unknown variant"),
        (target(r#"{"position": {"kind": "nowhere", "of": "target"}}"#), 400, "nowhere"),
        (r#"{"operator": "ada", "action": "gross_motion", "params": []}"#.to_owned(), 400, "needs `target`"),
        (r#"{"operator": "bob", "action": "open_gripper"}"#.to_owned(), 409, "controlled by ada"),
    ];
    for (body, want, needle) in &choices {
        check("POST", &s("choose"), json, body, *want, needle);
    }
    let (status, v) = t.get(&format!("/api/teach/{id}"));
    assert_eq!(status, 200);
    assert_eq!(
        v["state"], "needs_instruction",
        "a refused choice leaves the question"
    );
    assert_eq!(v["answers"]["choices"], 0);
}

#[test]
fn the_paper_scale_assembly_is_taught_once_per_substrategy_over_http() {
    let _machine = wismo_tests::shared();
    let t = Teach::start("paper-assembly");
    let w = world("paper-assembly");
    let oracle = oracle(&w);
    let plan: Vec<String> = w.plans()[0]
        .operations
        .iter()
        .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
        .collect();
    assert_eq!(plan.len(), 60);
    let id = t.create(&plan.join("\n"), "ada")["session"]
        .as_u64()
        .unwrap();
    let taught = teach_to_the_end(&t, id, "ada", &oracle, &|c| c);
    let answers = &taught.last["answers"];
    let (rules, per) = learned_rules(t.learned.path());
    eprintln!(
        "paper-assembly over HTTP: {} questions, {} answers ({answers}), {} reviews, {rules} rules: {per:?}",
        taught.questions, answers["total"], taught.reviews
    );
    // The same figures as the engine alone (BENCHMARKS.md, `wismo-planning --test teach`):
    // an outcome as meant is confirmed by going on (no answer), and the second `pick_tool`
    // runs on the first one's rules.
    assert_eq!(taught.reviews, 8);
    assert_eq!(answers["total"], 50);
    assert_eq!(rules, 65);
    assert_eq!(
        taught.last["questions"].as_u64().unwrap() as usize,
        taught.questions
    );
    // Every operation after the last taught one ran on learned rules alone.
    let events = taught.last["events"].as_array().unwrap();
    let auto = events
        .iter()
        .filter(|e| e["kind"] == "action_selected" && e["rule"] != "instruction")
        .count();
    assert!(auto > 200, "{auto} actions selected by learned rules");
}

/// Teaches `teach` in one session, then runs `then` in a second one on the learned rules
/// alone: it must need no question. Returns the first session's questions and answers, and
/// the rules learned.
fn teach_then_run(world_name: &str, teach: &str, then: &str) -> (usize, u64, usize) {
    let t = Teach::start(world_name);
    let w = world(world_name);
    let oracle = oracle(&w);
    let id = t.create(teach, "ada")["session"].as_u64().unwrap();
    let taught = teach_to_the_end(&t, id, "ada", &oracle, &|c| c);
    let (rules, _) = learned_rules(t.learned.path());
    let id2 = t.create(then, "ada")["session"].as_u64().unwrap();
    let end = t.act(id2, "run", "ada", json!({}));
    assert_eq!(end["state"], "completed", "{end}");
    assert_eq!(end["questions"], 0, "{then}: asked");
    (
        taught.questions,
        taught.last["answers"]["total"].as_u64().unwrap(),
        rules,
    )
}

#[test]
fn peg_in_hole_and_screwing_taught_once_run_on_other_pairs() {
    let _machine = wismo_tests::shared();
    // The same figures as the engine alone (BENCHMARKS.md).
    let mate = teach_then_run("assembly", "mate, peg_1, hole_3", "mate, peg_2, hole_1");
    assert_eq!(
        mate,
        (9, 10, 16),
        "peg-in-hole: (questions, answers, rules)"
    );
    let screwing = teach_then_run(
        "assembly",
        "place, screw_1, thread_1\npick_tool, screwdriver, tool_holder\n\
         screw, screwdriver, thread_1\nreturn_tool, screwdriver, tool_holder",
        "place, screw_2, thread_2\npick_tool, screwdriver, tool_holder\n\
         screw, screwdriver, thread_2\nreturn_tool, screwdriver, tool_holder",
    );
    assert_eq!(
        screwing,
        (22, 26, 41),
        "screwing: (questions, answers, rules)"
    );
}

#[test]
fn an_interrupted_session_resumes_where_it_was_acknowledged() {
    let _machine = wismo_tests::shared();
    let mut t = Teach::start("space-lab");
    let w = world("space-lab");
    let oracle = oracle(&w);
    let created = t.create("put, probe_1, freezer", "ada");
    let id = created["session"].as_u64().unwrap();
    let name = created["name"].as_str().unwrap().to_owned();
    let mut doc = t.act(id, "run", "ada", json!({}));
    for _ in 0..3 {
        let (op, state) = question(&doc);
        t.ok(
            id,
            "choose",
            "ada",
            choice_json(&oracle.answer(&op, &state).unwrap()),
        );
        doc = t.act(id, "confirm", "ada", json!({ "corrections": [] }));
    }
    assert_eq!(doc["state"], "needs_instruction");
    let fourth = doc["symbolic_state"].clone();
    // The fourth action is executed but never confirmed: it was not acknowledged as taught.
    let (op, state) = question(&doc);
    let confirming = t.ok(
        id,
        "choose",
        "ada",
        choice_json(&oracle.answer(&op, &state).unwrap()),
    );
    assert_eq!(confirming["state"], "confirming");
    t.crash_and_restart();

    let resume = |body: Value| t.call("POST", "/api/teach", "application/json", &body.to_string());
    for (body, want, needle) in [
        (
            json!({ "resume": "session-19990101-000000-teach-1", "operator": "bob" }),
            404,
            "no instruction log",
        ),
        (
            json!({ "resume": "../escape", "operator": "bob" }),
            400,
            "not a session name",
        ),
        (
            json!({ "resume": name, "operations": [], "operator": "bob" }),
            400,
            "either",
        ),
        (json!({ "operator": "bob" }), 400, "either"),
    ] {
        let (status, v) = resume(body.clone());
        assert_eq!(status, want, "{body}: {v}");
        assert!(v["error"].as_str().unwrap().contains(needle), "{body}: {v}");
    }

    // bob resumes it: three taught steps replayed, control passes to him.
    let (status, resumed) = resume(json!({ "resume": name, "operator": "bob" }));
    assert_eq!(status, 201, "{resumed}");
    assert_eq!(resumed["name"], name.as_str());
    assert_eq!(resumed["controller"], "bob");
    assert_eq!(resumed["answers"]["choices"], 3);
    let id = resumed["session"].as_u64().unwrap();
    let (status, v) = resume(json!({ "resume": name, "operator": "bob" }));
    assert_eq!(status, 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("is open"), "{v}");
    let (status, v) = t.command(id, "run", "ada", json!({}));
    assert_eq!(status, 409, "{v}");

    // The same question as before the crash.
    let asking = t.act(id, "run", "bob", json!({}));
    assert_eq!(asking["state"], "needs_instruction", "{asking}");
    assert_eq!(asking["symbolic_state"], fourth);
    let taught = answer_from(&t, id, "bob", &oracle, &|c| c, asking).last;
    assert_eq!(taught["state"], "completed", "{taught}");
    let (rules, _) = learned_rules(t.learned.path());
    assert_eq!(
        rules, 16,
        "the resumed demonstration gives the whole substrategy"
    );

    // One log, appended to: ada's control, bob's, nine taught steps, one end.
    let log = std::fs::read_to_string(t.recordings.path().join(format!("{name}.log"))).unwrap();
    assert_eq!(log.matches(r#""type":"started""#).count(), 1);
    assert_eq!(log.matches(r#""type":"taught""#).count(), 9, "{log}");
    assert_eq!(log.matches(r#""type":"finished""#).count(), 1);
    assert!(log.contains(r#""operator":"bob","taken":true"#), "{log}");
}

#[test]
fn pause_stops_a_run_between_actions() {
    let _machine = wismo_tests::shared();
    let (t, oracle, id) = Teach::ada_puts_probe_1();
    teach_to_the_end(&t, id, "ada", &oracle, &|c| c);
    // Three operations on the learned rules, run once without a pause.
    let plan = "put, probe_2, freezer_b\nput, probe_3, freezer\nput, probe_1, freezer_b";
    let id = t.create(plan, "ada")["session"].as_u64().unwrap();
    let whole = t.act(id, "run", "ada", json!({}));
    assert_eq!(
        whole["state"], "completed",
        "{}",
        whole["current_operation"]
    );
    let id = t.create(plan, "ada")["session"].as_u64().unwrap();
    let (mut socket, _) = tokio_tungstenite::tungstenite::connect(t.events_url(id)).unwrap();
    let (paused, ran) = std::thread::scope(|scope| {
        let run = scope.spawn(|| t.ok(id, "run", "ada", json!({})));
        // The first action of the run is published as it goes on running; the pause then
        // comes between two of the actions still to go.
        loop {
            let msg = socket.read().unwrap();
            let v: Value = serde_json::from_str(msg.to_text().unwrap()).unwrap();
            if v["driving"] == "run" {
                break;
            }
        }
        let paused = t.ok(id, "pause", "ada", json!({}));
        run.join().unwrap();
        (paused, t.settle(id))
    });
    let actions = |doc: &Value| {
        doc["events"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["kind"] == "action_executed")
            .count()
    };
    assert_eq!(paused["state"], "paused", "{}", paused["state"]);
    assert_eq!(paused["driving"], "step");
    assert_eq!(ran["state"], "paused", "the run stopped at the pause");
    let at_pause = actions(&ran);
    assert!(
        (1..actions(&whole)).contains(&at_pause),
        "{at_pause} of {} actions before the pause",
        actions(&whole)
    );
    // Run goes on from there to the end.
    let end = t.act(id, "run", "ada", json!({}));
    assert_eq!(end["state"], "completed", "{}", end["current_operation"]);
    assert_eq!(
        actions(&end),
        actions(&whole),
        "the same actions as without the pause"
    );
    assert_eq!(end["symbolic_state"], whole["symbolic_state"]);
    assert_eq!(end["questions"], 0);
}

#[test]
fn a_corrected_classification_is_learned_and_applied_to_the_next_probe() {
    let _machine = wismo_tests::shared();
    let (t, oracle, id) = Teach::ada_puts_probe_1();
    let mut doc = t.act(id, "run", "ada", json!({}));
    let mut corrected = 0;
    while doc["state"] == "needs_instruction" {
        let (op, state) = question(&doc);
        let chosen = oracle.answer(&op, &state).unwrap();
        let releases = chosen.action == "open_gripper"
            && doc["symbolic_state"]["gripper.holding"] == "probe_1";
        t.ok(id, "choose", "ada", choice_json(&chosen));
        // On the release the operator says: the freezer now holds one probe.
        let corrections = if releases {
            corrected += 1;
            json!([{ "subject": "freezer", "attribute": "contents", "value": "1" }])
        } else {
            json!([])
        };
        doc = t.act(id, "confirm", "ada", json!({ "corrections": corrections }));
    }
    assert_eq!(corrected, 1);
    assert_eq!(doc["state"], "reviewing", "{doc}");
    assert_eq!(doc["answers"]["corrections"], 1);
    assert_eq!(doc["symbolic_state"]["freezer.contents"], "1");
    let text = doc["proposal"]["text"].as_str().unwrap();
    assert!(text.contains("set ?t.contents = 1"), "{text}");
    assert_eq!(t.act(id, "accept", "ada", json!({}))["state"], "completed");

    let id = t.create("put, probe_2, freezer_b", "ada")["session"]
        .as_u64()
        .unwrap();
    let end = t.act(id, "run", "ada", json!({}));
    assert_eq!(end["state"], "completed", "{}", end["current_operation"]);
    assert_eq!(end["questions"], 0);
    assert_eq!(end["symbolic_state"]["freezer_b.contents"], "1");
}

/// An instruction log written before the records had a derived codec (the fixture was written
/// by the hand-made encoder: control, a rule set, taught steps, an undo, a rejected and an
/// accepted proposal, an armed fault, steps on the learned rules) still resumes, to where it was.
#[test]
fn an_old_instruction_log_still_resumes() {
    let _machine = wismo_tests::shared();
    let name = "session-20261224-000000-teach-1";
    let t = Teach::start("space-lab");
    let fixture = repo_root().join(format!("tests/fixtures/logs/{name}.log"));
    std::fs::copy(&fixture, t.recordings.path().join(format!("{name}.log"))).unwrap();
    let (status, resumed) = t.call(
        "POST",
        "/api/teach",
        "application/json",
        &json!({ "resume": name, "operator": "bob" }).to_string(),
    );
    assert_eq!(status, 201, "{resumed}");
    assert_eq!(resumed["name"], name);
    assert_eq!(resumed["controller"], "bob");
    assert_eq!(resumed["world"], "space-lab");
    assert_eq!(
        resumed["rules"],
        json!(["rules/handling/classify.rules", "rules/learned"])
    );
    assert_eq!(resumed["plan"].as_array().unwrap().len(), 3);
    assert_eq!(resumed["operation_index"], 2, "{}", resumed["reason"]);
    assert_eq!(resumed["answers"]["undos"], 1);
    let symbolic = &resumed["symbolic_state"];
    assert_eq!(symbolic["probe_1.location"], "freezer");
    assert_eq!(symbolic["probe_2.location"], "freezer_b");
    assert_eq!(symbolic["probe_3.location"], "rack_1");
    // The log's records, and bob's control after them.
    let records = resumed["records"].as_array().unwrap();
    let logged = std::fs::read_to_string(&fixture).unwrap().lines().count();
    assert!(records.len() > logged, "{} records", records.len());
    let kinds = |kind: &str| records.iter().filter(|r| r["type"] == kind).count();
    assert_eq!(kinds("taught"), 18);
    assert_eq!(kinds("undone"), 1);
    assert_eq!(kinds("rejected"), 1);
    assert_eq!(kinds("accepted"), 1);
    assert_eq!(kinds("fault_armed"), 1);
    assert_eq!(kinds("auto"), 3);
    // The fault armed before the accept is armed again.
    let faults = resumed["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0]["kind"], "slip");
    assert_eq!(faults[0]["object"], "probe_3");
    // The accepted rules are saved again in the (empty) learned folder.
    let (rules, _) = learned_rules(t.learned.path());
    assert_eq!(rules, 15);
}
