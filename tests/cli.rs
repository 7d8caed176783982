//! Bad input to the `wismo` binary: a clear one-line error on stderr, a non-zero exit code, no
//! panic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;
use wismo_tests::{repo_root, wismo_bin};

fn run(args: &[&str]) -> Output {
    Command::new(wismo_bin())
        .current_dir(repo_root())
        .args(args)
        .output()
        .expect("run wismo")
}

/// `wismo --port 0 --no-recording --world DIR`: the server started on the world in `dir`.
fn serve_world(dir: &Path) -> Output {
    run(&[
        "--port",
        "0",
        "--no-recording",
        "--world",
        &dir.display().to_string(),
    ])
}

/// Checks that `output` is a failure with exactly one line on stderr containing every `needle`.
#[track_caller]
fn check_error(output: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "wismo should fail; stderr: {stderr}"
    );
    assert_eq!(output.status.code(), Some(1), "exit code; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "no panic: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line on stderr, got: {stderr}");
    assert!(
        lines[0].starts_with("error: "),
        "starts with `error: `: {stderr}"
    );
    for needle in needles {
        assert!(
            lines[0].contains(needle),
            "stderr mentions {needle:?}: {stderr}"
        );
    }
}

#[test]
fn unknown_world_name_lists_the_known_worlds() {
    let _machine = wismo_tests::shared();
    let out = run(&[
        "serve",
        "--port",
        "0",
        "--no-recording",
        "--world",
        "no-such-world",
    ]);
    check_error(&out, &["no world named `no-such-world`", "space-lab"]);
}

#[test]
fn missing_world_path_is_an_error() {
    let _machine = wismo_tests::shared();
    let out = run(&[
        "--port",
        "0",
        "--no-recording",
        "--world",
        "/nonexistent/world",
    ]);
    check_error(&out, &["/nonexistent/world"]);
}

#[test]
fn port_in_use_is_an_error() {
    let _machine = wismo_tests::shared();
    let taken = TcpListener::bind("127.0.0.1:0").expect("bind a port");
    let port = taken.local_addr().expect("address").port().to_string();
    let recordings = tempfile::tempdir().expect("temporary folder");
    let out = Command::new(wismo_bin())
        .current_dir(repo_root())
        .args(["serve", "--port", &port, "--recordings"])
        .arg(recordings.path())
        .output()
        .expect("run wismo");
    check_error(&out, &["cannot listen on 127.0.0.1:", &port]);
    // Failing early leaves no recording behind.
    assert_eq!(
        std::fs::read_dir(recordings.path())
            .expect("read folder")
            .count(),
        0
    );
}

#[test]
fn grpc_port_in_use_is_an_error() {
    let _machine = wismo_tests::shared();
    let taken = TcpListener::bind("127.0.0.1:0").expect("bind a port");
    let port = taken.local_addr().expect("address").port().to_string();
    let out = run(&["--port", "0", "--no-recording", "--grpc-port", &port]);
    check_error(&out, &["Rerun gRPC server", &port]);
}

#[test]
fn unknown_option_is_a_usage_error() {
    let _machine = wismo_tests::shared();
    let out = run(&["serve", "--no-such-option"]);
    // clap's usage errors exit with 2 and explain themselves.
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--no-such-option"));
}

/// A copy of `worlds/space-lab/world.json` in a temporary folder, with its URDF path made
/// absolute and `edit` applied to the JSON.
fn broken_world(edit: impl FnOnce(&mut Value, &Path)) -> tempfile::TempDir {
    let src = repo_root().join("worlds/space-lab/world.json");
    let mut world: Value =
        serde_json::from_str(&std::fs::read_to_string(&src).expect("read world")).expect("JSON");
    let urdf = src
        .parent()
        .expect("folder")
        .join(world["robot"]["urdf"].as_str().expect("urdf"));
    world["robot"]["urdf"] =
        Value::String(urdf.canonicalize().expect("urdf").display().to_string());
    let dir = tempfile::tempdir().expect("temporary folder");
    edit(&mut world, dir.path());
    let text = serde_json::to_string_pretty(&world).expect("JSON");
    std::fs::write(dir.path().join("world.json"), text).expect("write world");
    dir
}

#[test]
fn the_unbroken_copy_loads() {
    let _machine = wismo_tests::shared();
    // The fixture itself is sound, so the failures below are caused by the breakage alone.
    let dir = broken_world(|_, _| {});
    wismo_runtime::load_world(dir.path()).expect("an unedited copy of space-lab loads");
}

#[test]
fn malformed_world_file_names_file_field_and_reason() {
    let _machine = wismo_tests::shared();
    let dir = broken_world(|world, _| {
        world["objects"][0]["colour"] = Value::String("red".to_owned());
    });
    let out = serve_world(dir.path());
    check_error(&out, &["world.json", "objects[0]", "colour"]);
}

