//! Knowledge authoring and debugging on the rules page in a real browser (headless Debian
//! Chromium, `tests/browser/knowledge.mjs`): a learned rule edited (a conflict refused with
//! both rules shown, a valid edit saved), a hand-written rule disabled, a breakpoint on a rule
//! with the agenda's order checked against the firings that follow, and the substrategy
//! graph's live highlight following a stepped session — against a server where
//! `put, probe_1, freezer` was taught over REST.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::pages_support;

use pages_support::teach_put;
use wismo_tests::{Server, run_browser_script};

#[test]
fn rules_are_edited_switched_off_and_debugged_on_the_rules_page() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning(
        "space-lab",
        recordings.path(),
        learned.path(),
        &["--speed", "0"],
    );
    let taught = teach_put(&server.url);
    assert_eq!(taught["state"], "completed");
    run_browser_script("knowledge.mjs", &server);
    // The page's edit is on disk.
    let text: String = std::fs::read_dir(learned.path())
        .unwrap()
        .filter_map(|e| std::fs::read_to_string(e.unwrap().path()).ok())
        .collect();
    assert!(text.contains("salience 6"), "{text}");
}

#[test]
fn a_verb_declared_on_the_rules_page_is_taught_on_the_workbench_and_runs_unasked() {
    let _machine = wismo_tests::shared();
    let recordings = tempfile::tempdir().unwrap();
    let server = Server::start_in("space-lab", recordings.path(), &[]);
    // The user's world: space-lab whose camera mast has a `pre_view` position, 25 cm in front of
    // the camera (towards the arm) and 35 cm up its mast.
    let base = server.url.as_str();
    let (status, lab) = pages_support::post_json(
        base,
        "/api/worlds",
        &serde_json::json!({"name": "inspection-lab", "from": "space-lab"}),
    );
    assert_eq!(status, 201, "{lab}");
    let mut doc = lab["document"].clone();
    let mast = doc["classes"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|c| c["name"] == "mast")
        .expect("a mast class");
    mast["positions"] =
        serde_json::json!({"pre_view": {"type": "object", "offset_m": [-0.25, 0.0, 0.35]}});
    let put = pages_support::request(
        base,
        "PUT",
        "/api/worlds/inspection-lab",
        "application/json",
        &doc.to_string(),
    );
    assert_eq!(put.status, 200, "{}", String::from_utf8_lossy(&put.body));
    run_browser_script("verb.mjs", &server);
}
