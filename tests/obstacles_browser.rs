//! Moving obstacles from the browser: `tests/browser/obstacles.mjs` drops a box from the
//! workbench page's top view of the table while the arm crosses it (server in real time), checks the page reports the new path spliced in without a stop and the plan
//! completing, then drags and removes the box. Screenshots: `tests/output/obstacle-*.png`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::path::Path;
use std::process::Command;

use wismo_tests::{Server, output_dir, repo_root};

#[test]
fn a_box_dropped_from_the_page_is_avoided_and_can_be_moved_and_removed() {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".to_owned());
    assert!(Path::new(&chromium).exists(), "{chromium} is missing");
    let browser_dir = repo_root().join("tests/browser");
    assert!(
        browser_dir.join("node_modules/playwright-core").is_dir(),
        "playwright-core is missing: run `npm ci` in tests/browser"
    );
    let server = Server::start("space-lab", &["--speed", "1", "--no-recording"]);
    let status = Command::new("node")
        .arg(browser_dir.join("obstacles.mjs"))
        .current_dir(repo_root())
        .env("WISMO_URL", server.page_url())
        .env("WISMO_TOKEN", wismo_tests::TEST_TOKEN)
        .env("WISMO_OUTPUT_DIR", output_dir())
        .env("CHROMIUM", &chromium)
        .status()
        .expect("run node");
    assert!(
        status.success(),
        "the browser obstacle scenario failed ({status})"
    );
    let (status, _) = server.stop();
    assert!(status.success(), "{status:?}");
}
