//! The recordings page opens a session at an operation, in a real browser: headless Debian
//! Chromium driven by `playwright-core` (`tests/browser/recordings.mjs`) against a server in
//! which a two-operation plan session has run. The embedded viewer loads the session's own
//! recording with its review layout and its time cursor at the chosen operation's start;
//! screenshots in `tests/output/`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.
//!
//! The viewer (0.36.3) ignores the `#when=` fragment for an `.rrd` opened with `?url=`; the page
//! sets the cursor through the viewer's `WebHandle`, and the script reads it back from there
//! (`tests/output/recordings_operation_1.png`, `recordings_operation_2.png`).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::pages_support;

use pages_support::run_plan;
use wismo_tests::{Server, run_browser_script_with};

#[test]
fn the_recordings_page_opens_a_session_at_an_operation_in_the_laid_out_viewer() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning("space-lab", recordings.path(), learned.path(), &[]);
    let done = run_plan(
        &server.url,
        "put, probe_1, freezer\ninsert, probe_3, satellite\n",
    );
    assert_eq!(done["state"], "completed", "{}", done["reason"]);
    let name = done["name"].as_str().unwrap().to_owned();
    run_browser_script_with("recordings.mjs", &server, &[("WISMO_SESSION", &name)]);
}
