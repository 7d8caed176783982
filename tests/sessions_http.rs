//! The one session runtime over REST: a plan that needs instruction is taught where it stands
//! and the same session goes on; what is taught runs on other plans, on the teaching rule set
//! and on the whole library (learned rules winning); managing the learned rules (disable,
//! enable, delete a demonstration, undo the last accept) changes what the next session does;
//! `wismo run` uses the learned rules without `--rules`.
//!
//! The operator here answers as a person demonstrating a put would (the scripted oracle reads
//! the situation the question shows, never the learned rules under test).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::teach_support;

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use teach_support::{choice_json, oracle, question};
use wismo_robot::World;
use wismo_tests::{Server, http, repo_root, wismo_bin, wismo_json};

struct Bench {
    server: Server,
    learned: tempfile::TempDir,
    base: String,
}

impl Bench {
    fn start() -> Bench {
        let learned = tempfile::tempdir().unwrap();
        let dir = learned.path().display().to_string();
        let server = Server::start("space-lab", &["--learned", &dir]);
        let base = server.url.trim_end_matches('/').to_owned();
        Bench {
            server,
            learned,
            base,
        }
    }

    async fn call(&self, method: &str, path: &str, body: Value) -> (u16, Value) {
        let body = if body.is_null() {
            String::new()
        } else {
            body.to_string()
        };
        http(method, &format!("{}{path}", self.base), &body).await
    }

    async fn ok(&self, method: &str, path: &str, body: Value) -> Value {
        let (status, v) = self.call(method, path, body).await;
        assert!(
            (200..300).contains(&status),
            "{method} {path}: {status} {v}"
        );
        v
    }

    /// A plan over REST on `rules` (none: the whole library), running at once; the session
    /// number.
    async fn plan(&self, plan: &str, rules: Option<&[&str]>) -> u64 {
        self.create(plan, rules, true).await
    }

    /// Like [`Bench::plan`], but the session waits for `run` or `step` (so that a fault can be
    /// armed before its first action).
    async fn plan_waiting(&self, plan: &str, rules: Option<&[&str]>) -> u64 {
        let id = self.create(plan, rules, false).await;
        assert_eq!(self.settle(id).await["state"], "paused");
        id
    }

    async fn create(&self, plan: &str, rules: Option<&[&str]>, run: bool) -> u64 {
        let ops: Vec<Value> = plan
            .split(';')
            .map(|op| {
                let p: Vec<&str> = op.split(',').map(str::trim).collect();
                json!({ "operator": p[0], "gripped": p[1], "target": p[2] })
            })
            .collect();
        let mut body = json!({ "operations": ops, "run": run });
        if let Some(r) = rules {
            body["rules"] = json!(r);
        }
        let created = self.ok("POST", "/api/plans", body).await;
        created["session"].as_u64().unwrap()
    }

    /// Arms `fault` in session `id` over REST; the armed fault.
    async fn arm(&self, id: u64, fault: Value) -> Value {
        let (status, v) = self
            .call("POST", &format!("/api/sessions/{id}/faults"), fault)
            .await;
        assert_eq!(status, 201, "{v}");
        assert_eq!(v["state"], "armed", "{v}");
        v
    }

    /// The session document as a refusal must leave it: state, symbolic state, actions,
    /// answers, faults, simulated time, the number of events and of instruction-log records.
    async fn fingerprint(&self, id: u64) -> Value {
        let doc = self
            .ok("GET", &format!("/api/sessions/{id}"), Value::Null)
            .await;
        let log = self
            .server
            .recordings
            .join(format!("{}.log", doc["name"].as_str().unwrap()));
        let records = std::fs::read_to_string(&log)
            .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
            .lines()
            .count();
        json!({
            "state": doc["state"],
            "symbolic_state": doc["symbolic_state"],
            "actions": doc["actions"],
            "answers": doc["answers"],
            "questions": doc["questions"],
            "faults": doc["faults"],
            "simulated_s": doc["simulated_s"],
            "outcome": doc["outcome"],
            "events": doc["events"].as_array().unwrap().len(),
            "log_records": records,
        })
    }

