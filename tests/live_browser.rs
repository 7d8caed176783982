//! The live view after some use, in a real browser (`tests/browser/live.mjs`): three sessions,
//! then a reload, a second tab and a return from the rules page each show the cell — the arm,
//! the freezers, the rack — although the server's live history (kept small here,
//! `--live-history-mib 8`) has dropped the stream's oldest rows; and no request of the pages or
//! the viewer leaves the workbench's origin.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing: `.ci/run`
//! installs them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script};

#[test]
fn a_late_viewer_sees_the_cell_and_nothing_leaves_the_workbench() {
    let _machine = wismo_tests::shared();
    // 8 MiB of live history: three sessions of the space lab stream more than that, so the
    // gRPC server drops old rows before the page is reloaded (without the keyframes, the
    // second tab then showed the shapes at the origin and no arm).
    let server = Server::start("space-lab", &["--no-recording", "--live-history-mib", "8"]);
    run_browser_script("live.mjs", &server);
    let (exit, _) = server.stop();
    assert!(exit.success(), "wismo exits cleanly on SIGTERM: {exit}");
}
