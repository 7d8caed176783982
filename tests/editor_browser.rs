//! The cell editor through the browser: `tests/browser/editor.mjs` builds a new cell with the
//! editor page only — an empty world for the MANUTEC r3, its classes and objects (one from an
//! uploaded STL), positions taken by jogging, slots, a plan composed in the plan editor —
//! then teaches `put` on it on the workbench and runs the second put without a question. Here,
//! after the browser part: the learned rules are in the temporary learned folder, and the
//! saved world runs its plan from the command line on its own. Screenshots:
//! `tests/output/editor-*.png`.
//!
//! Fails, rather than skips, when node, Chromium or `playwright-core` is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_tests::{Server, run_browser_script, wismo_json};

#[test]
fn a_cell_built_in_the_editor_is_taught_run_and_loads_from_the_command_line() {
    let _machine = wismo_tests::shared();
    let worlds = tempfile::tempdir().unwrap();
    let learned = tempfile::tempdir().unwrap();
    let worlds_arg = worlds.path().display().to_string();
    let learned_arg = learned.path().display().to_string();
    let server = Server::start(
        "space-lab",
        &[
            "--no-recording",
            "--worlds",
            &worlds_arg,
            "--learned",
            &learned_arg,
        ],
    );
    run_browser_script("editor.mjs", &server);
    drop(server);

    let cell = worlds.path().join("vial-cell");
    assert!(cell.join("world.json").is_file());
    assert!(
        cell.join("parts/post.stl").is_file(),
        "the uploaded part is kept beside the world"
    );
    let taught: String = ["grasp_vial.rules", "put_vial_tray.rules"]
        .iter()
        .map(|f| {
            std::fs::read_to_string(learned.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
        })
        .collect();
    assert!(taught.contains("?g isa vial"), "{taught}");
    assert!(
        taught.contains("param force_n = ?g.grip_force_n"),
        "{taught}"
    );

    // The saved world on its own, with the rules taught on it: the plan composed in the editor.
    let (cell_arg, learned_arg) = (
        cell.display().to_string(),
        learned.path().display().to_string(),
    );
    let report = wismo_json(
        &[
            "run",
            "--world",
            &cell_arg,
            "--plan",
            "two-vials",
            "--speed",
            "0",
            "--learned",
            &learned_arg,
        ],
        0,
    );
    assert_eq!(report["world"], "vial-cell", "{report}");
    assert_eq!(report["state"], "completed", "{report}");
    assert_eq!(report["operations_completed"], 2, "{report}");
    let final_state = report["final_state"].to_string();
    assert!(
        final_state.contains(r#"["vial_1.location","tray_1"]"#)
            && final_state.contains(r#"["vial_2.location","tray_1"]"#),
        "{final_state}"
    );
}
