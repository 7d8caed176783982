//! Teach-in through the browser: `tests/browser/teach.mjs` drives the teach-in page in headless
//! Debian Chromium. ada teaches `put, probe_1, freezer` while bob watches and is refused
//! control; bob, in a session started before ada's rules existed, teaches the same substrategy
//! with a contradictory grip force, and his review shows the conflict with both rules once ada
//! accepts; then `put, probe_2, freezer_b` runs with no question (a Step, then Run), and a last
//! session is stepped once and aborted. Before all that, carl's session is interrupted by a
//! server crash and resumed on the page of the next server. The learned rules go to a
//! temporary folder (`--learned`), never into the repository; the instruction logs to the
//! temporary recordings folder. Screenshots: `tests/output/teach-*.png`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script_with};

#[test]
fn put_taught_in_the_browser_runs_for_another_probe_without_a_question() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let start = || Server::start_learning("space-lab", recordings.path(), learned.path(), &[]);
    let page = |server: &Server, env: &[(&str, &str)]| {
        run_browser_script_with("teach.mjs", server, env);
    };
    // carl's session is left asking when the server goes down.
    let server = start();
    page(&server, &[("WISMO_PHASE", "interrupt")]);
    drop(server);
    let interrupted: Vec<String> = std::fs::read_dir(recordings.path())
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".log").map(str::to_owned)
        })
        .collect();
    assert_eq!(interrupted.len(), 1, "{interrupted:?}");
    let server = start();
    page(&server, &[("WISMO_RESUME", interrupted[0].as_str())]);

    // ada's accepted rules were written to the learned folder; bob's rejected ones were not.
    // One file per substrategy: the grasp and the put's own steps, read together.
    let put: String = ["grasp_probe.rules", "put_probe_freezer_unit.rules"]
        .iter()
        .map(|f| {
            std::fs::read_to_string(learned.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
        })
        .collect();
    assert!(put.contains("?g isa probe"), "{put}");
    assert!(put.contains("param force_n = ?g.grip_force_n"), "{put}");
    assert!(!put.contains("force_n = 12"), "{put}");
    // Six sessions (carl's resumed), each with a log that says how it ended.
    // ada accepted, bob rejected.
    wismo_tests::check_logs_with_one_accept(&server.recordings, 6);
    let logs = wismo_tests::instruction_logs(&server.recordings);
    // bob's contradiction and the insert that followed the put's prediction were rejected.
    assert_eq!(
        logs.iter()
            .filter(|text| text.contains(r#""type":"rejected""#))
            .count(),
        2
    );
    // The insert's log has the prediction followed, naming the substrategy and its rule.
    let followed: Vec<&String> = logs
        .iter()
        .filter(|text| text.contains(r#""type":"followed""#))
        .collect();
    assert_eq!(followed.len(), 1, "{logs:#?}");
    assert!(followed[0].contains("insert"), "{}", followed[0]);
    assert!(
        followed[0].contains(r#""substrategy":"put_probe_freezer_unit""#),
        "{}",
        followed[0]
    );
    assert_eq!(
        logs.iter()
            .filter(|text| text.contains(r#""status":"aborted""#))
            .count(),
        2
    );
}
