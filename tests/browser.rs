//! The workbench in a real browser: headless Debian Chromium driven by `playwright-core`
//! (`tests/browser/workbench.mjs`) against a server on a free port.
//!
//! This test fails, rather than skips, when node, Chromium or `playwright-core` is missing:
//! `.ci/run` installs them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script};

#[test]
fn workbench_page_lists_the_world_and_renders_the_arm() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &[]);
    run_browser_script("workbench.mjs", &server);

    // Stopping the server flushes the session recording.
    let recordings = server.recordings.clone();
    let (exit, _recordings_dir) = server.stop();
    assert!(exit.success(), "wismo exits cleanly on SIGTERM: {exit}");
    let files: Vec<_> = std::fs::read_dir(&recordings)
        .expect("recordings")
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "rrd"))
        .collect();
    assert_eq!(files.len(), 1, "one recording per session");
    let rrd = std::fs::read(files[0].path()).expect("read recording");
    assert_eq!(&rrd[..4], b"RRF2", "an .rrd file");
    assert!(
        rrd.len() > 1000,
        "the recording has data ({} bytes)",
        rrd.len()
    );
}