    /// The session document once it waits for someone (not running on).
    async fn settle(&self, id: u64) -> Value {
        let deadline = Instant::now() + Duration::from_secs(300);
        loop {
            let v = self
                .ok("GET", &format!("/api/sessions/{id}"), Value::Null)
                .await;
            if v["state"] != "running" {
                return v;
            }
            assert!(
                Instant::now() < deadline,
                "session {id} runs on: {}",
                v["state"]
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    async fn command(&self, id: u64, command: &str, body: Value) -> Value {
        self.ok("POST", &format!("/api/sessions/{id}/{command}"), body)
            .await;
        self.settle(id).await
    }
}

const TEACHING: &[&str] = &["rules/handling/classify.rules", "rules/learned"];

fn space_lab() -> Arc<World> {
    Arc::new(World::load(&repo_root().join("worlds/space-lab")).unwrap())
}

/// Answers every question of session `id` as `operator` until it completes; accepts every
/// proposal at the instances' classes. Returns the final document and the questions answered.
async fn teach(b: &Bench, id: u64, operator: &str, mut doc: Value) -> (Value, usize) {
    let oracle = oracle(&space_lab());
    let mut questions = 0;
    for _ in 0..500 {
        match doc["state"].as_str().unwrap() {
            "needs_instruction" => {
                questions += 1;
                let (op, state) = question(&doc);
                let chosen = oracle.answer(&op, &state).expect("the operator knows");
                let mut body = choice_json(&chosen);
                body["operator"] = json!(operator);
                let outcome = b.command(id, "choose", body).await;
                assert_eq!(outcome["state"], "confirming", "{}", outcome["error"]);
                doc = b
                    .command(
                        id,
                        "confirm",
                        json!({ "operator": operator, "corrections": [] }),
                    )
                    .await;
            }
            "reviewing" => {
                doc = b
                    .command(id, "accept", json!({ "operator": operator }))
                    .await;
            }
            "completed" => return (doc, questions),
            other => panic!("unexpected state {other}: {doc}"),
        }
    }
    panic!("no end in sight: {doc}");
}

/// The rules that chose the session's actions, in order (from its run report).
fn choosers(doc: &Value) -> Vec<String> {
    doc["report"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            a["chosen_by"]["rule"]
                .as_str()
                .map(|r| format!("rule {r}"))
                .or_else(|| {
                    a["chosen_by"]["operator"]
                        .as_str()
                        .map(|o| format!("operator {o}"))
                })
                .unwrap()
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn a_plan_that_needs_instruction_is_taught_where_it_stands_and_what_is_taught_runs_everywhere()
 {
    let _machine = wismo_tests::shared();
    let b = Bench::start();

    // A REST plan on the classification rules and the (empty) learned folder: no action rule.
    let id = b.plan("put, probe_1, freezer", Some(TEACHING)).await;
    let asking = b.settle(id).await;
    assert_eq!(asking["state"], "needs_instruction", "{asking}");
    assert_eq!(asking["controller"], Value::Null);
    assert_eq!(asking["rules"], json!(TEACHING));
    assert!(
        asking["reason"]
            .as_str()
            .unwrap()
            .contains("put, probe_1, freezer"),
        "{}",
        asking["reason"]
    );
    // Teaching needs control; anyone with the token takes it.
    let (status, v) = b
        .call(
            "POST",
            &format!("/api/sessions/{id}/choose"),
            json!({ "action": "open_gripper" }),
        )
        .await;
    assert_eq!(status, 400, "{v}");
    assert_eq!(v["field"], "operator", "{v}");
    let taken = b.command(id, "control", json!({ "operator": "ada" })).await;
    assert_eq!(taken["controller"], "ada");
    assert_eq!(taken["state"], "needs_instruction");
    // It was running when it asked: it goes on running after each answer.
    assert_eq!(taken["driving"], "run");
    let (done, questions) = teach(&b, id, "ada", taken).await;
    // The same session completed: the probe is in the freezer.
    assert_eq!(done["session"], id);
    assert_eq!(done["symbolic_state"]["probe_1.location"], "freezer");
    assert_eq!(questions, 9, "the put's 9 steps were each asked once");
    let installed = done["last_accept"]["installed"].as_array().unwrap().len();
    assert!(installed > 0, "{}", done["last_accept"]);
    assert!(
        choosers(&done)
            .iter()
            .all(|c| c.starts_with("operator ada")),
        "{:?}",
        choosers(&done)
    );

    // The same rule set on another probe and freezer: no question.
    let id2 = b.plan("put, probe_2, freezer_b", Some(TEACHING)).await;
    let second = b.settle(id2).await;
    assert_eq!(second["state"], "completed", "{}", second["reason"]);
    assert_eq!(second["questions"], 0);
    let learned_choosers = choosers(&second);
    assert!(!learned_choosers.is_empty());
    assert!(
        learned_choosers
            .iter()
            .all(|c| c.starts_with("rule put_probe") || c.starts_with("rule grasp_probe")),
        "{learned_choosers:?}"
    );

    // The whole library: hand-written rules apply too, and the learned ones win.
    let id3 = b.plan("put, probe_2, freezer_b", None).await;
    let third = b.settle(id3).await;
    assert_eq!(third["state"], "completed", "{}", third["reason"]);
    let whole = choosers(&third);
    assert_eq!(
        whole, learned_choosers,
        "the whole library runs on the learned rules"
    );
    // The rules page counts the learned rules' firings and says what they override.
    let rules = b.ok("GET", "/api/rules", Value::Null).await;
    let learned: Vec<&Value> = rules["rules"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["origin"] == "learned")
        .collect();
    assert_eq!(learned.len(), installed);
    assert!(learned.iter().all(|r| r["enabled"] == true));
    assert!(
        learned
            .iter()
            .filter(|r| r["kind"] == "action")
            .all(|r| r["fired"].as_u64().unwrap() >= 2),
        "each learned action rule fired in both later sessions"
    );
    assert!(
        learned
            .iter()
            .any(|r| !r["overrides"].as_array().unwrap().is_empty()),
        "a learned action rule overrides a hand-written one"
    );

    // Disabling one learned rule makes the next session on the teaching set ask there.
    let first_rule = learned_choosers[0].trim_start_matches("rule ").to_owned();
    let changed = b
        .ok(
            "POST",
            &format!("/api/rules/{first_rule}/disable?operator=ada"),
            Value::Null,
        )
        .await;
    assert_eq!(changed["change"], "disabled");
    let id4 = b.plan("put, probe_2, freezer_b", Some(TEACHING)).await;
    let fourth = b.settle(id4).await;
    assert_eq!(fourth["state"], "needs_instruction", "{}", fourth["state"]);
    assert_eq!(
        fourth["actions"], 0,
        "the disabled rule chose the first action"
    );
    b.ok("POST", &format!("/api/sessions/{id4}/abort"), Value::Null)
        .await;
    b.ok(
        "POST",
        &format!("/api/rules/{first_rule}/enable"),
        Value::Null,
    )
    .await;
    // A hand-written rule is switched off for the library (its file untouched), and on again.
    let (status, v) = b
        .call("POST", "/api/rules/pick_approach/disable", Value::Null)
        .await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["change"], "disabled_handwritten", "{v}");
    b.ok("POST", "/api/rules/pick_approach/enable", Value::Null)
        .await;
    let (status, v) = b
        .call("POST", "/api/rules/no_such_rule/disable", Value::Null)
        .await;
    assert_eq!(status, 404, "{v}");

    // Deleting the demonstration takes its rules away: the next plan needs instruction again.
    let demo = rules["demonstrations"][0]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let deleted = b
        .ok(
            "DELETE",
            &format!("/api/rules/demonstrations/{}", demo.replace('/', "%2F")),
            Value::Null,
        )
        .await;
    assert_eq!(deleted["learned"], 0, "{deleted}");
    let (status, _) = b
        .call(
            "DELETE",
            &format!("/api/rules/demonstrations/{}", demo.replace('/', "%2F")),
            Value::Null,
        )
        .await;
    assert_eq!(status, 404);
    let id5 = b.plan("put, probe_2, freezer_b", Some(TEACHING)).await;
    assert_eq!(b.settle(id5).await["state"], "needs_instruction");
    // Every change of the library is on record.
    let journal = std::fs::read_to_string(b.learned.path().join("changes.log")).unwrap();
    let kinds: Vec<String> = journal
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["change"]
                .as_str()
                .unwrap()
                .to_owned()
        })
        .collect();
    assert_eq!(
        kinds,
        [
            "accepted",
            "disabled",
            "enabled",
            "disabled_handwritten",
            "enabled_handwritten",
            "deleted_demonstration"
        ]
    );
    // The files stay valid rule files with no rule left.
    for e in std::fs::read_dir(b.learned.path()).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "rules") {
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(!text.contains("\nrule "), "{}: {text}", p.display());
        }
    }
    drop(b.server);
}

