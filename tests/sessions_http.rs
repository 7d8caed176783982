//! The one session runtime over REST: a plan that needs instruction is taught where it stands
//! and the same session goes on; what is taught runs on other plans, on the teaching rule set
//! and on the whole library (learned rules winning); managing the learned rules (disable,
//! enable, delete a demonstration, undo the last accept) changes what the next session does;
//! `wismo run` uses the learned rules without `--rules`.
//!
//! The operator here answers as a person demonstrating a put would (the scripted oracle reads
//! the situation the question shows, never the learned rules under test).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod teach_support;

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use teach_support::{choice_json, oracle, question};
use wismo_robot::World;
use wismo_tests::{Server, http, repo_root, wismo_bin};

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

    /// A plan over REST on `rules` (none: the whole library); the session number.
    async fn plan(&self, plan: &str, rules: Option<&[&str]>) -> u64 {
        let ops: Vec<Value> = plan
            .split(';')
            .map(|op| {
                let p: Vec<&str> = op.split(',').map(str::trim).collect();
                json!({ "operator": p[0], "gripped": p[1], "target": p[2] })
            })
            .collect();
        let mut body = json!({ "operations": ops });
        if let Some(r) = rules {
            body["rules"] = json!(r);
        }
        let created = self.ok("POST", "/api/plans", body).await;
        created["session"].as_u64().unwrap()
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
    // A hand-written rule cannot be changed here.
    let (status, v) = b
        .call("POST", "/api/rules/pick_approach/disable", Value::Null)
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
    // Every change of the learned rules is on record.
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
        ["accepted", "disabled", "enabled", "deleted_demonstration"]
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
    let out = std::process::Command::new(wismo_bin())
        .current_dir(repo_root())
        .args([
            "run",
            "--world",
            "space-lab",
            "--plan",
            "stow-probe",
            "--json",
            "--learned",
        ])
        .arg(&learned)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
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