#[test]
fn world_file_that_is_not_json_is_an_error() {
    let _machine = wismo_tests::shared();
    let dir = broken_world(|_, _| {});
    std::fs::write(dir.path().join("world.json"), "{ \"name\": \"x\", ").expect("write");
    let out = serve_world(dir.path());
    check_error(&out, &["world.json"]);
}

#[test]
fn malformed_urdf_names_the_urdf() {
    let _machine = wismo_tests::shared();
    let dir = broken_world(|world, dir| {
        let urdf = dir.join("broken.urdf");
        std::fs::write(&urdf, "<robot name=\"r3\"><link name=\"base_link\">").expect("write");
        world["robot"]["urdf"] = Value::String(urdf.display().to_string());
    });
    let out = serve_world(dir.path());
    check_error(&out, &["broken.urdf", "URDF"]);
}

#[test]
fn rule_commands_take_folders_as_well_as_files() {
    let _machine = wismo_tests::shared();
    // A folder checks as the `*.rules` files under it, named one by one.
    let mut handling: Vec<String> = std::fs::read_dir(repo_root().join("rules/handling"))
        .expect("rules/handling")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .map(|p| {
            format!(
                "rules/handling/{}",
                p.file_name().unwrap().to_string_lossy()
            )
        })
        .collect();
    handling.sort();
    assert!(handling.len() >= 2, "{handling:?}");
    let mut args = vec!["rules", "check"];
    args.extend(handling.iter().map(String::as_str));
    let by_files = run(&args);
    for folder in ["rules/handling", "rules/handling/"] {
        let by_folder = run(&["rules", "check", folder]);
        assert!(
            by_folder.status.success(),
            "{folder}: {}",
            String::from_utf8_lossy(&by_folder.stderr)
        );
        assert_eq!(by_folder.stdout, by_files.stdout, "{folder}");
    }
    let summary = String::from_utf8_lossy(&by_files.stdout).into_owned();
    assert!(
        summary.contains(&format!("in {} file(s)", handling.len())),
        "{summary}"
    );

    // Folders are searched below, other files are left out, and a diagnostic names the file
    // inside the folder with its line and column.
    let dir = tempfile::tempdir().expect("temporary folder");
    let nested = dir.path().join("a/b");
    std::fs::create_dir_all(&nested).expect("folders");
    std::fs::copy(
        repo_root().join("rules/examples/put-probe.rules"),
        nested.join("put-probe.rules"),
    )
    .expect("copy");
    std::fs::write(dir.path().join("notes.txt"), "not a rule file").expect("write");
    let out = run(&["rules", "check", &dir.path().display().to_string()]);
    assert!(out.status.success(), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("in 1 file(s)"));
    let broken = dir.path().join("a/broken.rules");
    std::fs::write(&broken, "rule r\n  when\n  then ???\n").expect("write");
    let out = run(&["rules", "check", &dir.path().display().to_string()]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&format!("{}:", broken.display())),
        "the diagnostic names {}: {stdout}",
        broken.display()
    );
    std::fs::remove_file(&broken).expect("remove");

    // `rules why` takes a folder too, and explains the same as with the file.
    let facts = "rules/examples/contact.facts";
    let rule = "contact_means_at_grip";
    let why = |rules: &str| run(&["rules", "why", "--rule", rule, "--facts", facts, rules]);
    let with_file = why("rules/examples/put-probe.rules");
    let with_folder = why(&dir.path().display().to_string());
    assert!(with_file.status.success(), "{with_file:?}");
    assert_eq!(with_folder.status.code(), with_file.status.code());
    assert_eq!(
        String::from_utf8_lossy(&with_folder.stdout),
        String::from_utf8_lossy(&with_file.stdout)
    );

    // A folder without rule files and a path that does not exist are one-line errors.
    let empty = tempfile::tempdir().expect("temporary folder");
    let out = run(&["rules", "check", &empty.path().display().to_string()]);
    check_error(
        &out,
        &[
            "no *.rules files under",
            &empty.path().display().to_string(),
        ],
    );
    let out = run(&["rules", "check", "rules/no-such-folder"]);
    check_error(&out, &["rules/no-such-folder", "no such file or folder"]);
}

#[test]
fn run_on_a_controller_that_does_not_answer_is_one_clear_line() {
    let _machine = wismo_tests::shared();
    // A port nobody listens on: the driver protocol's client is refused at once.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("ws://127.0.0.1:{port}/driver");
    let out = run(&["run", "--plan", "stow-probe", "--controller", &url]);
    check_error(&out, &["robot controller", &url, "cannot connect"]);
    let out = run(&[
        "run",
        "--plan",
        "stow-probe",
        "--controller",
        "http://127.0.0.1:1/",
    ]);
    check_error(&out, &["ws://"]);
}