#[tokio::test(flavor = "multi_thread")]
async fn the_last_accept_can_be_undone_once_and_a_session_running_on_uses_the_new_library() {
    let _machine = wismo_tests::shared();
    let b = Bench::start();
    // A session on the teaching set waits, asking, while another session teaches the put.
    let waiting = b.plan("put, probe_3, freezer", Some(TEACHING)).await;
    assert_eq!(b.settle(waiting).await["state"], "needs_instruction");

    let id = b.plan("put, probe_1, freezer", Some(TEACHING)).await;
    let taken = b.command(id, "control", json!({ "operator": "ada" })).await;
    let (done, _) = teach(&b, id, "ada", taken).await;
    assert_eq!(done["state"], "completed");

    // The waiting session, run again, tries the new library on its question and runs to the end.
    let resumed = b.command(waiting, "run", Value::Null).await;
    assert_eq!(resumed["state"], "completed", "{}", resumed["reason"]);
    assert_eq!(resumed["symbolic_state"]["probe_3.location"], "freezer");

    // Undo the accept: the library is as before it, and a second undo is refused.
    let undone = b.ok("POST", "/api/rules/undo-accept", Value::Null).await;
    assert_eq!(undone["change"], "undo_accept");
    assert_eq!(undone["learned"], 0);
    let (status, v) = b.call("POST", "/api/rules/undo-accept", Value::Null).await;
    assert_eq!(status, 409, "{v}");
    let again = b.plan("put, probe_2, freezer_b", Some(TEACHING)).await;
    assert_eq!(b.settle(again).await["state"], "needs_instruction");
}

