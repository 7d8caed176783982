//! Table build, load, size and MINPOT per robot and kinematic branch (the per-robot table in
//! BENCHMARKS.md): `cargo run --release -p wismo-cspace --example bench_arms`.
//!
//! Paper grid (5 cm × 5 cm × 2°), padding 2 cm. Each robot plans `probe_1.pre → freezer.pre`
//! in its space-lab world (`space-lab`, `space-lab-kr6`, `space-lab-puma`) with the world's
//! objects as obstacles.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

#[path = "../tests/common/peers.rs"]
mod peers;

use peers::median;
use wismo_cspace::*;
use wismo_robot::{KinematicState, World};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let cfg = CSpaceConfig::default();
    let tmp = std::env::temp_dir().join(format!("wismo-bench-arms-{}", std::process::id()));
    println!(
        "| robot | branch | table build (median of 3) | load (median of 20) | file | runs | free cells | MINPOT plan (median of 300) | path m |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for world_name in ["space-lab", "space-lab-kr6", "space-lab-puma"] {
        let world = World::load(&root.join(world_name))?;
        let robot = world.robot().clone();
        let robot_name = robot.name().to_owned();
        for branch in KinematicState::all() {
            let Ok(arm) = ArmModel::from_robot_branch(&robot, None, branch) else {
                continue;
            };
            let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
            let build = median(
                (0..3)
                    .map(|_| timed_build(&arm, spec, cfg.padding_m, false).1)
                    .collect(),
            );
            let table = OcmemTable::build(&arm, spec, cfg.padding_m, false);
            let path = tmp.join(table.key().file_name());
            table.save(&path)?;
            let load = median(
                (0..20)
                    .map(|_| {
                        let t = Instant::now();
                        let _ = OcmemTable::load(&path, Some(table.key()));
                        t.elapsed().as_secs_f64()
                    })
                    .collect(),
            );
            let st = table.stats();
            let free = spec.n_cells() - table.static_mask().count();
            let table = Arc::new(table);
            let mut scene = Scene::new(robot.clone(), arm.clone(), table.clone());
            for o in world.objects() {
                if let Some(g) = &o.geometry {
                    scene.add_object(&o.name, &o.world_from_object, g);
                }
            }
            let a = robot.wrist_for_tool(&world.resolve("probe_1", "pre")?);
            let b = robot.wrist_for_tool(&world.resolve("freezer", "pre")?);
            let plan_s = match (scene.cell_of(&a), scene.cell_of(&b)) {
                (Some(ca), Some(cb)) if scene.map().is_free(ca) && scene.map().is_free(cb) => {
                    let mut planner = Planner::new();
                    let mut len = 0.0;
                    let t = median(
                        (0..300)
                            .map(|_| {
                                let t = Instant::now();
                                let p = planner.plan(PlannerKind::Minpot, scene.map(), ca, cb);
                                let dt = t.elapsed().as_secs_f64();
                                if let Ok(p) = p {
                                    len = p.length_m;
                                }
                                dt
                            })
                            .collect(),
                    );
                    format!("{:.3} ms | {len:.3}", t * 1e3)
                }
                _ => "— (start or goal not free on this branch) | —".to_owned(),
            };
            println!(
                "| {robot_name} | {branch} | {build:.2} s | {:.1} ms | {:.0} kB | {} | {free} of {} | {plan_s} |",
                load * 1e3,
                st.file_bytes as f64 / 1e3,
                st.entries,
                spec.n_cells(),
            );
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}
