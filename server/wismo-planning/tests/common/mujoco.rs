//! The MuJoCo cell (`tests/mujoco/cell.py`) as the tests start it: a Python process serving
//! the driver protocol on a loopback port, built from the cell scene of a world (possibly
//! edited: the actual cell differing from the model), and the action level over its client.
#![allow(clippy::expect_used, clippy::unwrap_used, dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

use wismo_cell::protocol::{CellScene, ClientOptions, DriverClient, cell_scene};
use wismo_cell::{CellConfig, CellScenes, ControlledCell};
use wismo_planning::{Caps, Session};
use wismo_robot::{Operation, World};

use crate::common::{operators, root, rules};

/// The action level over the MuJoCo cell.
pub type MujocoCell = ControlledCell<DriverClient>;

/// A running MuJoCo cell: the child process, ended when this is dropped.
pub struct MujocoProcess {
    child: Child,
    /// Where it listens.
    pub url: String,
    _scene: tempfile::TempDir,
}

impl MujocoProcess {
    /// The process's id (for the fault tests, which stop or end it mid-motion).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends the process `signal` (`STOP`, `CONT`, `KILL`) by its id.
    pub fn signal(&self, signal: &str) {
        let ok = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(self.pid().to_string())
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -{signal} {}", self.pid());
    }
}

impl Drop for MujocoProcess {
    fn drop(&mut self) {
        // This process started it; it ends it by its id (a stopped one is continued first).
        let _ = Command::new("kill")
            .args(["-CONT", &self.child.id().to_string()])
            .status();
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the MuJoCo cell on `scene`. Fails loudly, saying how to install it, when Python or
/// MuJoCo is missing (`.ci/run` installs both).
pub fn start(scene: &CellScene) -> MujocoProcess {
    start_paced(scene, None)
}

/// Starts the MuJoCo cell on `scene`, paced to `speed` times the wall clock (`None`: as fast
/// as it can).
pub fn start_paced(scene: &CellScene, speed: Option<f64>) -> MujocoProcess {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.json");
    std::fs::write(&path, serde_json::to_string_pretty(scene).unwrap()).unwrap();
    let script = root().join("tests/mujoco/cell.py");
    let mut child = Command::new("python3")
        .arg(&script)
        .arg("--scene")
        .arg(&path)
        .args(["--port", "0"])
        .args(speed.map(|s| format!("--speed={s}")))
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3 runs the MuJoCo cell (install: pip install mujoco==4.2.0)");
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let Some(url) = line.trim().strip_prefix("listening on ") else {
        let _ = child.kill();
        let status = child.wait().unwrap();
        panic!(
            "the MuJoCo cell did not start ({status}; is `mujoco` installed? \
             pip install mujoco==4.2.0, as .ci/run does): {line:?}"
        );
    };
    MujocoProcess {
        url: url.to_owned(),
        child,
        _scene: dir,
    }
}

/// The scene of `world` as the MuJoCo cell builds it (friction: the cell configuration's).
pub fn scene(world: &World) -> CellScene {
    cell_scene(world, CellConfig::default().friction)
}

/// The action level of `world` over a client of `cell`.
pub fn action_level(world: &World, cell: &MujocoProcess) -> MujocoCell {
    let client = DriverClient::connect(
        &cell.url,
        ClientOptions {
            answer_timeout: Duration::from_secs(30),
            feedback_timeout: Duration::from_secs(10),
        },
    )
    .unwrap();
    let mut client = client;
    // The cell's perception (when its scene asks for it) is tracked as the world's radar.
    if let Some(spec) = world.radar() {
        client.set_radar(spec.clone());
    }
    let cfg = CellConfig::default();
    let scenes = CellScenes::for_world(world, &cfg.cspace).unwrap();
    ControlledCell::over(client, world, cfg, scenes).unwrap()
}

/// A session running `plan` in `world` on the MuJoCo cell with the shipped rules.
pub fn session(
    world: &Arc<World>,
    cell: &MujocoProcess,
    plan: Vec<Operation>,
) -> Session<MujocoCell> {
    Session::new(
        world.clone(),
        &rules(),
        &operators(),
        action_level(world, cell),
        plan,
        Caps::default(),
    )
    .unwrap()
}
