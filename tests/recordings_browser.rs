//! The recordings page opens a session at an operation, in a real browser: headless Debian
//! Chromium driven by `playwright-core` (`tests/browser/recordings.mjs`) against a server in
//! which a two-operation plan session has run. The embedded viewer loads the session's own
//! recording with its review layout and its time cursor at the chosen operation's start;
//! screenshots in `tests/output/`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.
//!
//! Ignored for now: everything up to the time cursor passes (the summary, one button per
//! operation, the viewer on the session's own recording in the review layout, the arm drawn;
//! `tests/output/recordings_operation_2.png`), but the viewer shows operation 1 and operation 2
//! at the same time (0 s): the fragment is not applied to an `.rrd` opened with `?url=`. Run it
//! with `cargo test --workspace --test recordings_browser -- --ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod pages_support;

use pages_support::run_plan;
use wismo_tests::{Server, run_browser_script_with};

#[test]
#[ignore = "the 0.36.3 web viewer opens the recording (review layout, arm drawn) but does not \
            apply the `#when=sim_time@…` time cursor: it stays at 0 s (#17, not done)"]
fn the_recordings_page_opens_a_session_at_an_operation_in_the_laid_out_viewer() {
    let recordings = tempfile::tempdir().unwrap();
    let learned = tempfile::tempdir().unwrap();
    let learned_arg = learned.path().to_str().unwrap().to_owned();
    let server = Server::start_in("space-lab", recordings.path(), &["--learned", &learned_arg]);
    let done = run_plan(
        &server.url,
        "put, probe_1, freezer\ninsert, probe_3, satellite\n",
    );
    assert_eq!(done["state"], "completed", "{}", done["reason"]);
    let name = done["name"].as_str().unwrap().to_owned();
    run_browser_script_with("recordings.mjs", &server, &[("WISMO_SESSION", &name)]);
}
