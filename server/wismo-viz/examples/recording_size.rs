//! Recording size of a synthetic session shaped like `stow-all`, written with the compact file
//! batching and with the live stream's batching (how recordings were written before), and, if the
//! `rerun` CLI is on the `PATH`, the ratio to what `rerun rrd optimize` makes of each file.
//!
//! `cargo run --release -p wismo-viz --example recording_size -- [OPERATIONS] [OUT_DIR]`
//!
//! Each batching is measured twice: with arm states sent as fast as possible (an unpaced cell)
//! and at the simulated rate (a paced cell, as in the live workbench; this takes the simulated
//! duration in wall time).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)] // A measurement tool.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use wismo_viz::{FileBatching, SessionRecording, Viz, VizCommand, VizConfig};

fn record(
    dir: &Path,
    operations: usize,
    batching: FileBatching,
    paced: bool,
) -> (std::path::PathBuf, f64) {
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo".to_owned(),
        recording_name: "server".to_owned(),
        grpc: None,
        recording_path: None,
    })
    .unwrap();
    viz.send(VizCommand::LogWorld(Arc::new(common::scene())));
    let path = dir.join(format!("stow-all-{batching:?}-paced-{paced}.rrd"));
    let session = viz
        .begin_session(&SessionRecording {
            recording_id: format!("stow-all-{batching:?}-paced-{paced}"),
            name: "stow-all (synthetic)".to_owned(),
            recording_path: Some(path.clone()),
            batching,
            world: None,
        })
        .unwrap();
    let sent = common::record_stow_all(&session, operations, paced);
    session.finish_blocking(Duration::from_secs(120)).unwrap();
    (path, sent.duration_s)
}

fn optimized_size(path: &Path) -> Option<u64> {
    let out = path.with_extension("optimized.rrd");
    let status = std::process::Command::new("rerun")
        .args(["rrd", "optimize"])
        .arg(path)
        .arg("-o")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .ok()?;
    status
        .success()
        .then(|| std::fs::metadata(&out).ok().map(|m| m.len()))
        .flatten()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let operations: usize = args.next().map_or(8, |a| a.parse().expect("OPERATIONS"));
    let keep = args.next();
    let temp = tempfile::tempdir().unwrap();
    let dir = keep.as_deref().map_or(temp.path(), Path::new);
    std::fs::create_dir_all(dir).unwrap();
    println!("synthetic stow-all, {operations} operations");
    println!(
        "batching    | paced | sim s | bytes     | KiB per sim s | chunks | optimized bytes | ratio"
    );
    for (batching, paced) in [
        (FileBatching::LowLatency, false),
        (FileBatching::LowLatency, true),
        (FileBatching::Compact, false),
        (FileBatching::Compact, true),
    ] {
        let (path, duration_s) = record(dir, operations, batching, paced);
        let bytes = std::fs::metadata(&path).unwrap().len();
        let chunks = common::decode(&path).chunks.len();
        let optimized = optimized_size(&path);
        println!(
            "{:<11} | {:5} | {:5.1} | {:9} | {:13.1} | {:6} | {:>15} | {}",
            format!("{batching:?}"),
            paced,
            duration_s,
            bytes,
            bytes as f64 / 1024.0 / duration_s,
            chunks,
            optimized.map_or("-".to_owned(), |o| o.to_string()),
            optimized.map_or("-".to_owned(), |o| format!(
                "{:.2}",
                bytes as f64 / o as f64
            )),
        );
    }
}
