//! One set of features for the binary and the workspace: every crate the binary compiles is
//! asked for the same features whether the binary is built alone (`cargo build --release`, the
//! README's `cargo run --release`) or with the whole workspace (`cargo test --workspace`, a
//! workspace build with benches and examples). Otherwise the second build compiles everything
//! above the crate whose features differ again (ten minutes on two cores for a release build);
//! `server/wismo-runtime/Cargo.toml` asks for the features the workspace turns on.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::{BTreeMap, BTreeSet};

use wismo_tests::{output_of, repo_root};

/// The features of every package in a `cargo tree` of `args`, by `name version`.
fn features(args: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let out = output_of(
        std::process::Command::new(env!("CARGO"))
            .current_dir(repo_root())
            .args(["tree", "--offline", "--locked", "--prefix", "none"])
            .args(["--format", "{p}|{f}"])
            .args(args),
        0,
    );
    let mut by_package: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in out.lines() {
        let Some((package, feats)) = line.split_once('|') else {
            continue;
        };
        // `name vX.Y.Z (path)` and `(*)` marks: the name and version identify the package.
        let id: Vec<&str> = package.split_whitespace().take(2).collect();
        let entry = by_package.entry(id.join(" ")).or_default();
        entry.extend(
            feats
                .trim_end_matches(" (*)")
                .split(',')
                .map(str::trim)
                .filter(|f| !f.is_empty() && *f != "(*)")
                .map(str::to_owned),
        );
    }
    by_package
}

#[test]
fn the_binary_alone_and_the_workspace_ask_for_the_same_features() {
    let _machine = wismo_tests::shared();
    let binary = features(&["-p", "wismo", "--edges", "normal,build"]);
    let workspace = features(&["--workspace", "--edges", "normal,build,dev"]);
    assert!(
        binary.len() > 300,
        "the binary's tree has {} packages",
        binary.len()
    );
    let differing: Vec<String> = binary
        .iter()
        .filter_map(|(package, feats)| {
            let all = workspace.get(package)?;
            (all != feats).then(|| {
                format!(
                    "{package}: the workspace also asks for {:?}, the binary alone also for {:?}",
                    all.difference(feats).collect::<Vec<_>>(),
                    feats.difference(all).collect::<Vec<_>>()
                )
            })
        })
        .collect();
    assert!(
        differing.is_empty(),
        "features differ (ask for them in server/wismo-runtime/Cargo.toml):\n{}",
        differing.join("\n")
    );
}
