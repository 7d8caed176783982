//! The workspace-level tests of the workbench, one module per file: the CLI, HTTP, WebSocket
//! and headless-Chromium browser tests, the codemap's and the layering's checks. One test
//! binary, so the server and the viewer's stack are linked once; `cargo test --workspace --test
//! suite -- <module>::` runs one file's tests.
//!
//! Tests of one binary run on parallel threads. The tests whose assertions race the server's
//! clock (a box dropped while the arm crosses it, in real time; the twenty-client load; the
//! MuJoCo cell's own clock) run alone ([`wismo_tests::alone`]); every other test, the
//! Chromium and kill -9 ones included, shares the machine with one other
//! ([`wismo_tests::shared`], taken by the server helper and the CLI helpers). Each test's
//! wait and run times are printed to its stderr when it ends (`-- --nocapture` shows them).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod pages_support;
mod teach_support;

mod access;
mod browser;
mod cli;
mod codemap;
mod crash;
mod crash_plan;
mod crash_worlds;
mod debug_http;
mod editor_browser;
mod features;
mod field_errors;
mod http;
mod install;
mod jog_http;
mod knowledge_browser;
mod layers;
mod live_browser;
mod load;
mod mujoco_cli;
mod obstacles;
mod obstacles_browser;
mod openapi;
mod operators_http;
mod pages;
mod pages_browser;
mod plan_and_step;
mod plan_check_http;
mod plans;
mod recordings;
mod recordings_browser;
mod rules_edit;
mod rules_reload;
mod session_browser;
mod sessions_http;
mod teach_browser;
mod teach_http;
mod warnings_http;
mod worlds_checks;
mod worlds_http;
