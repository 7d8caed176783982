//! The crates' layering, from `cargo metadata`: the planning crate sees the action level's
//! interface only (neither the simulated cell nor the c-space engine, directly or through
//! another crate), the knowledge, c-space, action and controller crates stay free of the
//! server's and the viewer's stacks (rerun, tokio, axum), so that their tests build fast, and
//! the controller interface depends on nothing of ours and on no geometry crate, and the
//! session runtime (`wismo-runtime`) sits between the lower crates and the HTTP crate
//! (`wismo`) with no HTTP stack of its own.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::{BTreeMap, BTreeSet};

use wismo_tests::{output_of, repo_root};

/// Every workspace package's normal (not dev, not build) dependencies, by name.
fn normal_dependencies() -> BTreeMap<String, Vec<String>> {
    let out = output_of(
        std::process::Command::new(env!("CARGO"))
            .current_dir(repo_root())
            .args(["metadata", "--format-version", "1", "--offline"]),
        0,
    );
    let meta: serde_json::Value = serde_json::from_str(&out).unwrap();
    let names: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    meta["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| {
            let deps = n["deps"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| {
                    d["dep_kinds"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|k| k["kind"].is_null())
                })
                .map(|d| names[d["pkg"].as_str().unwrap()].to_owned())
                .collect();
            (names[n["id"].as_str().unwrap()].to_owned(), deps)
        })
        .collect()
}

/// Everything `root` depends on, directly or not, through normal dependencies.
fn closure(deps: &BTreeMap<String, Vec<String>>, root: &str) -> BTreeSet<String> {
    closure_without(deps, root, &[])
}

/// Everything `root` depends on, directly or not, through normal dependencies other than the
/// packages in `skip` (neither they nor what only they bring in are counted).
fn closure_without(
    deps: &BTreeMap<String, Vec<String>>,
    root: &str,
    skip: &[&str],
) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![root.to_owned()];
    while let Some(p) = todo.pop() {
        for d in deps.get(&p).into_iter().flatten() {
            if !skip.contains(&d.as_str()) && seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn the_planning_crate_sees_the_action_interface_only_and_the_lower_crates_no_server_stack() {
    let _machine = wismo_tests::shared();
    let deps = normal_dependencies();
    let planning = closure(&deps, "wismo-planning");
    assert!(planning.contains("wismo-action"), "{planning:?}");
    for forbidden in [
        "wismo-cell",
        "wismo-cspace",
        "wismo-viz",
        "wismo-runtime",
        "wismo",
    ] {
        assert!(
            !planning.contains(forbidden),
            "wismo-planning depends on {forbidden}"
        );
    }
    for lower in [
        "wismo-knowledge",
        "wismo-cspace",
        "wismo-action",
        "wismo-controller",
        "wismo-robot",
    ] {
        let all = closure(&deps, lower);
        for heavy in ["rerun", "tokio", "axum"] {
            assert!(!all.contains(heavy), "{lower} depends on {heavy}");
        }
    }
}

#[test]
fn the_controller_interface_depends_on_no_geometry_crate_and_nothing_of_ours() {
    let _machine = wismo_tests::shared();
    let deps = normal_dependencies();
    assert!(
        deps.contains_key("wismo-controller"),
        "no wismo-controller in the workspace"
    );
    assert!(
        closure(&deps, "wismo-cell").contains("wismo-controller"),
        "the cell's action level is built on the controller interface"
    );
    let all = closure(&deps, "wismo-controller");
    // A controller speaks joints, newtons and seconds; poses are plain arrays.
    for geometry in [
        "nalgebra",
        "parry3d",
        "parry3d-f64",
        "glam",
        "urdf-rs",
        "k",
        "simba",
    ] {
        assert!(
            !all.contains(geometry),
            "wismo-controller depends on {geometry}"
        );
    }
    let ours: Vec<&String> = all.iter().filter(|d| d.starts_with("wismo")).collect();
    assert!(ours.is_empty(), "wismo-controller depends on {ours:?}");
    for runtime in ["tokio", "async-std", "smol", "futures"] {
        assert!(
            !all.contains(runtime),
            "wismo-controller depends on {runtime}"
        );
    }
}

#[test]
fn the_runtime_sits_between_the_lower_crates_and_the_http_crate_with_no_http_stack() {
    let _machine = wismo_tests::shared();
    let deps = normal_dependencies();
    assert!(
        deps.get("wismo")
            .is_some_and(|d| d.iter().any(|d| d == "wismo-runtime")),
        "the HTTP crate is built on the session runtime"
    );
    for lower in [
        "wismo-knowledge",
        "wismo-robot",
        "wismo-cspace",
        "wismo-action",
        "wismo-controller",
        "wismo-cell",
        "wismo-planning",
        "wismo-viz",
        "wismo-runtime",
    ] {
        let all = closure(&deps, lower);
        for upper in ["wismo-runtime", "wismo"] {
            if upper != lower {
                assert!(!all.contains(upper), "{lower} depends on {upper}");
            }
        }
    }
    // The viewer's stack (rerun's gRPC and web-viewer servers, through wismo-viz) brings an HTTP
    // stack of its own; without it, the runtime reaches none: the HTTP layer is the server's.
    let own = closure_without(&deps, "wismo-runtime", &["wismo-viz"]);
    assert!(own.contains("wismo-planning"), "{own:?}");
    for http in [
        "axum",
        "axum-core",
        "hyper",
        "hyper-util",
        "tower",
        "tower-http",
        "tonic",
    ] {
        assert!(!own.contains(http), "wismo-runtime depends on {http}");
    }
}
