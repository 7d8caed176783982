//! Trajectory streaming latency over the driver protocol on loopback: from sending a goal to
//! its first feedback (the goal's acceptance included), p50 and p99, against the test peer
//! serving the simulated controller and, when Python has `mujoco`, the MuJoCo cell.
//!
//! `cargo bench -p wismo-cell --bench driver_latency` (figures in BENCHMARKS.md).

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/common/peer.rs"]
mod peer;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wismo_cell::controller::{
    Controller, JointTrajectory, JointTrajectoryClient, Tolerances, TrajectoryGoal, TrajectoryPoint,
};
use wismo_cell::protocol::{ClientOptions, DriverClient, cell_scene};
use wismo_cell::{CellConfig, SimController};
use wismo_robot::World;

const GOALS: usize = 1000;

/// A 20 ms goal: the arm turns J1 by a milliradian and back.
fn goal(client: &DriverClient) -> TrajectoryGoal {
    let state = client.joint_state().unwrap();
    let q = state.positions_rad.clone();
    let mut q1 = q.clone();
    q1[0] += 1e-3;
    let point = |positions_rad: Vec<f64>, t: f64| TrajectoryPoint {
        positions_rad,
        velocities_rad_s: Vec::new(),
        accelerations_rad_s2: Vec::new(),
        time_from_start_s: t,
    };
    TrajectoryGoal {
        trajectory: JointTrajectory {
            joint_names: client.joint_names(),
            points: vec![point(q.clone(), 0.0), point(q1, 0.01), point(q, 0.02)],
        },
        tolerances: Tolerances::default(),
        guard: None,
        start_s: 0.0,
    }
}

fn measure(name: &str, url: &str) {
    let mut client = DriverClient::connect(url, ClientOptions::default()).unwrap();
    let mut samples = Vec::with_capacity(GOALS);
    let mut accepted = Vec::with_capacity(GOALS);
    for _ in 0..GOALS {
        let g = goal(&client);
        let sent = Instant::now();
        client.send_goal(g).unwrap();
        accepted.push(sent.elapsed());
        client.next_feedback().unwrap();
        samples.push(sent.elapsed());
        while !client.next_feedback().unwrap().status.is_final() {}
    }
    client.stop().unwrap();
    samples.sort();
    accepted.sort();
    let at = |p: f64| samples[((samples.len() as f64 * p) as usize).min(samples.len() - 1)];
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "{name}: goal sent -> first feedback over {GOALS} goals: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        ms(at(0.5)),
        ms(at(0.99)),
        ms(samples[samples.len() - 1])
    );
    println!(
        "{name}: goal sent -> accepted: p50 {:.3} ms, p99 {:.3} ms",
        ms(accepted[accepted.len() / 2]),
        ms(accepted[accepted.len() * 99 / 100])
    );
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let world = World::load(&root.join("worlds/space-lab")).unwrap();
    let peer = peer::Peer::spawn(
        SimController::new(&world, CellConfig::default()),
        peer::Misbehave::Nothing,
    );
    measure("test peer (simulated controller)", &peer.url);

    let has_mujoco = Command::new("python3")
        .args(["-c", "import mujoco"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_mujoco {
        println!("MuJoCo cell: skipped (python3 cannot import mujoco)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    let text = serde_json::to_string(&cell_scene(&world, CellConfig::default().friction)).unwrap();
    std::fs::write(&scene, text).unwrap();
    let mut child = Command::new("python3")
        .arg(root.join("tests/mujoco/cell.py"))
        .arg("--scene")
        .arg(&scene)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_owned();
    measure("MuJoCo cell", &url);
    // This bench started the cell; it ends it by its id.
    let _ = child.kill();
    let _ = child.wait();
}
