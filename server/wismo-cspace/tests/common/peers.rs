//! What the comparisons with peer libraries share (`#[path]`-included by the benchmark examples
//! and by `completeness.rs`): poses, robot primitives and obstacles as JSON in FCL's conventions
//! for the Python scripts in `benches/`, the primitives each arm axis moves, running a script
//! and reading its one JSON line of results, and the median timing the tables print.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use nalgebra::Vector3;
use parry3d_f64::shape::SharedShape;
use serde_json::{Value, json};
use wismo_cspace::ExactObstacle;
use wismo_robot::{Iso3, Joints, Robot, Shape};

/// A pose as the scripts read it: `[x, y, z, qx, qy, qz, qw]`.
pub fn pose_json(p: &Iso3) -> Value {
    let t = p.translation.vector;
    let q = p.rotation.coords; // x, y, z, w
    json!([t.x, t.y, t.z, q[0], q[1], q[2], q[3]])
}

/// A robot primitive as the scripts read it (capsules and cylinders along z, as in FCL).
pub fn shape_json(s: &Shape) -> Value {
    match *s {
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => json!({"kind": "capsule", "radius_m": radius_m, "half_length_m": half_length_m}),
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => json!({"kind": "cylinder", "radius_m": radius_m, "half_length_m": half_length_m}),
        Shape::Box { half_extents_m: h } => {
            json!({"kind": "box", "half_extents_m": [h.x, h.y, h.z]})
        }
        Shape::Sphere { radius_m } => json!({"kind": "sphere", "radius_m": radius_m}),
    }
}

/// An obstacle in FCL's conventions (cylinders along z; parry's are along y), with its name and
/// pose. An error for a shape FCL has no counterpart of.
pub fn obstacle_json(o: &ExactObstacle) -> Result<Value, String> {
    let s: &SharedShape = &o.shape;
    let mut v = if let Some(c) = s.as_cuboid() {
        let h = c.half_extents;
        json!({"kind": "box", "half_extents_m": [h.x, h.y, h.z], "pose": pose_json(&o.world_from_shape)})
    } else if let Some(c) = s.as_cylinder() {
        let z_to_y = Iso3::rotation(Vector3::x() * -std::f64::consts::FRAC_PI_2);
        json!({"kind": "cylinder", "radius_m": c.radius, "half_length_m": c.half_height,
               "pose": pose_json(&(o.world_from_shape * z_to_y))})
    } else if let Some(b) = s.as_ball() {
        json!({"kind": "sphere", "radius_m": b.radius, "pose": pose_json(&o.world_from_shape)})
    } else {
        return Err(format!("{}: no FCL counterpart for this shape", o.name));
    };
    v["name"] = json!(o.name);
    Ok(v)
}

/// For each primitive of `robot.placed_shapes`, which joints move it, found by moving each joint
/// alone from the zero configuration.
pub fn moved_by(robot: &Robot, width_m: f64) -> Vec<[bool; 6]> {
    let q0: Joints = [0.0; 6];
    let p0 = robot.placed_shapes(&q0, width_m);
    (0..p0.len())
        .map(|k| {
            std::array::from_fn(|j| {
                let mut q = q0;
                q[j] = 0.3;
                let b = &robot.placed_shapes(&q, width_m)[k];
                (p0[k].world_from_shape.translation.vector - b.world_from_shape.translation.vector)
                    .norm()
                    > 1e-9
                    || p0[k]
                        .world_from_shape
                        .rotation
                        .angle_to(&b.world_from_shape.rotation)
                        > 1e-9
            })
        })
        .collect()
}

/// Indices (into `placed_shapes`) of the primitives some arm axis moves, as the check uses them.
pub fn moving_shapes(robot: &Robot, width_m: f64) -> Vec<usize> {
    moved_by(robot, width_m)
        .iter()
        .enumerate()
        .filter(|(_, by)| by.iter().any(|&m| m))
        .map(|(k, _)| k)
        .collect()
}

/// The median of `v` (the upper one of an even count). Panics on an empty `v`.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median wall time of `n` runs of `f`, seconds.
pub fn time_n(n: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..n)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// The path of a script in `benches/`.
pub fn script_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches")
        .join(name)
}

/// A script's result: the last line of its output that starts with `{`, as JSON. `peer` names
/// the script in the error when there is none.
pub fn last_json_line(stdout: &[u8], peer: &str) -> Result<Value, String> {
    let text = String::from_utf8_lossy(stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .ok_or_else(|| format!("no JSON from the {peer} script"))?;
    serde_json::from_str(line).map_err(|e| e.to_string())
}

/// Runs `benches/<name>` with python3 on `input` and reads its result ([`last_json_line`]).
/// An error, with the last line of its stderr, if it cannot start or fails.
pub fn run_script(name: &str, input: &Path, peer: &str) -> Result<Value, String> {
    let script = script_path(name);
    let out = Command::new("python3")
        .arg(&script)
        .arg(input)
        .output()
        .map_err(|e| format!("python3: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ));
    }
    last_json_line(&out.stdout, peer)
}
