//! `wismo table build` and `wismo plan`: the c-space engine from the command line.

use std::process::ExitCode;

use anyhow::Context as _;
use wismo_cspace::{CSpaceConfig, OcmemTable, Scene};
use wismo_robot::World;

use crate::motion::{PlanFailure, plan_in_world};
use crate::paths::Layout;
use crate::wire::PlanRequestDto;

/// The c-space subcommands (flattened into the top level: `wismo table …`, `wismo plan …`).
#[derive(Debug, clap::Subcommand)]
pub enum CspaceCommand {
    /// The OCMEM table of a world's robot.
    Table {
        /// What to do with it.
        #[command(subcommand)]
        cmd: TableCommand,
    },
    /// Plan a gross motion and check it against the exact geometry:
    /// `wismo plan --world space-lab --from probe_1.pre --to freezer.pre --json`.
    Plan(PlanArgs),
}

/// `wismo table …`.
#[derive(Debug, clap::Subcommand)]
pub enum TableCommand {
    /// Build (or load from `worlds/<world>/cache/`) the OCMEM table; print its size and time.
    Build {
        /// A folder name in `worlds/`, or a path to a world folder or file.
        #[arg(long)]
        world: String,
        /// Build even if a cached table with the same key exists.
        #[arg(long)]
        rebuild: bool,
    },
}

/// `wismo plan` options.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// A folder name in `worlds/`, or a path to a world folder or file.
    #[arg(long)]
    world: String,
    /// Start: `x,y,z` (tool point, world frame, metres) or `<object>.<position>`.
    #[arg(long, allow_hyphen_values = true)]
    from: String,
    /// Goal, as `--from`.
    #[arg(long, allow_hyphen_values = true)]
    to: String,
    /// `minpot`, `minpot-refined` or `optimal`.
    #[arg(long, default_value = "minpot")]
    planner: String,
    /// Gripper opening for the exact check, metres (default: fully open).
    #[arg(long)]
    gripper_width_m: Option<f64>,
    /// Print the full result (the `POST /api/plan` response) as JSON.
    #[arg(long)]
    json: bool,
}

fn load(layout: &Layout, world: &str) -> anyhow::Result<World> {
    let root = layout.root.join("worlds");
    let path = World::locate(world, &root)?;
    layout
        .load_world(&path)
        .with_context(|| format!("loading world {}", path.display()))
}

/// Runs a c-space subcommand.
pub fn run_command(cmd: CspaceCommand, layout: &Layout) -> anyhow::Result<ExitCode> {
    match cmd {
        CspaceCommand::Table {
            cmd: TableCommand::Build { world, rebuild },
        } => {
            let world = load(layout, &world)?;
            let cfg = CSpaceConfig::default();
            let (table, info) = Scene::table_for_world(&world, &cfg, true, rebuild)?;
            let st = info.stats;
            let s = table.spec();
            println!(
                "{} OCMEM table for `{}` in {:.2} s",
                if info.loaded { "loaded" } else { "built" },
                world.robot().name(),
                info.seconds
            );
            println!(
                "  file       {}",
                OcmemTable::cache_path(&world.tables_dir(), table.key()).display()
            );
            println!(
                "  grid       {} × {} × {} cells of {:.0} cm × {:.0} cm × {:.1}° (padding {:.0} cm)",
                s.n_r,
                s.n_phi,
                s.n_z,
                s.dr_m * 100.0,
                s.dz_m * 100.0,
                s.dphi_rad().to_degrees(),
                table.key().padding_m * 100.0
            );
            println!(
                "  file size  {} bytes ({} runs, {} workspace rings used)",
                st.file_bytes, st.entries, st.rings_used
            );
            println!(
                "  naive      {} bytes (one c-space bitmap per workspace cell); symmetry only {} bytes",
                st.naive_bytes, st.symmetric_bitmap_bytes
            );
            Ok(ExitCode::SUCCESS)
        }
        CspaceCommand::Plan(args) => {
            let world = load(layout, &args.world)?;
            let req = PlanRequestDto {
                from: args.from,
                to: args.to,
                planner: Some(args.planner),
                gripper_width_m: args.gripper_width_m,
                time_limit_ms: None,
                world: None,
            };
            let dto = match plan_in_world(&world, &req) {
                Ok((dto, _, _)) => dto,
                Err(PlanFailure::Internal(e)) => return Err(e),
                Err(e) => {
                    eprintln!("no motion: {e}");
                    return Ok(ExitCode::from(2));
                }
            };
            if args.json {
                println!("{}", serde_json::to_string_pretty(&dto)?);
            } else {
                println!(
                    "{} → {} in {} with {}",
                    dto.from.spec, dto.to.spec, dto.world, dto.planner
                );
                println!(
                    "  cells      {} (length {:.3} m, {} labelled)",
                    dto.cells.len(),
                    dto.length_m,
                    dto.expanded
                );
                println!(
                    "  waypoints  {} (wrist path {:.3} m)",
                    dto.waypoints_m.len(),
                    dto.waypoint_length_m
                );
                println!(
                    "  trajectory {:.2} s, {} samples, speed ≤ {:.2} × limit, acceleration ≤ {:.2} × limit",
                    dto.trajectory.duration_s,
                    dto.trajectory.t_s.len(),
                    dto.trajectory.max_speed_ratio,
                    dto.trajectory.max_accel_ratio
                );
                println!(
                    "  timings    scene {:.1} ms, search {:.3} ms, smoothing {:.3} ms, trajectory {:.2} ms, exact check {:.1} ms",
                    dto.timings.scene_ms,
                    dto.timings.search_ms,
                    dto.timings.smooth_ms,
                    dto.timings.trajectory_ms,
                    dto.timings.exact_check_ms
                );
                println!(
                    "  exact      {} ({} configurations, clearance ≥ {:.3} m)",
                    if dto.exact_check.collision_free {
                        "collision-free"
                    } else {
                        "COLLISION"
                    },
                    dto.exact_check.configurations,
                    dto.exact_check.min_clearance_m
                );
            }
            Ok(if dto.exact_check.collision_free {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