#[test]
fn wismo_run_uses_the_learned_rules_without_being_told() {
    let _machine = wismo_tests::shared();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let b = Bench::start();
    rt.block_on(async {
        let id = b.plan("put, probe_1, freezer", Some(TEACHING)).await;
        let taken = b.command(id, "control", json!({ "operator": "ada" })).await;
        let (done, _) = teach(&b, id, "ada", taken).await;
        assert_eq!(done["state"], "completed");
    });
    let learned = b.learned.path().display().to_string();
    // The world's plan `stow-probe`, with the whole library by default: the learned folder wins
    // where it knows the step.
    let report = wismo_json(
        &[
            "run",
            "--world",
            "space-lab",
            "--plan",
            "stow-probe",
            "--learned",
            &learned,
        ],
        0,
    );
    assert_eq!(report["state"], "completed", "{report}");
    assert!(report["learned_rules"].as_u64().unwrap() > 0, "{report}");
    let chosen: Vec<&str> = report["report"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|a| a["chosen_by"]["rule"].as_str())
        .collect();
    assert!(
        chosen
            .iter()
            .any(|r| r.starts_with("put_probe") || r.starts_with("grasp_probe")),
        "learned rules chose actions: {chosen:?}"
    );
    // Naming the hand-written folder alone leaves the learned rules out.
    let out = std::process::Command::new(wismo_bin())
        .current_dir(repo_root())
        .args([
            "run",
            "--world",
            "space-lab",
            "--plan",
            "stow-probe",
            "--json",
            "--rules",
            "rules/handling",
            "--learned",
        ])
        .arg(&learned)
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["learned_rules"], 0, "{report}");
    assert!(report["report"].as_array().unwrap().iter().all(|a| {
        !a["chosen_by"]["rule"]
            .as_str()
            .unwrap()
            .starts_with("put_probe")
    }));
}

