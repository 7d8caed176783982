//! The exact check of planned gross motions in space-lab, side by side with FCL (python-fcl, the
//! collision library MoveIt uses) replaying the same configurations against the same shapes.
//!
//! `cargo run --release -p wismo-cspace --example exact_compare` — needs `python3` with PyPI
//! `python-fcl` for the FCL columns (skipped with a note if missing). Writes the replay input to
//! `$TMPDIR/wismo_exact_motions.json` and runs `benches/fcl_compare.py` on it.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use parry3d_f64::shape::SharedShape;
use serde_json::{Value, json};
use wismo_cspace::*;
use wismo_robot::{Iso3, Joints, Robot, Shape, World};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_n(n: usize, mut f: impl FnMut()) -> f64 {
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

fn pose(p: &Iso3) -> Value {
    let t = p.translation.vector;
    let q = p.rotation.coords; // x, y, z, w
    json!([t.x, t.y, t.z, q[0], q[1], q[2], q[3]])
}

fn shape_json(s: &Shape) -> Value {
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

/// An obstacle in FCL's conventions (cylinders along z; parry's are along y).
fn obstacle_json(o: &ExactObstacle) -> Result<Value, String> {
    let s: &SharedShape = &o.shape;
    if let Some(c) = s.as_cuboid() {
        let h = c.half_extents;
        let mut v = json!({"kind": "box", "half_extents_m": [h.x, h.y, h.z]});
        v["pose"] = pose(&o.world_from_shape);
        Ok(v)
    } else if let Some(c) = s.as_cylinder() {
        let z_to_y = Iso3::rotation(nalgebra::Vector3::x() * -std::f64::consts::FRAC_PI_2);
        let mut v =
            json!({"kind": "cylinder", "radius_m": c.radius, "half_length_m": c.half_height});
        v["pose"] = pose(&(o.world_from_shape * z_to_y));
        Ok(v)
    } else if let Some(b) = s.as_ball() {
        let mut v = json!({"kind": "sphere", "radius_m": b.radius});
        v["pose"] = pose(&o.world_from_shape);
        Ok(v)
    } else {
        Err(format!("{}: no FCL counterpart for this shape", o.name))
    }
}

/// Indices (into `placed_shapes`) of the primitives some arm axis moves, as the check uses them.
fn moving_shapes(robot: &Robot) -> Vec<usize> {
    let q0: Joints = [0.0; 6];
    let p0 = robot.placed_shapes(&q0, 0.0);
    let mut moving = vec![false; p0.len()];
    for j in 0..6 {
        let mut q = q0;
        q[j] = 0.3;
        for (k, (a, b)) in p0.iter().zip(robot.placed_shapes(&q, 0.0)).enumerate() {
            if (a.world_from_shape.translation.vector - b.world_from_shape.translation.vector)
                .norm()
                > 1e-9
                || a.world_from_shape
                    .rotation
                    .angle_to(&b.world_from_shape.rotation)
                    > 1e-9
            {
                moving[k] = true;
            }
        }
    }
    (0..p0.len()).filter(|&k| moving[k]).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let world = World::load(&World::locate("space-lab", &root)?)?;
    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false)?;
    let moving = moving_shapes(scene.robot());
    let pairs = [
        ("probe_1.pre", "freezer.pre"),
        ("probe_2.pre", "satellite.pre"),
        ("freezer.pre", "probe_3.pre"),
        ("satellite.pre", "freezer_b.pre"),
        ("probe_3.pre", "freezer_b.pre"),
    ];
    struct Row {
        name: String,
        duration_s: f64,
        report: ExactReport,
        stats: ExactStats,
        fast_s: f64,
        reference_s: f64,
        pairs: usize,
    }
    let mut rows = Vec::new();
    let mut motions = Vec::new();
    for (a, b) in pairs {
        let resolve = |s: &str| -> Result<Iso3, Box<dyn std::error::Error>> {
            let (o, p) = s.split_once('.').ok_or("object.position")?;
            Ok(world.resolve(o, p)?)
        };
        let plan = scene.plan_tool(&resolve(a)?, &resolve(b)?, PlannerKind::Minpot)?;
        let (robot, width, obstacles) = (
            scene.robot(),
            scene.gripper_width_m,
            scene.exact_obstacles(),
        );
        let traj = &plan.trajectory;
        let fast_s = time_n(201, || {
            std::hint::black_box(exact_check(robot, width, obstacles, traj, 0.02));
        });
        let reference_s = time_n(5, || {
            std::hint::black_box(exact_check_reference(robot, width, obstacles, traj, 0.02));
        });
        let (report, stats) = exact_check_with_stats(robot, width, obstacles, traj, 0.02);
        let (reference, samples) =
            exact_check_reference_samples(robot, width, obstacles, traj, 0.02);
        // The same samples, contacts and verdict; the least clearance to 1 nm (samples that tie
        // within that are not queried again).
        assert_eq!(
            (report.configurations, &report.hits, report.continuous),
            (
                reference.configurations,
                &reference.hits,
                reference.continuous
            ),
            "the fast check reproduces the reference"
        );
        assert_eq!(stats.rewalks, 0, "the upper bounds kept their promise");
        assert!(
            (report.min_clearance_m - reference.min_clearance_m).abs() <= 1e-9,
            "least clearance {} vs the reference's {}",
            report.min_clearance_m,
            reference.min_clearance_m
        );
        let poses: Vec<Value> = samples
            .iter()
            .map(|q| {
                let placed = robot.placed_shapes(q, width);
                Value::Array(
                    moving
                        .iter()
                        .map(|&k| pose(&placed[k].world_from_shape))
                        .collect(),
                )
            })
            .collect();
        let placed = robot.placed_shapes(&samples[0], width);
        let name = format!("{a} → {b}");
        motions.push(json!({
            "name": name,
            "colliders": moving.iter().map(|&k| shape_json(&placed[k].shape)).collect::<Vec<_>>(),
            "poses": poses,
        }));
        rows.push(Row {
            name,
            duration_s: traj.duration_s(),
            report,
            stats,
            fast_s,
            reference_s,
            pairs: moving.len() * obstacles.len(),
        });
    }
    let obstacles: Vec<Value> = scene
        .exact_obstacles()
        .iter()
        .map(obstacle_json)
        .collect::<Result<_, _>>()?;
    let path = std::env::temp_dir().join("wismo_exact_motions.json");
    std::fs::write(
        &path,
        json!({"obstacles": obstacles, "motions": motions}).to_string(),
    )?;
    let fcl = run_fcl(&path);
    if let Err(e) = &fcl {
        println!("FCL columns skipped: {e}");
    }
    println!(
        "space-lab, {} moving primitives × {} obstacles, max step 0.02 rad\n",
        moving.len(),
        scene.exact_obstacles().len()
    );
    println!(
        "| motion | duration | configurations | placed / bounded pairs / exact queries (reference: configs × pairs) | wismo exact_check | wismo reference sampler | FCL pairwise (python-fcl) | FCL broad phase (python-fcl) | FCL per query | verdict wismo / FCL | least clearance wismo / FCL |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, r) in rows.iter().enumerate() {
        let f = fcl
            .as_ref()
            .ok()
            .and_then(|v| v.get("motions"))
            .and_then(|m| m.get(i));
        let num = |k: &str| f.and_then(|f| f.get(k)).and_then(Value::as_f64);
        let ms = |k: &str| num(k).map_or("–".into(), |s| format!("{:.2} ms", s * 1e3));
        let free = |b: bool| if b { "free" } else { "collides" };
        let fcl_free = f
            .and_then(|f| f.get("pairwise_free"))
            .and_then(Value::as_bool)
            .map_or("–", free);
        println!(
            "| {} | {:.2} s | {} | {} / {} / {} ({}) | {:.3} ms | {:.1} ms | {} | {} | {} | {} / {} | {:.6} / {} m |",
            r.name,
            r.duration_s,
            r.report.configurations,
            r.stats.placed,
            r.stats.bounded_pairs,
            r.stats.exact_queries,
            r.report.configurations * r.pairs,
            r.fast_s * 1e3,
            r.reference_s * 1e3,
            ms("pairwise_s"),
            ms("managed_s"),
            num("per_query_s").map_or("–".into(), |s| format!("{:.2} µs", s * 1e6)),
            free(r.report.is_free()),
            fcl_free,
            r.report.min_clearance_m,
            num("pairwise_min_clearance_m").map_or("–".into(), |d| format!("{d:.6}")),
        );
    }
    Ok(())
}

fn run_fcl(input: &Path) -> Result<Value, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/fcl_compare.py");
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
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .ok_or("no JSON from the FCL script")?;
    serde_json::from_str(line).map_err(|e| e.to_string())
}
