//! `wismo cell-scene`: the cell scene of a world as a driver that simulates the cell reads it
//! (the MuJoCo cell's `--scene`): the robot, every body with its mass and friction, the holes,
//! and the driver's perception period.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use wismo_cell::CellConfig;
use wismo_cell::protocol::cell_scene;
use wismo_robot::World;

use crate::paths::Layout;

/// Options of `wismo cell-scene`.
#[derive(clap::Args, Debug)]
pub struct CellSceneArgs {
    /// The world: a folder name in `worlds/` or a path.
    #[arg(long, default_value = "space-lab")]
    pub world: String,
    /// The friction coefficient of bodies whose class or object sets no `friction`
    /// attribute (default: the simulator's).
    #[arg(long, value_name = "MU")]
    pub friction: Option<f64>,
    /// Give the driver perception: it scans the table at the world's radar period and reports
    /// the boxes it sees (`wismo_detected_boxes`). Refused for a world without a radar.
    #[arg(long)]
    pub perception: bool,
    /// Write the scene to this file instead of standard output.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Runs `wismo cell-scene`.
pub fn run(args: CellSceneArgs, layout: &Layout) -> anyhow::Result<ExitCode> {
    let friction = args.friction.unwrap_or(CellConfig::default().friction);
    if !friction.is_finite() || friction < 0.0 {
        anyhow::bail!("--friction {friction}: a friction coefficient is a number of at least 0");
    }
    let path = World::locate(&args.world, &layout.root.join("worlds"))?;
    let world = layout
        .load_world(&path)
        .with_context(|| format!("loading world {}", path.display()))?;
    let mut scene = cell_scene(&world, friction);
    if args.perception {
        let radar = world.radar().with_context(|| {
            format!(
                "--perception: world `{}` has no radar to take the scan period from",
                world.name()
            )
        })?;
        scene.perception_period_s = Some(radar.scan_period_s);
    }
    let text = serde_json::to_string_pretty(&scene).context("encoding the cell scene")?;
    match &args.out {
        Some(file) => std::fs::write(file, text + "\n")
            .with_context(|| format!("writing {}", file.display()))?,
        None => println!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}
