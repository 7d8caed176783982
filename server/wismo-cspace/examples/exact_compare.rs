//! The exact check of planned gross motions in space-lab, side by side with FCL (python-fcl, the
//! collision library MoveIt uses) replaying the same configurations against the same shapes.
//!
//! `cargo run --release -p wismo-cspace --example exact_compare` — needs `python3` with PyPI
//! `python-fcl` for the FCL columns (skipped with a note if missing). Writes the replay input to
//! `$TMPDIR/wismo_exact_motions.json` and runs `benches/fcl_compare.py` on it.

use std::path::Path;

#[path = "../tests/common/peers.rs"]
mod peers;

use peers::time_n;
use serde_json::{Value, json};
use wismo_cspace::*;
use wismo_robot::{Iso3, World};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let world = World::load(&World::locate("space-lab", &root)?)?;
    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false)?;
    let moving = peers::moving_shapes(scene.robot(), 0.0);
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
                        .map(|&k| peers::pose_json(&placed[k].world_from_shape))
                        .collect(),
                )
            })
            .collect();
        let placed = robot.placed_shapes(&samples[0], width);
        let name = format!("{a} → {b}");
        motions.push(json!({
            "name": name,
            "colliders": moving.iter().map(|&k| peers::shape_json(&placed[k].shape)).collect::<Vec<_>>(),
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
        .map(peers::obstacle_json)
        .collect::<Result<_, _>>()?;
    let path = std::env::temp_dir().join("wismo_exact_motions.json");
    std::fs::write(
        &path,
        json!({"obstacles": obstacles, "motions": motions}).to_string(),
    )?;
    let fcl = peers::run_script("fcl_compare.py", &path, "FCL");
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
