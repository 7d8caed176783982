//! One session runtime through the browser: `tests/browser/session.mjs` submits
//! `put, probe_1, freezer` over REST on the classification rules and the (empty) learned folder;
//! it stops needing instruction, the operator opens that session on the workbench page, teaches
//! it and accepts, and the same session completes. `put, probe_2, freezer_b` then completes over
//! REST with no question on that rule set and, on the whole library, on the learned rules rather
//! than the hand-written ones; the rules page shows the learned rules with their firing counts,
//! the operator deletes the demonstration there, and the next plan on the teaching rule set
//! needs instruction again (a fault is armed for it from the page, then it is aborted). The
//! learned rules go to a temporary folder (`--learned`), never into the repository; the logs to
//! the temporary recordings folder. Screenshots: `tests/output/session-*.png`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script};

#[test]
fn a_rest_plan_taught_on_the_page_completes_and_its_rules_run_until_deleted() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning("space-lab", recordings.path(), learned.path(), &[]);
    run_browser_script("session.mjs", &server);

    // The deleted demonstration left no rule behind; its files are still whole rule files.
    for entry in std::fs::read_dir(learned.path()).unwrap().flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|x| x != "rules") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            !text.lines().any(|l| l.trim_start().starts_with("rule ")),
            "{}: {text}",
            path.display()
        );
    }
    // The deletion is recorded with the rules it removed.
    let changes = std::fs::read_to_string(learned.path().join("changes.log")).expect("changes.log");
    assert!(changes.contains("deleted_demonstration"), "{changes}");
    // Four sessions, each with an instruction log that says how it ended; one accept.
    wismo_tests::check_logs_with_one_accept(recordings.path(), 4);
    let (status, _) = server.stop();
    assert!(status.success(), "{status:?}");
}