/// A parameter value: the position `kind` of the gripped object.
fn at_gripped(kind: &str) -> Value {
    json!({ "position": { "kind": kind, "of": "gripped", "offset_m": [0.0, 0.0, 0.0] } })
}

/// A `choose` body by `operator`: `action` with named parameter values.
fn choice(operator: &str, action: &str, params: &[(&str, Value)]) -> Value {
    let params: Vec<Value> = params
        .iter()
        .map(|(name, value)| json!({ "name": name, "value": value }))
        .collect();
    json!({ "operator": operator, "action": action, "params": params })
}

/// The names of the learned rules the server's library holds now.
async fn learned_rule_names(b: &Bench) -> Vec<String> {
    wismo_tests::learned_rule_names(&b.ok("GET", "/api/rules", Value::Null).await)
}

/// Shows one step of a recovery: `choose`, then `confirm` the outcome as classified; the
/// session runs on to its next stop.
async fn demonstrate(b: &Bench, id: u64, action: &str, params: &[(&str, Value)]) -> Value {
    let outcome = b.command(id, "choose", choice("ada", action, params)).await;
    assert_eq!(outcome["state"], "confirming", "{outcome}");
    b.command(
        id,
        "confirm",
        json!({ "operator": "ada", "corrections": [] }),
    )
    .await
}

