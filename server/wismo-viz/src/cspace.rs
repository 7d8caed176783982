//! C-space views: forbidden cells in their own (r, φ, z) space, the goal sector and MINPOT's
//! distance field as images, and a planned path both in c-space and in the workspace.
//!
//! The c-space is logged under its own root `cspace/` (a 3-D view whose axes are r [m],
//! φ [rad], z [m]), the slices under `cspace_slices/` (2-D views), so neither disturbs the
//! workspace view under `world/`.

use rerun::RecordingStream;
use wismo_cspace::{CCell, CSpaceMap, CellPath, Forbidden, GridSpec, GridView, Planner, Waypoint};

use crate::VizError;

/// Everything one c-space snapshot shows; built by [`CSpaceViz::new`] on the caller's thread,
/// logged on the logger thread.
#[derive(Clone, Debug, PartialEq)]
pub struct CSpaceViz {
    /// Forbidden cells regardless of obstacles, on the boundary of the forbidden set, as
    /// (r m, φ rad, z m) cell centres.
    pub static_cells: Vec<[f32; 3]>,
    /// Cells forbidden by obstacles (boundary only), as (r, φ, z) cell centres.
    pub obstacle_cells: Vec<[f32; 3]>,
    /// The goal's φ-sector as an RGB image (rows = z from the top, columns = r).
    pub goal_sector_rgb: Vec<u8>,
    /// MINPOT's distance field in the goal sector as an RGB image (black = no value).
    pub goal_field_rgb: Vec<u8>,
    /// The same for the start sector.
    pub start_field_rgb: Vec<u8>,
    /// Image size `[width = n_r, height = n_z]`.
    pub image_size: [u32; 2],
    /// The path in c-space, (r, φ, z) cell centres, φ unwrapped along the path.
    pub path_cspace: Vec<[f32; 3]>,
    /// The smoothed wrist path in the workspace, world frame.
    pub path_world: Vec<[f32; 3]>,
    /// Name of the snapshot (e.g. `probe_1.pre → freezer.pre`).
    pub label: String,
}

fn cyl_point(spec: &GridSpec, c: CCell) -> [f32; 3] {
    let p = spec.centre(c);
    [p.r_m as f32, p.phi_rad as f32, p.z_m as f32]
}

/// A small perceptual colour ramp (dark blue → yellow) for field values in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        [48.0, 18.0, 59.0],
        [33.0, 145.0, 140.0],
        [253.0, 231.0, 37.0],
    ];
    let (a, b, u) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], t * 2.0 - 1.0)
    };
    [0, 1, 2].map(|i| (a[i] + (b[i] - a[i]) * u) as u8)
}

