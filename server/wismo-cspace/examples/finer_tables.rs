//! Build time and size of the finer grids' OCMEM tables (half the cell size in r, z and φ), the
//! planner's last fallback, beside the branch tables they refine, per shipped robot and branch:
//! `cargo run --release -p wismo-cspace --example finer_tables`.

use std::path::Path;
use std::time::Instant;

use wismo_cspace::{ArmModel, CSpaceConfig, OcmemTable};
use wismo_robot::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let cfg = CSpaceConfig::default();
    println!("| robot | branch | grid | build | file | cells | grid | build | file | cells |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for world_name in ["space-lab", "space-lab-kr6", "space-lab-puma"] {
        let world = World::load(&root.join(world_name))?;
        for &branch in world.branches() {
            let arm = ArmModel::from_robot_branch(world.robot(), None, branch)?;
            let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
            let t = Instant::now();
            let coarse = OcmemTable::build(&arm, spec, cfg.padding_m, false);
            let coarse_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (fine, _) = coarse.finer(&arm, None, false)?;
            let fine_s = t.elapsed().as_secs_f64();
            let describe = |t: &OcmemTable| {
                let s = t.stats();
                let g = t.spec();
                (
                    format!(
                        "{} cm × {} cm × {:.0}°",
                        g.dr_m * 100.0,
                        g.dz_m * 100.0,
                        g.dphi_rad().to_degrees()
                    ),
                    format!("{} kB", s.file_bytes / 1000),
                    g.n_cells(),
                )
            };
            let (cg, cf, cn) = describe(&coarse);
            let (fg, ff, fnn) = describe(&fine);
            println!(
                "| {} | {branch} | {cg} | {coarse_s:.2} s | {cf} | {cn} | {fg} | {fine_s:.2} s | {ff} | {fnn} |",
                world.robot().name()
            );
        }
    }
    Ok(())
}
