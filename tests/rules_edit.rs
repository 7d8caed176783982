//! A learned rule's text edited over REST (`PUT /api/rules/{name}`), checked as an accept is:
//! a text that does not parse answers its `file:line:col`; one that conflicts with another
//! learned rule is refused with both rules shown; `check_only` saves nothing; a valid edit is
//! saved, journalled and is the rule the library lists and the next session uses.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, http};

/// A learned rule for `put` of a probe into a freezer in one situation.
fn rule(name: &str, at: &str, action: &str) -> String {
    format!(
        "# provenance: demonstration=t/op1 step=1 operator=ada at=x operation=\"put, probe_1, freezer\"\n\
         rule {name} kind action\n  when operation put ?g ?t\n       ?g isa probe\n       \
         ?t isa freezer_unit\n       state robot.at == {at}\n  then action {action}\n"
    )
}

fn learned(rules: &Value, name: &str) -> Value {
    rules["rules"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("no {name}"))
        .clone()
}

/// A server whose learned folder holds `files` (name, text); the folder lives as long as the
/// returned guard.
fn server_with(files: &[(&str, String)]) -> (tempfile::TempDir, Server) {
    let folder = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(folder.path().join(name), text).unwrap();
    }
    let dir = folder.path().display().to_string();
    let server = Server::start("space-lab", &["--no-recording", "--learned", &dir]);
    (folder, server)
}

#[test]
fn a_learned_rule_is_edited_checked_and_refused_on_conflict() {
    let _machine = wismo_tests::shared();
    let (folder, server) = server_with(&[
        ("a.rules", rule("put_probe_open", "home", "open_gripper")),
        (
            "b.rules",
            rule("put_probe_close", "pre(?g)", "close_gripper"),
        ),
    ]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let edit = |name: &str, body: Value| {
            let u = format!("{base}/api/rules/{name}?operator=ada");
            async move { http("PUT", &u, &body.to_string()).await }
        };
        let stored = std::fs::read(folder.path().join("b.rules")).unwrap();

        // Does not parse: the file, line and column.
        let (status, v) = edit("put_probe_close", json!({"text": "rule put_probe_close kind action\n  when state robot.at ==\n  then action close_gripper\n"})).await;
        assert_eq!(status, 400, "{v}");
        assert!(v["diagnostics"][0].as_str().unwrap().starts_with("rules/learned/put_probe_close:3:"), "{v}");
        // Another name, or two rules: refused on `text`.
        let (status, v) = edit("put_probe_close", json!({"text": rule("renamed", "home", "close_gripper")})).await;
        assert_eq!((status, v["field"].as_str()), (400, Some("text")), "{v}");
        // The same situation as put_probe_open with another action: a conflict, both shown.
        let (status, v) = edit("put_probe_close", json!({"text": rule("put_probe_close", "home", "close_gripper")})).await;
        assert_eq!(status, 409, "{v}");
        let conflict = &v["conflicts"][0];
        assert_eq!(conflict["kind"], "conflict", "{v}");
        assert_eq!(conflict["existing_rule"], "put_probe_open", "{v}");
        assert!(conflict["new_text"].as_str().unwrap().contains("close_gripper"), "{v}");
        assert!(conflict["existing_text"].as_str().unwrap().contains("open_gripper"), "{v}");
        assert_eq!(std::fs::read(folder.path().join("b.rules")).unwrap(), stored, "nothing saved");
        let (status, v) = edit("no_such_rule", json!({"text": rule("no_such_rule", "home", "locate")})).await;
        assert_eq!(status, 404, "{v}");

        // A valid edit: checked only, then saved; listed as edited, journalled.
        let valid = rule("put_probe_close", "place(?t)", "close_gripper");
        let (status, v) = edit("put_probe_close", json!({"text": valid, "check_only": true})).await;
        assert_eq!((status, v["saved"].as_bool()), (200, Some(false)), "{v}");
        assert_eq!(std::fs::read(folder.path().join("b.rules")).unwrap(), stored, "a check saves nothing");
        let (status, v) = edit("put_probe_close", json!({"text": valid})).await;
        assert_eq!((status, v["saved"].as_bool()), (200, Some(true)), "{v}");
        let (_, rules) = http("GET", &format!("{base}/api/rules"), "").await;
        let r = learned(&rules, "put_probe_close");
        assert!(r["source"].as_str().unwrap().contains("place(?t)"), "{r}");
        assert_eq!(r["provenance"][0]["demonstration"], "t/op1", "the provenance stays: {r}");
        // On disk, in the file of the library's choosing (one per substrategy).
        let on_disk: String = std::fs::read_dir(folder.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "rules"))
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect();
        assert!(on_disk.contains("place(?t)") && !on_disk.contains("pre(?g)"), "{on_disk}");
        let journal = std::fs::read_to_string(folder.path().join("changes.log")).unwrap();
        let last: Value = serde_json::from_str(journal.lines().last().unwrap()).unwrap();
        assert_eq!((last["change"].as_str(), last["by"].as_str()), (Some("edited"), Some("ada")), "{last}");
    });
}

#[test]
fn a_valid_edit_is_used_by_the_next_action_of_a_running_session() {
    let _machine = wismo_tests::shared();
    let (_folder, server) =
        server_with(&[("a.rules", rule("put_probe_open", "home", "open_gripper"))]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        // A session on the learned rule and the classification rules, stepped once: the
        // learned rule opened the gripper at home.
        let plan = json!({
            "operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}],
            "rules": ["rules/handling/classify.rules", "rules/learned"],
            "run": false
        });
        let created = wismo_tests::post_plan(&base, &plan).await;
        let id = created["session"].as_u64().unwrap();
        let step = || {
            let u = format!("{base}/api/sessions/{id}/step");
            async move { http("POST", &u, "{}").await }
        };
        let (status, v) = step().await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["report"][0]["action"]["kind"], "open_gripper", "{v}");
        // Edited while the session is between actions: at home with the gripper open, the
        // rule now closes it.
        let edited = rule("put_probe_open", "home", "close_gripper");
        let (status, v) = http(
            "PUT",
            &format!("{base}/api/rules/put_probe_open?operator=ada"),
            &json!({"text": edited}).to_string(),
        )
        .await;
        assert_eq!(status, 200, "{v}");
        let (status, v) = step().await;
        assert_eq!(status, 200, "{v}");
        let second = &v["report"][1];
        assert_eq!(
            second["action"]["kind"], "close_gripper",
            "the edited rule chose it: {v}"
        );
        assert_eq!(second["chosen_by"]["rule"], "put_probe_open", "{second}");
    });
}