impl CSpaceViz {
    /// A snapshot of `map`, with the last MINPOT field of `planner` and `path` (if any).
    pub fn new(
        map: &CSpaceMap,
        planner: &Planner,
        path: Option<&CellPath>,
        waypoints: &[Waypoint],
        label: &str,
    ) -> CSpaceViz {
        let spec = *map.spec();
        let mut static_cells = Vec::new();
        let mut obstacle_cells = Vec::new();
        for i in 0..spec.n_cells() {
            let c = spec.cell(i);
            if map.is_free(c) {
                continue;
            }
            // Only the boundary of the forbidden set: the interior adds points, not information.
            if !spec.neighbours(c).any(|n| map.is_free(n)) {
                continue;
            }
            match map.explain(c) {
                Some(Forbidden::Obstacles(_)) => obstacle_cells.push(cyl_point(&spec, c)),
                _ => static_cells.push(cyl_point(&spec, c)),
            }
        }
        let (w, h) = (usize::from(spec.n_r), usize::from(spec.n_z));
        let sector_image = |phi: u16| {
            let mut rgb = vec![0u8; w * h * 3];
            for z in 0..spec.n_z {
                for r in 0..spec.n_r {
                    let c = CCell { r, phi, z };
                    let px = [r as usize, h - 1 - z as usize];
                    let color = match map.explain(c) {
                        None => [235, 235, 235],
                        Some(Forbidden::Obstacles(_)) => [200, 60, 40],
                        Some(_) => [90, 90, 90],
                    };
                    rgb[(px[1] * w + px[0]) * 3..][..3].copy_from_slice(&color);
                }
            }
            rgb
        };
        let field_image = |phi: u16| {
            let values: Vec<Option<f32>> = (0..spec.n_z)
                .flat_map(|z| (0..spec.n_r).map(move |r| (r, z)))
                .map(|(r, z)| planner.distance(&spec, CCell { r, phi, z }))
                .collect();
            let max = values
                .iter()
                .flatten()
                .copied()
                .fold(0.0f32, f32::max)
                .max(1e-6);
            let mut rgb = vec![0u8; w * h * 3];
            for (k, v) in values.iter().enumerate() {
                let (r, z) = (k % w, k / w);
                if let Some(v) = v {
                    rgb[((h - 1 - z) * w + r) * 3..][..3].copy_from_slice(&ramp(v / max));
                }
            }
            rgb
        };
        let (goal_phi, start_phi) = match path {
            Some(p) => (
                p.cells.last().map_or(0, |c| c.phi),
                p.cells.first().map_or(0, |c| c.phi),
            ),
            None => (0, 0),
        };
        let mut path_cspace: Vec<[f32; 3]> = path
            .map(|p| p.cells.iter().map(|&c| cyl_point(&spec, c)).collect())
            .unwrap_or_default();
        for i in 1..path_cspace.len() {
            let prev = path_cspace[i - 1][1];
            let d = (path_cspace[i][1] - prev + std::f32::consts::PI)
                .rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            path_cspace[i][1] = prev + d;
        }
        let path_world = waypoints
            .iter()
            .map(|w| w.wrist.to_xyz().map(|v| v as f32))
            .collect();
        CSpaceViz {
            static_cells,
            obstacle_cells,
            goal_sector_rgb: sector_image(goal_phi),
            goal_field_rgb: field_image(goal_phi),
            start_field_rgb: field_image(start_phi),
            image_size: [spec.n_r.into(), spec.n_z.into()],
            path_cspace,
            path_world,
            label: label.to_owned(),
        }
    }
}

/// Logs a snapshot (static mask as static data, the rest on the current time).
pub(crate) fn log_cspace(rec: &RecordingStream, v: &CSpaceViz) -> Result<(), VizError> {
    rec.log_static("cspace", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    rec.log(
        "cspace/forbidden/static",
        &rerun::Points3D::new(v.static_cells.iter().copied())
            .with_colors([[110, 110, 110, 90]])
            .with_radii([0.01]),
    )?;
    rec.log(
        "cspace/forbidden/obstacles",
        &rerun::Points3D::new(v.obstacle_cells.iter().copied())
            .with_colors([[200, 60, 40, 200]])
            .with_radii([0.012]),
    )?;
    if !v.path_cspace.is_empty() {
        rec.log(
            "cspace/path",
            &rerun::LineStrips3D::new([v.path_cspace.clone()])
                .with_colors([[30, 120, 255]])
                .with_radii([0.015])
                .with_labels([v.label.clone()]),
        )?;
    }
    if !v.path_world.is_empty() {
        rec.log(
            "world/plan/wrist_path",
            &rerun::LineStrips3D::new([v.path_world.clone()])
                .with_colors([[30, 120, 255]])
                .with_radii([0.01])
                .with_labels([v.label.clone()]),
        )?;
    }
    rec.log(
        "cspace_slices/goal_sector",
        &rerun::Image::from_rgb24(v.goal_sector_rgb.clone(), v.image_size),
    )?;
    rec.log(
        "cspace_slices/goal_sector_field",
        &rerun::Image::from_rgb24(v.goal_field_rgb.clone(), v.image_size),
    )?;
    rec.log(
        "cspace_slices/start_sector_field",
        &rerun::Image::from_rgb24(v.start_field_rgb.clone(), v.image_size),
    )?;
    Ok(())
}
