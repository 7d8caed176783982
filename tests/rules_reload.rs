//! Rule files changed on disk reach the running server's library: on request (`POST
//! /api/rules/reload`) and by the server's own watcher. A file that does not parse keeps the
//! old library and answers every problem as `file:line:col`; nothing changed leaves the version
//! as it is. A hand-written rule switched off for the library (its file untouched) is left out
//! of the next session, which then asks where it applied; switched on again, the session runs
//! by itself. The server runs from a copy of the checkout, so the test changes only the copy.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::path::Path;
use std::time::{Duration, Instant};

use serde_json::Value;
use wismo_tests::{Server, http, repo_root};

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

fn rule_names(rules: &Value) -> Vec<String> {
    rules["rules"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap().to_owned())
        .collect()
}

const GOOD: &str = "rule reload_probe kind classify\n  when state action.type == open_gripper\n       sensor action_state == failed\n  then set gripper.state = unknown\n";

#[test]
fn rule_files_changed_on_disk_are_reloaded_and_a_broken_one_keeps_the_old_library() {
    let _machine = wismo_tests::shared();
    let root = tempfile::tempdir().unwrap();
    for d in ["worlds", "web", "rules/handling", "rules/operators"] {
        copy_dir(&repo_root().join(d), &root.path().join(d));
    }
    let recordings = tempfile::tempdir().unwrap();
    let server = Server::start_from(
        root.path(),
        "space-lab",
        recordings.path(),
        &["--no-recording"],
    );
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (_, before) = http("GET", &format!("{base}/api/rules"), "").await;
        let names = rule_names(&before);
        assert!(!names.contains(&"reload_probe".to_owned()));

        // Nothing changed: the version stays.
        let (status, v) = http("POST", &format!("{base}/api/rules/reload"), "").await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["changed"], serde_json::json!([]), "{v}");
        let version = v["version"].as_u64().unwrap();

        // A broken file: 400 with file:line:col, the library as it was.
        let file = root.path().join("rules/handling/extra.rules");
        std::fs::write(
            &file,
            "rule broken kind classify\n  when state action.type ==\n  then\n",
        )
        .unwrap();
        let (status, v) = http("POST", &format!("{base}/api/rules/reload"), "").await;
        assert_eq!(status, 400, "{v}");
        let diagnostics = v["diagnostics"].as_array().unwrap();
        assert!(
            diagnostics.iter().any(|d| d
                .as_str()
                .unwrap()
                .starts_with("rules/handling/extra.rules:3:3:")),
            "{v}"
        );
        let (_, same) = http("GET", &format!("{base}/api/rules"), "").await;
        assert_eq!(rule_names(&same), names, "the old library is kept");

        // Fixed: reloaded, the new rule in the library, the version one up.
        std::fs::write(&file, GOOD).unwrap();
        let (status, v) = http("POST", &format!("{base}/api/rules/reload"), "").await;
        assert_eq!(status, 200, "{v}");
        // (The watcher may have reloaded it first: then nothing is left to change.)
        let changed = v["changed"].as_array().unwrap();
        assert!(
            changed.is_empty() || changed == &[serde_json::json!("rules/handling/extra.rules")],
            "{v}"
        );
        assert_eq!(v["version"].as_u64(), Some(version + 1), "{v}");
        let (_, after) = http("GET", &format!("{base}/api/rules"), "").await;
        assert!(rule_names(&after).contains(&"reload_probe".to_owned()));

        // The watcher: a file edited on disk, no request; the library follows within seconds.
        std::fs::write(&file, GOOD.replace("reload_probe", "watched_probe")).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let (_, now) = http("GET", &format!("{base}/api/rules"), "").await;
            let names = rule_names(&now);
            if names.contains(&"watched_probe".to_owned()) {
                assert!(!names.contains(&"reload_probe".to_owned()));
                break;
            }
            assert!(
                Instant::now() < deadline,
                "the watcher did not reload: {names:?}"
            );
            tokio::time::sleep(Duration::from_millis(200)).await;
        }

        // A hand-written rule switched off: listed as disabled, its file untouched, and the
        // next plan session asks where it would have fired.
        let pick = root.path().join("rules/handling/pick.rules");
        let pick_text = std::fs::read(&pick).unwrap();
        let (status, v) = http("POST", &format!("{base}/api/rules/pick_open/disable?operator=ada"), "").await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["change"], "disabled_handwritten", "{v}");
        assert_eq!(std::fs::read(&pick).unwrap(), pick_text, "the file is untouched");
        let (_, listed) = http("GET", &format!("{base}/api/rules"), "").await;
        let rule = |all: &Value, name: &str| all["rules"].as_array().unwrap().iter().find(|r| r["name"] == name).unwrap().clone();
        assert_eq!(rule(&listed, "pick_open")["enabled"], false);
        assert_eq!(rule(&listed, "pick_approach")["enabled"], true);
        let plan = serde_json::json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]}).to_string();
        let run = |plan: String| {
            let base = base.clone();
            async move {
                let (status, s) = http("POST", &format!("{base}/api/plans"), &plan).await;
                assert_eq!(status, 201, "{s}");
                let id = s["session"].as_u64().unwrap();
                let deadline = Instant::now() + Duration::from_secs(180);
                loop {
                    let (_, v) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
                    if matches!(v["state"].as_str(), Some("completed" | "failed" | "aborted" | "needs_instruction")) {
                        return v;
                    }
                    assert!(Instant::now() < deadline, "no end: {v}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            }
        };
        let asked = run(plan.clone()).await;
        assert_eq!(asked["state"], "needs_instruction", "{asked}");
        let (status, v) = http("POST", &format!("{base}/api/rules/pick_open/enable"), "").await;
        assert_eq!(status, 200, "{v}");
        let done = run(plan).await;
        assert_eq!(done["state"], "completed", "{done}");
        let (status, v) = http("POST", &format!("{base}/api/rules/no_such_rule/disable"), "").await;
        assert_eq!(status, 404, "{v}");
    });
}
