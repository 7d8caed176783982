//! Moving obstacles from the browser: `tests/browser/obstacles.mjs` drops a box from the
//! workbench page's top view of the table while the arm crosses it (server in real time),
//! checks the page reports the new path spliced in without a stop and the plan completing, then
//! drags and removes the box. Screenshots: `tests/output/obstacle-*.png`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script};

#[test]
fn a_box_dropped_from_the_page_is_avoided_and_can_be_moved_and_removed() {
    let _machine = wismo_tests::alone();
    let server = Server::start("space-lab", &["--speed", "1", "--no-recording"]);
    run_browser_script("obstacles.mjs", &server);
    let (status, _) = server.stop();
    assert!(status.success(), "{status:?}");
}