#[tokio::test(flavor = "multi_thread")]
async fn a_displaced_probe_is_taught_once_over_rest_and_then_recovered_alone_on_another() {
    let _machine = wismo_tests::shared();
    let b = Bench::start();
    // The whole library; the probe lies 45 mm off its place, so that the descent to its grip
    // meets it.
    let id = b.plan_waiting("put, probe_1, freezer", None).await;
    let armed = b
        .arm(
            id,
            json!({ "kind": "displaced", "object": "probe_1", "offset_m": [0.0, -0.045, 0.0] }),
        )
        .await;
    assert_eq!(armed["kind"], "displaced");
    assert_eq!(armed["offset_m"], json!([0.0, -0.045, 0.0]));
    let asking = b.command(id, "run", Value::Null).await;
    assert_eq!(asking["state"], "needs_instruction", "{asking}");
    assert_eq!(
        asking["faults"][0]["state"], "triggered",
        "{}",
        asking["faults"]
    );
    let q = &asking["question"];
    let deviations = q["deviations"].as_array().unwrap();
    assert_eq!(deviations.len(), 1, "{q}");
    assert_eq!(deviations[0]["kind"], "contact");
    assert_eq!(deviations[0]["object"], "probe_1");
    assert_eq!(q["failure"]["cause"], "contact", "{q}");
    let reason = q["failure"]["reason"].as_str().unwrap();
    assert!(
        reason.contains("grip(probe_1)") && reason.contains("contact with probe_1"),
        "{reason}"
    );
    assert_eq!(asking["failure"], q["failure"], "the session says the same");
    // It happened in the descent to the grip, which the report shows stopped on contact.
    let last = asking["report"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["action"]["kind"], "fine_motion", "{last}");
    assert_eq!(last["action"]["target"], "grip(probe_1)", "{last}");
    assert_eq!(last["state"], "stopped_on_contact", "{last}");

    // The operator shows the recovery a person would: feel for the probe about its grip
    // position, back up above where it really is, descend to its grip again.
    let taken = b.command(id, "control", json!({ "operator": "ada" })).await;
    assert_eq!(taken["controller"], "ada");
    let located = demonstrate(
        &b,
        id,
        "locate",
        &[
            ("target", at_gripped("grip")),
            ("radius_m", json!({ "number": 0.1 })),
        ],
    )
    .await;
    assert_eq!(
        located["state"], "needs_instruction",
        "{}",
        located["reason"]
    );
    assert_eq!(located["symbolic_state"]["probe_1.deviation"], "located");
    let above = demonstrate(&b, id, "fine_motion", &[("target", at_gripped("pre"))]).await;
    assert_eq!(above["state"], "needs_instruction", "{}", above["reason"]);
    let review = demonstrate(
        &b,
        id,
        "fine_motion",
        &[
            ("target", at_gripped("grip")),
            ("force_limit_n", json!({ "number": 10.0 })),
        ],
    )
    .await;
    assert_eq!(review["state"], "reviewing", "{}", review["reason"]);
    let proposal = review["proposal"].to_string();
    assert!(proposal.contains("action locate"), "{proposal}");
    assert!(proposal.contains("deviation == contact"), "{proposal}");
    let done = b.command(id, "accept", json!({ "operator": "ada" })).await;
    assert_eq!(done["state"], "completed", "{}", done["reason"]);
    assert_eq!(done["symbolic_state"]["probe_1.location"], "freezer");
    let learned = learned_rule_names(&b).await;
    assert!(!learned.is_empty());

    // Another probe, displaced the other way, into another freezer: recovered with no question,
    // the learned rules locating it.
    let id2 = b.plan_waiting("put, probe_3, freezer_b", None).await;
    b.arm(
        id2,
        json!({ "kind": "displaced", "object": "probe_3", "offset_m": [0.0, 0.04, 0.0] }),
    )
    .await;
    let second = b.command(id2, "run", Value::Null).await;
    assert_eq!(second["state"], "completed", "{}", second["reason"]);
    assert_eq!(second["questions"], 0);
    assert_eq!(second["faults"][0]["state"], "triggered");
    assert_eq!(second["symbolic_state"]["probe_3.location"], "freezer_b");
    let report = second["report"].as_array().unwrap();
    let locate = report
        .iter()
        .find(|a| a["action"]["kind"] == "locate")
        .expect("the probe was located");
    let rule = locate["chosen_by"]["rule"].as_str().unwrap();
    assert!(learned.iter().any(|r| r == rule), "{rule} in {learned:?}");
}

