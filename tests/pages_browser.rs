//! The rules and recordings pages in a real browser: headless Debian Chromium driven by
//! `playwright-core` (`tests/browser/pages.mjs`) against a server with a temporary recordings
//! folder in which a plan session and a teaching session (taught over REST) have run.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::pages_support;

use pages_support::{run_plan, teach_put};
use wismo_tests::{Server, run_browser_script};

#[test]
fn rules_and_recordings_pages_show_provenance_the_graph_and_open_a_recording() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning("space-lab", recordings.path(), learned.path(), &[]);
    let done = run_plan(&server.url, "put, probe_2, freezer_b\n");
    assert_eq!(done["state"], "completed", "{done}");
    let taught = teach_put(&server.url);
    assert_eq!(taught["state"], "completed");

    run_browser_script("pages.mjs", &server);
    // The page's "re-create" button made the teaching session's recording.
    // The session's name is its recording's (the API names no server path).
    let name = taught["name"].as_str().unwrap().to_owned();
    let rrd = std::fs::read(recordings.path().join(format!("{name}.rrd"))).unwrap();
    assert_eq!(&rrd[..4], b"RRF2");
}
