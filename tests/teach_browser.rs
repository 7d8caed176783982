//! Teach-in through the browser: `tests/browser/teach.mjs` teaches `put, probe_1, freezer` on
//! the teach-in page (headless Debian Chromium) and then checks that `put, probe_2, freezer_b`
//! runs with no question. The learned rules go to a temporary folder (`--learned`), never into
//! the repository; the instruction log to the temporary recordings folder.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::path::Path;
use std::process::Command;

use wismo_tests::{Server, output_dir, repo_root};

fn chromium() -> String {
    std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".to_owned())
}

#[test]
fn put_taught_in_the_browser_runs_for_another_probe_without_a_question() {
    let node = Command::new("node").arg("--version").output();
    assert!(node.as_ref().is_ok_and(|o| o.status.success()), "node is missing ({node:?})");
    assert!(Path::new(&chromium()).exists(), "{} is missing", chromium());
    let browser_dir = repo_root().join("tests/browser");
    assert!(
        browser_dir.join("node_modules/playwright-core").is_dir(),
        "playwright-core is missing: run `npm ci` in tests/browser"
    );

    let learned = tempfile::tempdir().unwrap();
    let learned_arg = learned.path().to_str().unwrap().to_owned();
    let server = Server::start("space-lab", &["--learned", &learned_arg]);
    let status = Command::new("node")
        .arg(browser_dir.join("teach.mjs"))
        .current_dir(repo_root())
        .env("WISMO_URL", &server.url)
        .env("WISMO_OUTPUT_DIR", output_dir())
        .env("CHROMIUM", chromium())
        .status()
        .expect("run node");
    assert!(status.success(), "the browser teach-in failed ({status})");

    // The accepted rules were written to the learned folder, and both sessions left a log.
    let put = std::fs::read_to_string(learned.path().join("put.rules")).expect("put.rules");
    assert!(put.contains("?g isa probe"), "{put}");
    let logs: Vec<_> = std::fs::read_dir(&server.recordings)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "log"))
        .collect();
    assert_eq!(logs.len(), 2, "one instruction log per session");
    for l in &logs {
        let text = std::fs::read_to_string(l.path()).unwrap();
        assert!(text.contains("finished"), "{}: {text}", l.path().display());
    }
}
