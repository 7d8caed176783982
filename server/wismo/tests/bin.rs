//! The binary starts and knows its subcommands. (Being an integration test of this package, it
//! also makes `cargo test --workspace` build `target/<profile>/wismo` for the CLI and browser
//! tests in `wismo-tests`.)

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::process::Command;

#[test]
fn help_lists_serve_and_its_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_wismo"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for word in ["serve", "--world", "--port", "--bind"] {
        assert!(help.contains(word), "--help mentions {word}: {help}");
    }
}
