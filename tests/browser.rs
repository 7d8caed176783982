//! The workbench in a real browser: headless Debian Chromium driven by `playwright-core`
//! (`tests/browser/workbench.mjs`) against a server on a free port.
//!
//! This test fails, rather than skips, when node, Chromium or `playwright-core` is missing:
//! `.ci/run` installs them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::path::Path;
use std::process::Command;

use wismo_tests::{Server, output_dir, repo_root};

fn chromium() -> String {
    std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".to_owned())
}

#[test]
fn workbench_page_lists_the_world_and_renders_the_arm() {
    let node = Command::new("node").arg("--version").output();
    assert!(
        node.as_ref().is_ok_and(|o| o.status.success()),
        "node is missing ({node:?}): run .ci/run or install nodejs"
    );
    assert!(
        Path::new(&chromium()).exists(),
        "{} is missing: run .ci/run or `apt-get install chromium`",
        chromium()
    );
    let browser_dir = repo_root().join("tests/browser");
    assert!(
        browser_dir.join("node_modules/playwright-core").is_dir(),
        "playwright-core is missing: run `npm ci` in tests/browser (or .ci/run)"
    );

    let server = Server::start("space-lab", &[]);
    let status = Command::new("node")
        .arg(browser_dir.join("workbench.mjs"))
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
