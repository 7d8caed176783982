//! The rules and recordings pages in a real browser: headless Debian Chromium driven by
//! `playwright-core` (`tests/browser/pages.mjs`) against a server with a temporary recordings
//! folder in which a plan session and a teaching session (taught over REST) have run.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod pages_support;

use std::path::Path;
use std::process::Command;

use pages_support::{run_plan, teach_put};
use wismo_tests::{Server, output_dir, repo_root};

fn chromium() -> String {
    std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".to_owned())
}

#[test]
fn rules_and_recordings_pages_show_provenance_the_graph_and_open_a_recording() {
    let node = Command::new("node").arg("--version").output();
    assert!(
        node.as_ref().is_ok_and(|o| o.status.success()),
        "node is missing ({node:?}): run .ci/run or install nodejs"
    );
    assert!(Path::new(&chromium()).exists(), "{} is missing", chromium());
    let browser_dir = repo_root().join("tests/browser");
    assert!(
        browser_dir.join("node_modules/playwright-core").is_dir(),
        "playwright-core is missing: run `npm ci` in tests/browser"
    );

    let recordings = tempfile::tempdir().unwrap();
    let learned = tempfile::tempdir().unwrap();
    let learned_arg = learned.path().to_str().unwrap().to_owned();
    let server = Server::start_in("space-lab", recordings.path(), &["--learned", &learned_arg]);
    let done = run_plan(&server.url, "put, probe_2, freezer_b\n");
    assert_eq!(done["state"], "completed", "{done}");
    let taught = teach_put(&server.url);
    assert_eq!(taught["state"], "completed");

    let status = Command::new("node")
        .arg(browser_dir.join("pages.mjs"))
        .current_dir(repo_root())
        .env("WISMO_URL", server.page_url())
        .env("WISMO_TOKEN", wismo_tests::TEST_TOKEN)
        .env("WISMO_OUTPUT_DIR", output_dir())
        .env("CHROMIUM", chromium())
        .status()
        .expect("run node");
    assert!(
        status.success(),
        "the browser checks failed ({status}); see the output above"
    );
    // The page's "re-create" button made the teaching session's recording.
    let name = Path::new(taught["log_path"].as_str().unwrap())
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let rrd = std::fs::read(recordings.path().join(format!("{name}.rrd"))).unwrap();
    assert_eq!(&rrd[..4], b"RRF2");
}
