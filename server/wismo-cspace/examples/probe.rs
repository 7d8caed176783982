//! Scratch: build the table for a world and plan one motion (used while developing).
use std::path::Path;
use wismo_cspace::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let name = std::env::args().nth(1).unwrap_or_else(|| "space-lab".into());
    let world = wismo_robot::World::load(&wismo_robot::World::locate(&name, &root)?)?;
    let arm = ArmModel::from_robot(world.robot(), None)?;
    
    let spec = arm.default_grid(0.05, 0.05, 180);
    println!("{spec:?}");
    let (table, secs) = timed_build(&arm, spec, 0.02, true);
    let st = table.stats();
    println!("build {secs:.2}s {st:?}");
    let free_rows = (0..spec.n_rows()).filter(|&r| table.static_reason(r, 0).is_none()).count();
    println!("free rows {free_rows}/{}", spec.n_rows());
    let (mut scene, info) = Scene::from_world(&world, &CSpaceConfig::default(), false)?;
    println!("{info:?}");
    for (a, b) in [(("probe_1", "pre"), ("freezer", "pre")), (("probe_2", "pre"), ("satellite", "pre"))] {
        let from = world.resolve(a.0, a.1)?;
        let to = world.resolve(b.0, b.1)?;
        for kind in [PlannerKind::Minpot, PlannerKind::Optimal] {
            match scene.plan_tool(&from, &to, kind) {
                Ok(p) => { let cs: Vec<String> = p.path.cells.iter().map(|c| format!("{},{},{}", c.r, c.phi, c.z)).collect(); println!("{} sectors {:?}", cs.join(" "), p.path.sectors); println!("{kind:?}: cells {} len {:.3} wp {} exact free {} clear {:.3} {:?} dur {:.2}s lim {:?}", p.path.cells.len(), p.path.length_m, p.waypoints.len(), p.exact.is_free(), p.exact.min_clearance_m, p.timings, p.trajectory.duration_s(), p.trajectory.limit_ratios(&arm.max_speed_rad_s, &arm.max_accel_rad_s2)) }
                Err(e) => println!("{kind:?}: {e}"),
            }
        }
    }
    Ok(())
}
