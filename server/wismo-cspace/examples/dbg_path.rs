use std::path::Path;
use wismo_cspace::*;
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let world = wismo_robot::World::load(&wismo_robot::World::locate("space-lab", &root)?)?;
    let (scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false)?;
    let mut pl = Planner::new();
    let s = CCell { r: 16, phi: 59, z: 21 };
    let g = CCell { r: 18, phi: 125, z: 22 };
    for k in [PlannerKind::Minpot, PlannerKind::Optimal] {
        let p = pl.plan(k, scene.map(), s, g)?;
        let cs: Vec<String> = p.cells.iter().map(|c| format!("{},{},{}", c.r, c.phi, c.z)).collect();
        println!("{k:?} {:.3} sectors {:?}\n{}", p.length_m, p.sectors, cs.join(" "));
    }
    Ok(())
}
