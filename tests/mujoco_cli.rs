//! `wismo run --controller` end to end on the independent physics cell: the world's cell scene
//! written by `wismo cell-scene`, the MuJoCo cell (`tests/mujoco/cell.py`) started on it, and
//! a plan run over the driver protocol that executes the elementary actions of the same plan on
//! the in-process simulator.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use wismo_tests::{repo_root, wismo_json, wismo_out};

/// A running MuJoCo cell, ended when dropped.
struct Cell(Child);

impl Drop for Cell {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the MuJoCo cell on the scene file `scene`; its URL.
fn start_cell(scene: &std::path::Path) -> (Cell, String) {
    let mut child = Command::new("python3")
        .arg(repo_root().join("tests/mujoco/cell.py"))
        .arg("--scene")
        .arg(scene)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3 runs the MuJoCo cell (pip install mujoco==4.2.0, as .ci/run does)");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let cell = Cell(child);
    let url = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("the MuJoCo cell did not start: {line:?}"))
        .to_owned();
    (cell, url)
}

/// The elementary actions of a `wismo run --json` report, in order.
fn actions(report: &serde_json::Value) -> Vec<serde_json::Value> {
    report["report"]
        .as_array()
        .expect("the report's actions")
        .iter()
        .map(|a| a["action"].clone())
        .collect()
}

#[test]
fn a_plan_run_over_the_driver_protocol_on_mujoco_executes_the_simulators_actions() {
    let _machine = wismo_tests::alone();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    let scene_arg = scene.to_str().unwrap();
    wismo_out(
        &[
            "cell-scene",
            "--world",
            "space-lab",
            "--perception",
            "--out",
            scene_arg,
        ],
        0,
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scene).unwrap()).unwrap();
    assert_eq!(written["world"], "space-lab");
    assert!(written["perception_period_s"].as_f64().unwrap() > 0.0);
    let bodies = written["bodies"].as_array().unwrap();
    assert!(bodies.iter().any(|b| b["name"] == "probe_1"), "{bodies:?}");
    let (_cell, url) = start_cell(&scene);
    let run = ["run", "--world", "space-lab", "--plan", "stow-probe"];
    let mut on_mujoco = run.to_vec();
    on_mujoco.extend(["--controller", &url]);
    let mujoco = wismo_json(&on_mujoco, 0);
    assert_eq!(mujoco["state"], "completed", "{mujoco}");
    let simulator = wismo_json(&run, 0);
    assert_eq!(simulator["state"], "completed", "{simulator}");
    assert_eq!(
        mujoco["operations_completed"],
        simulator["operations_completed"]
    );
    assert_eq!(actions(&mujoco), actions(&simulator));
    assert_eq!(mujoco["final_state"], simulator["final_state"]);
    // Each cell keeps its own clock: MuJoCo's physics settles the grips and fine motions a
    // little longer.
    let (t_mujoco, t_sim) = (
        mujoco["simulated_s"].as_f64().unwrap(),
        simulator["simulated_s"].as_f64().unwrap(),
    );
    assert!(
        (t_mujoco - t_sim).abs() < 0.05 * t_sim,
        "{t_mujoco} s vs {t_sim} s"
    );
}

#[test]
fn a_bad_cell_scene_request_is_one_clear_line() {
    let _machine = wismo_tests::shared();
    let err = wismo_out(&["cell-scene", "--world", "space-lab", "--friction=-1"], 1);
    assert!(err.is_empty(), "nothing on stdout: {err}");
    let out = Command::new(wismo_tests::wismo_bin())
        .current_dir(repo_root())
        .args(["cell-scene", "--world", "no-such-world"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no-such-world"), "{stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
}