#[tokio::test(flavor = "multi_thread")]
async fn one_slip_is_regripped_alone_and_two_in_a_row_ask_over_rest() {
    let _machine = wismo_tests::shared();
    let b = Bench::start();
    let slip = json!({ "kind": "slip", "object": "probe_1" });
    let grips = |doc: &Value| {
        doc["report"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|a| a["action"]["kind"] == "grip")
            .count()
    };
    let id = b.plan_waiting("put, probe_1, freezer", None).await;
    b.arm(id, slip.clone()).await;
    let done = b.command(id, "run", Value::Null).await;
    assert_eq!(done["state"], "completed", "{}", done["reason"]);
    assert_eq!(grips(&done), 2, "the slip was regripped");
    assert_eq!(done["questions"], 0);

    // Two in a row: the regrip slips too, and the operator is asked.
    let slip = json!({ "kind": "slip", "object": "probe_2" });
    let id = b.plan_waiting("put, probe_2, freezer", None).await;
    b.arm(id, slip.clone()).await;
    b.arm(id, slip).await;
    let asking = b.command(id, "run", Value::Null).await;
    assert_eq!(asking["state"], "needs_instruction", "{}", asking["reason"]);
    assert_eq!(grips(&asking), 2);
    let deviations = asking["question"]["deviations"].as_array().unwrap();
    assert_eq!(deviations.len(), 1, "{deviations:?}");
    assert_eq!(deviations[0]["kind"], "slip");
    assert_eq!(deviations[0]["object"], "probe_2");
    let text = deviations[0]["text"].as_str().unwrap();
    assert!(text.contains("twice"), "{text}");
    let faults = asking["faults"].as_array().unwrap();
    assert!(
        faults.iter().all(|f| f["state"] == "triggered"),
        "{faults:?}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_missing_probe_gets_a_question_saying_where_it_was_expected() {
    let _machine = wismo_tests::shared();
    let b = Bench::start();
    let id = b.plan_waiting("put, probe_2, freezer", None).await;
    // The first two actions (the approach, the opening), then the probe disappears.
    b.command(id, "step", Value::Null).await;
    let paused = b.command(id, "step", Value::Null).await;
    assert_eq!(paused["state"], "paused");
    assert_eq!(paused["actions"], 2);
    b.arm(id, json!({ "kind": "missing", "object": "probe_2" }))
        .await;
    let asking = b.command(id, "run", Value::Null).await;
    assert_eq!(asking["state"], "needs_instruction", "{}", asking["reason"]);
    let deviations = asking["question"]["deviations"].as_array().unwrap();
    assert_eq!(deviations.len(), 1, "{deviations:?}");
    let d = &deviations[0];
    assert_eq!(d["kind"], "missing");
    assert_eq!(d["object"], "probe_2");
    // Where the world file puts it.
    let world = space_lab();
    let probe = world.object("probe_2").unwrap();
    let expected = probe.world_from_object.translation.vector;
    assert_eq!(d["expected_location"], "rack_1", "{d}");
    let got: Vec<f64> = d["expected_position_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let error_m = ((got[0] - expected.x).powi(2)
        + (got[1] - expected.y).powi(2)
        + (got[2] - expected.z).powi(2))
    .sqrt();
    assert!(error_m < 1e-9, "{got:?} vs {expected:?}");
    let text = d["text"].as_str().unwrap();
    assert!(
        text.contains("probe_2 is missing") && text.contains("rack_1"),
        "{text}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_choices_corrections_and_faults_are_refused_with_the_field_and_change_nothing() {
    let _machine = wismo_tests::shared();
    let b = Bench::start();
    let id = b.plan("put, probe_1, freezer", Some(TEACHING)).await;
    assert_eq!(b.settle(id).await["state"], "needs_instruction");
    b.command(id, "control", json!({ "operator": "ada" })).await;
    let refused = |status: u16, v: &Value, field: &str, what: &str| {
        assert_eq!(status, 400, "{what}: {v}");
        assert_eq!(v["field"], field, "{what}: {v}");
        let error = v["error"].as_str().unwrap();
        assert!(error.contains(field), "{what}: {error}");
    };
    let number = |x: f64| json!({ "number": x });
    let offset =
        |o: [f64; 3]| json!({ "position": { "kind": "grip", "of": "gripped", "offset_m": o } });
    let factor = |f: f64| json!({ "attribute": { "of": "gripped", "attribute": "grip_force_n", "factor": f } });
    #[rustfmt::skip]
    let choices: Vec<(Value, &str)> = vec![
        (choice("ada", "grip", &[("force_n", number(-5.0))]), "params[0].value.number"),
        (choice("ada", "grip", &[("force_n", number(5000.0))]), "params[0].value.number"),
        (choice("ada", "grip", &[("force_n", factor(-1.0))]), "params[0].value.attribute.factor"),
        (choice("ada", "grip", &[("force_n", factor(50.0))]), "params[0].value.attribute.factor"),
        (choice("ada", "fine_motion", &[("target", at_gripped("nosuch"))]), "params[0].value.position.kind"),
        (choice("ada", "fine_motion", &[("target", offset([0.0, 0.0, 2.0]))]), "params[0].value.position.offset_m"),
        (choice("ada", "fine_motion", &[("target", at_gripped("grip")), ("force_limit_n", number(0.0))]), "params[1].value.number"),
        (choice("ada", "screw", &[("turns", number(0.0)), ("max_torque_nm", number(4.0))]), "params[0].value.number"),
        (choice("ada", "screw", &[("turns", number(20.0)), ("max_torque_nm", number(-1.0))]), "params[1].value.number"),
        (choice("ada", "grip", &[("force_n", number(10.0)), ("speed", number(1.0))]), "params[1].name"),
    ];
    let before = b.fingerprint(id).await;
    assert_eq!(before["state"], "needs_instruction");
    for (body, field) in &choices {
        let (status, v) = b
            .call("POST", &format!("/api/sessions/{id}/choose"), body.clone())
            .await;
        refused(status, &v, field, &body.to_string());
        assert_eq!(b.fingerprint(id).await, before, "after refusing {body}");
    }

    // A good choice, then corrections of what does not exist or cannot be.
    let outcome = b
        .command(
            id,
            "choose",
            choice("ada", "gross_motion", &[("target", at_gripped("pre"))]),
        )
        .await;
    assert_eq!(outcome["state"], "confirming", "{outcome}");
    let correction = |subject: &str, attribute: &str, value: &str| {
        json!({ "operator": "ada", "corrections": [
            { "subject": subject, "attribute": attribute, "value": value }
        ] })
    };
    #[rustfmt::skip]
    let corrections: Vec<(Value, &str)> = vec![
        (correction("nosuch", "at", "x"), "corrections[0].subject"),
        (correction("probe_1", "colour", "red"), "corrections[0].attribute"),
        (correction("robot", "at", "5"), "corrections[0].value"),
        (correction("robot", "at", "grip(nosuch)"), "corrections[0].value"),
        (correction("robot", "at", "nosuch(probe_1)"), "corrections[0].value"),
        (correction("freezer", "contents", "inf"), "corrections[0].value"),
    ];
    let before = b.fingerprint(id).await;
    for (body, field) in &corrections {
        let (status, v) = b
            .call("POST", &format!("/api/sessions/{id}/confirm"), body.clone())
            .await;
        refused(status, &v, field, &body.to_string());
        assert_eq!(b.fingerprint(id).await, before, "after refusing {body}");
    }
    assert!(
        !b.fingerprint(id).await["symbolic_state"]
            .as_object()
            .unwrap()
            .keys()
            .any(|k| k.starts_with("nosuch.")),
        "no fact of an object that does not exist"
    );

    // Faults that name no object of the cell, or are not physical.
    #[rustfmt::skip]
    let faults: Vec<(Value, &str)> = vec![
        (json!({ "operator": "ada", "kind": "fly", "object": "probe_1" }), "kind"),
        (json!({ "operator": "ada", "kind": "slip", "object": "nosuch" }), "object"),
        (json!({ "operator": "ada", "kind": "displaced", "object": "probe_1" }), "offset_m"),
        (json!({ "operator": "ada", "kind": "obstacle", "object": "crate", "position_m": [0.5, 0.0, 0.5] }), "size_m"),
        (json!({ "operator": "ada", "kind": "obstacle", "object": "crate", "position_m": [0.5, 0.0, 0.5], "size_m": [0.1, -0.1, 0.1] }), "size_m"),
        (json!({ "operator": "ada", "kind": "obstacle", "object": "crate", "position_m": [50.0, 0.0, 0.5], "size_m": [0.1, 0.1, 0.1] }), "position_m"),
        (json!({ "operator": "ada", "kind": "obstacle", "object": "freezer", "position_m": [0.5, 0.0, 0.5], "size_m": [0.1, 0.1, 0.1] }), "object"),
    ];
    for (body, field) in &faults {
        let (status, v) = b
            .call("POST", &format!("/api/sessions/{id}/faults"), body.clone())
            .await;
        refused(status, &v, field, &body.to_string());
        assert_eq!(b.fingerprint(id).await, before, "after refusing {body}");
    }
    // A good correction of an existing attribute is taken.
    let taken = b
        .command(id, "confirm", correction("freezer", "contents", "1"))
        .await;
    assert_ne!(taken["state"], "confirming", "{taken}");
    assert_eq!(taken["answers"]["corrections"], 1, "{}", taken["answers"]);
    assert_eq!(taken["symbolic_state"]["freezer.contents"], "1");
}
